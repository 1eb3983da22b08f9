//! The figures of `polydem report chapter3` and of `analyze critical-state --plot`, drawn with
//! the project's own charts, stresses in kN/m as the thesis draws them.

use super::data::PackingRun;
use super::models::Csl;
use super::{Critical, Report};
use crate::analysis::critical_state::StressRatio;
use crate::analysis::mohr_coulomb;
use crate::plot::{Chart, Colour, Legend, Series};
use std::collections::BTreeMap;

/// Stresses are drawn in kN/m.
const KILO: f64 = 1e-3;

/// (p′, value) points of one group of runs.
type Points = Vec<(f64, f64)>;

use crate::report::chart;

/// The critical state line in its two projections (Fig. 3.11): the steady void ratio e_cs
/// against p′_cs with the fitted e = e_ref exp(−n p′/p′_ref) (Eq. 3.6), and q_cs against p′_cs
/// with the line q = M p′ (Eq. 3.7); markers by preparation protocol and friction.
pub fn critical_state_chart(
    runs: &[PackingRun],
    csl: &Csl,
    ratio: Option<&StressRatio>,
) -> anyhow::Result<Vec<Chart>> {
    let mut groups: BTreeMap<String, (Points, Points)> = BTreeMap::new();
    for point in &csl.points {
        let Some(run) = runs.iter().find(|r| r.id == point.run) else {
            continue;
        };
        let mut label = run.protocol.clone().unwrap_or_else(|| "steady runs".into());
        if let Some(mu) = run.mu {
            label = format!("{label}, μ = {mu}");
        }
        let (Some(p), Some(e)) = (point.p, point.e) else {
            continue;
        };
        let group = groups.entry(label).or_default();
        group.0.push((p * KILO, e));
        if let Some(q) = point.q {
            group.1.push((p * KILO, q * KILO));
        }
    }
    if groups.is_empty() {
        anyhow::bail!(
            "--plot: no run reached a steady state with a void ratio and a mean stress, so there \
             is no critical state line to draw (see the table's steady column)"
        );
    }
    let ps = || groups.values().flat_map(|g| g.0.iter().map(|p| p.0));
    let p_max = ps().fold(0.0, f64::max);
    let p_min = ps().fold(f64::INFINITY, f64::min);
    let marker = |(k, (label, points)): (usize, (&String, &Points))| {
        Series::markers(format!("{label} ({} runs)", points.len()), points.clone())
            .coloured(Colour::Palette(k))
    };
    let mut voids: Vec<Series> = groups
        .iter()
        .map(|(l, g)| (l, &g.0))
        .enumerate()
        .map(marker)
        .collect();
    if let Some(Ok(f)) = &csl.fit {
        let line = (0..=40)
            .map(|k| {
                let p = p_min + (p_max - p_min) * k as f64 / 40.0;
                (p, f.void_ratio(p / KILO))
            })
            .collect();
        voids.push(
            Series::dashed(
                format!(
                    "e = {:.3} exp(−{:.3} p′/p′_ref), p′_ref = {:.0} kN/m",
                    f.e_ref,
                    f.n,
                    f.p_ref * KILO
                ),
                line,
            )
            .coloured(Colour::Black),
        );
    }
    let mut stresses: Vec<Series> = groups
        .iter()
        .map(|(l, g)| (l, &g.1))
        .enumerate()
        .map(marker)
        .filter(|s| !s.points.is_empty())
        .collect();
    if let Some(r) = ratio {
        stresses.push(
            Series::dashed(
                format!(
                    "q = {:.3} p′ (φ_cs = {:.1}°)",
                    r.m,
                    r.phi_cs_deg.unwrap_or(f64::NAN)
                ),
                vec![(0.0, 0.0), (p_max, r.m * p_max)],
            )
            .coloured(Colour::Black),
        );
    }
    let mut charts = vec![chart(
        "critical state line: void ratio",
        "mean stress p′_cs (kN/m)",
        "void ratio e_cs",
        Legend::UpperRight,
        voids,
    )];
    if !stresses.is_empty() {
        charts.push(chart(
            "critical state line: stresses",
            "mean stress p′_cs (kN/m)",
            "deviatoric stress q_cs (kN/m)",
            Legend::UpperLeft,
            stresses,
        ));
    }
    Ok(charts)
}

