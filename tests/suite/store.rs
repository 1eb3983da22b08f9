//! The SQLite catalogue (`polydem::store`) against real database files in a temporary folder.

use polydem::quantity::Quantity;
use polydem::store::{CheckpointRow, NewRun, RunStatus, Sample, Store, StoreError, SweptKey};
use serde_json::{json, Value};
use std::path::PathBuf;

/// A fresh folder and the database path inside it (in a sub-folder, to exercise its creation).
fn temp_db() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("temporary folder");
    let path = dir.path().join("nested").join("polydem.db");
    (dir, path)
}

fn swept(column: &str) -> SweptKey {
    SweptKey {
        column: column.into(),
        json_path: format!("$.{column}"),
    }
}

/// The two runs of a λ × seed sweep.
fn sweep() -> Vec<NewRun> {
    [(1.0, 1), (2.3, 1)]
        .into_iter()
        .map(|(lambda, seed)| NewRun {
            run_key: json!({ "lambda": lambda, "seed": seed }).to_string(),
            params_json: json!({ "lambda": lambda, "seed": seed, "size": 16, "mu": 0.5 })
                .to_string(),
            swept: vec![swept("lambda"), swept("seed")],
            total_steps: 1000,
            dt: 1e-4,
        })
        .collect()
}

/// A job with the two-run sweep; returns (job id, run ids).
async fn job_with_runs(store: &Store) -> (i64, Vec<i64>) {
    let job = store
        .ensure_job("smoke", "jobs/smoke.toml", "abc123", "[scene]\nsize = 16\n")
        .await
        .expect("ensure_job");
    let runs = store.ensure_runs(job, &sweep()).await.expect("ensure_runs");
    (job, runs)
}

fn sample(step: u64) -> Sample {
    let t = step as f64 * 1e-4;
    let mut s = Sample::at(step);
    s.set(Quantity::Time, t)
        .set(Quantity::Strain, t * 0.01)
        .set(Quantity::KineticEnergy, 1.0 + t)
        .set(Quantity::RotationalEnergy, 0.5 * t)
        .set(Quantity::StoredEnergy, 2.0 - t)
        .set(Quantity::Contacts, (40 + step % 7) as f64)
        .set(Quantity::SlidingFraction, 0.125)
        .set(Quantity::ShearForce, -3.5 + t)
        .set(Quantity::NormalForce, 10.0);
    s
}

fn ckpt(run_id: i64, step: u64) -> CheckpointRow {
    CheckpointRow {
        run_id,
        step,
        path: format!("checkpoints/run-{run_id}/{step:012}.ckpt"),
        bytes: 1000 + step,
        checksum: format!("{:08x}", step * 2654435761),
        kept: false,
        // Both kinds of value round-trip: some rows name a build and an energy reference.
        build: (step % 200 == 0).then(|| format!("{step:064x}")),
        health_reference: (step % 200 == 0).then_some((step / 2, 1.0e-3 * step as f64 + 0.1)),
    }
}

/// Samples every 10 steps in (from, to].
fn samples_between(from: u64, to: u64) -> Vec<Sample> {
    (from / 10 + 1..=to / 10).map(|k| sample(10 * k)).collect()
}

/// One scalar from `Store::query`.
async fn scalar(store: &Store, sql: &str) -> Value {
    let (_, rows) = store.query(sql).await.expect(sql);
    rows.first()
        .and_then(|r| r.first())
        .cloned()
        .unwrap_or(Value::Null)
}

/// One column of `Store::query` as values.
async fn column(store: &Store, sql: &str) -> Vec<Value> {
    let (_, rows) = store.query(sql).await.expect(sql);
    rows.into_iter().map(|mut r| r.swap_remove(0)).collect()
}

#[tokio::test]
async fn open_creates_the_file_applies_migrations_and_reopens_idempotently() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.expect("open");
    assert!(path.is_file(), "database file (and its folder) created");
    assert_eq!(store.path(), path.as_path());
    let tables = column(
        &store,
        "SELECT name FROM sqlite_schema WHERE type = 'table' ORDER BY name",
    )
    .await;
    for t in [
        "_sqlx_migrations",
        "checkpoints",
        "jobs",
        "runs",
        "samples",
        "swept_columns",
    ] {
        assert!(tables.contains(&json!(t)), "table {t} missing: {tables:?}");
    }
    let migrations = column(&store, "SELECT version FROM _sqlx_migrations WHERE success").await;
    let ours: Vec<Value> = polydem::store::migrations::migrator()
        .iter()
        .map(|m| json!(m.version))
        .collect();
    assert_eq!(migrations, ours);
    let (job, runs) = job_with_runs(&store).await;
    store.close().await;

    let store = Store::open(&path).await.expect("reopen");
    assert_eq!(
        column(&store, "SELECT version FROM _sqlx_migrations").await,
        ours,
        "reopening applies nothing twice"
    );
    assert_eq!(
        store.runs_of_job(job).await.unwrap().len(),
        runs.len(),
        "data kept"
    );
}

