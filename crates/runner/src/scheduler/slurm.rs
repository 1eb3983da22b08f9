//! The Slurm launcher: each run's worker is a Slurm batch job (`sbatch`) running
//! `polydem worker --remote` on a node; runs launched together go as the tasks of one job
//! array. The worker never opens the catalogue; this process
//! hands the run over in its folder, ingests the bundles the worker leaves there
//! ([`crate::remote`]) and is the catalogue's only writer.
//!
//! - The job gets `--signal=B:USR1@grace`: ahead of its time limit the batch script passes
//!   SIGUSR1 on to the worker, which checkpoints and exits; the launcher then submits the run
//!   again, from that checkpoint, until it is done. So a run longer than one allocation goes on
//!   in the next one.
//! - A stop (`polydem cancel`, Ctrl-C of `polydem run`, or `scancel` by hand) sends SIGTERM:
//!   the worker checkpoints and the run is left `interrupted`.
//! - A job Slurm requeues (a node failure, `scontrol requeue`) keeps its id; its start time is
//!   reset so that it does not wait out Slurm's requeue hold.
//! - A worker that died (SIGKILL on the node, a panic) is a failed attempt, retried by the
//!   scheduler from the last committed checkpoint like a local one.

use super::launcher::{BatchSystem, Launcher};
use super::Message;
use crate::job::schema::LauncherSection;
use crate::remote;
use crate::store::{RunStatus, Store};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::mpsc::UnboundedSender;

/// Checkpoints kept per run, as a local worker keeps them.
const KEEP_CHECKPOINTS: usize = 2;
/// Lines of the job's output shown as its error.
const TAIL_LINES: usize = 8;

/// A Slurm command failed, or Slurm refused the job's options.
#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    /// The command could not be started (Slurm's clients not installed, or not on `PATH`).
    #[error(
        "cannot run {command}: {cause} (are Slurm's client commands installed and SLURM_CONF set?)"
    )]
    Missing {
        /// The command.
        command: String,
        /// Why.
        cause: std::io::Error,
    },
    /// The command ran and failed.
    #[error("{command} failed: {stderr}")]
    Failed {
        /// The command line.
        command: String,
        /// Its error output.
        stderr: String,
    },
}

/// Run a Slurm client command, its standard output on success.
async fn slurm(program: &str, args: &[String]) -> Result<String, SlurmError> {
    let out = tokio::process::Command::new(program)
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .await
        .map_err(|cause| SlurmError::Missing {
            command: program.to_string(),
            cause,
        })?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(SlurmError::Failed {
            command: format!("{program} {}", args.join(" ")),
            stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
        })
    }
}

/// The `sbatch` options of `section`, in the order given, without the per-run ones.
pub fn sbatch_options(section: &LauncherSection) -> Vec<String> {
    let mut o = Vec::new();
    if let Some(p) = &section.partition {
        o.push(format!("--partition={p}"));
    }
    if let Some(a) = &section.account {
        o.push(format!("--account={a}"));
    }
    if let Some(t) = &section.time_limit {
        o.push(format!("--time={t}"));
    }
    o.push(format!(
        "--cpus-per-task={}",
        section.cpus_per_run.unwrap_or(1)
    ));
    o.push(format!("--signal=B:USR1@{}", section.grace.unwrap_or(120)));
    o.extend(section.sbatch_options.iter().cloned());
    o
}

/// Ask Slurm whether it would accept jobs with the options of `section` (`sbatch
/// --test-only`), before anything is recorded: the error names Slurm's reason.
pub async fn check_options(section: &LauncherSection) -> Result<(), SlurmError> {
    let mut args = sbatch_options(section);
    args.extend(["--test-only".to_string(), "--wrap=true".to_string()]);
    slurm("sbatch", &args).await.map(|_| ())
}

/// What one run's watcher shares with the launcher's calls.
#[derive(Debug, Default)]
struct Watch {
    /// The Slurm job id of the current submission.
    job: Option<String>,
    /// A stop or kill was asked for: an exit after SIGUSR1 is not resubmitted.
    stopping: bool,
}

