//! The inclination of a shear band in a biaxial test (thesis Sec. 3.3.2, Fig. 3.13): the
//! thesis draws the particles' displacements, over increments of 0.1 % of axial strain and
//! from the start of the test, sees "bodies with different displacement directions" and the
//! bands between them, and measures their inclination (52°–58° at ε₁ = 0.2) against the
//! Mohr–Coulomb angle θ_C = 45° + φ/2 and the Roscoe angle θ_R = 45° + Ψ/2.
//!
//! Here the band is found from the displacement field without drawing it:
//! 1. [`local_shear`]: each particle's local deformation, the affine map that best carries its
//!    neighbours' relative positions (within [`RADIUS`] mean diameters) into their relative
//!    displacements, and its shear γ = √((ε_xx − ε_yy)² + 4 ε_xy²), the largest engineering
//!    shear strain of the symmetric part.
//! 2. [`find`]: for every direction θ (steps of [`STEP`]) the mean γ along lines of that
//!    direction, under a Gaussian window [`WIDTH`] diameters wide across them. A band is a
//!    line along which the particles shear more than the sample does: the direction and offset
//!    with the largest excess of the windowed mean over the sample's mean, among the lines that
//!    cross at least [`LENGTH`] of the sample (corner windows hold a handful of grains).
//!
//! Angles are counter-clockwise from +x, the direction of σ₃ in a biaxial test with σ₁
//! vertical, so the inclination of [`Band::inclination`] is the angle the thesis compares with
//! θ_C and θ_R; a band and its mirror image (the conjugate band) have the same inclination.

use polydem_engine::math::Vec2;
use serde::Serialize;

/// Radius of the neighbourhood of the local deformation, in mean diameters: about 20
/// neighbours in a dense packing, few enough that a band a few grains wide is resolved.
pub const RADIUS: f64 = 2.5;
/// Standard deviation of the Gaussian window across the lines, in mean diameters.
pub const WIDTH: f64 = 1.0;
/// Angular step of the search over directions (degrees).
pub const STEP: f64 = 0.5;
/// Offsets along the normal are searched in steps of this many mean diameters.
const OFFSET_STEP: f64 = 0.25;
/// A line counts only where its window holds at least this fraction of the particles that the
/// fullest window of its direction holds.
pub const LENGTH: f64 = 0.5;
/// A band is *clear* when the windowed mean shear along it exceeds the sample's mean by at
/// least this fraction of it. In the first 0.02 of axial strain of dense biaxial tests of 400
/// grains, before any band forms, the best line's contrast is 0.12–0.48; along the slip of two
/// blocks of the unit tests it is 1.2–1.9.
pub const CONTRAST: f64 = 0.5;
/// …and by at least this many standard errors of a window of that size: a uniform field with
/// independent noise reaches 5–6 at its best line, searched over every direction and offset,
/// in the unit tests' 900 grains, a slip of two blocks 25. (Neighbouring local deformations
/// share neighbours, so a window holds fewer independent values than grains, and real fields
/// have heavier tails: the elastic start of a biaxial test reaches 6–9. The contrast decides.)
pub const CLEAR: f64 = 6.0;

/// Why no band can be looked for.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BandError {
    /// Positions and displacements differ in number.
    #[error("{positions} positions but {displacements} displacements")]
    Lengths {
        /// Positions given.
        positions: usize,
        /// Displacements given.
        displacements: usize,
    },
    /// Too few particles have neighbours in two directions to give a local deformation.
    #[error("only {0} particles have a local deformation; at least 16 are needed")]
    TooFew(usize),
    /// The mean diameter is not a positive length.
    #[error("the mean diameter {0} is not a positive length")]
    Diameter(f64),
    /// The particles did not deform relative to each other.
    #[error("the displacement field has no shear: the particles moved as a rigid body")]
    Rigid,
}

/// The band found in a displacement field.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Band {
    /// Direction of the band's line, counter-clockwise from +x, in [0°, 180°).
    pub direction: f64,
    /// Its inclination to the x axis (the σ₃ direction), in [0°, 90°]: the angle of
    /// θ_C = 45° + φ/2 and θ_R = 45° + Ψ/2.
    pub inclination: f64,
    /// A point on the line: the offset along its normal (−sin θ, cos θ) times the normal.
    pub point: (f64, f64),
    /// Mean local shear of the sample.
    pub mean: f64,
    /// Windowed mean shear along the line.
    pub peak: f64,
    /// (peak − mean) in standard errors of a window of the line's weight.
    pub significance: f64,
    /// The largest excess (peak − mean)/mean of every searched direction, as (θ in degrees,
    /// excess): the band's signature against direction.
    pub profile: Vec<(f64, f64)>,
}

