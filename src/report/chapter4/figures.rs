//! The figures of `polydem report chapter4`, drawn with the project's own charts on the
//! thesis's axes (Figs. 4.2–4.3, 4.11, 4.13, 4.18, 4.20, 4.22–4.24).

use super::data::ShapeRun;
use super::models::{self, Steady};
use super::{Report, Summary};
use crate::plot::{Chart, Colour, Legend, Series};
use crate::store::PackingSample;
use std::collections::BTreeMap;
use std::path::Path;

use crate::report::chart;

/// Markers of the compressed states' `f` against λ, one series per protocol and axis.
fn by_shape(s: &Summary, f: impl Fn(&super::Compressed) -> Option<f64>) -> Vec<Series> {
    // Isotropic samples start the line of every axis of their protocol that has samples.
    let mut groups: BTreeMap<String, Vec<(f64, f64)>> = BTreeMap::new();
    for c in s.compressed.iter().filter(|c| !c.axis.is_empty()) {
        if let Some(v) = f(c) {
            groups
                .entry(format!("{} {}", c.protocol, c.axis))
                .or_default()
                .push((c.lambda, v));
        }
    }
    for c in s.compressed.iter().filter(|c| c.axis.is_empty()) {
        let Some(v) = f(c) else { continue };
        let mut placed = false;
        for (label, points) in groups.iter_mut() {
            if label.starts_with(&format!("{} ", c.protocol)) {
                points.insert(0, (c.lambda, v));
                placed = true;
            }
        }
        if !placed {
            groups.insert(format!("{} λ = 1", c.protocol), vec![(c.lambda, v)]);
        }
    }
    groups
        .into_iter()
        .enumerate()
        .map(|(k, (label, points))| Series::markers(label, points).coloured(Colour::Palette(k)))
        .collect()
}

/// One line per run of `f` against the shear strain.
fn evolution(runs: &[&ShapeRun], f: impl Fn(&PackingSample) -> Option<f64> + Copy) -> Vec<Series> {
    runs.iter()
        .enumerate()
        .map(|(k, r)| Series::line(r.shape(), r.series(f)).coloured(Colour::Palette(k)))
        .collect()
}

/// Markers of the shear cells' steady `f` against λ (grains stretched across the shear).
fn steady_against_lambda(
    s: &Summary,
    f: impl Fn(&models::ShearState) -> Option<f64>,
) -> Vec<Series> {
    let points: Vec<(f64, f64)> = s
        .shear
        .iter()
        .filter(|r| s.lambda_study.contains(&r.run))
        .filter(|r| !r.random && (r.axis == "V" || r.lambda <= 1.0))
        .filter_map(|r| Some((r.lambda, f(r)?)))
        .collect();
    vec![Series::markers("V and λ = 1, steady mean", points)]
}

fn mean(x: &Option<Steady>) -> Option<f64> {
    x.map(|s| s.mean)
}

