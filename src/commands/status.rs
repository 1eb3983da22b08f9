//! `polydem status`: the runs of the database with state, progress, rate, ETA and error.
//!
//! Opens the database read-only, so it can run while a job is writing (WAL readers never block
//! the writers) and never changes the file. A run recorded as `running` whose worker process is
//! gone (the machine rebooted, `kill -9`) is shown as `stale`: the next `polydem run` or
//! `resume` continues it from its last checkpoint.

use super::output::Out;
use crate::cli::StatusArgs;
use crate::scheduler::BatchJob;
use crate::store::{RunRow, RunStatus, Store, StoreError};
use anyhow::Context;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Longest error excerpt printed per run (characters).
const ERROR_WIDTH: usize = 72;

/// Print one line per run and a summary (or, with `--json`, a JSON array of the runs).
pub fn run(args: &StatusArgs) -> anyhow::Result<()> {
    for s in &args.statuses {
        if s != "stale" && s != "cancelled" && s.parse::<RunStatus>().is_err() {
            anyhow::bail!(
                "--status {s}: unknown status; allowed: queued, running, done, failed, interrupted, stale, cancelled"
            );
        }
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let (runs, now, attempts) = runtime.block_on(async {
        let store = open(&args.db).await?;
        let runs = store.all_runs().await;
        let now = store.now().await;
        let attempts = match args.run {
            Some(id) => Some(store.attempts(id).await),
            None => None,
        };
        store.close().await;
        anyhow::Ok((runs?, now?, attempts.transpose()?))
    })?;
    if let Some(id) = args.run {
        if !runs.iter().any(|r| r.id == id) {
            anyhow::bail!(
                "--run {id}: no such run in {}; polydem status --db {} lists them",
                args.db.display(),
                args.db.display()
            );
        }
    }
    let now = seconds(&now).unwrap_or(0.0);
    let batch = runtime.block_on(batch_states(&runs));
    let views: Vec<View> = runs
        .iter()
        .map(|r| View::of(r, now, &batch))
        .filter(|v| args.job.as_ref().is_none_or(|j| &v.run.job_name == j))
        .filter(|v| args.statuses.is_empty() || args.statuses.iter().any(|s| s == v.state))
        .filter(|v| args.run.is_none_or(|id| v.run.id == id))
        .collect();
    if let Some(job) = &args.job {
        if !runs.iter().any(|r| &r.job_name == job) {
            let mut names: Vec<&str> = runs.iter().map(|r| r.job_name.as_str()).collect();
            names.dedup();
            anyhow::bail!(
                "--job {job}: no such job in {}; jobs: {}",
                args.db.display(),
                names.join(", ")
            );
        }
    }
    let attempts = attempts.unwrap_or_default();
    let text = if args.json {
        json(&views, args.run.map(|_| attempts.as_slice()))?
    } else {
        let mut text = table(&views, &args.db.display().to_string());
        if let Some(id) = args.run {
            text.push_str(&attempt_lines(id, &attempts));
        }
        text
    };
    let mut out = Out::default();
    out.write(&text);
    out.finish()
}

/// Every run of the database as `status --json` prints them (state, progress, rate, ETA,
/// elapsed), read on `store`: what a dashboard polls.
pub(crate) async fn runs_json(store: &Store) -> anyhow::Result<String> {
    let runs = store.all_runs().await?;
    let now = seconds(&store.now().await?).unwrap_or(0.0);
    let batch = batch_states(&runs).await;
    let views: Vec<View> = runs.iter().map(|r| View::of(r, now, &batch)).collect();
    json(&views, None)
}

/// Open read-only, turning a missing file into a message that says how to make one.
pub(crate) async fn open(db: &std::path::Path) -> anyhow::Result<Store> {
    match Store::open_read_only(db).await {
        Ok(store) => Ok(store),
        Err(StoreError::Missing { path }) => Err(anyhow::anyhow!(
            "no database at {} (run a job first: polydem run jobs/quickstart.toml, or pass \
             --db PATH)",
            path.display()
        )),
        Err(e) => Err(e.into()),
    }
}

/// A run as shown: its row, its state (the status, or `stale` for a `running` run whose worker
/// is gone) and the rates derived from its wall-clock stamps.
#[derive(Debug, Serialize)]
struct View<'a> {
    #[serde(skip)]
    run: &'a RunRow,
    state: &'static str,
    /// The batch job running it (`slurm 1234 RUNNING`), if a batch system runs it.
    batch: Option<String>,
    /// Steps per second of the latest attempt.
    rate: Option<f64>,
    /// Seconds to the end at that rate (running runs only).
    eta: Option<f64>,
    /// Seconds since the run first started (to its last update once it has stopped).
    elapsed: Option<f64>,
    /// Seconds since the last update.
    updated_ago: Option<f64>,
}