/// One line per run of the thesis's pairs (p₀ nearest 64 kN/m) of `value` against ε₁.
fn pair_chart(
    report: &Report,
    c: &Critical,
    title: &str,
    y: &str,
    legend: Legend,
    value: fn(&super::data::Row) -> Option<f64>,
) -> Chart {
    let mut series = Vec::new();
    for (k, p) in c.thesis_pairs().iter().enumerate() {
        for (id, protocol) in [(p.runs.0, "dense"), (p.runs.1, "loose")] {
            if let Some(run) = report.runs.iter().find(|r| r.id == id) {
                let seed = run.seed.map_or(String::new(), |s| format!(", seed {s}"));
                series.push(
                    Series::line(format!("{protocol}{seed}"), run.series(value))
                        .coloured(Colour::Palette(2 * k + usize::from(protocol == "loose"))),
                );
            }
        }
    }
    chart(title, "axial strain ε₁", y, legend, series)
}

/// The Mohr circles at the peak of every run of one μ with their envelope (Fig. 3.14), in kN/m.
fn mohr_chart(report: &Report, grains: Option<i64>, mu: f64) -> Chart {
    let runs: Vec<&PackingRun> = report
        .runs
        .iter()
        .filter(|r| r.grains == grains && r.mu == Some(mu))
        .collect();
    let peaks = super::models::peaks(runs.iter().copied());
    let mut series: Vec<Series> = peaks
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let c = p.circle;
            let arc = (0..=60)
                .map(|i| {
                    let a = std::f64::consts::PI * i as f64 / 60.0;
                    ((c.s + c.t * a.cos()) * KILO, c.t * a.sin() * KILO)
                })
                .collect();
            let label = format!("run {}: σ₂ = {:.0} kN/m", p.run, p.confining * KILO);
            Series::line(label, arc).coloured(Colour::Palette(k))
        })
        .collect();
    let groups = super::models::envelope_groups(&peaks);
    if let Some(Ok(f)) = groups.first().map(|g| &g.fit) {
        let s_max = peaks
            .iter()
            .map(|p| p.circle.s + p.circle.t)
            .fold(0.0, f64::max)
            * KILO;
        let tan = f.phi_deg.to_radians().tan();
        series.push(
            Series::dashed(
                format!(
                    "τ = c + σ tan φ: φ = {:.1}°, c = {:.1} kN/m",
                    f.phi_deg,
                    f.cohesion * KILO
                ),
                vec![
                    (0.0, f.cohesion * KILO),
                    (s_max, f.cohesion * KILO + tan * s_max),
                ],
            )
            .coloured(Colour::Black),
        );
    }
    chart(
        &format!("Mohr circles at the peak, μ = {mu}"),
        "normal stress σ (kN/m)",
        "shear stress τ (kN/m)",
        Legend::UpperLeft,
        series,
    )
}
/// φ_peak, φ_mean and φ_cs against φ_micro with the fitted and the thesis's law (Fig. 3.15).
fn friction_chart(size: &super::Size) -> Chart {
    let pick = |f: fn(&super::Friction) -> Option<f64>| -> Vec<(f64, f64)> {
        size.friction
            .iter()
            .filter_map(|g| Some((g.phi_micro, f(g)?)))
            .collect()
    };
    let mut series = vec![
        Series::markers("φ_peak (envelope)", pick(|g| g.phi_peak.map(|p| p.0))),
        Series::markers(
            "φ_mean (mean deviator stress)",
            pick(|g| g.phi_mean.map(|p| p.0)),
        ),
        Series::markers("φ_cs (last 0.1 of strain)", pick(|g| g.phi_cs.map(|p| p.0))),
    ];
    let x_max = size
        .friction
        .iter()
        .map(|g| g.phi_micro)
        .fold(1.0, f64::max);
    let curve = |f: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        (0..=40)
            .map(|k| {
                let x = x_max * k as f64 / 40.0;
                (x, f(x))
            })
            .collect()
    };
    if let Some(l) = &size.law {
        let (a, b, d) = l.abd;
        series.push(
            Series::dashed(
                format!("fit: {a:.2} φ^{b:.2} + {d:.1}"),
                curve(&|x| a * x.powf(b) + d),
            )
            .coloured(Colour::Palette(0)),
        );
    }
    let thesis = mohr_coulomb::THESIS_LAW;
    series.push(
        Series::dashed("thesis: 5.5 φ^0.53 + 6", curve(&|x| thesis.phi_peak(x)))
            .coloured(Colour::Black),
    );
    chart(
        "macroscopic friction against interparticle friction",
        "φ_micro (°)",
        "φ_macro (°)",
        Legend::UpperLeft,
        series,
    )
}

