//! What the Chapter 4 report measures on one run: the relaxed state of an isotropic
//! compression (thesis Sec. 4.1), the steady state of a shear cell with the strain at which its
//! fabric and orientation settle (Secs. 4.3.2–4.3.5), its rotation profile and the half-turn
//! peaks of its rotation PDF (Sec. 4.3.4); and the statistics the checks use.

use super::data::ShapeRun;
use crate::analysis::critical_state::mean_sd;
use crate::store::manage::SnapshotBin;
use crate::store::PackingSample;
use serde::Serialize;

/// A mean with its standard deviation over `n` values.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Stat {
    /// The mean.
    pub mean: f64,
    /// The sample standard deviation (0 for one value).
    pub sd: f64,
    /// How many values.
    pub n: usize,
}

impl Stat {
    /// The statistics of `values`; `None` for none.
    pub fn of(values: &[f64]) -> Option<Self> {
        mean_sd(values).map(|(mean, sd)| Self {
            mean,
            sd,
            n: values.len(),
        })
    }
}

/// The anisotropy of a symmetric 2×2 tensor, (T₁ − T₂)/(T₁ + T₂): the difference of its
/// principal values over its trace, 0 for an isotropic tensor, whatever its principal axes.
pub fn anisotropy(xx: f64, yy: f64, xy: f64) -> Option<f64> {
    let trace = xx + yy;
    (trace > 0.0).then(|| ((xx - yy) * (xx - yy) + 4.0 * xy * xy).sqrt() / trace)
}

/// The thesis's deviatoric orientation I₁₁ − I₂₂ (1 the vertical axis, Fig. 4.3b) of the mean
/// inertia tensor of Eq. 2.18, over its trace so that it does not depend on the grains' size:
/// negative when the long axes are vertical (the least moment is about the long axis).
pub fn inertia_deviator(s: &PackingSample) -> Option<f64> {
    let (xx, yy) = (s.inertia_xx?, s.inertia_yy?);
    (xx + yy > 0.0).then(|| (yy - xx) / (xx + yy))
}

/// The thesis's fabric tensor (xx, yy, xy) of one sample: of the contact vectors l^c (Eq. 2.16,
/// Fig. 2.9a) where the run recorded it, else of the contact normals (runs recorded before the
/// contact-vector fabric), which for elongated grains stands across it.
pub fn thesis_fabric(s: &PackingSample) -> Option<(f64, f64, f64)> {
    match (s.fabric_l_xx, s.fabric_l_yy, s.fabric_l_xy) {
        (Some(xx), Some(yy), Some(xy)) => Some((xx, yy, xy)),
        _ => Some((s.fabric_xx?, s.fabric_yy?, s.fabric_xy?)),
    }
}

/// θ_F of [`thesis_fabric`] (degrees).
pub fn thesis_fabric_angle(s: &PackingSample) -> Option<f64> {
    s.fabric_l_angle.or(s.fabric_angle)
}

/// F₁₁ − F₂₂ = F_yy − F_xx of the thesis's fabric (see [`thesis_fabric`]).
pub fn fabric_deviator(s: &PackingSample) -> Option<f64> {
    match (s.fabric_l_xx, s.fabric_l_yy) {
        (Some(xx), Some(yy)) => Some(yy - xx),
        _ => Some(s.fabric_yy? - s.fabric_xx?),
    }
}

/// The fabric's anisotropy (F₁ − F₂)/Z of one sample ([`thesis_fabric`]).
pub fn fabric_anisotropy(s: &PackingSample) -> Option<f64> {
    let (xx, yy, xy) = thesis_fabric(s)?;
    anisotropy(xx, yy, xy)
}

/// The inertia tensor's anisotropy (I₁ − I₂)/(I₁ + I₂) of one sample.
pub fn inertia_anisotropy(s: &PackingSample) -> Option<f64> {
    anisotropy(s.inertia_xx?, s.inertia_yy?, s.inertia_xy?)
}

/// F_s/F_n of one sample.
pub fn force_ratio(s: &PackingSample) -> Option<f64> {
    let (fs, fn_) = (s.shear_force?, s.normal_force?);
    (fn_ > 0.0).then(|| fs / fn_)
}