/// The state (`PENDING`, `RUNNING`, …) of each running run's batch job that its batch system
/// still lists, by the run's `launcher_job`; empty without batch runs (or when the system
/// cannot say).
async fn batch_states(runs: &[RunRow]) -> BTreeMap<String, String> {
    let mut out = BTreeMap::new();
    for r in runs.iter().filter(|r| r.status == RunStatus::Running) {
        if let Some(job) = BatchJob::of(r.launcher_job.as_deref()) {
            if let Some(state) = job.state().await {
                out.insert(job.to_string(), state);
            }
        }
    }
    out
}

impl<'a> View<'a> {
    fn of(run: &'a RunRow, now: f64, batch: &BTreeMap<String, String>) -> Self {
        let updated = run.updated_at.as_deref().and_then(seconds);
        let job = BatchJob::of(run.launcher_job.as_deref());
        let batch_state = job.and_then(|j| batch.get(&j.to_string())).cloned();
        let state = match run.status {
            RunStatus::Done => "done",
            _ if run.cancelled_at.is_some() => "cancelled",
            // A worker on a node: alive while Slurm lists its job.
            RunStatus::Running if job.is_some() => {
                if batch_state.is_some() {
                    "running"
                } else {
                    "stale"
                }
            }
            RunStatus::Running if !run.worker_pid.is_some_and(|p| is_worker(p, run.id)) => "stale",
            s => s.as_str(),
        };
        let live = state == "running";
        // An attempt that made no step (it failed or was refused at its start) has no rate,
        // not a rate of 0.
        let made = run.step.saturating_sub(run.attempt_start_step.unwrap_or(0));
        let rate = match (run.attempt_started_at.as_deref().and_then(seconds), updated) {
            (Some(a), Some(u)) if u > a && made > 0 => Some(made as f64 / (u - a)),
            _ => None,
        };
        let eta = rate
            .filter(|&r| live && r > 0.0)
            .map(|r| run.total_steps.saturating_sub(run.step) as f64 / r);
        let end = if live { Some(now) } else { updated };
        let elapsed = match (run.started_at.as_deref().and_then(seconds), end) {
            (Some(s), Some(e)) => Some((e - s).max(0.0)),
            _ => None,
        };
        Self {
            run,
            state,
            batch: job.map(|job| match batch_state {
                Some(st) => format!("{job} {st}"),
                None => job.to_string(),
            }),
            rate,
            eta,
            elapsed,
            updated_ago: updated.map(|u| (now - u).max(0.0)),
        }
    }
}

/// Whether `pid` is this machine's `polydem worker` process of run `run_id` (its command line
/// says so): a recorded pid alone may have been reused after a reboot.
fn is_worker(pid: u32, run_id: i64) -> bool {
    let Ok(cmdline) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
        return false;
    };
    let args: Vec<&[u8]> = cmdline.split(|&b| b == 0).collect();
    let id = run_id.to_string();
    args.iter().any(|a| *a == b"worker")
        && args
            .windows(2)
            .any(|w| w[0] == b"--run" && w[1] == id.as_bytes())
}

