//! The page of `polydem report chapter4`: the checks side by side with the thesis, the relaxed
//! compressions and the shear cells' steady states, as markdown around the figures.

use super::models::{Settling, Steady};
use super::{Report, Summary};
use crate::report::num;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Write the page (`chapter4.md`) and its figures into `out`; returns the page's path.
pub fn write(report: &Report, out: &Path, command: &str) -> anyhow::Result<PathBuf> {
    std::fs::create_dir_all(out)?;
    let s = &report.summary;
    let mut md = String::new();
    let passed = s.checks.iter().filter(|c| c.pass == Some(true)).count();
    let failed = s.checks.iter().filter(|c| c.pass == Some(false)).count();
    let open = s.checks.len() - passed - failed;
    let grains: Vec<String> = s.grains.iter().map(|n| format!("N = {n}")).collect();
    let _ = writeln!(
        md,
        "# Chapter 4 reproduced: particle shape and induced anisotropy\n\n\
         Made by {} from {} runs ({}); they took {:.0} s of wall time in all. Shear cells are \
         judged over γ ≥ {}. Thesis statements from Secs. 4.1 and 4.3 (Figs. 4.2–4.3, \
         4.11–4.24).\n\n\
         **{passed} of {} checks pass, {failed} fail, {open} cannot be decided on these runs.**\n",
        crate::report::made_by(command),
        s.runs,
        grains.join(", "),
        s.wall_seconds,
        num(report.from),
        s.checks.len(),
    );
    if !s.empty.is_empty() {
        let runs: Vec<String> = s
            .empty
            .iter()
            .map(|(id, status)| format!("{id} ({status})"))
            .collect();
        let _ = writeln!(
            md,
            "Selected runs without samples, left out: {}.\n",
            runs.join(", ")
        );
    }
    if !s.normal_fabric_runs.is_empty() {
        let ids: Vec<String> = s.normal_fabric_runs.iter().map(i64::to_string).collect();
        let _ = writeln!(
            md,
            "Runs {} were recorded before the fabric of the thesis's contact vectors l^c (from a \
             grain's centre to its contacts, Eq. 2.16, Fig. 2.9a): their fabric is that of the \
             contact normals n̂, which for elongated grains stands across the l^c fabric.\n",
            ids.join(", ")
        );
    }
    section_checks(&mut md, s);
    section_compression(&mut md, s);
    section_biaxial(&mut md, s);
    section_shear(&mut md, s);
    let figures = super::figures::write_all(report, out)?;
    crate::report::finish_page(md, figures, out, "chapter4.md")
}

/// The side-by-side table: each conclusion of the thesis with what the runs give.
fn section_checks(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "## The thesis's conclusions as checks\n");
    crate::report::checks_table(md, &s.checks);
    let _ = writeln!(
        md,
        "\nThe thesis gives these as trends read off its figures, not as numbers; where it \
         gives a number (θ_I ≈ 160°, θ_F − θ_σ ≈ 5°, the 0.45 h and 0.55 h zone widths, 65 % of \
         the rotation) it is in the row.\n"
    );
}

fn stat(x: Option<super::models::Stat>, digits: usize) -> String {
    match x {
        Some(s) if s.n > 1 => format!("{:.digits$} ± {:.digits$}", s.mean, s.sd),
        Some(s) => format!("{:.digits$}", s.mean),
        None => "–".into(),
    }
}

