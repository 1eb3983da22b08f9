//! What a worker on another host exchanges with the scheduler through the run's folder on the
//! shared file system, so that the catalogue (SQLite, which must not be written over a network
//! file system) keeps one writer on its own host.
//!
//! - `run.json`: the run as the scheduler last read it (parameters, steps, attempt), written
//!   before each submission; the worker never opens the database.
//! - `restore.json`: the newest checkpoint committed to the catalogue, rewritten after every
//!   ingestion, so that a requeued worker starts from it.
//! - `bundle-STEP.bin`: what a local worker would commit with the checkpoint at STEP (the
//!   checkpoint's row, the samples, avalanches and snapshot rows since the previous one, and
//!   whether the run is done), CRC-checked, written after the checkpoint file to a temporary
//!   name, fsynced and renamed.
//! - `progress`: the worker's step, rewritten about once a second (liveness and progress).
//! - `attempt.json`: the build and machine of the worker's attempt, entered in `attempts` at the
//!   next ingestion.
//! - `outcome.json`: how the worker ended when that is not a committed end: interrupted, or
//!   failed with its error text.
//!
//! [`ingest`] commits bundles in step order, each in one transaction with its checkpoint row.
//! Rows at or before the catalogue's newest checkpoint are already there (a worker that
//! restarted from an older checkpoint recomputes them bitwise identically), so they are
//! dropped: every row lands exactly once whatever the interleaving of crashes, requeues and
//! ingestions.

use crate::checkpoint;
use crate::store::{CheckpointRow, RunRow, RunStatus, Store, StoreError};
use polydem_model::quantity::Sample;
use polydem_model::table::Tables;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// A file of the exchange that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// Reading or writing failed.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        cause: std::io::Error,
    },
    /// The file's contents do not decode or fail their checksum.
    #[error("{}: {reason}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The catalogue refused a commit.
    #[error(transparent)]
    Store(#[from] StoreError),
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RemoteError + '_ {
    move |cause| RemoteError::Io {
        path: path.to_owned(),
        cause,
    }
}

/// What a local worker commits with one checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bundle {
    /// The checkpoint's row (its file is beside the bundle).
    pub row: CheckpointRow,
    /// Samples since the previous checkpoint.
    pub samples: Vec<Sample>,
    /// Snapshot and observer rows since the previous checkpoint.
    pub tables: Tables,
    /// Whether this is the run's final checkpoint.
    pub done: bool,
}

/// How a worker ended when it did not commit the run's end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// `interrupted` (stopped after a checkpoint) or `failed`.
    pub status: RunStatus,
    /// The error text of a failure.
    pub error: Option<String>,
}

const RUN: &str = "run.json";
const RESTORE: &str = "restore.json";
const PROGRESS: &str = "progress";
const OUTCOME: &str = "outcome.json";
const ATTEMPT: &str = "attempt.json";

/// File name of the bundle of the checkpoint at `step`.
pub fn bundle_name(step: u64) -> String {
    format!("bundle-{step:012}.bin")
}

/// Write `bytes` to `path` atomically: a temporary beside it, fsynced, renamed, the folder
/// fsynced.
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), RemoteError> {
    write_replacing(path, bytes, true)
}

