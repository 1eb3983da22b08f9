//! Jobs, runs, checkpoints and samples: the methods the scheduler and the workers call.

use super::schema;
use super::{AttemptRow, CheckpointRow, NewRun, RunRow, RunStatus, Store, StoreError};
use polydem_model::event::Avalanche;
use polydem_model::quantity::{Quantity, Sample};
use polydem_model::table::{Cell, ObservedRow, Tables};
use sqlx::sqlite::{SqliteConnection, SqliteRow};
use sqlx::{Row, Sqlite, Transaction};

/// Wall clock as stored in `updated_at`.
const NOW: &str = "strftime('%Y-%m-%dT%H:%M:%fZ', 'now')";

/// The columns of a [`RunRow`], joined with the job's name.
const RUN_COLUMNS: &str = "SELECT r.id, r.job_id, j.name AS job_name, r.run_key, r.params, \
     r.status, r.attempts, r.total_steps, r.step, r.last_checkpoint_step, r.error, r.worker_pid, \
     r.updated_at, r.dt, r.started_at, r.attempt_started_at, r.attempt_start_step, \
     r.cancelled_at, r.launcher_job FROM runs r JOIN jobs j ON j.id = r.job_id";

/// The columns of a [`CheckpointRow`].
const CHECKPOINT_COLUMNS: &str =
    "SELECT run_id, step, path, bytes, checksum, kept, build, health_reference_step, \
     health_reference_energy FROM checkpoints";

/// A count or step for an INTEGER column; values beyond `i64::MAX` are refused, not wrapped.
fn to_i64(what: &str, value: u64) -> Result<i64, StoreError> {
    i64::try_from(value).map_err(|_| StoreError::Invalid {
        what: format!("{what} {value}"),
        reason: format!("it exceeds the largest value SQLite stores ({})", i64::MAX),
    })
}

