//! The rows the store reads and writes, as plain Rust values.

use super::StoreError;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// A run to insert with [`Store::ensure_runs`](super::Store::ensure_runs): one point of a job's
/// sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct NewRun {
    /// Canonical JSON of the swept values (e.g. `{"lambda":2.3,"seed":1}`); unique within a job,
    /// so expanding the same sweep again finds the existing runs.
    pub run_key: String,
    /// The fully expanded parameters of the run, as a JSON document.
    pub params_json: String,
    /// The swept keys, each of which becomes an indexed column `p_<column>` of `runs`.
    pub swept: Vec<SweptKey>,
    /// Steps the run takes from start to finish (progress is `step / total_steps`).
    pub total_steps: u64,
    /// The run's time step Δt (s).
    pub dt: f64,
}

/// A swept parameter exposed as the generated column `p_<column>` of `runs`, so that
/// `SELECT … FROM runs WHERE p_lambda = 2.3` works and is indexed.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct SweptKey {
    /// Column name without the `p_` prefix: `[a-z][a-z0-9_]*`.
    pub column: String,
    /// Where the value sits in the run's parameters: `$.` followed by dot-separated keys of
    /// `[A-Za-z0-9_]`, e.g. `$.lambda` or `$.sample.lambda`.
    pub json_path: String,
}

/// Lifecycle of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RunStatus {
    /// Waiting for a worker.
    Queued,
    /// A worker is (or was, until it died) running it.
    Running,
    /// Finished; all its samples are committed.
    Done,
    /// Gave up after an error or after the attempt limit; `error` says why.
    Failed,
    /// Stopped on SIGINT/SIGTERM after a checkpoint; resumable.
    Interrupted,
}

impl RunStatus {
    /// Every status, in lifecycle order.
    pub const ALL: [RunStatus; 5] = [
        RunStatus::Queued,
        RunStatus::Running,
        RunStatus::Done,
        RunStatus::Failed,
        RunStatus::Interrupted,
    ];

    /// The spelling stored in `runs.status` (and printed by `polydem status`).
    pub fn as_str(self) -> &'static str {
        match self {
            RunStatus::Queued => "queued",
            RunStatus::Running => "running",
            RunStatus::Done => "done",
            RunStatus::Failed => "failed",
            RunStatus::Interrupted => "interrupted",
        }
    }

    /// Whether the run still has work to do (anything but done or failed).
    pub fn is_unfinished(self) -> bool {
        !matches!(self, RunStatus::Done | RunStatus::Failed)
    }
}

impl fmt::Display for RunStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for RunStatus {
    type Err = StoreError;

    /// Parse the stored spelling; anything else is [`StoreError::Invalid`].
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RunStatus::ALL
            .into_iter()
            .find(|status| status.as_str() == s)
            .ok_or_else(|| StoreError::Invalid {
                what: format!("run status {s:?}"),
                reason: "expected queued, running, done, failed or interrupted".into(),
            })
    }
}

/// A run as stored, with the name of its job.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct RunRow {
    /// Run id (`runs.id`).
    pub id: i64,
    /// Its job (`jobs.id`).
    pub job_id: i64,
    /// The job's name.
    pub job_name: String,
    /// Canonical JSON of the swept values.
    pub run_key: String,
    /// Fully expanded parameters (JSON).
    pub params_json: String,
    /// Where the run is in its lifecycle.
    pub status: RunStatus,
    /// Attempts started so far.
    pub attempts: u32,
    /// Steps from start to finish.
    pub total_steps: u64,
    /// Progress: the step reached (by the last heartbeat or checkpoint).
    pub step: u64,
    /// Step of the newest committed checkpoint, if any.
    pub last_checkpoint_step: Option<u64>,
    /// Error text of the last failure.
    pub error: Option<String>,
    /// Process id of the worker of the latest attempt (recorded by the worker itself).
    pub worker_pid: Option<u32>,
    /// Wall clock of the latest change (ISO 8601, UTC).
    pub updated_at: Option<String>,
    /// The run's time step Δt (s); `None` for runs recorded before it was stored.
    pub dt: Option<f64>,
    /// Wall clock of the run's first start (ISO 8601, UTC).
    pub started_at: Option<String>,
    /// Wall clock of the latest attempt's start.
    pub attempt_started_at: Option<String>,
    /// Step the latest attempt started from.
    pub attempt_start_step: Option<u64>,
    /// When `polydem cancel` cancelled the run (ISO 8601, UTC); `None` unless cancelled. A
    /// cancelled run is never started again until `polydem cancel --undo` clears it.
    pub cancelled_at: Option<String>,
    /// The batch job running the run on another host, as `launcher:id` (e.g. `slurm:1234`);
    /// `None` for local workers.
    pub launcher_job: Option<String>,
}

