//! The seam between deciding what to run and running it: a [`Launcher`] starts, watches and
//! stops the workers of the runs the scheduler hands it, and reports each worker's end as a
//! [`Message`]. The scheduler never sees a pid or a host.
//!
//! [`super::local::LocalLauncher`] starts worker processes on this machine. A launcher whose
//! workers run elsewhere (a batch system's nodes) implements the same three calls; how its
//! workers' rows reach the database exactly once is described in ARCHITECTURE.md.

use super::Message;
use tokio::sync::mpsc::UnboundedSender;

/// Starts, watches and stops workers, one per run.
pub trait Launcher {
    /// Start a worker for `run_id` stepping on `threads` threads. When it ends, however it
    /// ends, the launcher sends one [`Message::Exited`] for it on `events`.
    fn launch(
        &mut self,
        run_id: i64,
        threads: usize,
        events: UnboundedSender<Message>,
    ) -> anyhow::Result<()>;

    /// Ask the worker of `run_id` to checkpoint and exit (graceful stop).
    fn stop(&mut self, run_id: i64);

    /// End the worker of `run_id` now, without a final checkpoint (a stall, or the grace
    /// period ran out). It still reports its end.
    fn kill(&mut self, run_id: i64);

    /// The worker of `run_id` has been reported ended; forget it.
    fn forget(&mut self, run_id: i64);

    /// Whether a run whose lock another process holds is another scheduler's to run, so that
    /// this one leaves it without claiming it. True for workers on this machine; a batch
    /// launcher says false, because the holder may be its own job from an earlier session,
    /// which it attaches to.
    fn leaves_locked_runs(&self) -> bool {
        true
    }
}

/// A future the batch-system calls return.
pub type BatchFuture<'a, T> = std::pin::Pin<Box<dyn std::future::Future<Output = T> + Send + 'a>>;

/// A batch system whose jobs run runs on other hosts. Its launcher records each run's job in
/// `runs.launcher_job` as `PREFIX:ID`; `polydem status` and `polydem cancel` find the system by
/// that prefix and ask it, never naming one themselves.
#[derive(Debug, Clone, Copy)]
pub struct BatchSystem {
    /// The prefix of `runs.launcher_job`, e.g. `slurm`.
    pub prefix: &'static str,
    /// Its name in messages, e.g. `Slurm`.
    pub name: &'static str,
    /// The job's state (`PENDING`, `RUNNING`, …), `None` once the system no longer lists it.
    pub state: for<'a> fn(&'a str) -> BatchFuture<'a, Option<String>>,
    /// Ask the job's worker to checkpoint and exit (or withdraw a job still waiting).
    pub stop: for<'a> fn(&'a str) -> BatchFuture<'a, ()>,
}

impl BatchSystem {
    /// How its launcher records `job` in `runs.launcher_job`.
    pub fn record(&self, job: &str) -> String {
        format!("{}:{job}", self.prefix)
    }
}