impl Store {
    /// Start a write transaction holding the write lock from the start (`BEGIN IMMEDIATE`), so
    /// the busy timeout applies instead of a deferred read-to-write upgrade failing at once.
    async fn begin_write(&self, action: &str) -> Result<Transaction<'static, Sqlite>, StoreError> {
        self.inner
            .pool
            .begin_with("BEGIN IMMEDIATE")
            .await
            .map_err(|e| self.sql_error(format!("starting a transaction for {action}"), e))
    }

    /// Commit a transaction started by [`Store::begin_write`].
    async fn commit(
        &self,
        tx: Transaction<'static, Sqlite>,
        action: &str,
    ) -> Result<(), StoreError> {
        tx.commit()
            .await
            .map_err(|e| self.sql_error(format!("{action} (at commit)"), e))
    }

    /// A stored INTEGER that must be a non-negative `u64`.
    fn to_u64(&self, what: &str, value: i64) -> Result<u64, StoreError> {
        u64::try_from(value).map_err(|_| self.corrupt(what, format!("{value} is negative")))
    }

    pub(super) fn corrupt(&self, what: &str, reason: String) -> StoreError {
        StoreError::Corrupt {
            path: self.inner.path.clone(),
            what: what.to_string(),
            reason,
        }
    }

    fn not_found(&self, what: String) -> StoreError {
        StoreError::NotFound {
            path: self.inner.path.clone(),
            what,
        }
    }

    /// Decode a row selected with [`RUN_COLUMNS`], reading every column by name.
    fn run_row(&self, row: &SqliteRow) -> Result<RunRow, StoreError> {
        let id: i64 = self.get(row, "id", "a run")?;
        let what = |field: &str| format!("runs.{field} of run {id}");
        let status: String = self.get(row, "status", "a run")?;
        let status = status
            .parse::<RunStatus>()
            .map_err(|_| self.corrupt(&what("status"), format!("unknown status {status:?}")))?;
        let attempts: i64 = self.get(row, "attempts", "a run")?;
        let worker_pid: Option<i64> = self.get(row, "worker_pid", "a run")?;
        let last_checkpoint_step: Option<i64> = self.get(row, "last_checkpoint_step", "a run")?;
        Ok(RunRow {
            id,
            job_id: self.get(row, "job_id", "a run")?,
            job_name: self.get(row, "job_name", "a run")?,
            run_key: self.get(row, "run_key", "a run")?,
            params_json: self.get(row, "params", "a run")?,
            status,
            attempts: u32::try_from(attempts).map_err(|_| {
                self.corrupt(&what("attempts"), format!("{attempts} is out of range"))
            })?,
            total_steps: self
                .to_u64(&what("total_steps"), self.get(row, "total_steps", "a run")?)?,
            step: self.to_u64(&what("step"), self.get(row, "step", "a run")?)?,
            last_checkpoint_step: last_checkpoint_step
                .map(|s| self.to_u64(&what("last_checkpoint_step"), s))
                .transpose()?,
            error: self.get(row, "error", "a run")?,
            worker_pid: worker_pid
                .map(|p| {
                    u32::try_from(p).map_err(|_| {
                        self.corrupt(&what("worker_pid"), format!("{p} is out of range"))
                    })
                })
                .transpose()?,
            updated_at: self.get(row, "updated_at", "a run")?,
            dt: self.get(row, "dt", "a run")?,
            started_at: self.get(row, "started_at", "a run")?,
            attempt_started_at: self.get(row, "attempt_started_at", "a run")?,
            attempt_start_step: self
                .get::<Option<i64>>(row, "attempt_start_step", "a run")?
                .map(|s| self.to_u64(&what("attempt_start_step"), s))
                .transpose()?,
            cancelled_at: self.get(row, "cancelled_at", "a run")?,
            launcher_job: self.get(row, "launcher_job", "a run")?,
        })
    }

    /// Column `name` of `row`, decoded; `what` names the row for the message.
    fn get<'r, T>(&self, row: &'r SqliteRow, name: &str, what: &str) -> Result<T, StoreError>
    where
        T: sqlx::Decode<'r, Sqlite> + sqlx::Type<Sqlite>,
    {
        row.try_get(name)
            .map_err(|e| self.sql_error(format!("reading column {name} of {what}"), e))
    }

    /// Decode a row selected with [`CHECKPOINT_COLUMNS`].
    fn checkpoint_row(&self, row: &SqliteRow) -> Result<CheckpointRow, StoreError> {
        let w = "a checkpoint row";
        let run_id: i64 = self.get(row, "run_id", w)?;
        let step: i64 = self.get(row, "step", w)?;
        let what = |field: &str| format!("checkpoints.{field} of run {run_id} at step {step}");
        Ok(CheckpointRow {
            run_id,
            step: self.to_u64(&what("step"), step)?,
            path: self.get(row, "path", w)?,
            bytes: self.to_u64(&what("bytes"), self.get(row, "bytes", w)?)?,
            checksum: self.get(row, "checksum", w)?,
            kept: self.get::<i64>(row, "kept", w)? != 0,
            build: self.get(row, "build", w)?,
            health_reference: match (
                self.get::<Option<i64>>(row, "health_reference_step", w)?,
                self.get::<Option<f64>>(row, "health_reference_energy", w)?,
            ) {
                (Some(s), Some(e)) => Some((self.to_u64(&what("health_reference_step"), s)?, e)),
                _ => None,
            },
        })
    }

    /// Insert the job unless a job of the same `name` and `content_hash` exists; return its id
    /// either way. Running the same job file twice thus maps to one job row.
    #[tracing::instrument(level = "debug", skip(self, path, spec), fields(db = %self.path().display()))]
    pub async fn ensure_job(
        &self,
        name: &str,
        path: &str,
        content_hash: &str,
        spec: &str,
    ) -> Result<i64, StoreError> {
        let action = format!("recording job {name:?}");
        let mut tx = self.begin_write(&action).await?;
        sqlx::query(
            "INSERT INTO jobs (name, path, content_hash, spec) VALUES (?, ?, ?, ?) \
             ON CONFLICT (name, content_hash) DO NOTHING",
        )
        .bind(name)
        .bind(path)
        .bind(content_hash)
        .bind(spec)
        .execute(&mut *tx)
        .await
        .map_err(|e| self.sql_error(&action, e))?;
        let id: i64 = sqlx::query_scalar("SELECT id FROM jobs WHERE name = ? AND content_hash = ?")
            .bind(name)
            .bind(content_hash)
            .fetch_one(&mut *tx)
            .await
            .map_err(|e| self.sql_error(&action, e))?;
        self.commit(tx, &action).await?;
        Ok(id)
    }

    /// In one transaction: insert each run unless a run with the same parameters (`[job]`
    /// bookkeeping and `run.threads` aside) exists in any job, list it as a run of `job_id`, and make sure the
    /// generated columns of its swept keys exist and are indexed. Returns the run ids in the
    /// order given, whether new or existing, so expanding a sweep again (or an edited copy of
    /// the job file) adds only the runs that are really new.
    #[tracing::instrument(level = "debug", skip(self, runs), fields(db = %self.path().display(), runs = runs.len()))]
    pub async fn ensure_runs(&self, job_id: i64, runs: &[NewRun]) -> Result<Vec<i64>, StoreError> {
        let columns = schema::collect(runs.iter().flat_map(|r| r.swept.iter()))?;
        let mut checked = Vec::with_capacity(runs.len());
        for run in runs {
            if let Err(e) = serde_json::from_str::<serde_json::Value>(&run.params_json) {
                return Err(StoreError::Invalid {
                    what: format!("parameters of run {}", run.run_key),
                    reason: format!("not a JSON document: {e}"),
                });
            }
            checked.push(to_i64("total_steps", run.total_steps)?);
        }
        let action = format!("recording the runs of job {job_id}");
        let mut tx = self.begin_write(&action).await?;
        schema::ensure_columns(&mut tx, self.path(), &columns).await?;
        let mut ids = Vec::with_capacity(runs.len());
        for (run, total_steps) in runs.iter().zip(checked) {
            let what = format!("recording run {} of job {job_id}", run.run_key);
            let id = match existing_run(&mut tx, &run.params_json)
                .await
                .map_err(|e| self.sql_error(&what, e))?
            {
                Some(id) => id,
                None => sqlx::query_scalar(
                    "INSERT INTO runs (job_id, run_key, params, total_steps, dt) \
                     VALUES (?, ?, ?, ?, ?) RETURNING id",
                )
                .bind(job_id)
                .bind(&run.run_key)
                .bind(&run.params_json)
                .bind(total_steps)
                .bind(run.dt)
                .fetch_one(&mut *tx)
                .await
                .map_err(|e| self.sql_error(&what, e))?,
            };
            sqlx::query("INSERT OR IGNORE INTO job_runs (job_id, run_id) VALUES (?, ?)")
                .bind(job_id)
                .bind(id)
                .execute(&mut *tx)
                .await
                .map_err(|e| self.sql_error(&what, e))?;
            ids.push(id);
        }
        self.commit(tx, &action).await?;
        Ok(ids)
    }

    /// One run; [`StoreError::NotFound`] if there is none with this id.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn run(&self, run_id: i64) -> Result<RunRow, StoreError> {
        let row = sqlx::query(&format!("{RUN_COLUMNS} WHERE r.id = ?"))
            .bind(run_id)
            .fetch_optional(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("reading run {run_id}"), e))?
            .ok_or_else(|| self.not_found(format!("run {run_id}")))?;
        self.run_row(&row)
    }

    /// The runs of a job version, ordered by id (the order of its sweep expansion), including
    /// runs it shares with other versions of the job.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn runs_of_job(&self, job_id: i64) -> Result<Vec<RunRow>, StoreError> {
        sqlx::query(&format!(
            "{RUN_COLUMNS} WHERE r.id IN (SELECT run_id FROM job_runs WHERE job_id = ?) ORDER BY r.id"
        ))
            .bind(job_id)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("reading the runs of job {job_id}"), e))?
            .iter()
            .map(|row| self.run_row(row))
            .collect()
    }

    /// Every run of every job, ordered by id.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn all_runs(&self) -> Result<Vec<RunRow>, StoreError> {
        sqlx::query(&format!("{RUN_COLUMNS} ORDER BY r.id"))
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error("reading the runs", e))?
            .iter()
            .map(|row| self.run_row(row))
            .collect()
    }

    /// Claim a run for a new attempt: status `running`, `attempts += 1`, `worker_pid` = `pid`
    /// (normally `None`: the worker records its own pid with [`Store::set_worker_pid`]), error
    /// cleared, the attempt's start time and step recorded — only if it is `queued`,
    /// `interrupted` or `running` (a stale or contested run; the worker's run lock settles who
    /// really runs it) and not cancelled. Returns the new attempt count, or `None` when the run
    /// is `done`, `failed` or cancelled by now.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn start_attempt(
        &self,
        run_id: i64,
        pid: Option<u32>,
    ) -> Result<Option<u32>, StoreError> {
        let action = format!("starting an attempt of run {run_id}");
        let attempts: Option<i64> = sqlx::query_scalar(&format!(
            "UPDATE runs SET status = 'running', attempts = attempts + 1, worker_pid = ?, \
             error = NULL, updated_at = {NOW}, started_at = coalesce(started_at, {NOW}), \
             attempt_started_at = {NOW}, attempt_start_step = step \
             WHERE id = ? AND status IN ('queued', 'interrupted', 'running') \
             AND cancelled_at IS NULL RETURNING attempts"
        ))
        .bind(pid.map(i64::from))
        .bind(run_id)
        .fetch_optional(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(&action, e))?;
        let Some(attempts) = attempts else {
            // Missing, or finished/failed/cancelled meanwhile: not claimable.
            self.run(run_id).await?;
            return Ok(None);
        };
        u32::try_from(attempts).map(Some).map_err(|_| {
            self.corrupt(
                &format!("runs.attempts of run {run_id}"),
                format!("{attempts} is out of range"),
            )
        })
    }

    /// The database's wall clock, in the format of the stored time stamps.
    pub async fn now(&self) -> Result<String, StoreError> {
        sqlx::query_scalar(&format!("SELECT {NOW}"))
            .fetch_one(&self.inner.read_pool)
            .await
            .map_err(|e| self.sql_error("reading the clock", e))
    }

    /// Record the pid of the worker process running `run_id` now (called by the worker once it
    /// holds the run's lock), so that `status` can tell a live worker from a dead one.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn set_worker_pid(&self, run_id: i64, pid: u32) -> Result<(), StoreError> {
        let done = sqlx::query("UPDATE runs SET worker_pid = ? WHERE id = ?")
            .bind(i64::from(pid))
            .bind(run_id)
            .execute(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("recording the worker of run {run_id}"), e))?;
        if done.rows_affected() == 0 {
            return Err(self.not_found(format!("run {run_id}")));
        }
        Ok(())
    }

    /// Record the build and machine of the run's current attempt (numbered by `runs.attempts`):
    /// one `attempts` row, replaced if that attempt was recorded already.
    #[tracing::instrument(level = "debug", skip(self, a), fields(db = %self.path().display()))]
    pub async fn record_attempt(
        &self,
        run_id: i64,
        a: &crate::provenance::Attempt,
    ) -> Result<(), StoreError> {
        let threads = to_i64("threads", a.threads as u64)?;
        let start_step = to_i64("start step", a.start_step)?;
        let done = sqlx::query(&format!(
            "INSERT OR REPLACE INTO attempts (run_id, attempt, started_at, start_step, version, \
             git_commit, git_dirty, exe_sha256, isa, threads, host, pid, resumed_other_build) \
             SELECT id, max(attempts, 1), {NOW}, ?, ?, ?, ?, ?, ?, ?, ?, ?, ? FROM runs WHERE id = ?"
        ))
        .bind(start_step)
        .bind(&a.build.version)
        .bind(&a.build.commit)
        .bind(a.build.dirty.map(i64::from))
        .bind(&a.build.exe_sha256)
        .bind(&a.isa)
        .bind(threads)
        .bind(&a.host)
        .bind(i64::from(a.pid))
        .bind(&a.resumed_other_build)
        .bind(run_id)
        .execute(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("recording the attempt of run {run_id}"), e))?;
        if done.rows_affected() == 0 {
            return Err(self.not_found(format!("run {run_id}")));
        }
        Ok(())
    }

    /// Every recorded attempt's run parameters (`runs.params`) with its steps and wall time
    /// (from `attempts.time_use`): what this machine measured, for estimates.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn measured_speeds(&self) -> Result<Vec<(String, u64, f64)>, StoreError> {
        let rows = sqlx::query(
            "SELECT r.params, a.time_use FROM attempts a JOIN runs r ON r.id = a.run_id \
             WHERE a.time_use IS NOT NULL",
        )
        .fetch_all(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error("reading the attempts' time use", e))?;
        let w = "an attempts row";
        let mut out = Vec::new();
        for row in &rows {
            let params: String = self.get(row, "params", w)?;
            let json: String = self.get(row, "time_use", w)?;
            if let Ok(t) = serde_json::from_str::<crate::time_use::TimeReport>(&json) {
                out.push((params, t.steps, t.wall_seconds));
            }
        }
        Ok(out)
    }

    /// Record where the current attempt's wall time went so far (`attempts.time_use`).
    #[tracing::instrument(level = "debug", skip_all, fields(db = %self.path().display(), run_id))]
    pub async fn record_time_use(
        &self,
        run_id: i64,
        report: &crate::time_use::TimeReport,
    ) -> Result<(), StoreError> {
        let json = serde_json::to_string(report).map_err(|e| {
            self.sql_error(
                format!("encoding the time use of run {run_id}"),
                sqlx::Error::Encode(Box::new(e)),
            )
        })?;
        sqlx::query(
            "UPDATE attempts SET time_use = ? WHERE run_id = ? \
             AND attempt = (SELECT max(attempts, 1) FROM runs WHERE id = ?)",
        )
        .bind(json)
        .bind(run_id)
        .bind(run_id)
        .execute(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("recording the time use of run {run_id}"), e))?;
        Ok(())
    }

    /// The recorded attempts of a run, oldest first.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn attempts(&self, run_id: i64) -> Result<Vec<AttemptRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT attempt, started_at, start_step, version, git_commit, git_dirty, exe_sha256, \
             isa, threads, host, pid, resumed_other_build, time_use FROM attempts WHERE run_id = ? \
             ORDER BY attempt",
        )
        .bind(run_id)
        .fetch_all(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("reading the attempts of run {run_id}"), e))?;
        let w = "an attempts row";
        rows.iter()
            .map(|row| {
                let what = |f: &str| format!("attempts.{f} of run {run_id}");
                Ok(AttemptRow {
                    attempt: self.to_u64(&what("attempt"), self.get(row, "attempt", w)?)?,
                    started_at: self.get(row, "started_at", w)?,
                    attempt_info: crate::provenance::Attempt {
                        build: crate::provenance::Build {
                            version: self.get(row, "version", w)?,
                            commit: self.get(row, "git_commit", w)?,
                            dirty: self
                                .get::<Option<i64>>(row, "git_dirty", w)?
                                .map(|d| d != 0),
                            exe_sha256: self.get(row, "exe_sha256", w)?,
                        },
                        isa: self.get(row, "isa", w)?,
                        threads: self.to_u64(&what("threads"), self.get(row, "threads", w)?)?
                            as usize,
                        host: self.get(row, "host", w)?,
                        pid: u32::try_from(self.get::<i64>(row, "pid", w)?).unwrap_or(0),
                        start_step: self
                            .to_u64(&what("start_step"), self.get(row, "start_step", w)?)?,
                        resumed_other_build: self.get(row, "resumed_other_build", w)?,
                    },
                    time_use: self
                        .get::<Option<String>>(row, "time_use", w)?
                        .and_then(|t| serde_json::from_str(&t).ok()),
                })
            })
            .collect()
    }

    /// Take back the attempt [`Store::start_attempt`] counted for a worker that found the run
    /// locked by another live worker and did nothing: `attempts` counts attempts that ran.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn uncount_attempt(&self, run_id: i64) -> Result<(), StoreError> {
        sqlx::query("UPDATE runs SET attempts = attempts - 1 WHERE id = ? AND attempts > 0")
            .bind(run_id)
            .execute(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("uncounting an attempt of run {run_id}"), e))?;
        Ok(())
    }

    /// Record (or clear, `None`) the batch job running a run on another host, e.g.
    /// `slurm:1234`.
    pub async fn set_launcher_job(&self, run_id: i64, job: Option<&str>) -> Result<(), StoreError> {
        let done = sqlx::query("UPDATE runs SET launcher_job = ? WHERE id = ?")
            .bind(job)
            .bind(run_id)
            .execute(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("recording the batch job of run {run_id}"), e))?;
        if done.rows_affected() == 0 {
            return Err(self.not_found(format!("run {run_id}")));
        }
        Ok(())
    }

    /// Set a run's status and error text (`None` clears the error).
    #[tracing::instrument(level = "debug", skip(self, error), fields(db = %self.path().display()))]
    pub async fn set_status(
        &self,
        run_id: i64,
        status: RunStatus,
        error: Option<&str>,
    ) -> Result<(), StoreError> {
        let action = format!("setting run {run_id} to {status}");
        // A finished run stays finished: a late message about an attempt that ended after its
        // final commit (a kill, a failed prune) must not turn `done` back into anything else.
        let done = sqlx::query(&format!(
            "UPDATE runs SET status = ?1, error = ?2, updated_at = {NOW} \
             WHERE id = ?3 AND (status <> 'done' OR ?1 = 'done')"
        ))
        .bind(status.as_str())
        .bind(error)
        .bind(run_id)
        .execute(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(&action, e))?;
        if done.rows_affected() == 0 {
            self.run(run_id).await?;
        }
        Ok(())
    }

    /// The worker of `run_id` is alive although its step has not moved (it builds its scene:
    /// prepares a sample, or waits for another run preparing the same one): `updated_at` only,
    /// which the scheduler's stall limit watches beside the step.
    pub async fn touch(&self, run_id: i64) -> Result<(), StoreError> {
        sqlx::query(&format!("UPDATE runs SET updated_at = {NOW} WHERE id = ?"))
            .bind(run_id)
            .execute(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("recording that run {run_id} is alive"), e))?;
        Ok(())
    }

    /// Progress between checkpoints: `runs.step = step`, `updated_at = now`. The scheduler reads
    /// `updated_at` to tell a live worker from a hung one.
    #[tracing::instrument(level = "trace", skip(self), fields(db = %self.path().display()))]
    pub async fn heartbeat(&self, run_id: i64, step: u64) -> Result<(), StoreError> {
        let step = to_i64("step", step)?;
        let done = sqlx::query(&format!(
            "UPDATE runs SET step = ?, updated_at = {NOW} WHERE id = ?"
        ))
        .bind(step)
        .bind(run_id)
        .execute(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("recording the progress of run {run_id}"), e))?;
        if done.rows_affected() == 0 {
            return Err(self.not_found(format!("run {run_id}")));
        }
        Ok(())
    }

    /// In one transaction: insert `samples` (plain inserts, so a sample already stored at the
    /// same step is an error and never a silent duplicate), insert the checkpoint row, set
    /// `last_checkpoint_step = step = ckpt.step` and, if `done`, status `done`. Either all of it
    /// lands or none, which is what makes a resumed run's output exactly-once.
    ///
    /// Refused up front: a sample after `ckpt.step` (it belongs to the next checkpoint), or with a
    /// non-finite value (SQLite would store NaN as NULL; a blown-up simulation is an error).
    pub async fn commit_checkpoint(
        &self,
        ckpt: &CheckpointRow,
        samples: &[Sample],
        done: bool,
    ) -> Result<(), StoreError> {
        self.commit_checkpoint_with_rows(ckpt, samples, &Tables::default(), done)
            .await
    }

    /// [`Store::commit_checkpoint`] with the snapshot rows (`profiles`, `distributions`,
    /// `envelope`) taken since the previous checkpoint and the rows the observers completed
    /// since (the avalanche catalogue among them), inserted in the same transaction (a row
    /// complete after `ckpt.step` is refused: it belongs to the next checkpoint).
    #[tracing::instrument(level = "debug", skip(self, ckpt, samples, tables), fields(db = %self.path().display(), run_id = ckpt.run_id, step = ckpt.step, samples = samples.len(), observed = tables.observed.len()))]
    pub async fn commit_checkpoint_with_rows(
        &self,
        ckpt: &CheckpointRow,
        samples: &[Sample],
        tables: &Tables,
        done: bool,
    ) -> Result<(), StoreError> {
        let run_id = ckpt.run_id;
        let step = to_i64("checkpoint step", ckpt.step)?;
        let bytes = to_i64("checkpoint size", ckpt.bytes)?;
        check_samples(run_id, ckpt.step, samples)?;
        check_tables(run_id, ckpt.step, tables)?;
        let action = format!(
            "committing the checkpoint at step {} of run {run_id}",
            ckpt.step
        );
        let mut tx = self.begin_write(&action).await?;
        for s in samples {
            insert_sample(&mut tx, run_id, s)
                .await
                .map_err(|e| self.sql_error(format!("{action} (sample at step {})", s.step), e))?;
        }
        insert_tables(&mut tx, run_id, tables).await.map_err(|e| {
            self.sql_error(format!("{action} (profiles, distributions, envelope)"), e)
        })?;
        for r in &tables.observed {
            insert_observed(&mut tx, run_id, r).await.map_err(|e| {
                self.sql_error(format!("{action} ({} row at step {})", r.table, r.step), e)
            })?;
        }
        sqlx::query(
            "INSERT INTO checkpoints (run_id, step, path, bytes, checksum, kept, build, \
             health_reference_step, health_reference_energy) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(run_id)
        .bind(step)
        .bind(&ckpt.path)
        .bind(bytes)
        .bind(&ckpt.checksum)
        .bind(i64::from(ckpt.kept))
        .bind(&ckpt.build)
        .bind(
            ckpt.health_reference
                .map(|(s, _)| to_i64("health reference step", s))
                .transpose()?,
        )
        .bind(ckpt.health_reference.map(|(_, e)| e))
        .execute(&mut *tx)
        .await
        .map_err(|e| self.sql_error(format!("{action} (checkpoint row)"), e))?;
        let updated = sqlx::query(&format!(
            "UPDATE runs SET last_checkpoint_step = ?1, step = ?1, \
             status = CASE WHEN ?2 THEN 'done' ELSE status END, updated_at = {NOW} WHERE id = ?3"
        ))
        .bind(step)
        .bind(done)
        .bind(run_id)
        .execute(&mut *tx)
        .await
        .map_err(|e| self.sql_error(format!("{action} (run progress)"), e))?;
        if updated.rows_affected() == 0 {
            // Dropping `tx` rolls everything back.
            return Err(self.not_found(format!("run {run_id}")));
        }
        self.commit(tx, &action).await
    }

    /// Record an analysis result (`polydem analyze`) in `fits`; returns its id.
    #[tracing::instrument(level = "debug", skip(self, result), fields(db = %self.path().display()))]
    pub async fn record_fit(
        &self,
        analysis: &str,
        selection: &str,
        run_id: Option<i64>,
        result: &serde_json::Value,
    ) -> Result<i64, StoreError> {
        sqlx::query_scalar(
            "INSERT INTO fits (analysis, selection, run_id, result) VALUES (?, ?, ?, ?) RETURNING id",
        )
        .bind(analysis)
        .bind(selection)
        .bind(run_id)
        .bind(result.to_string())
        .fetch_one(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("recording the {analysis} fit"), e))
    }

    /// The avalanches of a run, ordered by start step.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn avalanches(&self, run_id: i64) -> Result<Vec<Avalanche>, StoreError> {
        let rows = sqlx::query("SELECT * FROM avalanches WHERE run_id = ? ORDER BY start_step")
            .bind(run_id)
            .fetch_all(&self.inner.pool)
            .await
            .map_err(|e| self.sql_error(format!("reading the avalanches of run {run_id}"), e))?;
        rows.iter()
            .map(|row| {
                let w = "an avalanche";
                let what = |f: &str| format!("avalanches.{f} of run {run_id}");
                Ok(Avalanche {
                    start_step: self
                        .to_u64(&what("start_step"), self.get(row, "start_step", w)?)?,
                    end_step: self.to_u64(&what("end_step"), self.get(row, "end_step", w)?)?,
                    start_time: self.get(row, "start_time", w)?,
                    duration: self.get(row, "duration", w)?,
                    start_strain: self.get(row, "start_strain", w)?,
                    peak_kinetic_energy: self.get(row, "peak_kinetic_energy", w)?,
                    released_energy: self.get(row, "released_energy", w)?,
                    energy_integral: self.get(row, "energy_integral", w)?,
                    interval: self.get(row, "interval", w)?,
                    threshold: self.get(row, "threshold", w)?,
                    friction_drop: self.get(row, "friction_drop", w)?,
                    stored_energy_drop: self.get(row, "stored_energy_drop", w)?,
                    sliding_before: self.get(row, "sliding_before", w)?,
                    sliding_after: self.get(row, "sliding_after", w)?,
                    stiffness_before: self.get(row, "stiffness_before", w)?,
                })
            })
            .collect()
    }

    /// The checkpoint rows of a run, newest (highest step) first.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn checkpoints(&self, run_id: i64) -> Result<Vec<CheckpointRow>, StoreError> {
        sqlx::query(&format!(
            "{CHECKPOINT_COLUMNS} WHERE run_id = ? ORDER BY step DESC"
        ))
        .bind(run_id)
        .fetch_all(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(format!("reading the checkpoints of run {run_id}"), e))?
        .iter()
        .map(|row| self.checkpoint_row(row))
        .collect()
    }

    /// In one transaction: delete the run's samples and checkpoint rows after `step` and set
    /// `last_checkpoint_step` and `step` back to it; `None` deletes all of them and resets to
    /// NULL / 0 (a restart from scratch). Called before resuming from the checkpoint at `step`.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn discard_after(&self, run_id: i64, step: Option<u64>) -> Result<(), StoreError> {
        let step = step.map(|s| to_i64("step", s)).transpose()?;
        // Every stored step is >= 0, so -1 keeps nothing.
        let after = step.unwrap_or(-1);
        let action = match step {
            Some(s) => format!("discarding the output of run {run_id} after step {s}"),
            None => format!("discarding all output of run {run_id}"),
        };
        let mut tx = self.begin_write(&action).await?;
        let fixed = [
            ("samples", "step"),
            ("checkpoints", "step"),
            ("profiles", "step"),
            ("distributions", "step"),
            ("envelope", "step"),
        ];
        let observed = polydem_model::observer::tables().map(|t| (t.name, t.step));
        for (table, step_column) in fixed.into_iter().chain(observed) {
            sqlx::query(&format!(
                "DELETE FROM {table} WHERE run_id = ? AND {step_column} > ?"
            ))
            .bind(run_id)
            .bind(after)
            .execute(&mut *tx)
            .await
            .map_err(|e| self.sql_error(format!("{action} ({table})"), e))?;
        }
        let updated = sqlx::query(&format!(
            "UPDATE runs SET last_checkpoint_step = ?1, step = coalesce(?1, 0), \
             updated_at = {NOW} WHERE id = ?2"
        ))
        .bind(step)
        .bind(run_id)
        .execute(&mut *tx)
        .await
        .map_err(|e| self.sql_error(format!("{action} (run progress)"), e))?;
        if updated.rows_affected() == 0 {
            return Err(self.not_found(format!("run {run_id}")));
        }
        self.commit(tx, &action).await
    }

    /// Delete all but the newest `keep` checkpoint rows of a run, passing over the kept frames,
    /// and return the removed rows, newest first, so the caller can delete their files (after
    /// the rows are gone: a file without a row is harmless, a row without its file is not).
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn prune_checkpoints(
        &self,
        run_id: i64,
        keep: usize,
    ) -> Result<Vec<CheckpointRow>, StoreError> {
        let keep = i64::try_from(keep).unwrap_or(i64::MAX);
        let action = format!("pruning the checkpoints of run {run_id}");
        let mut tx = self.begin_write(&action).await?;
        let removed = sqlx::query(&format!(
            "{CHECKPOINT_COLUMNS} WHERE run_id = ? AND kept = 0 ORDER BY step DESC LIMIT -1 OFFSET ?"
        ))
        .bind(run_id)
        .bind(keep)
        .fetch_all(&mut *tx)
        .await
        .map_err(|e| self.sql_error(&action, e))?
        .iter()
        .map(|row| self.checkpoint_row(row))
        .collect::<Result<Vec<_>, _>>()?;
        if let Some(newest_removed) = removed.first() {
            let step = to_i64("step", newest_removed.step)?;
            sqlx::query("DELETE FROM checkpoints WHERE run_id = ? AND step <= ? AND kept = 0")
                .bind(run_id)
                .bind(step)
                .execute(&mut *tx)
                .await
                .map_err(|e| self.sql_error(&action, e))?;
        }
        self.commit(tx, &action).await?;
        Ok(removed)
    }

    /// The samples of a run, ordered by step, with the quantities that are not NULL.
    #[tracing::instrument(level = "debug", skip(self), fields(db = %self.path().display()))]
    pub async fn samples(&self, run_id: i64) -> Result<Vec<Sample>, StoreError> {
        let action = format!("reading the samples of run {run_id}");
        let columns: Vec<&str> = Quantity::ALL.iter().map(|q| q.column()).collect();
        let rows = sqlx::query(&format!(
            "SELECT step, {} FROM samples WHERE run_id = ? ORDER BY step",
            columns.join(", ")
        ))
        .bind(run_id)
        .fetch_all(&self.inner.pool)
        .await
        .map_err(|e| self.sql_error(&action, e))?;
        rows.iter()
            .map(|row| {
                let step: i64 = self.get(row, "step", "a sample")?;
                let mut s =
                    Sample::at(self.to_u64(&format!("samples.step of run {run_id}"), step)?);
                for q in Quantity::ALL {
                    let value = if q.is_integer() {
                        self.get::<Option<i64>>(row, q.column(), "a sample")?
                            .map(|v| v as f64)
                    } else {
                        self.get::<Option<f64>>(row, q.column(), "a sample")?
                    };
                    if let Some(v) = value {
                        s.set(q, v);
                    }
                }
                Ok(s)
            })
            .collect()
    }
}