/// Write every figure the runs allow into `out`; returns (file, caption) in page order.
pub fn write_all(report: &Report, out: &Path) -> anyhow::Result<Vec<(String, String)>> {
    let s = &report.summary;
    let mut figures: Vec<(&str, String, Vec<Chart>)> = Vec::new();
    if !s.compressed.is_empty() {
        let mut voids = by_shape(s, |c| Some(c.e.mean));
        let lambdas = s.compressed.iter().map(|c| c.lambda);
        let (lo, hi) = lambdas.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), l| {
            (a.min(l), b.max(l))
        });
        for (name, line) in [("e_min", s.e_min), ("e_max", s.e_max)] {
            if let Some(l) = line {
                voids.push(
                    Series::dashed(
                        format!("{name} = {:.3} + {:.4} λ", l.intercept, l.slope),
                        vec![(lo, l.at(lo)), (hi, l.at(hi))],
                    )
                    .coloured(Colour::Black),
                );
            }
        }
        figures.push((
            "fig4-2-density-coordination",
            "e_min (dense) and e_max (loose) against λ with their straight lines, and Z, after \
             isotropic compression (Fig. 4.2)"
                .into(),
            vec![
                chart(
                    "limit void ratios",
                    "aspect ratio λ",
                    "void ratio e",
                    Legend::UpperLeft,
                    voids,
                ),
                chart(
                    "coordination number",
                    "aspect ratio λ",
                    "Z",
                    Legend::LowerRight,
                    by_shape(s, |c| c.z.map(|z| z.mean)),
                ),
            ],
        ));
        figures.push((
            "fig4-3-initial-anisotropy",
            "the deviatoric fabric F₁₁ − F₂₂ and orientation (I₁₁ − I₂₂)/tr I after isotropic \
             compression, V and H samples (Fig. 4.3)"
                .into(),
            vec![
                chart(
                    "fabric",
                    "aspect ratio λ",
                    "F₁₁ − F₂₂",
                    Legend::UpperLeft,
                    by_shape(s, |c| c.fabric.map(|f| f.mean)),
                ),
                chart(
                    "particle orientation",
                    "aspect ratio λ",
                    "(I₁₁ − I₂₂)/tr I",
                    Legend::UpperLeft,
                    by_shape(s, |c| c.inertia.map(|f| f.mean)),
                ),
            ],
        ));
    }
    let tests: Vec<&ShapeRun> = report
        .runs
        .iter()
        .filter(|r| r.run.kind.as_deref() == Some("biaxial") && !r.rows.is_empty())
        .collect();
    if tests.iter().any(|r| r.run.lambda.unwrap_or(1.0) > 1.0) {
        let label = |r: &ShapeRun| {
            format!(
                "{}, {}",
                r.shape(),
                r.run.protocol.as_deref().unwrap_or("dense")
            )
        };
        let lines = |f: fn(&PackingSample) -> Option<f64>| -> Vec<Series> {
            tests
                .iter()
                .enumerate()
                .map(|(k, r)| Series::line(label(r), r.series(f)).coloured(Colour::Palette(k)))
                .collect()
        };
        figures.push((
            "fig4-4-biaxial",
            "sin φ and e against the axial strain ε₁ in biaxial compression, λ = 1 and \
             stretched grains along (V) and across (H) the load (Fig. 4.4)"
                .into(),
            vec![
                chart(
                    "deviator stress",
                    "axial strain ε₁",
                    "sin φ",
                    Legend::LowerRight,
                    lines(|r| r.sin_phi),
                ),
                chart(
                    "void ratio",
                    "axial strain ε₁",
                    "e",
                    Legend::LowerRight,
                    lines(|r| r.void_ratio),
                ),
            ],
        ));
        figures.push((
            "fig4-7-biaxial-directions",
            "the long axes' direction θ_I and the fabric's θ_F against ε₁ in biaxial compression \
             (Fig. 4.7)"
                .into(),
            vec![
                chart(
                    "orientation",
                    "axial strain ε₁",
                    "θ_I (°)",
                    Legend::UpperRight,
                    lines(|r| r.inertia_angle),
                ),
                chart(
                    "fabric",
                    "axial strain ε₁",
                    "θ_F (°)",
                    Legend::UpperRight,
                    lines(models::thesis_fabric_angle),
                ),
            ],
        ));
    }
    let cells: Vec<&ShapeRun> = report
        .runs
        .iter()
        .filter(|r| r.run.kind.as_deref() == Some("shear_cell") && !r.rows.is_empty())
        .collect();
    if !cells.is_empty() {
        let v: Vec<&ShapeRun> = cells
            .iter()
            .copied()
            .filter(|r| s.lambda_study.contains(&r.run.run_id))
            .filter(|r| {
                r.run.random_rotation != Some(true)
                    && (r.run.axis.as_deref() != Some("H") || r.run.lambda.unwrap_or(1.0) <= 1.0)
            })
            .collect();
        figures.push((
            "fig4-11-force-void-ratio",
            "F_s/F_n and e against γ, grains stretched across the shear (Fig. 4.11)".into(),
            vec![
                chart(
                    "shear force",
                    "shear strain γ",
                    "F_s/F_n",
                    Legend::LowerRight,
                    evolution(&v, models::force_ratio),
                ),
                chart(
                    "void ratio",
                    "shear strain γ",
                    "e",
                    Legend::LowerRight,
                    evolution(&v, |r| r.void_ratio),
                ),
            ],
        ));
        let orientations: Vec<&ShapeRun> = cells
            .iter()
            .copied()
            .filter(|r| s.orientation_study.contains(&r.run.run_id))
            .collect();
        if orientations.len() >= 2 {
            figures.push((
                "fig4-13-initial-orientation",
                "F_s/F_n and e against γ for the initial orientations of one λ (Fig. 4.13)".into(),
                vec![
                    chart(
                        "shear force",
                        "shear strain γ",
                        "F_s/F_n",
                        Legend::LowerRight,
                        evolution(&orientations, models::force_ratio),
                    ),
                    chart(
                        "void ratio",
                        "shear strain γ",
                        "e",
                        Legend::LowerRight,
                        evolution(&orientations, |r| r.void_ratio),
                    ),
                ],
            ));
        }
        let mut directions: Vec<&ShapeRun> = cells
            .iter()
            .copied()
            .filter(|r| r.run.lambda.unwrap_or(1.0) <= 1.0)
            .filter(|r| s.lambda_study.contains(&r.run.run_id))
            .take(1)
            .collect();
        directions.extend(
            orientations
                .iter()
                .copied()
                .filter(|r| r.run.random_rotation != Some(true)),
        );
        figures.push((
            "fig4-18-directions",
            "the major principal directions θ_F of the fabric, θ_I of the particles' long axes \
             and θ_σ of the stress against γ (Fig. 4.18)"
                .into(),
            vec![
                chart(
                    "fabric",
                    "shear strain γ",
                    "θ_F (°)",
                    Legend::UpperRight,
                    evolution(&directions, models::thesis_fabric_angle),
                ),
                chart(
                    "orientation",
                    "shear strain γ",
                    "θ_I (°)",
                    Legend::UpperRight,
                    evolution(&directions, |r| r.inertia_angle),
                ),
                chart(
                    "stress",
                    "shear strain γ",
                    "θ_σ (°)",
                    Legend::UpperRight,
                    evolution(&directions, |r| r.stress_angle),
                ),
            ],
        ));
        let profiles: Vec<Series> = s
            .shear
            .iter()
            .filter(|r| !r.random && s.lambda_study.contains(&r.run))
            .filter_map(|r| Some((r, r.profile.as_ref()?)))
            .enumerate()
            .map(|(k, (r, p))| {
                Series::line(
                    format!("{} (γ = {}–{})", r.shape, p.strains.0, p.strains.1),
                    p.layers.clone(),
                )
                .coloured(Colour::Palette(k))
            })
            .collect();
        figures.push((
            "fig4-20-rotation-profile",
            "rotation per unit strain in the steady state in layers across the cell's height \
             (Fig. 4.20)"
                .into(),
            vec![chart(
                "rotation profile",
                "relative height y/h",
                "rotation per unit γ (rad)",
                Legend::LowerRight,
                profiles,
            )],
        ));
        let pdfs: Vec<Series> = directions
            .iter()
            .enumerate()
            .filter_map(|(k, r)| {
                let last = r.rotation_pdf.iter().map(|b| b.step).max()?;
                let points: Vec<(f64, f64)> = r
                    .rotation_pdf
                    .iter()
                    .filter(|b| b.step == last)
                    .map(|b| (0.5 * (b.lo + b.hi) / std::f64::consts::PI, b.value))
                    .collect();
                let strain = r
                    .rotation_pdf
                    .iter()
                    .find(|b| b.step == last)
                    .and_then(|b| b.strain)
                    .unwrap_or(f64::NAN);
                Some(
                    Series::line(format!("{} (γ = {strain})", r.shape()), points)
                        .coloured(Colour::Palette(k)),
                )
            })
            .collect();
        figures.push((
            "fig4-22-rotation-pdf",
            "the PDF of the rotation accumulated since the start, in half turns Θ/π (Fig. 4.22)"
                .into(),
            vec![chart(
                "rotation PDF",
                "accumulated rotation Θ/π",
                "probability density (1/rad)",
                Legend::UpperLeft,
                pdfs,
            )],
        ));
        figures.push((
            "fig4-23-critical-state",
            "the steady F_s/F_n, e and Z against λ (Fig. 4.23a–c)".into(),
            vec![
                chart(
                    "strength",
                    "aspect ratio λ",
                    "F_s/F_n",
                    Legend::LowerRight,
                    steady_against_lambda(s, |r| mean(&r.force_ratio)),
                ),
                chart(
                    "void ratio",
                    "aspect ratio λ",
                    "e",
                    Legend::LowerRight,
                    steady_against_lambda(s, |r| mean(&r.e)),
                ),
                chart(
                    "coordination",
                    "aspect ratio λ",
                    "Z",
                    Legend::LowerRight,
                    steady_against_lambda(s, |r| mean(&r.z)),
                ),
            ],
        ));
        figures.push((
            "fig4-23-anisotropy-rotation",
            "the steady fabric and orientation anisotropies and |⟨Θ⟩| at the end against λ \
             (Fig. 4.23d–f)"
                .into(),
            vec![
                chart(
                    "fabric",
                    "aspect ratio λ",
                    "(F₁ − F₂)/Z",
                    Legend::LowerRight,
                    steady_against_lambda(s, |r| mean(&r.fabric_anisotropy)),
                ),
                chart(
                    "orientation",
                    "aspect ratio λ",
                    "(I₁ − I₂)/tr I",
                    Legend::LowerRight,
                    steady_against_lambda(s, |r| mean(&r.inertia_anisotropy)),
                ),
                chart(
                    "rotation",
                    "aspect ratio λ",
                    "|⟨Θ⟩| (rad)",
                    Legend::UpperRight,
                    steady_against_lambda(s, |r| r.rotation_end.map(f64::abs)),
                ),
            ],
        ));
        figures.push((
            "fig4-24-evolution",
            "the fabric and orientation anisotropies against γ, grains stretched across the \
             shear (Fig. 4.24)"
                .into(),
            vec![
                chart(
                    "fabric",
                    "shear strain γ",
                    "(F₁ − F₂)/Z",
                    Legend::LowerRight,
                    evolution(&v, models::fabric_anisotropy),
                ),
                chart(
                    "orientation",
                    "shear strain γ",
                    "(I₁ − I₂)/tr I",
                    Legend::LowerRight,
                    evolution(&v, models::inertia_anisotropy),
                ),
            ],
        ));
    }
    let mut done = Vec::new();
    for (name, caption, mut charts) in figures {
        // A panel whose quantity the runs did not record is left out, not drawn empty.
        charts.retain(|c| c.series.iter().any(|s| !s.points.is_empty()));
        if charts.is_empty() {
            continue;
        }
        let file = format!("{name}.png");
        let width = 600 * charts.len() as u32;
        crate::plot::write_chart(&charts, (width, 440), &out.join(&file))?;
        done.push((file, caption));
    }
    Ok(done)
}