/// Seconds since the epoch of a catalogue time stamp (`YYYY-MM-DDTHH:MM:SS.sssZ`, UTC).
fn seconds(stamp: &str) -> Option<f64> {
    let (date, time) = stamp.trim_end_matches('Z').split_once('T')?;
    let mut d = date.splitn(3, '-').map(|x| x.parse::<i64>().ok());
    let (y, m, day) = (d.next()??, d.next()??, d.next()??);
    let mut t = time.splitn(3, ':');
    let (h, min) = (
        t.next()?.parse::<f64>().ok()?,
        t.next()?.parse::<f64>().ok()?,
    );
    let sec = t.next()?.parse::<f64>().ok()?;
    // Days from the civil date (proleptic Gregorian), H. Hinnant's algorithm.
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + day - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    Some(days as f64 * 86_400.0 + h * 3600.0 + min * 60.0 + sec)
}

/// A duration for the table: `42 s`, `12 min`, `3.5 h`, `2.1 d`.
pub(crate) fn duration(s: Option<f64>) -> String {
    match s {
        None => "-".into(),
        Some(s) if s < 120.0 => format!("{s:.0} s"),
        Some(s) if s < 7200.0 => format!("{:.0} min", s / 60.0),
        Some(s) if s < 172_800.0 => format!("{:.1} h", s / 3600.0),
        Some(s) => format!("{:.1} d", s / 86_400.0),
    }
}

/// A run as printed by `--json`: every field of [`RunRow`], its parameters and swept values as
/// JSON objects (not strings), `progress` in [0, 1], the shown state and the rates.
#[derive(Serialize)]
struct JsonRun<'a> {
    #[serde(flatten)]
    run: &'a RunRow,
    params: serde_json::Value,
    swept: serde_json::Value,
    progress: f64,
    #[serde(flatten)]
    view: &'a View<'a>,
}

/// The `--json` output: a pretty-printed array, one object per run, ordered by id.
/// One line per attempt of run `id`: when, from which step, which build, where.
fn attempt_lines(id: i64, attempts: &[crate::store::AttemptRow]) -> String {
    if attempts.is_empty() {
        return format!("run {id}: no attempt recorded (none has started, or they ran before polydem recorded builds)\n");
    }
    let mut out = format!("attempts of run {id}:\n");
    for a in attempts {
        let _ = writeln!(out, "  {}  {}", a.attempt, a.describe());
        if let Some(t) = &a.time_use {
            let _ = writeln!(out, "     time: {t}");
        }
    }
    out
}

/// With `attempts` (for `--run`), each row also lists the run's attempts.
fn json(views: &[View], attempts: Option<&[crate::store::AttemptRow]>) -> anyhow::Result<String> {
    let rows: Vec<JsonRun<'_>> = views
        .iter()
        .map(|v| JsonRun {
            run: v.run,
            params: serde_json::from_str(&v.run.params_json).unwrap_or(serde_json::Value::Null),
            swept: serde_json::from_str(&v.run.run_key).unwrap_or(serde_json::Value::Null),
            progress: v.run.progress(),
            view: v,
        })
        .collect();
    let mut value = serde_json::to_value(&rows).context("encoding the runs as JSON")?;
    for row in value.as_array_mut().into_iter().flatten() {
        if let Some(o) = row.as_object_mut() {
            o.remove("params_json");
            o.remove("run_key");
            if let Some(attempts) = attempts {
                o.insert(
                    "attempts_recorded".into(),
                    serde_json::to_value(attempts).context("encoding the attempts as JSON")?,
                );
            }
        }
    }
    let mut s = serde_json::to_string_pretty(&value).context("encoding the runs as JSON")?;
    s.push('\n');
    Ok(s)
}

const HEADER: [&str; 11] = [
    "id", "job", "swept", "status", "progress", "rate", "ETA", "elapsed", "updated", "attempts",
    "error",
];

/// The text output: a header, one aligned line per run, and a summary line.
fn table(views: &[View], db: &str) -> String {
    if views.is_empty() {
        return format!("no runs in {db}\n");
    }
    let rows: Vec<[String; 11]> = views.iter().map(cells).collect();
    let mut widths = HEADER.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: [&str; 11]| {
        let mut l = String::new();
        for (i, (cell, w)) in cells.iter().zip(widths).enumerate() {
            let last = i + 1 == cells.len();
            match i {
                // Numbers right-aligned.
                0 | 5 | 6 | 7 | 9 => {
                    let _ = write!(l, "{cell:>w$}");
                }
                _ if last => l.push_str(cell),
                _ => {
                    let _ = write!(l, "{cell:<w$}");
                }
            }
            if !last {
                l.push_str("  ");
            }
        }
        out.push_str(l.trim_end());
        out.push('\n');
    };
    line(HEADER);
    for row in &rows {
        line(row.each_ref().map(String::as_str));
    }
    out.push_str(&summary(views));
    out
}