/// Samples must lie at or before their checkpoint, hold finite values, and whole counts.
fn check_samples(run_id: i64, ckpt_step: u64, samples: &[Sample]) -> Result<(), StoreError> {
    for s in samples {
        let invalid = |reason: String| StoreError::Invalid {
            what: format!("sample at step {} of run {run_id}", s.step),
            reason,
        };
        if s.step > ckpt_step {
            return Err(invalid(format!(
                "it lies after the checkpoint at step {ckpt_step} it is committed with"
            )));
        }
        if let Some((q, value)) = s.values.iter().find(|(_, v)| !v.is_finite()) {
            return Err(invalid(format!(
                "{} is {value} (the simulation has blown up?)",
                q.column()
            )));
        }
        if let Some((q, value)) = s.values.iter().find(|(q, v)| {
            q.is_integer() && (v.fract() != 0.0 || **v < 0.0 || **v >= 2f64.powi(63))
        }) {
            return Err(invalid(format!("{} is {value}, not a count", q.column())));
        }
    }
    Ok(())
}

/// Snapshot and observer rows must be complete at or before their checkpoint and hold
/// finite values.
fn check_tables(run_id: i64, ckpt_step: u64, tables: &Tables) -> Result<(), StoreError> {
    if let Some(step) = tables.last_step().filter(|&s| s > ckpt_step) {
        return Err(StoreError::Invalid {
            what: format!("a row complete at step {step} of run {run_id}"),
            reason: format!(
                "it belongs after the checkpoint at step {ckpt_step}, with the next one"
            ),
        });
    }
    let bad = |v: f64| !v.is_finite();
    let profile = tables
        .profiles
        .iter()
        .find(|r| r.value.is_some_and(bad) || bad(r.position))
        .map(|r| (r.name.as_ref(), r.step));
    let distribution = tables
        .distributions
        .iter()
        .find(|r| bad(r.value) || bad(r.lo) || bad(r.hi))
        .map(|r| (r.name.as_ref(), r.step));
    let envelope = tables
        .envelope
        .iter()
        .find(|r| bad(r.time) || bad(r.kinetic_energy))
        .map(|r| ("envelope", r.step));
    if let Some((name, step)) = profile.or(distribution).or(envelope) {
        return Err(StoreError::Invalid {
            what: format!("{name} at step {step} of run {run_id}"),
            reason: "a value is not finite".into(),
        });
    }
    tables
        .observed
        .iter()
        .try_for_each(|r| check_observed(run_id, r))
}

