//! `analyze mohr-coulomb`: the peak Mohr circles of each run and their envelope (thesis
//! Sec. 3.3.3).

use super::*;

pub(super) const PEAK_KEYS: [&str; 13] = [
    "p0",
    "mu",
    "peak_strain",
    "sin_phi_peak",
    "phi_mean",
    "sin_phi_sd",
    "sigma_1",
    "sigma_2",
    "phi_mobilised",
    "stresses",
    "error",
    "kind",
    "protocol",
];

pub(super) const GROUP_KEYS: [&str; 13] = [
    "mu",
    "phi_micro",
    "circles",
    "pressures",
    "phi_peak",
    "phi_peak_se",
    "phi_mean",
    "phi_mean_se",
    "cohesion",
    "cohesion_se",
    "cohesion_assumed_zero",
    "rms",
    "error",
];

pub(super) const LAW_KEYS: [&str; 13] = [
    "groups",
    "a",
    "a_se",
    "b",
    "b_se",
    "d",
    "d_se",
    "rms",
    "b_at_bound",
    "thesis_a",
    "thesis_b",
    "thesis_d",
    "thesis_rms",
];

/// One run's peak state: its result and, when there is one, its envelope's circle.
pub(super) fn peak_run(run: &PackingRun) -> (Value, Option<models::Peak>) {
    let mut v = describe(run);
    if let Some(mu) = run.mu {
        v["phi_micro"] = json!(mohr_coulomb::micro_friction_angle_deg(mu));
    }
    let Some(peak) = models::peak(run) else {
        v["error"] = json!("no test-phase samples with sin_phi (or p' and q)");
        return (v, None);
    };
    v["peak_strain"] = json!(peak.strain);
    v["sin_phi_peak"] = json!(peak.sin_phi);
    if let Some((phi, sd)) = peak.mean {
        v["phi_mean"] = json!(phi);
        v["sin_phi_sd"] = json!(sd);
    }
    let Some(circle) = peak.circle else {
        v["error"] = json!("the peak sample has neither sigma_1/sigma_2 nor p' and q");
        return (v, None);
    };
    v["stresses"] = json!(if peak.from_principal {
        "sigma_1, sigma_2"
    } else {
        "p' +- q/2"
    });
    let (s1, s2) = circle.principal();
    v["sigma_1"] = json!(s1);
    v["sigma_2"] = json!(s2);
    v["s"] = json!(circle.s);
    v["t"] = json!(circle.t);
    if circle.s > 0.0 && circle.t <= circle.s {
        v["phi_mobilised"] = json!(circle.sin_phi().asin().to_degrees());
    }
    if run.mu.is_none() {
        v["error"] = json!("no mu in the run's parameters ($.material.mu): not grouped");
    }
    (v, models::Peak::of(run, &peak))
}

/// `analyze mohr-coulomb`: every run's peak state, the envelope of each μ (Sec. 3.3.3) and the
/// friction law of Fig. 3.15 across μ.
pub(super) fn mohr_coulomb_fits(runs: &[PackingRun]) -> Vec<Section> {
    let mut per_run = Vec::new();
    let mut peaks = Vec::new();
    for run in runs {
        let (result, peak) = peak_run(run);
        per_run.push(Fit {
            run: Some(run.id),
            label: format!("run {}", run.id),
            result,
        });
        peaks.extend(peak);
    }
    let groups = models::envelope_groups(&peaks);
    let law_points = models::law_points(&groups);
    let groups = groups.iter().map(group_fit).collect();
    let v = friction_law(&law_points);
    vec![
        Section {
            title: Some("peak state of each run"),
            keys: &PEAK_KEYS,
            fits: per_run,
        },
        Section {
            title: Some("Mohr-Coulomb envelope per friction mu: t = s sin phi + c cos phi"),
            keys: &GROUP_KEYS,
            fits: groups,
        },
        Section {
            title: Some("phi_peak = a phi_micro^b + d over the groups with mu > 0 (Fig. 3.15)"),
            keys: &LAW_KEYS,
            fits: vec![Fit {
                run: None,
                label: "friction law".into(),
                result: v,
            }],
        },
    ]
}

/// The Mohr–Coulomb envelope of one μ (Sec. 3.3.3) as a result row.
fn group_fit(g: &models::EnvelopeGroup) -> Fit {
    let mut v = json!({
        "mu": g.mu,
        "phi_micro": g.phi_micro,
        "runs": g.runs,
        "pressures": g.pressures,
    });
    if let Some((m, se)) = g.phi_mean {
        v["phi_mean"] = json!(m);
        if let Some(se) = se {
            v["phi_mean_se"] = json!(se);
        }
    }
    if g.pressures < 2 {
        v["note"] = json!(
            "one confining pressure: phi_peak = asin(sin phi_peak) with the cohesion c = 0 \
             assumed"
        );
    }
    match &g.fit {
        Ok(f) => {
            v["phi_peak"] = json!(f.phi_deg);
            v["phi_peak_se"] = json!(f.phi_se_deg);
            v["cohesion"] = json!(f.cohesion);
            v["cohesion_se"] = json!(f.cohesion_se);
            v["cohesion_assumed_zero"] = json!(f.cohesion_assumed_zero);
            v["circles"] = json!(f.circles);
            v["rms"] = json!(f.rms);
        }
        Err(e) => v["error"] = json!(e.to_string()),
    }
    Fit {
        run: None,
        label: format!("mu {}", g.mu),
        result: v,
    }
}

/// The friction law φ_peak = a φ_micro^b + d fitted to the groups (Fig. 3.15), beside the
/// thesis's.
fn friction_law(law_points: &[(f64, f64)]) -> Value {
    let (phi_micro, phi_peak): (Vec<f64>, Vec<f64>) = law_points.iter().copied().unzip();
    let thesis = &mohr_coulomb::THESIS_LAW;
    let mut v = json!({
        "groups": law_points.len(),
        "thesis": "phi_peak = 5.5 phi_micro^0.53 + 6 (Fig. 3.15)",
        "thesis_a": thesis.a,
        "thesis_b": thesis.b,
        "thesis_d": thesis.d,
        "points": law_points
            .iter()
            .map(|(m, p)| json!([m, p, thesis.phi_peak(*m)]))
            .collect::<Vec<_>>(),
    });
    if !law_points.is_empty() {
        let ss: f64 = law_points
            .iter()
            .map(|(m, p)| (p - thesis.phi_peak(*m)).powi(2))
            .sum();
        v["thesis_rms"] = json!((ss / law_points.len() as f64).sqrt());
    }
    match mohr_coulomb::fit_friction_law(&phi_micro, &phi_peak) {
        Ok(f) => {
            v["a"] = json!(f.a);
            v["b"] = json!(f.b);
            v["d"] = json!(f.d);
            if let Some((a, b, d)) = f.se {
                v["a_se"] = json!(a);
                v["b_se"] = json!(b);
                v["d_se"] = json!(d);
            }
            v["rms"] = json!(f.rms);
            v["b_at_bound"] = json!(f.b_at_bound);
        }
        Err(e) => v["error"] = json!(format!("phi_peak(phi_micro) not fitted: {e}")),
    }
    v
}
