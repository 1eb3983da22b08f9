//! The scheduler: one owner loop that runs a queue of runs on up to N worker processes.
//!
//! # Design
//! All scheduling state — the queue, the active workers, per-run failure counts — lives in one
//! `Session` owned by the loop of [`run_with`]. The scheduler decides what runs; a
//! [`Launcher`] starts, watches and stops the workers ([`local::LocalLauncher`]: processes on
//! this machine) and hands each worker's exit (status and the tail of its stderr) back to the
//! loop as a [`Message`]. The loop also wakes on a ticker (progress from the catalogue, stall
//! detection) and on SIGINT/SIGTERM/SIGHUP.
//!
//! - A worker that exits 0 has committed its final checkpoint with status `done`.
//! - A worker that exits with [`crate::worker::EXIT_INTERRUPTED`] checkpointed and marked itself
//!   `interrupted`.
//! - Anything else (panic, error, SIGKILL, a stall the loop killed) is a failure: the run is
//!   queued again and resumes from its last checkpoint, until it has failed `max_attempts` times
//!   in this session; then it is `failed` with the worker's last error lines.
//! - On SIGINT/SIGTERM/SIGHUP the loop forwards SIGTERM to every worker, waits up to the grace
//!   period for them to checkpoint and exit (a second signal cuts the wait short), SIGKILLs the
//!   rest and returns; unfinished runs are left `interrupted`, queued ones `queued`.
//! - A worker that exits with [`crate::worker::EXIT_BLOWN_UP`] found its run blown up and marked
//!   it `failed` with the reason; it is not retried (it would blow up again at the same step).
//! - A worker that exits with [`crate::worker::EXIT_BUSY`] found its run locked by another live
//!   worker (a second scheduler on the same database) and did nothing; the run is left alone.
//!
//! Workers die with the scheduler (parent-death signal), so a run left `running` by a scheduler
//! that was killed is stale and is resumed by the next one. Who may run a run is decided by the
//! worker's exclusive lock on the run's folder, not by pids (which a reboot reuses): claims in
//! the catalogue only skip runs that are `done` or `failed`.

pub mod launcher;
pub mod local;
pub mod progress;
pub mod slurm;

pub use launcher::{BatchSystem, Launcher};

use crate::store::{RunRow, RunStatus, Store};
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::time::{Duration, Instant};
use tokio::signal::unix::{signal, Signal, SignalKind};
use tokio::sync::mpsc;

/// Every batch system a launcher can submit to.
pub const BATCH_SYSTEMS: &[BatchSystem] = &[slurm::BATCH];

/// One run's batch job: the system and the job's id in it.
#[derive(Debug, Clone, Copy)]
pub struct BatchJob<'a> {
    /// The system that runs it.
    pub system: &'static BatchSystem,
    /// Its id there.
    pub id: &'a str,
}

impl<'a> BatchJob<'a> {
    /// The batch job recorded in a run's `launcher_job`, if a known system runs it.
    pub fn of(launcher_job: Option<&'a str>) -> Option<Self> {
        let (prefix, id) = launcher_job?.split_once(':')?;
        let system = BATCH_SYSTEMS.iter().find(|s| s.prefix == prefix)?;
        Some(Self { system, id })
    }

    /// Its state as the system lists it; `None` once it has ended.
    pub async fn state(&self) -> Option<String> {
        (self.system.state)(self.id).await
    }

    /// Ask it to checkpoint and stop.
    pub async fn stop(&self) {
        (self.system.stop)(self.id).await
    }
}

impl std::fmt::Display for BatchJob<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.system.prefix, self.id)
    }
}

/// What the loop hears from its launcher.
#[derive(Debug)]
pub enum Message {
    /// A worker ended.
    Exited {
        /// Its run.
        run_id: i64,
        /// Exit code, if it exited normally.
        code: Option<i32>,
        /// Signal that killed it, if any.
        signal: Option<i32>,
        /// Last lines of its stderr.
        stderr_tail: String,
    },
}

