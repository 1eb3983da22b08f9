//! Workers on other hosts without a batch system: `polydem worker --remote` run by hand on a
//! run handed over in its folder, and the ingestion of its commit bundles. Rows land exactly
//! once, and equal those of a local run, when a worker dies with bundles not yet ingested, when
//! it restarts from a checkpoint older than the catalogue's newest, and when a bundle is
//! offered twice; a corrupt bundle is refused with its name and commits nothing.

use crate::common::*;
use polydem::remote;
use polydem::store::{NewRun, Store};
use std::path::Path;

fn rt() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

/// Record the one run of the scratch job in `db` without running it, started as an attempt
/// and handed over in its folder.
fn handed_over(s: &Scratch, db: &Path) -> Store {
    let job = polydem::job::load(&s.job()).expect("job");
    rt().block_on(async {
        let store = Store::open(db).await.expect("store");
        let id = store
            .ensure_job(&job.name, "smoke.toml", &job.content_hash, &job.text)
            .await
            .expect("job");
        let r = &job.runs[0];
        let new = NewRun {
            run_key: "{}".into(),
            params_json: serde_json::to_string(&r.spec).expect("params"),
            swept: Vec::new(),
            total_steps: r.total_steps,
            dt: r.dt,
        };
        let ids = store.ensure_runs(id, &[new]).await.expect("runs");
        assert_eq!(ids, [1]);
        store.start_attempt(1, None).await.expect("attempt");
        let run = store.run(1).await.expect("run");
        remote::hand_over(&remote::run_dir(db, 1), &run, None).expect("hand over");
        store
    })
}

/// `polydem worker --remote --db DB --run 1`, with an injected panic at `fault` if given.
fn worker(db: &Path, fault: Option<u64>) -> std::process::Output {
    let mut c = polydem();
    c.args(["worker", "--remote", "--run", "1", "--db"]).arg(db);
    if let Some(step) = fault {
        c.env("POLYDEM_FAULT_PANIC_AT_STEP", step.to_string());
    }
    output(c)
}

fn ingest(store: &Store, db: &Path) -> Result<remote::Ingested, remote::RemoteError> {
    rt().block_on(remote::ingest(store, 1, &remote::run_dir(db, 1), 2))
}

fn bundles(db: &Path) -> Vec<String> {
    remote::bundles(&remote::run_dir(db, 1))
        .expect("bundles")
        .iter()
        .map(|p| p.file_name().expect("name").to_string_lossy().into_owned())
        .collect()
}

fn one_run(steps: u64) -> Scratch {
    let s = Scratch::new(steps);
    let text = std::fs::read_to_string(s.job())
        .expect("job")
        .replace("material.mu = [0.5, 5.0]", "material.mu = [0.5]");
    std::fs::write(s.job(), text).expect("job");
    s
}

#[test]
fn a_remote_worker_that_dies_resumes_from_its_bundles_and_every_row_lands_once() {
    let s = one_run(3000);
    let want = reference(&s);
    let db = s.db("remote");
    let store = handed_over(&s, &db);
    // The worker never opens the catalogue: it leaves a bundle per checkpoint, then dies.
    let out = worker(&db, Some(2500));
    assert!(!out.status.success(), "the injected panic ends it");
    assert_eq!(
        bundles(&db),
        ["bundle-000000001000.bin", "bundle-000000002000.bin"]
    );
    assert_eq!(count(&db, "SELECT count(*) FROM samples"), 0);
    // A new worker (a requeued job) restores from the newest bundle, not yet ingested.
    let out = worker(&db, None);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("resumed from") && err.contains("ckpt-000000002000.bin"),
        "{err}"
    );
    let report = ingest(&store, &db).expect("ingest");
    assert_eq!(report.committed, 3);
    assert!(report.done);
    assert!(bundles(&db).is_empty());
    assert_same_as_reference(&db, &want);
}

#[test]
fn rows_the_catalogue_holds_are_dropped_from_a_recomputed_or_repeated_bundle() {
    let s = one_run(3000);
    let want = reference(&s);
    let db = s.db("remote");
    let store = handed_over(&s, &db);
    let dir = remote::run_dir(&db, 1);
    let out = worker(&db, Some(2500));
    assert!(!out.status.success());
    let first = std::fs::read(dir.join("bundle-000000001000.bin")).expect("bundle");
    assert_eq!(ingest(&store, &db).expect("ingest").committed, 2);
    // A worker handed an older restore point (none: step 0) recomputes steps 0–2000 and
    // writes their bundles again, which the catalogue already holds.
    remote::hand_over(&dir, &rt().block_on(store.run(1)).expect("run"), None).expect("hand over");
    let out = worker(&db, None);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(bundles(&db).len(), 3);
    // And a bundle offered a second time (a crash between commit and delete).
    std::fs::write(dir.join("bundle-000000001000.bin"), &first).expect("copy");
    let report = ingest(&store, &db).expect("ingest");
    assert_eq!((report.committed, report.duplicates), (1, 2));
    assert_same_as_reference(&db, &want);
    let restore = std::fs::read_to_string(dir.join("restore.json")).expect("restore point");
    assert!(restore.contains("\"step\": 3000"), "{restore}");
}