/// The mean direction of axes (degrees, modulo 180): the angle of the mean of the doubled
/// angles' unit vectors, in [0, 180). `None` for no values or axes that cancel.
pub fn axial_mean(angles: &[f64]) -> Option<f64> {
    let (s, c) = angles.iter().fold((0.0, 0.0), |(s, c), a| {
        let t = (2.0 * a).to_radians();
        (s + t.sin(), c + t.cos())
    });
    (s.hypot(c) > 1e-9 * angles.len() as f64)
        .then(|| (s.atan2(c).to_degrees() / 2.0).rem_euclid(180.0))
}

/// The angle between two axes (degrees, modulo 180), in [0, 90].
pub fn axial_distance(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(180.0);
    d.min(180.0 - d)
}

/// The relaxed state of an isotropic compression: its last sample of the final phase.
#[derive(Debug, Clone, Serialize)]
pub struct Relaxed {
    /// The run.
    pub run: i64,
    /// Void ratio e.
    pub e: f64,
    /// Coordination number Z.
    pub z: Option<f64>,
    /// F₁₁ − F₂₂ = F_yy − F_xx (trace Z, as Fig. 4.3a).
    pub fabric: Option<f64>,
    /// (I₁₁ − I₂₂)/tr I ([`inertia_deviator`]).
    pub inertia: Option<f64>,
    /// The long-axis direction θ_I (degrees).
    pub theta_i: Option<f64>,
}

impl Relaxed {
    /// The run's relaxed state; `None` if it has no sample of the final phase with a void ratio.
    pub fn of(run: &ShapeRun) -> Option<Self> {
        let last = run
            .rows
            .iter()
            .rev()
            .find(|r| r.phase == Some(super::data::FINAL_PHASE) && r.void_ratio.is_some())?;
        Some(Self {
            run: run.run.run_id,
            e: last.void_ratio?,
            z: last.coordination,
            fabric: fabric_deviator(last),
            inertia: inertia_deviator(last),
            theta_i: last.inertia_angle,
        })
    }
}

/// The span of axial strain at the end of a biaxial test over which its late dilation rate is
/// measured (Fig. 4.4b).
pub const LATE_SPAN: f64 = 0.1;

/// A biaxial test of Sec. 4.2: its peak, its late dilation and the change of its fabric and
/// orientation.
#[derive(Debug, Clone, Serialize)]
pub struct BiaxialState {
    /// The run.
    pub run: i64,
    /// Its shape ("λ = 2.3 H").
    pub shape: String,
    /// λ.
    pub lambda: f64,
    /// The stretch axis ("V" along the loading, "H" across it).
    pub axis: String,
    /// `dense` or `loose`.
    pub protocol: String,
    /// p₀ (N/m).
    pub p0: Option<f64>,
    /// The largest strain reached.
    pub strain_end: f64,
    /// sin φ at the peak and its strain.
    pub peak: Option<(f64, f64)>,
    /// de/dε₁ over the last [`LATE_SPAN`] of strain (least squares).
    pub late_dilation: Option<f64>,
    /// F₁₁ − F₂₂ at the start and at the peak.
    pub fabric: Option<(f64, f64)>,
    /// θ_I at the start and at the end (degrees).
    pub theta_i: Option<(f64, f64)>,
}

impl BiaxialState {
    /// The state of a biaxial run.
    pub fn of(run: &ShapeRun) -> Self {
        let rows: Vec<&PackingSample> = run.rows.iter().filter(|r| r.strain.is_some()).collect();
        let sin: Vec<f64> = rows.iter().map(|r| r.sin_phi.unwrap_or(f64::NAN)).collect();
        let at = crate::analysis::mohr_coulomb::peak_index(&sin);
        let strain_end = rows.last().and_then(|r| r.strain).unwrap_or(0.0);
        let late: Vec<(f64, f64)> = run
            .series(|r| r.void_ratio)
            .into_iter()
            .filter(|p| p.0 >= strain_end - LATE_SPAN)
            .collect();
        let (x, y): (Vec<f64>, Vec<f64>) = late.into_iter().unzip();
        let fabric = fabric_deviator;
        Self {
            run: run.run.run_id,
            shape: run.shape(),
            lambda: run.run.lambda.unwrap_or(1.0),
            axis: run.run.axis.clone().unwrap_or_else(|| "V".into()),
            protocol: run.run.protocol.clone().unwrap_or_else(|| "dense".into()),
            p0: run.run.p0,
            strain_end,
            peak: at.and_then(|k| Some((sin[k], rows[k].strain?))),
            late_dilation: crate::analysis::power_law::least_squares(&x, &y).map(|l| l.0),
            fabric: at.and_then(|k| Some((fabric(rows.first()?)?, fabric(rows[k])?))),
            theta_i: rows
                .first()
                .zip(rows.last())
                .and_then(|(a, b)| Some((a.inertia_angle?, b.inertia_angle?))),
        }
    }
}