/// How to run workers.
#[derive(Debug, Clone)]
pub struct Config {
    /// The database.
    pub db: PathBuf,
    /// Workers at once.
    pub workers: usize,
    /// Cores to divide between the workers' threads (default: the machine's).
    pub cores: usize,
    /// Runs whose thread count is pinned (`[run] threads`, `--threads`), by run id; the others
    /// get [`threads_for`]'s share of the free cores. A pin never takes more than the free cores
    /// ([`threads_for`]).
    pub pinned_threads: BTreeMap<i64, usize>,
    /// Let workers resume checkpoints written by another build (`--allow-build-change`).
    pub allow_build_change: bool,
    /// The program the local launcher starts as `PROGRAM worker --db DB --run ID` (normally
    /// this binary).
    pub program: PathBuf,
    /// Time a worker gets to checkpoint and exit after a stop.
    pub grace: Duration,
    /// A worker whose progress does not change for this long, and which does not say it is
    /// alive meanwhile (as it does while it prepares a sample), is killed and retried.
    pub stall: Duration,
    /// Wait before the first retry of a failed run; doubled for each further failure, at most
    /// [`MAX_RETRY_DELAY`] (a read-only database or a full disk does not burn every attempt at
    /// once).
    pub retry_delay: Duration,
}

/// Longest wait between two attempts of a failing run.
pub const MAX_RETRY_DELAY: Duration = Duration::from_secs(60);

impl Config {
    /// Defaults for `db`: this binary, 60 s grace, 10 min stall limit, retries after 1 s, 2 s, 4 s, …
    pub fn new(db: PathBuf, workers: usize) -> std::io::Result<Self> {
        Ok(Self {
            db,
            workers: workers.max(1),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            pinned_threads: BTreeMap::new(),
            allow_build_change: false,
            program: std::env::current_exe()?,
            grace: Duration::from_secs(60),
            stall: Duration::from_secs(600),
            retry_delay: Duration::from_secs(1),
        })
    }
}

/// What happened to the runs of one session.
#[derive(Debug, Default, Clone)]
pub struct Summary {
    /// Runs that finished.
    pub done: Vec<i64>,
    /// Runs that exhausted their attempts.
    pub failed: Vec<i64>,
    /// Runs left interrupted (signal).
    pub interrupted: Vec<i64>,
    /// Whether the session was stopped by a signal.
    pub stopped: bool,
    /// Why a worker refused to run as another build (its scheduler's, or its checkpoint's);
    /// no further worker was started after it.
    pub refused: Option<String>,
}

struct Active {
    last_step: u64,
    /// The run's `updated_at` when last seen: a worker building its scene (a long preparation)
    /// keeps it moving while its step stays.
    last_seen: Option<String>,
    last_change: Instant,
    threads: usize,
}

/// Threads for a worker started now: the cores not busy with running workers, shared equally
/// by the workers about to start (`starting`, this one included), at least one; or, for a run
/// whose count is `pinned`, that count, but never more than the free cores less one for each
/// other worker about to start. So the workers' threads never exceed the cores (unless there are more workers than cores), and a run
/// started alone, e.g. the last long run of a sweep, gets every free core.
pub fn threads_for(cores: usize, busy: usize, starting: usize, pinned: Option<usize>) -> usize {
    let free = cores.saturating_sub(busy);
    match pinned {
        Some(p) => p.min(free.saturating_sub(starting.max(1) - 1)).max(1),
        None => (free / starting.max(1)).max(1),
    }
}

/// Runs that a new session should (re)start: queued, interrupted, running (stale, or contested:
/// the worker's run lock lets only one process run it), and failed ones when `retry_failed`;
/// never a cancelled one.
pub fn runnable(runs: &[RunRow], retry_failed: bool) -> Vec<RunRow> {
    runs.iter()
        .filter(|r| r.cancelled_at.is_none()) // `polydem cancel`: never again until --undo
        .filter(|r| match r.status {
            RunStatus::Queued | RunStatus::Interrupted | RunStatus::Running => true,
            RunStatus::Failed => retry_failed,
            RunStatus::Done => false,
        })
        .cloned()
        .collect()
}

