//! The page of `polydem report chapter3`: the side-by-side table, the critical states and the
//! envelopes, as markdown around the figures.

use super::{models, size_label, Critical, Friction, Pair, Ratio, Report, Size, Summary};
use super::{BIN, CONVERGED, FINAL_SPAN, FLUCTUATION_FROM};
use crate::analysis::mohr_coulomb;
use crate::report::num;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn pm(x: f64, se: Option<f64>) -> String {
    match se {
        Some(se) => format!("{} ± {}", num(x), num(se)),
        None => num(x),
    }
}

/// Write the page (`chapter3.md`) and its figures into `out`; returns the page's path.
pub fn write(report: &Report, out: &Path, command: &str) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(out)?;
    let s = &report.summary;
    let mut md = String::new();
    let mut sizes: Vec<String> = s
        .sizes
        .iter()
        .map(|z| format!("{} runs at {}", z.runs, size_label(z.grains)))
        .collect();
    if let Some(sl) = &s.sliding {
        sizes.push(format!("{} stress-controlled", sl.runs.len()));
    }
    let _ = writeln!(
        md,
        "# Chapter 3 reproduced: the critical state and the macroscopic friction\n\n\
         Made by {} from {} biaxial tests ({}); their runs took \
         {:.0} s of wall time in all. Steady state: windows of {} strain, tolerance {}. Thesis \
         numbers from Sec. 3.3, Table 3.1, Figs. 3.9–3.15.\n",
        crate::report::made_by(command),
        s.runs,
        sizes.join(", "),
        s.wall_seconds,
        num(s.rule.0),
        num(s.rule.1),
    );
    if !s.sizes.is_empty() {
        section_thesis(&mut md, s);
    }
    section_critical(&mut md, s);
    section_friction(&mut md, s);
    section_sliding(&mut md, s);
    section_bands(&mut md, s);
    let figures = super::figures::write_all(report, out)?;
    crate::report::finish_page(md, figures, out, "chapter3.md")
}

