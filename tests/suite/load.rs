//! The runner under load: a sweep of many tiny runs on two workers while a reader polls
//! `status`, `query` and an analysis throughout. No row may be lost or duplicated, no lock
//! error may reach the reader or the scheduler, and the scheduler's cost per run is measured.
//! The sweep has `POLYDEM_LOAD_RUNS` runs (default 100; docs/benchmarks.md quotes 500).

use crate::common::*;
use std::process::Stdio;
use std::time::Instant;

/// A two-disc relaxation for 20 t_c, sampled every t_c (21 rows), one run per k_n.
fn job(runs: usize) -> String {
    let kn: Vec<String> = (0..runs)
        .map(|k| format!("{:?}", 1.0 + k as f64 * 1e-3))
        .collect();
    format!(
        r#"
[job]
description = "load: {runs} tiny runs"

[scene]
kind = "relaxation"
shape = "disc"
radius = 0.158
load = 1.0e-3
decay = 30.0

[material]
kn = 1.0
kt_over_kn = 0.3333333333333333
mu = 500.0
eps_n = 0.9875
nu_t_over_nu_n = 0.3333333333333333
density = 1000.0
thickness = 0.01

[numerics]
integrator = "gear5"
dt_over_tc = 0.05

[run]
time_over_tc = 20.0
sample_every_tc = 1.0
checkpoint_minutes = 1.0

[sweep]
"material.kn" = [{}]
"#,
        kn.join(", ")
    )
}

#[test]
fn a_large_sweep_under_a_polling_reader_loses_nothing() {
    let runs: usize = std::env::var("POLYDEM_LOAD_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("load.toml");
    std::fs::write(&path, job(runs)).expect("write job");
    let db = dir.path().join("load.db");
    let start = Instant::now();
    let mut run = polydem();
    run.arg("run")
        .arg(&path)
        .arg("--db")
        .arg(&db)
        .arg("--workers")
        .arg("2")
        .arg("--threads")
        .arg("1")
        .arg("--yes")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let child = run.spawn().expect("spawn the scheduler");
    let finished = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let reader = {
        let db = db.clone();
        let finished = finished.clone();
        let stop = move || finished.load(std::sync::atomic::Ordering::SeqCst);
        std::thread::spawn(move || {
            let mut polls = 0usize;
            let mut failures = Vec::new();
            let mut last_rows = 0i64;
            while !db.exists() && !stop() {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            while !stop() {
                for mut c in [
                    {
                        let mut c = polydem();
                        c.arg("status").arg("--db").arg(&db);
                        c
                    },
                    query_command(
                        &db,
                        "SELECT run_id, count(*), max(step) FROM samples GROUP BY run_id",
                    ),
                    {
                        let mut c = polydem();
                        c.arg("analyze").arg("relaxation").arg("--db").arg(&db);
                        c
                    },
                ] {
                    let out = c.stdin(Stdio::null()).output().expect("reader");
                    let err = String::from_utf8_lossy(&out.stderr).to_string();
                    // The relaxation analysis may find nothing to fit yet; that is not a lock error.
                    let locked = err.contains("locked") || err.contains("busy");
                    if locked || (!out.status.success() && !err.contains("no ")) {
                        failures.push(err);
                    }
                }
                let rows = count(&db, "SELECT count(*) FROM samples");
                assert!(rows >= last_rows, "rows went from {last_rows} to {rows}");
                last_rows = rows;
                polls += 1;
            }
            (polls, failures)
        })
    };
    let out = child.wait_with_output().expect("scheduler");
    let wall = start.elapsed().as_secs_f64();
    finished.store(true, std::sync::atomic::Ordering::SeqCst);
    let (polls, failures) = reader.join().expect("reader thread");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        !stderr.contains("locked") && !stderr.contains("busy"),
        "{stderr}"
    );
    assert!(failures.is_empty(), "the reader saw: {failures:#?}");
    assert!(polls >= 3, "only {polls} polls");
    assert_eq!(
        count(
            &db,
            "SELECT count(*) FROM runs WHERE status = 'done' AND attempts = 1"
        ),
        runs as i64
    );
    // Every run has its rows once each: a row every 20 steps from step 0, and the last step
    // (which the rounding of 20 t_c to whole steps may put one step past a sample).
    let per_run = query(
        &db,
        "SELECT s.run_id, count(*), count(DISTINCT s.step), min(s.step), max(s.step), r.total_steps, \
         sum(s.step % 20 = 0) FROM samples s JOIN runs r ON r.id = s.run_id GROUP BY s.run_id",
    );
    let lines: Vec<&str> = per_run.lines().skip(1).collect();
    assert_eq!(lines.len(), runs, "runs with samples");
    for l in &lines {
        let f: Vec<i64> = l.split(',').map(|x| x.parse().expect("integer")).collect();
        let (rows, distinct, first, last, total, on_grid) = (f[1], f[2], f[3], f[4], f[5], f[6]);
        let expected = total / 20 + 1 + i64::from(total % 20 != 0);
        assert!(
            rows == distinct && first == 0 && last == total && rows == expected && on_grid == total / 20 + 1,
            "run {}: {rows} rows ({distinct} distinct) from {first} to {last} of {total}, {on_grid} on the grid",
            f[0]
        );
    }
    let minute = runs as f64 / (wall / 60.0);
    eprintln!(
        "{runs} runs on 2 workers in {wall:.1} s: {minute:.0} runs/minute, {:.0} ms per run, {polls} polls of status, query and analyze relaxation",
        1000.0 * wall / runs as f64
    );
}