#[tokio::test]
async fn connections_use_wal_normal_sync_busy_timeout_and_foreign_keys() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let s = store.settings().await.unwrap();
    assert_eq!(s.journal_mode, "wal");
    assert_eq!(s.synchronous, 2, "FULL");
    assert!(s.foreign_keys);
    assert_eq!(s.busy_timeout_ms, 30_000);
    assert!(!s.query_only, "the writable pool writes");
    // Read back through the query path too: journal mode is a property of the file.
    assert_eq!(scalar(&store, "PRAGMA journal_mode").await, json!("wal"));

    // Foreign keys are enforced: no run without its job, no sample without its run.
    let err = store.ensure_runs(999, &sweep()).await.unwrap_err();
    assert!(err.to_string().contains("job 999"), "{err}");
    let err = store
        .commit_checkpoint(&ckpt(999, 10), &[sample(10)], false)
        .await
        .unwrap_err();
    assert!(matches!(err, StoreError::Sql { .. }), "{err:?}");
    assert_eq!(
        scalar(&store, "SELECT count(*) FROM samples").await,
        json!(0)
    );
}

#[tokio::test]
async fn ensure_job_and_runs_are_idempotent_and_index_the_swept_keys() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (job, runs) = job_with_runs(&store).await;
    let (job2, runs2) = job_with_runs(&store).await;
    assert_eq!(job, job2);
    assert_eq!(runs, runs2);
    assert_eq!(scalar(&store, "SELECT count(*) FROM jobs").await, json!(1));
    assert_eq!(scalar(&store, "SELECT count(*) FROM runs").await, json!(2));
    // A changed job file (new hash) is a new job.
    let other = store
        .ensure_job("smoke", "jobs/smoke.toml", "def456", "changed")
        .await
        .unwrap();
    assert_ne!(other, job);

    // A subset in another order maps to the same ids in that order.
    let reversed: Vec<NewRun> = sweep().into_iter().rev().collect();
    assert_eq!(
        store.ensure_runs(job, &reversed).await.unwrap(),
        runs.iter().rev().copied().collect::<Vec<_>>()
    );

    // Generated columns exist (table_xinfo lists them; hidden = 2 for virtual) and are indexed.
    let cols = store
        .query("SELECT name, hidden FROM pragma_table_xinfo('runs') WHERE name LIKE 'p\\_%' ESCAPE '\\' ORDER BY name")
        .await
        .unwrap()
        .1;
    assert_eq!(
        cols,
        vec![
            vec![json!("p_lambda"), json!(2)],
            vec![json!("p_seed"), json!(2)]
        ]
    );
    let indexes = column(&store, "SELECT name FROM pragma_index_list('runs')").await;
    assert!(indexes.contains(&json!("runs_p_lambda")), "{indexes:?}");
    assert!(indexes.contains(&json!("runs_p_seed")), "{indexes:?}");
    let indexed = column(
        &store,
        "SELECT name FROM pragma_index_info('runs_p_lambda')",
    )
    .await;
    assert_eq!(indexed, vec![json!("p_lambda")]);
    assert_eq!(
        column(&store, "SELECT id FROM runs WHERE p_lambda = 2.3").await,
        vec![json!(runs[1])]
    );
    let plan = store
        .query("EXPLAIN QUERY PLAN SELECT id FROM runs WHERE p_lambda = 2.3")
        .await
        .unwrap()
        .1;
    assert!(
        format!("{plan:?}").contains("runs_p_lambda"),
        "the lookup uses the index: {plan:?}"
    );

    let run = store.run(runs[1]).await.unwrap();
    assert_eq!(run.job_name, "smoke");
    assert_eq!(run.status, RunStatus::Queued);
    assert_eq!((run.step, run.total_steps, run.attempts), (0, 1000, 0));
    assert_eq!(run.last_checkpoint_step, None);
    let params: Value = serde_json::from_str(&run.params_json).unwrap();
    assert_eq!(params["lambda"], json!(2.3));
    assert_eq!(store.all_runs().await.unwrap().len(), 2);
    assert!(matches!(
        store.run(12345).await,
        Err(StoreError::NotFound { .. })
    ));
}

