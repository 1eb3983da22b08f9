//! Packings as the Chapter 3 report and the critical-state and Mohr–Coulomb analyses read them
//! (thesis Sec. 3.3): the selected runs of the `packing_runs` view with their test-phase
//! samples.

use crate::analysis::critical_state::FabricMeasure;
use crate::store::Store;
use anyhow::Context;
use std::collections::BTreeMap;

/// The protocol phase of the test itself (`Quantity::Phase`: 0 gravity, 1 compression,
/// 2 relaxation, 3 the test). Samples of the other phases (the preparation) are not analysed;
/// samples without a phase (an experiment with one phase) are.
pub const TEST_PHASE: i64 = 3;

/// One sample of the test phase, as the packing analyses read it (NULL → `None`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Row {
    /// Axial strain ε₁ (biaxial) or shear strain.
    pub strain: Option<f64>,
    /// Void ratio e.
    pub e: Option<f64>,
    /// Mean stress p′ (N/m).
    pub p: Option<f64>,
    /// Deviatoric stress q = σ₁ − σ₂ (N/m).
    pub q: Option<f64>,
    /// sin φ as sampled.
    pub sin_phi: Option<f64>,
    /// Coordination number Z.
    pub z: Option<f64>,
    /// Fabric tensor F_xx.
    pub fxx: Option<f64>,
    /// Fabric tensor F_yy.
    pub fyy: Option<f64>,
    /// Fabric tensor F_xy.
    pub fxy: Option<f64>,
    /// σ₁ from the walls (N/m).
    pub sigma_1: Option<f64>,
    /// σ₂ from the walls (N/m).
    pub sigma_2: Option<f64>,
    /// Time t (s).
    pub time: Option<f64>,
    /// Fraction of sliding contacts n_s.
    pub sliding: Option<f64>,
    /// Deviatoric strain γ = ε₁ − ε₂ (Eq. 3.3).
    pub gamma: Option<f64>,
}

impl Row {
    /// sin φ as sampled, else q/(2p′) = (σ₁ − σ₂)/(σ₁ + σ₂).
    pub fn sin_phi(&self) -> Option<f64> {
        self.sin_phi.or(match (self.p, self.q) {
            (Some(p), Some(q)) if p > 0.0 => Some(q / (2.0 * p)),
            _ => None,
        })
    }
}

/// A selected run with its parameters from `packing_runs` and its test-phase samples.
#[derive(Debug, Clone, Default)]
pub struct PackingRun {
    /// The run.
    pub id: i64,
    /// The job that first recorded it.
    pub job: Option<String>,
    /// The experiment's kind (`biaxial`, `shear_cell`).
    pub kind: Option<String>,
    /// The confining pressure p₀ (N/m).
    pub p0: Option<f64>,
    /// Where p₀ came from (`parameter`, `measured`).
    pub p0_source: Option<String>,
    /// Interparticle friction μ.
    pub mu: Option<f64>,
    /// Preparation protocol (`dense`, `loose`).
    pub protocol: Option<String>,
    /// Seed of the tessellation.
    pub seed: Option<i64>,
    /// Number of grains N.
    pub grains: Option<i64>,
    /// A biaxial test's loading: `strain` or `stress`.
    pub control: Option<String>,
    /// A stress-controlled test's amplitude Δσ (Eq. 3.4).
    pub delta_sigma: Option<f64>,
    /// The run's status.
    pub status: Option<String>,
    /// Wall seconds of its timed attempts, where recorded.
    pub wall_seconds: Option<f64>,
    /// Its test-phase samples in step order.
    pub rows: Vec<Row>,
}

impl PackingRun {
    /// The thesis's deviatoric fabric for the run's kind: F₁₁ − F₂₂ of a biaxial test, the
    /// difference of the principal values otherwise.
    pub fn fabric_measure(&self) -> FabricMeasure {
        match self.kind.as_deref() {
            Some("biaxial") => FabricMeasure::Axial,
            _ => FabricMeasure::Principal,
        }
    }

    /// The run's samples with a strain and `value`, as (strain, value) in strain order.
    pub fn series(&self, value: impl Fn(&Row) -> Option<f64>) -> Vec<(f64, f64)> {
        crate::report::series(&self.rows, |r| r.strain, value)
    }
}

/// The selected runs with their test-phase samples, read where nothing can write.
pub async fn load(store: &Store, condition: Option<&str>) -> anyhow::Result<Vec<PackingRun>> {
    let selected = store.selected_packing_runs(condition).await.map_err(|e| {
        anyhow::anyhow!(
            "--where {:?}: {e} (a selection is an SQL condition over the columns of \
             the packing_runs view: run_id, job_id, job, kind, p0, p0_source, mu, lambda, axis, \
             random_rotation, protocol, seed, grains, control, delta_sigma, status; e.g. \"mu = 0.5 AND protocol = \
             'dense'\")",
            condition.unwrap_or("1")
        )
    })?;
    if selected.is_empty() {
        anyhow::bail!(
            "no runs match the selection --where {:?}",
            condition.unwrap_or("1")
        );
    }
    let ids: Vec<i64> = selected.iter().map(|r| r.run_id).collect();
    let mut by_run: BTreeMap<i64, Vec<Row>> = BTreeMap::new();
    for s in store
        .packing_samples(&ids, TEST_PHASE)
        .await
        .context("reading the samples of the selected runs")?
    {
        by_run.entry(s.run_id).or_default().push(Row {
            strain: s.strain,
            e: s.void_ratio,
            p: s.mean_stress,
            q: s.deviatoric_stress,
            sin_phi: s.sin_phi,
            z: s.coordination,
            fxx: s.fabric_xx,
            fyy: s.fabric_yy,
            fxy: s.fabric_xy,
            sigma_1: s.sigma_1,
            sigma_2: s.sigma_2,
            time: s.time,
            sliding: s.sliding_fraction,
            gamma: s.strain_1.zip(s.strain_2).map(|(a, b)| a - b),
        });
    }
    let wall: BTreeMap<i64, f64> = store
        .engine_time(&ids)
        .await
        .context("reading the runs' time use")?
        .into_iter()
        .map(|t| (t.run_id, t.wall_seconds))
        .collect();
    Ok(selected
        .into_iter()
        .map(|r| PackingRun {
            wall_seconds: wall.get(&r.run_id).copied(),
            id: r.run_id,
            rows: by_run.remove(&r.run_id).unwrap_or_default(),
            job: r.job,
            kind: r.kind,
            p0: r.p0,
            p0_source: r.p0_source,
            mu: r.mu,
            protocol: r.protocol,
            seed: r.seed,
            grains: r.grains,
            control: r.control,
            delta_sigma: r.delta_sigma,
            status: r.status,
        })
        .collect())
}