/// Strain bins in which a shear cell's settling is judged.
pub const SETTLE_BIN: f64 = 0.1;
/// The last fraction of a run's strain whose bins give a series' final level.
pub const FINAL_SPAN: f64 = 0.2;
/// A series has settled once every later bin's mean lies within this fraction of its change
/// from the first bin to the final level, the settling band of a step response (or within two
/// standard deviations of the samples of the final span, if that is larger: a change within
/// twice the thesis's error bar of Fig. 4.23 cannot be told from the fluctuation).
pub const SETTLED: f64 = 0.1;
/// Blocks of the steady window whose means give a steady mean's standard error.
pub const BLOCKS: usize = 4;

/// Where a series reaches its final level (Fig. 4.24's "time to reach equilibrium").
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Settling {
    /// Within the band of its final level from this strain on.
    At(f64),
    /// Still changing: over the steady window its least-squares line moves by `drift`, more
    /// than the band, so the run ended before the series settled.
    Drifting {
        /// The change of the fitted line across the steady window.
        drift: f64,
    },
}

/// A quantity's steady state in a shear cell: its mean over the window, the fluctuation (sd of
/// the samples), the standard error from [`BLOCKS`] block means, and where it settled.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Steady {
    /// Mean over the window.
    pub mean: f64,
    /// Standard deviation of the samples in the window.
    pub sd: f64,
    /// Standard error of the mean: the sd of the block means over √blocks.
    pub se: f64,
    /// Where the series settles ([`settling`]), if it has bins enough to say.
    pub settling: Option<Settling>,
}

impl Steady {
    /// The settling strain for ranking: a series still drifting ranks at the run's end, after
    /// every series that settled within it.
    pub fn settled_by(&self, end: f64) -> Option<f64> {
        match self.settling? {
            Settling::At(g) => Some(g),
            Settling::Drifting { .. } => Some(end),
        }
    }
}

/// The steady state of `series` (strain, value) over strains ≥ `from`; `None` with fewer than
/// [`BLOCKS`] samples there.
pub fn steady(series: &[(f64, f64)], from: f64) -> Option<Steady> {
    let window: Vec<f64> = series.iter().filter(|p| p.0 >= from).map(|p| p.1).collect();
    if window.len() < BLOCKS {
        return None;
    }
    let all = Stat::of(&window)?;
    let size = window.len() / BLOCKS;
    let blocks: Vec<f64> = (0..BLOCKS)
        .map(|b| {
            let part = &window[b * size..if b + 1 == BLOCKS {
                window.len()
            } else {
                (b + 1) * size
            }];
            part.iter().sum::<f64>() / part.len() as f64
        })
        .collect();
    let se = Stat::of(&blocks).map_or(f64::NAN, |s| s.sd / (BLOCKS as f64).sqrt());
    Some(Steady {
        mean: all.mean,
        sd: all.sd,
        se,
        settling: settling(series, from),
    })
}

/// Means of `series` in bins of [`SETTLE_BIN`] strain from its first strain: (bin start, mean).
fn bin_means(series: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let Some(start) = series.first().map(|p| p.0) else {
        return Vec::new();
    };
    let mut bins: Vec<(f64, f64, usize)> = Vec::new();
    for &(x, y) in series {
        let b = ((x - start) / SETTLE_BIN).floor();
        match bins.last_mut() {
            Some(last) if last.0 == b => {
                last.1 += y;
                last.2 += 1;
            }
            _ => bins.push((b, y, 1)),
        }
    }
    bins.iter()
        .map(|&(b, sum, n)| (start + b * SETTLE_BIN, sum / n as f64))
        .collect()
}

