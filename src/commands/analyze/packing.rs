//! Packings as the critical-state and Mohr–Coulomb analyses read them (thesis Sec. 3.3): the
//! selected runs with their test-phase samples.

use super::*;

/// The protocol phase of the test itself (`Quantity::Phase`: 0 gravity, 1 compression,
/// 2 relaxation, 3 the test). Samples of the other phases (the preparation) are not analysed;
/// samples without a phase (an experiment with one phase) are.
pub(super) const TEST_PHASE: i64 = 3;

/// One sample of the test phase, as the packing analyses read it (NULL → `None`).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Row {
    pub(super) strain: Option<f64>,
    pub(super) e: Option<f64>,
    pub(super) p: Option<f64>,
    pub(super) q: Option<f64>,
    pub(super) sin_phi: Option<f64>,
    pub(super) z: Option<f64>,
    pub(super) fxx: Option<f64>,
    pub(super) fyy: Option<f64>,
    pub(super) fxy: Option<f64>,
    pub(super) sigma_1: Option<f64>,
    pub(super) sigma_2: Option<f64>,
}

impl Row {
    /// sin φ as sampled, else q/(2p′) = (σ₁ − σ₂)/(σ₁ + σ₂).
    pub(super) fn sin_phi(&self) -> Option<f64> {
        self.sin_phi.or(match (self.p, self.q) {
            (Some(p), Some(q)) if p > 0.0 => Some(q / (2.0 * p)),
            _ => None,
        })
    }
}

/// A selected run with its parameters from `packing_runs` and its test-phase samples.
#[derive(Debug, Clone)]
pub(super) struct PackingRun {
    pub(super) id: i64,
    pub(super) kind: Option<String>,
    pub(super) p0: Option<f64>,
    pub(super) p0_source: Option<String>,
    pub(super) mu: Option<f64>,
    pub(super) protocol: Option<String>,
    pub(super) status: Option<String>,
    pub(super) rows: Vec<Row>,
}

impl PackingRun {
    /// The parameters every result of the run carries.
    pub(super) fn describe(&self) -> Value {
        json!({
            "kind": self.kind,
            "p0": self.p0,
            "p0_source": self.p0_source,
            "mu": self.mu,
            "protocol": self.protocol,
            "status": self.status,
        })
    }

    /// The thesis's deviatoric fabric for the run's kind: F₁₁ − F₂₂ of a biaxial test, the
    /// difference of the principal values otherwise.
    pub(super) fn fabric_measure(&self) -> FabricMeasure {
        match self.kind.as_deref() {
            Some("biaxial") => FabricMeasure::Axial,
            _ => FabricMeasure::Principal,
        }
    }
}

/// The selected runs with their test-phase samples, read where nothing can write.
pub(super) async fn load_packing(
    store: &Store,
    condition: Option<&str>,
) -> anyhow::Result<Vec<PackingRun>> {
    let selected = store.selected_packing_runs(condition).await.map_err(|e| {
        anyhow::anyhow!(
            "--where {:?}: {e} (a selection is an SQL condition over the columns of \
             the packing_runs view: run_id, job_id, job, kind, p0, p0_source, mu, lambda, axis, \
             random_rotation, protocol, seed, status; e.g. \"mu = 0.5 AND protocol = 'dense'\")",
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
        });
    }
    Ok(selected
        .into_iter()
        .map(|r| PackingRun {
            id: r.run_id,
            rows: by_run.remove(&r.run_id).unwrap_or_default(),
            kind: r.kind,
            p0: r.p0,
            p0_source: r.p0_source,
            mu: r.mu,
            protocol: r.protocol,
            status: r.status,
        })
        .collect())
}

/// Refuse a bad `--tolerance` or `--window` before reading anything.
pub(super) fn check_rule(rule: &SteadyRule) -> anyhow::Result<()> {
    if !(rule.min_span.is_finite() && rule.min_span > 0.0) {
        anyhow::bail!(
            "--window {}: the window is a strain span > 0 (e.g. 0.05)",
            rule.min_span
        );
    }
    if !(rule.tolerance.is_finite() && rule.tolerance >= 0.0) {
        anyhow::bail!(
            "--tolerance {}: the tolerance is a number of fluctuations >= 0 (e.g. 2)",
            rule.tolerance
        );
    }
    Ok(())
}

/// Mean and standard deviation of `values` as `name` and `name_sd` in `v`.
pub(super) fn put_stat(v: &mut Value, name: &str, values: &[f64]) {
    if let Some((mean, sd)) = critical_state::mean_sd(values) {
        v[name] = json!(mean);
        v[format!("{name}_sd")] = json!(sd);
    }
}

/// A drift report as JSON.
pub(super) fn drift_json(d: &critical_state::Drift) -> Value {
    json!({
        "series": d.name,
        "drift": d.drift,
        "offset": d.offset,
        "fluctuation": d.fluctuation,
        "allowed": d.allowed,
        "window_start": d.window_start,
    })
}