fn cells(v: &View) -> [String; 11] {
    let r = v.run;
    [
        r.id.to_string(),
        r.job_name.clone(),
        swept(&r.run_key),
        match &v.batch {
            Some(b) => format!("{} ({b})", v.state),
            None => v.state.to_string(),
        },
        format!(
            "{}/{} ({:.1}%)",
            r.step,
            r.total_steps,
            100.0 * r.progress()
        ),
        v.rate.map_or_else(|| "-".into(), |x| format!("{x:.0}/s")),
        duration(v.eta),
        duration(v.elapsed),
        v.updated_ago
            .map_or_else(|| "-".into(), |a| format!("{} ago", duration(Some(a)))),
        r.attempts.to_string(),
        r.error.as_deref().map(first_line).unwrap_or_default(),
    ]
}

/// `N runs: a done, b running, …` over the states present, in lifecycle order.
fn summary(views: &[View]) -> String {
    let order = [
        "done",
        "running",
        "stale",
        "queued",
        "interrupted",
        "failed",
    ];
    let parts: Vec<String> = order
        .iter()
        .filter_map(|s| {
            let n = views.iter().filter(|v| v.state == *s).count();
            (n > 0).then(|| format!("{n} {s}"))
        })
        .collect();
    let hint = if views.iter().any(|v| v.state == "failed") {
        "; retry failed runs with: polydem resume --retry-failed"
    } else {
        ""
    };
    format!("{} run(s): {}{hint}\n", views.len(), parts.join(", "))
}

/// The swept values of a run key (`{"lambda":2.3,"seed":1}` → `lambda=2.3 seed=1`); `-` for a
/// run without sweep; the key itself if it is not a JSON object.
pub(crate) fn swept(run_key: &str) -> String {
    match serde_json::from_str::<serde_json::Value>(run_key) {
        Ok(serde_json::Value::Object(map)) if map.is_empty() => "-".into(),
        Ok(serde_json::Value::Object(map)) => map
            .iter()
            .map(|(k, v)| match v {
                serde_json::Value::String(s) => format!("{k}={s}"),
                other => format!("{k}={other}"),
            })
            .collect::<Vec<_>>()
            .join(" "),
        _ => run_key.to_string(),
    }
}