impl Band {
    /// Whether the band is clear: a contrast of at least [`CONTRAST`] and at least [`CLEAR`]
    /// standard errors.
    pub fn clear(&self) -> bool {
        self.contrast() >= CONTRAST && self.significance >= CLEAR
    }

    /// The shear localised along the band relative to the sample's mean: (peak − mean)/mean.
    pub fn contrast(&self) -> f64 {
        (self.peak - self.mean) / self.mean
    }
}

/// The local shear γ of each particle of the field (`None` where its neighbours within
/// [`RADIUS`] × `diameter` do not span two directions), from the affine map
/// G = (Σ Δu Δxᵀ)(Σ Δx Δxᵀ)⁻¹ of its neighbours' relative positions Δx to their relative
/// displacements Δu.
pub fn local_shear(positions: &[Vec2], displacements: &[Vec2], diameter: f64) -> Vec<Option<f64>> {
    let r2 = (RADIUS * diameter).powi(2);
    (0..positions.len())
        .map(|i| {
            let (mut a, mut b) = ([0.0f64; 3], [0.0f64; 4]);
            let mut count = 0usize;
            for j in 0..positions.len() {
                let dx = positions[j] - positions[i];
                let d2 = dx.norm_squared();
                if j == i || d2 > r2 {
                    continue;
                }
                let du = displacements[j] - displacements[i];
                a[0] += dx.x * dx.x;
                a[1] += dx.x * dx.y;
                a[2] += dx.y * dx.y;
                b[0] += du.x * dx.x;
                b[1] += du.x * dx.y;
                b[2] += du.y * dx.x;
                b[3] += du.y * dx.y;
                count += 1;
            }
            let det = a[0] * a[2] - a[1] * a[1];
            if count < 3 || det <= 1e-12 * (a[0] + a[2]).powi(2) {
                return None;
            }
            // G = B A⁻¹ with A⁻¹ = [a2 −a1; −a1 a0]/det.
            let g = [
                (b[0] * a[2] - b[1] * a[1]) / det,
                (-b[0] * a[1] + b[1] * a[0]) / det,
                (b[2] * a[2] - b[3] * a[1]) / det,
                (-b[2] * a[1] + b[3] * a[0]) / det,
            ];
            let exy = 0.5 * (g[1] + g[2]);
            Some(((g[0] - g[3]).powi(2) + 4.0 * exy * exy).sqrt())
        })
        .collect()
}

