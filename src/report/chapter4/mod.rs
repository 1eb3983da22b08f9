//! `polydem report chapter4`: the thesis's Chapter 4 (particle shape and induced anisotropy)
//! computed from a database's isotropic compressions, biaxial tests and shear cells and written as one
//! markdown page with its figures, each of the thesis's conclusions stated as a check that
//! passes or fails on the runs.
//!
//! - **Isotropic compression** (Sec. 4.1, Figs. 4.2–4.3): e_min (dense) and e_max (loose)
//!   against λ with their straight lines, Z against λ and its saturation near λ = 3, the stretch
//!   axis's effect on density (none) and on the fabric and orientation (it controls them).
//! - **Biaxial tests** (Sec. 4.2, Figs. 4.4–4.8), when the selection has one of stretched
//!   grains: the late dilation of stretched samples against isotropic ones, the peak of H
//!   against V, the reorientation of V grains and the fabric induced before the peak.
//! - **Shear cell** (Sec. 4.3): each run's steady state over γ ≥ `from` (F_s/F_n, e, Z, the
//!   fabric and inertia anisotropies, θ_F, θ_I, θ_σ, ⟨Θ⟩), the strain at which fabric and
//!   orientation settle, the rotation profile with the shear-zone width and the rotation PDF;
//!   the seven trends in λ of Sec. 4.3.5 over the runs stretched across the shear (V), and the
//!   independence of the steady state from the initial orientation at one λ (Sec. 4.3.2.2).

pub mod data;
pub mod figures;
pub mod models;
mod page;

pub use page::write;

use data::ShapeRun;
use models::{axial_distance, rank_correlation, BiaxialState, Relaxed, ShearState, Stat};
use serde::Serialize;
use std::collections::BTreeMap;

/// The default start of the steady window of a shear cell (γ): where F_s/F_n and e have
/// saturated in the 24 × 12 cell of `jobs/shape-shear-cell-lambda.toml`.
pub const STEADY_FROM: f64 = 2.0;
/// A trend in λ holds when the rank correlation of the values with λ is at least this (for five
/// λ, one swap of neighbours gives 0.9).
pub const TREND: f64 = 0.8;
/// A difference is "none" when it is below this fraction of the effect of λ on the same
/// quantity (the range of its means over λ).
pub const NO_EFFECT: f64 = 0.25;

/// The report of a selection of runs.
pub struct Report {
    /// The runs.
    pub runs: Vec<ShapeRun>,
    /// The start of the shear cells' steady window (γ).
    pub from: f64,
    /// The page's numbers.
    pub summary: Summary,
}

/// One shape of one protocol after isotropic compression, over its seeds (Figs. 4.2–4.3).
#[derive(Debug, Clone, Serialize)]
pub struct Compressed {
    /// `dense` or `loose`.
    pub protocol: String,
    /// λ.
    pub lambda: f64,
    /// "V", "H" (and "VR", "HR" for grains turned at random); "" for λ = 1.
    pub axis: String,
    /// e.
    pub e: Stat,
    /// Z.
    pub z: Option<Stat>,
    /// F₁₁ − F₂₂.
    pub fabric: Option<Stat>,
    /// (I₁₁ − I₂₂)/tr I.
    pub inertia: Option<Stat>,
    /// θ_I over the seeds (axial mean, degrees).
    pub theta_i: Option<f64>,
}

/// A straight line e = a + b λ (Fig. 4.2a).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Line {
    /// b.
    pub slope: f64,
    /// Its standard error.
    pub slope_se: f64,
    /// a.
    pub intercept: f64,
    /// Points fitted.
    pub points: usize,
}

impl Line {
    /// The least-squares line through (λ, value); `None` with fewer than three points.
    pub fn fit(points: &[(f64, f64)]) -> Option<Self> {
        let (x, y): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
        let (slope, slope_se, intercept, _) = crate::analysis::power_law::least_squares(&x, &y)?;
        Some(Self {
            slope,
            slope_se,
            intercept,
            points: points.len(),
        })
    }

    /// The line's value at λ.
    pub fn at(&self, lambda: f64) -> f64 {
        self.intercept + self.slope * lambda
    }
}

pub use crate::report::Check;

/// The page's numbers.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Runs selected.
    pub runs: usize,
    /// Grains of the selected runs (the distinct N).
    pub grains: Vec<i64>,
    /// Wall seconds of the runs' timed attempts.
    pub wall_seconds: f64,
    /// Relaxed isotropic compressions, by protocol, λ and axis.
    pub compressed: Vec<Compressed>,
    /// e_min against λ (dense, every axis).
    pub e_min: Option<Line>,
    /// e_max against λ (loose, every axis).
    pub e_max: Option<Line>,
    /// Each biaxial test (Sec. 4.2).
    pub biaxial: Vec<BiaxialState>,
    /// Each shear cell's steady state.
    pub shear: Vec<ShearState>,
    /// The shear cells of the study in λ (Sec. 4.3.5): those sheared to the strain with the
    /// most λ ([`lambda_study`]).
    pub lambda_study: Vec<i64>,
    /// The shear cells of the study of initial orientations (Sec. 4.3.2.2): those of one λ and
    /// one strain with the most orientations ([`orientation_study`]).
    pub orientation_study: Vec<i64>,
    /// The checks of Sec. 4.1 and Sec. 4.3 in the thesis's order.
    pub checks: Vec<Check>,
    /// Selected runs without samples to analyse, with their status (failed or not yet run).
    pub empty: Vec<(i64, String)>,
    /// Runs whose fabric is of the contact normals (recorded before the contact-vector fabric
    /// of the thesis's l^c): their F₁₁ − F₂₂ and θ_F are not the thesis's for elongated grains.
    pub normal_fabric_runs: Vec<i64>,
}

