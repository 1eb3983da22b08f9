//! The shear bands of the strain-controlled biaxial tests that kept their states as frames
//! (thesis Sec. 3.3.2, Fig. 3.13), against the Mohr–Coulomb and Roscoe inclinations.
//!
//! For each such run the band of `analysis::shear_band` is found in two displacement fields:
//! from the start of the test to ε₁ = [`TOTAL_AT`] (Fig. 3.13c, where the thesis measures
//! 52°–58°), and over increments of [`INCREMENT`] of axial strain (Fig. 3.13a–b), one starting
//! every [`INCREMENTS_EVERY`]. Both fields live at the later state's positions. The run's own
//! φ and Ψ give θ_C = 45° + φ/2 and θ_R = 45° + Ψ/2 at its peak (the largest sin φ, Ψ over
//! ±[`PEAK_WINDOW`] of strain about it) and over its last [`FINAL_SPAN`] of strain, the
//! critical state, whose φ_cs and Ψ ≈ 0 the thesis uses.

use super::data::PackingRun;
use super::FINAL_SPAN;
use crate::analysis::shear_band::{self, dilatancy_angle, mohr_coulomb_angle, roscoe_angle};
use crate::checkpoint;
use crate::report::Check;
use crate::store::Store;
use anyhow::Context;
use polydem_engine::math::Vec2;
use polydem_engine::World;
use serde::Serialize;
use std::path::Path;

/// The axial strain of the displacement field since the start (Fig. 3.13c).
pub const TOTAL_AT: f64 = 0.2;
/// The axial strain of one increment (Fig. 3.13a–b: 0.1 %).
pub const INCREMENT: f64 = 0.001;
/// An increment starts every this much axial strain.
pub const INCREMENTS_EVERY: f64 = 0.005;
/// Half the strain window about the peak over which the peak's Ψ is fitted.
pub const PEAK_WINDOW: f64 = 0.01;
/// A run whose dilatancy angle over its last strains exceeds this (degrees) has not reached
/// the critical state's Ψ ≈ 0.
pub const DILATING: f64 = 5.0;
/// Two clear bands of consecutive increments are the same band when their directions differ
/// by at most this (degrees).
pub const SAME_BAND: f64 = 5.0;

/// The band of one displacement field, from ε₁ = `from` to `to`.
#[derive(Debug, Clone, Serialize)]
pub struct BandAt {
    /// Axial strain of the earlier state.
    pub from: f64,
    /// Axial strain of the later state, where the field lives.
    pub to: f64,
    /// The band.
    #[serde(flatten)]
    pub band: shear_band::Band,
}

/// A run's bands and angles.
#[derive(Debug, Clone, Serialize)]
pub struct BandRun {
    /// The run.
    pub run: i64,
    /// N.
    pub grains: Option<i64>,
    /// p₀ (N/m).
    pub p0: Option<f64>,
    /// μ.
    pub mu: Option<f64>,
    /// Seed.
    pub seed: Option<i64>,
    /// Kept states used.
    pub frames: usize,
    /// The band since the start, at the kept state nearest ε₁ = [`TOTAL_AT`] (within 0.01).
    pub total: Option<BandAt>,
    /// The bands of the increments, in strain order.
    pub increments: Vec<BandAt>,
    /// ε₁ at the largest sin φ.
    pub peak_strain: Option<f64>,
    /// (φ, Ψ) at the peak (degrees).
    pub peak: Option<(f64, f64)>,
    /// (φ, Ψ) over the last [`FINAL_SPAN`] of strain (degrees).
    pub critical: Option<(f64, f64)>,
    /// The state at ε₁ ≈ [`TOTAL_AT`] drawn as PNG, coloured by stripes of the grains' x at the
    /// start (a band kinks them), with the band's line.
    #[serde(skip)]
    pub picture: Option<Vec<u8>>,
}

impl BandRun {
    /// The increments that start at or after the peak.
    pub fn after_peak(&self) -> impl Iterator<Item = &BandAt> {
        let peak = self.peak_strain.unwrap_or(0.0);
        self.increments.iter().filter(move |b| b.from >= peak)
    }

    /// Inclinations of the clear bands of the increments after the peak.
    pub fn clear_inclinations(&self) -> Vec<f64> {
        self.after_peak()
            .filter(|b| b.band.clear())
            .map(|b| b.band.inclination)
            .collect()
    }

