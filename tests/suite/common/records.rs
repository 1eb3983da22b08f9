//! Runs recorded through the library's `Store` API as `polydem run` records them, with samples
//! and snapshot rows made by the test: catalogues of synthetic runs with known answers for the
//! analyses and reports.

use polydem::store::{CheckpointRow, NewRun, Sample, Store};
use polydem::table::Tables;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// A runtime for the store's async API.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

/// Record the job `name` as `polydem run` would; returns each run's id with its parameters.
pub async fn record_job(store: &Store, name: &str, text: &str) -> Vec<(i64, Value)> {
    let path = format!("jobs/{name}.toml");
    let job = polydem::job::parse(Path::new(&path), text).expect("job parses");
    let runs: Vec<NewRun> = job
        .runs
        .iter()
        .map(|r| {
            let key: BTreeMap<&String, Value> = r
                .key
                .iter()
                .map(|(k, v)| (k, serde_json::to_value(v).expect("key")))
                .collect();
            NewRun {
                run_key: serde_json::to_string(&key).expect("key"),
                params_json: serde_json::to_string(&r.spec).expect("params"),
                swept: Vec::new(),
                total_steps: 100_000,
                dt: r.dt,
            }
        })
        .collect();
    let job_id = store
        .ensure_job(name, &path, &job.content_hash, text)
        .await
        .expect("job");
    let ids = store.ensure_runs(job_id, &runs).await.expect("runs");
    ids.into_iter()
        .zip(&job.runs)
        .map(|(id, r)| (id, serde_json::to_value(&r.spec).expect("params")))
        .collect()
}

/// Commit `samples` and the snapshot rows `tables` of run `id` with one final checkpoint.
pub async fn commit(store: &Store, id: i64, samples: &[Sample], tables: &Tables) {
    let last = samples.last().map_or(0, |s| s.step);
    let ckpt = CheckpointRow {
        run_id: id,
        step: last,
        path: format!("{last:012}.ckpt"),
        bytes: 1,
        checksum: "0".into(),
        kept: false,
        build: None,
        health_reference: None,
    };
    store
        .commit_checkpoint_with_rows(&ckpt, samples, tables, true)
        .await
        .expect("commit");
}
