//! `polydem status`: the runs of the database with state, progress and error.
//!
//! Opens the database read-only, so it can run while a job is writing (WAL readers never block
//! the writers) and never changes the file.

use crate::cli::StatusArgs;
use crate::store::{RunRow, Store, StoreError};
use anyhow::Context;
use serde::Serialize;
use std::fmt::Write as _;

/// Longest error excerpt printed per run (characters).
const ERROR_WIDTH: usize = 72;

/// Print one line per run (or, with `--json`, a JSON array of the runs with their progress).
pub fn run(args: &StatusArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let runs = runtime.block_on(async {
        let store = open(&args.db).await?;
        let runs = store.all_runs().await;
        store.close().await;
        anyhow::Ok(runs?)
    })?;
    let out = if args.json {
        json(&runs)?
    } else {
        table(&runs, &args.db.display().to_string())
    };
    print!("{out}");
    Ok(())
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

/// A run as printed by `--json`: every field of [`RunRow`] plus `progress` in [0, 1].
#[derive(Serialize)]
struct JsonRun<'a> {
    #[serde(flatten)]
    run: &'a RunRow,
    progress: f64,
}

/// The `--json` output: a pretty-printed array, one object per run, ordered by id.
fn json(runs: &[RunRow]) -> anyhow::Result<String> {
    let rows: Vec<JsonRun<'_>> = runs
        .iter()
        .map(|run| JsonRun {
            run,
            progress: run.progress(),
        })
        .collect();
    let mut s = serde_json::to_string_pretty(&rows).context("encoding the runs as JSON")?;
    s.push('\n');
    Ok(s)
}

/// The text output: a header, then one aligned line per run.
fn table(runs: &[RunRow], db: &str) -> String {
    if runs.is_empty() {
        return format!("no runs in {db}\n");
    }
    let header = [
        "id", "job", "swept", "status", "progress", "attempts", "ckpt", "error",
    ];
    let rows: Vec<[String; 8]> = runs
        .iter()
        .map(|r| {
            [
                r.id.to_string(),
                r.job_name.clone(),
                swept(&r.run_key),
                r.status.to_string(),
                format!(
                    "{}/{} ({:.1}%)",
                    r.step,
                    r.total_steps,
                    100.0 * r.progress()
                ),
                r.attempts.to_string(),
                r.last_checkpoint_step
                    .map_or_else(|| "-".to_string(), |s| s.to_string()),
                r.error.as_deref().map(first_line).unwrap_or_default(),
            ]
        })
        .collect();
    let mut widths = header.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: [&str; 8]| {
        let mut l = String::new();
        for (i, (cell, w)) in cells.iter().zip(widths).enumerate() {
            let last = i + 1 == cells.len();
            match i {
                // Numbers right-aligned.
                0 | 5 | 6 => {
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
    line(header);
    for row in &rows {
        line(row.each_ref().map(String::as_str));
    }
    out
}

/// The swept values of a run key (`{"lambda":2.3,"seed":1}` → `lambda=2.3 seed=1`); `-` for a
/// run without sweep; the key itself if it is not a JSON object.
fn swept(run_key: &str) -> String {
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
    use crate::store::RunStatus;

    fn row(id: i64, run_key: &str, status: RunStatus, step: u64, error: Option<&str>) -> RunRow {
        RunRow {
            id,
            job_id: 1,
            job_name: "quickstart".into(),
            run_key: run_key.into(),
            params_json: "{}".into(),
            status,
            attempts: 1,
            total_steps: 1000,
            step,
            last_checkpoint_step: Some(step),
            error: error.map(str::to_string),
            worker_pid: None,
            updated_at: None,
            dt: None,
            cancelled_at: None,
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
    fn table_aligns_and_json_has_progress() {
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
        let t = table(&runs, "db");
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].starts_with("id  job"));
        assert!(lines[1].contains("lambda=1.0") && lines[1].contains("1000/1000 (100.0%)"));
        assert!(lines[2].contains("250/1000 (25.0%)") && lines[2].ends_with("blew up …"));
        // The status column starts at the same place on every line.
        let col = |l: &str, w: &str| l.find(w);
        assert_eq!(col(lines[1], "done"), col(lines[2], "failed"));

        let v: serde_json::Value = serde_json::from_str(&json(&runs).unwrap()).unwrap();
        assert_eq!(v[1]["progress"], serde_json::json!(0.25));
        assert_eq!(v[1]["status"], "failed");
        assert_eq!(v[0]["job_name"], "quickstart");
        assert_eq!(table(&[], "x.db"), "no runs in x.db\n");
    }
}