/// Run `runs` to completion (or until a signal) on local worker processes, `max_attempts`
/// failures per run.
pub async fn run(
    store: Store,
    runs: Vec<RunRow>,
    max_attempts: impl Fn(&RunRow) -> u32,
    mut cfg: Config,
) -> anyhow::Result<Summary> {
    let mut launcher = launcher(LauncherChoice::Local, &store, &mut cfg, runs.len());
    run_with(store, runs, max_attempts, &cfg, launcher.as_mut()).await
}

/// Which launcher a session's workers go through (`polydem run --launcher`).
#[derive(Debug, Clone, PartialEq)]
pub enum LauncherChoice {
    /// Worker processes on this machine.
    Local,
    /// One Slurm job per run, configured by the job's `[launcher]` table.
    Slurm(crate::job::schema::LauncherSection),
}

/// The launcher of `choice` for a session of `runs` runs, with `cfg` set as its workers need:
/// a batch system queues every run, so it is handed them all at once, and a job waiting in its
/// queue is not a stalled worker.
pub fn launcher(
    choice: LauncherChoice,
    store: &Store,
    cfg: &mut Config,
    runs: usize,
) -> Box<dyn Launcher> {
    match choice {
        LauncherChoice::Local => Box::new(local::LocalLauncher::new(cfg)),
        LauncherChoice::Slurm(section) => {
            cfg.workers = runs.max(1);
            cfg.stall = Duration::MAX;
            Box::new(slurm::SlurmLauncher::new(
                store.clone(),
                cfg.program.clone(),
                section,
                Duration::from_millis(500),
                crate::provenance::worker_env(cfg.allow_build_change),
            ))
        }
    }
}

/// Run `runs` to completion (or until a signal) on the workers of `launcher`.
pub async fn run_with(
    store: Store,
    runs: Vec<RunRow>,
    max_attempts: impl Fn(&RunRow) -> u32,
    cfg: &Config,
    launcher: &mut dyn Launcher,
) -> anyhow::Result<Summary> {
    let (tx, mut rx) = mpsc::unbounded_channel::<Message>();
    let mut signals = Signals::new()?;
    let mut session = Session::new(store, runs, max_attempts, cfg, launcher);
    let mut ticker = tokio::time::interval(Duration::from_millis(500));
    loop {
        session.fill(&tx).await?;
        if session.active.is_empty() && session.queue.is_empty() {
            break;
        }
        tokio::select! {
            Some(msg) = rx.recv() => session.exited(msg).await?,
            _ = ticker.tick() => session.tick().await?,
            _ = signals.recv() => session.summary.stopped = true,
        }
        if session.summary.stopped {
            session.shut_down(&mut rx, &mut signals).await?;
            break;
        }
    }
    session.progress.clear();
    Ok(session.summary)
}

/// The first line of a worker's failure, which names the reason (the rest is in `runs.error`).
fn first_line(text: &str) -> &str {
    text.lines().next().unwrap_or(text)
}

/// What a signal number means, for error texts.
fn signal_name(signal: i32) -> String {
    match nix::sys::signal::Signal::try_from(signal) {
        Ok(nix::sys::signal::Signal::SIGXFSZ) => "SIGXFSZ: the file size limit was exceeded".into(),
        Ok(nix::sys::signal::Signal::SIGKILL) => {
            "SIGKILL: killed, e.g. by the kernel's out-of-memory killer or kill -9".into()
        }
        Ok(nix::sys::signal::Signal::SIGSEGV) => "SIGSEGV: invalid memory access".into(),
        Ok(nix::sys::signal::Signal::SIGBUS) => {
            "SIGBUS: bus error, e.g. a file truncated under a mapping".into()
        }
        Ok(s) => s.as_str().to_string(),
        Err(_) => "unknown signal".into(),
    }
}

/// SIGINT, SIGTERM and SIGHUP as one stream.
struct Signals {
    int: Signal,
    term: Signal,
    hup: Signal,
}

impl Signals {
    fn new() -> std::io::Result<Self> {
        Ok(Self {
            int: signal(SignalKind::interrupt())?,
            term: signal(SignalKind::terminate())?,
            hup: signal(SignalKind::hangup())?,
        })
    }

    async fn recv(&mut self) {
        tokio::select! {
            _ = self.int.recv() => {}
            _ = self.term.recv() => {}
            _ = self.hup.recv() => {}
        }
    }
}

