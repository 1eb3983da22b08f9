//! A worker process runs one run: restore from the newest valid checkpoint (or build the scene),
//! step, sample, checkpoint; stop gracefully on SIGTERM/SIGINT.
//!
//! Exactly-once output: samples are buffered in memory and committed in one transaction with the
//! checkpoint row they lead up to. A crash loses at most the uncommitted tail, which the resumed
//! run recomputes bitwise identically; resuming from an older checkpoint (the newest being
//! corrupt) first deletes the rows committed after it.

use crate::checkpoint::{self, CheckpointError};
use crate::job::schema::RunSpec;
use crate::remote;
use crate::store::{CheckpointRow, RunRow, RunStatus, Store};
use crate::time_use::{Activity, TimeReport, TimeUse};
use anyhow::{bail, Context};
use polydem_engine::measure::{HealthError, Monitor};
use polydem_engine::scene::timestep_info;
use polydem_model::experiment::BuildError;
use polydem_model::quantity::Sample;
use polydem_model::run_state::RunState;
use polydem_model::table::Tables;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Exit status of a worker stopped by a signal after checkpointing.
pub const EXIT_INTERRUPTED: i32 = 3;
/// Exit status of a worker that found its run locked by another live worker: it did nothing.
pub const EXIT_BUSY: i32 = 4;
/// Exit status of a worker whose run failed its health check (blew up): the run is `failed`
/// with the reason in its error text, its last good checkpoint kept. Retrying would blow up
/// again at the same step, so the scheduler does not.
pub const EXIT_BLOWN_UP: i32 = 5;
/// Exit status of a worker that refused to run because it is another build than its scheduler,
/// or than the build that wrote the checkpoint it would resume (without the user's leave). It
/// changed nothing; the scheduler stops starting workers and says what to do.
pub const EXIT_BUILD: i32 = 6;
/// Exit status of a worker whose run failed for a reason another attempt cannot change (its
/// checkpoint is of another format, or does not decode with this build): the run is `failed`
/// with the reason, nothing discarded, and the scheduler does not retry it.
pub const EXIT_PERMANENT: i32 = 7;

/// A failure that retrying cannot mend; the worker exits with [`EXIT_PERMANENT`].
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Permanent(String);

/// Checkpoints kept per run (the newest and its predecessor, the fallback).
const KEEP_CHECKPOINTS: usize = 2;
const HEARTBEAT: Duration = Duration::from_secs(1);

/// `polydem worker`
#[derive(Debug, clap::Args)]
pub struct WorkerArgs {
    /// Database.
    #[arg(long)]
    pub db: PathBuf,
    /// Run id.
    #[arg(long)]
    pub run: i64,
    /// Threads of the contact stage (results are bitwise the same for every count).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// A worker on another host (a batch system's node): never open the database; take the run
    /// from its folder (`run.json`, `restore.json`) and leave the checkpoints' rows there as
    /// bundles for the scheduler to ingest.
    #[arg(long)]
    pub remote: bool,
}

