//! A worker process runs one run: restore from the newest valid checkpoint (or build the scene),
//! step, sample, checkpoint; stop gracefully on SIGTERM/SIGINT.
//!
//! Exactly-once output: samples are buffered in memory and committed in one transaction with the
//! checkpoint row they lead up to. A crash loses at most the uncommitted tail, which the resumed
//! run recomputes bitwise identically; resuming from an older checkpoint (the newest being
//! corrupt) first deletes the rows committed after it.

use crate::checkpoint;
use crate::cli::WorkerArgs;
use crate::job::schema::{RunSpec, SceneSpec};
use crate::job::validate::build_world;
use crate::store::{CheckpointRow, RunRow, RunStatus, Sample, Store};
use anyhow::{bail, Context};
use polydem_engine::measure::{contact_summary, kinetic_energy};
use polydem_engine::tessellation::StretchAxis;
use polydem_engine::World;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Exit status of a worker stopped by a signal after checkpointing.
pub const EXIT_INTERRUPTED: i32 = 3;
/// Exit status of a worker that found its run locked by another live worker: it did nothing.
pub const EXIT_BUSY: i32 = 4;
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
    let Some(_lock) = lock_run(&dir)? else {
        tracing::warn!(
            run = run.id,
            "another worker holds this run's lock; leaving it alone"
        );
        std::process::exit(EXIT_BUSY);
    };
    match work(&rt, &store, &run, &dir, &stop) {
        Ok(Outcome::Done) => Ok(()),
        Ok(Outcome::Interrupted) => {
            rt.block_on(store.set_status(run.id, RunStatus::Interrupted, None))?;
            tracing::info!(run = run.id, "interrupted after a checkpoint");
            std::process::exit(EXIT_INTERRUPTED);
        }
        Err(e) => {
            let text = format!("{e:#}");
            let _ = rt.block_on(store.set_status(run.id, RunStatus::Failed, Some(&text)));
            Err(e)
        }
    }
}

/// Take the run's exclusive lock (`run-ID/lock`, flock): whoever holds it is the only process
/// that writes the run's checkpoints and rows. Released by the kernel when the process ends,
/// however it ends, so a stale `running` status never blocks a resume. `None`: held elsewhere.
fn lock_run(dir: &Path) -> anyhow::Result<Option<std::fs::File>> {
    use std::os::fd::AsRawFd;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join("lock");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("opening {}", path.display()))?;
    // SAFETY: flock on a file descriptor we own.
    let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if r == 0 {
        return Ok(Some(file));
    }
    let e = std::io::Error::last_os_error();
    if e.kind() == std::io::ErrorKind::WouldBlock {
        Ok(None)
    } else {
        Err(e).with_context(|| format!("locking {}", path.display()))
    }
}

enum Outcome {
    Done,
    Interrupted,
}

/// Everything one run needs per step, resolved once.
struct Plan {
    total: u64,
    sample_every: u64,
    checkpoint_every: Option<u64>,
    checkpoint_after: Option<Duration>,
    height: f64,
}

fn plan(spec: &RunSpec, run: &RunRow) -> Plan {
    let SceneSpec::SlowShear {
        ny,
        cell,
        lambda,
        axis,
        ..
    } = spec.scene;
    let stretch = match axis {
        StretchAxis::H => 1.0 / lambda.sqrt(),
        StretchAxis::V => lambda.sqrt(),
    };
    Plan {
        total: run.total_steps,
        sample_every: spec.run.sample_every,
        checkpoint_every: spec.run.checkpoint_every,
        checkpoint_after: spec
            .run
            .checkpoint_minutes
            .map(|m| Duration::from_secs_f64(m * 60.0)),
        height: ny as f64 * cell * stretch,
    }
}