/// The side-by-side table.
fn section_thesis(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "{}", crate::report::SIDE_BY_SIDE);
    if let Some((size, c)) = s.critical() {
        let n = size_label(size.grains);
        let at = c.thesis_pairs();
        if !at.is_empty() {
            let d: Vec<f64> = at.iter().map(|p| p.e_start.0).collect();
            let l: Vec<f64> = at.iter().map(|p| p.e_start.1).collect();
            let (dm, lm) = (mean(&d), mean(&l));
            let _ = writeln!(
                md,
                "| e after preparation, dense / loose, p₀ = 64 kN/m (Table 3.1, N = 900) | \
                 0.145 / 0.271 | {} / {} at p₀ = {} kN/m, {n}, {} seed(s) | {} / {} | The loose \
                 protocol builds with friction and damping ×3, not ×100 (×10 is already unstable \
                 with an explicit integrator), so it comes out denser; see docs/chapter3.md. |",
                num(dm),
                num(lm),
                num(at[0].p0 * 1e-3),
                at.len(),
                signed(dm - 0.145),
                signed(lm - 0.271),
            );
            let ends: Vec<f64> = at.iter().flat_map(|p| [p.e_end.0, p.e_end.1]).collect();
            let gap_start = mean(
                &at.iter()
                    .map(|p| p.e_start.1 - p.e_start.0)
                    .collect::<Vec<_>>(),
            );
            let gap_end = mean(&at.iter().map(|p| p.e_end.1 - p.e_end.0).collect::<Vec<_>>());
            let _ = writeln!(
                md,
                "| dense and loose reach one e (Fig. 3.9b) | 0.23–0.25 at the end, from 0.145 / \
                 0.27 | {}–{} over the last {} of strain; loose − dense {} at the start, {} at \
                 the end | | |",
                num(ends.iter().copied().fold(f64::INFINITY, f64::min)),
                num(ends.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
                num(FINAL_SPAN),
                signed(gap_start),
                signed(gap_end),
            );
            let meet = |f: fn(&Pair) -> Option<f64>| {
                let v: Vec<f64> = at.iter().filter_map(|p| f(p)).collect();
                if v.is_empty() {
                    "never".to_string()
                } else {
                    format!("ε₁ = {}", num(mean(&v)))
                }
            };
            let z_first = at
                .iter()
                .filter(|p| match (p.z_meet, p.e_meet) {
                    (Some(z), Some(e)) => z <= e,
                    (Some(_), None) => true,
                    _ => false,
                })
                .count();
            let _ = writeln!(
                md,
                "| Z is the first to converge (Fig. 3.10b) | Z ≈ 3.6 for both from ε₁ ≈ 0.08, \
                 before e | Z meets at {}, e at {} (the difference within {} of its start); Z \
                 first in {} of {} pairs; Z_cs = {} | | |",
                meet(|p| p.z_meet),
                meet(|p| p.e_meet),
                num(CONVERGED),
                z_first,
                at.len(),
                z_cs(c),
            );
        }
        match c.csl {
            Some(l) => {
                let _ = writeln!(
                    md,
                    "| one critical state line for dense and loose, Eq. 3.6 (Fig. 3.11a) | a \
                     unique line (no numbers given) | e_ref = {}, n = {} about p′_ref = {} kN/m \
                     ({}, {}, μ = {}); rms of ln e about it {} | | {} |",
                    pm(l.e_ref.0, l.e_ref.1),
                    pm(l.n.0, l.n.1),
                    num(l.p_ref * 1e-3),
                    basis(c),
                    n,
                    c.mu,
                    num(l.rms_ln_e),
                    drift(c)
                );
            }
            None => {
                let _ = writeln!(
                    md,
                    "| critical state line, Eq. 3.6 | a unique line | not fitted: {} ({} of {} \
                     runs steady) | | a larger --tolerance or longer tests |",
                    c.csl_error.as_deref().unwrap_or("–"),
                    c.steady_runs,
                    c.runs
                );
            }
        }
        if let Some(Ratio {
            m: (m, m_se),
            phi_cs: Some((phi, phi_se)),
        }) = c.m
        {
            let outside = if phi < 22.0 {
                signed(phi - 22.0)
            } else if phi > 27.0 {
                signed(phi - 27.0)
            } else {
                "within".to_string()
            };
            let _ = writeln!(
                md,
                "| M = q/p′ = 2 sin φ_cs, Eq. 3.7 (Fig. 3.11b) | 22° ≤ φ_cs ≤ 27° | M = {}, \
                 φ_cs = {}° ({}) | {} | |",
                pm(m, m_se),
                pm(phi, phi_se),
                basis(c),
                outside
            );
        }
        if let Some((k, k_se, f0, _)) = c.anisotropy {
            let _ = writeln!(
                md,
                "| critical anisotropy against p′ (Fig. 3.12) | linear in p′ (no numbers \
                 given) | F₁₁ − F₂₂ = {} + ({}) p′/(kN/m); the slope is {} standard errors from \
                 0 | | |",
                num(f0),
                pm(k, Some(k_se)),
                num((k / k_se).abs())
            );
        }
    }
    if let Some(size) = s.friction() {
        let n = size_label(size.grains);
        let near = |mu: f64| {
            size.friction
                .iter()
                .min_by(|a, b| (a.mu - mu).abs().total_cmp(&(b.mu - mu).abs()))
                .filter(|f| (f.mu - mu).abs() < 0.05)
        };
        if let Some(f) = near(0.55) {
            if let Some((phi, se, c)) = f.phi_peak {
                let _ = writeln!(
                    md,
                    "| φ_peak at μ = 0.55 from the Mohr–Coulomb envelope, p₀ = 80/160/320 kN/m \
                     (Fig. 3.14, N = 400) | ≈ 41° | {}° (c = {} kN/m; μ = {}, {} runs at {} \
                     pressures, {n}) | {}° | |",
                    pm(phi, se),
                    num(c * 1e-3),
                    f.mu,
                    f.runs,
                    f.pressures,
                    signed(phi - 41.0)
                );
            }
        }
        if let Some(f) = near(0.0) {
            if let Some((m, se)) = f.phi_mean {
                let _ = writeln!(
                    md,
                    "| φ at μ = 0, from the mean deviator stress (Sec. 3.3.3, Fig. 3.15) | ≈ 6° \
                     | {}° ({} runs, {n}) | {}° | The envelope of each run's largest sin φ gives \
                     {}: without friction there is no peak, and the largest excursion of the \
                     fluctuations lies above the mean (docs/chapter3.md). |",
                    pm(m, se),
                    f.runs,
                    signed(m - 6.0),
                    f.phi_peak
                        .map_or("–".into(), |p| format!("{}°", pm(p.0, p.1)))
                );
            }
        }
        match &size.law {
            Some(l) => {
                let (a, b, d) = l.abd;
                let se = l.se.map_or(String::new(), |(sa, sb, sd)| {
                    format!(" (± {}, {}, {})", num(sa), num(sb), num(sd))
                });
                let _ = writeln!(
                    md,
                    "| φ_peak = a φ_micro^b + d (Fig. 3.15, N = 400) | 5.5 φ^0.53 + 6 | {} \
                     φ^{} + {}{se} over {} μ > 0, {n}; rms {}° | the envelopes lie {}° rms \
                     about the thesis's law | {} |",
                    num(a),
                    num(b),
                    num(d),
                    l.points,
                    num(l.rms),
                    size.thesis_rms.map_or("–".into(), num),
                    if l.b_at_bound {
                        "b at the end of its searched range: the points do not fix it"
                    } else {
                        ""
                    }
                );
            }
            None => {
                let _ = writeln!(
                    md,
                    "| φ_peak = a φ_micro^b + d (Fig. 3.15) | 5.5 φ^0.53 + 6 | not fitted: {} | \
                     | |",
                    size.law_error.as_deref().unwrap_or("–")
                );
            }
        }
        let cs: Vec<(f64, f64)> = size
            .friction
            .iter()
            .filter(|f| f.phi_micro > 15.0)
            .filter_map(|f| Some((f.phi_micro, f.phi_cs?.0)))
            .collect();
        if cs.len() >= 2 {
            let lo = cs.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
            let hi = cs.iter().map(|c| c.1).fold(f64::NEG_INFINITY, f64::max);
            let _ = writeln!(
                md,
                "| φ_cs independent of φ_micro above 15° (Fig. 3.15) | ≈ constant, ≈ 26° at \
                 φ_micro = 28.8° | {}°–{}° over φ_micro = {}°–{}° (the mean deviator stress of \
                 the last {} of strain), {n} | | |",
                num(lo),
                num(hi),
                num(cs[0].0),
                num(cs[cs.len() - 1].0),
                num(FINAL_SPAN)
            );
        }
    }
    section_sizes(md, s);
    let _ = writeln!(
        md,
        "\nThe drop-offs of the sliding contacts (Sec. 3.2) have their own section when the \
         selection holds stress-controlled tests, and the shear bands (Sec. 3.3.2) when it holds \
         tests that kept their states as frames (`run.frames_every`); the fluctuations against N \
         (Sec. 3.3.4) are compared above when it holds two sample sizes at one μ.\n"
    );
}