    /// Whether one band lasts: every increment after the peak has a clear band, each in the
    /// direction of the one before within [`SAME_BAND`].
    pub fn lasting(&self) -> bool {
        let n = self.after_peak().count();
        n > 0 && self.longest_band() == n
    }

    /// The most consecutive increments after the peak whose clear bands keep one direction
    /// (each within [`SAME_BAND`] of the one before).
    pub fn longest_band(&self) -> usize {
        let (mut best, mut run) = (0, 0);
        let mut last: Option<f64> = None;
        for b in self.after_peak() {
            if !b.band.clear() {
                (run, last) = (0, None);
                continue;
            }
            run = match last {
                Some(d) if (d - b.band.direction).abs() <= SAME_BAND => run + 1,
                _ => 1,
            };
            last = Some(b.band.direction);
            best = best.max(run);
        }
        best
    }

    /// The median inclination of the clear bands of the increments after the peak.
    pub fn median_inclination(&self) -> Option<f64> {
        let mut v = self.clear_inclinations();
        v.sort_by(f64::total_cmp);
        (!v.is_empty()).then(|| v[v.len() / 2])
    }

    /// (θ_R, θ_C) at the critical state.
    pub fn angles_critical(&self) -> Option<(f64, f64)> {
        self.critical
            .map(|(phi, psi)| (roscoe_angle(psi), mohr_coulomb_angle(phi)))
    }

    /// (θ_R, θ_C) at the peak.
    pub fn angles_peak(&self) -> Option<(f64, f64)> {
        self.peak
            .map(|(phi, psi)| (roscoe_angle(psi), mohr_coulomb_angle(phi)))
    }
}

/// The bands of a selection and the thesis's statements as checks.
#[derive(Debug, Clone, Serialize)]
pub struct Bands {
    /// Runs with frames.
    pub runs: Vec<BandRun>,
    /// The checks.
    pub checks: Vec<Check>,
}

/// The bands of the strain-controlled biaxial tests of `runs` that kept a state at step 0 and
/// later ones (`run.frames_every`), read from the run folders beside `db`; `None` when no run
/// did.
pub async fn load(store: &Store, db: &Path, runs: &[PackingRun]) -> anyhow::Result<Option<Bands>> {
    let mut out = Vec::new();
    for r in runs {
        if r.kind.as_deref() != Some("biaxial") || r.control.as_deref() == Some("stress") {
            continue;
        }
        let mut rows = store
            .checkpoints(r.id)
            .await
            .with_context(|| format!("run {}: reading its kept states", r.id))?;
        rows.reverse();
        if rows.len() < 3 || rows[0].step != 0 {
            continue;
        }
        let dir = checkpoint::run_dir(db, r.id);
        let mut frames = Vec::with_capacity(rows.len());
        for row in &rows {
            let world = checkpoint::read_recorded(&dir.join(&row.path), &row.checksum)
                .with_context(|| format!("run {}: reading the state at step {}", r.id, row.step))?
                .world;
            frames.push(world);
        }
        out.push(band_run(r, &frames));
    }
    if out.is_empty() {
        return Ok(None);
    }
    let checks = checks(&out);
    Ok(Some(Bands { runs: out, checks }))
}

/// A frame as the band analysis reads it: ε₁ and the free grains' positions.
struct Frame {
    strain: f64,
    positions: Vec<Vec2>,
}