/// Entry point of `polydem worker`.
pub fn main(args: &WorkerArgs) -> anyhow::Result<()> {
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("(no message)");
        let place = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        tracing::error!("worker panicked: {msg}{place}");
    }));
    let stop = Arc::new(AtomicBool::new(false));
    // SIGUSR1 is what a batch system sends ahead of a time limit (`sbatch --signal`).
    for sig in [
        signal_hook::consts::SIGTERM,
        signal_hook::consts::SIGINT,
        signal_hook::consts::SIGUSR1,
    ] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing signal handlers")?;
    }
    let dir = checkpoint::run_dir(&args.db, args.run);
    let sink: Box<dyn Sink> = if args.remote {
        Box::new(RemoteSink {
            db: args.db.clone(),
            dir: dir.clone(),
        })
    } else {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .context("starting the worker's runtime")?;
        let store = rt
            .block_on(Store::open(&args.db))
            .with_context(|| format!("opening {}", args.db.display()))?;
        Box::new(DbSink {
            rt,
            store,
            run_id: args.run,
        })
    };
    if let Err(e) = crate::provenance::check_scheduler_build() {
        tracing::error!(run = args.run, "{e}");
        std::process::exit(EXIT_BUILD);
    }
    let run = sink.run()?;
    let Some(_lock) = checkpoint::lock_run(&dir)? else {
        tracing::warn!(
            run = run.id,
            "another worker holds this run's lock; leaving it alone"
        );
        std::process::exit(EXIT_BUSY);
    };
    sink.started()?;
    let (mut cores, threads) = claim_cores(run.id, args.threads);
    match work(sink.as_ref(), &run, &dir, &stop, threads, cores.as_mut()) {
        Ok(Outcome::Done) => Ok(()),
        Ok(Outcome::Interrupted) => {
            sink.set_status(RunStatus::Interrupted, None)?;
            tracing::info!(run = run.id, "interrupted after a checkpoint");
            std::process::exit(EXIT_INTERRUPTED);
        }
        Ok(Outcome::OtherBuild(text)) => {
            tracing::error!(run = run.id, "{text}");
            std::process::exit(EXIT_BUILD);
        }
        Ok(Outcome::BlownUp(text)) => {
            sink.set_status(RunStatus::Failed, Some(&text))?;
            tracing::error!(run = run.id, "{text}");
            std::process::exit(EXIT_BLOWN_UP);
        }
        Err(e) => {
            let text = format!("{e:#}");
            let _ = sink.set_status(RunStatus::Failed, Some(&text));
            if e.downcast_ref::<Permanent>().is_some() {
                tracing::error!(run = run.id, "{text}");
                std::process::exit(EXIT_PERMANENT);
            }
            Err(e)
        }
    }
}

/// Where a worker's results go: the catalogue itself ([`DbSink`]), or, for a worker on another
/// host, files in the run's folder that the scheduler ingests ([`RemoteSink`], see
/// [`crate::remote`]). The worker's loop is the same for both.
trait Sink: Sync {
    /// The run to work on.
    fn run(&self) -> anyhow::Result<RunRow>;
    /// This process now runs the run (it holds the run's lock).
    fn started(&self) -> anyhow::Result<()>;
    /// Record the build, machine and start of this attempt.
    fn attempt(&self, attempt: &crate::provenance::Attempt) -> anyhow::Result<()>;
    /// The checkpoints to restore from, newest first.
    fn checkpoints(&self) -> anyhow::Result<Vec<CheckpointRow>>;
    /// Drop the rows after `step` (all rows for `None`): the run restarts from there.
    fn discard_after(&self, step: Option<u64>) -> anyhow::Result<()>;
    /// Commit a checkpoint (its file written) with what was taken since the previous one.
    fn commit(
        &self,
        row: &CheckpointRow,
        samples: &[Sample],
        tables: &Tables,
        done: bool,
    ) -> anyhow::Result<()>;
    /// Forget all but the newest `keep` checkpoints (and kept frames); their files may go.
    fn prune(&self, keep: usize) -> anyhow::Result<Vec<CheckpointRow>>;
    /// The worker is alive at `step`.
    fn heartbeat(&self, step: u64) -> anyhow::Result<()>;
    /// The worker is alive, its step unchanged: it builds its scene.
    fn alive(&self) -> anyhow::Result<()>;
    /// Where the attempt's wall time went so far.
    fn time_use(&self, report: &TimeReport) -> anyhow::Result<()>;
    /// The run ended, or stopped, this way.
    fn set_status(&self, status: RunStatus, error: Option<&str>) -> anyhow::Result<()>;
    /// The database the run belongs to (its preparation store is beside it).
    fn db(&self) -> &Path;
    /// Whether the worker knows every committed checkpoint, so that a checkpoint file none of
    /// them names is a stray to delete. A remote worker knows only its restore points; the
    /// older checkpoints and the kept frames are the catalogue's.
    fn owns_files(&self) -> bool;
}

/// A worker on the database's host: it commits to the catalogue itself.
struct DbSink {
    rt: tokio::runtime::Runtime,
    store: Store,
    run_id: i64,
}