/// Write `bytes` to a temporary beside `path` and rename it over `path`, so that a reader sees
/// the old or the new contents, never a part; `durable` also fsyncs the file and the folder
/// (not needed for what a crash may lose, like the worker's progress).
fn write_replacing(path: &Path, bytes: &[u8], durable: bool) -> Result<(), RemoteError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let tmp = dir.join(format!(".{}.tmp", name.unwrap_or_default()));
    {
        let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        f.write_all(bytes).map_err(io(&tmp))?;
        if durable {
            f.sync_all().map_err(io(&tmp))?;
        }
    }
    std::fs::rename(&tmp, path).map_err(io(path))?;
    if durable {
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), RemoteError> {
    let text = serde_json::to_vec_pretty(value).map_err(|e| RemoteError::Corrupt {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    write_atomic(path, &text)
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Option<T>, RemoteError> {
    match std::fs::read(path) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| RemoteError::Corrupt {
                path: path.to_owned(),
                reason: e.to_string(),
            }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(io(path)(e)),
    }
}

/// Prepare `dir` for a new worker of `run`: its `run.json` and `restore.json` (the newest
/// committed checkpoint, if any), and no outcome of an earlier attempt.
pub fn hand_over(
    dir: &Path,
    run: &RunRow,
    restore: Option<&CheckpointRow>,
) -> Result<(), RemoteError> {
    write_json(&dir.join(RUN), run)?;
    write_restore(dir, restore)?;
    clear_outcome(dir)
}

fn write_restore(dir: &Path, restore: Option<&CheckpointRow>) -> Result<(), RemoteError> {
    match restore {
        Some(row) => write_json(&dir.join(RESTORE), row),
        None => match std::fs::remove_file(dir.join(RESTORE)) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(&dir.join(RESTORE))(e)),
            _ => Ok(()),
        },
    }
}

/// The run as handed over, for the worker.
pub fn read_run(dir: &Path) -> Result<RunRow, RemoteError> {
    let path = dir.join(RUN);
    read_json(&path)?.ok_or_else(|| RemoteError::Corrupt {
        path,
        reason: "missing: the scheduler writes it before it submits the worker".into(),
    })
}

/// The checkpoints a worker may restore from, newest first: those of the bundles not yet
/// ingested, then the newest committed one.
pub fn restore_points(dir: &Path) -> Result<Vec<CheckpointRow>, RemoteError> {
    let mut rows = Vec::new();
    for path in bundles(dir)?.into_iter().rev() {
        match read_bundle(&path) {
            Ok(b) => rows.push(b.row),
            Err(e) => tracing::warn!("passing over a bundle: {e}"),
        }
    }
    if let Some(row) = read_json::<CheckpointRow>(&dir.join(RESTORE))? {
        if rows.iter().all(|r| r.step > row.step) {
            rows.push(row);
        }
    }
    Ok(rows)
}

/// The bundle files in `dir`, oldest first.
pub fn bundles(dir: &Path) -> Result<Vec<PathBuf>, RemoteError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(dir)(e)),
    };
    let mut out: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("bundle-") && n.ends_with(".bin"))
        })
        .collect();
    out.sort();
    Ok(out)
}

/// Write the bundle of a checkpoint already written to `dir`.
pub fn write_bundle(dir: &Path, bundle: &Bundle) -> Result<(), RemoteError> {
    let path = dir.join(bundle_name(bundle.row.step));
    let payload =
        polydem_model::state_encoding::encode_part(bundle).map_err(|e| RemoteError::Corrupt {
            path: path.clone(),
            reason: e.to_string(),
        })?;
    let mut bytes = crc32fast::hash(&payload).to_le_bytes().to_vec();
    bytes.extend_from_slice(&payload);
    write_atomic(&path, &bytes)
}

/// Read and verify a bundle.
pub fn read_bundle(path: &Path) -> Result<Bundle, RemoteError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    let corrupt = |reason: String| RemoteError::Corrupt {
        path: path.to_owned(),
        reason,
    };
    if bytes.len() < 4 {
        return Err(corrupt("shorter than its checksum".into()));
    }
    let (crc, payload) = bytes.split_at(4);
    let crc = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    if crc32fast::hash(payload) != crc {
        return Err(corrupt("checksum mismatch: the file is corrupt".into()));
    }
    polydem_model::state_encoding::decode_part(payload).map_err(|e| {
        corrupt(format!(
            "its checksum holds but its rows do not decode ({e}): a bundle written by another \
             version of polydem; finish the run with the version that started it, or forget \
             the bundle and resume from the newest checkpoint"
        ))
    })
}

