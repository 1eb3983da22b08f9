//! `polydem run JOB.toml` and `polydem resume`: check and expand the job, record its runs,
//! schedule what is unfinished.

use crate::cli::{LauncherKind, ResumeArgs, RunArgs};
use crate::job::schema::LauncherSection;
use crate::job::{self, Job};
use crate::scheduler::{self, Config};
use crate::store::{NewRun, RunRow, Store, SweptKey};
use anyhow::Context;
use std::collections::BTreeMap;
use std::path::Path;

/// Column names for the swept paths: the key within its section when unique in the job, else
/// the whole path.
fn columns(job: &Job) -> Vec<SweptKey> {
    job.swept
        .iter()
        .map(|p| {
            // The key within its section: `scene.lambda` → lambda, `material.mu` → mu,
            // `scene.prepare.lambda` → prepare_lambda (so that it never takes the column of
            // another job's `scene.lambda`).
            let in_section = |q: &str| {
                q.split_once('.')
                    .map_or(q.to_string(), |(_, rest)| rest.replace('.', "_"))
            };
            let last = in_section(p);
            let unique = job.swept.iter().filter(|q| in_section(q) == last).count() == 1;
            let column = if unique { last } else { p.replace('.', "_") };
            SweptKey {
                column: column.to_lowercase(),
                json_path: format!("$.{p}"),
            }
        })
        .collect()
}

fn new_runs(job: &Job) -> anyhow::Result<Vec<NewRun>> {
    let swept = columns(job);
    job.runs
        .iter()
        .map(|r| {
            let key: BTreeMap<&String, serde_json::Value> = r
                .key
                .iter()
                .map(|(k, v)| Ok((k, serde_json::to_value(v)?)))
                .collect::<Result<_, serde_json::Error>>()?;
            Ok(NewRun {
                run_key: serde_json::to_string(&key)?,
                params_json: serde_json::to_string(&r.spec)?,
                swept: swept.clone(),
                total_steps: r.total_steps,
                dt: r.dt,
            })
        })
        .collect()
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    // Current-thread: workers are spawned from this thread, so their parent-death signal fires
    // exactly when the scheduler process ends.
    Ok(tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?)
}

/// Refuse a database path whose checkpoint folder would be the database itself (`x.runs`), and
/// a worker count of 0, before anything is written.
fn check_args(db: &Path, workers: usize) -> anyhow::Result<()> {
    if workers == 0 {
        anyhow::bail!("--workers 0: at least one worker is needed (default: the number of cores)");
    }
    // The folder is the database's name with its extension replaced by `.runs`.
    if db.extension().is_some_and(|e| e == "runs") {
        anyhow::bail!(
            "--db {}: the checkpoints of a catalogue live in a folder named after it with .runs, \
             which would be the database itself; name the database e.g. {}",
            db.display(),
            db.with_extension("db").display()
        );
    }
    Ok(())
}

/// Δt against t_c for every run (or its range, for a large sweep).
fn print_timesteps(job: &Job) {
    const EACH_UP_TO: usize = 10;
    if job.runs.len() <= EACH_UP_TO {
        for r in &job.runs {
            let swept = crate::job::sweep::describe(&r.key);
            let name = if swept.is_empty() {
                "run".into()
            } else {
                swept
            };
            note!("  {name}: {}", r.timestep());
        }
        return;
    }
    let ratios = job.runs.iter().map(|r| r.dt / r.contact_time);
    let (lo, hi) = ratios.fold((f64::INFINITY, 0.0_f64), |(lo, hi), x| {
        (lo.min(x), hi.max(x))
    });
    let near: Vec<String> = job
        .runs
        .iter()
        .enumerate()
        .filter(|(_, r)| r.dt > crate::job::validate::STEP_WARNING * r.step_limit)
        .map(|(k, _)| (k + 1).to_string())
        .collect();
    let warning = if near.is_empty() {
        String::new()
    } else {
        format!(
            "; WARNING: {} of them above {:.0} % of their integrator's step limit (runs {} in expansion order), close to where a packing runs on with wrong energies (docs/accuracy.md)",
            near.len(),
            100.0 * crate::job::validate::STEP_WARNING,
            near.join(", ")
        )
    };
    note!(
        "  dt = {lo:.4} … {hi:.4} t_c over the {} runs{warning}",
        job.runs.len()
    );
}

