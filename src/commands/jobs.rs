//! `polydem jobs`: the jobs of the catalogue with their versions and their runs by state.
//!
//! A job is listed once per name: running an edited job file records a new version (a `jobs`
//! row with the same name and another content hash) with its own runs, and users think of both
//! as one job. Opens the database read-only, like `status`.

use crate::cli::JobsArgs;
use crate::store::manage::JobSummary;
use anyhow::Context;
use std::fmt::Write as _;

/// Print one line per job name (or, with `--json`, a JSON array of [`JobSummary`]).
pub fn run(args: &JobsArgs) -> anyhow::Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let jobs = runtime.block_on(async {
        let store = super::status::open(&args.db).await?;
        let jobs = store.job_summaries().await;
        store.close().await;
        anyhow::Ok(jobs?)
    })?;
    let out = if args.json {
        let mut s = serde_json::to_string_pretty(&jobs).context("encoding the jobs as JSON")?;
        s.push('\n');
        s
    } else {
        table(&jobs, &args.db.display().to_string())
    };
    super::export::print_quietly(&out)
}

/// The text output: a header, then one aligned line per job name.
fn table(jobs: &[JobSummary], db: &str) -> String {
    if jobs.is_empty() {
        return format!("no jobs in {db}\n");
    }
    const HEADER: [&str; 10] = [
        "job",
        "versions",
        "newest",
        "queued",
        "running",
        "done",
        "failed",
        "interrupted",
        "cancelled",
        "total",
    ];
    let rows: Vec<[String; 10]> = jobs
        .iter()
        .map(|j| {
            let r = &j.runs;
            [
                j.name.clone(),
                j.versions.to_string(),
                j.newest_created_at.clone(),
                r.queued.to_string(),
                r.running.to_string(),
                r.done.to_string(),
                r.failed.to_string(),
                r.interrupted.to_string(),
                r.cancelled.to_string(),
                r.total.to_string(),
            ]
        })
        .collect();
    let mut widths = HEADER.map(|h| h.chars().count());
    for row in &rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: [&str; 10]| {
        let mut l = String::new();
        for (i, (cell, w)) in cells.iter().zip(widths).enumerate() {
            if i > 0 {
                l.push_str("  ");
            }
            // Name and time left-aligned, counts right-aligned.
            if i == 0 || i == 2 {
                let _ = write!(l, "{cell:<w$}");
            } else {
                let _ = write!(l, "{cell:>w$}");
            }
        }
        out.push_str(l.trim_end());
        out.push('\n');
    };
    line(HEADER);
    for row in &rows {
        line(row.each_ref().map(String::as_str));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::manage::RunCounts;

    #[test]
    fn table_aligns_counts_right() {
        let jobs = [
            JobSummary {
                name: "quickstart".into(),
                versions: 2,
                newest_created_at: "2026-01-02T03:04:05.678Z".into(),
                runs: RunCounts {
                    done: 12,
                    cancelled: 1,
                    total: 13,
                    ..RunCounts::default()
                },
            },
            JobSummary {
                name: "s".into(),
                versions: 1,
                newest_created_at: "2026-01-01T00:00:00.000Z".into(),
                runs: RunCounts {
                    queued: 2,
                    total: 2,
                    ..RunCounts::default()
                },
            },
        ];
        let t = table(&jobs, "db");
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3);
        assert!(lines[0].starts_with("job         versions  newest"));
        assert!(lines[0].ends_with("cancelled  total"));
        assert!(lines[1].ends_with("  1     13"), "{t}");
        assert!(lines[2].ends_with("  0      2"), "{t}");
        assert_eq!(lines[1].len(), lines[2].len());
        assert_eq!(table(&[], "x.db"), "no jobs in x.db\n");
    }
}