/// The state of one scheduling session, owned by its loop.
struct Session<'a> {
    store: Store,
    cfg: &'a Config,
    launcher: &'a mut dyn Launcher,
    queue: VecDeque<RunRow>,
    limits: BTreeMap<i64, u32>,
    failures: BTreeMap<i64, u32>,
    /// Earliest start of a failed run's next attempt.
    retry_at: BTreeMap<i64, Instant>,
    active: BTreeMap<i64, Active>,
    summary: Summary,
    progress: progress::Progress,
}

impl<'a> Session<'a> {
    fn new(
        store: Store,
        runs: Vec<RunRow>,
        max_attempts: impl Fn(&RunRow) -> u32,
        cfg: &'a Config,
        launcher: &'a mut dyn Launcher,
    ) -> Self {
        let limits = runs
            .iter()
            .map(|r| (r.id, max_attempts(r).max(1)))
            .collect();
        Self {
            store,
            cfg,
            launcher,
            progress: progress::Progress::new(runs.clone()),
            queue: runs.into(),
            limits,
            failures: BTreeMap::new(),
            retry_at: BTreeMap::new(),
            active: BTreeMap::new(),
            summary: Summary::default(),
        }
    }

    /// Start queued runs (whose retry time has come) until every worker slot is busy.
    async fn fill(&mut self, tx: &mpsc::UnboundedSender<Message>) -> anyhow::Result<()> {
        let now = Instant::now();
        let mut waiting = VecDeque::new();
        while self.active.len() < self.cfg.workers {
            let Some(r) = self.queue.pop_front() else {
                break;
            };
            if self.retry_at.get(&r.id).is_some_and(|&t| t > now) {
                waiting.push_back(r);
                continue;
            }
            // A run whose lock a live worker holds (of another scheduler, perhaps reaching the
            // database by another path) is left alone without claiming it, so that its
            // attempts and worker are not overwritten.
            if self.launcher.leaves_locked_runs() {
                let dir = crate::checkpoint::run_dir(&self.cfg.db, r.id);
                // Taken and dropped at once: only whether it was free matters.
                if crate::checkpoint::lock_run(&dir)?.is_none() {
                    tracing::warn!(
                        run = r.id,
                        "run {} is being run by another worker; leaving it",
                        r.id
                    );
                    continue;
                }
            }
            match self.store.start_attempt(r.id, None).await {
                Ok(Some(_)) => {}
                // Finished, failed or cancelled meanwhile (another scheduler, `polydem cancel`),
                // or forgotten (`polydem forget`): not ours to run.
                Ok(None) | Err(crate::store::StoreError::NotFound { .. }) => continue,
                Err(e) => return Err(e.into()),
            }
            let busy: usize = self.active.values().map(|a| a.threads).sum();
            let free_slots = self.cfg.workers - self.active.len();
            let starting = free_slots.min(self.queue.len() + 1);
            let pinned = self.cfg.pinned_threads.get(&r.id).copied();
            let threads = threads_for(self.cfg.cores, busy, starting, pinned);
            self.launcher.launch(r.id, threads, tx.clone())?;
            self.progress.started(r.id);
            self.active.insert(
                r.id,
                Active {
                    last_step: r.step,
                    last_seen: r.updated_at.clone(),
                    last_change: Instant::now(),
                    threads,
                },
            );
        }
        for r in waiting.into_iter().rev() {
            self.queue.push_front(r);
        }
        Ok(())
    }