/// The speeds the database (if there is one) recorded, keyed for the estimate; nothing when
/// it cannot be read, since an estimate never stops a job.
fn recorded_speeds(db: &Path) -> Vec<(String, f64, f64)> {
    if !db.exists() {
        return Vec::new();
    }
    let Ok(rt) = runtime() else {
        return Vec::new();
    };
    rt.block_on(async {
        let Ok(store) = crate::store::Store::open_read_only(db).await else {
            return Vec::new();
        };
        let rows = store.measured_speeds().await.unwrap_or_default();
        store.close().await;
        crate::job::estimate::history_by_key(&rows)
    })
}

/// Print the job's estimate; above the limits ask on a terminal, or refuse without `--yes`.
fn confirm(job: &Job, args: &RunArgs) -> anyhow::Result<()> {
    use crate::job::estimate;
    let e = estimate::estimate(job);
    note!("{}", e.describe(args.workers));
    if e.cpu_seconds > estimate::CALIBRATE_ABOVE_CPU_SECONDS {
        let history = recorded_speeds(&args.db);
        // Kinds that prepare a sample are timed on it, prepared into the database's store
        // where the runs will read it.
        let ctx = crate::experiment::BuildContext {
            samples: Some(std::sync::Arc::new(
                crate::prepared::PreparedSamples::of_database(&args.db),
            )),
        };
        match estimate::wall_estimate(job, &history, &ctx) {
            Ok(w) => note!("{}", w.describe(args.workers)),
            Err(why) => note!("wall time: could not time the job's scenes ({why})"),
        }
    }
    let concerns = e.concerns(args.workers, estimate::memory_total());
    if args.estimate {
        note!("{}: --estimate: nothing was started", job.path.display());
        return Ok(());
    }
    if concerns.is_empty() || args.yes {
        return Ok(());
    }
    let what = concerns.join(", ");
    if !std::io::IsTerminal::is_terminal(&std::io::stdin()) {
        anyhow::bail!(
            "{}: this job needs {what}; nothing was started. Run it with --yes if that is intended.",
            job.path.display()
        );
    }
    {
        use std::io::Write as _;
        let _ = write!(std::io::stderr(), "this job needs {what}. Start it? [y/N] ");
    }
    let mut answer = String::new();
    std::io::stdin()
        .read_line(&mut answer)
        .context("reading the answer")?;
    if matches!(answer.trim(), "y" | "Y" | "yes") {
        Ok(())
    } else {
        anyhow::bail!("not started")
    }
}