/// Where `series` settles. Its final level is the mean of the bins in the last [`FINAL_SPAN`]
/// of its strain, its band max([`SETTLED`] × |first bin − final level|, 2 sd of the samples
/// there).
/// A series whose least-squares line over the steady window (strains ≥ `from`) moves by more
/// than the band is [`Settling::Drifting`]: a slow turn of the principal axes after the
/// anisotropy has saturated is exactly the late equilibrium the thesis describes, and judging
/// it against its own drifting mean would call it settled early. Otherwise it settles at the
/// first bin from which every later bin lies within the band. `None` with fewer than two bins
/// in the final span or the window.
pub fn settling(series: &[(f64, f64)], from: f64) -> Option<Settling> {
    let means = bin_means(series);
    let (start, end) = (series.first()?.0, series.last()?.0);
    let cut = end - FINAL_SPAN * (end - start);
    let last: Vec<f64> = means.iter().filter(|p| p.0 >= cut).map(|p| p.1).collect();
    let window: Vec<(f64, f64)> = means.iter().copied().filter(|p| p.0 >= from).collect();
    if last.len() < 2 || window.len() < 2 {
        return None;
    }
    let level = Stat::of(&last)?.mean;
    let tail: Vec<f64> = series.iter().filter(|p| p.0 >= cut).map(|p| p.1).collect();
    let noise = Stat::of(&tail)?.sd;
    let band = (SETTLED * (means.first()?.1 - level).abs()).max(2.0 * noise);
    let (x, y): (Vec<f64>, Vec<f64>) = window.iter().copied().unzip();
    let slope = crate::analysis::power_law::least_squares(&x, &y)?.0;
    let drift = slope * (x[x.len() - 1] - x[0]);
    if drift.abs() > band {
        return Some(Settling::Drifting { drift });
    }
    let mut at = None;
    for &(x, m) in means.iter().rev() {
        if (m - level).abs() > band {
            break;
        }
        at = Some(x);
    }
    at.map(Settling::At)
}

/// A shear cell's steady state over γ ≥ `from` (Fig. 4.23), its directions (Fig. 4.18) and its
/// rotations (Figs. 4.20–4.22).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ShearState {
    /// The run.
    pub run: i64,
    /// Its shape ("λ = 2.3 V").
    pub shape: String,
    /// λ.
    pub lambda: f64,
    /// Grains turned at random before the compression.
    pub random: bool,
    /// The stretch axis.
    pub axis: String,
    /// The largest strain reached.
    pub strain_end: f64,
    /// F_s/F_n.
    pub force_ratio: Option<Steady>,
    /// Void ratio e.
    pub e: Option<Steady>,
    /// Coordination number Z.
    pub z: Option<Steady>,
    /// F_yy − F_xx (trace Z, Fig. 4.23d).
    pub fabric: Option<Steady>,
    /// The fabric's anisotropy (F₁ − F₂)/Z.
    pub fabric_anisotropy: Option<Steady>,
    /// (I_yy − I_xx)/tr I (Fig. 4.23e over the trace).
    pub inertia: Option<Steady>,
    /// The inertia tensor's anisotropy (I₁ − I₂)/tr I.
    pub inertia_anisotropy: Option<Steady>,
    /// Mean directions over the window (degrees modulo 180): θ_F, θ_I, θ_σ.
    pub theta_f: Option<f64>,
    /// θ_I.
    pub theta_i: Option<f64>,
    /// θ_σ.
    pub theta_sigma: Option<f64>,
    /// ⟨Θ⟩ at the last sample (rad).
    pub rotation_end: Option<f64>,
    /// The rotation profile over the steady snapshots.
    pub profile: Option<RotationProfile>,
    /// Whether its fabric is of the contact normals (no contact-vector fabric recorded).
    pub normal_fabric: bool,
    /// The half-turn peaks of the last snapshot's rotation PDF ([`half_turn_order`]).
    pub half_turns: Option<f64>,
    /// The fraction of grains turned by more than π at the last snapshot.
    pub beyond_half_turn: Option<f64>,
    /// The orientation by layer in the last state ([`super::data::FinalLayers`]).
    pub layers: Option<super::data::FinalLayers>,
}

