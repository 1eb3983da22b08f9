//! The fits of `polydem analyze relaxation`: t_R of each run from its E_k envelope (Sec. 6.3),
//! the admissible time step T_t of each model against its reference (Eq. 6.3), and the
//! geometric over Cundall ratio of those steps.

use super::relaxation::RelaxationRun;
use super::{Fit, Section};
use crate::analysis::relaxation;
use polydem_engine::measure::envelope::DecayFit;
use serde_json::{json, Value};
use std::collections::BTreeMap;

const RELAXATION_RUN_KEYS: [&str; 19] = [
    "shape",
    "sides",
    "loading",
    "rotation",
    "tangential",
    "integrator",
    "kn",
    "mu",
    "dt_over_tc",
    "t_r",
    "t_r_se",
    "limit",
    "error_vs_limit",
    "error_vs_reference",
    "points",
    "from_tc",
    "to_tc",
    "status",
    "error",
];

const RELAXATION_MODEL_KEYS: [&str; 15] = [
    "shape",
    "sides",
    "loading",
    "rotation",
    "tangential",
    "integrator",
    "kn",
    "mu",
    "runs",
    "smallest_dt_over_tc",
    "t_r_smallest_dt",
    "limit",
    "smallest_dt_vs_limit",
    "reference",
    "admissible_dt_over_tc",
];

const RELAXATION_RATIO_KEYS: [&str; 11] = [
    "shape",
    "sides",
    "loading",
    "rotation",
    "integrator",
    "kn",
    "mu",
    "cundall_admissible",
    "geometric_admissible",
    "ratio",
    "ratio_is_lower_bound",
];

/// A model: its group (the parameters but Δt and the spring) and its tangential spring.
type ModelKey = (String, String);

/// Per model: the reference t_R, the admissible step (if any) and the largest step run.
type Converged = BTreeMap<ModelKey, (f64, Option<f64>, f64)>;

/// Per run t_R (in t_c) and its errors; per model the admissible step; per model pair the
/// geometric/Cundall ratio of admissible steps.
pub(super) fn sections(
    runs: &[RelaxationRun],
    window: relaxation::FitWindow,
    tolerance: f64,
) -> Vec<Section> {
    let fits: Vec<Option<DecayFit>> = runs
        .iter()
        .map(|r| relaxation::relaxation_time(&r.peaks, r.contact_time, window))
        .collect();
    // Models: same parameters but Δt, in a fixed order.
    let mut models: BTreeMap<ModelKey, Vec<usize>> = BTreeMap::new();
    for (k, r) in runs.iter().enumerate() {
        models
            .entry((r.group.clone(), r.tangential.clone()))
            .or_default()
            .push(k);
    }
    let (model_fits, converged) = model_fits(runs, &fits, &models, tolerance);
    vec![
        Section {
            title: Some("relaxation time t_R (in t_c) of each run"),
            keys: &RELAXATION_RUN_KEYS,
            fits: run_fits(runs, &fits, &converged, window),
        },
        Section {
            title: Some("admissible time step per model: t_R within the tolerance of the reference (the closed-form limit, else t_R at the smallest step) from there down"),
            keys: &RELAXATION_MODEL_KEYS,
            fits: model_fits,
        },
        Section {
            title: Some("admissible step, geometric over Cundall"),
            keys: &RELAXATION_RATIO_KEYS,
            fits: ratio_fits(runs, &models, &converged),
        },
    ]
}

/// (Δt/t_c, t_R/t_c) of the members of a model whose envelope gave a fit.
fn points(runs: &[RelaxationRun], fits: &[Option<DecayFit>], members: &[usize]) -> Vec<(f64, f64)> {
    members
        .iter()
        .filter_map(|&k| Some((runs[k].dt_over_tc, fits[k]?.relaxation_time)))
        .collect()
}

/// Per group, whether the closed-form limit is its reference. The limit assumes a contact that
/// never slides: it is the reference of a group (both springs) only when some spring's t_R at
/// its smallest step reaches it; a group whose contact slid (μ small against the load) is
/// judged against its smallest step.
fn limit_holds<'a>(
    runs: &[RelaxationRun],
    fits: &[Option<DecayFit>],
    models: &'a BTreeMap<ModelKey, Vec<usize>>,
    tolerance: f64,
) -> BTreeMap<&'a String, bool> {
    let mut holds: BTreeMap<&String, bool> = BTreeMap::new();
    for ((group, _), members) in models {
        let pts = points(runs, fits, members);
        let first = &runs[members[0]];
        let reached = first.limit.is_some_and(|l| {
            pts.iter()
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .is_some_and(|&(_, t_r)| (t_r / (l / first.contact_time) - 1.0).abs() <= tolerance)
        });
        *holds.entry(group).or_default() |= reached;
    }
    holds
}

