//! The SQLite catalogue: jobs, runs, samples and checkpoints.
//!
//! One [`Store`] owns the database and nothing else in polydem writes SQL. It is a cheap,
//! cloneable handle on a connection pool opened the way long multi-process batch work needs:
//!
//! - **WAL journal, `synchronous = FULL`**: readers (`polydem status`, `polydem query`) never
//!   block the writers, a commit is one sequential append, and it is durable when it returns:
//!   the worker deletes pruned checkpoint files right after a commit, so a power cut must not be
//!   able to take the commit back. Commits are rare (checkpoints, heartbeats), so the fsync is
//!   cheap. Every transaction is all-or-nothing.
//! - **busy timeout 30 s**: the scheduler and its worker processes write to the same file; a
//!   writer waits for the lock instead of failing. Write transactions start with
//!   `BEGIN IMMEDIATE`, so they take the lock up front and the timeout applies (a deferred
//!   transaction upgrading from read to write would fail at once under WAL).
//! - **foreign keys on**: no sample or checkpoint row without its run.
//! - **migrations on open** (`migrations/*.sql`, embedded in the binary): a fresh file is
//!   usable at once and an old one is brought up to date.
//!
//! Exactly-once output rests on two methods: [`Store::commit_checkpoint`] commits a checkpoint
//! together with the samples taken since the previous one, and [`Store::discard_after`] removes
//! whatever lies beyond the checkpoint a run resumes from.
//!
//! The schema is documented in `migrations/` (each file says what it changes). Swept keys additionally become
//! indexed virtual columns `p_<key>` of `runs` (see [`SweptKey`]).
//!
//! Every method runs under a `tracing` span named after it, with the database path as a field.

mod accuracy;
mod error;
pub mod manage;
pub mod migrations;
mod query;
mod runs;
mod schema;
mod selection;
mod types;

pub use accuracy::{AccuracyRecord, AccuracyRowRecord};
pub use error::StoreError;
pub use polydem_model::quantity::Sample;
pub use query::QuerySink;
pub use selection::{
    EngineTime, EnvelopePoint, PackingSample, SelectedEvent, SelectedPackingRun, ShearSample,
};
pub use types::{
    AttemptRow, CheckpointRow, ConnectionSettings, NewRun, RunRow, RunStatus, SweptKey,
};

use sqlx::sqlite::{
    SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions, SqliteSynchronous,
};
use sqlx::{ConnectOptions, Row};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

/// How long a connection waits for another one's write lock before giving up.
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(30);

/// Connections of the writable pool. SQLite allows one writer at a time; the others serve reads.
const MAX_CONNECTIONS: u32 = 4;
/// Connections of the read-only pool used by [`Store::query`].
const MAX_READ_CONNECTIONS: u32 = 2;
/// Attempts at applying the migrations when another process migrates the same file at once.
const MIGRATE_ATTEMPTS: u32 = 4;
/// Attempts to open a database that another process is switching to WAL at the same moment.
const OPEN_ATTEMPTS: u32 = 20;

/// The catalogue: a handle on one SQLite database file. Clones share the pool.
#[derive(Clone, Debug)]
pub struct Store {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    /// The path as given by the caller (for messages).
    path: PathBuf,
    /// Writable (or, for [`Store::open_read_only`], read-only) connections.
    pool: SqlitePool,
    /// Read-only, `query_only` connections for arbitrary SQL: a statement run there cannot write
    /// whatever it contains (SQLite refuses at the open flags, so not even
    /// `PRAGMA query_only = OFF` lifts it).
    read_pool: SqlitePool,
}