/// The rows that compare two sample sizes at one μ: φ_peak "independent of system sizes varying
/// from 100 to 3600 particles" (Sec. 3.3.3) and the fluctuations that "barely decrease as the
/// number of particles of the specimen increases" (Sec. 3.3.4).
fn section_sizes(md: &mut String, s: &Summary) {
    let sized: Vec<&Size> = s
        .sizes
        .iter()
        .filter(|z| z.grains.is_some() && !z.friction.is_empty())
        .collect();
    let (Some(small), Some(large)) = (sized.first(), sized.last()) else {
        return;
    };
    if small.grains == large.grains {
        return;
    }
    let (ns, nl) = (small.grains.unwrap_or(0), large.grains.unwrap_or(0));
    let shared: Vec<(&Friction, &Friction)> = small
        .friction
        .iter()
        .filter_map(|a| Some((a, large.friction.iter().find(|b| b.mu == a.mu)?)))
        .collect();
    let peaks: Vec<String> = shared
        .iter()
        .filter_map(|(a, b)| {
            Some(format!(
                "μ = {}: {}° / {}°",
                a.mu,
                num(a.phi_peak?.0),
                num(b.phi_peak?.0)
            ))
        })
        .collect();
    if !peaks.is_empty() {
        let worst = shared
            .iter()
            .filter_map(|(a, b)| Some((b.phi_peak?.0 - a.phi_peak?.0).abs()))
            .fold(0.0, f64::max);
        let _ = writeln!(
            md,
            "| φ_peak independent of N from 100 to 3600 (Sec. 3.3.3) | yes | N = {ns} / {nl}: {} \
             | up to {}° | |",
            peaks.join("; "),
            num(worst)
        );
    }
    let ratios: Vec<f64> = shared
        .iter()
        .filter_map(|(a, b)| Some(b.fluctuation?.0 / a.fluctuation?.0))
        .collect();
    if !ratios.is_empty() {
        let _ = writeln!(
            md,
            "| stress fluctuations against N (Sec. 3.3.4) | \"barely decrease\" | sd of sin φ \
             about its trend past ε₁ = {}, N = {nl} over N = {ns}: {} (mean over {} μ) | \
             independent parts would give {} | |",
            num(FLUCTUATION_FROM),
            num(mean(&ratios)),
            ratios.len(),
            num((ns as f64 / nl as f64).sqrt())
        );
    }
}