    /// A worker ended: done, busy elsewhere, interrupted, or failed (retried up to its limit).
    async fn exited(&mut self, msg: Message) -> anyhow::Result<()> {
        let Message::Exited {
            run_id,
            code,
            signal,
            stderr_tail,
        } = msg;
        self.active.remove(&run_id);
        self.launcher.forget(run_id);
        let row = self.store.run(run_id).await?;
        if row.status == RunStatus::Done && code == Some(0) {
            self.summary.done.push(run_id);
            self.progress.finished(&row);
        } else if code == Some(crate::worker::EXIT_BUSY) {
            self.store.uncount_attempt(run_id).await?;
            tracing::warn!(
                run = run_id,
                "run {run_id} is being run by another worker; leaving it"
            );
            self.progress.finished(&row);
        } else if code == Some(crate::worker::EXIT_BUILD) {
            // Not the run's fault and nothing was run: the run waits, uncounted, for a worker
            // of the right build, and no other worker of this build is started.
            self.store.uncount_attempt(run_id).await?;
            let text = stderr_tail.trim();
            self.store
                .set_status(run_id, RunStatus::Interrupted, Some(text))
                .await?;
            tracing::error!(run = run_id, "the worker refused to run: {text}");
            self.summary.interrupted.push(run_id);
            self.summary.refused.get_or_insert_with(|| text.to_owned());
            self.queue.clear();
            self.progress.finished(&self.store.run(run_id).await?);
        } else if code == Some(crate::worker::EXIT_INTERRUPTED) {
            self.summary.interrupted.push(run_id);
            self.progress.finished(&row);
        } else if matches!(
            code,
            Some(crate::worker::EXIT_BLOWN_UP | crate::worker::EXIT_PERMANENT)
        ) && row.status == RunStatus::Failed
        {
            tracing::error!(
                run = run_id,
                "{}",
                row.error.as_deref().unwrap_or("the run failed")
            );
            self.summary.failed.push(run_id);
            self.progress.finished(&row);
        } else {
            self.failed(run_id, code, signal, &stderr_tail).await?;
        }
        Ok(())
    }

    async fn failed(
        &mut self,
        run_id: i64,
        code: Option<i32>,
        signal: Option<i32>,
        stderr_tail: &str,
    ) -> anyhow::Result<()> {
        let n = self.failures.entry(run_id).or_insert(0);
        *n += 1;
        let n = *n;
        let why = match (code, signal) {
            (_, Some(s)) => format!("worker killed by signal {s} ({})", signal_name(s)),
            (Some(0), _) => "worker exited with status 0 without finishing the run".to_string(),
            (Some(c), _) => format!("worker exited with status {c}"),
            _ => "worker ended".to_string(),
        };
        let text = if stderr_tail.trim().is_empty() {
            why.clone()
        } else {
            format!("{why}: {}", stderr_tail.trim())
        };
        let limit = self.limits.get(&run_id).copied().unwrap_or(1);
        if n < limit {
            let delay = self
                .cfg
                .retry_delay
                .saturating_mul(1 << (n - 1).min(16))
                .min(MAX_RETRY_DELAY);
            tracing::warn!(
                run = run_id,
                attempt = n,
                limit,
                "{}; retrying from the last checkpoint in {delay:?}",
                first_line(&text)
            );
            self.retry_at.insert(run_id, Instant::now() + delay);
            self.store
                .set_status(run_id, RunStatus::Queued, Some(&text))
                .await?;
            self.queue.push_back(self.store.run(run_id).await?);
        } else {
            tracing::error!(
                run = run_id,
                "{}; giving up after {n} failed attempts",
                first_line(&text)
            );
            self.store
                .set_status(run_id, RunStatus::Failed, Some(&text))
                .await?;
            self.summary.failed.push(run_id);
            self.progress.finished(&self.store.run(run_id).await?);
        }
        Ok(())
    }

    /// Progress of the active runs; kill a worker whose step has not moved, and which has not
    /// said it is alive, for the stall time.
    async fn tick(&mut self) -> anyhow::Result<()> {
        for (id, a) in self.active.iter_mut() {
            let row = self.store.run(*id).await?;
            self.progress.update(&row);
            if row.step != a.last_step || row.updated_at != a.last_seen {
                a.last_step = row.step;
                a.last_seen = row.updated_at.clone();
                a.last_change = Instant::now();
            } else if a.last_change.elapsed() > self.cfg.stall {
                tracing::error!(
                    run = id,
                    "no progress for {:?}: killing the worker",
                    self.cfg.stall
                );
                self.launcher.kill(*id);
                a.last_change = Instant::now();
            }
        }
        Ok(())
    }