impl ShearState {
    /// The steady state of a shear-cell run over γ ≥ `from`.
    pub fn of(run: &ShapeRun, from: f64) -> Self {
        let st = |f: fn(&PackingSample) -> Option<f64>| steady(&run.series(f), from);
        let window: Vec<&PackingSample> = run
            .rows
            .iter()
            .filter(|r| r.strain.is_some_and(|g| g >= from))
            .collect();
        let direction = |f: fn(&PackingSample) -> Option<f64>| {
            axial_mean(&window.iter().filter_map(|r| f(r)).collect::<Vec<_>>())
        };
        let last = run.rows.iter().rev().find(|r| r.strain.is_some());
        let last_pdf: Option<Vec<&SnapshotBin>> = run
            .rotation_pdf
            .iter()
            .map(|b| b.step)
            .max()
            .map(|step| run.rotation_pdf.iter().filter(|b| b.step == step).collect());
        Self {
            run: run.run.run_id,
            shape: run.shape(),
            lambda: run.run.lambda.unwrap_or(1.0),
            random: run.run.random_rotation == Some(true),
            axis: run.run.axis.clone().unwrap_or_else(|| "V".into()),
            strain_end: last.and_then(|r| r.strain).unwrap_or(0.0),
            force_ratio: st(force_ratio),
            e: st(|r| r.void_ratio),
            z: st(|r| r.coordination),
            fabric: st(fabric_deviator),
            fabric_anisotropy: st(fabric_anisotropy),
            inertia: st(inertia_deviator),
            inertia_anisotropy: st(inertia_anisotropy),
            theta_f: direction(thesis_fabric_angle),
            theta_i: direction(|r| r.inertia_angle),
            theta_sigma: direction(|r| r.stress_angle),
            rotation_end: last.and_then(|r| r.rotation_mean),
            profile: RotationProfile::of(&run.rotation_profiles, from),
            normal_fabric: run.rows.iter().all(|r| r.fabric_l_xx.is_none()),
            half_turns: last_pdf.as_deref().and_then(half_turn_order),
            beyond_half_turn: last_pdf.as_deref().map(beyond_half_turn),
            layers: run.final_layers.clone(),
        }
    }
}

/// Where the 80 % of the largest rotation rate is reached when a layer's rotation is
/// compared with the largest (the thesis's shear-zone width, Sec. 4.3.4).
pub const ZONE_LEVEL: f64 = 0.8;

/// The rotation accumulated per unit strain in each layer between two snapshots of the steady
/// state (Fig. 4.20), with the shear zone it marks.
#[derive(Debug, Clone, Serialize)]
pub struct RotationProfile {
    /// The snapshots' strains.
    pub strains: (f64, f64),
    /// (relative height y/h of the layer, rotation per unit strain in rad).
    pub layers: Vec<(f64, f64)>,
    /// The largest |rotation per unit strain| of a layer.
    pub peak: f64,
    /// The fraction of the height whose layers turn by at least [`ZONE_LEVEL`] of the peak.
    pub width: f64,
}

impl RotationProfile {
    /// The profile between the first snapshot at γ ≥ `from` and the last; `None` without two
    /// such snapshots with the same layers.
    pub fn of(bins: &[SnapshotBin], from: f64) -> Option<Self> {
        let mut steps: Vec<(i64, f64)> = bins
            .iter()
            .filter_map(|b| Some((b.step, b.strain?)))
            .filter(|s| s.1 >= from - 1e-9)
            .collect();
        steps.dedup();
        let (&a, &b) = (steps.first()?, steps.last()?);
        if b.1 <= a.1 {
            return None;
        }
        let layer =
            |step: i64| -> Vec<&SnapshotBin> { bins.iter().filter(|x| x.step == step).collect() };
        let (la, lb) = (layer(a.0), layer(b.0));
        if la.len() != lb.len() || lb.len() < 2 {
            return None;
        }
        let (lo, hi) = (lb.first()?.lo, lb.last()?.lo);
        let pitch = (hi - lo) / (lb.len() - 1) as f64;
        let height = hi - lo + pitch;
        let layers: Vec<(f64, f64)> = la
            .iter()
            .zip(&lb)
            .map(|(x, y)| {
                (
                    (y.lo - lo + pitch / 2.0) / height,
                    (y.value - x.value) / (b.1 - a.1),
                )
            })
            .collect();
        let peak = layers.iter().map(|l| l.1.abs()).fold(0.0, f64::max);
        let inside = layers
            .iter()
            .filter(|l| l.1.abs() >= ZONE_LEVEL * peak)
            .count();
        Some(Self {
            strains: (a.1, b.1),
            peak,
            width: inside as f64 / layers.len() as f64,
            layers,
        })
    }
}

