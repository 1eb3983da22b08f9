//! `polydem forget (--job NAME | --run ID …) [--yes]`: delete runs from the catalogue with their
//! samples, checkpoint rows, checkpoint folders and the job rows left without runs.
//!
//! Safety, in order: every run's folder lock (`run-ID/lock`, the flock a worker holds while it
//! runs the run) is taken first, without waiting, so a live worker makes the command refuse
//! and change nothing, and no worker can start on a run while it is being forgotten; then the
//! user confirms (y/N on a terminal, or `--yes`; without a terminal and without `--yes` the
//! command refuses); the rows go in one transaction; the folders are deleted only after it has
//! committed, so a failure never leaves rows whose checkpoints are gone.

use crate::checkpoint;
use crate::cli::ForgetArgs;
use crate::store::RunRow;
use anyhow::Context;
use std::io::{BufRead, IsTerminal, Write};
use std::path::{Path, PathBuf};

/// Forget the selected runs after confirmation; prints what was deleted.
pub fn run(args: &ForgetArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    runtime.block_on(async {
        let store = super::cancel::open_existing(&args.db).await?;
        let result = forget(&store, args).await;
        store.close().await;
        result
    })
}

async fn forget(store: &crate::store::Store, args: &ForgetArgs) -> anyhow::Result<()> {
    let db = &args.db;
    let runs = super::cancel::resolve(store, db, &args.select).await?;
    if runs.is_empty() {
        return super::export::print_quietly("no runs to forget\n");
    }
    let root = checkpoint::run_dir(db, 0)
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let root_existed = root.exists();
    let result = forget_locked(store, args, &runs).await;
    if !root_existed {
        // Made only to hold the locks: leave the disk as it was (fails harmlessly if not empty).
        let _ = std::fs::remove_dir(&root);
    }
    result
}

async fn forget_locked(
    store: &crate::store::Store,
    args: &ForgetArgs,
    runs: &[RunRow],
) -> anyhow::Result<()> {
    let db = &args.db;
    let job = args.select.job.as_deref();
    let ids: Vec<i64> = runs.iter().map(|r| r.id).collect();
    let shared = match job {
        Some(name) => store.runs_shared_beyond(&ids, name).await?,
        None => Default::default(),
    };
    let mut locks = take_locks(db, runs)?;
    if !args.yes {
        let summary = summary(store, db, runs, &shared).await?;
        if !confirmed(db, runs.len() - shared.len(), &summary)? {
            eprintln!("nothing forgotten");
            return Ok(());
        }
    }
    let gone = store.forget_runs(&ids, job).await?;
    // The rows are committed: now the folders of the deleted runs may go. Each lock is kept
    // until its folder is gone.
    let mut failures = Vec::new();
    for lock in &mut locks {
        if gone.deleted.contains(&lock.run) {
            if let Err(e) = lock.remove_folder() {
                failures.push(format!("{}: {e}", lock.dir.display()));
            }
        }
    }
    drop(locks);
    let report = report(&gone, &shared, job, failures.len());
    super::export::print_quietly(&report)?;
    if !failures.is_empty() {
        anyhow::bail!(
            "the rows are deleted, but some run folders could not be removed (delete them by \
             hand): {}",
            failures.join("; ")
        );
    }
    Ok(())
}