    /// Stop every worker: ask them to checkpoint, wait up to the grace period (a second signal
    /// cuts it short), kill the rest. Unfinished runs are left `interrupted`, queued ones
    /// `queued`.
    async fn shut_down(
        &mut self,
        rx: &mut mpsc::UnboundedReceiver<Message>,
        signals: &mut Signals,
    ) -> anyhow::Result<()> {
        tracing::warn!(
            "stopping: asking {} worker(s) to checkpoint and exit",
            self.active.len()
        );
        for id in self.active.keys() {
            self.launcher.stop(*id);
        }
        let deadline = tokio::time::Instant::now() + self.cfg.grace;
        while !self.active.is_empty() {
            let msg = tokio::select! {
                m = tokio::time::timeout_at(deadline, rx.recv()) => m.ok(),
                _ = signals.recv() => None,
            };
            match msg {
                Some(Some(Message::Exited { run_id, .. })) => {
                    self.active.remove(&run_id);
                    self.launcher.forget(run_id);
                    let row = self.store.run(run_id).await?;
                    if row.status == RunStatus::Done {
                        self.summary.done.push(run_id);
                    } else {
                        self.store
                            .set_status(run_id, RunStatus::Interrupted, None)
                            .await?;
                        self.summary.interrupted.push(run_id);
                    }
                }
                Some(None) => break,
                None => {
                    // Grace expired, or a second signal: stop now. The runs resume from their
                    // last checkpoints.
                    let ids: Vec<i64> = self.active.keys().copied().collect();
                    for id in ids {
                        tracing::error!(run = id, "stopping the worker without a final checkpoint");
                        self.launcher.kill(id);
                        self.store
                            .set_status(id, RunStatus::Interrupted, None)
                            .await?;
                        self.summary.interrupted.push(id);
                    }
                    break;
                }
            }
        }
        for r in std::mem::take(&mut self.queue) {
            self.store.set_status(r.id, RunStatus::Queued, None).await?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod thread_tests {
    use super::threads_for;

    #[test]
    fn cores_are_shared_and_never_oversubscribed() {
        // Two cores, a sweep on two workers: one thread each.
        assert_eq!(threads_for(2, 0, 2, None), 1);
        assert_eq!(threads_for(2, 1, 1, None), 1);
        // The last run alone gets both cores; on 8 cores three starting workers get 2 each.
        assert_eq!(threads_for(2, 0, 1, None), 2);
        assert_eq!(threads_for(8, 0, 3, None), 2);
        assert_eq!(threads_for(8, 6, 1, None), 2);
        // More workers than cores: one thread each, never zero.
        assert_eq!(threads_for(2, 2, 1, None), 1);
        assert_eq!(threads_for(1, 0, 4, None), 1);
        for cores in 1..=16 {
            for starting in 1..=cores {
                assert!(starting * threads_for(cores, 0, starting, None) <= cores);
            }
        }
    }

    #[test]
    fn pinned_counts_are_kept_within_the_free_cores() {
        // A pin within the free cores is taken as it is, whatever the others' share would be.
        assert_eq!(threads_for(8, 0, 4, Some(3)), 3);
        assert_eq!(threads_for(2, 0, 1, Some(1)), 1);
        // … but leaves a core to each other worker about to start.
        assert_eq!(threads_for(2, 0, 2, Some(2)), 1);
        assert_eq!(threads_for(8, 0, 3, Some(8)), 6);
        // A pin beyond the free cores gets the free cores, at least one.
        assert_eq!(threads_for(2, 0, 1, Some(16)), 2);
        assert_eq!(threads_for(8, 6, 1, Some(4)), 2);
        assert_eq!(threads_for(2, 2, 1, Some(2)), 1);
        // Starting workers one after another, pinned or not, never oversubscribes the cores
        // while there are fewer workers than cores.
        for cores in 1..=12 {
            for pin in 1..=cores + 2 {
                for workers in 1..=cores {
                    let mut busy = 0;
                    for w in 0..workers {
                        let pinned = (w % 2 == 0).then_some(pin);
                        busy += threads_for(cores, busy, workers - w, pinned);
                    }
                    assert!(
                        busy <= cores.max(workers),
                        "{cores} cores, {workers} workers, pin {pin}: {busy} threads"
                    );
                }
            }
        }
    }
}