fn section_compression(md: &mut String, s: &Summary) {
    if s.compressed.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## After isotropic compression (Sec. 4.1)\n\n\
         The relaxed state of each preparation, mean ± sd over seeds where there are several. \
         F₁₁ − F₂₂ is the fabric of Eq. 2.17 (trace Z, 1 the vertical axis); (I₁₁ − I₂₂)/tr I \
         the mean inertia tensor of Eq. 2.18 over its trace, negative when the long axes are \
         vertical; θ_I the long axes' direction.\n\n\
         | protocol | λ | axis | seeds | e | Z | F₁₁ − F₂₂ | (I₁₁ − I₂₂)/tr I | θ_I |\n\
         |---|---|---|---|---|---|---|---|---|"
    );
    for c in &s.compressed {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.protocol,
            c.lambda,
            if c.axis.is_empty() { "–" } else { &c.axis },
            c.e.n,
            stat(Some(c.e), 3),
            stat(c.z, 2),
            stat(c.fabric, 3),
            stat(c.inertia, 3),
            c.theta_i.map_or("–".into(), |t| format!("{t:.0}°")),
        );
    }
    for (name, line) in [("e_min (dense)", s.e_min), ("e_max (loose)", s.e_max)] {
        if let Some(l) = line {
            let _ = writeln!(
                md,
                "\n{name} = {:.3} + ({:.4} ± {:.4}) λ over {} samples.",
                l.intercept, l.slope, l.slope_se, l.points
            );
        }
    }
    let _ = writeln!(md);
}

fn section_biaxial(md: &mut String, s: &Summary) {
    if s.biaxial.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## Biaxial tests (Sec. 4.2)\n\n\
         The peak of sin φ = (σ₁ − σ₂)/(σ₁ + σ₂), the late dilation rate de/dε₁ (least squares \
         over the last {} of axial strain), the fabric F₁₁ − F₂₂ at the start and at the peak, \
         and the long axes' direction θ_I at the start and the end.\n\n\
         | run | shape | protocol | p₀ (kN/m) | ε₁ end | sin φ_peak (at ε₁) | late de/dε₁ | \
         F₁₁ − F₂₂ start → peak | θ_I start → end |\n|---|---|---|---|---|---|---|---|---|",
        super::models::LATE_SPAN
    );
    for b in &s.biaxial {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {:.2} | {} | {} | {} | {} |",
            b.run,
            b.shape,
            b.protocol,
            b.p0.map_or("–".into(), |p| num(p * 1e-3)),
            b.strain_end,
            b.peak
                .map_or("–".into(), |(v, e)| format!("{v:.3} ({e:.3})")),
            b.late_dilation.map_or("–".into(), |d| format!("{d:.3}")),
            b.fabric
                .map_or("–".into(), |(a, p)| format!("{a:.3} → {p:.3}")),
            b.theta_i
                .map_or("–".into(), |(a, e)| format!("{a:.0}° → {e:.0}°")),
        );
    }
    let _ = writeln!(md);
}

fn steady(x: &Option<Steady>, digits: usize) -> String {
    x.map_or("–".into(), |s| {
        format!("{:.digits$} ± {:.digits$}", s.mean, s.se)
    })
}

fn settled(x: &Option<Steady>, end: f64) -> String {
    match x.and_then(|s| s.settling) {
        Some(Settling::At(g)) => format!("{g:.1}"),
        Some(Settling::Drifting { .. }) => format!("> {end:.1}"),
        None => "–".into(),
    }
}

/// Which cells the trends in λ and the comparison of orientations are judged on, when the
/// selection holds cells sheared to different strains.
fn studies(s: &Summary) -> String {
    let list = |ids: &[i64]| {
        let runs: Vec<String> = ids.iter().map(i64::to_string).collect();
        let strain = s
            .shear
            .iter()
            .find(|r| ids.contains(&r.run))
            .map_or("–".into(), |r| format!("{:.1}", r.strain_end));
        format!("runs {} (γ = {strain})", runs.join(", "))
    };
    if s.lambda_study.len() == s.shear.len() {
        return String::new();
    }
    format!(
        "The trends in λ compare the cells sheared to one strain, {}; the initial orientations \
         are compared on {}.\n",
        list(&s.lambda_study),
        list(&s.orientation_study)
    )
}