/// The report of `runs`, shear cells judged over γ ≥ `from`.
pub fn analyse(runs: Vec<ShapeRun>, from: f64) -> Report {
    let compressed = compressions(&runs);
    let dense_points = points(&runs, "dense");
    let loose_points = points(&runs, "loose");
    let e_min = Line::fit(&dense_points);
    let e_max = Line::fit(&loose_points);
    let shear: Vec<ShearState> = runs
        .iter()
        .filter(|r| r.run.kind.as_deref() == Some("shear_cell") && !r.rows.is_empty())
        .map(|r| ShearState::of(r, from))
        .collect();
    let empty: Vec<(i64, String)> = runs
        .iter()
        .filter(|r| r.rows.is_empty())
        .map(|r| {
            (
                r.run.run_id,
                r.run.status.clone().unwrap_or_else(|| "unknown".into()),
            )
        })
        .collect();
    let biaxial: Vec<BiaxialState> = runs
        .iter()
        .filter(|r| r.run.kind.as_deref() == Some("biaxial") && !r.rows.is_empty())
        .map(BiaxialState::of)
        .collect();
    let normal_fabric_runs: Vec<i64> = runs
        .iter()
        .filter(|r| {
            r.rows.iter().any(|s| s.fabric_xx.is_some())
                && r.rows.iter().all(|s| s.fabric_l_xx.is_none())
        })
        .map(|r| r.run.run_id)
        .collect();
    let compressions_of_normals = runs.iter().any(|r| {
        r.run.kind.as_deref() == Some("prepare") && normal_fabric_runs.contains(&r.run.run_id)
    });
    let mut checks = compression_checks(&compressed, e_min, e_max, compressions_of_normals);
    checks.extend(biaxial_checks(&biaxial));
    let lambda_cells = lambda_study(&shear);
    let orientation_cells = orientation_study(&shear);
    checks.extend(shear_checks(&shear, &lambda_cells, &orientation_cells));
    let mut grains: Vec<i64> = runs.iter().filter_map(|r| r.run.grains).collect();
    grains.sort_unstable();
    grains.dedup();
    let summary = Summary {
        empty,
        normal_fabric_runs,
        runs: runs.len(),
        grains,
        wall_seconds: runs.iter().filter_map(|r| r.wall_seconds).sum(),
        compressed,
        e_min,
        e_max,
        biaxial,
        shear,
        lambda_study: lambda_cells,
        orientation_study: orientation_cells,
        checks,
    };
    Report {
        runs,
        from,
        summary,
    }
}

/// The relaxed compressions of one protocol as (λ, e), isotropic samples once per seed (a
/// λ = 1 sample is the same whichever way it was "stretched").
fn points(runs: &[ShapeRun], protocol: &str) -> Vec<(f64, f64)> {
    relaxed(runs)
        .into_iter()
        .filter(|(r, _)| r.run.protocol.as_deref() == Some(protocol))
        .map(|(r, s)| (r.run.lambda.unwrap_or(1.0), s.e))
        .collect()
}

/// Every relaxed isotropic compression, λ = 1 samples once per (protocol, seed).
fn relaxed(runs: &[ShapeRun]) -> Vec<(&ShapeRun, Relaxed)> {
    let mut seen = std::collections::BTreeSet::new();
    runs.iter()
        .filter(|r| r.run.kind.as_deref() == Some("prepare"))
        .filter(|r| {
            r.run.lambda.unwrap_or(1.0) > 1.0 || seen.insert((r.run.protocol.clone(), r.run.seed))
        })
        .filter_map(|r| Some((r, Relaxed::of(r)?)))
        .collect()
}

fn compressions(runs: &[ShapeRun]) -> Vec<Compressed> {
    let mut groups: BTreeMap<(String, u64, String), Vec<Relaxed>> = BTreeMap::new();
    for (run, state) in relaxed(runs) {
        let lambda = run.run.lambda.unwrap_or(1.0);
        groups
            .entry((
                run.run.protocol.clone().unwrap_or_else(|| "dense".into()),
                lambda.to_bits(),
                run.axis_label(),
            ))
            .or_default()
            .push(state);
    }
    groups
        .into_iter()
        .filter_map(|((protocol, lambda, axis), states)| {
            let stat = |f: fn(&Relaxed) -> Option<f64>| {
                Stat::of(&states.iter().filter_map(f).collect::<Vec<_>>())
            };
            Some(Compressed {
                protocol,
                lambda: f64::from_bits(lambda),
                axis,
                e: stat(|s| Some(s.e))?,
                z: stat(|s| s.z),
                fabric: stat(|s| s.fabric),
                inertia: stat(|s| s.inertia),
                theta_i: models::axial_mean(
                    &states.iter().filter_map(|s| s.theta_i).collect::<Vec<_>>(),
                ),
            })
        })
        .collect()
}

/// Means over axes of one protocol's compressed value `f`, by λ.
fn by_lambda(
    compressed: &[Compressed],
    protocol: &str,
    f: impl Fn(&Compressed) -> Option<f64>,
) -> Vec<(f64, f64)> {
    let mut by: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for c in compressed.iter().filter(|c| c.protocol == protocol) {
        if let Some(v) = f(c) {
            by.entry(c.lambda.to_bits()).or_default().push(v);
        }
    }
    by.into_iter()
        .map(|(l, v)| (f64::from_bits(l), v.iter().sum::<f64>() / v.len() as f64))
        .collect()
}

fn value_at(points: &[(f64, f64)], lambda: f64) -> Option<f64> {
    points
        .iter()
        .find(|p| (p.0 - lambda).abs() < 1e-9)
        .map(|p| p.1)
}