/// Workers as Slurm batch jobs.
pub struct SlurmLauncher {
    store: Store,
    db: PathBuf,
    program: PathBuf,
    section: LauncherSection,
    poll: Duration,
    env: Vec<(&'static str, String)>,
    watches: BTreeMap<i64, Arc<Mutex<Watch>>>,
    /// Runs launched but not yet submitted: launched together, they go as one job array.
    batch: Arc<Mutex<Vec<Pending>>>,
}

/// A run waiting for its first submission, and where its Slurm job goes.
struct Pending {
    job: Submission,
    started: tokio::sync::oneshot::Sender<anyhow::Result<Start>>,
}

/// How a run's watch begins.
enum Start {
    /// Submitted now, as this job (`1234`, or `1234_5` of an array).
    Submitted(String),
    /// Its job from an earlier `polydem run` is still queued or running.
    Attached(String),
}

/// How long the launcher waits for further runs to join a job array.
const BATCH_WINDOW: Duration = Duration::from_millis(200);

impl SlurmLauncher {
    /// Submit workers of `db`'s runs as `program worker --remote`, with the options of
    /// `section` and `env` in their batch script's environment, watching them every `poll`.
    pub fn new(
        store: Store,
        program: PathBuf,
        section: LauncherSection,
        poll: Duration,
        env: Vec<(&'static str, String)>,
    ) -> Self {
        // The batch jobs start in other folders, on other hosts: every path they get is
        // absolute.
        let db = std::path::absolute(store.path()).unwrap_or_else(|_| store.path().to_owned());
        Self {
            db,
            store,
            program,
            section,
            poll,
            env,
            watches: BTreeMap::new(),
            batch: Arc::new(Mutex::new(Vec::new())),
        }
    }

    /// Mark the run as stopping (its next exit is not resubmitted); its current Slurm job.
    fn stopping(&self, run_id: i64) -> Option<String> {
        let mut w = lock(self.watches.get(&run_id)?);
        w.stopping = true;
        w.job.clone()
    }

    /// Threads each worker steps on: its CPUs.
    pub fn cpus(&self) -> usize {
        self.section
            .cpus_per_run
            .and_then(|c| usize::try_from(c).ok())
            .unwrap_or(1)
    }
}

impl Launcher for SlurmLauncher {
    fn launch(
        &mut self,
        run_id: i64,
        _threads: usize,
        events: UnboundedSender<Message>,
    ) -> anyhow::Result<()> {
        let watch = Arc::new(Mutex::new(Watch::default()));
        self.watches.insert(run_id, Arc::clone(&watch));
        let job = Submission {
            store: self.store.clone(),
            db: self.db.clone(),
            program: self.program.clone(),
            options: sbatch_options(&self.section),
            env: self.env.clone(),
            cpus: self.cpus(),
            run_id,
            dir: remote::run_dir(&self.db, run_id),
        };
        let (started, first) = tokio::sync::oneshot::channel();
        let flush = {
            let mut batch = self.batch.lock().unwrap_or_else(|p| p.into_inner());
            batch.push(Pending {
                job: job.clone(),
                started,
            });
            batch.len() == 1
        };
        if flush {
            let batch = Arc::clone(&self.batch);
            tokio::spawn(async move {
                tokio::time::sleep(BATCH_WINDOW).await;
                let pending = std::mem::take(&mut *batch.lock().unwrap_or_else(|p| p.into_inner()));
                submit_together(pending).await;
            });
        }
        let poll = self.poll;
        tokio::spawn(async move {
            let begun = match first.await {
                Ok(Ok(start)) => job.watch(&watch, start, poll).await,
                Ok(Err(e)) => Err(e),
                Err(_) => Err(anyhow::anyhow!(
                    "the submission of run {run_id} was dropped"
                )),
            };
            let (code, signal, tail) = match begun {
                Ok(end) => end,
                Err(e) => (None, None, format!("{e:#}")),
            };
            let _ = events.send(Message::Exited {
                run_id,
                code,
                signal,
                stderr_tail: tail,
            });
        });
        Ok(())
    }

    fn stop(&mut self, run_id: i64) {
        if let Some(job) = self.stopping(run_id) {
            tokio::spawn(async move { stop_job(&job).await });
        }
    }

    fn kill(&mut self, run_id: i64) {
        if let Some(job) = self.stopping(run_id) {
            tokio::spawn(async move {
                let args = ["--signal=KILL".to_string(), "--full".to_string(), job];
                if let Err(e) = slurm("scancel", &args).await {
                    tracing::warn!("{e}");
                }
            });
        }
    }