#[tokio::test]
async fn bad_swept_keys_and_parameters_are_refused_before_anything_is_written() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let job = store.ensure_job("j", "j.toml", "h", "").await.unwrap();
    let mut bad = sweep();
    bad[1].swept.push(SweptKey {
        column: "x\"; DROP TABLE runs; --".into(),
        json_path: "$.x".into(),
    });
    let err = store.ensure_runs(job, &bad).await.unwrap_err();
    assert!(matches!(err, StoreError::Invalid { .. }), "{err:?}");
    assert!(err.to_string().contains("[a-z][a-z0-9_]*"), "{err}");
    let mut bad = sweep();
    bad[0].swept[0].json_path = "$.lambda') || ('".into();
    assert!(matches!(
        store.ensure_runs(job, &bad).await,
        Err(StoreError::Invalid { .. })
    ));
    let mut bad = sweep();
    bad[1].params_json = "{not json".into();
    assert!(matches!(
        store.ensure_runs(job, &bad).await,
        Err(StoreError::Invalid { .. })
    ));
    assert_eq!(scalar(&store, "SELECT count(*) FROM runs").await, json!(0));

    // A column keeps its path: redefining it is refused.
    store.ensure_runs(job, &sweep()).await.unwrap();
    let mut moved = sweep();
    moved[0].run_key = "{\"other\":1}".into();
    moved[0].swept[0].json_path = "$.sample.lambda".into();
    let err = store.ensure_runs(job, &moved[..1]).await.unwrap_err();
    assert!(
        err.to_string().contains("already extracts $.lambda"),
        "{err}"
    );
}

#[tokio::test]
async fn run_lifecycle_attempts_status_heartbeat() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&store).await;
    let id = runs[0];
    assert_eq!(store.start_attempt(id, Some(4242)).await.unwrap(), Some(1));
    store.heartbeat(id, 120).await.unwrap();
    let r = store.run(id).await.unwrap();
    assert_eq!(
        (r.status, r.step, r.worker_pid),
        (RunStatus::Running, 120, Some(4242))
    );
    assert!(r.updated_at.is_some());
    store
        .set_status(id, RunStatus::Failed, Some("blew up\nat step 120"))
        .await
        .unwrap();
    let r = store.run(id).await.unwrap();
    assert_eq!(r.status, RunStatus::Failed);
    assert_eq!(r.error.as_deref(), Some("blew up\nat step 120"));
    // A failed run is not claimable; requeued, it is.
    assert_eq!(store.start_attempt(id, None).await.unwrap(), None);
    store.set_status(id, RunStatus::Queued, None).await.unwrap();
    assert_eq!(store.start_attempt(id, None).await.unwrap(), Some(2));
    let r = store.run(id).await.unwrap();
    assert_eq!(
        (r.status, r.error, r.worker_pid),
        (RunStatus::Running, None, None)
    );
    store
        .set_status(id, RunStatus::Interrupted, None)
        .await
        .unwrap();
    assert_eq!(store.run(id).await.unwrap().status, RunStatus::Interrupted);
    // `done` is final: neither a late status nor a claim changes it.
    store.set_status(id, RunStatus::Done, None).await.unwrap();
    store
        .set_status(id, RunStatus::Queued, Some("late"))
        .await
        .unwrap();
    assert_eq!(store.run(id).await.unwrap().status, RunStatus::Done);
    assert_eq!(store.start_attempt(id, None).await.unwrap(), None);
    assert!(matches!(
        store.set_status(999, RunStatus::Queued, None).await,
        Err(StoreError::NotFound { .. })
    ));
    assert!(matches!(
        store.heartbeat(999, 1).await,
        Err(StoreError::NotFound { .. })
    ));
    assert!(matches!(
        store.heartbeat(id, u64::MAX).await,
        Err(StoreError::Invalid { .. })
    ));
    for s in RunStatus::ALL {
        assert_eq!(s.as_str().parse::<RunStatus>().unwrap(), s);
    }
    assert!("paused".parse::<RunStatus>().is_err());
}

#[tokio::test]
async fn commit_checkpoint_lands_samples_checkpoint_and_progress_together() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&store).await;
    let id = runs[0];
    store
        .commit_checkpoint(&ckpt(id, 100), &samples_between(0, 100), false)
        .await
        .unwrap();
    let r = store.run(id).await.unwrap();
    assert_eq!(
        (r.step, r.last_checkpoint_step, r.status),
        (100, Some(100), RunStatus::Queued)
    );
    store
        .commit_checkpoint(&ckpt(id, 200), &samples_between(100, 200), true)
        .await
        .unwrap();
    let r = store.run(id).await.unwrap();
    assert_eq!(
        (r.step, r.last_checkpoint_step, r.status),
        (200, Some(200), RunStatus::Done)
    );
    assert_eq!(
        store.samples(id).await.unwrap(),
        samples_between(0, 200),
        "exact round trip"
    );
    assert_eq!(
        store.checkpoints(id).await.unwrap(),
        vec![ckpt(id, 200), ckpt(id, 100)]
    );
    assert!(store.samples(runs[1]).await.unwrap().is_empty());

    // Refused before the transaction: a sample beyond the checkpoint, a NaN.
    let err = store
        .commit_checkpoint(&ckpt(runs[1], 10), &[sample(20)], false)
        .await
        .unwrap_err();
    assert!(matches!(err, StoreError::Invalid { .. }), "{err:?}");
    let mut nan = sample(10);
    nan.set(Quantity::KineticEnergy, f64::NAN);
    let err = store
        .commit_checkpoint(&ckpt(runs[1], 10), &[nan], false)
        .await
        .unwrap_err();
    assert!(err.to_string().contains("kinetic_energy is NaN"), "{err}");
    assert!(store.checkpoints(runs[1]).await.unwrap().is_empty());
}