impl Store {
    /// Open the database at `path` for reading and writing, creating it (and its parent folder)
    /// if missing; WAL journal, `synchronous = FULL`, busy timeout 30 s, foreign keys on, and
    /// the migrations applied.
    #[tracing::instrument(level = "debug", skip_all, fields(db = %path.display()))]
    pub async fn open(path: &Path) -> Result<Self, StoreError> {
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            tokio::fs::create_dir_all(parent)
                .await
                .map_err(|source| StoreError::CreateDir {
                    path: parent.to_path_buf(),
                    source,
                })?;
        }
        let file = absolute(path)?;
        // Opening a fresh file switches it to WAL, which needs a lock SQLite does not wait for
        // through the busy handler: a process opening the same fresh file at that moment gets
        // "database is locked" at once, and tries again.
        let mut attempt = 1;
        loop {
            match Self::open_once(path, &file).await {
                Err(StoreError::Open { cause, .. })
                    if is_busy(&cause) && attempt < OPEN_ATTEMPTS =>
                {
                    tracing::debug!(attempt, "database busy while opening; retrying");
                    tokio::time::sleep(Duration::from_millis(20 * u64::from(attempt))).await;
                    attempt += 1;
                }
                other => return other,
            }
        }
    }

    /// One attempt of [`Store::open`].
    async fn open_once(path: &Path, file: &Path) -> Result<Self, StoreError> {
        refuse_foreign(path, file).await?;
        let options = SqliteConnectOptions::new()
            .filename(file)
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .synchronous(SqliteSynchronous::Full)
            .busy_timeout(BUSY_TIMEOUT)
            .foreign_keys(true)
            .disable_statement_logging();
        let pool = SqlitePoolOptions::new()
            .max_connections(MAX_CONNECTIONS)
            .acquire_timeout(BUSY_TIMEOUT * 2)
            .connect_with(options)
            .await
            .map_err(|cause| StoreError::Open {
                path: path.to_path_buf(),
                cause,
            })?;
        migrate(&pool, path).await?;
        let read_pool = SqlitePoolOptions::new()
            .max_connections(MAX_READ_CONNECTIONS)
            .acquire_timeout(BUSY_TIMEOUT * 2)
            .connect_lazy_with(read_only_options(file));
        tracing::debug!("database open");
        Ok(Store {
            inner: Arc::new(Inner {
                path: path.to_path_buf(),
                pool,
                read_pool,
            }),
        })
    }

    /// Open an existing database for reading only (SQLite read-only open flag and
    /// `PRAGMA query_only = ON`), without migrating: for `polydem status` and `polydem query`,
    /// which must never change the file. A missing file is [`StoreError::Missing`]; a file
    /// without the catalogue's tables is [`StoreError::NotCatalogue`].
    #[tracing::instrument(level = "debug", skip_all, fields(db = %path.display()))]
    pub async fn open_read_only(path: &Path) -> Result<Self, StoreError> {
        match tokio::fs::metadata(path).await {
            Ok(meta) if meta.is_file() => {}
            Ok(_) => {
                return Err(StoreError::Open {
                    path: path.to_path_buf(),
                    cause: sqlx::Error::Io(std::io::Error::other("not a regular file")),
                })
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(StoreError::Missing {
                    path: path.to_path_buf(),
                })
            }
            Err(e) => {
                return Err(StoreError::Open {
                    path: path.to_path_buf(),
                    cause: sqlx::Error::Io(e),
                })
            }
        }
        let file = absolute(path)?;
        let pool = SqlitePoolOptions::new()
            .max_connections(MAX_READ_CONNECTIONS)
            .acquire_timeout(BUSY_TIMEOUT * 2)
            .connect_with(read_only_options(&file))
            .await
            .map_err(|cause| StoreError::Open {
                path: path.to_path_buf(),
                cause,
            })?;
        // A writer creating or updating the file commits its whole schema at once; a reader
        // that comes in the moment before sees no tables or the older version, and waits a
        // little for the commit before calling the file foreign or outdated.
        let started = std::time::Instant::now();
        loop {
            let (tables, have) = schema_state(&pool, path).await?;
            let want = migrations::newest_version();
            if tables == 4 && have >= want {
                break;
            }
            if started.elapsed() < SCHEMA_WAIT {
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
            return Err(if tables != 4 {
                StoreError::NotCatalogue {
                    path: path.to_path_buf(),
                }
            } else {
                StoreError::Outdated {
                    path: path.to_path_buf(),
                    have,
                    want,
                }
            });
        }
        Ok(Store {
            inner: Arc::new(Inner {
                path: path.to_path_buf(),
                read_pool: pool.clone(),
                pool,
            }),
        })
    }

    /// The database file, as given to `open`.
    pub fn path(&self) -> &Path {
        &self.inner.path
    }

    /// Close every connection, waiting for them to finish (the last one to close checkpoints the
    /// WAL into the main file). Other clones of this store become unusable.
    #[tracing::instrument(level = "debug", skip_all, fields(db = %self.path().display()))]
    pub async fn close(&self) {
        self.inner.read_pool.close().await;
        self.inner.pool.close().await;
    }

    /// The settings of one of the store's connections as SQLite reports them (journal mode,
    /// synchronous, foreign keys, busy timeout, query_only): for diagnostics and tests.
    #[tracing::instrument(level = "debug", skip_all, fields(db = %self.path().display()))]
    pub async fn settings(&self) -> Result<ConnectionSettings, StoreError> {
        let err = |source| self.sql_error("reading the connection settings", source);
        let mut conn = self.inner.pool.acquire().await.map_err(err)?;
        let text = |sql: &'static str| sqlx::query_scalar::<_, String>(sql);
        let int = |sql: &'static str| sqlx::query_scalar::<_, i64>(sql);
        Ok(ConnectionSettings {
            journal_mode: text("PRAGMA journal_mode")
                .fetch_one(&mut *conn)
                .await
                .map_err(err)?,
            synchronous: int("PRAGMA synchronous")
                .fetch_one(&mut *conn)
                .await
                .map_err(err)?,
            foreign_keys: int("PRAGMA foreign_keys")
                .fetch_one(&mut *conn)
                .await
                .map_err(err)?
                != 0,
            busy_timeout_ms: int("PRAGMA busy_timeout")
                .fetch_one(&mut *conn)
                .await
                .map_err(err)?,
            query_only: int("PRAGMA query_only")
                .fetch_one(&mut *conn)
                .await
                .map_err(err)?
                != 0,
        })
    }

    /// A [`StoreError::Sql`] for this database.
    fn sql_error(&self, action: impl Into<String>, cause: sqlx::Error) -> StoreError {
        StoreError::Sql {
            path: self.inner.path.clone(),
            action: action.into(),
            cause,
        }
    }
}