/// `polydem run`.
pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    check_args(&args.db, args.workers)?;
    let mut job = job::load(&args.job)?;
    let db = &args.db;
    let all = job.runs.len();
    if !args.only.is_empty() {
        let keep = job::only::select(&job, &args.only)?;
        job.runs = keep.into_iter().map(|i| job.runs[i].clone()).collect();
        note!(
            "{}: --only keeps {} of its {all} run(s)",
            job.path.display(),
            job.runs.len()
        );
    }
    note!("{}: {} run(s)", job.path.display(), job.runs.len());
    print_timesteps(&job);
    confirm(&job, args)?;
    if args.estimate {
        return Ok(());
    }
    let rt = runtime()?;
    rt.block_on(async {
        if args.launcher == LauncherKind::Slurm {
            scheduler::slurm::check_options(&job.launcher)
                .await
                .with_context(|| {
                    format!(
                        "{}: Slurm refuses the job's [launcher] options (partition, account, \
                         time_limit, cpus_per_run, grace, sbatch_options); nothing was recorded",
                        job.path.display()
                    )
                })?;
        }
        let store = Store::open(db)
            .await
            .with_context(|| format!("opening the database {}", db.display()))?;
        let job_id = store
            .ensure_job(
                &job.name,
                &job.path.to_string_lossy(),
                &job.content_hash,
                &job.text,
            )
            .await?;
        let ids = store.ensure_runs(job_id, &new_runs(&job)?).await?;
        let from_job = ids
            .iter()
            .zip(&job.runs)
            .filter_map(|(&id, r)| Some((id, r.spec.run.threads?)));
        let pinned = pinned_threads(args.threads, from_job)?;
        let mut runs = store.runs_of_job(job_id).await?;
        if !args.only.is_empty() {
            runs.retain(|r| ids.contains(&r.id));
        }
        check_checkpoint_files(&store, db, &runs, args.retry_failed, args.recompute).await?;
        let launcher = match args.launcher {
            LauncherKind::Local => None,
            LauncherKind::Slurm => Some((
                job.launcher.clone(),
                format!(
                    "polydem run {} --launcher slurm --db {}",
                    job.path.display(),
                    db.display()
                ),
            )),
        };
        schedule(
            &store,
            db,
            runs,
            args.workers,
            Flags {
                retry_failed: args.retry_failed,
                allow_build_change: args.allow_build_change,
            },
            pinned,
            launcher,
        )
        .await
    })
}

/// `polydem resume`.
pub fn resume(args: &ResumeArgs) -> anyhow::Result<()> {
    check_args(&args.db, args.workers)?;
    if !args.db.exists() {
        anyhow::bail!(
            "no database at {} (start a job with: polydem run jobs/quickstart.toml)",
            args.db.display()
        );
    }
    let rt = runtime()?;
    rt.block_on(async {
        let store = Store::open(&args.db).await?;
        let runs = store.all_runs().await?;
        check_checkpoint_files(&store, &args.db, &runs, args.retry_failed, args.recompute).await?;
        let recorded = runs
            .iter()
            .filter_map(|r| Some((r.id, r.spec().ok()?.run.threads?)));
        let pinned = pinned_threads(args.threads, recorded)?;
        let slurm = match args.launcher {
            LauncherKind::Local => None,
            LauncherKind::Slurm => {
                let todo = scheduler::runnable(&runs, args.retry_failed);
                let section = recorded_launcher(&store, &todo).await?;
                scheduler::slurm::check_options(&section).await.context(
                    "Slurm refuses the recorded jobs' [launcher] options (partition, account, \
                         time_limit, cpus_per_run, grace, sbatch_options); nothing was started",
                )?;
                Some((
                    section,
                    format!("polydem resume --launcher slurm --db {}", args.db.display()),
                ))
            }
        };
        schedule(
            &store,
            &args.db,
            runs,
            args.workers,
            Flags {
                retry_failed: args.retry_failed,
                allow_build_change: args.allow_build_change,
            },
            pinned,
            slurm,
        )
        .await
    })
}

