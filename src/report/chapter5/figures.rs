//! The figures of the Chapter 5 report, analogues of the thesis's Figs. 5.5 and 5.7–5.14 with
//! its axes and units, drawn by [`crate::plot`].

use super::stats::LevelRule;
use super::RunReport;
use crate::plot::{Chart, Colour, Legend, Series};
use std::path::Path;

fn chart(title: &str, x: &str, y: &str, log_x: bool, log_y: bool, series: Vec<Series>) -> Chart {
    Chart {
        title: title.into(),
        x_label: x.into(),
        y_label: y.into(),
        log_x,
        log_y,
        equal_axes: false,
        legend: Legend::UpperRight,
        series,
    }
}

/// The largest value in each of `bins` equal strain bins: a signal of 10⁵–10⁶ readings drawn
/// with its peaks.
fn envelope(points: &[(f64, f64)], bins: usize) -> Vec<(f64, f64)> {
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return Vec::new();
    };
    let span = (last.0 - first.0).max(1e-300);
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut current: Option<(usize, (f64, f64))> = None;
    for &(x, y) in points {
        let b = (((x - first.0) / span) * bins as f64) as usize;
        match &mut current {
            Some((cb, best)) if *cb == b => {
                if y > best.1 {
                    *best = (x, y);
                }
            }
            _ => {
                if let Some((_, best)) = current.take() {
                    out.push(best);
                }
                current = Some((b, (x, y)));
            }
        }
    }
    out.extend(current.map(|c| c.1));
    out
}

/// P(A_E | x) and P(x | A_E) of one run as markers in palette colour `k`; the latter as a
/// density per unit x when `density`, else per bin.
fn conditional_series(
    label: &str,
    cp: &crate::analysis::failure::ConditionalProbability,
    k: usize,
    density: bool,
) -> (Series, Series) {
    let given = cp
        .bins
        .iter()
        .filter_map(|b| b.p_event_given.map(|p| (b.centre, p)))
        .collect();
    let of = cp
        .bins
        .iter()
        .map(|b| {
            let per = if density { b.hi - b.lo } else { 1.0 };
            (b.centre, b.p_given / per)
        })
        .collect();
    (
        Series::markers(label, given).coloured(Colour::Palette(k)),
        Series::markers(label, of).coloured(Colour::Palette(k)),
    )
}

/// Draws and keeps one figure: its file stem, caption, panels and size in pixels.
type Save<'a> = dyn FnMut(&str, String, Vec<Chart>, (u32, u32)) -> anyhow::Result<()> + 'a;

/// Write every figure into `out`; returns (file name, caption) in page order.
pub fn write_all(
    reports: &[RunReport],
    main: LevelRule,
    out: &Path,
) -> anyhow::Result<Vec<(String, String)>> {
    let mut done = Vec::new();
    let mut save = |name: &str, caption: String, charts: Vec<Chart>, size: (u32, u32)| {
        if charts
            .iter()
            .all(|c| c.series.iter().all(|s| s.points.is_empty()))
        {
            return Ok::<(), anyhow::Error>(());
        }
        let file = format!("{name}.png");
        crate::plot::write_chart(&charts, size, &out.join(&file))?;
        done.push((file, caption));
        Ok(())
    };
    let Some(first) = reports.first() else {
        return Ok(done);
    };
    fig_5_5_kinetic_energy(first, &mut save)?;
    figs_5_7_5_8_gutenberg_richter(reports, main, &mut save)?;
    fig_5_9_omori(reports, main, &mut save)?;
    figs_5_10_5_11_weakening(first, &mut save)?;
    figs_5_12_5_13_conditional(reports, &mut save)?;
    fig_5_14_failure(first, main, &mut save)?;
    Ok(done)
}