impl Sink for DbSink {
    fn run(&self) -> anyhow::Result<RunRow> {
        Ok(self.rt.block_on(self.store.run(self.run_id))?)
    }
    fn started(&self) -> anyhow::Result<()> {
        Ok(self
            .rt
            .block_on(self.store.set_worker_pid(self.run_id, std::process::id()))?)
    }
    fn attempt(&self, attempt: &crate::provenance::Attempt) -> anyhow::Result<()> {
        Ok(self
            .rt
            .block_on(self.store.record_attempt(self.run_id, attempt))?)
    }
    fn checkpoints(&self) -> anyhow::Result<Vec<CheckpointRow>> {
        Ok(self.rt.block_on(self.store.checkpoints(self.run_id))?)
    }
    fn discard_after(&self, step: Option<u64>) -> anyhow::Result<()> {
        Ok(self
            .rt
            .block_on(self.store.discard_after(self.run_id, step))?)
    }
    fn commit(
        &self,
        row: &CheckpointRow,
        samples: &[Sample],
        tables: &Tables,
        done: bool,
    ) -> anyhow::Result<()> {
        Ok(self.rt.block_on(
            self.store
                .commit_checkpoint_with_rows(row, samples, tables, done),
        )?)
    }
    fn prune(&self, keep: usize) -> anyhow::Result<Vec<CheckpointRow>> {
        Ok(self
            .rt
            .block_on(self.store.prune_checkpoints(self.run_id, keep))?)
    }
    fn heartbeat(&self, step: u64) -> anyhow::Result<()> {
        Ok(self.rt.block_on(self.store.heartbeat(self.run_id, step))?)
    }
    fn alive(&self) -> anyhow::Result<()> {
        Ok(self.rt.block_on(self.store.touch(self.run_id))?)
    }
    fn time_use(&self, report: &TimeReport) -> anyhow::Result<()> {
        Ok(self
            .rt
            .block_on(self.store.record_time_use(self.run_id, report))?)
    }
    fn set_status(&self, status: RunStatus, error: Option<&str>) -> anyhow::Result<()> {
        Ok(self
            .rt
            .block_on(self.store.set_status(self.run_id, status, error))?)
    }
    fn db(&self) -> &Path {
        self.store.path()
    }
    fn owns_files(&self) -> bool {
        true
    }
}

/// A worker on another host: it never opens the database; the scheduler hands the run over
/// in the run's folder and ingests the bundles it writes there.
struct RemoteSink {
    db: std::path::PathBuf,
    dir: std::path::PathBuf,
}

impl Sink for RemoteSink {
    fn run(&self) -> anyhow::Result<RunRow> {
        Ok(remote::read_run(&self.dir)?)
    }
    fn started(&self) -> anyhow::Result<()> {
        Ok(())
    }
    fn attempt(&self, attempt: &crate::provenance::Attempt) -> anyhow::Result<()> {
        Ok(remote::write_attempt(&self.dir, attempt)?)
    }
    fn checkpoints(&self) -> anyhow::Result<Vec<CheckpointRow>> {
        Ok(remote::restore_points(&self.dir)?)
    }
    fn discard_after(&self, _step: Option<u64>) -> anyhow::Result<()> {
        // The ingestion drops rows the catalogue already holds: a restart from an earlier
        // checkpoint recomputes them bitwise identically.
        Ok(())
    }
    fn commit(
        &self,
        row: &CheckpointRow,
        samples: &[Sample],
        tables: &Tables,
        done: bool,
    ) -> anyhow::Result<()> {
        let bundle = remote::Bundle {
            row: row.clone(),
            samples: samples.to_vec(),
            tables: tables.clone(),
            done,
        };
        remote::write_bundle(&self.dir, &bundle)?;
        remote::write_progress(&self.dir, row.step)?;
        Ok(())
    }
    fn prune(&self, _keep: usize) -> anyhow::Result<Vec<CheckpointRow>> {
        // The scheduler prunes when it ingests: only it knows what is committed.
        Ok(Vec::new())
    }
    fn heartbeat(&self, step: u64) -> anyhow::Result<()> {
        Ok(remote::write_progress(&self.dir, step)?)
    }
    fn alive(&self) -> anyhow::Result<()> {
        // A batch system's job has no stall limit: its queue is not a stalled worker.
        Ok(())
    }
    fn time_use(&self, _report: &TimeReport) -> anyhow::Result<()> {
        // The worker's log says it when the attempt ends; the bundles do not carry it.
        Ok(())
    }
    fn set_status(&self, status: RunStatus, error: Option<&str>) -> anyhow::Result<()> {
        if status == RunStatus::Done {
            return Ok(());
        }
        let outcome = remote::Outcome {
            status,
            error: error.map(str::to_string),
        };
        Ok(remote::write_outcome(&self.dir, &outcome)?)
    }
    fn db(&self) -> &Path {
        &self.db
    }
    fn owns_files(&self) -> bool {
        false
    }
}