/// Write the page's figures into `out`: (file name, caption) in page order; a figure without
/// points is left out.
pub fn write_all(report: &Report, out: &std::path::Path) -> anyhow::Result<Vec<(String, String)>> {
    let mut figures: Vec<(&str, String, Vec<Chart>)> = Vec::new();
    let s = &report.summary;
    if let Some((size, c)) = s.critical() {
        let n = super::size_label(size.grains);
        figures.push((
            "fig3-9-stress-void-ratio",
            format!("sin φ and e against ε₁, dense and loose, p₀ nearest 64 kN/m, {n}, μ = {} (Fig. 3.9)", c.mu),
            vec![
                pair_chart(report, c, "sin φ", "sin φ = (σ₁ − σ₂)/(σ₁ + σ₂)", Legend::LowerRight, |r| r.sin_phi()),
                pair_chart(report, c, "void ratio", "e", Legend::UpperRight, |r| r.e),
            ],
        ));
        figures.push((
            "fig3-10-fabric",
            "F_yy − F_xx and Z against ε₁, the same runs (Fig. 3.10)".to_string(),
            vec![
                pair_chart(
                    report,
                    c,
                    "deviatoric fabric",
                    "F_yy − F_xx",
                    Legend::LowerRight,
                    |r| Some(r.fyy? - r.fxx?),
                ),
                pair_chart(
                    report,
                    c,
                    "coordination number",
                    "Z",
                    Legend::UpperRight,
                    |r| r.z,
                ),
            ],
        ));
        let points = &c.points;
        let csl = super::models::csl(points);
        let ratio = super::models::stress_ratio(points).ok();
        if let Ok(charts) = critical_state_chart(&report.runs, &csl, ratio.as_ref()) {
            figures.push((
                "fig3-11-critical-state-line",
                format!("the critical state line, e–p′ (Eq. 3.6) and q–p′ (Eq. 3.7), {n}, μ = {} (Fig. 3.11)", c.mu),
                charts,
            ));
        }
        let mut fabric = vec![Series::markers(
            "steady runs",
            points
                .iter()
                .filter_map(|p| Some((p.p? * KILO, p.fabric?)))
                .collect(),
        )];
        if let Some((k, _, f0, _)) = c.anisotropy {
            let p_max = fabric[0].points.iter().map(|p| p.0).fold(0.0, f64::max);
            fabric.push(
                Series::dashed(
                    format!("F = {f0:.3} + {k:.2e} p′"),
                    vec![(0.0, f0), (p_max, f0 + k * p_max)],
                )
                .coloured(Colour::Black),
            );
        }
        figures.push((
            "fig3-12-anisotropy-line",
            format!("the steady deviatoric fabric against p′_cs with its straight line, {n} (Fig. 3.12)"),
            vec![chart("critical anisotropy", "mean stress p′_cs (kN/m)", "F₁₁ − F₂₂", Legend::UpperLeft, fabric)],
        ));
    }
    if let Some(size) = s.friction() {
        let n = super::size_label(size.grains);
        if let Some(f) = size
            .friction
            .iter()
            .min_by(|a, b| (a.mu - 0.55).abs().total_cmp(&(b.mu - 0.55).abs()))
        {
            figures.push((
                "fig3-14-mohr-coulomb",
                format!(
                    "the peak Mohr circles and their envelope at μ = {}, {n} (Fig. 3.14)",
                    f.mu
                ),
                vec![mohr_chart(report, size.grains, f.mu)],
            ));
        }
        figures.push((
            "fig3-15-friction-law",
            format!("φ_peak, φ_mean and φ_cs against φ_micro, the fitted power law and the thesis's, {n} (Fig. 3.15)"),
            vec![friction_chart(size)],
        ));
    }
    if let Some(sl) = &s.sliding {
        figures.extend(sliding_figures(report, sl));
    }
    if let Some(b) = &s.bands {
        figures.extend(band_figures(b));
    }
    let mut done = Vec::new();
    for (name, caption, charts) in figures {
        if charts
            .iter()
            .all(|c| c.series.iter().all(|s| s.points.is_empty()))
        {
            continue;
        }
        let file = format!("{name}.png");
        let width = 900 * charts.len() as u32;
        crate::plot::write_chart(&charts, (width, 600), &out.join(&file))?;
        done.push((file, caption));
    }
    for r in s.bands.iter().flat_map(|b| &b.runs) {
        if let (Some(png), Some(t)) = (&r.picture, &r.total) {
            let file = format!("fig3-13-columns-run-{}.png", r.run);
            std::fs::write(out.join(&file), png)?;
            done.push((
                file,
                format!(
                    "run {} at ε₁ = {}, the grains coloured by stripes of their x at the start: \
                     the stripes kink where the displacement localises (band found at {}°) \
                     (Fig. 3.13c)",
                    r.run,
                    crate::report::num(t.to),
                    crate::report::num(t.band.inclination)
                ),
            ));
        }
    }
    Ok(done)
}