/// The runs about to be resumed whose checkpoint rows name files of which none is in the run's
/// folder: the database was copied or moved without its `.runs` folder (or reached through a
/// hard link of another name). Without `recompute` that stops the command, with nothing
/// changed; with it, those runs restart from step 0, their output deleted.
async fn check_checkpoint_files(
    store: &Store,
    db: &Path,
    runs: &[RunRow],
    retry_failed: bool,
    recompute: bool,
) -> anyhow::Result<()> {
    let mut lost = Vec::new();
    for r in scheduler::runnable(runs, retry_failed) {
        let rows = store.checkpoints(r.id).await?;
        let dir = crate::checkpoint::run_dir(db, r.id);
        if !rows.is_empty() && rows.iter().all(|c| !dir.join(&c.path).exists()) {
            lost.push((r.id, r.step, dir));
        }
    }
    let Some((_, _, first)) = lost.first() else {
        return Ok(());
    };
    let list: Vec<String> = lost
        .iter()
        .map(|(id, step, _)| format!("run {id} (step {step})"))
        .collect();
    if !recompute {
        anyhow::bail!(
            "the checkpoints of {} are missing (none of the files its rows name is in {}): was              {} copied or moved without its folder {}? Nothing was started or changed. Put the              folder back beside the database, or run the same command with --recompute to              restart those runs from step 0, deleting their samples",
            list.join(", "),
            first.display(),
            db.display(),
            first.parent().map_or_else(String::new, |p| p.display().to_string())
        );
    }
    for (id, _, _) in &lost {
        store.discard_after(*id, None).await?;
    }
    tracing::warn!(
        "--recompute: {} restart from step 0, their output deleted (their checkpoint files were missing)",
        list.join(", ")
    );
    Ok(())
}

/// The `[launcher]` table of the newest recorded version of each job among `runs`; an error
/// naming the jobs when they differ (resume them one by one with `polydem run JOB --launcher
/// slurm`).
async fn recorded_launcher(store: &Store, runs: &[RunRow]) -> anyhow::Result<LauncherSection> {
    let mut names: Vec<&str> = runs.iter().map(|r| r.job_name.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    let mut found: Vec<(String, LauncherSection)> = Vec::new();
    for name in names {
        let text = store.newest_job_text(name).await?.unwrap_or_default();
        let table: toml::Table = toml::from_str(&text)
            .with_context(|| format!("the recorded text of job {name:?} does not parse"))?;
        let section = match table.get("launcher") {
            Some(v) => v.clone().try_into::<LauncherSection>().with_context(|| {
                format!("the recorded [launcher] of job {name:?} does not parse")
            })?,
            None => LauncherSection::default(),
        };
        found.push((name.to_string(), section));
    }
    match found.split_first() {
        None => Ok(LauncherSection::default()),
        Some(((_, first), rest)) => {
            if let Some((other, _)) = rest.iter().find(|(_, s)| s != first) {
                anyhow::bail!(
                    "--launcher slurm: jobs {:?} and {other:?} have different [launcher] tables; \
                     continue each with polydem run JOB --launcher slurm",
                    found[0].0
                );
            }
            Ok(first.clone())
        }
    }
}

/// The thread count of each run that has one: `--threads` for every run when given, else each
/// run's `[run] threads` (`from_job`: run id and key). A count above the machine's cores is
/// kept (the scheduler gives a run no more than the free cores) but warned about once.
fn pinned_threads(
    cli: Option<u64>,
    from_job: impl Iterator<Item = (i64, u64)>,
) -> anyhow::Result<Pinned> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (pinned, most) = match cli {
        Some(t) => {
            let t = usize::try_from(t)?;
            (Pinned::All(t), t)
        }
        None => {
            let mut map = BTreeMap::new();
            for (id, t) in from_job {
                map.insert(id, usize::try_from(t)?);
            }
            let most = map.values().copied().max().unwrap_or(0);
            (Pinned::Runs(map), most)
        }
    };
    if most > cores {
        let what = if cli.is_some() {
            "--threads"
        } else {
            "[run] threads"
        };
        note!(
            "warning: {what} = {most} is more than the {cores} cores of this machine; each run \
             gets at most the free cores (the results do not depend on the count)"
        );
    }
    Ok(pinned)
}

/// Which runs have a fixed thread count.
enum Pinned {
    /// Every run (`--threads`).
    All(usize),
    /// These runs, by id (`[run] threads`).
    Runs(BTreeMap<i64, usize>),
}