/// What was deleted and what was kept, as printed.
fn report(
    gone: &crate::store::manage::Forgotten,
    shared: &std::collections::BTreeMap<i64, Vec<String>>,
    job: Option<&str>,
    failures: usize,
) -> String {
    let list = |ids: &[i64]| {
        ids.iter()
            .map(i64::to_string)
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut report = String::new();
    if !gone.deleted.is_empty() {
        report = format!(
            "forgot run {}: {} run row(s), {} sample(s), {} checkpoint(s), {} folder(s)",
            list(&gone.deleted),
            gone.runs,
            gone.samples,
            gone.checkpoints,
            gone.deleted.len() - failures
        );
        if !gone.jobs.is_empty() {
            report.push_str(&format!(
                " and {} job row(s) left without runs",
                gone.jobs.len()
            ));
        }
        report.push('\n');
    }
    if let (Some(job), false) = (job, gone.kept_shared.is_empty()) {
        for id in &gone.kept_shared {
            let others = shared.get(id).map(|v| v.join(", ")).unwrap_or_default();
            report.push_str(&format!(
                "kept run {id}: job {others} has it too; only its link to job {job} is gone\n"
            ));
        }
        if gone.deleted.is_empty() {
            report.push_str(&format!(
                "forgot job {job} ({} job row(s)); no run was deleted\n",
                gone.jobs.len()
            ));
        }
    }
    report
}

/// Every run's folder lock, or an error naming the busy runs (a live worker holds their lock).
fn take_locks(db: &Path, runs: &[RunRow]) -> anyhow::Result<Vec<RunLock>> {
    let mut locks = Vec::with_capacity(runs.len());
    let mut busy = Vec::new();
    for r in runs {
        match RunLock::try_take(r.id, &checkpoint::run_dir(db, r.id))? {
            Some(lock) => locks.push(lock),
            None => busy.push(r.id),
        }
    }
    if !busy.is_empty() {
        let list: Vec<String> = busy.iter().map(i64::to_string).collect();
        anyhow::bail!(
            "run {} is busy: a live worker holds its lock ({}); nothing was forgotten. Stop it \
             first (polydem cancel --db {} --run {} asks it to checkpoint and stop) and try again",
            list.join(", run "),
            checkpoint::run_dir(db, busy[0]).join("lock").display(),
            db.display(),
            list.join(" ")
        );
    }
    Ok(locks)
}

/// One line per run to be forgotten: its job, state, progress, output and folder; then the
/// runs that are kept because another job has them too.
async fn summary(
    store: &crate::store::Store,
    db: &Path,
    runs: &[RunRow],
    shared: &std::collections::BTreeMap<i64, Vec<String>>,
) -> anyhow::Result<String> {
    let mut summary = String::new();
    for (id, others) in shared {
        summary.push_str(&format!(
            "  (run {id} is kept: job {} has it too)\n",
            others.join(", ")
        ));
    }
    for r in runs.iter().filter(|r| !shared.contains_key(&r.id)) {
        let (samples, checkpoints) = store.output_counts(r.id).await?;
        summary.push_str(&format!(
            "  run {}  job {}  {}  step {}/{}  {samples} samples  {checkpoints} checkpoints  {}\n",
            r.id,
            r.job_name,
            r.status,
            r.step,
            r.total_steps,
            checkpoint::run_dir(db, r.id).display()
        ));
    }
    Ok(summary)
}

/// Whether the user, asked on the terminal, agrees to forget `count` runs; refused without a
/// terminal to ask on.
fn confirmed(db: &Path, count: usize, summary: &str) -> anyhow::Result<bool> {
    if !std::io::stdin().is_terminal() {
        anyhow::bail!(
            "refusing to forget {} run(s) without confirmation: stdin is not a terminal; \
             pass --yes to forget them without asking",
            count
        );
    }
    eprint!(
        "about to delete from {}, for good:\n{summary}forget these {} run(s)? [y/N] ",
        db.display(),
        count
    );
    let _ = std::io::stderr().flush();
    let mut answer = String::new();
    std::io::stdin()
        .lock()
        .read_line(&mut answer)
        .context("reading the answer")?;
    Ok(matches!(answer.trim().to_lowercase().as_str(), "y" | "yes"))
}

/// A run folder's lock (`run-ID/lock`, flock `LOCK_EX`), the one a worker holds while it runs
/// the run. Dropped unused, it removes the folder again if it was made only to hold the lock.
struct RunLock {
    run: i64,
    dir: PathBuf,
    file: Option<std::fs::File>,
    created: bool,
}

impl RunLock {
    /// Take the lock without waiting (making the folder and lock file if missing); `None` when
    /// another process holds it.
    fn try_take(run: i64, dir: &Path) -> anyhow::Result<Option<RunLock>> {
        let created = !dir.exists();
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut lock = RunLock {
            run,
            dir: dir.to_path_buf(),
            file: None,
            created,
        };
        match crate::checkpoint::lock_run(dir)? {
            Some(file) => lock.file = Some(file),
            None => {
                // Held by a worker: the folder and lock file are not ours to remove.
                lock.created = false;
                return Ok(None);
            }
        }
        Ok(Some(lock))
    }

    /// Delete the run's folder (checkpoints, lock file and all) while holding the lock.
    fn remove_folder(&mut self) -> std::io::Result<()> {
        self.created = false;
        match std::fs::remove_dir_all(&self.dir) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
            _ => Ok(()),
        }
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        if self.created {
            let _ = std::fs::remove_file(self.dir.join("lock"));
            let _ = std::fs::remove_dir(&self.dir);
        }
        // Closing the file releases the flock.
        self.file.take();
    }
}