fn range(points: &[(f64, f64)]) -> f64 {
    let max = points.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let min = points.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    max - min
}

fn listing(points: &[(f64, f64)], digits: usize) -> String {
    points
        .iter()
        .map(|(l, v)| format!("{l}: {v:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn compression_checks(
    c: &[Compressed],
    e_min: Option<Line>,
    e_max: Option<Line>,
    normals: bool,
) -> Vec<Check> {
    let mut checks = Vec::new();
    let line = |l: Option<Line>| {
        l.map_or("no line (fewer than 3 relaxed samples)".into(), |l| {
            format!(
                "{:.3} + ({:.4} ± {:.4}) λ",
                l.intercept, l.slope, l.slope_se
            )
        })
    };
    checks.push(Check {
        source: "Sec. 4.1, Fig. 4.2a",
        thesis: "e increases with λ, e_min and e_max both on straight lines",
        measured: format!("e_min = {}; e_max = {}", line(e_min), line(e_max)),
        rule: "both slopes positive by more than two standard errors".into(),
        why: None,
        pass: match (e_min, e_max) {
            (Some(a), Some(b)) => Some(a.slope > 2.0 * a.slope_se && b.slope > 2.0 * b.slope_se),
            _ => None,
        },
    });
    let dense_e = by_lambda(c, "dense", |c| Some(c.e.mean));
    let loose_e = by_lambda(c, "loose", |c| Some(c.e.mean));
    let gap: Vec<(f64, f64)> = dense_e
        .iter()
        .filter_map(|&(l, d)| Some((l, value_at(&loose_e, l)? - d)))
        .collect();
    let gap_line = Line::fit(&gap);
    checks.push(Check {
        source: "Sec. 4.1, Fig. 4.2a",
        thesis: "the difference e_max − e_min increases with λ",
        measured: format!("e_max − e_min by λ: {}", listing(&gap, 3)),
        rule: "its straight line in λ rises".into(),
        why: None,
        pass: gap_line.map(|l| l.slope > 0.0),
    });
    let z = by_lambda(c, "dense", |c| c.z.map(|z| z.mean));
    let (z1, z3, z4) = (value_at(&z, 1.0), value_at(&z, 3.0), value_at(&z, 4.0));
    checks.push(Check {
        source: "Sec. 4.1, Fig. 4.2b",
        thesis: "Z increases with λ and saturates around λ = 3",
        measured: format!("dense Z by λ: {}", listing(&z, 2)),
        rule: "Z(3) > Z(1), and Z's slope from λ = 3 to 4 below half its mean slope from 1 to 3"
            .into(),
        why: None,
        pass: match (z1, z3, z4) {
            (Some(z1), Some(z3), Some(z4)) => Some(z3 > z1 && (z4 - z3) < 0.5 * (z3 - z1) / 2.0),
            _ => None,
        },
    });
    let mut worst_e: Option<(f64, String)> = None;
    let mut worst_z: Option<(f64, String)> = None;
    for h in c.iter().filter(|c| c.axis == "H") {
        let Some(v) = c
            .iter()
            .find(|v| v.axis == "V" && v.protocol == h.protocol && v.lambda == h.lambda)
        else {
            continue;
        };
        let label = format!("{} λ = {}", h.protocol, h.lambda);
        let de = (h.e.mean - v.e.mean).abs();
        if worst_e.as_ref().is_none_or(|w| de > w.0) {
            worst_e = Some((de, label.clone()));
        }
        if let (Some(zh), Some(zv)) = (h.z, v.z) {
            let dz = (zh.mean - zv.mean).abs();
            if worst_z.as_ref().is_none_or(|w| dz > w.0) {
                worst_z = Some((dz, label));
            }
        }
    }
    let effect_e = range(&dense_e).max(range(&loose_e));
    let effect_z = range(&z);
    checks.push(Check {
        source: "Sec. 4.1, Fig. 4.2",
        thesis: "the stretch axis (H or V) has no influence on density and Z",
        measured: match (&worst_e, &worst_z) {
            (Some(e), Some(z)) => format!(
                "largest |e_H − e_V| = {:.3} ({}), of an effect of λ of {:.3}; largest \
                 |Z_H − Z_V| = {:.2} ({}), of {:.2}",
                e.0, e.1, effect_e, z.0, z.1, effect_z
            ),
            _ => "no H and V samples of one λ and protocol".into(),
        },
        rule: format!(
            "every H–V difference below {NO_EFFECT} of the effect of λ on the same quantity"
        ),
        why: None,
        pass: match (&worst_e, &worst_z) {
            (Some(e), Some(z)) => Some(e.0 < NO_EFFECT * effect_e && z.0 < NO_EFFECT * effect_z),
            _ => None,
        },
    });
    let stretched: Vec<&Compressed> = c
        .iter()
        .filter(|c| c.lambda > 1.0 && (c.axis == "V" || c.axis == "H"))
        .collect();
    let follows = |c: &Compressed| -> Option<bool> {
        let along = if c.axis == "V" { 90.0 } else { 0.0 };
        let sign = if c.axis == "V" { 1.0 } else { -1.0 };
        Some(c.fabric?.mean * sign > 0.0 && axial_distance(c.theta_i?, along) < 45.0)
    };
    let verdicts: Vec<Option<bool>> = stretched.iter().map(|c| follows(c)).collect();
    checks.push(Check {
        source: "Sec. 4.1, Fig. 4.3",
        thesis: "the stretch axis controls the fabric and the particles' orientation, \
                 dense or loose: V samples have F₁₁ > F₂₂ and long axes vertical, H the opposite",
        measured: stretched
            .iter()
            .map(|c| {
                format!(
                    "{} {}{}: F₁₁ − F₂₂ = {}, θ_I = {}",
                    c.protocol,
                    c.lambda,
                    c.axis,
                    c.fabric.map_or("–".into(), |f| format!("{:.3}", f.mean)),
                    c.theta_i.map_or("–".into(), |t| format!("{t:.0}°"))
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        rule: "every stretched sample's F₁₁ − F₂₂ has the sign of its axis and θ_I lies within \
               45° of it"
            .into(),
        why: normals.then(|| {
            "some samples were recorded before the contact-vector fabric: their F₁₁ − F₂₂ sums \
             the contact normals n̂, which stand across a stretched grain's long sides (V \
             samples then have F₁₁ < F₂₂), not the thesis's centre-to-contact vectors l^c \
             (Fig. 2.9a)"
                .to_string()
        }),
        pass: (!verdicts.is_empty() && verdicts.iter().all(Option::is_some))
            .then(|| verdicts.iter().all(|v| *v == Some(true))),
    });
    let v_fabric: Vec<(f64, f64)> = c
        .iter()
        .filter(|c| c.axis == "V" || c.axis.is_empty())
        .filter_map(|c| Some((c.lambda, c.fabric?.mean.abs())))
        .collect();
    let rho = rank_correlation(&v_fabric);
    checks.push(Check {
        source: "Sec. 4.1, Fig. 4.3a",
        thesis: "from close to zero at λ = 1 the fabric anisotropy increases with λ",
        measured: format!(
            "|F₁₁ − F₂₂| of V samples (both protocols) against λ: rank correlation {}",
            rho.map_or("–".into(), |r| format!("{r:.2}"))
        ),
        rule: format!("rank correlation ≥ {TREND}"),
        why: None,
        pass: rho.map(|r| r >= TREND),
    });
    checks
}

/// Sec. 4.2 on the biaxial tests at the p₀ of the first test of stretched grains (none without
/// one), each stretched sample against the isotropic sample of its protocol.
fn biaxial_checks(all: &[BiaxialState]) -> Vec<Check> {
    let Some(p0) = all.iter().find(|b| b.lambda > 1.0).and_then(|b| b.p0) else {
        return Vec::new();
    };
    let tests: Vec<&BiaxialState> = all
        .iter()
        .filter(|b| b.p0.is_some_and(|p| (p / p0 - 1.0).abs() < 0.02))
        .collect();
    let iso = |protocol: &str| {
        tests
            .iter()
            .find(|b| b.lambda <= 1.0 && b.protocol == protocol)
            .copied()
    };
    let stretched = |protocol: &'static str| {
        tests
            .iter()
            .filter(move |b| b.lambda > 1.0 && b.protocol == protocol)
            .copied()
    };
    let p0_label = format!("σ₂ = {} kN/m", crate::report::num(p0 * 1e-3));
    let mut checks = Vec::new();
    let mut lines = Vec::new();
    let mut verdicts = Vec::new();
    for protocol in ["dense", "loose"] {
        let Some(i) = iso(protocol) else { continue };
        let Some(di) = i.late_dilation else { continue };
        for b in stretched(protocol) {
            let Some(db) = b.late_dilation else { continue };
            lines.push(format!(
                "{protocol} {}: {db:.3} against λ = 1: {di:.3}",
                b.shape
            ));
            verdicts.push(db > di.max(0.0));
        }
    }
    checks.push(Check {
        source: "Sec. 4.2, Fig. 4.4b",
        thesis: "isotropic samples reach a stationary e; anisotropic ones keep dilating and \
                 reach no critical state in biaxial compression",
        measured: if lines.is_empty() {
            "no stretched and isotropic test of one protocol".into()
        } else {
            format!(
                "de/dε₁ over the last {} of strain, {p0_label}: {}",
                models::LATE_SPAN,
                lines.join("; ")
            )
        },
        rule: "every stretched sample's late de/dε₁ above 0 and above the isotropic sample's"
            .into(),
        why: None,
        pass: (!verdicts.is_empty()).then(|| verdicts.iter().all(|v| *v)),
    });
    let peak = |axis: &str| {
        stretched("dense")
            .find(|b| b.axis == axis)
            .and_then(|b| Some((b.lambda, b.peak?.0)))
    };
    let (h, v) = (peak("H"), peak("V"));
    checks.push(Check {
        source: "Sec. 4.2, Figs. 4.4a, 4.8a",
        thesis: "grains lying across the load (H) give a higher peak strength than grains along \
                 it (V)",
        measured: match (h, v) {
            (Some(h), Some(v)) => format!(
                "dense, λ = {}, {p0_label}: sin φ_peak H {:.3}, V {:.3}{}",
                h.0,
                h.1,
                v.1,
                iso("dense")
                    .and_then(|i| i.peak)
                    .map_or(String::new(), |p| format!(", λ = 1 {:.3}", p.0))
            ),
            _ => "no dense H and V tests".into(),
        },
        rule: "sin φ_peak(H) > sin φ_peak(V)".into(),
        why: None,
        pass: match (h, v) {
            (Some(h), Some(v)) => Some(h.1 > v.1),
            _ => None,
        },
    });
    let turned: Vec<(String, f64, f64, bool)> = stretched("dense")
        .filter_map(|b| {
            let (start, end) = b.theta_i?;
            Some(if b.axis == "V" {
                let away = axial_distance(end, 90.0) - axial_distance(start, 90.0);
                (b.shape.clone(), start, end, away > 10.0)
            } else {
                (b.shape.clone(), start, end, axial_distance(end, 0.0) < 10.0)
            })
        })
        .collect();
    checks.push(Check {
        source: "Sec. 4.2, Fig. 4.7",
        thesis: "V grains turn towards the horizontal under the load; H grains keep θ_I ≈ 180°",
        measured: turned
            .iter()
            .map(|t| format!("{}: θ_I {:.0}° → {:.0}°", t.0, t.1, t.2))
            .collect::<Vec<_>>()
            .join("; "),
        rule: "V: θ_I ends more than 10° further from the vertical than it started; H: θ_I ends \
               within 10° of the horizontal"
            .into(),
        why: None,
        pass: (!turned.is_empty()).then(|| turned.iter().all(|t| t.3)),
    });
    let induced = |b: &BiaxialState| b.fabric.map(|(a, p)| p - a);
    let i_induced = iso("dense").and_then(induced);
    let s_induced: Vec<(String, f64)> = stretched("dense")
        .filter_map(|b| Some((b.shape.clone(), induced(b)?)))
        .collect();
    checks.push(Check {
        source: "Sec. 4.2, Fig. 4.8b",
        thesis: "before the peak, anisotropic samples undergo smaller fabric changes than \
                 isotropic ones",
        measured: format!(
            "F₁₁ − F₂₂ at the peak minus at the start, dense: {}; λ = 1 {}",
            s_induced
                .iter()
                .map(|(s, d)| format!("{s} {d:.3}"))
                .collect::<Vec<_>>()
                .join(", "),
            i_induced.map_or("–".into(), |d| format!("{d:.3}"))
        ),
        rule: "every stretched sample's induced |ΔF| below the isotropic sample's".into(),
        why: None,
        pass: match i_induced {
            Some(i) if !s_induced.is_empty() => {
                Some(s_induced.iter().all(|(_, d)| d.abs() < i.abs()))
            }
            _ => None,
        },
    });
    checks
}

/// The shear cells stretched across the shear (V) or isotropic, not turned at random, as their
/// (λ, value) means over seeds.
/// The strain a shear cell reached, in tenths: the cells of one study share it.
fn reach(s: &ShearState) -> i64 {
    (10.0 * s.strain_end).round() as i64
}

/// The runs of the group of cells (by `group`) with the most distinct kinds (`kind`, `None`
/// for a cell that does not count), the group sheared further on a tie.
fn largest_study<G: Ord + Copy, K: Ord>(
    shear: &[ShearState],
    group: impl Fn(&ShearState) -> Option<G>,
    kind: impl Fn(&ShearState) -> Option<K>,
) -> Vec<i64> {
    let mut by: BTreeMap<G, (Vec<K>, Vec<i64>)> = BTreeMap::new();
    for s in shear {
        let Some(g) = group(s) else { continue };
        let entry = by.entry(g).or_default();
        entry.1.push(s.run);
        if let Some(k) = kind(s) {
            entry.0.push(k);
        }
    }
    // The last of equal maxima wins, and the groups are in ascending order of their key.
    by.into_values()
        .map(|(mut kinds, runs)| {
            kinds.sort();
            kinds.dedup();
            (kinds.len(), runs)
        })
        .filter(|(kinds, _)| *kinds > 0)
        .max_by_key(|(kinds, _)| *kinds)
        .map(|(_, runs)| runs)
        .unwrap_or_default()
}

/// The study in λ: the cells sheared to the strain at which most λ were sheared, counting
/// grains stretched across the shear (V) and isotropic ones. A database that also holds longer
/// runs of some λ (a study of orientations) keeps them out of the trends in λ, which compare
/// steady states over the same window.
pub fn lambda_study(shear: &[ShearState]) -> Vec<i64> {
    largest_study(
        shear,
        |s| Some(reach(s)),
        |s| (!s.random && (s.axis == "V" || s.lambda <= 1.0)).then_some(s.lambda.to_bits()),
    )
}

/// The study of initial orientations (Sec. 4.3.2.2): the cells of the λ > 1 and strain with the
/// most orientations (H, V, HR, VR) that reached the steady window; the longer strain on a tie.
pub fn orientation_study(shear: &[ShearState]) -> Vec<i64> {
    largest_study(
        shear,
        |s| (s.lambda > 1.0 && s.force_ratio.is_some()).then_some((reach(s), s.lambda.to_bits())),
        |s| Some(s.shape.clone()),
    )
}

fn v_trend(shear: &[ShearState], f: impl Fn(&ShearState) -> Option<f64>) -> Vec<(f64, f64)> {
    let mut by: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for s in shear
        .iter()
        .filter(|s| !s.random && (s.axis == "V" || s.lambda <= 1.0))
    {
        if let Some(v) = f(s) {
            by.entry(s.lambda.to_bits()).or_default().push(v);
        }
    }
    by.into_iter()
        .map(|(l, v)| (f64::from_bits(l), v.iter().sum::<f64>() / v.len() as f64))
        .collect()
}

fn trend_check(
    thesis: &'static str,
    figure: &'static str,
    name: &str,
    points: &[(f64, f64)],
    sign: f64,
) -> Check {
    let rho = rank_correlation(points);
    Check {
        source: figure,
        thesis,
        measured: format!(
            "{name} by λ: {}; rank correlation {}",
            listing(points, 3),
            rho.map_or("–".into(), |r| format!("{r:.2}"))
        ),
        rule: if sign > 0.0 {
            format!("rank correlation with λ ≥ {TREND}")
        } else {
            format!("rank correlation with λ ≤ −{TREND}")
        },
        why: None,
        pass: rho.map(|r| r * sign >= TREND),
    }
}

fn shear_checks(all: &[ShearState], lambda_cells: &[i64], orientation_cells: &[i64]) -> Vec<Check> {
    let pick = |ids: &[i64]| -> Vec<ShearState> {
        all.iter()
            .filter(|s| ids.contains(&s.run))
            .cloned()
            .collect()
    };
    let (study, orientations) = (pick(lambda_cells), pick(orientation_cells));
    let shear = study.as_slice();
    if shear.is_empty() {
        return Vec::new();
    }
    let mean = |s: &Option<models::Steady>| s.map(|s| s.mean);
    let mut checks = vec![
        trend_check(
            "the larger λ, the larger the strength at the critical state",
            "Sec. 4.3.5, Fig. 4.23a",
            "F_s/F_n",
            &v_trend(shear, |s| mean(&s.force_ratio)),
            1.0,
        ),
        trend_check(
            "the larger λ, the larger the void ratio at the critical state",
            "Sec. 4.3.5, Fig. 4.23b",
            "e",
            &v_trend(shear, |s| mean(&s.e)),
            1.0,
        ),
    ];
    let z = v_trend(shear, |s| mean(&s.z));
    let rising: Vec<(f64, f64)> = z.iter().copied().filter(|p| p.0 <= 2.3 + 1e-9).collect();
    let past: Vec<(f64, f64)> = z.iter().copied().filter(|p| p.0 >= 2.3 - 1e-9).collect();
    let rise = match (value_at(&z, 1.0), value_at(&z, 2.3)) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    checks.push(Check {
        source: "Sec. 4.3.5, Fig. 4.23c",
        thesis: "for λ ≤ 2.3 the larger λ, the larger Z; for λ > 2.3 Z saturates",
        measured: format!("Z by λ: {}", listing(&z, 2)),
        rule: "Z rises at every step up to λ = 2.3, and its range over λ ≥ 2.3 is below half \
               the rise from λ = 1 to 2.3"
            .into(),
        why: None,
        pass: match rise {
            Some(rise) if past.len() >= 2 => {
                Some(rising.windows(2).all(|w| w[1].1 > w[0].1) && range(&past) < 0.5 * rise)
            }
            _ => None,
        },
    });
    checks.push(trend_check(
        "the larger λ, the larger the fabric anisotropy at the critical state",
        "Sec. 4.3.5, Fig. 4.23d",
        "(F₁ − F₂)/Z",
        &v_trend(shear, |s| mean(&s.fabric_anisotropy)),
        1.0,
    ));
    checks.push(trend_check(
        "the larger λ, the larger the anisotropy of the particles' orientation",
        "Sec. 4.3.5, Fig. 4.23e",
        "(I₁ − I₂)/tr I",
        &v_trend(shear, |s| mean(&s.inertia_anisotropy)),
        1.0,
    ));
    checks.push(trend_check(
        "the larger λ, the smaller the accumulated mean rotation ⟨Θ⟩",
        "Sec. 4.3.5, Fig. 4.23f",
        "|⟨Θ⟩| at the end (rad)",
        &v_trend(shear, |s| s.rotation_end.map(f64::abs)),
        -1.0,
    ));
    let settle = |f: fn(&ShearState) -> Option<models::Steady>| {
        v_trend(shear, move |s| {
            f(s).and_then(|st| st.settled_by(s.strain_end))
        })
    };
    // The thesis's deviators, which change as the principal axes turn as well as with the
    // anisotropy: elongated grains keep turning after their anisotropy has saturated.
    let f_at = settle(|s| s.fabric);
    let i_at = settle(|s| s.inertia);
    let (rf, ri) = (rank_correlation(&f_at), rank_correlation(&i_at));
    // "> γ" where a cell of that λ was still drifting at its end.
    let marked = |f: fn(&ShearState) -> Option<models::Steady>, points: &[(f64, f64)]| {
        let drifting = v_trend(shear, move |s| {
            f(s).and_then(|st| st.settling)
                .map(|x| f64::from(matches!(x, models::Settling::Drifting { .. })))
        });
        points
            .iter()
            .map(|&(l, v)| {
                let still = drifting.iter().any(|&(dl, d)| dl == l && d > 0.0);
                format!("{l}: {}{v:.2}", if still { "> " } else { "" })
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    checks.push(Check {
        source: "Sec. 4.3.5, Fig. 4.24",
        thesis: "the larger λ, the longer the time to reach equilibrium in fabric and particle \
                 orientation",
        measured: format!(
            "γ at which F_yy − F_xx settles: {} (rank correlation {}); (I_yy − I_xx)/tr I: {} \
             ({})",
            marked(|s| s.fabric, &f_at),
            rf.map_or("–".into(), |r| format!("{r:.2}")),
            marked(|s| s.inertia, &i_at),
            ri.map_or("–".into(), |r| format!("{r:.2}")),
        ),
        rule: format!(
            "settled: every later bin of {} strain within {} of the change from the first bin \
             to the final level (the mean of the last {} of the run's bins; or twice the sd of the samples there); \
             a series whose fitted line moves by more than that over the steady window has not \
             settled and ranks at the run's end (\"> γ\"); rank correlation with λ ≥ {TREND} for both",
            models::SETTLE_BIN,
            models::SETTLED,
            models::FINAL_SPAN
        ),
        why: None,
        pass: match (rf, ri) {
            (Some(a), Some(b)) => Some(a >= TREND && b >= TREND),
            _ => None,
        },
    });
    checks.extend(orientation_checks(&orientations));
    checks.extend(elongation_checks(
        shear,
        orientations.first().map(|s| s.lambda),
    ));
    checks
}

/// Sec. 4.3.2.2–4.3.3 on the cells of one λ sheared from different initial orientations.
fn orientation_checks(group: &[ShearState]) -> Vec<Check> {
    let Some(first) = group.first() else {
        return Vec::new();
    };
    let mut checks = Vec::new();
    let lambda = first.lambda;
    let mut shapes: Vec<&str> = group.iter().map(|s| s.shape.as_str()).collect();
    shapes.sort_unstable();
    shapes.dedup();
    if shapes.len() >= 2 {
        let spread = |f: fn(&ShearState) -> Option<models::Steady>| -> Option<(f64, f64)> {
            let v: Vec<models::Steady> = group.iter().filter_map(&f).collect();
            if v.len() < 2 {
                return None;
            }
            let max = v.iter().map(|s| s.mean).fold(f64::NEG_INFINITY, f64::max);
            let min = v.iter().map(|s| s.mean).fold(f64::INFINITY, f64::min);
            Some((
                max - min,
                v.iter().map(|s| s.sd).sum::<f64>() / v.len() as f64,
            ))
        };
        let (fr, e) = (spread(|s| s.force_ratio), spread(|s| s.e));
        checks.push(Check {
            source: "Sec. 4.3.2.2, Fig. 4.13",
            thesis: "F_s/F_n and e reach the same steady value whatever the initial orientation",
            measured: match (fr, e) {
                (Some(f), Some(e)) => format!(
                    "λ = {lambda} ({}): spread of the steady F_s/F_n {:.3} against a fluctuation \
                     of {:.3}; of e {:.4} against {:.4}",
                    shapes.join(", "),
                    f.0,
                    f.1,
                    e.0,
                    e.1
                ),
                _ => "fewer than two orientations with a steady state".into(),
            },
            rule: "the spread of the steady means across orientations below the mean sd of the \
                   samples in the window"
                .into(),
            why: None,
            pass: match (fr, e) {
                (Some(f), Some(e)) => Some(f.0 < f.1 && e.0 < e.1),
                _ => None,
            },
        });
        let thetas: Vec<f64> = group.iter().filter_map(|s| s.theta_i).collect();
        let worst = thetas
            .iter()
            .flat_map(|a| thetas.iter().map(move |b| axial_distance(*a, *b)))
            .fold(0.0, f64::max);
        checks.push(Check {
            source: "Sec. 4.3.3, Figs. 4.15, 4.18b",
            thesis: "the particles turn to one orientation whatever the initial one (θ_I close \
                     to 160°, which is 20° here: polydem's top layer moves to +x, the thesis's \
                     to −x, so its angles are mirrored, θ ↔ 180° − θ)",
            measured: format!(
                "λ = {lambda}: steady θ_I {}",
                group
                    .iter()
                    .filter_map(|s| Some(format!("{} {:.0}°", s.shape, s.theta_i?)))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            rule: "every two steady θ_I within 15°".into(),
            why: None,
            pass: (thetas.len() >= 2).then_some(worst < 15.0),
        });
        let middles: Vec<(&str, f64)> = group
            .iter()
            .filter_map(|s| Some((s.shape.as_str(), s.layers.as_ref()?.middle?)))
            .collect();
        if middles.len() >= 2 {
            let spread = middles
                .iter()
                .flat_map(|a| middles.iter().map(move |b| axial_distance(a.1, b.1)))
                .fold(0.0, f64::max);
            let walls: Vec<String> = group
                .iter()
                .filter_map(|s| {
                    let p = &s.layers.as_ref()?.profile;
                    let (first, last) = (p.first()?.0?, p.last()?.0?);
                    Some(format!("{} {first:.0}° / {last:.0}°", s.shape))
                })
                .collect();
            checks.push(Check {
                source: "Sec. 4.3.3, Figs. 4.15, 4.18b",
                thesis: "the same, away from the walls: the thesis's cell is 30 rows high, and \
                         the grains next to its driven layers are a smaller part of it",
                measured: format!(
                    "λ = {lambda}, the free grains of the middle half of the height in the last \
                     state: θ_I {}; the layers next to the driven rows (bottom / top): {}",
                    middles
                        .iter()
                        .map(|(shape, t)| format!("{shape} {t:.0}°"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    walls.join(", ")
                ),
                rule: "every two θ_I of the middle half within 15°".into(),
                why: None,
                pass: Some(spread < 15.0),
            });
        }
    }
    checks
}

/// Sec. 4.3.3–4.3.4: elongated grains (of λ `lambda`, stretched across the shear, where the
/// study has them) against isotropic ones, sheared to the same strain.
fn elongation_checks(study: &[ShearState], lambda: Option<f64>) -> Vec<Check> {
    let mut checks = Vec::new();
    let iso = study.iter().find(|s| s.lambda <= 1.0);
    let elongated = study
        .iter()
        .filter(|s| s.lambda > 1.0 && lambda.is_none_or(|l| s.lambda == l))
        .min_by_key(|s| (s.axis != "V" || s.random, s.shape.clone()));
    if let (Some(i), Some(l)) = (iso, elongated) {
        let gap = |s: &ShearState, a: Option<f64>| Some(axial_distance(s.theta_f?, a?));
        let (i_sigma, l_sigma, l_inertia) = (
            gap(i, i.theta_sigma),
            gap(l, l.theta_sigma),
            gap(l, l.theta_i),
        );
        checks.push(Check {
            source: "Sec. 4.3.3, Fig. 4.18",
            thesis: "the fabric follows the stress for isotropic grains (θ_F − θ_σ ≈ 5°; θ_σ \
                     ≈ 45°, 135° here, mirrored) and the particles' orientation for elongated \
                     ones (θ_F ≈ θ_I)",
            measured: format!(
                "λ = 1: |θ_F − θ_σ| = {}; {}: |θ_F − θ_I| = {}, |θ_F − θ_σ| = {}",
                deg(i_sigma),
                l.shape,
                deg(l_inertia),
                deg(l_sigma)
            ),
            rule: "λ = 1: |θ_F − θ_σ| < 15°; elongated: |θ_F − θ_I| < |θ_F − θ_σ|".into(),
            why: l_inertia.filter(|d| *d > 70.0 && l.normal_fabric).map(|d| {
                format!(
                    "θ_F is {d:.0}° from θ_I, i.e. across the grains: these runs were recorded \
                     before the contact-vector fabric and their fabric sums the contact normals \
                     n̂, which stand across an elongated grain's long sides, while the thesis's \
                     l^c run from the grain's centre to its contacts (Fig. 2.9a) and lie along \
                     its length (Fig. 4.19)"
                )
            }),
            pass: match (i_sigma, l_sigma, l_inertia) {
                (Some(a), Some(b), Some(c)) => Some(a < 15.0 && c < b),
                _ => None,
            },
        });
        if let (Some(pi), Some(pl)) = (&i.profile, &l.profile) {
            checks.push(Check {
                source: "Sec. 4.3.4, Fig. 4.20",
                thesis: "elongated grains turn less (65 % of the isotropic rotation) in a \
                         thinner shear zone (0.45 h against 0.55 h)",
                measured: format!(
                    "largest layer rotation per unit strain {} / λ = 1: {:.2} / {:.2} rad \
                     ({:.0} %); zone width {:.2} h / {:.2} h (γ = {}–{})",
                    l.shape,
                    pl.peak,
                    pi.peak,
                    100.0 * pl.peak / pi.peak,
                    pl.width,
                    pi.width,
                    crate::report::num(pl.strains.0),
                    crate::report::num(pl.strains.1)
                ),
                rule: format!(
                    "peak rotation of the elongated below the isotropic, and its zone (layers \
                     above {} of the peak) no wider",
                    models::ZONE_LEVEL
                ),
                why: Some(format!(
                    "the profile has {} layers, so a width is a multiple of {:.2} h, and spans {} \
                     units of strain where the thesis averages 25",
                    pl.layers.len(),
                    1.0 / pl.layers.len() as f64,
                    crate::report::num(pl.strains.1 - pl.strains.0)
                ))
                .filter(|_| pl.width > pi.width),
                pass: Some(pl.peak < pi.peak && pl.width <= pi.width),
            });
        }
        if let (Some(ci), Some(cl)) = (i.half_turns, l.half_turns) {
            checks.push(Check {
                source: "Sec. 4.3.4, Fig. 4.22",
                thesis: "the rotation PDF of elongated grains has peaks every half turn (π); \
                         isotropic grains' is smooth",
                measured: format!(
                    "amplitude of the period-π part over |Θ| ≥ π at the last snapshot: {} \
                     {cl:.2}, λ = 1 {ci:.2}; grains turned beyond π: {} / {}",
                    l.shape,
                    pct(l.beyond_half_turn),
                    pct(i.beyond_half_turn)
                ),
                rule: "the elongated grains' amplitude above the isotropic grains'".into(),
                why: None,
                pass: Some(cl > ci),
            });
        }
    }
    checks
}

fn pct(x: Option<f64>) -> String {
    x.map_or("–".into(), |x| format!("{:.0} %", 100.0 * x))
}

fn deg(x: Option<f64>) -> String {
    x.map_or("–".into(), |x| format!("{x:.0}°"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(run: i64, lambda: f64, axis: &str, random: bool, strain_end: f64) -> ShearState {
        let label = format!("{axis}{}", if random { "R" } else { "" });
        ShearState {
            run,
            shape: if lambda <= 1.0 {
                "λ = 1".into()
            } else {
                format!("λ = {lambda} {label}")
            },
            lambda,
            random,
            axis: axis.into(),
            strain_end,
            force_ratio: Some(models::Steady {
                mean: 0.5,
                sd: 0.05,
                se: 0.01,
                settling: None,
            }),
            ..ShearState::default()
        }
    }

    #[test]
    fn longer_runs_of_one_lambda_make_the_orientation_study_and_stay_out_of_the_lambda_trends() {
        let mut shear = vec![
            cell(1, 1.0, "V", false, 5.0),
            cell(2, 1.5, "V", false, 5.0),
            cell(3, 2.3, "V", false, 5.0),
            cell(4, 2.3, "H", false, 5.0),
            cell(5, 2.3, "V", true, 5.0),
            cell(6, 3.0, "V", false, 5.0),
            cell(7, 2.3, "H", false, 15.0),
            cell(8, 2.3, "V", false, 15.0),
            cell(9, 2.3, "V", true, 15.0),
        ];
        assert_eq!(lambda_study(&shear), vec![1, 2, 3, 4, 5, 6]);
        // Three orientations at either strain: the longer runs decide.
        assert_eq!(orientation_study(&shear), vec![7, 8, 9]);
        // A run still going (γ = 0.7) is a study of its own and decides nothing.
        shear.push(cell(10, 2.3, "H", true, 0.7));
        assert_eq!(orientation_study(&shear), vec![7, 8, 9]);
        // With one orientation fewer at γ = 15, the γ = 5 cells are the orientation study.
        shear.retain(|s| s.run != 9);
        assert_eq!(orientation_study(&shear), vec![3, 4, 5]);
        // Cells without a steady window are no orientation's.
        for s in shear.iter_mut().filter(|s| s.strain_end == 5.0) {
            s.force_ratio = None;
        }
        assert_eq!(orientation_study(&shear), vec![7, 8]);
        assert_eq!(lambda_study(&shear), vec![1, 2, 3, 4, 5, 6]);
    }

    #[test]
    fn one_strain_makes_one_study_of_every_cell() {
        let shear = vec![
            cell(1, 1.0, "V", false, 5.0),
            cell(2, 2.3, "H", false, 5.0),
            cell(3, 2.3, "V", false, 5.0),
        ];
        assert_eq!(lambda_study(&shear), vec![1, 2, 3]);
        assert_eq!(orientation_study(&shear), vec![2, 3]);
        assert!(lambda_study(&[]).is_empty());
    }
}