/// Refuse an existing SQLite file that is not a polydem catalogue before anything writes to it
/// (even switching it to WAL would change it): one with tables but no migration record.
async fn refuse_foreign(path: &Path, file: &Path) -> Result<(), StoreError> {
    if !tokio::fs::metadata(file)
        .await
        .is_ok_and(|m| m.is_file() && m.len() > 0)
    {
        return Ok(());
    }
    let open_err = |cause| StoreError::Open {
        path: path.to_path_buf(),
        cause,
    };
    let mut conn = sqlx::Connection::connect_with(&read_only_options(file))
        .await
        .map_err(open_err)?;
    let tables: Vec<String> = sqlx::query_scalar(
        "SELECT name FROM sqlite_schema WHERE type = 'table' AND name NOT LIKE 'sqlite_%' \
         ORDER BY name",
    )
    .fetch_all(&mut conn)
    .await
    .map_err(open_err)?;
    // Ours: the migration record of sqlx (a record of another program's migrations makes the
    // migrator fail on versions it does not know, before it applies anything).
    let ours = tables.iter().any(|t| t == "_sqlx_migrations");
    let _ = sqlx::Connection::close(conn).await;
    if tables.is_empty() || ours {
        return Ok(());
    }
    let mut shown: Vec<&str> = tables.iter().map(String::as_str).take(5).collect();
    if tables.len() > shown.len() {
        shown.push("…");
    }
    Err(StoreError::Foreign {
        path: path.to_path_buf(),
        tables: shown.join(", "),
    })
}

