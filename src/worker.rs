//! A worker process runs one run: restore from the newest valid checkpoint (or build the scene),
//! step, sample, checkpoint; stop gracefully on SIGTERM/SIGINT.
//!
//! Exactly-once output: samples are buffered in memory and committed in one transaction with the
//! checkpoint row they lead up to. A crash loses at most the uncommitted tail, which the resumed
//! run recomputes bitwise identically; resuming from an older checkpoint (the newest being
//! corrupt) first deletes the rows committed after it.

use crate::checkpoint;
use crate::cli::WorkerArgs;
use crate::event::Avalanche;
use crate::job::schema::RunSpec;
use crate::quantity::Sample;
use crate::run_state::RunState;
use crate::store::{CheckpointRow, RunRow, RunStatus, Store};
use crate::table::Tables;
use anyhow::{bail, Context};
use polydem_engine::measure::{HealthError, Monitor};
use polydem_engine::scene::timestep_info;
use std::path::Path;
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
/// Checkpoints kept per run (the newest and its predecessor, the fallback).
const KEEP_CHECKPOINTS: usize = 2;
const HEARTBEAT: Duration = Duration::from_secs(1);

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
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing signal handlers")?;
    }
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the worker's runtime")?;
    let store = rt
        .block_on(Store::open(&args.db))
        .with_context(|| format!("opening {}", args.db.display()))?;
    let run = rt.block_on(store.run(args.run))?;
    let dir = checkpoint::run_dir(&args.db, run.id);
    let Some(_lock) = checkpoint::lock_run(&dir)? else {
        tracing::warn!(
            run = run.id,
            "another worker holds this run's lock; leaving it alone"
        );
        std::process::exit(EXIT_BUSY);
    };
    rt.block_on(store.set_worker_pid(run.id, std::process::id()))?;
    match work(&rt, &store, &run, &dir, &stop, args.threads) {
        Ok(Outcome::Done) => Ok(()),
        Ok(Outcome::Interrupted) => {
            rt.block_on(store.set_status(run.id, RunStatus::Interrupted, None))?;
            tracing::info!(run = run.id, "interrupted after a checkpoint");
            std::process::exit(EXIT_INTERRUPTED);
        }
        Ok(Outcome::BlownUp(text)) => {
            rt.block_on(store.set_status(run.id, RunStatus::Failed, Some(&text)))?;
            tracing::error!(run = run.id, "{text}");
            std::process::exit(EXIT_BLOWN_UP);
        }
        Err(e) => {
            let text = format!("{e:#}");
            let _ = rt.block_on(store.set_status(run.id, RunStatus::Failed, Some(&text)));
            Err(e)
        }
    }
}