/// The band of the displacement field `displacements` at `positions` (the same particles,
/// in the same order; `diameter` the mean grain diameter): see the module's description.
pub fn find(positions: &[Vec2], displacements: &[Vec2], diameter: f64) -> Result<Band, BandError> {
    if positions.len() != displacements.len() {
        return Err(BandError::Lengths {
            positions: positions.len(),
            displacements: displacements.len(),
        });
    }
    if !(diameter > 0.0 && diameter.is_finite()) {
        return Err(BandError::Diameter(diameter));
    }
    let shear = local_shear(positions, displacements, diameter);
    let (x, g): (Vec<Vec2>, Vec<f64>) = positions
        .iter()
        .zip(&shear)
        .filter_map(|(&p, s)| s.map(|s| (p, s)))
        .unzip();
    if x.len() < 16 {
        return Err(BandError::TooFew(x.len()));
    }
    let n = g.len() as f64;
    let mean = g.iter().sum::<f64>() / n;
    let sd = (g.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    if mean <= 0.0 || sd <= 0.0 {
        return Err(BandError::Rigid);
    }
    let width = WIDTH * diameter;
    let steps = (180.0 / STEP).round() as usize;
    let mut best: Option<(f64, f64, f64, f64)> = None; // (excess, θ, offset, significance)
    let mut profile = Vec::with_capacity(steps);
    let mut s = vec![0.0; x.len()];
    for k in 0..steps {
        let theta = k as f64 * STEP;
        let (sin, cos) = theta.to_radians().sin_cos();
        let normal = Vec2::new(-sin, cos);
        for (si, p) in s.iter_mut().zip(&x) {
            *si = normal.dot(p);
        }
        let (lo, hi) = s
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let offsets = ((hi - lo) / (OFFSET_STEP * diameter)).ceil() as usize + 1;
        // (offset, Σw, Σw², Σwγ) of every window of this direction.
        let windows: Vec<(f64, f64, f64, f64)> = (0..offsets)
            .map(|m| {
                let s0 = lo + m as f64 * OFFSET_STEP * diameter;
                let (mut w1, mut w2, mut wg) = (0.0, 0.0, 0.0);
                for (si, gi) in s.iter().zip(&g) {
                    let z = (si - s0) / width;
                    if z.abs() < 4.0 {
                        let w = (-0.5 * z * z).exp();
                        w1 += w;
                        w2 += w * w;
                        wg += w * gi;
                    }
                }
                (s0, w1, w2, wg)
            })
            .collect();
        let fullest = windows.iter().map(|w| w.1).fold(0.0, f64::max);
        let mut here: Option<(f64, f64, f64)> = None;
        for &(s0, w1, w2, wg) in &windows {
            if w1 < LENGTH * fullest || w1 <= 0.0 {
                continue;
            }
            let excess = wg / w1 - mean;
            if here.is_none_or(|h| excess > h.0) {
                let n_eff = w1 * w1 / w2;
                here = Some((excess, s0, excess / (sd / n_eff.sqrt())));
            }
        }
        if let Some((excess, s0, z)) = here {
            profile.push((theta, excess / mean));
            if best.is_none_or(|b| excess > b.0) {
                best = Some((excess, theta, s0, z));
            }
        }
    }
    let Some((excess, theta, s0, z)) = best else {
        return Err(BandError::TooFew(x.len()));
    };
    let (sin, cos) = theta.to_radians().sin_cos();
    Ok(Band {
        direction: theta,
        inclination: if theta <= 90.0 { theta } else { 180.0 - theta },
        point: (-sin * s0, cos * s0),
        mean,
        peak: mean + excess,
        significance: z,
        profile,
    })
}

/// The Mohr–Coulomb inclination θ_C = 45° + φ/2 of a material of friction angle φ (degrees).
pub fn mohr_coulomb_angle(phi: f64) -> f64 {
    45.0 + 0.5 * phi
}

/// The Roscoe inclination θ_R = 45° + Ψ/2 of a material of dilatancy angle Ψ (degrees).
pub fn roscoe_angle(psi: f64) -> f64 {
    45.0 + 0.5 * psi
}

/// The dilatancy angle Ψ = arcsin(−dε_v/dε_γ) (degrees) over a biaxial test's (ε₁, ε₂)
/// samples, the engineering strains (L⁰ − L)/L⁰ of the box, compressions positive: the
/// least-squares slope of ε_v = ε̃₁ + ε̃₂ against ε_γ = ε̃₁ − ε̃₂ in the logarithmic strains
/// ε̃ = −ln(1 − ε), whose increments are the increments relative to the box's current size
/// that the thesis's definition takes (Sec. 3.3.2; at ε₁ = 0.2 the engineering strains would
/// overstate the dilation several times). Positive when the sample dilates. `None` for fewer
/// than 3 samples, no shear, or a strain ≥ 1.
pub fn dilatancy_angle(strains: &[(f64, f64)]) -> Option<f64> {
    if strains.len() < 3 || strains.iter().any(|s| s.0 >= 1.0 || s.1 >= 1.0) {
        return None;
    }
    let pts: Vec<(f64, f64)> = strains
        .iter()
        .map(|&(a, b)| {
            let (a, b) = (-(-a).ln_1p(), -(-b).ln_1p());
            (a - b, a + b)
        })
        .collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    Some((-sxy / sxx).clamp(-1.0, 1.0).asin().to_degrees())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// 30 × 30 grains of diameter 1 on a jittered square lattice centred on the origin.
    fn grains(seed: u64) -> Vec<Vec2> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..900)
            .map(|k| {
                Vec2::new(
                    (k % 30) as f64 - 14.5 + rng.random_range(-0.2..0.2),
                    (k / 30) as f64 - 14.5 + rng.random_range(-0.2..0.2),
                )
            })
            .collect()
    }

    /// A uniform compression ε₁ along y with the lateral expansion of a dilating sample, plus
    /// noise of `noise` in each component.
    fn affine(x: &[Vec2], noise: f64, seed: u64) -> Vec<Vec2> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        x.iter()
            .map(|p| {
                Vec2::new(
                    0.012 * p.x + noise * rng.random_range(-1.0..1.0),
                    -0.01 * p.y + noise * rng.random_range(-1.0..1.0),
                )
            })
            .collect()
    }

    /// `u` plus the slip of two blocks along the line through `point` at `angle` degrees: the
    /// grains above it move by `slip` along it, spread over a band one diameter either side.
    fn with_band(x: &[Vec2], u: &[Vec2], angle: f64, point: Vec2, slip: f64) -> Vec<Vec2> {
        let (sin, cos) = angle.to_radians().sin_cos();
        let (t, n) = (Vec2::new(cos, sin), Vec2::new(-sin, cos));
        x.iter()
            .zip(u)
            .map(|(p, u)| {
                let s = n.dot(&(p - point));
                u + t * (slip * (0.5 + 0.5 * (s / 1.0).clamp(-1.0, 1.0)))
            })
            .collect()
    }

    fn rotated(v: &[Vec2], degrees: f64) -> Vec<Vec2> {
        let (s, c) = degrees.to_radians().sin_cos();
        v.iter()
            .map(|p| Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y))
            .collect()
    }

    #[test]
    fn a_uniform_deformation_has_the_same_shear_everywhere() {
        let x = grains(1);
        let u = affine(&x, 0.0, 1);
        for g in local_shear(&x, &u, 1.0).into_iter().flatten() {
            assert!((g - 0.022).abs() < 1e-12, "{g}");
        }
    }

    #[test]
    fn the_slip_of_two_blocks_is_found_at_its_angle_and_place() {
        let x = grains(2);
        let u = affine(&x, 0.002, 2);
        for (angle, inclination) in [(55.0, 55.0), (125.0, 55.0), (35.0, 35.0), (100.0, 80.0)] {
            let point = Vec2::new(2.0, -1.0);
            let b = find(&x, &with_band(&x, &u, angle, point, 0.3), 1.0).unwrap();
            assert!((b.direction - angle).abs() <= 1.0, "{angle}: {b:?}");
            assert!((b.inclination - inclination).abs() <= 1.0);
            let (sin, cos) = angle.to_radians().sin_cos();
            let off = -sin * (b.point.0 - point.x) + cos * (b.point.1 - point.y);
            assert!(off.abs() <= 0.5, "{angle}: the line is {off} diameters off");
            assert!(b.clear() && b.contrast() > 1.0, "{b:?}");
        }
    }

    #[test]
    fn a_field_without_a_band_has_none_that_is_clear() {
        for seed in 0..4 {
            let x = grains(seed);
            let b = find(&x, &affine(&x, 0.002, seed), 1.0).unwrap();
            assert!(!b.clear(), "seed {seed}: {b:?}");
            assert!(b.significance > 0.0);
        }
    }

    #[test]
    fn turning_the_sample_turns_the_band_and_mirroring_keeps_its_inclination() {
        let x = grains(5);
        let u = with_band(&x, &affine(&x, 0.002, 5), 58.0, Vec2::zeros(), 0.3);
        let b = find(&x, &u, 1.0).unwrap();
        let turned = find(&rotated(&x, 20.0), &rotated(&u, 20.0), 1.0).unwrap();
        assert!(
            (turned.direction - b.direction - 20.0).abs() <= 1.0,
            "{} → {}",
            b.direction,
            turned.direction
        );
        let mirror = |v: &[Vec2]| v.iter().map(|p| Vec2::new(-p.x, p.y)).collect::<Vec<_>>();
        let m = find(&mirror(&x), &mirror(&u), 1.0).unwrap();
        assert!((m.direction - (180.0 - b.direction)).abs() <= 1.0);
        assert!((m.inclination - b.inclination).abs() <= 1.0);
    }

    #[test]
    fn bad_fields_are_refused() {
        let x = grains(6);
        assert_eq!(
            find(&x, &x[..10], 1.0),
            Err(BandError::Lengths {
                positions: 900,
                displacements: 10
            })
        );
        assert_eq!(find(&x, &x, 0.0), Err(BandError::Diameter(0.0)));
        let rigid: Vec<Vec2> = x.iter().map(|_| Vec2::new(0.1, -0.2)).collect();
        assert_eq!(find(&x, &rigid, 1.0), Err(BandError::Rigid));
        assert!(matches!(
            find(&x[..8], &x[..8], 1.0),
            Err(BandError::TooFew(n)) if n <= 8
        ));
    }

    #[test]
    fn dilatancy_and_the_two_angles() {
        // In logarithmic strains ε̃₂ = −2 ε̃₁ + const: dε_v/dε_γ = (1 − 2)/(1 + 2) = −1/3.
        let engineering = |log: f64| 1.0 - (-log).exp();
        let s: Vec<(f64, f64)> = (0..10)
            .map(|k| {
                let e1 = 0.1 + 0.01 * k as f64;
                (engineering(e1), engineering(-0.2 - 2.0 * 0.01 * k as f64))
            })
            .collect();
        let psi = dilatancy_angle(&s).unwrap();
        assert!(
            (psi - (1.0f64 / 3.0).asin().to_degrees()).abs() < 1e-9,
            "{psi}"
        );
        assert_eq!(dilatancy_angle(&s[..2]), None);
        // The same engineering strains read as small strains would give asin(0.39), not 1/3.
        let small = |&(a, b): &(f64, f64)| (a - b, a + b);
        let (first, last) = (small(&s[0]), small(&s[9]));
        let naive = -(last.1 - first.1) / (last.0 - first.0);
        assert!(naive > 0.37, "{naive}");
        assert_eq!(mohr_coulomb_angle(26.0), 58.0);
        assert_eq!(roscoe_angle(0.0), 45.0);
    }
}