/// Fig. 5.5: E_k against γ with the three levels.
fn fig_5_5_kinetic_energy(first: &RunReport, save: &mut Save) -> anyhow::Result<()> {
    let r = first;
    let pts: Vec<(f64, f64)> = r
        .run
        .signal
        .iter()
        .map(|p| (p.reading.strain, p.reading.kinetic_energy))
        .collect();
    let (g0, g1) = (
        pts.first().map_or(0.0, |p| p.0),
        pts.last().map_or(0.0, |p| p.0),
    );
    let mut series = vec![Series::line(
        "E_k (largest per strain bin)",
        envelope(&pts, 3000),
    )];
    for rule in LevelRule::ALL {
        if let Some(level) = r.levels.of(rule) {
            series.push(Series::dashed(
                format!("E_k⁰ {} = {level:.2e} J", rule.name()),
                vec![(g0, level), (g1, level)],
            ));
        }
    }
    save(
        "fig5-5-kinetic-energy",
        format!(
            "Fig. 5.5 analogue: kinetic energy against shear strain, {} (run {}), with the three levels E_k⁰",
            r.run.label(),
            r.run.id
        ),
        vec![chart("E_k and E_k⁰", "shear strain γ", "E_k (J)", false, true, series)],
        (1100, 500),
    )?;
    Ok(())
}

/// Figs. 5.7–5.8: D(E_r), counts per log bin, with the maximum-likelihood line.
fn figs_5_7_5_8_gutenberg_richter(
    reports: &[RunReport],
    main: LevelRule,
    save: &mut Save,
) -> anyhow::Result<()> {
    type Pick = fn(&RunReport) -> bool;
    let groups: [(&str, &str, Pick); 3] = [
        (
            "fig5-7-gutenberg-richter",
            "Fig. 5.7 analogue: number of avalanches per logarithmic bin (5 per decade) against E_r, μ = 0.5; dashed: the maximum-likelihood power law above x_min, as counts per bin",
            |r| r.run.mu == 0.5,
        ),
        (
            "fig5-8a-friction",
            "Fig. 5.8a analogue: D(E_r) at λ = 1 for each μ",
            |r| r.run.lambda == 1.0 && r.run.seed == 1,
        ),
        (
            "fig5-8b-frictionless",
            "Fig. 5.8b analogue: D(E_r) at μ = 0 for each shape",
            |r| r.run.mu == 0.0,
        ),
    ];
    for (name, caption, pick) in &groups {
        let chosen: Vec<&RunReport> = reports.iter().filter(|r| pick(r)).collect();
        // Figs. 5.8a and b compare frictions and shapes: drawn only when those differ.
        let mut varied: Vec<String> = chosen
            .iter()
            .map(|r| match *name {
                "fig5-8a-friction" => r.run.mu.to_string(),
                "fig5-8b-frictionless" => r.run.shape(),
                _ => r.run.id.to_string(),
            })
            .collect();
        varied.sort();
        varied.dedup();
        if chosen.is_empty() || (varied.len() < 2 && *name != "fig5-7-gutenberg-richter") {
            continue;
        }
        let mut series = Vec::new();
        for (k, r) in chosen.iter().enumerate() {
            let Some(m) = r.main(main) else { continue };
            let pts: Vec<(f64, f64)> =
                m.gr.bins
                    .iter()
                    .filter(|b| b.count > 0)
                    .map(|b| (b.centre, b.count as f64))
                    .collect();
            series.push(Series::markers(r.run.label(), pts).coloured(Colour::Palette(k)));
            if let Some(f) = &m.gr.fit {
                // Expected count in a bin [E, E·10^(1/b)) of the fitted tail.
                let hi = m.gr.bins.last().map_or(f.xmin, |b| b.hi);
                let step = 10f64.powf(1.0 / super::stats::BINS_PER_DECADE as f64);
                let mut line = Vec::new();
                let mut e = f.xmin;
                while e < hi {
                    let a = f.alpha - 1.0;
                    let count =
                        f.n_tail as f64 * ((e / f.xmin).powf(-a) - (e * step / f.xmin).powf(-a));
                    line.push(((e * e * step).sqrt(), count));
                    e *= step;
                }
                series.push(
                    Series::dashed(format!("α = {:.2} ± {:.2}", f.alpha, f.alpha_se), line)
                        .coloured(Colour::Palette(k)),
                );
            }
        }
        save(
            name,
            caption.to_string(),
            vec![chart(
                "D(E_r)",
                "released energy E_r (J)",
                "avalanches per bin",
                true,
                true,
                series,
            )],
            (900, 600),
        )?;
    }
    Ok(())
}

