//! `analyze omori`: the aftershock waiting times under the thesis's mainshock rule (Sec. 5.5,
//! Eq. 5.3, Fig. 5.9), per run and pooled.

use super::*;

/// The distribution n(t) of aftershock waiting times per run (and pooled) on log–log axes, the
/// fitted exponent p of n(t) = c/(1+t)^p (Fig. 5.9) in each legend entry.
pub(super) fn omori_chart(events: &Events, time_scale: f64) -> crate::plot::Chart {
    let mut groups: Vec<(String, Vec<f64>)> = Vec::new();
    for (run, e) in &events.by_run {
        let pairs: Vec<(f64, f64)> = e.iter().map(|e| (e.time, e.energy)).collect();
        groups.push((
            format!("run {run}"),
            omori::waiting_times(&pairs, time_scale).unwrap_or_default(),
        ));
    }
    if groups.len() > 1 {
        let all = groups.iter().flat_map(|g| g.1.iter().copied()).collect();
        groups.push(("pooled".into(), all));
    }
    let mut series = Vec::new();
    for (group, (label, waits)) in groups.into_iter().enumerate() {
        let bins = power_law::log_binned(&waits, 5);
        let colour = crate::plot::Colour::Palette(group);
        series.push(
            crate::plot::Series::markers(
                format!("{label} ({} aftershocks)", waits.len()),
                densities(&bins),
            )
            .coloured(colour),
        );
        if let Ok(f) = omori::fit_waiting_times(&waits, None) {
            series.push(
                crate::plot::Series::dashed(
                    format!("{label}: p = {:.2} ± {:.2}", f.p, f.p_se),
                    fitted_density(&f, &waits, &bins),
                )
                .coloured(colour),
            );
        }
    }
    crate::plot::Chart {
        title: "Omori law: aftershock waiting times".into(),
        x_label: format!("waiting time t / {time_scale} s"),
        y_label: "n(t)".into(),
        log_x: true,
        log_y: true,
        equal_axes: false,
        legend: crate::plot::Legend::UpperRight,
        series,
    }
}

/// The fitted density c/(1+t)^p on the bins' span, on the binned densities' scale: they are
/// densities of the positive waiting times only (a log bin holds no zero), so the curve is
/// c/(1+t)^p times all waiting times over the positive ones.
pub(super) fn fitted_density(
    f: &omori::OmoriFit,
    waits: &[f64],
    bins: &[power_law::Bin],
) -> Vec<(f64, f64)> {
    let positive = waits.iter().filter(|&&t| t > 0.0).count();
    let (Some(first), Some(last)) = (bins.first(), bins.last()) else {
        return Vec::new();
    };
    if positive == 0 {
        return Vec::new();
    }
    let scale = waits.len() as f64 / positive as f64;
    let (lo, hi) = (first.centre.ln(), last.centre.ln());
    (0..=40)
        .map(|k| {
            let t = (lo + (hi - lo) * k as f64 / 40.0).exp();
            (t, scale * f.density(t))
        })
        .collect()
}

pub(super) fn omori_fits(events: &Events, time_scale: f64) -> Results {
    per_run_and_pooled(events, |runs| {
        // Sequences never span two runs: each run's events are split on their own, and the
        // pooled fit uses all runs' waiting times.
        let mut waits = Vec::new();
        let mut sequences = 0;
        for r in runs {
            let pairs: Vec<(f64, f64)> = r.iter().map(|e| (e.time, e.energy)).collect();
            sequences += omori::sequences(&pairs).len();
            if let Ok(w) = omori::waiting_times(&pairs, time_scale) {
                waits.extend(w);
            }
        }
        let mut v =
            json!({ "sequences": sequences, "aftershocks": waits.len(), "time_scale": time_scale });
        // The distribution n(t) of the waiting times (the thesis's Fig. 5.9), on logarithmic
        // bins: [t, density, count] per bin; zero waiting times cannot be binned.
        v["distribution"] = power_law::log_binned(&waits, 5)
            .iter()
            .map(|b| json!([b.centre, b.density, b.count]))
            .collect::<Value>();
        match omori::fit_waiting_times(&waits, None) {
            Ok(f) => {
                v["p"] = json!(f.p);
                v["p_se"] = json!(f.p_se);
                v["c"] = json!(f.c);
            }
            Err(e) => v["error"] = json!(e.to_string()),
        }
        v
    })
}