#[tokio::test]
async fn commit_checkpoint_is_all_or_nothing() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&store).await;
    let id = runs[0];
    store
        .commit_checkpoint(&ckpt(id, 100), &samples_between(0, 100), false)
        .await
        .unwrap();
    let before = store.samples(id).await.unwrap();

    // New samples 110..=190 first, then one that collides with the stored step 100: the
    // transaction fails after nine inserts, and every one of them must be rolled back.
    let mut batch = samples_between(100, 190);
    batch.push(sample(100));
    let err = store
        .commit_checkpoint(&ckpt(id, 200), &batch, true)
        .await
        .unwrap_err();
    assert!(matches!(err, StoreError::Sql { .. }), "{err:?}");
    assert!(err.to_string().contains("sample at step 100"), "{err}");
    assert_eq!(
        store.samples(id).await.unwrap(),
        before,
        "no sample of the failed call landed"
    );
    assert_eq!(
        store.checkpoints(id).await.unwrap(),
        vec![ckpt(id, 100)],
        "no checkpoint row"
    );
    let r = store.run(id).await.unwrap();
    assert_eq!(
        (r.step, r.last_checkpoint_step, r.status),
        (100, Some(100), RunStatus::Queued)
    );

    // A duplicate checkpoint row fails the same way, samples included.
    let err = store
        .commit_checkpoint(&ckpt(id, 100), &[], false)
        .await
        .unwrap_err();
    assert!(matches!(err, StoreError::Sql { .. }), "{err:?}");
    // The store is still usable and the retry with correct data succeeds.
    store
        .commit_checkpoint(&ckpt(id, 200), &samples_between(100, 200), true)
        .await
        .unwrap();
    assert_eq!(store.samples(id).await.unwrap(), samples_between(0, 200));
}

#[tokio::test]
async fn discard_after_removes_exactly_the_later_rows() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&store).await;
    let (a, b) = (runs[0], runs[1]);
    for (from, to) in [(0, 100), (100, 200), (200, 300)] {
        store
            .commit_checkpoint(&ckpt(a, to), &samples_between(from, to), false)
            .await
            .unwrap();
        store
            .commit_checkpoint(&ckpt(b, to), &samples_between(from, to), false)
            .await
            .unwrap();
    }
    store.heartbeat(a, 350).await.unwrap();

    store.discard_after(a, Some(200)).await.unwrap();
    assert_eq!(store.samples(a).await.unwrap(), samples_between(0, 200));
    assert_eq!(
        store.checkpoints(a).await.unwrap(),
        vec![ckpt(a, 200), ckpt(a, 100)]
    );
    let r = store.run(a).await.unwrap();
    assert_eq!((r.step, r.last_checkpoint_step), (200, Some(200)));
    // The other run is untouched.
    assert_eq!(store.samples(b).await.unwrap(), samples_between(0, 300));
    assert_eq!(store.checkpoints(b).await.unwrap().len(), 3);

    // Discarding at the latest checkpoint is a no-op on rows.
    store.discard_after(a, Some(200)).await.unwrap();
    assert_eq!(store.samples(a).await.unwrap().len(), 20);

    store.discard_after(a, None).await.unwrap();
    assert!(store.samples(a).await.unwrap().is_empty());
    assert!(store.checkpoints(a).await.unwrap().is_empty());
    let r = store.run(a).await.unwrap();
    assert_eq!((r.step, r.last_checkpoint_step), (0, None));
    assert_eq!(store.samples(b).await.unwrap().len(), 30);
    assert!(matches!(
        store.discard_after(999, None).await,
        Err(StoreError::NotFound { .. })
    ));
}