    fn leaves_locked_runs(&self) -> bool {
        false
    }

    fn forget(&mut self, run_id: i64) {
        self.watches.remove(&run_id);
    }
}

/// Slurm as the status and cancel commands ask it about a run's job.
pub const BATCH: BatchSystem = BatchSystem {
    prefix: "slurm",
    name: "Slurm",
    state: |job| Box::pin(job_state(job)),
    stop: |job| Box::pin(stop_job(job)),
};

/// Ask the worker of Slurm job `job` to checkpoint and exit: SIGTERM through the batch script,
/// or, for a job still waiting, cancel it.
pub async fn stop_job(job: &str) {
    let pending = job_state(job).await.is_some_and(|s| s == "PENDING");
    let args: Vec<String> = if pending {
        vec![job.to_string()]
    } else {
        vec!["--batch".into(), "--signal=TERM".into(), job.to_string()]
    };
    if let Err(e) = slurm("scancel", &args).await {
        tracing::warn!("{e}");
    }
}

/// The job's state as `squeue` shows it (`PENDING`, `RUNNING`, …); `None` once it has ended
/// (`squeue` lists only jobs that have not), or if `squeue` cannot say.
pub async fn job_state(job: &str) -> Option<String> {
    job_listing(job).await.map(|l| l.0)
}

/// The job's state and the reason it waits (`BeginTime`, `Priority`, `None`, …).
async fn job_listing(job: &str) -> Option<(String, String)> {
    let args = [
        "--noheader".to_string(),
        "--array".to_string(),
        format!("--jobs={job}"),
        "--format=%T %r".to_string(),
    ];
    let out = slurm("squeue", &args).await.ok()?;
    let line = out.lines().next()?.trim().to_string();
    let (state, reason) = line.split_once(' ').unwrap_or((line.as_str(), ""));
    (!state.is_empty()).then(|| (state.to_string(), reason.trim().to_string()))
}

/// Whether a job in `state` will not run again.
fn ended(state: &str) -> bool {
    matches!(
        state,
        "COMPLETED"
            | "FAILED"
            | "CANCELLED"
            | "TIMEOUT"
            | "NODE_FAIL"
            | "OUT_OF_MEMORY"
            | "BOOT_FAIL"
            | "DEADLINE"
            | "PREEMPTED"
            | "SPECIAL_EXIT"
    )
}

/// One run's submissions.
#[derive(Clone)]
struct Submission {
    store: Store,
    db: PathBuf,
    program: PathBuf,
    options: Vec<String>,
    env: Vec<(&'static str, String)>,
    cpus: usize,
    run_id: i64,
    dir: PathBuf,
}

impl Submission {
    /// Submit the run (or attach to its live job), ingest what its workers leave, resubmit it
    /// after each time limit, and return how its last worker ended: (exit code, signal, error
    /// text). One loop over one run's Slurm jobs, long on purpose: requeue, end, resubmission
    /// and outcome all act on the same current job and allocation count.
    async fn watch(
        &self,
        watch: &Mutex<Watch>,
        start: Start,
        poll: Duration,
    ) -> anyhow::Result<(Option<i32>, Option<i32>, String)> {
        let mut job = match start {
            Start::Attached(job) => {
                tracing::info!(run = self.run_id, "attached to its Slurm job {job}");
                job
            }
            Start::Submitted(job) => job,
        };
        let stopping = {
            let mut w = lock(watch);
            w.job = Some(job.clone());
            w.stopping
        };
        if stopping {
            // Stopped while it was being submitted.
            stop_job(&job).await;
        }
        let mut allocations = 1u32;
        loop {
            tokio::time::sleep(poll).await;
            self.ingest().await?;
            let listed = job_listing(&job).await;
            let state = listed.as_ref().map(|l| l.0.clone());
            match listed {
                Some((s, reason)) if s == "PENDING" && reason == "BeginTime" => {
                    // Requeued (preempted, a node failure, `scontrol requeue`): Slurm holds it
                    // about two minutes unless its start time is reset, which works once the
                    // job is pending again.
                    let args = [
                        "update".to_string(),
                        format!("jobid={job}"),
                        "starttime=now".to_string(),
                    ];
                    if slurm("scontrol", &args).await.is_ok() {
                        tracing::info!(
                            run = self.run_id,
                            "Slurm job {job} requeued: starting it again now"
                        );
                    }
                    continue;
                }
                Some((s, _)) if !ended(&s) => continue,
                _ => {}
            }
            // The job has ended: what its worker left is final.
            self.ingest().await?;
            let exit = read_exit(&self.dir, &job);
            let outcome = remote::read_outcome(&self.dir)?;
            let stopping = lock(watch).stopping;
            let row = self.store.run(self.run_id).await?;
            let (cancelled, done) = (row.cancelled_at.is_some(), row.status == RunStatus::Done);
            match exit {
                Some((code, cause))
                    if code == crate::worker::EXIT_INTERRUPTED
                        && cause == "usr1"
                        && !stopping
                        && !cancelled
                        && !done =>
                {
                    allocations += 1;
                    job = self.submit().await?;
                    tracing::info!(
                        run = self.run_id,
                        "time limit: continuing in allocation {allocations}, Slurm job {job}"
                    );
                    lock(watch).job = Some(job.clone());
                    continue;
                }
                _ => {}
            }
            if let Some(o) = &outcome {
                if !done {
                    self.store
                        .set_status(self.run_id, o.status, o.error.as_deref())
                        .await?;
                }
            }
            let tail = output_tail(&self.dir, &job);
            return Ok(match exit {
                Some((code, _)) if code > 128 => (None, Some(code - 128), tail),
                Some((code, _)) => (Some(code), None, tail),
                None if stopping || cancelled => {
                    // Cancelled while it waited: nothing ran.
                    self.store
                        .set_status(self.run_id, RunStatus::Interrupted, None)
                        .await?;
                    (Some(crate::worker::EXIT_INTERRUPTED), None, String::new())
                }
                None => (
                    None,
                    None,
                    format!(
                        "Slurm job {job} ended ({}) without its worker's exit status{}",
                        state.as_deref().unwrap_or("no longer listed by squeue"),
                        if tail.is_empty() {
                            String::new()
                        } else {
                            format!(": {tail}")
                        }
                    ),
                ),
            });
        }
    }