#[test]
fn a_corrupt_bundle_is_refused_by_name_and_commits_nothing() {
    let s = one_run(2000);
    let db = s.db("remote");
    let store = handed_over(&s, &db);
    let out = worker(&db, None);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let path = remote::run_dir(&db, 1).join("bundle-000000001000.bin");
    let mut bytes = std::fs::read(&path).expect("bundle");
    let k = bytes.len() / 2;
    bytes[k] ^= 0x40;
    std::fs::write(&path, &bytes).expect("corrupt");
    let err = ingest(&store, &db).expect_err("corrupt");
    let text = err.to_string();
    assert!(
        text.contains("bundle-000000001000.bin") && text.contains("checksum"),
        "{text}"
    );
    assert_eq!(count(&db, "SELECT count(*) FROM samples"), 0);
    assert_eq!(count(&db, "SELECT count(*) FROM checkpoints"), 0);
    assert!(path.exists(), "the bundle is kept for a look");
}

#[test]
fn frames_kept_by_the_catalogue_survive_a_remote_worker_restarting() {
    let s = one_run(3000);
    let text = std::fs::read_to_string(s.job()).expect("job").replace(
        "checkpoint_every = 1000",
        "checkpoint_every = 500\nframes_every = 1000",
    );
    std::fs::write(s.job(), text).expect("job");
    let want = reference(&s);
    let db = s.db("remote");
    let store = handed_over(&s, &db);
    let out = worker(&db, Some(2700));
    assert!(!out.status.success());
    ingest(&store, &db).expect("ingest");
    // Restarted from the newest committed checkpoint, the worker must leave the older
    // checkpoints and the frames alone: only the catalogue knows them.
    let run = rt().block_on(store.run(1)).expect("run");
    let newest = rt().block_on(store.checkpoints(1)).expect("checkpoints");
    remote::hand_over(&remote::run_dir(&db, 1), &run, newest.first()).expect("hand over");
    let out = worker(&db, None);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    ingest(&store, &db).expect("ingest");
    assert_same_as_reference(&db, &want);
    assert_eq!(
        query(
            &db,
            "SELECT step FROM checkpoints WHERE kept = 1 ORDER BY step"
        ),
        "step\n0\n1000\n2000\n3000\n"
    );
    for row in rt().block_on(store.checkpoints(1)).expect("checkpoints") {
        let path = remote::run_dir(&db, 1).join(&row.path);
        assert!(path.exists(), "{} is gone", path.display());
    }
}

/// A row is fresh by the step it is complete at: an avalanche that started before the
/// catalogue's newest checkpoint and ended after it is ingested with the next bundle, not
/// dropped as a duplicate; one that ended before it is dropped.
#[test]
fn an_event_spanning_the_newest_checkpoint_is_ingested_once() {
    use polydem::event::Avalanche;
    use polydem::observer::avalanches;
    use polydem::store::CheckpointRow;
    use polydem::table::Tables;
    let s = one_run(3000);
    let db = s.db("remote");
    let store = handed_over(&s, &db);
    let dir = remote::run_dir(&db, 1);
    let event = |start: u64, end: u64| Avalanche {
        start_step: start,
        end_step: end,
        start_time: start as f64,
        duration: (end - start) as f64,
        start_strain: 0.25,
        peak_kinetic_energy: 2.0,
        released_energy: 5.0,
        energy_integral: 1.0,
        interval: 1.0,
        threshold: 0.5,
        friction_drop: 0.0,
        stored_energy_drop: 0.0,
        sliding_before: 0.1,
        sliding_after: 0.1,
        stiffness_before: Some(3.0),
    };
    let bundle = |step: u64, events: &[Avalanche]| remote::Bundle {
        row: CheckpointRow {
            run_id: 1,
            step,
            path: format!("ckpt-{step:012}.bin"),
            bytes: 1,
            checksum: "00000000".into(),
            kept: false,
            build: None,
            health_reference: None,
        },
        samples: Vec::new(),
        tables: Tables {
            observed: events.iter().map(avalanches::row).collect(),
            ..Tables::default()
        },
        done: false,
    };
    remote::write_bundle(&dir, &bundle(1000, &[event(200, 400)])).expect("bundle");
    assert_eq!(ingest(&store, &db).expect("ingest").committed, 1);
    // A worker that restarted from step 0 recomputes the first event; the second spans the
    // checkpoint at step 1000.
    remote::write_bundle(&dir, &bundle(2000, &[event(200, 400), event(900, 1300)]))
        .expect("bundle");
    assert_eq!(ingest(&store, &db).expect("ingest").committed, 1);
    let events = rt().block_on(store.avalanches(1)).expect("avalanches");
    assert_eq!(events, [event(200, 400), event(900, 1300)]);
}