enum Outcome {
    Done,
    Interrupted,
    /// The health check failed; the text says where, what and what to change.
    BlownUp(String),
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

fn work(
    rt: &tokio::runtime::Runtime,
    store: &Store,
    run: &RunRow,
    dir: &Path,
    stop: &AtomicBool,
    threads: usize,
) -> anyhow::Result<Outcome> {
    let spec = run.spec()?;
    let plan = Plan::new(&spec, run)?;
    let mut state = restore(rt, store, run, &spec, dir)?;
    state
        .world
        .set_threads(threads)
        .with_context(|| format!("run {}: --threads {threads}", run.id))?;
    if state.world.step_count() >= plan.total || state.finished() {
        // The final checkpoint is committed: the run is done whatever its status says.
        rt.block_on(store.set_status(run.id, RunStatus::Done, None))?;
        return Ok(Outcome::Done);
    }
    let fault = fault_step(run);
    let mut pending: Vec<Sample> = Vec::new();
    let mut events: Vec<Avalanche> = Vec::new();
    let mut tables = Tables::default();
    if state.world.step_count() == 0 {
        tracing::info!(run = run.id, "{}", timestep_info(&state.world));
        pending.push(state.sample());
        if plan.frame(0) {
            commit(
                rt,
                store,
                run,
                dir,
                &state,
                (&mut pending, &mut events, &mut tables),
                (false, true),
            )?;
        }
    }
    tracing::info!(
        run = run.id,
        step = state.world.step_count(),
        total = plan.total,
        "running"
    );
    let mut health = Monitor::new(spec.health_limits());
    let mut last_checkpoint = Instant::now();
    let mut last_beat = Instant::now();
    while state.world.step_count() < plan.total {
        state.step();
        events.extend(state.drain_events());
        tables.append(&mut state.drain_tables());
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
        if sampling || due {
            if let Err(e) = health.check(&state.world) {
                return Ok(Outcome::BlownUp(blown_up(run, &spec, &e, rt, store)?));
            }
        }
        if sampling {
            pending.push(state.sample());
        }
        if due {
            commit(
                rt,
                store,
                run,
                dir,
                &state,
                (&mut pending, &mut events, &mut tables),
                (end, frame),
            )?;
            last_checkpoint = Instant::now();
            if end {
                if state.finished() {
                    tracing::info!(run = run.id, step, "the experiment reached its end");
                    spec.scene
                        .experiment()
                        .finish(&state.world, &spec.common(), &build_context(store))
                        .with_context(|| format!("run {}: after its end", run.id))?;
                }
                return Ok(Outcome::Done);
            }
            if stopping {
                return Ok(Outcome::Interrupted);
            }
        } else if last_beat.elapsed() >= HEARTBEAT {
            rt.block_on(store.heartbeat(run.id, step))?;
            last_beat = Instant::now();
        }
    }
    Ok(Outcome::Done)
}

/// The error text of a run that failed its health check: the engine's finding and advice, the
/// job keys that set Δt and the thresholds, and the checkpoint kept.
fn blown_up(
    run: &RunRow,
    spec: &RunSpec,
    e: &HealthError,
    rt: &tokio::runtime::Runtime,
    store: &Store,
) -> anyhow::Result<String> {
    let dt_key = if spec.numerics.dt.is_some() {
        "numerics.dt"
    } else {
        "numerics.dt_over_tc"
    };
    let threshold = match e {
        HealthError::NonFinite { .. } => String::new(),
        HealthError::Overlap { .. } => " (the limit is numerics.max_overlap_fraction)".to_string(),
        HealthError::EnergyGrowth { .. } => {
            " (the limit is numerics.max_energy_growth)".to_string()
        }
    };
    let kept = match rt.block_on(store.checkpoints(run.id))?.first() {
        Some(c) => format!("the last good checkpoint, step {}, is kept", c.step),
        None => "no checkpoint had been written".to_string(),
    };
    Ok(format!(
        "run {}: the simulation blew up: {e}; set {dt_key} accordingly, or check the material{threshold}; {kept}",
        run.id
    ))
}

fn commit(
    rt: &tokio::runtime::Runtime,
    store: &Store,
    run: &RunRow,
    dir: &Path,
    state: &RunState,
    (pending, events, tables): (&mut Vec<Sample>, &mut Vec<Avalanche>, &mut Tables),
    (done, kept): (bool, bool),
) -> anyhow::Result<()> {
    let step = state.world.step_count();
    let payload = state
        .save()
        .with_context(|| format!("run {}: encoding the run state", run.id))?;
    let written = checkpoint::write(dir, step, &payload)
        .with_context(|| format!("run {}: writing a checkpoint", run.id))?;
    let row = CheckpointRow {
        run_id: run.id,
        step,
        path: checkpoint::file_name(step),
        bytes: written.bytes,
        checksum: written.checksum,
        kept,
    };
    rt.block_on(store.commit_checkpoint_with_events(&row, pending, events, tables, done))?;
    pending.clear();
    events.clear();
    tables.clear();
    for old in rt.block_on(store.prune_checkpoints(run.id, KEEP_CHECKPOINTS))? {
        let _ = std::fs::remove_file(dir.join(&old.path));
    }
    Ok(())
}

/// The newest checkpoint that reads back valid, else a fresh run state; rows after the restored
/// step are discarded so that nothing is counted twice. Only a damaged or missing file is passed
/// over; any other failure to read one stops the attempt with nothing changed.
fn restore(
    rt: &tokio::runtime::Runtime,
    store: &Store,
    run: &RunRow,
    spec: &RunSpec,
    dir: &Path,
) -> anyhow::Result<RunState> {
    let experiment = spec.scene.experiment();
    let observers = || {
        spec.observers()
            .map_err(|e| anyhow::anyhow!("run {}: {e}", run.id))
    };
    let rows = rt.block_on(store.checkpoints(run.id))?;
    remove_strays(dir, &rows);
    for (k, row) in rows.iter().enumerate() {
        let path = dir.join(&row.path);
        match checkpoint::read_recorded(&path, &row.checksum) {
            Ok(saved) if saved.world.step_count() == row.step => {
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
                    rt.block_on(store.discard_after(run.id, Some(row.step)))?;
                }
                tracing::info!(run = run.id, step = row.step, "resumed from {}", path.display());
                return Ok(state);
            }
            Ok(saved) => tracing::warn!(
                run = run.id,
                "checkpoint {} holds step {} instead of {}; falling back to the previous one",
                path.display(),
                saved.world.step_count(),
                row.step
            ),
            Err(e) if e.is_damage() => tracing::warn!(
                run = run.id,
                "checkpoint unusable, falling back to the previous one: {e}"
            ),
            Err(e) => bail!(
                "run {}: cannot use checkpoint {}: {e}; nothing was discarded (is this the polydem that wrote it?)",
                run.id,
                path.display()
            ),
        }
    }
    if !rows.is_empty() {
        tracing::warn!(
            run = run.id,
            "no usable checkpoint: restarting the run from step 0"
        );
    }
    rt.block_on(store.discard_after(run.id, None))?;
    RunState::start(
        experiment,
        &spec.common(),
        &build_context(store),
        observers()?,
    )
    .map_err(|e| anyhow::anyhow!("run {}: building the scene: {e}", run.id))
}

/// Where this database's runs build their worlds: its preparation store.
fn build_context(store: &Store) -> crate::experiment::BuildContext {
    crate::experiment::BuildContext {
        prepared_dir: Some(crate::experiment::prepare::store_dir(store.path())),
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
