//! `analyze gutenberg-richter`: the distribution of released energies (thesis Sec. 5.4,
//! Fig. 5.7), fitted both ways per run and pooled.

use super::*;

pub(super) fn gutenberg_richter(events: &Events, bins_per_decade: usize) -> Results {
    per_run_and_pooled(events, |runs| {
        let energies: Vec<f64> = runs
            .iter()
            .flat_map(|r| r.iter().map(|e| e.energy))
            .collect();
        let gr = power_law::gutenberg_richter(&energies, bins_per_decade, GOF_SAMPLES, 1);
        let mut v = json!({ "events": gr.n, "decades": gr.decades });
        match &gr.fit {
            Some(f) => {
                v["alpha"] = json!(f.alpha);
                v["alpha_se"] = json!(f.alpha_se);
                v["xmin"] = json!(f.xmin);
                v["n_tail"] = json!(f.n_tail);
                v["ks"] = json!(f.ks);
            }
            None => {
                if let Err(e) = power_law::fit(&energies) {
                    v["error"] = json!(e.to_string());
                }
            }
        }
        if let Some(p) = gr.gof_p {
            v["gof_p"] = json!(p);
        }
        if let Some(l) = &gr.lognormal {
            v["lognormal_ratio"] = json!(l.ratio);
            v["lognormal_p"] = json!(l.p);
        }
        if let Some(line) = &gr.c_all {
            v["c"] = json!(line.c);
            v["c_se"] = json!(line.c_se);
        }
        if let Some(line) = &gr.c_tail {
            v["c_tail"] = json!(line.c);
            v["c_tail_se"] = json!(line.c_se);
        }
        v["bins"] = gr
            .bins
            .iter()
            .map(|b| json!([b.centre, b.count]))
            .collect::<Value>();
        v
    })
}

/// Bootstrap samples of the power law's goodness of fit (Clauset et al. 2009: 200 give its
/// p-value to about ±0.03).
pub(super) const GOF_SAMPLES: usize = 200;

/// The log-binned density of released energies per run (and pooled), markers on log–log axes,
/// with the maximum-likelihood power law p(E) ∝ E^−α above x_min as a dashed line (Fig. 5.7).
pub(super) fn gutenberg_richter_chart(
    events: &Events,
    bins_per_decade: usize,
) -> crate::plot::Chart {
    let mut groups: Vec<(String, Vec<f64>)> = events
        .by_run
        .iter()
        .map(|(run, e)| (format!("run {run}"), e.iter().map(|e| e.energy).collect()))
        .collect();
    if groups.len() > 1 {
        let all = groups.iter().flat_map(|g| g.1.iter().copied()).collect();
        groups.push(("pooled".into(), all));
    }
    let mut series = Vec::new();
    for (group, (label, energies)) in groups.into_iter().enumerate() {
        let bins = power_law::log_binned(&energies, bins_per_decade);
        let n = energies.len() as f64;
        series.push(
            crate::plot::Series::markers(
                format!("{label} ({} events)", energies.len()),
                densities(&bins),
            )
            .coloured(crate::plot::Colour::Palette(group)),
        );
        if let Ok(f) = power_law::fit(&energies) {
            // Normalised on the tail: p(E) = (n_tail / n) (α − 1)/x_min (E/x_min)^−α.
            let emax = energies.iter().copied().fold(f.xmin, f64::max);
            let p = |e: f64| {
                f.n_tail as f64 / n * (f.alpha - 1.0) / f.xmin * (e / f.xmin).powf(-f.alpha)
            };
            series.push(
                crate::plot::Series::dashed(
                    format!("{label}: α = {:.2} ± {:.2}", f.alpha, f.alpha_se),
                    vec![(f.xmin, p(f.xmin)), (emax, p(emax))],
                )
                .coloured(crate::plot::Colour::Palette(group)),
            );
        }
    }
    crate::plot::Chart {
        title: "Gutenberg–Richter distribution of avalanche energies".into(),
        x_label: "released energy E_r (J)".into(),
        y_label: "probability density (1/J)".into(),
        log_x: true,
        log_y: true,
        equal_axes: false,
        legend: crate::plot::Legend::UpperRight,
        series,
    }
}