/// What the critical state's fits are over.
fn basis(c: &Critical) -> String {
    if c.steady_basis {
        format!("{} steady runs of {}", c.points.len(), c.runs)
    } else {
        format!(
            "the final states, means over the last {} of strain, of {} runs; {} of {} steady by \
             the rule",
            num(FINAL_SPAN),
            c.points.len(),
            c.steady_runs,
            c.runs
        )
    }
}

/// Why a line through final states is not yet the thesis's.
fn drift(c: &Critical) -> &'static str {
    if c.steady_basis {
        ""
    } else {
        "By ε₁ = 0.3 the runs' e or sin φ still drift by more than the rule allows in the final \
         window (`polydem analyze critical-state` names which and by how much): the line is \
         through states still on their way."
    }
}

/// Z_cs with its spread over the points, or the one run's value.
fn z_cs(c: &Critical) -> String {
    c.z_cs.map_or("–".into(), |(m, sd)| {
        if c.points.len() > 1 {
            pm(m, Some(sd))
        } else {
            format!("{} (1 run)", num(m))
        }
    })
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn signed(x: f64) -> String {
    if x >= 0.0 {
        format!("+{}", num(x))
    } else {
        num(x)
    }
}

/// Every critical state: pairs, lines.
fn section_critical(md: &mut String, s: &Summary) {
    let all: Vec<(&Size, &Critical)> = s
        .sizes
        .iter()
        .flat_map(|z| z.critical.iter().map(move |c| (z, c)))
        .collect();
    if all.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## Critical state (Sec. 3.3.1)\n\n\
         | N | μ | runs | steady | e_ref | n | p′_ref (kN/m) | M | φ_cs | Z_cs | e_cs |\n\
         |---|---|---|---|---|---|---|---|---|---|---|"
    );
    for (z, c) in &all {
        let csl = c.csl;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            z.grains.map_or("–".into(), |n| n.to_string()),
            c.mu,
            c.runs,
            if c.steady_basis {
                c.steady_runs.to_string()
            } else {
                format!("{} (final states fitted)", c.steady_runs)
            },
            csl.map_or("–".into(), |l| pm(l.e_ref.0, l.e_ref.1)),
            csl.map_or("–".into(), |l| pm(l.n.0, l.n.1)),
            csl.map_or("–".into(), |l| num(l.p_ref * 1e-3)),
            c.m.map_or("–".into(), |m| pm(m.m.0, m.m.1)),
            c.m.and_then(|m| Some(format!("{}°", pm(m.phi_cs?.0, m.phi_cs?.1))))
                .unwrap_or("–".into()),
            z_cs(c),
            c.e_cs
                .map_or("–".into(), |(a, b)| format!("{}–{}", num(a), num(b))),
        );
    }
    let _ = writeln!(
        md,
        "\n± is the standard error of a fit, or the standard deviation over the runs fitted \
         (Z_cs): the steady runs, or where fewer than two pressures have one, every run's final \
         state (the last {} of strain). Dense and loose samples of one seed and p₀ (e at the start and over the last \
         {} of strain; where the difference of the two, in bins of {} strain, stays within {} of \
         its first bin's):\n\n\
         | N | μ | p₀ (kN/m) | seed | runs | e start, dense / loose | e end, dense / loose | e meet at ε₁ | Z meet at ε₁ | ε₁ end |\n\
         |---|---|---|---|---|---|---|---|---|---|",
        num(FINAL_SPAN),
        num(FINAL_SPAN),
        num(BIN),
        num(CONVERGED)
    );
    let at = |x: Option<f64>| x.map_or("never".into(), num);
    for (z, c) in &all {
        for p in &c.pairs {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {}, {} | {} / {} | {} / {} | {} | {} | {} |",
                z.grains.map_or("–".into(), |n| n.to_string()),
                c.mu,
                num(p.p0 * 1e-3),
                p.seed.map_or("–".into(), |s| s.to_string()),
                p.runs.0,
                p.runs.1,
                num(p.e_start.0),
                num(p.e_start.1),
                num(p.e_end.0),
                num(p.e_end.1),
                at(p.e_meet),
                at(p.z_meet),
                num(p.strain_end)
            );
        }
    }
    let _ = writeln!(md);
}