/// Record the worker's step.
pub fn write_progress(dir: &Path, step: u64) -> Result<(), RemoteError> {
    write_replacing(&dir.join(PROGRESS), step.to_string().as_bytes(), false)
}

/// The worker's last recorded step.
pub fn read_progress(dir: &Path) -> Option<u64> {
    std::fs::read_to_string(dir.join(PROGRESS))
        .ok()?
        .trim()
        .parse()
        .ok()
}

/// Record the build and machine of the worker's attempt, for the scheduler to enter in the
/// `attempts` table at its next ingestion.
pub fn write_attempt(dir: &Path, attempt: &crate::provenance::Attempt) -> Result<(), RemoteError> {
    write_json(&dir.join(ATTEMPT), attempt)
}

/// Record how the worker ended.
pub fn write_outcome(dir: &Path, outcome: &Outcome) -> Result<(), RemoteError> {
    write_json(&dir.join(OUTCOME), outcome)
}

/// How the worker ended, if it said.
pub fn read_outcome(dir: &Path) -> Result<Option<Outcome>, RemoteError> {
    read_json(&dir.join(OUTCOME))
}

fn clear_outcome(dir: &Path) -> Result<(), RemoteError> {
    match std::fs::remove_file(dir.join(OUTCOME)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io(&dir.join(OUTCOME))(e)),
        _ => Ok(()),
    }
}

/// What one [`ingest`] did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Ingested {
    /// Bundles committed.
    pub committed: usize,
    /// Bundles already in the catalogue, deleted.
    pub duplicates: usize,
    /// The run's final checkpoint was committed.
    pub done: bool,
}

/// Commit the bundles in `dir` of `run_id`, oldest first, each in one transaction with its
/// checkpoint row, dropping what the catalogue already holds; then prune the run's checkpoints
/// to the newest `keep` (and the kept frames), delete each committed bundle and point
/// `restore.json` at the newest committed checkpoint. A corrupt bundle stops the ingestion
/// (the worker rewrites it if it restarts from an earlier checkpoint).
pub async fn ingest(
    store: &Store,
    run_id: i64,
    dir: &Path,
    keep: usize,
) -> Result<Ingested, RemoteError> {
    let mut report = Ingested::default();
    if let Some(attempt) = read_json::<crate::provenance::Attempt>(&dir.join(ATTEMPT))? {
        store.record_attempt(run_id, &attempt).await?;
        let path = dir.join(ATTEMPT);
        std::fs::remove_file(&path).map_err(io(&path))?;
    }
    for path in bundles(dir)? {
        let bundle = read_bundle(&path)?;
        let newest = store.run(run_id).await?.last_checkpoint_step;
        let fresh = |step: u64| newest.is_none_or(|n| step > n);
        if !fresh(bundle.row.step) {
            std::fs::remove_file(&path).map_err(io(&path))?;
            report.duplicates += 1;
            continue;
        }
        let mut row = bundle.row.clone();
        row.run_id = run_id;
        let samples: Vec<Sample> = bundle
            .samples
            .into_iter()
            .filter(|s| fresh(s.step))
            .collect();
        let mut tables = bundle.tables;
        tables.retain_after(newest);
        store
            .commit_checkpoint_with_rows(&row, &samples, &tables, bundle.done)
            .await?;
        report.committed += 1;
        report.done |= bundle.done;
        for old in store.prune_checkpoints(run_id, keep).await? {
            let _ = std::fs::remove_file(dir.join(&old.path));
        }
        std::fs::remove_file(&path).map_err(io(&path))?;
        write_restore(dir, store.checkpoints(run_id).await?.first())?;
    }
    if let Some(step) = read_progress(dir) {
        let run = store.run(run_id).await?;
        if step > run.step && run.status == RunStatus::Running {
            store.heartbeat(run_id, step).await?;
        }
    }
    Ok(report)
}

/// Where a remote worker's files go: the run folder beside the database.
pub fn run_dir(db: &Path, run_id: i64) -> PathBuf {
    checkpoint::run_dir(db, run_id)
}
