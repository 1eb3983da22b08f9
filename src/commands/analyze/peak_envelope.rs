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

/// Start of the window over which [`peak_run`] averages the deviator stress, in axial strain:
/// past the elastic rise of a dense sample.
pub(super) const MEAN_FROM_STRAIN: f64 = 0.02;

/// The friction angle (degrees) of the mean deviator stress over the samples from
/// [`MEAN_FROM_STRAIN`] on, sin φ = ⟨σ₁ − σ₂⟩/⟨σ₁ + σ₂⟩, and the standard deviation of the
/// samples' sin φ about their mean there. The thesis gives its φ_macro at φ_micro = 0 this way
/// (Sec. 3.3.3, "calculated from the average of the deviator stress"): without friction a
/// sample has no peak above its critical state, and the largest sample of a fluctuating sin φ,
/// which the peak is, lies above the mean by about as many standard deviations as the test has
/// independent stretches.
fn mean_friction(rows: &[Row]) -> Option<(f64, f64)> {
    let late: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|r| r.strain.is_some_and(|e| e >= MEAN_FROM_STRAIN))
        .filter_map(|r| {
            let (dev, sum) = match (r.sigma_1, r.sigma_2, r.p, r.q) {
                (Some(s1), Some(s2), _, _) => (s1 - s2, s1 + s2),
                (_, _, Some(p), Some(q)) => (q, 2.0 * p),
                _ => return None,
            };
            Some((dev, sum, r.sin_phi()?))
        })
        .collect();
    if late.len() < 2 {
        return None;
    }
    let n = late.len() as f64;
    let (dev, sum) = late.iter().fold((0.0, 0.0), |(d, s), r| (d + r.0, s + r.1));
    if sum <= 0.0 {
        return None;
    }
    let mean_sin = late.iter().map(|r| r.2).sum::<f64>() / n;
    let var = late.iter().map(|r| (r.2 - mean_sin).powi(2)).sum::<f64>() / (n - 1.0);
    Some(((dev / sum).clamp(-1.0, 1.0).asin().to_degrees(), var.sqrt()))
}

/// What a run's peak state adds to its μ's envelope: μ, p₀ (or σ₂), the circle and φ_mean.
type PeakCircle = (f64, f64, Circle, Option<f64>);

/// One run's peak state: its result and, when there is one, its [`PeakCircle`].
pub(super) fn peak_run(run: &PackingRun) -> (Value, Option<PeakCircle>) {
    let mut v = run.describe();
    if let Some(mu) = run.mu {
        v["phi_micro"] = json!(mohr_coulomb::micro_friction_angle_deg(mu));
    }
    let rows: Vec<(f64, &Row)> = run
        .rows
        .iter()
        .filter_map(|r| Some((r.sin_phi()?, r)))
        .collect();
    let sin_phi: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let Some(i) = mohr_coulomb::peak_index(&sin_phi) else {
        v["error"] = json!("no test-phase samples with sin_phi (or p' and q)");
        return (v, None);
    };
    let (peak, row) = rows[i];
    v["peak_strain"] = json!(row.strain);
    v["sin_phi_peak"] = json!(peak);
    let mean = mean_friction(&run.rows);
    if let Some((phi, sd)) = mean {
        v["phi_mean"] = json!(phi);
        v["sin_phi_sd"] = json!(sd);
    }
    let circle = match (row.sigma_1, row.sigma_2, row.p, row.q) {
        (Some(s1), Some(s2), _, _) => {
            v["stresses"] = json!("sigma_1, sigma_2");
            Circle::from_principal(s1, s2)
        }
        (_, _, Some(p), Some(q)) => {
            v["stresses"] = json!("p' +- q/2");
            Circle::from_invariants(p, q)
        }
        _ => {
            v["error"] = json!("the peak sample has neither sigma_1/sigma_2 nor p' and q");
            return (v, None);
        }
    };
    let (s1, s2) = circle.principal();
    v["sigma_1"] = json!(s1);
    v["sigma_2"] = json!(s2);
    v["s"] = json!(circle.s);
    v["t"] = json!(circle.t);
    if circle.s > 0.0 && circle.t <= circle.s {
        v["phi_mobilised"] = json!(circle.sin_phi().asin().to_degrees());
    }
    let Some(mu) = run.mu else {
        v["error"] = json!("no mu in the run's parameters ($.material.mu): not grouped");
        return (v, None);
    };
    // The confining pressure: p₀, or σ₂ at the peak when the run has none.
    let confining = run.p0.unwrap_or(s2);
    (v, Some((mu, confining, circle, mean.map(|m| m.0))))
}