impl RunRow {
    /// Progress as a fraction in [0, 1] (`step / total_steps`; a run of zero steps counts as
    /// complete once done).
    pub fn progress(&self) -> f64 {
        if self.total_steps == 0 {
            return if self.status == RunStatus::Done {
                1.0
            } else {
                0.0
            };
        }
        // Steps are far below 2^53 in practice; the ratio needs no more precision than f64 has.
        (self.step as f64 / self.total_steps as f64).clamp(0.0, 1.0)
    }
}

/// A checkpoint file of a run, as recorded in `checkpoints`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct CheckpointRow {
    /// The run.
    pub run_id: i64,
    /// Step the snapshot was taken at.
    pub step: u64,
    /// Where the file is (as the caller gave it; normally relative to the database's folder).
    pub path: String,
    /// File size.
    pub bytes: u64,
    /// Checksum of the file contents, as the checkpoint module writes it.
    pub checksum: String,
    /// A frame the job asked to keep (`run.frames_every`): never pruned.
    pub kept: bool,
    /// SHA-256 of the executable that wrote it; `None` for a checkpoint from before builds
    /// were recorded.
    #[serde(default)]
    pub build: Option<String>,
    /// The blow-up check's energy reference (step, J) at this checkpoint, restored with it.
    #[serde(default)]
    pub health_reference: Option<(u64, f64)>,
}

/// The settings of a writable connection as SQLite reports them (see
/// [`Store::settings`](super::Store::settings)); for diagnostics and tests.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ConnectionSettings {
    /// `PRAGMA journal_mode` (`wal` for a store opened writable).
    pub journal_mode: String,
    /// `PRAGMA synchronous` (0 OFF, 1 NORMAL, 2 FULL, 3 EXTRA).
    pub synchronous: i64,
    /// `PRAGMA foreign_keys`.
    pub foreign_keys: bool,
    /// `PRAGMA busy_timeout`, in milliseconds.
    pub busy_timeout_ms: i64,
    /// `PRAGMA query_only`.
    pub query_only: bool,
}

/// One attempt of a run as `attempts` records it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttemptRow {
    /// Its number (1 for the first).
    pub attempt: u64,
    /// When it started (ISO 8601, UTC).
    pub started_at: String,
    /// Its build, machine and start.
    #[serde(flatten)]
    pub attempt_info: crate::provenance::Attempt,
    /// Where its wall time went, as of its last commit.
    pub time_use: Option<crate::time_use::TimeReport>,
}

impl AttemptRow {
    /// `2026-12-23T21:45:04.931Z from step 0; polydem 0.1.0, commit …, executable sha256 …;
    /// avx2, 1 thread(s), host vm, pid 6850`, and the other build it continued, if any: one line
    /// for `status --run` and `export`.
    pub fn describe(&self) -> String {
        let i = &self.attempt_info;
        let mut text = format!(
            "{} from step {}; {}; {}, {} thread(s), host {}, pid {}",
            self.started_at,
            i.start_step,
            i.build.describe(),
            i.isa,
            i.threads,
            i.host.replace(['\n', '\r'], " "),
            i.pid
        );
        if let Some(other) = &i.resumed_other_build {
            text.push_str(&format!(
                "; continued a checkpoint of build {} (--allow-build-change)",
                &other[..other.len().min(12)]
            ));
        }
        text
    }
}