    /// Commit what the worker left in the run's folder.
    async fn ingest(&self) -> anyhow::Result<()> {
        let report = remote::ingest(&self.store, self.run_id, &self.dir, KEEP_CHECKPOINTS).await?;
        if report.duplicates > 0 {
            tracing::debug!(
                run = self.run_id,
                "{} bundle(s) already committed",
                report.duplicates
            );
        }
        Ok(())
    }

    /// Hand the run over and write its batch script; the script's path.
    async fn prepare(&self) -> anyhow::Result<PathBuf> {
        let run = self.store.run(self.run_id).await?;
        let newest = self.store.checkpoints(self.run_id).await?;
        remote::hand_over(&self.dir, &run, newest.first())?;
        let script = self.dir.join("slurm-job.sh");
        std::fs::write(
            &script,
            batch_script(
                &self.program,
                &self.db,
                (self.run_id, self.cpus),
                &self.dir,
                &self.env,
            ),
        )?;
        Ok(script)
    }

    /// The run's Slurm job from an earlier session, if it is still queued or running.
    async fn live_job(&self) -> anyhow::Result<Option<String>> {
        let run = self.store.run(self.run_id).await?;
        let Some(job) = run
            .launcher_job
            .as_deref()
            .and_then(|j| j.strip_prefix(BATCH.prefix)?.strip_prefix(':'))
        else {
            return Ok(None);
        };
        Ok(match job_state(job).await {
            Some(state) if !ended(&state) => Some(job.to_string()),
            _ => None,
        })
    }