/// Fig. 3.13 measured: the inclination of the clear bands of the strain increments against ε₁
/// beside each run's θ_R and θ_C of its last strains, and the band's signature against
/// direction (the largest windowed excess of shear per direction) of the field since the start.
fn band_figures(b: &super::bands::Bands) -> Vec<(&'static str, String, Vec<Chart>)> {
    let mut inclinations = Vec::new();
    let mut profiles = Vec::new();
    let strain_end = b
        .runs
        .iter()
        .flat_map(|r| r.increments.iter().map(|i| i.to))
        .fold(0.0, f64::max);
    for (k, r) in b.runs.iter().enumerate() {
        let colour = Colour::Palette(k);
        let clear: Vec<(f64, f64)> = r
            .increments
            .iter()
            .filter(|i| i.band.clear())
            .map(|i| (i.from, i.band.inclination))
            .collect();
        inclinations
            .push(Series::markers(format!("run {}: clear bands", r.run), clear).coloured(colour));
        if let Some((tr, tc)) = r.angles_critical() {
            for (name, a) in [("θ_R", tr), ("θ_C", tc)] {
                inclinations.push(
                    Series::dashed(
                        format!("run {}: {name} = {}°", r.run, crate::report::num(a)),
                        vec![(0.0, a), (strain_end, a)],
                    )
                    .coloured(colour),
                );
            }
        }
        if let Some(t) = &r.total {
            profiles.push(
                Series::line(format!("run {}", r.run), t.band.profile.clone()).coloured(colour),
            );
        }
    }
    vec![(
        "fig3-13-shear-bands",
        format!(
            "the inclination of the clear bands of increments of {} of axial strain, with each \
             run's θ_R and θ_C of its last {} of strain, and the excess shear along the best \
             line of each direction in the field since the start to ε₁ = {} (Fig. 3.13)",
            crate::report::num(super::bands::INCREMENT),
            crate::report::num(super::FINAL_SPAN),
            crate::report::num(super::bands::TOTAL_AT)
        ),
        vec![
            chart(
                "shear bands of the increments",
                "axial strain ε₁",
                "inclination to σ₃ (°)",
                Legend::LowerRight,
                inclinations,
            ),
            chart(
                "band signature since the start",
                "direction of the line θ (°)",
                "(γ along the line − ⟨γ⟩)/⟨γ⟩",
                Legend::UpperRight,
                profiles,
            ),
        ],
    )]
}

