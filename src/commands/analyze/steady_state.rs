//! `analyze critical-state`: the steady state of each run and the critical state line across
//! runs (thesis Sec. 3.3.1, Eq. 3.6–3.7, Fig. 3.11).

use super::*;

/// One run's steady state, for the fits across runs.
pub(super) struct SteadyPoint {
    pub(super) run: i64,
    pub(super) p0: Option<f64>,
    pub(super) p: Option<f64>,
    pub(super) q: Option<f64>,
    pub(super) e: Option<f64>,
}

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
    let mut v = run.describe();
    v["tolerance"] = json!(rule.tolerance);
    v["window"] = json!(rule.min_span);
    // The tested series: sin φ always, e when the run samples it.
    let with_e = run.rows.iter().any(|r| r.e.is_some());
    let mut rows: Vec<(f64, f64, Row)> = run
        .rows
        .iter()
        .filter_map(|r| {
            let ok = !with_e || r.e.is_some();
            Some((r.strain?, r.sin_phi()?, *r)).filter(|_| ok)
        })
        .collect();
    v["samples_used"] = json!(rows.len());
    if rows.is_empty() {
        v["steady"] = json!("no samples");
        v["reason"] = json!("no test-phase samples with strain and sin_phi (or p' and q)");
        return (v, None);
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let strain: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let sin_phi: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let e: Vec<f64> = rows.iter().filter_map(|r| r.2.e).collect();
    let mut tested = vec![Tested {
        name: "sin_phi",
        values: &sin_phi,
        absolute: critical_state::ABSOLUTE_DRIFT,
    }];
    if with_e {
        tested.insert(
            0,
            Tested {
                name: "void_ratio",
                values: &e,
                absolute: critical_state::ABSOLUTE_DRIFT,
            },
        );
    }
    let steady = match critical_state::detect_steady(&strain, &tested, rule) {
        Ok(s) => s,
        Err(err) => {
            v["steady"] = json!("error");
            v["error"] = json!(err.to_string());
            return (v, None);
        }
    };
    match steady {
        Steadiness::TooShort { span, samples } => {
            v["steady"] = json!("too short");
            v["span"] = json!(span);
            v["reason"] = json!(format!(
                "the test spans {span:.4} of strain in {samples} samples; a steady state needs \
                 at least --window {} and {} samples",
                rule.min_span, rule.min_samples
            ));
            (v, None)
        }
        Steadiness::Drifting {
            start_strain,
            span,
            drifts,
        } => {
            put_drifting(&mut v, start_strain, span, &drifts);
            (v, None)
        }
        Steadiness::Steady(st) => {
            let point = put_steady(&mut v, run, &rows, &sin_phi, &st);
            (v, Some(point))
        }
    }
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

/// The result of a steady run: the means and spreads of e, p′, q, sin φ, Z and the fabric over
/// its steady tail; returns its point for the fits across runs.
fn put_steady(
    v: &mut Value,
    run: &PackingRun,
    rows: &[(f64, f64, Row)],
    sin_phi: &[f64],
    st: &critical_state::SteadyState,
) -> SteadyPoint {
    let tail: Vec<&Row> = rows[st.start..].iter().map(|r| &r.2).collect();
    let col =
        |f: fn(&Row) -> Option<f64>| -> Vec<f64> { tail.iter().filter_map(|r| f(r)).collect() };
    v["steady"] = json!("yes");
    v["start_strain"] = json!(st.start_strain);
    v["span"] = json!(st.span);
    v["samples"] = json!(st.samples);
    v["worst"] = st.worst.iter().map(drift_json).collect();
    let (e, p, q) = (col(|r| r.e), col(|r| r.p), col(|r| r.q));
    put_stat(v, "e_cs", &e);
    put_stat(v, "p_cs", &p);
    put_stat(v, "q_cs", &q);
    put_stat(v, "sin_phi_cs", &sin_phi[st.start..]);
    put_stat(v, "z_cs", &col(|r| r.z));
    let measure = run.fabric_measure();
    let fabric: Vec<f64> = tail
        .iter()
        .filter_map(|r| measure.value(r.fxx?, r.fyy?, r.fxy))
        .collect();
    if !fabric.is_empty() {
        put_stat(v, "f_cs", &fabric);
        v["f_definition"] = json!(measure.definition());
    }
    // Both components' difference too, whatever the kind.
    let axial: Vec<f64> = tail.iter().filter_map(|r| Some(r.fyy? - r.fxx?)).collect();
    put_stat(v, "f_yy_minus_xx_cs", &axial);
    let mean = |x: &[f64]| critical_state::mean_sd(x).map(|m| m.0);
    SteadyPoint {
        run: run.id,
        p0: run.p0,
        p: mean(&p),
        q: mean(&q),
        e: mean(&e),
    }
}

/// `analyze critical-state`: every run's steady state, then the critical state line (Eq. 3.6)
/// and M (Eq. 3.7) over the steady runs.
pub(super) fn critical_state_fits(runs: &[PackingRun], rule: &SteadyRule) -> Vec<Section> {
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
    put_csl(&mut v, &points);
    put_stress_ratio(&mut v, &points);
    vec![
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
    ]
}

/// The critical state line (Eq. 3.6) through the steady points with a void ratio and a mean
/// stress, about p′_ref: the mean p′_cs of the steady runs of the lowest p₀ (Sec. 3.3.1), or
/// without any p₀ the lowest p′_cs.
fn put_csl(v: &mut Value, points: &[SteadyPoint]) {
    let csl: Vec<&SteadyPoint> = points
        .iter()
        .filter(|s| s.p.is_some_and(|p| p > 0.0) && s.e.is_some_and(|e| e > 0.0))
        .collect();
    let p0: Vec<f64> = csl.iter().map(|s| s.p0.unwrap_or(f64::NAN)).collect();
    let groups = critical_state::group_pressures(&p0);
    let reference: Vec<&SteadyPoint> = if groups.iter().any(Option::is_some) {
        csl.iter()
            .zip(&groups)
            .filter(|(_, g)| **g == Some(0))
            .map(|(s, _)| *s)
            .collect()
    } else {
        csl.iter()
            .min_by(|a, b| a.p.unwrap_or(0.0).total_cmp(&b.p.unwrap_or(0.0)))
            .into_iter()
            .copied()
            .collect()
    };
    let p_ref =
        critical_state::mean_sd(&reference.iter().filter_map(|s| s.p).collect::<Vec<f64>>())
            .map(|m| m.0);
    let p_cs: Vec<f64> = csl.iter().filter_map(|s| s.p).collect();
    let e_cs: Vec<f64> = csl.iter().filter_map(|s| s.e).collect();
    v["points"] = csl
        .iter()
        .map(|s| json!({ "run": s.run, "p0": s.p0, "p_cs": s.p, "q_cs": s.q, "e_cs": s.e }))
        .collect();
    match p_ref {
        Some(p_ref) => {
            v["p_ref"] = json!(p_ref);
            v["p_ref_runs"] = reference.iter().map(|s| s.run).collect();
            match critical_state::fit_csl(&p_cs, &e_cs, p_ref) {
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
        None => {
            v["csl_error"] = json!("no steady run with a void ratio and a mean stress");
        }
    }
}

/// M = q/p′ of the steady points (Eq. 3.7) and the angle φ_cs it gives.
fn put_stress_ratio(v: &mut Value, points: &[SteadyPoint]) {
    let stress: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|s| Some((s.p.filter(|p| *p > 0.0)?, s.q?)))
        .collect();
    let (p, q): (Vec<f64>, Vec<f64>) = stress.into_iter().unzip();
    match critical_state::fit_stress_ratio(&p, &q) {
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