#[tokio::test]
async fn prune_checkpoints_keeps_the_newest() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&store).await;
    let (a, b) = (runs[0], runs[1]);
    for step in [100, 200, 300, 400, 500] {
        store
            .commit_checkpoint(&ckpt(a, step), &[], false)
            .await
            .unwrap();
    }
    store
        .commit_checkpoint(&ckpt(b, 100), &[], false)
        .await
        .unwrap();
    let removed = store.prune_checkpoints(a, 2).await.unwrap();
    assert_eq!(removed, vec![ckpt(a, 300), ckpt(a, 200), ckpt(a, 100)]);
    assert_eq!(
        store.checkpoints(a).await.unwrap(),
        vec![ckpt(a, 500), ckpt(a, 400)]
    );
    assert!(
        store.prune_checkpoints(a, 2).await.unwrap().is_empty(),
        "nothing more to prune"
    );
    assert!(store.prune_checkpoints(a, 10).await.unwrap().is_empty());
    assert_eq!(
        store.checkpoints(b).await.unwrap(),
        vec![ckpt(b, 100)],
        "other run untouched"
    );
    assert_eq!(store.prune_checkpoints(a, 0).await.unwrap().len(), 2);
    assert!(store.checkpoints(a).await.unwrap().is_empty());
    assert_eq!(
        store.run(a).await.unwrap().last_checkpoint_step,
        Some(500),
        "progress kept"
    );
}

#[tokio::test]
async fn query_refuses_writes_even_on_a_writable_store() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&store).await;
    let copy = path.with_file_name("copy.db");
    let vacuum_sql = format!("VACUUM INTO '{}'", copy.display());
    for sql in [
        "INSERT INTO jobs (name, path, content_hash, spec) VALUES ('x', 'x', 'x', 'x')",
        "UPDATE runs SET status = 'done'",
        "DELETE FROM runs",
        "DROP TABLE samples",
        "CREATE TABLE evil (x)",
        "PRAGMA query_only = OFF; DELETE FROM runs",
        "SELECT 1; DELETE FROM runs",
        "CREATE TEMP TABLE scratch (x)",
        &vacuum_sql,
    ] {
        let err = store.query(sql).await.expect_err(sql);
        assert!(
            matches!(err, StoreError::WriteRefused { .. }),
            "{sql}: {err:?}"
        );
        assert!(err.to_string().contains("read-only"), "{err}");
    }
    assert_eq!(scalar(&store, "SELECT count(*) FROM runs").await, json!(2));
    assert_eq!(scalar(&store, "SELECT count(*) FROM jobs").await, json!(1));
    assert!(!copy.exists(), "VACUUM INTO created no file");
    // Connection state changed by one query does not leak into the next: a temporary table
    // shadowing `runs` is gone with its connection.
    store
        .query("PRAGMA query_only = OFF; CREATE TEMP TABLE runs (x)")
        .await
        .expect("temporary tables touch no file");
    assert_eq!(scalar(&store, "SELECT count(*) FROM runs").await, json!(2));
    // The writable side still writes after all that.
    store.heartbeat(runs[0], 5).await.unwrap();

    let err = store.query("SELEC 1").await.unwrap_err();
    assert!(matches!(err, StoreError::Sql { .. }), "{err:?}");
    assert!(format!("{:#}", anyhow::Error::new(err)).contains("syntax error"));
}

#[tokio::test]
async fn query_returns_typed_values() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (columns, rows) = store
        .query("SELECT 42 AS i, 2.5 AS r, 'txt' AS t, x'00ff10' AS b, NULL AS n, 1e999 AS inf, -9223372036854775808 AS min")
        .await
        .unwrap();
    assert_eq!(columns, ["i", "r", "t", "b", "n", "inf", "min"]);
    assert_eq!(
        rows,
        vec![vec![
            json!(42),
            json!(2.5),
            json!("txt"),
            json!("00ff10"),
            Value::Null,
            Value::Null,
            json!(i64::MIN)
        ]]
    );
    // Empty results still name the columns.
    let (columns, rows) = store.query("SELECT id, name FROM jobs").await.unwrap();
    assert_eq!(columns, ["id", "name"]);
    assert!(rows.is_empty());
}