fn section_shear(md: &mut String, s: &Summary) {
    if s.shear.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## Shear cells: the steady state (Secs. 4.3.2–4.3.5)\n\n\
         Means over the steady window ± their standard error from {} block means. \
         (F₁ − F₂)/Z and (I₁ − I₂)/tr I are the anisotropies of the fabric and inertia tensors \
         whatever their principal axes; F_yy − F_xx and (I_yy − I_xx)/tr I the thesis's \
         deviators of Figs. 4.16 and 4.23.\n\n\
         | run | shape | γ end | F_s/F_n | e | Z | F_yy − F_xx | (F₁ − F₂)/Z | (I_yy − I_xx)/tr I | \
         (I₁ − I₂)/tr I | θ_F | θ_I | θ_σ | ⟨Θ⟩ end (rad) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        super::models::BLOCKS
    );
    let deg = |x: Option<f64>| x.map_or("–".into(), |t| format!("{t:.0}°"));
    for r in &s.shear {
        let _ = writeln!(
            md,
            "| {} | {} | {:.2} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.run,
            r.shape,
            r.strain_end,
            steady(&r.force_ratio, 3),
            steady(&r.e, 4),
            steady(&r.z, 2),
            steady(&r.fabric, 3),
            steady(&r.fabric_anisotropy, 3),
            steady(&r.inertia, 3),
            steady(&r.inertia_anisotropy, 3),
            deg(r.theta_f),
            deg(r.theta_i),
            deg(r.theta_sigma),
            r.rotation_end.map_or("–".into(), |x| format!("{x:.2}")),
        );
    }
    let studies = studies(s);
    if !studies.is_empty() {
        let _ = write!(md, "\n{studies}");
    }
    let _ = writeln!(
        md,
        "\nWhere each series settles (γ; every later bin of {} within {} of its change from the \
         first bin to its final level, or within twice the final samples' sd; \"> γ\": still drifting \
         at the end), the rotation profile between the first \
         steady snapshot and the last, and the half-turn peaks of the last rotation PDF (the amplitude of its period-π part over \
         |Θ| ≥ π relative to its average over one π: 0 for a PDF smooth on the scale of π) with \
         the fraction of grains turned beyond π:\n\n\
         | run | shape | F_s/F_n | e | Z | F_yy − F_xx | (I_yy − I_xx)/tr I | peak layer rotation \
         (rad per unit γ) | zone width / h | half-turn peaks | beyond π |\n\
         |---|---|---|---|---|---|---|---|---|---|---|",
        super::models::SETTLE_BIN,
        super::models::SETTLED
    );
    for r in &s.shear {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.run,
            r.shape,
            settled(&r.force_ratio, r.strain_end),
            settled(&r.e, r.strain_end),
            settled(&r.z, r.strain_end),
            settled(&r.fabric, r.strain_end),
            settled(&r.inertia, r.strain_end),
            r.profile
                .as_ref()
                .map_or("–".into(), |p| format!("{:.3}", p.peak)),
            r.profile
                .as_ref()
                .map_or("–".into(), |p| format!("{:.2}", p.width)),
            r.half_turns.map_or("–".into(), |c| format!("{c:.2}")),
            r.beyond_half_turn
                .map_or("–".into(), |b| format!("{:.0} %", 100.0 * b)),
        );
    }
    let layered: Vec<_> = s
        .shear
        .iter()
        .filter_map(|r| Some((r, r.layers.as_ref()?)))
        .collect();
    if !layered.is_empty() {
        let layers = super::data::ORIENTATION_LAYERS as usize;
        let _ = writeln!(
            md,
            "\nθ_I of the free grains layer by layer in each cell's last state ({layers} layers of \
             equal height, bottom first; the grains of the driven rows left out), and over the \
             middle half of the height:\n\n| run | shape | step | {} | middle half |\n|---|---|---|{}---|",
            (1..=layers)
                .map(|k| format!("layer {k}"))
                .collect::<Vec<_>>()
                .join(" | "),
            "---|".repeat(layers)
        );
        for (r, l) in layered {
            let cells: Vec<String> = l
                .profile
                .iter()
                .map(|(t, n)| t.map_or("–".into(), |t| format!("{t:.0}° ({n})")))
                .collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} |",
                r.run,
                r.shape,
                l.step,
                cells.join(" | "),
                l.middle.map_or("–".into(), |t| format!("{t:.0}°"))
            );
        }
    }
    let _ = writeln!(md);
}
