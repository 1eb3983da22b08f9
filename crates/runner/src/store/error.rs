//! [`StoreError`]: what went wrong, on which database, while doing what.

use std::fmt::Write as _;
use std::path::PathBuf;

/// An error of the catalogue. Every variant names the database file and, when SQLite failed,
/// SQLite's own message; a locked database, a full disk or a read-only file add a sentence saying
/// what to do. The driver's error is kept in `cause` but deliberately not exposed as
/// [`source`](std::error::Error::source): sqlx repeats its message in its own source chain, so
/// `{:#}` would print every SQLite message two or three times.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// `open_read_only` (used by `status` and `query`) was pointed at a file that does not exist.
    #[error("no database at {}", path.display())]
    Missing {
        /// The path that was asked for.
        path: PathBuf,
    },
    /// The folder that should hold a new database could not be created.
    #[error("cannot create the folder {} for the database", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// SQLite refused to open (or create) the file.
    #[error("cannot open the database {}: {}{}", path.display(), describe(cause), hint(cause))]
    Open {
        /// The database file.
        path: PathBuf,
        /// The driver's error.
        cause: sqlx::Error,
    },
    /// The schema migrations in `migrations/` could not be applied (or the database was made by a
    /// newer polydem whose migrations this binary does not know).
    #[error("cannot bring the schema of {} up to date: {}", path.display(), describe_migrate(cause))]
    Migrate {
        /// The database file.
        path: PathBuf,
        /// The migrator's error.
        cause: sqlx::migrate::MigrateError,
    },
    /// The file is an SQLite database but not a polydem catalogue (its tables are missing).
    #[error("{} is not a polydem database (no jobs/runs/samples/checkpoints tables)", path.display())]
    NotCatalogue {
        /// The database file.
        path: PathBuf,
    },
    /// A read-only command was pointed at a catalogue whose schema is older than this build's
    /// (written by an older polydem, or its update was interrupted, which leaves it as it was
    /// before): read-only commands never change a file, so they refuse it.
    #[error(
        "{} has the schema of an older polydem (migration {have} of {want}; an interrupted update \
         leaves the file as it was before it). Read-only commands do not change it: bring it up to \
         date with a command that writes, e.g. polydem resume --db {} (which also continues its \
         unfinished runs), then try again",
        path.display(),
        path.display()
    )]
    Outdated {
        /// The database file.
        path: PathBuf,
        /// The newest migration it has.
        have: i64,
        /// The newest this build has.
        want: i64,
    },
    /// `open` was pointed at an SQLite database that holds tables of something else: polydem
    /// will not add its own tables to it.
    #[error("{} is an SQLite database of something else (tables: {tables}); polydem leaves it alone: give --db a new file or an existing polydem catalogue", path.display())]
    Foreign {
        /// The database file.
        path: PathBuf,
        /// Some of its tables, for the message.
        tables: String,
    },
    /// A statement failed. `action` says what the store was doing ("committing the checkpoint at
    /// step 400 of run 3").
    #[error("{action} in {}: {}{}", path.display(), describe(cause), hint(cause))]
    Sql {
        /// The database file.
        path: PathBuf,
        /// What was being done.
        action: String,
        /// The driver's error (for SQLite errors it carries the SQLite message and code).
        cause: sqlx::Error,
    },
    /// [`Store::query`](super::Store::query) was given SQL that writes; SQLite refused it.
    #[error("refused to change {}: queries are read-only ({message})", path.display())]
    WriteRefused {
        /// The database file.
        path: PathBuf,
        /// SQLite's message, e.g. "attempt to write a readonly database".
        message: String,
    },
    /// A query ran past its time limit and SQLite stopped it.
    #[error("the query ran past its limit of {seconds} s and was stopped; narrow it (a WHERE clause, a LIMIT) and run it again")]
    TimedOut {
        /// The limit (s).
        seconds: f64,
    },
    /// A run, job or other row that was asked for does not exist.
    #[error("{what} not found in {}", path.display())]
    NotFound {
        /// The database file.
        path: PathBuf,
        /// What was looked for, e.g. "run 7".
        what: String,
    },
    /// The caller passed a value the store cannot take (a bad swept-column name, a step beyond
    /// `i64::MAX`, a non-finite sample value, parameters that are not JSON, …).
    #[error("invalid {what}: {reason}")]
    Invalid {
        /// Which value.
        what: String,
        /// Why it was rejected and what is allowed.
        reason: String,
    },
    /// A value read back does not fit its type (negative step, unknown status): the database was
    /// changed outside polydem.
    #[error("{what} in {} is invalid: {reason} (was the database edited outside polydem?)", path.display())]
    Corrupt {
        /// The database file.
        path: PathBuf,
        /// Which value.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl StoreError {
    /// The SQLite primary result code behind this error (e.g. 5 = SQLITE_BUSY, 13 = SQLITE_FULL),
    /// if it came from SQLite.
    pub fn sqlite_code(&self) -> Option<i32> {
        match self {
            StoreError::Open { cause, .. } | StoreError::Sql { cause, .. } => {
                sqlite_primary_code(cause)
            }
            StoreError::Migrate {
                cause:
                    sqlx::migrate::MigrateError::Execute(cause)
                    | sqlx::migrate::MigrateError::ExecuteMigration(cause, _),
                ..
            } => sqlite_primary_code(cause),
            _ => None,
        }
    }
}