/// Fig. 5.9: n(t) of the aftershocks' waiting times.
fn fig_5_9_omori(reports: &[RunReport], main: LevelRule, save: &mut Save) -> anyhow::Result<()> {
    let mut series = Vec::new();
    for (k, r) in reports.iter().enumerate() {
        let Some(m) = r.main(main) else { continue };
        let pts: Vec<(f64, f64)> = m
            .omori
            .bins
            .iter()
            .filter(|b| b.count > 0)
            .map(|b| (b.centre, b.density))
            .collect();
        if pts.is_empty() {
            continue;
        }
        series.push(Series::markers(r.run.label(), pts.clone()).coloured(Colour::Palette(k)));
        if let Some(f) = &m.omori.ml {
            let line = pts.iter().map(|&(t, _)| (t, f.density(t))).collect();
            series.push(
                Series::dashed(format!("p = {:.2} ± {:.2}", f.p, f.p_se), line)
                    .coloured(Colour::Palette(k)),
            );
        }
        if let Some(f) = &m.omori.tail {
            // The tail's share of the waiting times times its normalised density.
            let share = f.n_tail as f64 / m.omori.aftershocks.max(1) as f64;
            let line = pts
                .iter()
                .filter(|(t, _)| *t >= f.xmin)
                .map(|&(t, _)| {
                    (
                        t,
                        share * (f.alpha - 1.0) / f.xmin * (t / f.xmin).powf(-f.alpha),
                    )
                })
                .collect();
            series.push(
                Series::line(
                    format!(
                        "tail t ≥ {:.0} s: p = {:.2} ± {:.2}",
                        f.xmin, f.alpha, f.alpha_se
                    ),
                    line,
                )
                .coloured(Colour::Palette(k)),
            );
        }
    }
    save(
        "fig5-9-omori",
        "Fig. 5.9 analogue: distribution n(t) of the aftershocks' waiting times since their mainshock (Sec. 5.5 rule), t in s; dashed: maximum-likelihood c/(1+t)^p over all t; solid: the power law of the decay past the peak".into(),
        vec![chart("n(t)", "waiting time t (s)", "n(t) (1/s)", true, true, series)],
        (900, 600),
    )?;
    Ok(())
}

/// Figs. 5.10–5.11: n_s, E_stored, E_k and F_s against γ over a window of the first run.
fn figs_5_10_5_11_weakening(first: &RunReport, save: &mut Save) -> anyhow::Result<()> {
    let r = first;
    let start = r.run.discard_strain + r.run.calibrate_strain;
    let window: Vec<_> = r
        .run
        .signal
        .iter()
        .filter(|p| p.reading.strain >= start && p.reading.strain <= start + 0.05)
        .collect();
    let pick = |f: &dyn Fn(&crate::analysis::catalogue::SignalPoint) -> f64| -> Vec<(f64, f64)> {
        window.iter().map(|p| (p.reading.strain, f(p))).collect()
    };
    save(
        "fig5-10-weakening",
        format!(
            "Fig. 5.10 analogue: sliding contacts n_s, stored energy E_stored and E_k against γ, {} (run {}), γ = {:.2}…{:.2}",
            r.run.label(),
            r.run.id,
            start,
            start + 0.05
        ),
        vec![
            chart("n_s", "shear strain γ", "n_s", false, false, vec![Series::line("n_s", pick(&|p| p.contacts.sliding))]),
            chart("E_stored", "shear strain γ", "E_stored (J)", false, false, vec![Series::line("E_stored", pick(&|p| p.contacts.stored_energy))]),
            chart("E_k", "shear strain γ", "E_k (J)", false, true, vec![Series::line("E_k", pick(&|p| p.reading.kinetic_energy))]),
        ],
        (1500, 450),
    )?;
    let length = r.run.length;
    save(
        "fig5-11-shear-force",
        format!(
            "Fig. 5.11 analogue: shear force F_s against γ, {} (run {})",
            r.run.label(),
            r.run.id
        ),
        vec![chart(
            "F_s",
            "shear strain γ",
            "F_s (N)",
            false,
            false,
            vec![Series::line(
                "F_s",
                pick(&|p| p.reading.shear_stress * length),
            )],
        )],
        (900, 500),
    )?;
    Ok(())
}