enum Outcome {
    Done,
    Interrupted,
    /// The health check failed; the text says where, what and what to change.
    BlownUp(String),
    /// The checkpoint to resume is another build's (see [`EXIT_BUILD`]).
    OtherBuild(String),
}

/// Everything one run needs per step, resolved once.
struct Plan {
    total: u64,
    sample_every: u64,
    checkpoint_every: Option<u64>,
    checkpoint_after: Option<Duration>,
    frames_every: Option<u64>,
}

impl Plan {
    /// Whether the state at `step` is a frame to keep.
    fn frame(&self, step: u64) -> bool {
        self.frames_every.is_some_and(|n| step % n == 0)
    }
}

impl Plan {
    fn new(spec: &RunSpec, run: &RunRow) -> anyhow::Result<Self> {
        Ok(Self {
            total: run.total_steps,
            sample_every: spec
                .sample_interval()
                .with_context(|| format!("run {}: the sample interval", run.id))?,
            checkpoint_every: spec.run.checkpoint_every,
            checkpoint_after: spec
                .run
                .checkpoint_minutes
                .map(|m| Duration::from_secs_f64(m * 60.0)),
            frames_every: spec.run.frames_every,
        })
    }
}

/// Test hook: `POLYDEM_FAULT_PANIC_AT_STEP=N` panics when the run reaches step N, optionally only
/// for `POLYDEM_FAULT_RUN=id` and only while the attempt count is at most
/// `POLYDEM_FAULT_ATTEMPTS`.
fn fault_step(run: &RunRow) -> Option<u64> {
    let var = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<u64>().ok());
    let step = var("POLYDEM_FAULT_PANIC_AT_STEP")?;
    if var("POLYDEM_FAULT_RUN").is_some_and(|r| r != run.id as u64) {
        return None;
    }
    if var("POLYDEM_FAULT_ATTEMPTS").is_some_and(|a| u64::from(run.attempts) > a) {
        return None;
    }
    Some(step)
}

/// The machine's cores for `wanted` step threads, claimed against every other polydem worker
/// of this user ([`crate::cores`]), and the threads to step on. Results do not depend on the
/// count, so a worker that finds cores taken steps on fewer, and says so.
fn claim_cores(run: i64, wanted: usize) -> (Option<crate::cores::Claim>, usize) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let dir = crate::cores::claims_dir();
    match crate::cores::claim(&dir, cores, wanted) {
        Ok(claim) => {
            let threads = claim.threads().min(wanted.max(1));
            if threads < wanted {
                tracing::warn!(
                    run,
                    "{} of the machine's {cores} cores are held by other polydem workers (claims \
                     in {}): stepping on {threads} thread(s) instead of {wanted}; the results \
                     are the same",
                    cores - claim.held(),
                    dir.display()
                );
            }
            (Some(claim), threads)
        }
        Err(e) => {
            tracing::warn!(
                run,
                "cannot claim cores in {}: {e}; stepping on {wanted} thread(s) without \
                 knowing what other polydem workers use",
                dir.display()
            );
            (None, wanted)
        }
    }
}