fn band_run(r: &PackingRun, worlds: &[World]) -> BandRun {
    let (l10, _) = crate::experiment::biaxial::box_lengths(&worlds[0]);
    let diameter = {
        let b = worlds[0].bodies();
        let area = (0..b.len()).map(|k| b.area(k)).sum::<f64>() / b.len().max(1) as f64;
        2.0 * (area / std::f64::consts::PI).sqrt()
    };
    let frames: Vec<Frame> = worlds
        .iter()
        .map(|w| {
            let b = w.bodies();
            Frame {
                strain: (l10 - crate::experiment::biaxial::box_lengths(w).0) / l10,
                positions: (0..b.len())
                    .filter(|&k| !b.is_driven(k))
                    .map(|k| b.position(k))
                    .collect(),
            }
        })
        .collect();
    let field = |a: &Frame, b: &Frame| -> Option<BandAt> {
        let u: Vec<Vec2> = b
            .positions
            .iter()
            .zip(&a.positions)
            .map(|(x, x0)| x - x0)
            .collect();
        shear_band::find(&b.positions, &u, diameter)
            .ok()
            .map(|band| BandAt {
                from: a.strain,
                to: b.strain,
                band,
            })
    };
    let at_total = (0..frames.len())
        .min_by(|&a, &b| {
            (frames[a].strain - TOTAL_AT)
                .abs()
                .total_cmp(&(frames[b].strain - TOTAL_AT).abs())
        })
        .filter(|&k| (frames[k].strain - TOTAL_AT).abs() <= 0.01);
    let total = at_total.and_then(|k| field(&frames[0], &frames[k]));
    let picture = at_total.and_then(|k| column_picture(&worlds[k], &worlds[0]));
    let mut increments = Vec::new();
    let mut next = 0.0;
    for (i, a) in frames.iter().enumerate() {
        if a.strain + 1e-9 < next {
            continue;
        }
        let Some(b) = frames[i + 1..]
            .iter()
            .find(|b| b.strain - a.strain >= 0.9 * INCREMENT)
        else {
            break;
        };
        if b.strain - a.strain <= 2.0 * INCREMENT {
            increments.extend(field(a, b));
        }
        next = a.strain + INCREMENTS_EVERY;
    }
    let (peak_strain, peak, critical) = angles(r);
    BandRun {
        run: r.id,
        grains: r.grains,
        p0: r.p0,
        mu: r.mu,
        seed: r.seed,
        frames: frames.len(),
        total,
        increments,
        peak_strain,
        peak,
        critical,
        picture,
    }
}

/// `w` drawn with `render`'s column stripes of the grains' x in `start`, as PNG.
fn column_picture(w: &World, start: &World) -> Option<Vec<u8>> {
    let opt = crate::render::Options {
        field: crate::render::Field::Column,
        layers: 10,
        width: 700,
        ..Default::default()
    };
    let picture = crate::render::Picture::new(w, Some(start), &opt).ok()?;
    crate::render::svg_to_png(&crate::render::to_svg(&picture, opt.width)).ok()
}

type Angles = (Option<f64>, Option<(f64, f64)>, Option<(f64, f64)>);

/// ε₁ at the peak, (φ, Ψ) there and over the last [`FINAL_SPAN`] of strain, from the samples.
fn angles(r: &PackingRun) -> Angles {
    let pts: Vec<(f64, f64, f64)> = r
        .rows
        .iter()
        .filter_map(|x| Some((x.strain?, x.sin_phi()?, x.strain? - x.gamma?)))
        .collect();
    let Some(&(peak_at, sin_peak, _)) = pts.iter().max_by(|a, b| a.1.total_cmp(&b.1)) else {
        return (None, None, None);
    };
    let strains_in = |lo: f64, hi: f64| -> Vec<(f64, f64)> {
        pts.iter()
            .filter(|p| p.0 >= lo && p.0 <= hi)
            .map(|p| (p.0, p.2))
            .collect()
    };
    let peak = dilatancy_angle(&strains_in(peak_at - PEAK_WINDOW, peak_at + PEAK_WINDOW))
        .map(|psi| (sin_peak.clamp(-1.0, 1.0).asin().to_degrees(), psi));
    let end = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
    let last: Vec<f64> = pts
        .iter()
        .filter(|p| p.0 >= end - FINAL_SPAN)
        .map(|p| p.1)
        .collect();
    let critical = (!last.is_empty())
        .then(|| {
            let sin = last.iter().sum::<f64>() / last.len() as f64;
            dilatancy_angle(&strains_in(end - FINAL_SPAN, end))
                .map(|psi| (sin.clamp(-1.0, 1.0).asin().to_degrees(), psi))
        })
        .flatten();
    (Some(peak_at), peak, critical)
}

/// A run, its median inclination after the peak and its (θ_R, θ_C) of the critical state.
type Median = (i64, Option<f64>, Option<(f64, f64)>);