/// An observer's row must belong to a registered table, fill its columns, and hold finite
/// values and integers SQLite can store.
fn check_observed(run_id: i64, r: &ObservedRow) -> Result<(), StoreError> {
    let invalid = |reason: String| StoreError::Invalid {
        what: format!("{} row at step {} of run {run_id}", r.table, r.step),
        reason,
    };
    let Some(spec) = polydem_model::observer::tables().find(|t| t.name == r.table) else {
        let known: Vec<&str> = polydem_model::observer::tables().map(|t| t.name).collect();
        return Err(invalid(format!(
            "no observer writes a table of that name; known: {}",
            known.join(", ")
        )));
    };
    if r.cells.len() != spec.columns.len() {
        return Err(invalid(format!(
            "it has {} values for the {} columns {}",
            r.cells.len(),
            spec.columns.len(),
            spec.columns.join(", ")
        )));
    }
    to_i64(spec.step, r.step)?;
    for (column, cell) in spec.columns.iter().zip(&r.cells) {
        match *cell {
            Cell::Real(Some(v)) if !v.is_finite() => {
                return Err(invalid(format!("{column} is {v}")));
            }
            Cell::Integer(Some(v)) => {
                to_i64(column, v)?;
            }
            _ => {}
        }
    }
    Ok(())
}

