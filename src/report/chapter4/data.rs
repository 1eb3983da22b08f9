//! The runs of Chapter 4 as its report reads them (thesis Secs. 4.1–4.3): the selected runs of
//! the `packing_runs` view with their samples, and for shear cells the rotation profiles and
//! distributions of their snapshots.

use crate::store::manage::{SnapshotBin, SnapshotTable};
use crate::store::{PackingSample, SelectedPackingRun, Store};
use anyhow::Context;
use std::collections::BTreeMap;
use std::path::Path;

/// Layers of [`FinalLayers::profile`]: two rows each in the 12-row cell of
/// `jobs/shape-shear-cell-lambda.toml`.
pub const ORIENTATION_LAYERS: u32 = 6;

/// The particles' orientation layer by layer in a shear cell's final state (Sec. 4.3.3), read
/// from its last checkpoint: the grains next to the driven layers keep those layers'
/// orientation, so the cell's θ_I mixes the shear zone with the walls' memory.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FinalLayers {
    /// The step of the state.
    pub step: u64,
    /// θ_I (degrees) and the free particles of each of [`ORIENTATION_LAYERS`] layers, bottom
    /// first.
    pub profile: Vec<(Option<f64>, usize)>,
    /// θ_I of the free particles in the middle half of the height.
    pub middle: Option<f64>,
}

/// The protocol phase of a preparation's relaxed state and of a test (`Quantity::Phase`).
pub const FINAL_PHASE: i64 = 3;

/// A selected run with its samples (phase [`FINAL_PHASE`] or without a phase, in step order).
#[derive(Debug, Clone)]
pub struct ShapeRun {
    /// Its parameters.
    pub run: SelectedPackingRun,
    /// Its samples.
    pub rows: Vec<PackingSample>,
    /// The per-layer mean accumulated rotation at each snapshot (shear cells).
    pub rotation_profiles: Vec<SnapshotBin>,
    /// The PDF of accumulated rotations at each snapshot (shear cells).
    pub rotation_pdf: Vec<SnapshotBin>,
    /// Wall seconds of its timed attempts, where recorded.
    pub wall_seconds: Option<f64>,
    /// A shear cell's orientation by layer in its last state; `None` when that state's file is
    /// not beside the database (a database copied without its run folders).
    pub final_layers: Option<FinalLayers>,
}

impl ShapeRun {
    /// The run's samples with a strain and `value`, as (strain, value) in strain order.
    pub fn series(&self, value: impl Fn(&PackingSample) -> Option<f64>) -> Vec<(f64, f64)> {
        crate::report::series(&self.rows, |r| r.strain, value)
    }

    /// Its stretch: "V" or "H" (the axis it was stretched along), "VR" or "HR" for grains turned
    /// at random before the compression, "" for isotropic grains (λ = 1).
    pub fn axis_label(&self) -> String {
        if self.run.lambda.unwrap_or(1.0) <= 1.0 {
            return String::new();
        }
        let r = if self.run.random_rotation == Some(true) {
            "R"
        } else {
            ""
        };
        format!("{}{r}", self.run.axis.as_deref().unwrap_or("V"))
    }

    /// The label of its shape: "λ = 2.3 V", "λ = 2.3 HR", "λ = 1" for isotropic grains.
    pub fn shape(&self) -> String {
        match self.axis_label().as_str() {
            "" => "λ = 1".into(),
            axis => format!("λ = {} {axis}", self.run.lambda.unwrap_or(1.0)),
        }
    }
}

/// The orientation by layer of run `id`'s last recorded state, from its folder beside `db`;
/// `None` without a checkpoint file there, an error naming the run and step for one that is
/// damaged.
async fn final_layers(store: &Store, db: &Path, id: i64) -> anyhow::Result<Option<FinalLayers>> {
    let rows = store
        .checkpoints(id)
        .await
        .with_context(|| format!("run {id}: reading its checkpoints"))?;
    let Some(last) = rows.first() else {
        return Ok(None);
    };
    let path = crate::checkpoint::run_dir(db, id).join(&last.path);
    if !path.exists() {
        return Ok(None);
    }
    let world = crate::checkpoint::read_recorded(&path, &last.checksum)
        .with_context(|| format!("run {id}: reading its state at step {}", last.step))?
        .world;
    Ok(Some(FinalLayers {
        step: last.step,
        profile: crate::experiment::packing::orientation_profile(&world, ORIENTATION_LAYERS),
        middle: crate::experiment::packing::middle_orientation(&world),
    }))
}

/// The selected runs of the database `db` with their samples and snapshots, read where
/// nothing can write; shear cells with their final orientation by layer.
pub async fn load(store: &Store, db: &Path, condition: &str) -> anyhow::Result<Vec<ShapeRun>> {
    let selected = store
        .selected_packing_runs(Some(condition))
        .await
        .map_err(|e| {
            anyhow::anyhow!(
                "--where {condition:?}: {e} (a selection is an SQL condition over the columns \
                 of the packing_runs view: run_id, job_id, job, kind, p0, p0_source, mu, lambda, \
                 axis, random_rotation, protocol, seed, grains, control, delta_sigma, status; e.g. \"kind = \
                 'shear_cell' AND lambda <= 2.3\")"
            )
        })?;
    if selected.is_empty() {
        anyhow::bail!("no runs match the selection --where {condition:?}");
    }
    let ids: Vec<i64> = selected.iter().map(|r| r.run_id).collect();
    let mut by_run: BTreeMap<i64, Vec<PackingSample>> = BTreeMap::new();
    for s in store
        .packing_samples(&ids, FINAL_PHASE)
        .await
        .context("reading the samples of the selected runs")?
    {
        by_run.entry(s.run_id).or_default().push(s);
    }
    let wall: BTreeMap<i64, f64> = store
        .engine_time(&ids)
        .await
        .context("reading the runs' time use")?
        .into_iter()
        .map(|t| (t.run_id, t.wall_seconds))
        .collect();
    let mut runs = Vec::with_capacity(selected.len());
    for run in selected {
        let id = run.run_id;
        let cell = run.kind.as_deref() == Some("shear_cell");
        let layers = if cell {
            final_layers(store, db, id).await?
        } else {
            None
        };
        let (rotation_profiles, rotation_pdf) = if cell {
            let what = || format!("reading run {id}'s snapshots");
            (
                store
                    .snapshot_bins(id, SnapshotTable::Profiles, "rotation_mean")
                    .await
                    .with_context(what)?,
                store
                    .snapshot_bins(id, SnapshotTable::Distributions, "rotation_pdf")
                    .await
                    .with_context(what)?,
            )
        } else {
            (Vec::new(), Vec::new())
        };
        runs.push(ShapeRun {
            rows: by_run.remove(&id).unwrap_or_default(),
            wall_seconds: wall.get(&id).copied(),
            rotation_profiles,
            rotation_pdf,
            final_layers: layers,
            run,
        });
    }
    Ok(runs)
}
