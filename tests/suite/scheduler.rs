//! The scheduler against fake workers behind its process seam: a worker that hangs is killed
//! after the stall limit and retried; a worker that keeps failing is retried; both end `failed`
//! after their attempts, with the reason and the worker's last error line.

use polydem::scheduler::{self, Config};
use polydem::store::{NewRun, RunStatus, Store};
use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

fn fake_worker(dir: &std::path::Path, body: &str) -> std::path::PathBuf {
    let p = dir.join("fake-worker.sh");
    std::fs::write(&p, format!("#!/bin/sh\n{body}\n")).expect("write script");
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    p
}

/// A catalogue in `dir` with `n` runs of a fake job; runs are identified by their parameters,
/// so each gets its own (`{"k": 0}`, `{"k": 1}`, …).
async fn catalogue(dir: &std::path::Path, n: usize) -> (std::path::PathBuf, Store) {
    let db = dir.join("s.db");
    let store = Store::open(&db).await.expect("open");
    let job = store
        .ensure_job("fake", "fake.toml", "0", "")
        .await
        .expect("job");
    let runs: Vec<NewRun> = (0..n)
        .map(|k| NewRun {
            run_key: format!("{{\"k\":{k}}}"),
            params_json: format!("{{\"k\":{k}}}"),
            swept: Vec::new(),
            total_steps: 10,
            dt: 1e-3,
        })
        .collect();
    store.ensure_runs(job, &runs).await.expect("runs");
    (db, store)
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("rt")
}

#[test]
fn hung_and_failing_workers_are_retried_then_failed() {
    let dir = tempfile::tempdir().expect("tempdir");
    runtime().block_on(async {
        let (db, store) = catalogue(dir.path(), 2).await;
        // Run 1 hangs forever; run 2 fails at once with an error line; neither marks itself done.
        let script = fake_worker(
            dir.path(),
            r#"case "$5" in 1) exec sleep 60 ;; *) echo "error: disk on fire" >&2; exit 1 ;; esac"#,
        );
        let mut cfg = Config::new(db.clone(), 2).expect("config");
        cfg.program = script;
        cfg.stall = Duration::from_millis(800);
        let todo = store.all_runs().await.expect("runs");
        let summary = scheduler::run(store.clone(), todo, |_| 2, cfg)
            .await
            .expect("scheduler");
        let mut failed = summary.failed.clone();
        failed.sort();
        assert_eq!(failed, vec![1, 2], "{summary:?}");
        assert!(summary.done.is_empty(), "{summary:?}");
        let r1 = store.run(1).await.expect("run 1");
        assert_eq!(r1.status, RunStatus::Failed);
        assert_eq!(r1.attempts, 2, "one retry after the stall kill");
        let err = r1.error.unwrap_or_default();
        assert!(err.contains("signal 9"), "error text: {err}");
        let r2 = store.run(2).await.expect("run 2");
        assert_eq!((r2.status, r2.attempts), (RunStatus::Failed, 2));
        let err = r2.error.unwrap_or_default();
        assert!(
            err.contains("status 1") && err.contains("disk on fire"),
            "error text: {err}"
        );
    });
}

/// A worker that builds its scene for longer than the stall limit (a long preparation) but says
/// it is alive meanwhile is not killed; its step never moves.
#[test]
fn a_worker_that_says_it_is_alive_is_not_killed_for_a_stall() {
    let dir = tempfile::tempdir().expect("tempdir");
    runtime().block_on(async {
        let (db, store) = catalogue(dir.path(), 1).await;
        let script = fake_worker(
            dir.path(),
            r#"sleep 3; echo "error: prepared, then stopped" >&2; exit 1"#,
        );
        let mut cfg = Config::new(db.clone(), 1).expect("config");
        cfg.program = script;
        cfg.stall = Duration::from_millis(800);
        let todo = store.all_runs().await.expect("runs");
        // What the worker's preparation does: touch the run, every 200 ms.
        let toucher = {
            let store = store.clone();
            tokio::spawn(async move {
                loop {
                    tokio::time::sleep(Duration::from_millis(200)).await;
                    let _ = store.touch(1).await;
                }
            })
        };
        let summary = scheduler::run(store.clone(), todo, |_| 1, cfg)
            .await
            .expect("scheduler");
        toucher.abort();
        assert_eq!(summary.failed, vec![1], "{summary:?}");
        let r = store.run(1).await.expect("run");
        assert_eq!(r.attempts, 1, "no stall kill, so no retry");
        let err = r.error.unwrap_or_default();
        assert!(
            err.contains("status 1") && !err.contains("signal 9"),
            "error text: {err}"
        );
    });
}

/// A worker killed by a signal gets the signal's meaning as its error, not whatever line it
/// printed last; a run that keeps failing is retried after growing delays (a read-only
/// database or a full disk must not burn every attempt within milliseconds).
#[test]
fn a_signal_death_is_named_and_retries_back_off() {
    let dir = tempfile::tempdir().expect("tempdir");
    runtime().block_on(async {
        let (db, store) = catalogue(dir.path(), 1).await;
        let log = dir.path().join("starts");
        let script = fake_worker(
            dir.path(),
            &format!(
                "date +%s.%N >> {}\necho \"INFO writing the checkpoint\" >&2\nkill -XFSZ $$",
                log.display()
            ),
        );
        let mut cfg = Config::new(db.clone(), 1).expect("config");
        cfg.program = script;
        cfg.retry_delay = Duration::from_millis(300);
        let todo = store.all_runs().await.expect("runs");
        let summary = scheduler::run(store.clone(), todo, |_| 3, cfg)
            .await
            .expect("scheduler");
        assert_eq!(summary.failed, vec![1]);
        let r = store.run(1).await.expect("run");
        let err = r.error.unwrap_or_default();
        assert!(err.contains("SIGXFSZ"), "error text: {err}");
        assert!(!err.contains("writing the checkpoint"), "error text: {err}");
        let starts: Vec<f64> = std::fs::read_to_string(&log)
            .expect("starts")
            .lines()
            .filter_map(|l| l.trim().parse().ok())
            .collect();
        assert_eq!(starts.len(), 3);
        // 300 ms before the second attempt, 600 ms before the third (at least).
        assert!(starts[1] - starts[0] >= 0.3, "{starts:?}");
        assert!(starts[2] - starts[1] >= 0.6, "{starts:?}");
    });
}