/// Run the run to its end, a stop, a blow-up or an error. The step loop is kept in one piece on
/// purpose: the order of step, health check, sample, table rows, commit and stop within it is
/// what makes a resumed run repeat an uninterrupted one bitwise, and it reads in that order.
fn work(
    sink: &dyn Sink,
    run: &RunRow,
    dir: &Path,
    stop: &AtomicBool,
    threads: usize,
    mut cores: Option<&mut crate::cores::Claim>,
) -> anyhow::Result<Outcome> {
    let spec = run.spec()?;
    let plan = Plan::new(&spec, run)?;
    let build = crate::provenance::this_build()?;
    let (mut state, resumed_other_build, reference) = match restore(sink, run, &spec, dir, build)? {
        Restored::State(state, other, reference) => (*state, other, reference),
        Restored::OtherBuild(text) => return Ok(Outcome::OtherBuild(text)),
        Restored::Unhealthy(text) => return Ok(Outcome::BlownUp(text)),
    };
    state
        .world
        .set_threads(threads)
        .with_context(|| format!("run {}: --threads {threads}", run.id))?;
    sink.attempt(&crate::provenance::Attempt {
        build: build.clone(),
        isa: state.world.instruction_set().name().into(),
        threads,
        host: crate::provenance::host(),
        pid: std::process::id(),
        start_step: state.world.step_count(),
        resumed_other_build,
    })?;
    if state.world.step_count() >= plan.total || state.finished() {
        // The final checkpoint is committed: the run is done whatever its status says.
        sink.set_status(RunStatus::Done, None)?;
        return Ok(Outcome::Done);
    }
    let fault = fault_step(run);
    let mut pending: Vec<Sample> = Vec::new();
    let mut tables = Tables::default();
    let mut health = Monitor::resume(spec.run_health_limits(plan.total), reference);
    let mut time = TimeUse::start();
    if state.world.step_count() == 0 {
        tracing::info!(run = run.id, "{}", timestep_info(&state.world));
        pending.push(state.sample());
        if plan.frame(0) {
            commit(
                sink,
                run,
                dir,
                &state,
                (&mut pending, &mut tables),
                (false, true, health.reference()),
                &mut time,
            )?;
        }
    }
    tracing::info!(
        run = run.id,
        step = state.world.step_count(),
        total = plan.total,
        "running"
    );
    let mut last_checkpoint = Instant::now();
    let mut last_beat = Instant::now();
    while state.world.step_count() < plan.total {
        time.step(&mut state);
        let step = state.world.step_count();
        let end = step == plan.total || state.finished();
        if fault == Some(step) {
            panic!("injected fault at step {step} (POLYDEM_FAULT_PANIC_AT_STEP)");
        }
        let sampling = step % plan.sample_every == 0 || end;
        let stopping = stop.load(Ordering::Relaxed);
        let frame = plan.frame(step);
        let due = frame
            || plan.checkpoint_every.is_some_and(|n| step % n == 0)
            || plan
                .checkpoint_after
                .is_some_and(|d| last_checkpoint.elapsed() >= d)
            || end
            || stopping;
        if sampling || due || health.step_check_due(step) {
            // Whatever a commit stores has passed a full check; the samples in between skip
            // the overlap pass, which costs about a step.
            let full = due || Monitor::overlap_due(step, plan.sample_every);
            let check = |health: &mut Monitor| {
                if full {
                    health.check(&state.world)
                } else {
                    health.check_without_overlap(&state.world)
                }
            };
            if let Err(e) = time.time(Activity::Health, || check(&mut health)) {
                tracing::info!(run = run.id, "time: {}", time.report());
                return Ok(Outcome::BlownUp(blown_up(run, &spec, &e, sink, "")?));
            }
        }
        if sampling {
            let row = time.time(Activity::Sampling, || state.sample());
            pending.push(row);
        }
        tables.append(&mut state.drain_tables());
        if due {
            commit(
                sink,
                run,
                dir,
                &state,
                (&mut pending, &mut tables),
                (end, frame, health.reference()),
                &mut time,
            )?;
            last_checkpoint = Instant::now();
            if end || stopping {
                tracing::info!(run = run.id, "time: {}", time.report());
            }
            if end {
                if state.finished() {
                    tracing::info!(run = run.id, step, "the experiment reached its end");
                    spec.scene
                        .experiment()
                        .finish(&state.world, &spec.common(), &build_context(sink))
                        .with_context(|| format!("run {}: after its end", run.id))?;
                }
                return Ok(Outcome::Done);
            }
            if stopping {
                return Ok(Outcome::Interrupted);
            }
        } else if last_beat.elapsed() >= HEARTBEAT {
            time.time(Activity::Commits, || sink.heartbeat(step))?;
            if let Some(threads) = cores.as_deref_mut().and_then(|c| c.rebalance()) {
                // The thread count never changes the trajectory, only its speed.
                tracing::warn!(
                    run = run.id,
                    step,
                    "the machine's cores were shared again among the polydem workers: stepping \
                     on {threads} thread(s) from here"
                );
                state
                    .world
                    .set_threads(threads)
                    .with_context(|| format!("run {}: {threads} threads", run.id))?;
            }
            last_beat = Instant::now();
        }
    }
    Ok(Outcome::Done)
}