/// `analyze mohr-coulomb`: every run's peak state, the envelope of each μ (Sec. 3.3.3) and the
/// friction law of Fig. 3.15 across μ.
pub(super) fn mohr_coulomb_fits(runs: &[PackingRun]) -> Vec<Section> {
    let mut per_run = Vec::new();
    let mut peaks: Vec<Peak> = Vec::new();
    for run in runs {
        let (result, peak) = peak_run(run);
        per_run.push(Fit {
            run: Some(run.id),
            label: format!("run {}", run.id),
            result,
        });
        if let Some((mu, p0, c, mean)) = peak {
            peaks.push((run.id, mu, p0, c, mean));
        }
    }
    let (groups, law_points) = envelope_groups(&peaks);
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

/// One peak state: run, μ, confining pressure, Mohr circle, and the run's `phi_mean`.
type Peak = (i64, f64, f64, Circle, Option<f64>);

/// The Mohr–Coulomb envelope of each μ (Sec. 3.3.3), in increasing μ (grouped exactly: μ is a
/// parameter), and the (φ_micro, φ_peak) points of the groups with μ > 0 for the friction law.
fn envelope_groups(peaks: &[Peak]) -> (Vec<Fit>, Vec<(f64, f64)>) {
    let mut mus: Vec<f64> = peaks.iter().map(|p| p.1).collect();
    mus.sort_by(f64::total_cmp);
    mus.dedup();
    let mut groups = Vec::new();
    let mut law_points: Vec<(f64, f64)> = Vec::new();
    for mu in mus {
        let members: Vec<&Peak> = peaks.iter().filter(|p| p.1 == mu).collect();
        let circles: Vec<Circle> = members.iter().map(|p| p.3).collect();
        let p0: Vec<f64> = members.iter().map(|p| p.2).collect();
        let pressures = critical_state::group_pressures(&p0)
            .into_iter()
            .flatten()
            .max()
            .map_or(0, |g| g + 1);
        let phi_micro = mohr_coulomb::micro_friction_angle_deg(mu);
        let mut v = json!({
            "mu": mu,
            "phi_micro": phi_micro,
            "runs": members.iter().map(|p| p.0).collect::<Vec<_>>(),
            "pressures": pressures,
        });
        // The mean-stress angle of the group's runs, with the standard error of their mean.
        let means: Vec<f64> = members.iter().filter_map(|p| p.4).collect();
        if !means.is_empty() {
            let n = means.len() as f64;
            let m = means.iter().sum::<f64>() / n;
            v["phi_mean"] = json!(m);
            if means.len() > 1 {
                let var = means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
                v["phi_mean_se"] = json!((var / n).sqrt());
            }
        }
        let fit = if pressures >= 2 {
            mohr_coulomb::envelope(&circles)
        } else {
            v["note"] = json!(
                "one confining pressure: phi_peak = asin(sin phi_peak) with the cohesion c = 0 \
                 assumed"
            );
            mohr_coulomb::envelope_without_cohesion(&circles)
        };
        match fit {
            Ok(f) => {
                v["phi_peak"] = json!(f.phi_deg);
                v["phi_peak_se"] = json!(f.phi_se_deg);
                v["cohesion"] = json!(f.cohesion);
                v["cohesion_se"] = json!(f.cohesion_se);
                v["cohesion_assumed_zero"] = json!(f.cohesion_assumed_zero);
                v["circles"] = json!(f.circles);
                v["rms"] = json!(f.rms);
                if mu > 0.0 {
                    law_points.push((phi_micro, f.phi_deg));
                }
            }
            Err(e) => v["error"] = json!(e.to_string()),
        }
        groups.push(Fit {
            run: None,
            label: format!("mu {mu}"),
            result: v,
        });
    }
    (groups, law_points)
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