#[tokio::test]
async fn open_read_only_needs_an_existing_catalogue_and_never_writes() {
    let (dir, path) = temp_db();
    let err = Store::open_read_only(&path).await.unwrap_err();
    assert!(matches!(err, StoreError::Missing { .. }), "{err:?}");
    assert!(
        err.to_string().contains(&path.display().to_string()),
        "{err}"
    );
    assert!(!path.exists(), "nothing created");

    let plain = dir.path().join("plain.db");
    std::fs::write(&plain, b"").unwrap();
    assert!(matches!(
        Store::open_read_only(&plain).await,
        Err(StoreError::NotCatalogue { .. })
    ));

    let writer = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&writer).await;
    let reader = Store::open_read_only(&path).await.unwrap();
    assert_eq!(reader.all_runs().await.unwrap().len(), 2);
    assert!(reader.settings().await.unwrap().query_only);
    let err = reader.heartbeat(runs[0], 7).await.unwrap_err();
    assert!(err.to_string().contains("read-only"), "{err}");
    // The reader sees the writer's later commits.
    writer.heartbeat(runs[0], 9).await.unwrap();
    assert_eq!(reader.run(runs[0]).await.unwrap().step, 9);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_stores_on_one_file_both_write_under_contention() {
    let (_dir, path) = temp_db();
    // Both open (and migrate) the fresh file at the same moment, as a scheduler and its first
    // worker might.
    let (first, second) = tokio::join!(
        tokio::spawn({
            let path = path.clone();
            async move { Store::open(&path).await }
        }),
        tokio::spawn({
            let path = path.clone();
            async move { Store::open(&path).await }
        })
    );
    let first = first.unwrap().expect("first open");
    let second = second.unwrap().expect("second open");
    let (_, runs) = job_with_runs(&first).await;
    let (a, b) = (runs[0], runs[1]);

    // Each store commits 40 checkpoints of 10 samples and heartbeats in between, concurrently.
    let work = |store: Store, run: i64| async move {
        for k in 0..40u64 {
            let (from, to) = (k * 100, (k + 1) * 100);
            store.heartbeat(run, from + 50).await?;
            store
                .commit_checkpoint(&ckpt(run, to), &samples_between(from, to), k == 39)
                .await?;
        }
        Ok::<_, StoreError>(())
    };
    let (ra, rb) = tokio::join!(
        tokio::spawn(work(first.clone(), a)),
        tokio::spawn(work(second.clone(), b))
    );
    ra.unwrap().expect("first store's writes");
    rb.unwrap().expect("second store's writes");
    for (store, run) in [(&first, a), (&second, b)] {
        let r = store.run(run).await.unwrap();
        assert_eq!(
            (r.status, r.last_checkpoint_step),
            (RunStatus::Done, Some(4000))
        );
    }
    assert_eq!(first.samples(b).await.unwrap(), samples_between(0, 4000));
    assert_eq!(second.samples(a).await.unwrap(), samples_between(0, 4000));
}

/// `samples` has exactly one column per [`Quantity`] besides its key, so that every quantity an
/// experiment declares has its column and rows are written and read by name.
#[tokio::test]
async fn samples_columns_are_the_quantities() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.expect("open");
    store.close().await;
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", path.display()))
        .await
        .expect("connect");
    let columns: Vec<String> = sqlx::query_scalar("SELECT name FROM pragma_table_info('samples')")
        .fetch_all(&pool)
        .await
        .expect("columns");
    let mut expected = vec!["run_id".to_string(), "step".to_string()];
    expected.extend(Quantity::ALL.iter().map(|q| q.column().to_string()));
    assert_eq!(columns, expected);
}

/// A fresh file at the schema of the first migration only (an old polydem's catalogue), and
/// a connection to it.
async fn schema_0001() -> (tempfile::TempDir, PathBuf, sqlx::SqlitePool) {
    let (dir, path) = temp_db();
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    let first = dir.path().join("first-migration");
    std::fs::create_dir_all(&first).expect("mkdir");
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/migrations/0001_initial.sql"),
        first.join("0001_initial.sql"),
    )
    .expect("copy");
    let options = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(&path)
        .create_if_missing(true);
    let pool = sqlx::SqlitePool::connect_with(options)
        .await
        .expect("create");
    sqlx::migrate::Migrator::new(first.as_path())
        .await
        .expect("migrator")
        .run(&pool)
        .await
        .expect("schema 0001");
    (dir, path, pool)
}

/// A catalogue written before samples were stored by name (schema 0001) is migrated in place:
/// its rows keep every value, and the new columns are NULL.
#[tokio::test]
async fn an_old_catalogue_is_migrated_without_losing_rows() {
    let (_dir, path, pool) = schema_0001().await;
    sqlx::query(
        "INSERT INTO jobs (name, path, content_hash, spec) VALUES ('old', 'old.toml', '0', '');
         INSERT INTO runs (job_id, run_key, params, total_steps) VALUES (1, '{}', '{}', 100);
         INSERT INTO samples VALUES (1, 10, 0.05, 0.001, 1.5, 0.25, 2.5, 42, 0.125, -3.0, 7.0);",
    )
    .execute(&pool)
    .await
    .expect("old rows");
    pool.close().await;

    let store = Store::open(&path).await.expect("open migrates");
    let rows = store.samples(1).await.expect("samples");
    let mut expected = Sample::at(10);
    expected
        .set(Quantity::Time, 0.05)
        .set(Quantity::Strain, 0.001)
        .set(Quantity::KineticEnergy, 1.5)
        .set(Quantity::RotationalEnergy, 0.25)
        .set(Quantity::StoredEnergy, 2.5)
        .set(Quantity::Contacts, 42.0)
        .set(Quantity::SlidingFraction, 0.125)
        .set(Quantity::ShearForce, -3.0)
        .set(Quantity::NormalForce, 7.0);
    assert_eq!(rows, vec![expected]);
    let run = store.run(1).await.expect("run");
    assert_eq!(run.dt, None, "runs recorded before dt was stored have none");
}

