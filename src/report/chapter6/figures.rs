//! The figures of `polydem report chapter6`, drawn with the project's own charts.

use super::data::RelaxationRun;
use crate::analysis::relaxation;
use std::collections::BTreeMap;

/// t_R/t_c against Δt/t_c, one line per model and spring (the thesis's Fig. 6.3), with the
/// Δt → 0 limits as dashed lines where known.
pub fn relaxation_chart(
    runs: &[RelaxationRun],
    window: relaxation::FitWindow,
) -> crate::plot::Chart {
    let mut models: BTreeMap<(String, String), Vec<(f64, f64)>> = BTreeMap::new();
    let mut limits: BTreeMap<String, (f64, f64, f64)> = BTreeMap::new();
    for r in runs {
        if let Some(fit) = relaxation::relaxation_time(&r.peaks, r.contact_time, window) {
            models
                .entry((r.group.clone(), r.tangential.clone()))
                .or_default()
                .push((r.dt_over_tc, fit.relaxation_time));
        }
        if let Some(l) = r.limit {
            let e = limits.entry(r.group.clone()).or_insert((
                l / r.contact_time,
                r.dt_over_tc,
                r.dt_over_tc,
            ));
            e.1 = e.1.min(r.dt_over_tc);
            e.2 = e.2.max(r.dt_over_tc);
        }
    }
    let mut series: Vec<crate::plot::Series> = models
        .into_iter()
        .map(|((group, tangential), mut points)| {
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            crate::plot::Series::line(format!("{tangential}: {group}"), points)
        })
        .collect();
    // Models that share a limit (e.g. differing only in k_n, which scales out) share its line.
    let mut lines: Vec<(f64, f64, f64, usize)> = Vec::new();
    for (limit, lo, hi) in limits.into_values() {
        match lines.iter_mut().find(|l| (l.0 / limit - 1.0).abs() < 1e-9) {
            Some(l) => {
                l.1 = l.1.min(lo);
                l.2 = l.2.max(hi);
                l.3 += 1;
            }
            None => lines.push((limit, lo, hi, 1)),
        }
    }
    for (limit, lo, hi, models) in lines {
        series.push(crate::plot::Series::dashed(
            format!("limit Δt → 0: t_R = {limit:.2} t_c ({models} models)"),
            vec![(lo, limit), (hi, limit)],
        ));
    }
    crate::plot::Chart {
        title: "relaxation time against time step".into(),
        x_label: "Δt / t_c".into(),
        y_label: "t_R / t_c".into(),
        log_x: true,
        log_y: false,
        equal_axes: false,
        legend: crate::plot::Legend::LowerLeft,
        series,
    }
}

/// Write the page's figures into `out`: (file name, caption) in page order; a figure without
/// points is left out.
pub fn write_all(
    report: &super::Report,
    out: &std::path::Path,
) -> anyhow::Result<Vec<(String, String)>> {
    let mut done = Vec::new();
    let figures = [
        (
            "fig6-5-relaxation-time",
            "t_R/t_c against Δt/t_c for every model (Figs. 6.5, 6.6a, 6.8, 6.9), the closed-form limits dashed",
            relaxation_chart(&report.runs, report.window),
        ),
        (
            "fig6-error",
            "|t_R/t_R(Δt → 0) − 1| against Δt/t_c per class and spring, with the error k_t Δt/(2 m_r ν_t) that Cundall's increment predicts dashed",
            error_chart(report),
        ),
        (
            "fig6-speed-error",
            "which Δt to pick: t_c simulated per engine second (the runs' own step time) against the t_R error; up and to the left is better",
            speed_chart(report),
        ),
    ];
    for (name, caption, chart) in figures {
        if chart.series.iter().all(|s| s.points.is_empty()) {
            continue;
        }
        let file = format!("{name}.png");
        crate::plot::write_chart(&[chart], (900, 600), &out.join(&file))?;
        done.push((file, caption.to_string()));
    }
    if let Some(charts) = friction_charts(report) {
        let file = "fig6-7-friction.png".to_string();
        crate::plot::write_chart(&charts, (1800, 600), &out.join(&file))?;
        done.push((
            file,
            "the friction coefficient (Figs. 6.6b, 6.7): t_R/t_c at the smallest step and the \
             admissible step T_t against μ, per class, spring and k_n (models with three μ or \
             more; a model whose contact slid has its own t_R)"
                .to_string(),
        ));
    }
    Ok(done)
}