/// Figs. 5.12–5.13: conditional probabilities.
fn figs_5_12_5_13_conditional(reports: &[RunReport], save: &mut Save) -> anyhow::Result<()> {
    let (mut given_k, mut of_k, mut given_r, mut of_r) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, r) in reports.iter().enumerate() {
        let Some(w) = &r.weakening else { continue };
        let label = r.run.label();
        if let Some(cp) = &w.by_stiffness {
            let (given, of) = conditional_series(&label, cp, k, false);
            given_k.push(given);
            of_k.push(of);
            if let Some(q) = &w.q {
                let xs: Vec<f64> = cp.bins.iter().map(|b| b.centre).collect();
                given_k.push(
                    Series::dashed(
                        format!("q = {:.3}", q.q),
                        xs.iter().map(|&x| (x, q.a + q.q * x.log10())).collect(),
                    )
                    .coloured(Colour::Palette(k)),
                );
            }
        }
        if let Some(cp) = &w.by_ratio {
            let (given, of) = conditional_series(&label, cp, k, true);
            given_r.push(given);
            of_r.push(of);
            if let Some((m, s)) = w.ratio_at_failure {
                let line = (0..=60)
                    .map(|i| {
                        let x = m - 4.0 * s + 8.0 * s * i as f64 / 60.0;
                        (
                            x,
                            (-0.5 * ((x - m) / s).powi(2)).exp()
                                / (s * std::f64::consts::TAU.sqrt()),
                        )
                    })
                    .collect();
                of_r.push(
                    Series::dashed(format!("normal {m:.3} ± {s:.3}"), line)
                        .coloured(Colour::Palette(k)),
                );
            }
        }
    }
    save(
        "fig5-12-stiffness",
        "Fig. 5.12 analogue: (a) P(A_E | Δτ/Δγ), events per increment dγ = 0.0016 given its stiffness, with the fitted a + q log10; (b) P(Δτ/Δγ | A_E) per log bin".into(),
        vec![
            chart("P(A_E | Δτ/Δγ)", "stiffness Δτ/Δγ (N/m)", "P(A_E | Δτ/Δγ)", true, false, given_k),
            chart("P(Δτ/Δγ | A_E)", "stiffness Δτ/Δγ (N/m)", "P(Δτ/Δγ | A_E)", true, false, of_k),
        ],
        (1400, 550),
    )?;
    save(
        "fig5-13-force-ratio",
        "Fig. 5.13 analogue: (a) P(A_E | F_s/F_n); (b) the density P(F_s/F_n | A_E) with its normal fit".into(),
        vec![
            chart("P(A_E | F_s/F_n)", "F_s/F_n", "P(A_E | F_s/F_n)", false, false, given_r),
            chart("P(F_s/F_n | A_E)", "F_s/F_n", "density", false, false, of_r),
        ],
        (1400, 550),
    )?;
    Ok(())
}

/// Fig. 5.14: n_s and E_r against the stiffness at failure, first run.
fn fig_5_14_failure(first: &RunReport, main: LevelRule, save: &mut Save) -> anyhow::Result<()> {
    if let Some(m) = first.main(main) {
        let ns: Vec<(f64, f64)> = m
            .events
            .iter()
            .filter_map(|e| e.stiffness_before.map(|k| (k, e.sliding_before)))
            .collect();
        let er: Vec<(f64, f64)> = m
            .events
            .iter()
            .filter_map(|e| e.stiffness_before.map(|k| (k, e.released_energy)))
            .collect();
        save(
            "fig5-14-failure",
            format!("Fig. 5.14 analogue: (a) n_s and (b) E_r against the stiffness at failure, {} (run {})", first.run.label(), first.run.id),
            vec![
                chart("n_s at failure", "stiffness at failure Δτ/Δγ (N/m)", "n_s", false, false, vec![Series::markers("events", ns)]),
                chart("E_r", "stiffness at failure Δτ/Δγ (N/m)", "E_r (J)", false, true, vec![Series::markers("events", er)]),
            ],
            (1400, 550),
        )?;
    }
    Ok(())
}