/// What this session will do: the runs done, to run and failed (not retried without
/// `--retry-failed`); an error when nothing is left to run but failed runs.
fn announce(db: &Path, runs: &[RunRow], todo: usize, retry_failed: bool) -> anyhow::Result<()> {
    let finished = runs
        .iter()
        .filter(|r| r.status == crate::store::RunStatus::Done)
        .count();
    let failed = runs
        .iter()
        .filter(|r| r.status == crate::store::RunStatus::Failed)
        .count();
    let skipped = if failed > 0 && !retry_failed {
        format!(", {failed} failed (not retried; add --retry-failed to retry them)")
    } else {
        String::new()
    };
    note!(
        "{} run(s): {} done, {} to run{skipped}",
        runs.len(),
        finished,
        todo
    );
    if todo == 0 && failed > 0 && !retry_failed {
        anyhow::bail!(
            "nothing to run, but {failed} run(s) failed earlier: see polydem status --db {}; \
             retry them with --retry-failed",
            db.display()
        );
    }
    Ok(())
}

/// The session's outcome, and how to go on: an error when a signal stopped it or a run was
/// interrupted or failed.
fn report(db: &Path, summary: &scheduler::Summary, again: &str) -> anyhow::Result<()> {
    let db_s = db.display();
    note!(
        "finished: {} done, {} failed, {} interrupted this session; results in {db_s}",
        summary.done.len(),
        summary.failed.len(),
        summary.interrupted.len()
    );
    note!("try: polydem query --db {db_s} \"SELECT run_id, max(strain), avg(kinetic_energy), max(stored_energy) FROM samples GROUP BY run_id\"");
    note!("     polydem status --db {db_s}");
    if summary.stopped {
        anyhow::bail!("stopped by a signal; continue with: {again}");
    }
    if let Some(why) = &summary.refused {
        anyhow::bail!("a worker refused to run, and no further run was started: {why}");
    }
    if !summary.interrupted.is_empty() {
        anyhow::bail!(
            "{} run(s) were interrupted by a signal to their worker; continue with: {again}",
            summary.interrupted.len()
        );
    }
    if !summary.failed.is_empty() {
        anyhow::bail!(
            "{} run(s) failed: see polydem status --db {db_s}",
            summary.failed.len()
        );
    }
    Ok(())
}

/// The choices of `run` and `resume` that the scheduler follows.
struct Flags {
    retry_failed: bool,
    allow_build_change: bool,
}

async fn schedule(
    store: &Store,
    db: &Path,
    runs: Vec<RunRow>,
    workers: usize,
    flags: Flags,
    pinned: Pinned,
    slurm: Option<(LauncherSection, String)>,
) -> anyhow::Result<()> {
    let retry_failed = flags.retry_failed;
    let todo = scheduler::runnable(&runs, retry_failed);
    for r in todo
        .iter()
        .filter(|r| r.status == crate::store::RunStatus::Failed)
    {
        store
            .set_status(r.id, crate::store::RunStatus::Queued, r.error.as_deref())
            .await?;
    }
    announce(db, &runs, todo.len(), retry_failed)?;
    let attempts = |r: &RunRow| r.spec().map_or(3, |s| s.job.max_attempts);
    let mut cfg = Config::new(db.to_owned(), workers)?;
    cfg.allow_build_change = flags.allow_build_change;
    cfg.pinned_threads = match pinned {
        Pinned::All(t) => todo.iter().map(|r| (r.id, t)).collect(),
        Pinned::Runs(map) => map,
    };
    let again = match &slurm {
        Some((_, again)) => again.clone(),
        None => format!("polydem resume --db {}", db.display()),
    };
    let choice = match slurm {
        None => scheduler::LauncherChoice::Local,
        Some((section, _)) => scheduler::LauncherChoice::Slurm(section),
    };
    let mut launcher = scheduler::launcher(choice, store, &mut cfg, todo.len());
    let summary =
        scheduler::run_with(store.clone(), todo, attempts, &cfg, launcher.as_mut()).await?;
    report(db, &summary, &again)
}