/// The first line of an error text, cut to [`ERROR_WIDTH`] characters with an ellipsis.
fn first_line(error: &str) -> String {
    let line = error.lines().next().unwrap_or("").trim_end();
    let more_lines = error.trim_end().lines().nth(1).is_some();
    if line.chars().count() > ERROR_WIDTH {
        let cut: String = line.chars().take(ERROR_WIDTH - 1).collect();
        format!("{cut}…")
    } else if more_lines {
        format!("{line} …")
    } else {
        line.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(id: i64, run_key: &str, status: RunStatus, step: u64, error: Option<&str>) -> RunRow {
        RunRow {
            id,
            job_id: 1,
            job_name: "quickstart".into(),
            run_key: run_key.into(),
            params_json: r#"{"scene":{"kind":"slow_shear"}}"#.into(),
            status,
            attempts: 1,
            total_steps: 1000,
            step,
            last_checkpoint_step: Some(step),
            error: error.map(str::to_string),
            worker_pid: None,
            updated_at: Some("2026-12-14T10:00:10.000Z".into()),
            dt: None,
            started_at: Some("2026-12-14T09:59:00.000Z".into()),
            attempt_started_at: Some("2026-12-14T10:00:00.000Z".into()),
            attempt_start_step: Some(0),
            cancelled_at: None,
            launcher_job: None,
        }
    }

    #[test]
    fn swept_values_compact() {
        assert_eq!(swept(r#"{"lambda":2.3,"seed":1}"#), "lambda=2.3 seed=1");
        assert_eq!(swept(r#"{"axis":"H"}"#), "axis=H");
        assert_eq!(swept("{}"), "-");
        assert_eq!(swept("plain"), "plain");
    }

    #[test]
    fn error_first_line_truncated() {
        assert_eq!(first_line("boom\nat step 3"), "boom …");
        let long = "x".repeat(200);
        assert_eq!(first_line(&long).chars().count(), ERROR_WIDTH);
    }

    #[test]
    fn time_stamps_and_rates() {
        let a = seconds("2026-12-14T10:00:00.000Z").unwrap();
        let b = seconds("2026-12-15T10:00:01.500Z").unwrap();
        assert_eq!(b - a, 86_401.5);
        assert_eq!(seconds("1970-01-01T00:00:00.000Z"), Some(0.0));
        let r = row(1, "{}", RunStatus::Done, 250, None);
        let v = View::of(&r, a + 100.0, &BTreeMap::new());
        assert_eq!(v.rate, Some(25.0));
        assert_eq!(
            v.elapsed,
            Some(70.0),
            "a stopped run's elapsed ends at its last update"
        );
        assert_eq!(v.eta, None);
    }

    #[test]
    fn an_attempt_that_made_no_step_has_no_rate() {
        let mut r = row(4, "{}", RunStatus::Failed, 250, Some("refused"));
        r.attempt_start_step = Some(250);
        let v = View::of(&r, 0.0, &BTreeMap::new());
        assert_eq!(v.rate, None);
        let t = table(&[v], "db");
        assert!(!t.contains("0/s"), "{t}");
        r.attempt_start_step = Some(150);
        assert_eq!(View::of(&r, 0.0, &BTreeMap::new()).rate, Some(10.0));
    }

    #[test]
    fn a_running_run_without_a_live_worker_is_stale() {
        let mut r = row(3, "{}", RunStatus::Running, 250, None);
        r.worker_pid = Some(std::process::id()); // alive, but not a polydem worker of run 3
        assert_eq!(View::of(&r, 0.0, &BTreeMap::new()).state, "stale");
        r.worker_pid = None;
        assert_eq!(View::of(&r, 0.0, &BTreeMap::new()).state, "stale");
    }

    #[test]
    fn table_aligns_summarises_and_json_has_objects() {
        let runs = [
            row(1, r#"{"lambda":1.0}"#, RunStatus::Done, 1000, None),
            row(
                12,
                r#"{"lambda":2.3}"#,
                RunStatus::Failed,
                250,
                Some("blew up\nhere"),
            ),
        ];
        let views: Vec<View> = runs
            .iter()
            .map(|r| View::of(r, 0.0, &BTreeMap::new()))
            .collect();
        let t = table(&views, "db");
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(lines[0].starts_with("id  job"));
        assert!(lines[1].contains("lambda=1.0") && lines[1].contains("1000/1000 (100.0%)"));
        assert!(lines[1].contains("100/s"));
        assert!(lines[2].contains("250/1000 (25.0%)") && lines[2].ends_with("blew up …"));
        assert_eq!(
            lines[3],
            "2 run(s): 1 done, 1 failed; retry failed runs with: polydem resume --retry-failed"
        );
        let col = |l: &str, w: &str| l.find(w);
        assert_eq!(col(lines[1], "done"), col(lines[2], "failed"));

        let v: serde_json::Value = serde_json::from_str(&json(&views, None).unwrap()).unwrap();
        assert_eq!(v[1]["progress"], serde_json::json!(0.25));
        assert_eq!(v[1]["status"], "failed");
        assert_eq!(v[0]["job_name"], "quickstart");
        assert_eq!(v[0]["params"]["scene"]["kind"], "slow_shear");
        assert_eq!(v[0]["swept"]["lambda"], serde_json::json!(1.0));
        assert!(v[0].get("params_json").is_none());
        assert_eq!(table(&[], "x.db"), "no runs in x.db\n");
    }
}