/// Every envelope and law.
fn section_friction(md: &mut String, s: &Summary) {
    if s.sizes.iter().all(|z| z.friction.is_empty()) {
        return;
    }
    let _ = writeln!(
        md,
        "## Macroscopic friction (Sec. 3.3.3)\n\n\
         φ_peak from the envelope of each run's peak circle (c free with two pressures or more), \
         φ_mean from the mean deviator stress past ε₁ = {}, φ_cs from that of the last {} of \
         strain, the fluctuation as the standard deviation of sin φ about its straight line past \
         ε₁ = {}; ± the standard error over the runs.\n\n\
         | N | μ | φ_micro | runs | pressures | φ_peak | c (kN/m) | φ_mean | φ_cs | thesis law | sd of sin φ |\n\
         |---|---|---|---|---|---|---|---|---|---|---|",
        num(models::MEAN_FROM_STRAIN),
        num(FINAL_SPAN),
        num(FLUCTUATION_FROM)
    );
    let deg =
        |x: Option<(f64, Option<f64>)>| x.map_or("–".into(), |(m, se)| format!("{}°", pm(m, se)));
    for z in &s.sizes {
        for f in &z.friction {
            let _ = writeln!(
                md,
                "| {} | {} | {}° | {} | {} | {} | {} | {} | {} | {}° | {} |",
                z.grains.map_or("–".into(), |n| n.to_string()),
                f.mu,
                num(f.phi_micro),
                f.runs,
                f.pressures,
                f.phi_peak
                    .map_or(f.error.clone().unwrap_or("–".into()), |p| format!(
                        "{}°",
                        pm(p.0, p.1)
                    )),
                f.phi_peak.map_or("–".into(), |p| num(p.2 * 1e-3)),
                deg(f.phi_mean),
                deg(f.phi_cs),
                num(mohr_coulomb::THESIS_LAW.phi_peak(f.phi_micro)),
                f.fluctuation.map_or("–".into(), |(m, se)| pm(m, se))
            );
        }
    }
    let _ = writeln!(md);
}

/// Sec. 3.2: the stress-controlled tests' drop-offs of n_s.
fn section_sliding(md: &mut String, s: &Summary) {
    let Some(sl) = &s.sliding else {
        return;
    };
    use crate::analysis::dropoffs::{COMPLETE, DROP, REARM};
    let _ = writeln!(
        md,
        "## Small deformation: the drop-offs of the sliding contacts (Sec. 3.2)\n\n\
         Stress-controlled tests (σ₁ = p₀ [1 + Δσ f(t)], Eq. 3.4–3.5). A drop-off is a fall of \
         n_s = N_s/N_c to at most {} of its running peak; it ends at its lowest value before n_s \
         has climbed back by {} of the fall, and is complete below {} of the peak. The \
         characteristic frequency is the median of 1/w over the waiting times w between \
         drop-offs (Fig. 3.6's histograms have few events per run here).\n",
        num(1.0 - DROP),
        num(REARM),
        num(COMPLETE)
    );
    crate::report::checks_table(md, &sl.checks);
    let _ = writeln!(
        md,
        "\n| run | N | Δσ | μ | seed | duration (s) | largest n_s | drop-offs | complete | first \
         (s) | waiting times (s) | γ's rate across a drop-off (median, × between) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let opt = |x: Option<f64>| x.map_or("–".into(), num);
    for r in &sl.runs {
        let waits: Vec<String> = r.waits.iter().map(|w| num(*w)).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.run,
            r.grains.map_or("–".into(), |n| n.to_string()),
            opt(r.delta_sigma),
            opt(r.mu),
            r.seed.map_or("–".into(), |n| n.to_string()),
            num(r.duration),
            num(r.peak),
            r.events.len(),
            r.complete,
            opt(r.first()),
            if waits.is_empty() {
                "–".into()
            } else {
                waits.join(", ")
            },
            opt(r.gamma_jump),
        );
    }
    let _ = writeln!(
        md,
        "\n| N | Δσ | μ | runs | drop-offs | characteristic frequency (1/s) |\n\
         |---|---|---|---|---|---|"
    );
    for g in &sl.groups {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            g.grains.map_or("–".into(), |n| n.to_string()),
            opt(g.delta_sigma),
            num(g.mu),
            g.runs,
            g.events,
            opt(g.characteristic)
        );
    }
}