fn checks(runs: &[BandRun]) -> Vec<Check> {
    use crate::report::num;
    let mut checks = Vec::new();
    let with_total: Vec<(&BandRun, &BandAt)> = runs
        .iter()
        .filter_map(|r| r.total.as_ref().map(|t| (r, t)))
        .collect();
    let within = |r: &BandRun, t: &BandAt| {
        r.angles_critical()
            .map(|(a, b)| t.band.inclination >= a.min(b) && t.band.inclination <= a.max(b))
    };
    let measured: Vec<String> = with_total
        .iter()
        .map(|(r, t)| {
            let (tr, tc) = r.angles_critical().unwrap_or((f64::NAN, f64::NAN));
            format!(
                "run {}: {}° (contrast {}, {} σ{}) against θ_R = {}°, θ_C = {}°",
                r.run,
                num(t.band.inclination),
                num(t.band.contrast()),
                num(t.band.significance),
                if t.band.clear() { "" } else { ", not clear" },
                num(tr),
                num(tc)
            )
        })
        .collect();
    let verdicts: Vec<Option<bool>> = with_total.iter().map(|(r, t)| within(r, t)).collect();
    // The thesis takes Ψ ≈ 0 from the critical state; a sample still dilating at its end has
    // a larger θ_R.
    let dilating: Vec<String> = with_total
        .iter()
        .filter_map(|(r, t)| {
            let (phi, psi) = r.critical?;
            (psi > DILATING).then(|| {
                let tc = mohr_coulomb_angle(phi);
                format!(
                    "run {} still dilates over its last {} of strain (Ψ = {}°), so its θ_R is {}°; \
                     with the critical state's Ψ = 0 the band is {} 45°–{}°",
                    r.run,
                    num(FINAL_SPAN),
                    num(psi),
                    num(roscoe_angle(psi)),
                    if (45.0..=tc).contains(&t.band.inclination) {
                        "within"
                    } else {
                        "outside"
                    },
                    num(tc)
                )
            })
        })
        .collect();
    checks.push(Check {
        source: "Sec. 3.3.2, Fig. 3.13c",
        thesis: "the bands of the displacement since the start, at ε₁ = 0.2, incline at 52°–58°, \
                 between the Roscoe θ_R = 45° + Ψ/2 ≈ 45° and the Mohr–Coulomb θ_C = 45° + φ/2 \
                 ≈ 58°",
        measured: if measured.is_empty() {
            "no run kept a state near ε₁ = 0.2".into()
        } else {
            measured.join("; ")
        },
        rule: "every run's band at ε₁ = 0.2 is clear and its inclination lies between its own \
               θ_R and θ_C of the last 0.1 of strain"
            .into(),
        pass: if with_total.is_empty() || verdicts.contains(&None) {
            None
        } else {
            Some(
                with_total.iter().all(|(_, t)| t.band.clear())
                    && verdicts.iter().all(|v| *v == Some(true)),
            )
        },
        why: (!dilating.is_empty()).then(|| dilating.join("; ")),
    });
    let medians: Vec<Median> = runs
        .iter()
        .map(|r| (r.run, r.median_inclination(), r.angles_critical()))
        .collect();
    checks.push(Check {
        source: "Sec. 3.3.2, Fig. 3.13a–b",
        thesis: "the bands lie between the Roscoe and the Mohr–Coulomb inclinations",
        measured: medians
            .iter()
            .map(|(id, m, a)| match (m, a) {
                (Some(m), Some((tr, tc))) => format!(
                    "run {id}: median {}° against θ_R = {}°, θ_C = {}°",
                    num(*m),
                    num(*tr),
                    num(*tc)
                ),
                _ => format!("run {id}: no clear band after the peak"),
            })
            .collect::<Vec<_>>()
            .join("; "),
        rule: "every run's median inclination of the clear bands of its increments after the \
               peak lies between its θ_R and θ_C of the last 0.1 of strain"
            .into(),
        pass: medians
            .iter()
            .map(|(_, m, a)| {
                let (m, (tr, tc)) = (m.as_ref()?, a.as_ref()?);
                Some(*m >= tr.min(*tc) && *m <= tr.max(*tc))
            })
            .collect::<Option<Vec<bool>>>()
            .map(|v| v.iter().all(|&x| x)),
        why: None,
    });
    let after: Vec<(usize, usize, bool)> = runs
        .iter()
        .map(|r| {
            (
                r.clear_inclinations().len(),
                r.after_peak().count(),
                r.lasting(),
            )
        })
        .collect();
    checks.push(Check {
        source: "Sec. 3.2, 3.3.2",
        thesis: "after the peak the bands are not constant in time: clear bands appear and \
                 disappear; no clear and lasting shear band",
        measured: runs
            .iter()
            .zip(&after)
            .map(|(r, (c, n, _))| {
                format!(
                    "run {}: {c} of {n} increments with a clear band, the longest lasting {} \
                     increment(s)",
                    r.run,
                    r.longest_band()
                )
            })
            .collect::<Vec<_>>()
            .join("; "),
        rule: format!(
            "no run has a clear band in every increment after its peak, each within {SAME_BAND}° \
             of the one before"
        ),
        pass: (!after.iter().any(|a| a.1 == 0)).then(|| after.iter().all(|a| !a.2)),
        why: None,
    });
    checks
}
