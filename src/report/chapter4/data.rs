//! The runs of Chapter 4 as its report reads them (thesis Secs. 4.1–4.3): the selected runs of
//! the `packing_runs` view with their samples, and for shear cells the rotation profiles and
//! distributions of their snapshots.

use crate::store::manage::{SnapshotBin, SnapshotTable};
use crate::store::{PackingSample, SelectedPackingRun, Store};
use anyhow::Context;
use std::collections::BTreeMap;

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

/// The selected runs with their samples and snapshots, read where nothing can write.
pub async fn load(store: &Store, condition: &str) -> anyhow::Result<Vec<ShapeRun>> {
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
        let (rotation_profiles, rotation_pdf) = if run.kind.as_deref() == Some("shear_cell") {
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
            run,
        });
    }
    Ok(runs)
}
