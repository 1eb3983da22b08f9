//! The store of prepared samples on files: one folder per preparation key under
//! `<db stem>.runs/prepared/`, holding the sample as a checkpoint of step 0 and the keys it was
//! made with (`prepare.json`). Every run of a database that starts from the same preparation
//! (Sec. 4.2: the biaxial tests of a sweep) reads it instead of preparing again.

use crate::checkpoint;
use polydem_engine::World;
use polydem_model::experiment::{BuildError, SampleStore};
use std::path::{Path, PathBuf};

/// The prepared samples of one database.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PreparedSamples {
    root: PathBuf,
}

impl PreparedSamples {
    /// The store of the database `db`: `jobs/polydem.db` → `jobs/polydem.runs/prepared/`.
    pub fn of_database(db: &Path) -> Self {
        Self {
            root: checkpoint::run_dir(db, 0).with_file_name("prepared"),
        }
    }

    /// The folder that holds one folder per prepared sample.
    pub fn root(&self) -> &Path {
        &self.root
    }

    fn folder(&self, key: &str) -> PathBuf {
        self.root.join(key)
    }

    /// The sample kept in `dir`, if one is there and can be read.
    fn load(dir: &Path) -> Option<World> {
        let file = dir.join(checkpoint::file_name(0));
        if !file.exists() {
            return None;
        }
        match checkpoint::read(&file) {
            Ok(saved) => {
                tracing::info!("starting from the prepared sample {}", file.display());
                Some(saved.world)
            }
            Err(e) => {
                tracing::warn!("prepared sample unusable, preparing again: {e}");
                None
            }
        }
    }

    /// Keep `world` in `dir` (the caller holds the lock).
    fn keep(dir: &Path, keys: &str, world: &World) -> Result<(), BuildError> {
        let bytes =
            polydem_model::state_encoding::encode_world(world).map_err(|e| store_error(dir, e))?;
        checkpoint::write(dir, 0, &bytes).map_err(|e| store_error(dir, e))?;
        std::fs::write(dir.join("prepare.json"), keys).map_err(|e| store_error(dir, e))
    }
}

impl SampleStore for PreparedSamples {
    fn get_or_make(
        &self,
        key: &str,
        keys: &str,
        make: &mut dyn FnMut() -> Result<World, BuildError>,
    ) -> Result<World, BuildError> {
        let dir = self.folder(key);
        let _lock = wait_for_lock(&dir)?;
        if let Some(world) = Self::load(&dir) {
            return Ok(world);
        }
        let world = make()?;
        Self::keep(&dir, keys, &world)?;
        Ok(world)
    }

    fn offer(&self, key: &str, keys: &str, world: &World) -> Result<(), BuildError> {
        let dir = self.folder(key);
        let _lock = wait_for_lock(&dir)?;
        if checkpoint::read(&dir.join(checkpoint::file_name(0))).is_ok() {
            return Ok(());
        }
        Self::keep(&dir, keys, world)
    }
}

fn store_error(dir: &Path, e: impl std::fmt::Display) -> BuildError {
    BuildError::Store {
        path: dir.to_owned(),
        reason: e.to_string(),
    }
}

/// Take a prepared sample's lock, waiting while another process prepares the same sample.
fn wait_for_lock(dir: &Path) -> Result<std::fs::File, BuildError> {
    loop {
        match checkpoint::lock_run(dir) {
            Ok(Some(f)) => return Ok(f),
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(200)),
            Err(e) => return Err(store_error(dir, e)),
        }
    }
}