/// The migrations apply all at once: a schema-0001 file whose last migration cannot apply (a
/// table of that name is already there) is left at 0001 by the failed update, none of the
/// migrations before the failing one half-applied, and its rows untouched.
#[tokio::test]
async fn a_failed_update_leaves_the_schema_as_it_was() {
    let (_dir, path, pool) = schema_0001().await;
    sqlx::query(
        "INSERT INTO jobs (name, path, content_hash, spec) VALUES ('old', 'old.toml', '0', '');
         CREATE TABLE attempts (x INTEGER);",
    )
    .execute(&pool)
    .await
    .expect("old rows and an obstacle for migration 0015");
    pool.close().await;

    let Err(err) = Store::open(&path).await else {
        panic!("the update succeeded");
    };
    assert!(err.to_string().contains("attempts"), "{err}");
    let options = sqlx::sqlite::SqliteConnectOptions::new().filename(&path);
    let pool = sqlx::SqlitePool::connect_with(options)
        .await
        .expect("reopen");
    let versions: Vec<i64> = sqlx::query_scalar("SELECT version FROM _sqlx_migrations")
        .fetch_all(&pool)
        .await
        .expect("versions");
    assert_eq!(versions, [1], "migrations 2–14 were rolled back with 15");
    let later: i64 = sqlx::query_scalar(
        "SELECT count(*) FROM sqlite_schema WHERE name IN ('samples_v2', 'job_runs', 'avalanches', 'fits', 'overlap_records')",
    )
    .fetch_one(&pool)
    .await
    .expect("tables");
    assert_eq!(later, 0, "no table of a later migration is left");
    let jobs: i64 = sqlx::query_scalar("SELECT count(*) FROM jobs")
        .fetch_one(&pool)
        .await
        .expect("jobs");
    assert_eq!(jobs, 1);
}

/// A database of another program is refused before anything is written to it: no polydem
/// tables, no migration record, no journal-mode change.
#[tokio::test]
async fn a_foreign_database_is_refused_and_left_unchanged() {
    let (_dir, path) = temp_db();
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    let options = sqlx::sqlite::SqliteConnectOptions::new()
        .filename(&path)
        .create_if_missing(true);
    let pool = sqlx::SqlitePool::connect_with(options)
        .await
        .expect("create");
    sqlx::query("CREATE TABLE jobs (id INTEGER PRIMARY KEY, owner TEXT); INSERT INTO jobs (owner) VALUES ('payroll');")
        .execute(&pool)
        .await
        .expect("foreign schema");
    pool.close().await;
    let before = std::fs::read(&path).expect("read");
    let err = Store::open(&path)
        .await
        .expect_err("a foreign database is refused");
    assert!(matches!(err, StoreError::Foreign { .. }), "{err}");
    assert!(err.to_string().contains("jobs"), "{err}");
    assert_eq!(
        std::fs::read(&path).expect("read"),
        before,
        "the file was changed"
    );
    assert!(!path.with_extension("db-wal").exists());
}

/// A catalogue written by a newer polydem (a migration this binary does not know) is refused
/// with a message that says so in plain words.
#[tokio::test]
async fn a_newer_catalogue_is_refused_with_a_readable_message() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.expect("open");
    store.close().await;
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", path.display()))
        .await
        .expect("connect");
    sqlx::query(
        "INSERT INTO _sqlx_migrations (version, description, success, checksum, execution_time) \
         VALUES (9999, 'from the future', 1, x'00', 0)",
    )
    .execute(&pool)
    .await
    .expect("future migration");
    pool.close().await;
    let err = Store::open(&path).await.expect_err("refused").to_string();
    assert!(
        err.contains("9999") && err.contains("newer polydem"),
        "{err}"
    );
    assert!(!err.contains("  "), "a run of spaces: {err:?}");
}