/// Figs. 3.2/3.4 (n_s and γ against t for each stress-controlled test), 3.6 (the histograms of
/// the drop-offs' frequencies per μ) and 3.7 (the characteristic frequency against μ).
fn sliding_figures(
    report: &Report,
    sl: &super::sliding::Sliding,
) -> Vec<(&'static str, String, Vec<Chart>)> {
    let mut figures = Vec::new();
    let label = |r: &super::sliding::SlidingRun| {
        format!(
            "run {}: {}, Δσ = {}, μ = {}",
            r.run,
            super::size_label(r.grains),
            r.delta_sigma.map_or("–".into(), crate::report::num),
            r.mu.map_or("–".into(), crate::report::num)
        )
    };
    let of = |id: i64| report.runs.iter().find(|r| r.id == id);
    let time_series = |f: fn(&super::data::Row) -> Option<f64>| -> Vec<Series> {
        sl.runs
            .iter()
            .filter_map(|t| {
                let run = of(t.run)?;
                Some(Series::line(
                    label(t),
                    crate::report::series(&run.rows, |x| x.time, f),
                ))
            })
            .collect()
    };
    figures.push((
        "fig3-2-sliding-contacts",
        "n_s and γ = ε₁ − ε₂ against time in the stress-controlled tests (Figs. 3.2, 3.4)"
            .to_string(),
        vec![
            chart(
                "sliding contacts",
                "time t (s)",
                "n_s = N_s/N_c",
                Legend::UpperLeft,
                time_series(|x| x.sliding),
            ),
            chart(
                "deviatoric strain",
                "time t (s)",
                "γ = ε₁ − ε₂",
                Legend::UpperLeft,
                time_series(|x| x.gamma),
            ),
        ],
    ));
    // Fig. 3.6: the share of waiting times per frequency bin, one line per μ at each N.
    let f_max = sl
        .groups
        .iter()
        .flat_map(|g| g.frequencies.iter().copied())
        .fold(0.0, f64::max);
    if f_max > 0.0 {
        let bins = 10;
        let width = f_max / bins as f64;
        let histograms: Vec<Series> = sl
            .groups
            .iter()
            .filter(|g| !g.frequencies.is_empty())
            .map(|g| {
                let mut counts = vec![0usize; bins];
                for f in &g.frequencies {
                    counts[((f / width) as usize).min(bins - 1)] += 1;
                }
                let n = g.frequencies.len() as f64;
                Series::line(
                    format!("{}, μ = {}", super::sliding::group_label(g), g.mu),
                    counts
                        .iter()
                        .enumerate()
                        .map(|(k, c)| ((k as f64 + 0.5) * width, *c as f64 / n))
                        .collect(),
                )
            })
            .collect();
        figures.push((
            "fig3-6-dropoff-frequency",
            "the frequencies 1/w of the waiting times between drop-offs, share per bin, per μ (Fig. 3.6)".to_string(),
            vec![chart(
                "frequency of the drop-offs",
                "frequency 1/w (1/s)",
                "share of waiting times",
                Legend::UpperRight,
                histograms,
            )],
        ));
    }
    let mut by_n: BTreeMap<String, Points> = BTreeMap::new();
    for g in &sl.groups {
        if let Some(f) = g.characteristic {
            by_n.entry(super::size_label(g.grains))
                .or_default()
                .push((g.mu, f));
        }
    }
    figures.push((
        "fig3-7-characteristic-frequency",
        "the characteristic frequency of the drop-offs (median 1/w) against μ (Fig. 3.7)"
            .to_string(),
        vec![chart(
            "characteristic frequency",
            "interparticle friction μ",
            "median 1/w (1/s)",
            Legend::UpperRight,
            by_n.into_iter()
                .map(|(n, p)| Series::markers(n, p))
                .collect(),
        )],
    ));
    figures
}
