//! The relaxation test's models (every parameter but Δt, per tangential spring), each with its
//! converged t_R and its admissible time step T_t (Eq. 6.3).

use super::data::RelaxationRun;
use crate::analysis::relaxation;
use polydem_engine::measure::envelope::DecayFit;
use std::collections::BTreeMap;

/// One model of a selection: its runs at the different Δt and what they converge to.
#[derive(Debug, Clone)]
pub struct Model {
    /// Every parameter but Δt and the spring, e.g. `disc thesis rot=0 gear5 kn=1 mu=500`.
    pub group: String,
    /// Its tangential spring (`cundall` or `geometric`).
    pub tangential: String,
    /// Its runs (indices into the selection).
    pub members: Vec<usize>,
    /// (Δt/t_c, t_R/t_c) of the members whose envelope gave a fit.
    pub points: Vec<(f64, f64)>,
    /// The closed-form Δt → 0 limit of t_R (in t_c), where known.
    pub limit: Option<f64>,
    /// Whether that limit is the model's reference: some spring's t_R at its smallest step
    /// reaches it (a contact that slid does not, and is judged against its smallest step).
    pub limit_holds: bool,
    /// The converged t_R (in t_c) the steps are judged against, and the largest admissible
    /// Δt/t_c (t_R within the tolerance from there down), where the runs give one.
    pub converged: Option<(f64, Option<f64>)>,
    /// The largest Δt/t_c run.
    pub max_dt: f64,
}

impl Model {
    /// The reference t_R is the closed-form limit, not the smallest step's t_R.
    pub fn judged_by_limit(&self) -> bool {
        self.limit_holds && self.limit.is_some()
    }

    /// The largest admissible Δt/t_c (T_t of Eq. 6.3).
    pub fn admissible(&self) -> Option<f64> {
        self.converged.and_then(|c| c.1)
    }
}

/// The fit of each run's envelope (`None` where it gave none).
pub fn fits(runs: &[RelaxationRun], window: relaxation::FitWindow) -> Vec<Option<DecayFit>> {
    runs.iter()
        .map(|r| relaxation::relaxation_time(&r.peaks, r.contact_time, window))
        .collect()
}

/// The models of `runs`, in a fixed order (group, then spring), with what converged within
/// `tolerance` (relative).
pub fn models(runs: &[RelaxationRun], fits: &[Option<DecayFit>], tolerance: f64) -> Vec<Model> {
    let mut groups: BTreeMap<(String, String), Vec<usize>> = BTreeMap::new();
    for (k, r) in runs.iter().enumerate() {
        groups
            .entry((r.group.clone(), r.tangential.clone()))
            .or_default()
            .push(k);
    }
    let mut models: Vec<Model> = groups
        .into_iter()
        .map(|((group, tangential), members)| {
            let points: Vec<(f64, f64)> = members
                .iter()
                .filter_map(|&k| Some((runs[k].dt_over_tc, fits[k]?.relaxation_time)))
                .collect();
            let first = &runs[members[0]];
            Model {
                group,
                tangential,
                limit: first.limit.map(|l| l / first.contact_time),
                max_dt: points.iter().map(|p| p.0).fold(0.0, f64::max),
                members,
                points,
                limit_holds: false,
                converged: None,
            }
        })
        .collect();
    // The limit assumes a contact that never slides: it holds for a group (both springs) when
    // some spring's t_R at its smallest step reaches it.
    let mut holds: BTreeMap<String, bool> = BTreeMap::new();
    for m in &models {
        let reached = m.limit.is_some_and(|l| {
            m.points
                .iter()
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .is_some_and(|&(_, t_r)| (t_r / l - 1.0).abs() <= tolerance)
        });
        *holds.entry(m.group.clone()).or_default() |= reached;
    }
    for m in &mut models {
        m.limit_holds = holds.get(&m.group).copied().unwrap_or(false);
        let limit = m.limit.filter(|_| m.limit_holds);
        m.converged = relaxation::admissible_step(&m.points, tolerance, limit);
    }
    models
}
