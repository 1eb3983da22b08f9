//! `analyze critical-state`: the steady state of each run and the critical state line across
//! runs (thesis Sec. 3.3.1, Eq. 3.6–3.7, Fig. 3.11).

use super::*;

pub(super) const CRITICAL_RUN_KEYS: [&str; 21] = [
    "p0",
    "mu",
    "steady",
    "start_strain",
    "samples",
    "e_cs",
    "e_cs_sd",
    "p_cs",
    "p_cs_sd",
    "q_cs",
    "q_cs_sd",
    "sin_phi_cs",
    "sin_phi_cs_sd",
    "z_cs",
    "z_cs_sd",
    "f_cs",
    "f_cs_sd",
    "reason",
    "error",
    "kind",
    "protocol",
];

pub(super) const CRITICAL_POOLED_KEYS: [&str; 16] = [
    "runs",
    "steady_runs",
    "p_ref",
    "e_ref",
    "e_ref_se",
    "n",
    "n_se",
    "csl_points",
    "rms_ln_e",
    "m",
    "m_se",
    "phi_cs",
    "phi_cs_se",
    "m_points",
    "csl_error",
    "m_error",
];

/// One run's steady state (see `analysis::critical_state`): the result and, if steady, its point.
pub(super) fn critical_state_run(
    run: &PackingRun,
    rule: &SteadyRule,
) -> (Value, Option<SteadyPoint>) {
    let mut v = describe(run);
    v["tolerance"] = json!(rule.tolerance);
    v["window"] = json!(rule.min_span);
    let steady = models::steady_state(run, rule);
    v["samples_used"] = json!(steady.tested.rows.len());
    match &steady.outcome {
        Outcome::NoSamples => {
            v["steady"] = json!("no samples");
            v["reason"] = json!("no test-phase samples with strain and sin_phi (or p' and q)");
        }
        Outcome::Error(err) => {
            v["steady"] = json!("error");
            v["error"] = json!(err.to_string());
        }
        Outcome::Judged(Steadiness::TooShort { span, samples }) => {
            v["steady"] = json!("too short");
            v["span"] = json!(span);
            v["reason"] = json!(format!(
                "the test spans {span:.4} of strain in {samples} samples; a steady state needs \
                 at least --window {} and {} samples",
                rule.min_span, rule.min_samples
            ));
        }
        Outcome::Judged(Steadiness::Drifting {
            start_strain,
            span,
            drifts,
        }) => put_drifting(&mut v, *start_strain, *span, drifts),
        Outcome::Judged(Steadiness::Steady(st)) => {
            v["steady"] = json!("yes");
            v["start_strain"] = json!(st.start_strain);
            v["span"] = json!(st.span);
            v["samples"] = json!(st.samples);
            v["worst"] = st.worst.iter().map(drift_json).collect();
            if let Some(stats) = &steady.stats {
                put_steady(&mut v, run, stats);
            }
        }
    }
    (v, steady.point(run))
}

/// The result of a run still drifting in its final window: which series drift, by how much.
fn put_drifting(v: &mut Value, start_strain: f64, span: f64, drifts: &[critical_state::Drift]) {
    v["steady"] = json!("no");
    let failing: Vec<String> = drifts
        .iter()
        .filter(|d| !d.steady())
        .map(|d| {
            format!(
                "{} drifts by {:.3e} (allowed {:.3e})",
                d.name, d.drift, d.allowed
            )
        })
        .collect();
    v["reason"] = json!(format!(
        "still drifting in the final window (strain {start_strain:.4} + {span:.4}): {}",
        failing.join(", ")
    ));
    v["final_window_start"] = json!(start_strain);
    v["final_window_span"] = json!(span);
    v["drifts"] = drifts.iter().map(drift_json).collect();
}