/// One row per model (its smallest step's t_R, the reference and the admissible step), and what
/// converged.
fn model_fits(
    runs: &[RelaxationRun],
    fits: &[Option<DecayFit>],
    models: &BTreeMap<ModelKey, Vec<usize>>,
    tolerance: f64,
) -> (Vec<Fit>, Converged) {
    let limit_holds = limit_holds(runs, fits, models, tolerance);
    let mut converged = Converged::new();
    let mut out = Vec::new();
    for (key, members) in models {
        let pts = points(runs, fits, members);
        let first = &runs[members[0]];
        let mut v = Value::Object(first.about.clone());
        v.as_object_mut().map(|o| o.remove("status"));
        v["runs"] = json!(members.len());
        let limit = first.limit.map(|l| l / first.contact_time);
        v["limit"] = json!(limit);
        if let Some(smallest) = pts.iter().map(|p| p.0).min_by(f64::total_cmp) {
            v["smallest_dt_over_tc"] = json!(smallest);
        }
        if let Some(&(_, t_r)) = pts.iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
            v["t_r_smallest_dt"] = json!(t_r);
            if let Some(l) = limit {
                v["smallest_dt_vs_limit"] = json!(t_r / l - 1.0);
            }
        }
        let holds = limit_holds.get(&key.0).copied().unwrap_or(false);
        let limit = limit.filter(|_| holds);
        if let Some((reference, largest)) = relaxation::admissible_step(&pts, tolerance, limit) {
            v["reference"] = json!(if limit.is_some() {
                "limit"
            } else {
                "smallest_dt"
            });
            v["admissible_dt_over_tc"] = json!(largest);
            let max_dt = pts.iter().map(|p| p.0).fold(0.0, f64::max);
            converged.insert(key.clone(), (reference, largest, max_dt));
        }
        out.push(Fit {
            run: None,
            label: format!("{} {}", key.1, key.0),
            result: v,
        });
    }
    (out, converged)
}

/// One row per run: its t_R with the fit's span, and its error against the limit and against
/// its model's reference.
fn run_fits(
    runs: &[RelaxationRun],
    fits: &[Option<DecayFit>],
    converged: &Converged,
    window: relaxation::FitWindow,
) -> Vec<Fit> {
    runs.iter()
        .zip(fits)
        .map(|(r, fit)| {
            let mut v = Value::Object(r.about.clone());
            v["dt_over_tc"] = json!(r.dt_over_tc);
            let limit = r.limit.map(|l| l / r.contact_time);
            v["limit"] = json!(limit);
            match fit {
                Some(f) => {
                    v["t_r"] = json!(f.relaxation_time);
                    v["t_r_se"] = json!(f.relaxation_time_se);
                    v["points"] = json!(f.points);
                    v["from_tc"] = json!(f.span.0);
                    v["to_tc"] = json!(f.span.1);
                    if let Some(l) = limit {
                        v["error_vs_limit"] = json!(f.relaxation_time / l - 1.0);
                    }
                    if let Some((c, _, _)) = converged.get(&(r.group.clone(), r.tangential.clone()))
                    {
                        v["error_vs_reference"] = json!(f.relaxation_time / c - 1.0);
                    }
                }
                None => {
                    v["error"] = json!(format!(
                        "no decay between {} and {} e-folds in {} envelope peaks",
                        window.from,
                        window.to,
                        r.peaks.len()
                    ));
                }
            }
            Fit {
                run: Some(r.id),
                label: format!("run {}", r.id),
                result: v,
            }
        })
        .collect()
}

/// Per group with both springs converged: the geometric spring's admissible step over the
/// Cundall spring's.
fn ratio_fits(
    runs: &[RelaxationRun],
    models: &BTreeMap<ModelKey, Vec<usize>>,
    converged: &Converged,
) -> Vec<Fit> {
    let mut ratios = Vec::new();
    let groups: Vec<&String> = {
        let mut g: Vec<&String> = models.keys().map(|k| &k.0).collect();
        g.dedup();
        g
    };
    for g in groups {
        let get = |t: &str| converged.get(&(g.clone(), t.to_string()));
        if let (Some(&(_, Some(c), _)), Some(&(_, Some(g_step), g_max))) =
            (get("cundall"), get("geometric"))
        {
            let members = &models[&(g.clone(), "cundall".to_string())];
            let mut v = Value::Object(runs[members[0]].about.clone());
            if let Some(o) = v.as_object_mut() {
                o.remove("status");
                o.remove("tangential");
            }
            v["cundall_admissible"] = json!(c);
            v["geometric_admissible"] = json!(g_step);
            v["ratio"] = json!(g_step / c);
            // The geometric spring converged at the largest step run: the ratio is at least this.
            v["ratio_is_lower_bound"] = json!(g_step >= g_max);
            ratios.push(Fit {
                run: None,
                label: g.clone(),
                result: v,
            });
        }
    }
    ratios
}