/// Observer rows go through the store by their table's declaration alone: an avalanche and an
/// overlap record land in their tables, bound by column name (integers as integers, NULLs as
/// NULL), are discarded after a step by the table's step column, and are refused, with nothing
/// written, when they name no registered table, miss a column, hold a NaN or belong after the
/// checkpoint.
#[tokio::test]
async fn observer_rows_land_by_their_tables_declaration() {
    use polydem::event::Avalanche;
    use polydem::observer::{avalanches, overlap_records};
    use polydem::table::{Cell, ObservedRow, Tables};
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    let (_, runs) = job_with_runs(&store).await;
    let id = runs[0];
    let event = |start: u64, end: u64| Avalanche {
        start_step: start,
        end_step: end,
        start_time: start as f64 * 1e-4,
        duration: (end - start) as f64 * 1e-4,
        start_strain: 0.25,
        peak_kinetic_energy: 2e-6,
        released_energy: 5e-6,
        energy_integral: 1e-9,
        interval: 1e-3,
        threshold: 1e-7,
        friction_drop: 0.01,
        stored_energy_drop: 1e-4,
        sliding_before: 0.1,
        sliding_after: 0.05,
        stiffness_before: None,
    };
    let record = |step: u64, fraction: f64| {
        overlap_records::TABLE.row(
            step,
            vec![
                Cell::Real(Some(fraction)),
                Cell::Integer(Some(3)),
                Cell::Integer(Some(17)),
                Cell::Integer(None),
            ],
        )
    };
    let rows = |observed: Vec<ObservedRow>| Tables {
        observed,
        ..Tables::default()
    };
    // An event that started before the first checkpoint and ended after it belongs to the
    // second: the row is complete at its end step.
    store
        .commit_checkpoint_with_rows(
            &ckpt(id, 100),
            &samples_between(0, 100),
            &rows(vec![avalanches::row(&event(20, 40)), record(50, 0.01)]),
            false,
        )
        .await
        .unwrap();
    store
        .commit_checkpoint_with_rows(
            &ckpt(id, 200),
            &samples_between(100, 200),
            &rows(vec![avalanches::row(&event(90, 130)), record(150, 0.02)]),
            false,
        )
        .await
        .unwrap();
    assert_eq!(
        store.avalanches(id).await.unwrap(),
        [event(20, 40), event(90, 130)]
    );
    assert_eq!(
        column(
            &store,
            "SELECT typeof(body_j) || typeof(wall) FROM overlap_records"
        )
        .await,
        [json!("integernull"), json!("integernull")]
    );
    assert_eq!(
        scalar(
            &store,
            "SELECT typeof(stiffness_before) FROM avalanches LIMIT 1"
        )
        .await,
        json!("null")
    );

    let refused = |observed: Vec<ObservedRow>, step: u64| {
        let store = &store;
        async move {
            store
                .commit_checkpoint_with_rows(&ckpt(id, step), &[], &rows(observed), false)
                .await
        }
    };
    let mut unknown = record(250, 0.03);
    unknown.table = "runs".into();
    let mut short = record(250, 0.03);
    short.cells.pop();
    for (bad, says) in [
        (unknown, "no observer writes a table of that name; known:"),
        (short, "it has 3 values for the 4 columns"),
        (record(250, f64::NAN), "fraction is NaN"),
        (
            record(350, 0.03),
            "belongs after the checkpoint at step 300",
        ),
    ] {
        let e = refused(vec![bad], 300).await.expect_err("refused");
        assert!(e.to_string().contains(says), "{e}");
    }
    assert_eq!(
        scalar(&store, "SELECT count(*) FROM overlap_records").await,
        json!(2)
    );
    assert_eq!(
        store.checkpoints(id).await.unwrap().len(),
        2,
        "nothing written"
    );

    // Discarding after step 100 keeps the rows complete by then, whenever they started.
    store.discard_after(id, Some(100)).await.unwrap();
    assert_eq!(store.avalanches(id).await.unwrap(), [event(20, 40)]);
    assert_eq!(
        column(&store, "SELECT step FROM overlap_records").await,
        [json!(50)]
    );
}

/// A catalogue whose newest migration is missing (an older polydem's file, or an update that
/// was interrupted) is refused by read-only commands with a message naming both versions,
/// not left to fail later on a missing column.
#[tokio::test]
async fn a_read_only_open_refuses_an_older_schema_by_its_versions() {
    let (_dir, path) = temp_db();
    let store = Store::open(&path).await.unwrap();
    store.close().await;
    let newest = polydem::store::migrations::newest_version();
    {
        use sqlx::ConnectOptions;
        let mut conn = sqlx::sqlite::SqliteConnectOptions::new()
            .filename(&path)
            .connect()
            .await
            .unwrap();
        sqlx::query("DELETE FROM _sqlx_migrations WHERE version = ?")
            .bind(newest)
            .execute(&mut conn)
            .await
            .unwrap();
    }
    match Store::open_read_only(&path).await {
        Err(e @ StoreError::Outdated { have, want, .. }) => {
            assert_eq!((have, want), (newest - 1, newest));
            let text = e.to_string();
            assert!(
                text.contains(&format!("migration {} of {newest}", newest - 1))
                    && text.contains("polydem resume --db"),
                "{text}"
            );
        }
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("an older schema was opened"),
    }
}