    /// Hand the run over and submit its worker as a job of its own; the Slurm job id.
    async fn submit(&self) -> anyhow::Result<String> {
        let script = self.prepare().await?;
        let mut args = vec![
            "--parsable".to_string(),
            format!("--job-name=polydem-run-{}", self.run_id),
            // The script sends its output to the run's folder itself.
            "--output=/dev/null".to_string(),
            format!("--chdir={}", self.dir.display()),
            "--requeue".to_string(),
        ];
        args.extend(self.options.iter().cloned());
        args.push(script.display().to_string());
        let out = slurm("sbatch", &args).await?;
        // `--parsable` prints `id` or `id;cluster`.
        let job = out.trim().split(';').next().unwrap_or_default().to_string();
        if job.is_empty() {
            anyhow::bail!("sbatch printed no job id for run {}", self.run_id);
        }
        self.store
            .set_launcher_job(self.run_id, Some(&BATCH.record(&job.to_string())))
            .await?;
        tracing::info!(run = self.run_id, "submitted as Slurm job {job}");
        Ok(job)
    }
}

/// Start the runs launched together: attach those whose job from an earlier session is still
/// queued or running, submit the others as one job array (or, alone, as one job).
async fn submit_together(pending: Vec<Pending>) {
    let mut fresh = Vec::new();
    for p in pending {
        match p.job.live_job().await {
            Ok(Some(job)) => {
                let _ = p.started.send(Ok(Start::Attached(job)));
            }
            Ok(None) => fresh.push(p),
            Err(e) => {
                let _ = p.started.send(Err(e));
            }
        }
    }
    match fresh.len() {
        0 => {}
        1 => {
            let p = fresh.remove(0);
            let job = p.job.submit().await.map(Start::Submitted);
            let _ = p.started.send(job);
        }
        _ => match submit_array(&fresh).await {
            Ok(ids) => {
                for (p, id) in fresh.into_iter().zip(ids) {
                    let _ = p.started.send(Ok(Start::Submitted(id)));
                }
            }
            Err(e) => {
                let text = format!("{e:#}");
                for p in fresh {
                    let _ = p.started.send(Err(anyhow::anyhow!("{text}")));
                }
            }
        },
    }
}

/// Submit `runs` (of one database, with the same options) as one job array whose task k runs
/// the worker of `runs[k]`; the task ids (`1234_0`, `1234_1`, …).
async fn submit_array(runs: &[Pending]) -> anyhow::Result<Vec<String>> {
    let first = &runs[0].job;
    let mut cases = String::new();
    for (k, p) in runs.iter().enumerate() {
        let script = p.job.prepare().await?;
        let quoted = format!("'{}'", script.display().to_string().replace('\'', r"'\''"));
        cases.push_str(&format!("    {k}) exec /bin/bash {quoted} ;;\n"));
    }
    let folder = first.dir.parent().unwrap_or(&first.dir).to_path_buf();
    let ids: Vec<String> = runs.iter().map(|p| p.job.run_id.to_string()).collect();
    let script = folder.join(format!(
        "slurm-array-{}.sh",
        ids.join("-").chars().take(80).collect::<String>()
    ));
    std::fs::write(
        &script,
        format!(
            "#!/bin/bash\n# Runs {} of this database as one job array, written by `polydem run \
             --launcher slurm`.\ncase \"$SLURM_ARRAY_TASK_ID\" in\n{cases}esac\necho \"no run for array task $SLURM_ARRAY_TASK_ID\" >&2\nexit 1\n",
            ids.join(", ")
        ),
    )?;
    let mut args = vec![
        "--parsable".to_string(),
        format!("--array=0-{}", runs.len() - 1),
        "--job-name=polydem-runs".to_string(),
        "--output=/dev/null".to_string(),
        format!("--chdir={}", folder.display()),
        "--requeue".to_string(),
    ];
    args.extend(first.options.iter().cloned());
    args.push(script.display().to_string());
    let out = slurm("sbatch", &args).await?;
    let array = out.trim().split(';').next().unwrap_or_default().to_string();
    if array.is_empty() {
        anyhow::bail!(
            "sbatch printed no job id for the array of runs {}",
            ids.join(", ")
        );
    }
    let mut tasks = Vec::new();
    for (k, p) in runs.iter().enumerate() {
        let task = format!("{array}_{k}");
        p.job
            .store
            .set_launcher_job(p.job.run_id, Some(&BATCH.record(&task.to_string())))
            .await?;
        tracing::info!(
            run = p.job.run_id,
            "submitted as task {k} of the Slurm job array {array}"
        );
        tasks.push(task);
    }
    Ok(tasks)
}

fn lock(w: &Mutex<Watch>) -> std::sync::MutexGuard<'_, Watch> {
    w.lock().unwrap_or_else(|p| p.into_inner())
}

/// The batch script of a run's worker: it passes SIGUSR1 (the time limit's warning) and
/// SIGTERM (a stop) on to the worker, and records the worker's exit status and which signal
/// came in `exit-JOBID`.
fn batch_script(
    program: &Path,
    db: &Path,
    (run_id, cpus): (i64, usize),
    dir: &Path,
    env: &[(&str, String)],
) -> String {
    let quote = |s: &str| format!("'{}'", s.replace('\'', r"'\''"));
    let q = |p: &Path| quote(&p.display().to_string());
    let (program, db, dir) = (q(program), q(db), q(dir));
    let exports: String = env
        .iter()
        .map(|(k, v)| format!("export {k}={}\n", quote(v)))
        .collect();
    format!(
        r#"#!/bin/bash
# The worker of polydem run {run_id}, written by `polydem run --launcher slurm`.
if [ -n "$SLURM_ARRAY_JOB_ID" ]; then
    key="${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
else
    key="$SLURM_JOB_ID"
fi
exec >>{dir}/slurm-"$key".out 2>&1
{exports}rm -f {dir}/exit-"$key"
cause=none
{program} worker --remote --db {db} --run {run_id} --threads {cpus} &
pid=$!
trap 'cause=usr1; kill -USR1 "$pid" 2>/dev/null' USR1
trap 'cause=term; kill -TERM "$pid" 2>/dev/null' TERM
while :; do
    wait "$pid"; code=$?
    kill -0 "$pid" 2>/dev/null || break
done
wait "$pid" 2>/dev/null; last=$?
[ "$last" -ne 127 ] && code=$last
printf '%s %s\n' "$code" "$cause" > {dir}/.exit-"$key".tmp
mv {dir}/.exit-"$key".tmp {dir}/exit-"$key"
exit "$code"
"#
    )
}

/// The worker's exit status and the signal the batch script passed on, if it recorded them.
fn read_exit(dir: &Path, job: &str) -> Option<(i32, String)> {
    let text = std::fs::read_to_string(dir.join(format!("exit-{job}"))).ok()?;
    let mut words = text.split_whitespace();
    let code = words.next()?.parse().ok()?;
    Some((code, words.next().unwrap_or("none").to_string()))
}

/// The last lines of the job's output (the worker's log), or its error lines if it logged any.
fn output_tail(dir: &Path, job: &str) -> String {
    let Ok(text) = std::fs::read_to_string(dir.join(format!("slurm-{job}.out"))) else {
        return String::new();
    };
    let errors: Vec<&str> = text
        .lines()
        .filter(|l| {
            let l = l.trim_start();
            l.starts_with("ERROR") || l.starts_with("error:") || l.contains("panicked")
        })
        .collect();
    if let Some(last) = errors.last() {
        return last.to_string();
    }
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(TAIL_LINES)..].join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_follow_the_launcher_table() {
        let section = LauncherSection {
            partition: Some("long".into()),
            account: None,
            time_limit: Some("2-00:00:00".into()),
            cpus_per_run: Some(4),
            grace: Some(300),
            sbatch_options: vec!["--qos=big".into()],
        };
        assert_eq!(
            sbatch_options(&section),
            [
                "--partition=long",
                "--time=2-00:00:00",
                "--cpus-per-task=4",
                "--signal=B:USR1@300",
                "--qos=big"
            ]
        );
        let defaults = sbatch_options(&LauncherSection::default());
        assert_eq!(defaults, ["--cpus-per-task=1", "--signal=B:USR1@120"]);
    }

    #[test]
    fn the_exit_record_names_the_status_and_the_signal() {
        let dir = tempfile::tempdir().expect("tempdir");
        std::fs::write(dir.path().join("exit-17"), "3 usr1\n").expect("write");
        assert_eq!(read_exit(dir.path(), "17"), Some((3, "usr1".into())));
        assert_eq!(read_exit(dir.path(), "18"), None);
        let script = batch_script(
            Path::new("/opt/polydem"),
            Path::new("/data/it's.db"),
            (5, 2),
            Path::new("/data/it's.runs/run-5"),
            &[("POLYDEM_BUILD", "ab@1:2".into())],
        );
        assert!(
            script.contains("\nexport POLYDEM_BUILD='ab@1:2'\n"),
            "{script}"
        );
        assert!(script.contains(
            "'/opt/polydem' worker --remote --db '/data/it'\\''s.db' --run 5 --threads 2"
        ));
    }
}
