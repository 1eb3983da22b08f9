//! `polydem cancel (--job NAME | --run ID …) [--undo]`: runs that `run`/`resume` must never start
//! again, until `--undo`.
//!
//! Cancelling sets `runs.cancelled_at` and leaves the status alone, so undoing it resumes a run
//! exactly where it stopped. A run that is `running` is asked to stop: its worker (the pid in
//! `runs.worker_pid`) gets SIGTERM, checkpoints and exits as `interrupted` — but only after
//! `/proc/PID/cmdline` shows that the pid really is `polydem worker --db <this database> --run
//! <this run>`, since a pid left by a dead worker may belong to any process by now. A run on
//! Slurm gets SIGTERM through its batch job (`scancel --batch --signal=TERM`), or, still waiting
//! in the queue, is taken out of it.

use crate::cli::{CancelArgs, RunSelection};
use crate::scheduler::BatchJob;
use crate::store::{RunRow, RunStatus, Store, StoreError};
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Cancel (or, with `--undo`, un-cancel) the selected runs and report each one on stdout.
pub fn run(args: &CancelArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let lines = runtime.block_on(async {
        let store = open_existing(&args.db).await?;
        let result = cancel(&store, &args.db, &args.select, args.undo).await;
        store.close().await;
        result
    })?;
    super::export::print_quietly(&lines)
}

async fn cancel(
    store: &Store,
    db: &Path,
    select: &RunSelection,
    undo: bool,
) -> anyhow::Result<String> {
    let runs = resolve(store, db, select).await?;
    let ids: Vec<i64> = runs.iter().map(|r| r.id).collect();
    let changed = store.set_cancelled(&ids, !undo).await?;
    let mut out = String::new();
    for r in &runs {
        let line = if undo {
            if changed.contains(&r.id) {
                format!(
                    "run {}: cancellation undone; it is {} at step {}/{} and run/resume will \
                     continue it",
                    r.id, r.status, r.step, r.total_steps
                )
            } else {
                format!("run {}: not cancelled; left alone", r.id)
            }
        } else if changed.contains(&r.id) {
            let mut line = format!(
                "run {}: cancelled ({} at step {}/{})",
                r.id, r.status, r.step, r.total_steps
            );
            if r.status == RunStatus::Running {
                match BatchJob::of(r.launcher_job.as_deref()) {
                    Some(job) => {
                        job.stop().await;
                        line.push_str(&format!(
                            "; asked its {} job {} to checkpoint and stop (the polydem run \
                             that submitted it records it interrupted)",
                            job.system.name, job.id
                        ));
                    }
                    None => line.push_str(&stop_worker(r, db)),
                }
            }
            line
        } else if let Some(at) = &r.cancelled_at {
            format!("run {}: already cancelled at {at}", r.id)
        } else {
            format!("run {}: {}; nothing to cancel", r.id, r.status)
        };
        out.push_str(&line);
        out.push('\n');
    }
    let n = changed.len();
    if undo {
        out.push_str(&format!("{n} run(s) may run again\n"));
    } else if n > 0 {
        let list: Vec<String> = changed.iter().map(i64::to_string).collect();
        out.push_str(&format!(
            "{n} run(s) cancelled: run/resume will not start them; undo with: polydem cancel \
             --undo --db {} --run {}\n",
            db.display(),
            list.join(" ")
        ));
    } else {
        out.push_str("nothing cancelled\n");
    }
    Ok(out)
}

/// SIGTERM to the run's worker if `worker_pid` is that worker; the text says what happened.
fn stop_worker(run: &RunRow, db: &Path) -> String {
    let Some(pid) = run.worker_pid else {
        return "; no worker pid recorded, nothing to stop".into();
    };
    if !is_worker_of(pid, run.id, db) {
        return format!(
            "; pid {pid} is not its worker (not `polydem worker --run {}` of this database), \
             so nothing was signalled",
            run.id
        );
    }
    let Ok(raw) = i32::try_from(pid) else {
        return format!("; pid {pid} is out of range, nothing to stop");
    };
    match nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(raw),
        nix::sys::signal::Signal::SIGTERM,
    ) {
        Ok(()) => format!(
            "; asked its worker (pid {pid}) to checkpoint and stop (polydem status shows it \
             interrupted once it has)"
        ),
        Err(e) => format!("; could not signal its worker (pid {pid}): {e}"),
    }
}

/// Whether process `pid` is `polydem worker … --db DB … --run RUN` for this database, whatever
/// the binary's file is called: its first argument is `worker`, its `--run` is `run` and its
/// `--db` (relative to the process's working folder) is the same file as `db`.
fn is_worker_of(pid: u32, run: i64, db: &Path) -> bool {
    let Ok(bytes) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
        return false;
    };
    let args: Vec<&[u8]> = bytes.split(|&b| b == 0).filter(|a| !a.is_empty()).collect();
    let arg = |i: usize| args.get(i).map(|a| String::from_utf8_lossy(a).into_owned());
    // Known by its arguments, `worker --run ID --db DB`, whatever the binary is called.
    if arg(1).as_deref() != Some("worker") {
        return false;
    }
    let value_of = |flag: &str| -> Option<String> {
        let eq = format!("{flag}=");
        (2..args.len()).find_map(|i| {
            let a = arg(i)?;
            if a == flag {
                arg(i + 1)
            } else {
                a.strip_prefix(&eq).map(str::to_string)
            }
        })
    };
    if value_of("--run") != Some(run.to_string()) {
        return false;
    }
    let Some(worker_db) = value_of("--db").map(PathBuf::from) else {
        return false;
    };
    let worker_db = if worker_db.is_absolute() {
        worker_db
    } else {
        match std::fs::read_link(format!("/proc/{pid}/cwd")) {
            Ok(cwd) => cwd.join(worker_db),
            Err(_) => return false,
        }
    };
    match (std::fs::canonicalize(worker_db), std::fs::canonicalize(db)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Open an existing database for writing; a missing file is an error naming it (opening would
/// otherwise create an empty catalogue).
pub(crate) async fn open_existing(db: &Path) -> anyhow::Result<Store> {
    if !db.is_file() {
        anyhow::bail!(
            "no database at {} (pass --db PATH or set POLYDEM_DB; polydem run JOB.toml creates \
             one)",
            db.display()
        );
    }
    Store::open(db)
        .await
        .with_context(|| format!("opening the database {}", db.display()))
}

/// The runs a selection names; an unknown job name or run id is an error that names it and
/// says where to find the valid ones.
pub(crate) async fn resolve(
    store: &Store,
    db: &Path,
    select: &RunSelection,
) -> anyhow::Result<Vec<RunRow>> {
    let found = match &select.job {
        Some(name) => store.runs_of_job_named(name).await,
        None => store.runs_by_id(&select.runs).await,
    };
    match found {
        Ok(runs) => Ok(runs),
        Err(StoreError::NotFound { what, .. }) => {
            let list = if select.job.is_some() {
                "polydem jobs"
            } else {
                "polydem status"
            };
            Err(anyhow::anyhow!(
                "no {what} in {}; `{list} --db {}` lists them",
                db.display(),
                db.display()
            ))
        }
        Err(e) => Err(e.into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_worker_of_this_run_and_database_qualifies() {
        // This test process is not a polydem worker.
        assert!(!is_worker_of(std::process::id(), 1, Path::new("x.db")));
        // A pid that does not exist.
        assert!(!is_worker_of(u32::MAX - 1, 1, Path::new("x.db")));
    }
}