/// Insert the snapshot rows (values already checked).
async fn insert_tables(
    conn: &mut SqliteConnection,
    run_id: i64,
    t: &Tables,
) -> Result<(), sqlx::Error> {
    let encode = |v: u64| i64::try_from(v).map_err(|x| sqlx::Error::Encode(Box::new(x)));
    for r in &t.profiles {
        sqlx::query(
            "INSERT INTO profiles (run_id, step, strain, name, bin, position, value, count) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(run_id)
        .bind(encode(r.step)?)
        .bind(r.strain)
        .bind(r.name.as_ref())
        .bind(r.bin)
        .bind(r.position)
        .bind(r.value)
        .bind(encode(r.count)?)
        .execute(&mut *conn)
        .await?;
    }
    for r in &t.distributions {
        sqlx::query(
            "INSERT INTO distributions (run_id, step, strain, name, bin, lo, hi, value, count) \
             VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(run_id)
        .bind(encode(r.step)?)
        .bind(r.strain)
        .bind(r.name.as_ref())
        .bind(r.bin)
        .bind(r.lo)
        .bind(r.hi)
        .bind(r.value)
        .bind(encode(r.count)?)
        .execute(&mut *conn)
        .await?;
    }
    for r in &t.envelope {
        sqlx::query(
            "INSERT INTO envelope (run_id, step, time, kinetic_energy) VALUES (?, ?, ?, ?)",
        )
        .bind(run_id)
        .bind(encode(r.step)?)
        .bind(r.time)
        .bind(r.kinetic_energy)
        .execute(&mut *conn)
        .await?;
    }
    Ok(())
}

/// Insert one row of an observer's table (checked by [`check_observed`]: its table and columns
/// are those of a registered [`TableSpec`](polydem_model::table::TableSpec), never input, so splicing
/// their names into the SQL is safe).
async fn insert_observed(
    conn: &mut SqliteConnection,
    run_id: i64,
    r: &ObservedRow,
) -> Result<(), sqlx::Error> {
    let spec = polydem_model::observer::tables()
        .find(|t| t.name == r.table)
        .ok_or_else(|| sqlx::Error::Protocol(format!("no observer table {}", r.table)))?;
    let encode = |v: u64| i64::try_from(v).map_err(|x| sqlx::Error::Encode(Box::new(x)));
    let names: String = spec.columns.iter().map(|c| format!(", {c}")).collect();
    let sql = format!(
        "INSERT INTO {} (run_id, {}{names}) VALUES (?, ?{})",
        spec.name,
        spec.step,
        ", ?".repeat(spec.columns.len())
    );
    let mut q = sqlx::query(&sql).bind(run_id).bind(encode(r.step)?);
    for cell in &r.cells {
        q = match *cell {
            Cell::Integer(v) => q.bind(v.map(encode).transpose()?),
            Cell::Real(v) => q.bind(v),
        };
    }
    q.execute(conn).await.map(|_| ())
}

/// The run whose parameters, without the `[job]` bookkeeping and `run.threads` (which changes
/// the speed, never a bit of the results), are those of `params`: the same run whatever job file
/// (or version of it) asks for it.
async fn existing_run(
    conn: &mut SqliteConnection,
    params: &str,
) -> Result<Option<i64>, sqlx::Error> {
    sqlx::query_scalar(
        "SELECT id FROM runs WHERE json_remove(params, '$.job', '$.run.threads') \
         = json_remove(?, '$.job', '$.run.threads') \
         ORDER BY id LIMIT 1",
    )
    .bind(params)
    .fetch_optional(conn)
    .await
}

/// Insert one sample row by column name (values already validated by the caller). The names
/// come from [`Quantity::column`], never from input, so splicing them into the SQL is safe.
async fn insert_sample(
    conn: &mut SqliteConnection,
    run_id: i64,
    s: &Sample,
) -> Result<(), sqlx::Error> {
    // Checked by the caller; a failure here would be a bug, reported as an SQL error all the same.
    let step = i64::try_from(s.step).map_err(|e| sqlx::Error::Encode(Box::new(e)))?;
    let names: Vec<&str> = s.values.keys().map(|q| q.column()).collect();
    let sql = format!(
        "INSERT INTO samples (run_id, step{}) VALUES (?, ?{})",
        names.iter().map(|n| format!(", {n}")).collect::<String>(),
        ", ?".repeat(names.len())
    );
    let mut q = sqlx::query(&sql).bind(run_id).bind(step);
    for (quantity, &value) in &s.values {
        q = if quantity.is_integer() {
            q.bind(value as i64)
        } else {
            q.bind(value)
        };
    }
    q.execute(conn).await.map(|_| ())
}