/// The error text of a run that failed its health check: the engine's finding and advice, the
/// job keys that set Δt and the thresholds, and the checkpoint kept; `stage` says where, when
/// not in the run's own steps.
fn blown_up(
    run: &RunRow,
    spec: &RunSpec,
    e: &HealthError,
    sink: &dyn Sink,
    stage: &str,
) -> anyhow::Result<String> {
    let dt_key = if spec.numerics.dt.is_some() {
        "numerics.dt"
    } else {
        "numerics.dt_over_tc"
    };
    let threshold = match e {
        HealthError::NonFinite { .. } | HealthError::Escaped { .. } => String::new(),
        HealthError::Overlap { .. } => " (the limit is numerics.max_overlap_fraction)".to_string(),
        HealthError::EnergyGrowth { .. } => {
            " (the limit is numerics.max_energy_growth)".to_string()
        }
        HealthError::StepDependent { .. } => {
            " (the limit is numerics.max_step_error; numerics.step_check_every = 0 turns the check off)".to_string()
        }
    };
    let kept = match sink.checkpoints()?.first() {
        Some(c) => format!("the last good checkpoint, step {}, is kept", c.step),
        None => "no checkpoint had been written".to_string(),
    };
    let what = match e {
        HealthError::StepDependent { .. } => "its Δt is too large",
        _ => "the simulation blew up",
    };
    Ok(format!(
        "run {}: {what}{stage}: {e}; set {dt_key} accordingly, or check the material{threshold}; {kept}",
        run.id
    ))
}

fn commit(
    sink: &dyn Sink,
    run: &RunRow,
    dir: &Path,
    state: &RunState,
    (pending, tables): (&mut Vec<Sample>, &mut Tables),
    (done, kept, health_reference): (bool, bool, Option<(u64, f64)>),
    time: &mut TimeUse,
) -> anyhow::Result<()> {
    let step = state.world.step_count();
    let written = time.time(Activity::CheckpointFiles, || -> anyhow::Result<_> {
        let payload = state
            .save()
            .with_context(|| format!("run {}: encoding the run state", run.id))?;
        checkpoint::write(dir, step, &payload)
            .with_context(|| format!("run {}: writing a checkpoint", run.id))
    })?;
    let row = CheckpointRow {
        run_id: run.id,
        step,
        path: checkpoint::file_name(step),
        bytes: written.bytes,
        checksum: written.checksum,
        kept,
        build: Some(crate::provenance::this_build()?.exe_sha256.clone()),
        health_reference,
    };
    time.time(Activity::Commits, || -> anyhow::Result<()> {
        sink.commit(&row, pending, tables, done)?;
        for old in sink.prune(KEEP_CHECKPOINTS)? {
            let _ = std::fs::remove_file(dir.join(&old.path));
        }
        Ok(())
    })?;
    pending.clear();
    tables.clear();
    let report = time.report();
    time.time(Activity::Commits, || sink.time_use(&report))
}