/// The measured quantities of one `samples` row (simulation quantities only).
pub fn sample(w: &World, height: f64) -> Sample {
    let e = kinetic_energy(w);
    let c = contact_summary(w);
    let t = w.time();
    let (bottom, top) = (w.blocks().first(), w.blocks().last());
    let dx = top.map_or(0.0, |b| b.displacement(t)) - bottom.map_or(0.0, |b| b.displacement(t));
    let f = top.map(|b| b.force()).unwrap_or_default();
    Sample {
        step: w.step_count(),
        time: t,
        strain: dx / height,
        kinetic_energy: e.total(),
        rotational_energy: e.rotational,
        stored_energy: c.stored_energy,
        contacts: c.contacts as u64,
        sliding_fraction: c.sliding_fraction(),
        shear_force: -f.x,
        normal_force: f.y,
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
) -> anyhow::Result<Outcome> {
    let spec: RunSpec = serde_json::from_str(&run.params_json)
        .with_context(|| format!("run {}: stored parameters do not parse", run.id))?;
    let plan = plan(&spec, run);
    let mut world = restore(rt, store, run, &spec, dir)?;
    if world.step_count() >= plan.total {
        // The final checkpoint is committed: the run is done whatever its status says.
        rt.block_on(store.set_status(run.id, RunStatus::Done, None))?;
        return Ok(Outcome::Done);
    }
    let fault = fault_step(run);
    let mut pending: Vec<Sample> = Vec::new();
    if world.step_count() == 0 {
        pending.push(sample(&world, plan.height));
    }
    tracing::info!(
        run = run.id,
        step = world.step_count(),
        total = plan.total,
        "running"
    );
    let mut last_checkpoint = Instant::now();
    let mut last_beat = Instant::now();
    while world.step_count() < plan.total {
        world.step();
        let step = world.step_count();
        if fault == Some(step) {
            panic!("injected fault at step {step} (POLYDEM_FAULT_PANIC_AT_STEP)");
        }
        let sampling = step % plan.sample_every == 0;
        let stopping = stop.load(Ordering::Relaxed);
        let due = plan.checkpoint_every.is_some_and(|n| step % n == 0)
            || plan
                .checkpoint_after
                .is_some_and(|d| last_checkpoint.elapsed() >= d)
            || step == plan.total
            || stopping;
        if (sampling || due) && !world.is_finite() {
            bail!(
                "run {}: the simulation blew up before step {step} (non-finite positions); reduce numerics.dt or check the material",
                run.id
            );
        }
        if sampling {
            pending.push(sample(&world, plan.height));
        }
        if due {
            commit(
                rt,
                store,
                run,
                dir,
                &world,
                &mut pending,
                step == plan.total,
            )?;
            last_checkpoint = Instant::now();
            if stopping && step < plan.total {
                return Ok(Outcome::Interrupted);
            }
        } else if last_beat.elapsed() >= HEARTBEAT {
            rt.block_on(store.heartbeat(run.id, step))?;
            last_beat = Instant::now();
        }
    }
    Ok(Outcome::Done)
}

fn commit(
    rt: &tokio::runtime::Runtime,
    store: &Store,
    run: &RunRow,
    dir: &Path,
    world: &World,
    pending: &mut Vec<Sample>,
    done: bool,
) -> anyhow::Result<()> {
    let written = checkpoint::write(dir, world)
        .with_context(|| format!("run {}: writing a checkpoint", run.id))?;
    let row = CheckpointRow {
        run_id: run.id,
        step: world.step_count(),
        path: checkpoint::file_name(world.step_count()),
        bytes: written.bytes,
        checksum: written.checksum,
    };
    rt.block_on(store.commit_checkpoint(&row, pending, done))?;
    pending.clear();
    for old in rt.block_on(store.prune_checkpoints(run.id, KEEP_CHECKPOINTS))? {
        let _ = std::fs::remove_file(dir.join(&old.path));
    }
    Ok(())
}

/// The newest checkpoint that reads back valid, else a fresh scene; rows after the restored
/// step are discarded so that nothing is counted twice. Only a damaged or missing file is passed
/// over; any other failure to read one stops the attempt with nothing changed.
fn restore(
    rt: &tokio::runtime::Runtime,
    store: &Store,
    run: &RunRow,
    spec: &RunSpec,
    dir: &Path,
) -> anyhow::Result<World> {
    let rows = rt.block_on(store.checkpoints(run.id))?;
    remove_strays(dir, &rows);
    for (k, row) in rows.iter().enumerate() {
        let path = dir.join(&row.path);
        match checkpoint::read(&path) {
            Ok(w) if w.step_count() == row.step => {
                if k > 0 {
                    tracing::warn!(
                        run = run.id,
                        step = row.step,
                        "resuming from the previous checkpoint; rows after it are discarded"
                    );
                    rt.block_on(store.discard_after(run.id, Some(row.step)))?;
                }
                tracing::info!(run = run.id, step = w.step_count(), "resumed from {}", path.display());
                return Ok(w);
            }
            Ok(w) => tracing::warn!(
                run = run.id,
                "checkpoint {} holds step {} instead of {}; falling back to the previous one",
                path.display(),
                w.step_count(),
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
    build_world(spec).map_err(|e| anyhow::anyhow!("run {}: building the scene: {e}", run.id))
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