/// Whether an error is SQLite's SQLITE_BUSY ("database is locked"), plain or extended.
fn is_busy(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Database(db) => db
            .code()
            .and_then(|c| c.parse::<i32>().ok())
            .is_some_and(|c| c & 0xff == 5),
        _ => false,
    }
}

/// Options of the read-only connections: SQLite's read-only open flag (no file is created, no
/// statement can write), `query_only` as a second guard, the same busy timeout.
fn read_only_options(file: &Path) -> SqliteConnectOptions {
    SqliteConnectOptions::new()
        .filename(file)
        .read_only(true)
        .busy_timeout(BUSY_TIMEOUT)
        .foreign_keys(true)
        .pragma("query_only", "ON")
        .disable_statement_logging()
}

/// One try of [`migrate`]: every pending migration inside one transaction.
async fn migrate_at_once(
    pool: &SqlitePool,
    migrator: &sqlx::migrate::Migrator,
) -> Result<(), sqlx::migrate::MigrateError> {
    let mut tx = pool.begin().await?;
    migrator.run_direct(&mut *tx).await?;
    tx.commit().await?;
    Ok(())
}

/// How long a read-only open waits for a writer's schema to be committed: migrating a fresh
/// file takes milliseconds.
const SCHEMA_WAIT: Duration = Duration::from_secs(2);

/// How many of the catalogue's four main tables the file has, and its newest applied
/// migration (0 without the migrations table).
async fn schema_state(pool: &SqlitePool, path: &Path) -> Result<(i64, i64), StoreError> {
    let tables: i64 = sqlx::query(
        "SELECT count(*) FROM sqlite_schema WHERE type = 'table' \
         AND name IN ('jobs', 'runs', 'samples', 'checkpoints')",
    )
    .fetch_one(pool)
    .await
    .and_then(|row| row.try_get(0))
    .map_err(|cause| StoreError::Open {
        path: path.to_path_buf(),
        cause,
    })?;
    let have: i64 =
        sqlx::query_scalar("SELECT coalesce(max(version), 0) FROM _sqlx_migrations WHERE success")
            .fetch_one(pool)
            .await
            .unwrap_or(0);
    Ok((tables, have))
}

/// The path made absolute without resolving links. sqlx opens with `SQLITE_OPEN_URI`, so a
/// relative name starting with `file:` would otherwise be parsed as a URI.
fn absolute(path: &Path) -> Result<PathBuf, StoreError> {
    std::path::absolute(path).map_err(|e| StoreError::Open {
        path: path.to_path_buf(),
        cause: sqlx::Error::Io(e),
    })
}

/// Apply the embedded migrations, all in one transaction (each file in a savepoint of it): a
/// reader sees the schema before or after, never a file migrated half way, and a process
/// killed mid-way leaves the file as it was. When two processes open a fresh file at the same
/// moment, the loser's migration fails (its table already exists or its snapshot is stale);
/// trying again then finds the migrations applied and does nothing.
async fn migrate(pool: &SqlitePool, path: &Path) -> Result<(), StoreError> {
    let migrator = migrations::migrator();
    let mut attempt = 1;
    loop {
        match migrate_at_once(pool, &migrator).await {
            Ok(()) => return Ok(()),
            Err(
                e @ (sqlx::migrate::MigrateError::Execute(_)
                | sqlx::migrate::MigrateError::ExecuteMigration(..)),
            ) if attempt < MIGRATE_ATTEMPTS => {
                // The loser of a race for a fresh file, or a writer's lock.
                tracing::debug!(attempt, error = %e, "migration failed; retrying");
                tokio::time::sleep(Duration::from_millis(50 * u64::from(attempt))).await;
                attempt += 1;
            }
            Err(cause) => {
                return Err(StoreError::Migrate {
                    path: path.to_path_buf(),
                    cause,
                })
            }
        }
    }
}