fn section_bands(md: &mut String, s: &Summary) {
    let Some(b) = &s.bands else {
        return;
    };
    use super::bands::{INCREMENT, INCREMENTS_EVERY, PEAK_WINDOW, TOTAL_AT};
    use crate::analysis::shear_band::{CLEAR, CONTRAST, LENGTH, RADIUS, WIDTH};
    let _ = writeln!(
        md,
        "## Shear bands (Sec. 3.3.2, Fig. 3.13)\n\n\
         The band of a displacement field is the line along which the grains' local shear (the \
         affine fit to the neighbours within {} mean diameters) is largest, averaged under a \
         Gaussian window {} diameter(s) wide, among the lines that cross at least {} of the \
         sample; it is clear when the shear along it exceeds the sample's mean by {} of it and \
         by {} standard errors. The \
         fields: from the start of the test to ε₁ = {} (Fig. 3.13c), and increments of {} of \
         axial strain (Fig. 3.13a–b), one every {}. θ_C = 45° + φ/2 and θ_R = 45° + Ψ/2 from \
         each run's own φ and dilatancy angle Ψ = arcsin(−dε_v/dε_γ): at its peak (Ψ over ±{} \
         of strain) and over its last {} of strain.\n",
        num(RADIUS),
        num(WIDTH),
        num(LENGTH),
        num(CONTRAST),
        num(CLEAR),
        num(TOTAL_AT),
        num(INCREMENT),
        num(INCREMENTS_EVERY),
        num(PEAK_WINDOW),
        num(FINAL_SPAN),
    );
    crate::report::checks_table(md, &b.checks);
    let _ = writeln!(
        md,
        "\n| run | N | p₀ (kN/m) | μ | seed | band at ε₁ = {} (inclination, contrast, σ) | clear \
         increments after the peak | their inclination, median (range) | peak: ε₁, φ, Ψ → θ_R, \
         θ_C | last {}: φ, Ψ → θ_R, θ_C |\n|---|---|---|---|---|---|---|---|---|---|",
        num(TOTAL_AT),
        num(FINAL_SPAN)
    );
    let opt = |x: Option<f64>| x.map_or("–".into(), num);
    for r in &b.runs {
        let total = r.total.as_ref().map_or("–".into(), |t| {
            format!(
                "{}°, {}, {}{}",
                num(t.band.inclination),
                num(t.band.contrast()),
                num(t.band.significance),
                if t.band.clear() { "" } else { " (not clear)" }
            )
        });
        let inc = r.clear_inclinations();
        let spread = r.median_inclination().map_or("–".into(), |m| {
            let lo = inc.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = inc.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!("{}° ({}–{}°)", num(m), num(lo), num(hi))
        });
        let angles = |a: Option<(f64, f64)>, t: Option<(f64, f64)>| match (a, t) {
            (Some((phi, psi)), Some((tr, tc))) => {
                format!("{}°, {}° → {}°, {}°", num(phi), num(psi), num(tr), num(tc))
            }
            _ => "–".into(),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} of {} | {} | ε₁ = {}: {} | {} |",
            r.run,
            r.grains.map_or("–".into(), |n| n.to_string()),
            opt(r.p0.map(|p| p * 1e-3)),
            opt(r.mu),
            r.seed.map_or("–".into(), |n| n.to_string()),
            total,
            inc.len(),
            r.after_peak().count(),
            spread,
            opt(r.peak_strain),
            angles(r.peak, r.angles_peak()),
            angles(r.critical, r.angles_critical()),
        );
    }
}