/// The newest checkpoint that reads back valid, else a fresh run state; rows after the restored
/// step are discarded so that nothing is counted twice. Only a damaged or missing file is passed
/// over; any other failure to read one stops the attempt with nothing changed.
fn restore(
    sink: &dyn Sink,
    run: &RunRow,
    spec: &RunSpec,
    dir: &Path,
    build: &crate::provenance::Build,
) -> anyhow::Result<Restored> {
    let experiment = spec.scene.experiment();
    let observers = || {
        spec.observers()
            .map_err(|e| anyhow::anyhow!("run {}: {e}", run.id))
    };
    let rows = sink.checkpoints()?;
    if sink.owns_files() {
        remove_strays(dir, &rows);
    }
    let mut missing = 0;
    for (k, row) in rows.iter().enumerate() {
        let path = dir.join(&row.path);
        match checkpoint::read_recorded(&path, &row.checksum) {
            Ok(saved) if saved.world.step_count() == row.step => {
                let other = match other_build(run, row, build) {
                    Ok(other) => other,
                    Err(text) => return Ok(Restored::OtherBuild(text)),
                };
                let state = RunState::restore(saved, experiment, observers()?).with_context(|| {
                    format!(
                        "run {}: checkpoint {} does not fit the run's parameters; nothing was discarded",
                        run.id,
                        path.display()
                    )
                })?;
                if k > 0 {
                    tracing::warn!(
                        run = run.id,
                        step = row.step,
                        "resuming from the previous checkpoint; rows after it are discarded"
                    );
                    sink.discard_after(Some(row.step))?;
                }
                tracing::info!(
                    run = run.id,
                    step = row.step,
                    "resumed from {}",
                    path.display()
                );
                return Ok(Restored::State(
                    Box::new(state),
                    other,
                    row.health_reference,
                ));
            }
            Ok(saved) => tracing::warn!(
                run = run.id,
                "checkpoint {} holds step {} instead of {}; falling back to the previous one",
                path.display(),
                saved.world.step_count(),
                row.step
            ),
            Err(e) if e.is_damage() => {
                missing += usize::from(e.is_missing());
                tracing::warn!(
                    run = run.id,
                    "checkpoint unusable, falling back to the previous one: {e}"
                );
            }
            Err(e @ (CheckpointError::Version { .. } | CheckpointError::State { .. })) => {
                // The file is intact and another attempt of this build reads it the same way.
                let discarded = if matches!(e, CheckpointError::Version { .. }) {
                    ""
                } else {
                    "; nothing was discarded (is this the polydem that wrote it?)"
                };
                return Err(Permanent(format!(
                    "run {}: cannot use checkpoint {}: {e}{discarded}",
                    run.id,
                    path.display()
                ))
                .into());
            }
            Err(e) => bail!(
                "run {}: cannot use checkpoint {}: {e}; nothing was discarded",
                run.id,
                path.display()
            ),
        }
    }
    if !rows.is_empty() && missing == rows.len() {
        // Not one file is there: the folder is elsewhere (the database was copied or moved
        // without it), and restarting would delete output that a checkpoint still backs.
        bail!(
            "run {}: none of its {} recorded checkpoint files is in {}; nothing was discarded. \
             Put the database's .runs folder back beside it, or restart the run from step 0 \
             with polydem run JOB --recompute",
            run.id,
            rows.len(),
            dir.display()
        );
    }
    if !rows.is_empty() {
        tracing::warn!(
            run = run.id,
            "no usable checkpoint: restarting the run from step 0"
        );
    }
    sink.discard_after(None)?;
    let observers = observers()?;
    let built = alive_while(sink, ALIVE_EVERY, || {
        RunState::start(experiment, &spec.common(), &build_context(sink), observers)
    });
    let state = match built {
        Ok(state) => state,
        Err(BuildError::Unhealthy(e)) => {
            return Ok(Restored::Unhealthy(blown_up(
                run,
                spec,
                &e,
                sink,
                " while preparing its sample",
            )?));
        }
        Err(e) => bail!("run {}: building the scene: {e}", run.id),
    };
    Ok(Restored::State(Box::new(state), None, None))
}

/// What [`restore`] found.
enum Restored {
    /// The state to continue, the build of the checkpoint it came from where that is another
    /// build (allowed by the user), and the blow-up check's energy reference at it.
    State(Box<RunState>, Option<String>, Option<(u64, f64)>),
    /// The newest usable checkpoint was written by another build and the user did not allow
    /// continuing it with this one: why, and what to do.
    OtherBuild(String),
    /// Building the scene stepped through a state that failed its health check (a
    /// preparation inside the experiment): the run's error text.
    Unhealthy(String),
}

/// Whether resuming `row` continues another build's trajectory: `Ok(None)` for the same build,
/// `Ok(Some(that build))` where the user allowed it, `Err(message)` where not.
fn other_build(
    run: &RunRow,
    row: &CheckpointRow,
    build: &crate::provenance::Build,
) -> Result<Option<String>, String> {
    if row.build.as_deref() == Some(build.exe_sha256.as_str()) {
        return Ok(None);
    }
    let theirs = row.build.clone().unwrap_or_else(|| "unknown".into());
    if crate::provenance::build_change_allowed() {
        tracing::warn!(
            run = run.id,
            "resuming the checkpoint at step {} of build {theirs} with {} (allowed by \
             --allow-build-change; recorded in the attempts table)",
            row.step,
            build.describe()
        );
        return Ok(Some(theirs));
    }
    let written = match &row.build {
        Some(h) => format!(
            "by the build with executable sha256 {}",
            &h[..h.len().min(12)]
        ),
        None => "before polydem recorded builds".into(),
    };
    Err(format!(
        "run {}: its checkpoint at step {} was written {written}, and this is {}; nothing was \
         run or changed. Continuing it would join two builds' trajectories in one run: resume \
         with the build that wrote it, or pass --allow-build-change to polydem run or resume \
         to continue with this one (the attempt records it)",
        run.id,
        row.step,
        build.describe()
    ))
}