/// The half-turn peaks of a rotation PDF (Fig. 4.22): the amplitude of its period-π part
/// relative to its smooth part, over the grains that have turned by more than a half turn
/// (|Θ| ≥ π; the grains outside the shear zone, which hardly turn, make a peak at 0 of their
/// own, which the smoothing window, reaching back to π/2, stays clear of). The smooth part s is
/// the PDF averaged over one π (a boxcar over one period removes a period-π oscillation
/// exactly); the amplitude is |Σ (p − s) exp(2iΘ)| / Σ s over the bins.
/// About 0 for a PDF smooth on the scale of π, towards 1 and above when the rotations pile up
/// at whole half-turns. `None` without bins of a whole fraction of π or without mass past π.
pub fn half_turn_order(bins: &[&SnapshotBin]) -> Option<f64> {
    let pi = std::f64::consts::PI;
    let width = bins.first().map(|b| b.hi - b.lo)?;
    let per_period = (pi / width).round() as usize;
    if per_period < 4 || ((pi / width) - per_period as f64).abs() > 1e-6 {
        return None;
    }
    let half = per_period / 2;
    let (mut c, mut s, mut smooth_mass) = (0.0, 0.0, 0.0);
    for k in half..bins.len().saturating_sub(half) {
        let b = bins[k];
        let centre = 0.5 * (b.lo + b.hi);
        if centre.abs() < pi {
            continue;
        }
        let smooth = bins[k - half..k - half + per_period]
            .iter()
            .map(|x| x.value)
            .sum::<f64>()
            / per_period as f64;
        let r = (b.value - smooth) * width;
        c += r * (2.0 * centre).cos();
        s += r * (2.0 * centre).sin();
        smooth_mass += smooth * width;
    }
    (smooth_mass > 0.0).then(|| c.hypot(s) / smooth_mass)
}

/// The fraction of grains that have turned by more than a half turn either way (|Θ| > π).
pub fn beyond_half_turn(bins: &[&SnapshotBin]) -> f64 {
    let pi = std::f64::consts::PI;
    let mass = |b: &&&SnapshotBin| b.value * (b.hi - b.lo);
    let total: f64 = bins.iter().map(|b| mass(&b)).sum();
    let beyond: f64 = bins
        .iter()
        .filter(|b| (0.5 * (b.lo + b.hi)).abs() > pi)
        .map(|b| mass(&b))
        .sum();
    if total > 0.0 {
        beyond / total
    } else {
        0.0
    }
}

pub use crate::report::rank_correlation;

#[cfg(test)]
mod tests {
    use super::*;

    fn bin(lo: f64, hi: f64, value: f64) -> SnapshotBin {
        SnapshotBin {
            step: 1,
            strain: Some(5.0),
            lo,
            hi,
            value,
        }
    }

    #[test]
    fn the_rank_correlation_counts_order_not_size() {
        let up: Vec<(f64, f64)> = (0..5).map(|k| (k as f64, (k as f64).exp())).collect();
        assert!((rank_correlation(&up).unwrap() - 1.0).abs() < 1e-12);
        let down: Vec<(f64, f64)> = up.iter().map(|p| (p.0, -p.1)).collect();
        assert!((rank_correlation(&down).unwrap() + 1.0).abs() < 1e-12);
        // One swap of neighbours among five: 1 − 6·2/(5·24) = 0.9.
        let swapped = [(1.0, 1.0), (2.0, 3.0), (3.0, 2.0), (4.0, 4.0), (5.0, 5.0)];
        assert!((rank_correlation(&swapped).unwrap() - 0.9).abs() < 1e-12);
        assert!(rank_correlation(&[(1.0, 2.0), (2.0, 2.0), (3.0, 2.0)]).is_none());
    }

    #[test]
    fn axial_means_wrap_at_180_degrees() {
        let m = axial_mean(&[170.0, 10.0]).unwrap();
        assert!(axial_distance(m, 0.0) < 1e-9, "{m}");
        assert!((axial_mean(&[40.0, 50.0]).unwrap() - 45.0).abs() < 1e-9);
        assert!((axial_distance(175.0, 5.0) - 10.0).abs() < 1e-12);
    }

    #[test]
    fn anisotropy_is_independent_of_the_principal_axes() {
        // diag(3, 1) turned by 30°: the same principal values.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let xx = 3.0 * c * c + s * s;
        let yy = 3.0 * s * s + c * c;
        let xy = 2.0 * c * s;
        assert!((anisotropy(xx, yy, xy).unwrap() - 0.5).abs() < 1e-12);
        assert_eq!(anisotropy(1.0, 1.0, 0.0), Some(0.0));
    }