const SQLITE_BUSY: i32 = 5;
const SQLITE_LOCKED: i32 = 6;
const SQLITE_READONLY: i32 = 8;
const SQLITE_IOERR: i32 = 10;
const SQLITE_CORRUPT: i32 = 11;
const SQLITE_FULL: i32 = 13;
const SQLITE_CANTOPEN: i32 = 14;
const SQLITE_NOTADB: i32 = 26;

/// The primary SQLite result code (low byte of the extended code) of a driver error.
pub(crate) fn sqlite_primary_code(e: &sqlx::Error) -> Option<i32> {
    match e {
        sqlx::Error::Database(db) => db
            .code()
            .and_then(|c| c.parse::<i32>().ok())
            .map(|c| c & 0xff),
        _ => None,
    }
}

/// Whether a driver error is SQLite refusing to write (read-only connection or `query_only`).
pub(crate) fn is_readonly_refusal(e: &sqlx::Error) -> bool {
    sqlite_primary_code(e) == Some(SQLITE_READONLY)
}

/// Whether SQLite answered SQLITE_BUSY or SQLITE_LOCKED.
pub(crate) fn is_busy(e: &sqlx::Error) -> bool {
    matches!(sqlite_primary_code(e), Some(SQLITE_BUSY | SQLITE_LOCKED))
}

/// The driver's error in one line: SQLite's own message for database errors (e.g.
/// `near "SELEC": syntax error`), the driver's text otherwise.
fn describe(e: &sqlx::Error) -> String {
    match e {
        sqlx::Error::Database(db) => db.message().to_string(),
        sqlx::Error::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

/// The migrator's error in one line.
fn describe_migrate(e: &sqlx::migrate::MigrateError) -> String {
    use sqlx::migrate::MigrateError;
    match e {
        MigrateError::Execute(e) => format!("{}{}", describe(e), hint(e)),
        MigrateError::ExecuteMigration(e, version) => {
            format!("migration {version}: {}{}", describe(e), hint(e))
        }
        MigrateError::VersionMissing(v) => format!(
            "it has migration {v} applied, which this polydem does not know (the database was made by a newer polydem; use that one)"
        ),
        other => other.to_string(),
    }
}

/// The process's file-size limit (RLIMIT_FSIZE, `ulimit -f`) in bytes, when there is one: a
/// write past it fails with EFBIG, which SQLite reports as a disk I/O error.
fn file_size_limit() -> Option<u64> {
    use nix::sys::resource::{getrlimit, Resource, RLIM_INFINITY};
    let (soft, _) = getrlimit(Resource::RLIMIT_FSIZE).ok()?;
    (soft != RLIM_INFINITY).then_some(soft)
}

/// A sentence telling the user what to do about the common operational failures; empty for the
/// rest (their SQLite message, in the source, says enough).
fn hint(e: &sqlx::Error) -> String {
    let mut s = String::new();
    let text = match sqlite_primary_code(e) {
        Some(SQLITE_BUSY | SQLITE_LOCKED) => {
            "the database stayed locked by another process for longer than the 30 s busy \
             timeout; wait for it to finish (or stop it) and retry"
        }
        Some(SQLITE_FULL) => {
            "the disk is full; free some space and resume: the failed transaction was rolled \
             back and nothing committed before is lost"
        }
        Some(SQLITE_READONLY) => {
            "the database is read-only here (file or folder permissions, or opened read-only)"
        }
        Some(SQLITE_IOERR) => {
            if let Some(limit) = file_size_limit() {
                let _ = write!(
                    s,
                    " (a disk I/O error: this process may not write files beyond {limit} bytes (ulimit -f); raise the limit and resume: the failed transaction was rolled back)"
                );
                return s;
            }
            "a disk I/O error; check the disk and the free space"
        }
        Some(SQLITE_CORRUPT | SQLITE_NOTADB) => "the file is not a valid SQLite database",
        Some(SQLITE_CANTOPEN) => {
            "SQLite cannot open the file; check that the path and its folder exist and are \
             writable"
        }
        _ => match e {
            sqlx::Error::PoolTimedOut => {
                "timed out waiting for a database connection (the database is busy)"
            }
            _ => "",
        },
    };
    if !text.is_empty() {
        let _ = write!(s, " ({text})");
    }
    s
}