/// The means and spreads of e, p′, q, sin φ, Z and the fabric over a steady tail.
fn put_steady(v: &mut Value, run: &PackingRun, stats: &models::SteadyStats) {
    put_stat(v, "e_cs", stats.e);
    put_stat(v, "p_cs", stats.p);
    put_stat(v, "q_cs", stats.q);
    put_stat(v, "sin_phi_cs", stats.sin_phi);
    put_stat(v, "z_cs", stats.z);
    if stats.fabric.is_some() {
        put_stat(v, "f_cs", stats.fabric);
        v["f_definition"] = json!(run.fabric_measure().definition());
    }
    put_stat(v, "f_yy_minus_xx_cs", stats.axial_fabric);
}

/// `analyze critical-state`: every run's steady state, then the critical state line (Eq. 3.6)
/// and M (Eq. 3.7) over the steady runs, with both fits for the chart.
pub(super) fn critical_state_fits(
    runs: &[PackingRun],
    rule: &SteadyRule,
) -> (Vec<Section>, models::Csl, Result<StressRatio, PackingError>) {
    let mut per_run = Vec::new();
    let mut points = Vec::new();
    for run in runs {
        let (result, point) = critical_state_run(run, rule);
        per_run.push(Fit {
            run: Some(run.id),
            label: format!("run {}", run.id),
            result,
        });
        points.extend(point);
    }
    let mut v = json!({
        "runs": runs.len(),
        "steady_runs": points.len(),
        "tolerance": rule.tolerance,
        "window": rule.min_span,
    });
    let csl = models::csl(&points);
    put_csl(&mut v, &csl);
    let ratio = models::stress_ratio(&points);
    put_stress_ratio(&mut v, &ratio);
    let sections = vec![
        Section {
            title: Some("steady state of each run"),
            keys: &CRITICAL_RUN_KEYS,
            fits: per_run,
        },
        Section {
            title: Some("critical state line (Eq. 3.6) and M = q/p' = 2 sin phi_cs (Eq. 3.7)"),
            keys: &CRITICAL_POOLED_KEYS,
            fits: vec![Fit {
                run: None,
                label: "pooled".into(),
                result: v,
            }],
        },
    ];
    (sections, csl, ratio)
}

/// The critical state line (Eq. 3.6) as the pooled result shows it.
fn put_csl(v: &mut Value, csl: &models::Csl) {
    v["points"] = csl
        .points
        .iter()
        .map(|s| json!({ "run": s.run, "p0": s.p0, "p_cs": s.p, "q_cs": s.q, "e_cs": s.e }))
        .collect();
    match (&csl.p_ref, &csl.fit) {
        (Some((p_ref, runs)), Some(fit)) => {
            v["p_ref"] = json!(p_ref);
            v["p_ref_runs"] = json!(runs);
            match fit {
                Ok(f) => {
                    v["e_ref"] = json!(f.e_ref);
                    v["e_ref_se"] = json!(f.e_ref_se);
                    v["n"] = json!(f.n);
                    v["n_se"] = json!(f.n_se);
                    v["csl_points"] = json!(f.points);
                    v["rms_ln_e"] = json!(f.rms_ln_e);
                    v["rms_e"] = json!(f.rms_e);
                }
                Err(e) => v["csl_error"] = json!(e.to_string()),
            }
        }
        _ => v["csl_error"] = json!("no steady run with a void ratio and a mean stress"),
    }
}

/// M = q/p′ of the steady points (Eq. 3.7) and the angle φ_cs it gives.
fn put_stress_ratio(v: &mut Value, ratio: &Result<StressRatio, PackingError>) {
    match ratio {
        Ok(f) => {
            v["m"] = json!(f.m);
            v["m_se"] = json!(f.m_se);
            v["phi_cs"] = json!(f.phi_cs_deg);
            v["phi_cs_se"] = json!(f.phi_cs_se_deg);
            v["m_points"] = json!(f.points);
            v["rms_q"] = json!(f.rms_q);
        }
        Err(e) => v["m_error"] = json!(e.to_string()),
    }
}