/// Figs. 6.6b and 6.7: each series one class, spring and k_n over μ, with the t_R its steps
/// converge to and its admissible step; `None` where no such series has three μ.
fn friction_charts(report: &super::Report) -> Option<[crate::plot::Chart; 2]> {
    // (class, spring, k_n) → (μ, converged t_R, T_t) of each model.
    type Key = (String, String, u64);
    type Point = (f64, Option<f64>, Option<f64>);
    let mut by: BTreeMap<Key, Vec<Point>> = BTreeMap::new();
    for m in &report.models {
        let run = &report.runs[*m.members.first()?];
        let number = |k: &str| run.about.get(k).and_then(|v| v.as_f64());
        let (Some(mu), Some(kn)) = (number("mu"), number("kn")) else {
            continue;
        };
        by.entry((
            super::Class::of(run).label(),
            m.tangential.clone(),
            kn.to_bits(),
        ))
        .or_default()
        .push((mu, m.converged.map(|c| c.0), m.admissible()));
    }
    let mut relaxation = Vec::new();
    let mut steps = Vec::new();
    for ((class, spring, kn), mut points) in by {
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        points.dedup_by(|a, b| a.0 == b.0);
        if points.len() < 3 {
            continue;
        }
        let label = format!("{spring}: {class}, k_n = {:.0e} N/m", f64::from_bits(kn));
        relaxation.push(crate::plot::Series::line(
            label.clone(),
            points.iter().filter_map(|p| Some((p.0, p.1?))).collect(),
        ));
        steps.push(crate::plot::Series::line(
            label,
            points.iter().filter_map(|p| Some((p.0, p.2?))).collect(),
        ));
    }
    if relaxation.is_empty() {
        return None;
    }
    // The legends go where the curves are not: a contact that holds has the large t_R and
    // the large steps, one that slides (small μ) the small ones.
    let chart = |title: &str, y: &str, log_y: bool, legend, series| crate::plot::Chart {
        title: title.into(),
        x_label: "μ".into(),
        y_label: y.into(),
        log_x: true,
        log_y,
        equal_axes: false,
        legend,
        series,
    };
    Some([
        chart(
            "relaxation time against friction",
            "t_R / t_c",
            false,
            crate::plot::Legend::UpperLeft,
            relaxation,
        ),
        chart(
            "admissible step against friction",
            "T_t = admissible Δt / t_c",
            true,
            crate::plot::Legend::LowerLeft,
            steps,
        ),
    ])
}

/// One class and spring's runs: its label, the spring, and (Δt/t_c, |error|, engine seconds per
/// step) of each run.
type ClassErrors = (String, String, Vec<(f64, f64, Option<f64>)>);

/// The errors of the held models of each class and spring, the first model of each (the others
/// differ in k_n or μ, which scale out where the contact holds).
fn class_errors(report: &super::Report) -> Vec<ClassErrors> {
    let mut out = Vec::new();
    for class in report.classes() {
        for spring in ["cundall", "geometric"] {
            let Some(m) = report.held(&class, spring).first().copied() else {
                continue;
            };
            let l = m.limit.unwrap_or(f64::NAN);
            let mut pts: Vec<(f64, f64, Option<f64>)> = m
                .members
                .iter()
                .filter_map(|&k| {
                    let fit = report.fits[k]?;
                    let r = &report.runs[k];
                    Some((
                        r.dt_over_tc,
                        (fit.relaxation_time / l - 1.0).abs(),
                        r.engine_seconds_per_step,
                    ))
                })
                .filter(|p| p.1 > 0.0)
                .collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            out.push((class.label(), spring.to_string(), pts));
        }
    }
    out
}

fn error_chart(report: &super::Report) -> crate::plot::Chart {
    let classes = class_errors(report);
    let mut series: Vec<crate::plot::Series> = classes
        .iter()
        .map(|(class, spring, pts)| {
            crate::plot::Series::markers(
                format!("{spring}: {class}"),
                pts.iter().map(|p| (p.0, p.1)).collect(),
            )
        })
        .collect();
    // The predicted error over the Cundall runs' steps; the slope is a material's, the same for
    // every model of one selection that shares k_t/k_n and ε_n.
    let slope = report
        .models
        .iter()
        .find(|m| m.tangential == "cundall" && m.judged_by_limit())
        .and_then(|m| report.runs[m.members[0]].cundall_slope);
    let steps = classes
        .iter()
        .filter(|c| c.1 == "cundall")
        .flat_map(|c| c.2.iter().map(|p| p.0));
    let (lo, hi) = steps.fold((f64::INFINITY, 0.0_f64), |(lo, hi), s| {
        (lo.min(s), hi.max(s))
    });
    if let Some(slope) = slope.filter(|_| lo < hi) {
        series.push(crate::plot::Series::dashed(
            format!("k_t Δt/(2 m_r ν_t) = {slope:.1} Δt/t_c"),
            vec![(lo, slope * lo), (hi, slope * hi)],
        ));
    }
    crate::plot::Chart {
        title: "relative error of t_R against the time step".into(),
        x_label: "Δt / t_c".into(),
        y_label: "|t_R / t_R(Δt → 0) − 1|".into(),
        log_x: true,
        log_y: true,
        equal_axes: false,
        legend: crate::plot::Legend::LowerRight,
        series,
    }
}

fn speed_chart(report: &super::Report) -> crate::plot::Chart {
    let series = class_errors(report)
        .into_iter()
        .map(|(class, spring, pts)| {
            crate::plot::Series::line(
                format!("{spring}: {class}"),
                pts.iter()
                    .filter_map(|p| Some((p.1, p.0 / p.2.filter(|&s| s > 0.0)?)))
                    .collect(),
            )
        })
        .collect();
    crate::plot::Chart {
        title: "simulated time per second against accuracy".into(),
        x_label: "|t_R / t_R(Δt → 0) − 1|".into(),
        y_label: "t_c simulated per engine second".into(),
        log_x: true,
        log_y: true,
        equal_axes: false,
        legend: crate::plot::Legend::UpperLeft,
        series,
    }
}