/// How often a worker building its scene says it is alive.
pub const ALIVE_EVERY: std::time::Duration = std::time::Duration::from_secs(2);

/// `build()` (a scene's build: a sample's preparation, or the wait for another run preparing
/// the same sample, which can take longer than the scheduler's stall limit) while a thread
/// tells the scheduler every `every` that this worker is alive.
fn alive_while<T>(sink: &dyn Sink, every: std::time::Duration, build: impl FnOnce() -> T) -> T {
    let (stop, stopped) = std::sync::mpsc::channel::<()>();
    std::thread::scope(|s| {
        s.spawn(move || {
            while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) = stopped.recv_timeout(every)
            {
                if let Err(e) = sink.alive() {
                    tracing::warn!("could not record that the worker is alive: {e:#}");
                }
            }
        });
        let out = build();
        drop(stop);
        out
    })
}

/// Where this database's runs build their worlds: its preparation store.
fn build_context(sink: &dyn Sink) -> polydem_model::experiment::BuildContext {
    polydem_model::experiment::BuildContext {
        samples: Some(std::sync::Arc::new(
            crate::prepared::PreparedSamples::of_database(sink.db()),
        )),
    }
}

/// Delete checkpoint files (and temporaries) that no committed row names: leftovers of a crash
/// between writing a file and committing its row. Only the lock holder calls this.
fn remove_strays(dir: &Path, rows: &[CheckpointRow]) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if checkpoint::is_checkpoint_file(&name) && !rows.iter().any(|r| r.path == name) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A sink that only counts the times it was told the worker is alive.
    #[derive(Default)]
    struct Counting(AtomicUsize);

    impl Sink for Counting {
        fn run(&self) -> anyhow::Result<RunRow> {
            unreachable!()
        }
        fn started(&self) -> anyhow::Result<()> {
            unreachable!()
        }
        fn attempt(&self, _: &crate::provenance::Attempt) -> anyhow::Result<()> {
            unreachable!()
        }
        fn checkpoints(&self) -> anyhow::Result<Vec<CheckpointRow>> {
            unreachable!()
        }
        fn discard_after(&self, _: Option<u64>) -> anyhow::Result<()> {
            unreachable!()
        }
        fn commit(
            &self,
            _: &CheckpointRow,
            _: &[Sample],
            _: &Tables,
            _: bool,
        ) -> anyhow::Result<()> {
            unreachable!()
        }
        fn prune(&self, _: usize) -> anyhow::Result<Vec<CheckpointRow>> {
            unreachable!()
        }
        fn heartbeat(&self, _: u64) -> anyhow::Result<()> {
            unreachable!()
        }
        fn alive(&self) -> anyhow::Result<()> {
            self.0.fetch_add(1, Ordering::SeqCst);
            Ok(())
        }
        fn time_use(&self, _: &TimeReport) -> anyhow::Result<()> {
            unreachable!()
        }
        fn set_status(&self, _: RunStatus, _: Option<&str>) -> anyhow::Result<()> {
            unreachable!()
        }
        fn db(&self) -> &Path {
            unreachable!()
        }
        fn owns_files(&self) -> bool {
            unreachable!()
        }
    }

    #[test]
    fn a_long_build_keeps_saying_the_worker_is_alive_and_a_short_one_returns_at_once() {
        let sink = Counting::default();
        let every = std::time::Duration::from_millis(20);
        let out = alive_while(&sink, every, || {
            std::thread::sleep(every * 10);
            7
        });
        assert_eq!(out, 7);
        let n = sink.0.load(Ordering::SeqCst);
        assert!((5..=10).contains(&n), "{n} signs of life over 10 intervals");
        // The thread stops with the build: no sign after it, and no wait for the interval.
        let started = std::time::Instant::now();
        alive_while(&sink, std::time::Duration::from_secs(60), || ());
        assert!(started.elapsed() < std::time::Duration::from_secs(5));
        std::thread::sleep(every * 3);
        assert_eq!(sink.0.load(Ordering::SeqCst), n);
    }
}
