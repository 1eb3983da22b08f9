//! The fits of `polydem analyze relaxation`: t_R of each run from its E_k envelope (Sec. 6.3),
//! the admissible time step T_t of each model against its reference (Eq. 6.3), and the
//! geometric over Cundall ratio of those steps.

use super::{Fit, Section};
use crate::analysis::relaxation;
use crate::report::chapter6::data::RelaxationRun;
use crate::report::chapter6::models::{self, Model};
use polydem_engine::measure::envelope::DecayFit;
use serde_json::{json, Value};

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

/// Per run t_R (in t_c) and its errors; per model the admissible step; per model pair the
/// geometric/Cundall ratio of admissible steps.
pub(super) fn sections(
    runs: &[RelaxationRun],
    window: relaxation::FitWindow,
    tolerance: f64,
) -> Vec<Section> {
    let fits = models::fits(runs, window);
    let models = models::models(runs, &fits, tolerance);
    vec![
        Section {
            title: Some("relaxation time t_R (in t_c) of each run"),
            keys: &RELAXATION_RUN_KEYS,
            fits: run_fits(runs, &fits, &models, window),
        },
        Section {
            title: Some("admissible time step per model: t_R within the tolerance of the reference (the closed-form limit, else t_R at the smallest step) from there down"),
            keys: &RELAXATION_MODEL_KEYS,
            fits: model_fits(runs, &models),
        },
        Section {
            title: Some("admissible step, geometric over Cundall"),
            keys: &RELAXATION_RATIO_KEYS,
            fits: ratio_fits(runs, &models),
        },
    ]
}

/// One row per model: its smallest step's t_R, the reference and the admissible step.
fn model_fits(runs: &[RelaxationRun], models: &[Model]) -> Vec<Fit> {
    models
        .iter()
        .map(|m| {
            let first = &runs[m.members[0]];
            let mut v = Value::Object(first.about.clone());
            v.as_object_mut().map(|o| o.remove("status"));
            v["runs"] = json!(m.members.len());
            v["limit"] = json!(m.limit);
            if let Some(&(smallest, t_r)) = m.points.iter().min_by(|a, b| a.0.total_cmp(&b.0)) {
                v["smallest_dt_over_tc"] = json!(smallest);
                v["t_r_smallest_dt"] = json!(t_r);
                if let Some(l) = m.limit {
                    v["smallest_dt_vs_limit"] = json!(t_r / l - 1.0);
                }
            }
            if let Some((_, largest)) = m.converged {
                v["reference"] = json!(if m.judged_by_limit() {
                    "limit"
                } else {
                    "smallest_dt"
                });
                v["admissible_dt_over_tc"] = json!(largest);
            }
            Fit {
                run: None,
                label: format!("{} {}", m.tangential, m.group),
                result: v,
            }
        })
        .collect()
}

/// One row per run: its t_R with the fit's span, and its error against the limit and against
/// its model's reference.
fn run_fits(
    runs: &[RelaxationRun],
    fits: &[Option<DecayFit>],
    models: &[Model],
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
                    let reference = models
                        .iter()
                        .find(|m| m.group == r.group && m.tangential == r.tangential)
                        .and_then(|m| m.converged);
                    if let Some((c, _)) = reference {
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
fn ratio_fits(runs: &[RelaxationRun], models: &[Model]) -> Vec<Fit> {
    let mut ratios = Vec::new();
    for c in models.iter().filter(|m| m.tangential == "cundall") {
        let Some(g) = models
            .iter()
            .find(|m| m.group == c.group && m.tangential == "geometric")
        else {
            continue;
        };
        if let (Some(c_step), Some(g_step)) = (c.admissible(), g.admissible()) {
            let mut v = Value::Object(runs[c.members[0]].about.clone());
            if let Some(o) = v.as_object_mut() {
                o.remove("status");
                o.remove("tangential");
            }
            v["cundall_admissible"] = json!(c_step);
            v["geometric_admissible"] = json!(g_step);
            v["ratio"] = json!(g_step / c_step);
            // The geometric spring converged at the largest step run: the ratio is at least this.
            v["ratio_is_lower_bound"] = json!(g_step >= g.max_dt);
            ratios.push(Fit {
                run: None,
                label: c.group.clone(),
                result: v,
            });
        }
    }
    ratios
}