    #[test]
    fn an_exponential_approach_settles_where_a_tenth_of_its_change_is_left() {
        // x(γ) = 1 − exp(−γ/τ) settles at |x − 1| = 0.1 (of a change from the first bin's
        // mean, 0.095): γ = τ ln 10.
        let tau = 0.5;
        let approach = |drift: f64| -> Vec<(f64, f64)> {
            (0..500)
                .map(|k| {
                    let g = k as f64 * 0.01;
                    (g, 1.0 - (-g / tau).exp() + drift * g)
                })
                .collect()
        };
        let s = steady(&approach(0.0), 3.0).unwrap();
        let Some(Settling::At(at)) = s.settling else {
            panic!("{:?}", s.settling)
        };
        assert!((at - tau * 10f64.ln()).abs() <= SETTLE_BIN, "{at}");
        assert!(s.sd < 1e-2 && s.se < s.sd);
        assert_eq!(s.settled_by(5.0), Some(at));
        // A slow drift of 0.02 per unit strain (0.04 over the window) stays inside the band.
        assert!(matches!(
            settling(&approach(0.02), 3.0),
            Some(Settling::At(_))
        ));
        // One of 0.1 (0.2 over the window, the band ≈ 0.14) has not settled by the end, and
        // ranks there.
        let drifting = steady(&approach(0.1), 3.0).unwrap();
        let Some(Settling::Drifting { drift }) = drifting.settling else {
            panic!("{:?}", drifting.settling)
        };
        assert!((drift - 0.1 * 1.9).abs() < 0.01, "{drift}");
        assert_eq!(drifting.settled_by(4.99), Some(4.99));
        assert_eq!(settling(&approach(0.0)[..1], 0.0), None);
    }

    #[test]
    fn half_turn_peaks_show_in_the_order() {
        let pi = std::f64::consts::PI;
        let w = pi / 8.0;
        let pdf = |f: &dyn Fn(f64) -> f64| -> Vec<SnapshotBin> {
            (0..128)
                .map(|b| {
                    let lo = -8.0 * pi + b as f64 * w;
                    bin(lo, lo + w, f(lo + w / 2.0))
                })
                .collect()
        };
        // Peaks every π about an offset of −π/4 on a broad PDF with a sharp peak of unturned
        // grains at 0, against the same without the peaks.
        let unturned = |x: f64| 5.0 * (-x * x / 0.05).exp();
        let broad = |x: f64| (-(x + 2.0) * (x + 2.0) / 8.0).exp();
        let peaked = pdf(&|x: f64| unturned(x) + broad(x) * (1.0 + (2.0 * x + pi / 2.0).cos()));
        let smooth = pdf(&|x: f64| unturned(x) + broad(x));
        let c = |v: &[SnapshotBin]| half_turn_order(&v.iter().collect::<Vec<_>>()).unwrap();
        assert!(c(&peaked) > 0.4, "{}", c(&peaked));
        assert!(c(&smooth) < 0.05, "{}", c(&smooth));
        let beyond = beyond_half_turn(&smooth.iter().collect::<Vec<_>>());
        assert!(beyond > 0.0 && beyond < 1.0);
    }

    #[test]
    fn a_rotation_profile_measures_the_zone_that_turns() {
        // Twelve layers; the middle four turn at rate 1, the rest at 0.1, between γ = 2 and 4.
        let mut bins = Vec::new();
        for (step, strain, scale) in [(10, 2.0, 2.0), (20, 4.0, 4.0)] {
            for k in 0..12 {
                let rate = if (4..8).contains(&k) { 1.0 } else { 0.1 };
                let y = 0.05 + 0.1 * k as f64;
                bins.push(SnapshotBin {
                    step,
                    strain: Some(strain),
                    lo: y,
                    hi: y,
                    value: -rate * scale,
                });
            }
        }
        let p = RotationProfile::of(&bins, 2.0).unwrap();
        assert!((p.peak - 1.0).abs() < 1e-12);
        assert!((p.width - 4.0 / 12.0).abs() < 1e-12);
        assert!((p.layers[0].0 - 1.0 / 24.0).abs() < 1e-12);
        assert!(RotationProfile::of(&bins, 3.0).is_none());
    }
}
