//! Periodic axes (Sec. 2.6.2).
//!
//! Positions are never wrapped in the state: a particle that crosses the seam keeps its unwrapped
//! coordinate, so a pair's relative position, and with it its contact history, is continuous
//! across the seam. Only the link cells see wrapped coordinates, and a pair interacts through the
//! minimum image, which is unique because a periodic length must exceed twice the interaction
//! range.

use crate::math::{round, Real, Vec2};
use serde::{Deserialize, Serialize};

/// Periodic lengths of the domain: `None` for an open axis.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Periodic {
    /// Period L_x along x (m), the shear-cell axis.
    pub lx: Option<Real>,
    /// Period L_y along y (m), for fully periodic packings.
    pub ly: Option<Real>,
}

impl Periodic {
    /// Whether any axis is periodic.
    pub fn any(&self) -> bool {
        self.lx.is_some() || self.ly.is_some()
    }

    /// The image shift to add to `d = r_j − r_i` to get the minimum-image separation.
    #[inline(always)]
    pub fn image_shift(&self, d: Vec2) -> Vec2 {
        self.shift(self.image(d))
    }

    /// The minimum image of `d = r_j − r_i` as whole periods per axis, k = round(d/L) (+0 on an
    /// open axis): what a pair keeps instead of its shift, half the bytes. Single precision
    /// holds every whole number below 2²⁴ periods, and the sign of a zero, exactly.
    #[inline(always)]
    pub fn image(&self, d: Vec2) -> [f32; 2] {
        let k = |l: Option<Real>, x: Real| l.map_or(0.0, |l| round(x / l) as f32);
        [k(self.lx, d.x), k(self.ly, d.y)]
    }

    /// The shift k · (−L) of image `k` (+0 on an open axis): bit for bit the shift
    /// [`Self::image_shift`] gives for the separation `k` was taken from, the sign of a zero
    /// included, without a branch on the axes.
    #[inline(always)]
    pub fn shift(&self, k: [f32; 2]) -> Vec2 {
        let neg = |l: Option<Real>| l.map_or(0.0, |l| -l);
        Vec2::new(
            Real::from(k[0]) * neg(self.lx),
            Real::from(k[1]) * neg(self.ly),
        )
    }

    /// Coordinate wrapped into [0, L) along each periodic axis.
    #[inline(always)]
    pub fn wrap(&self, r: Vec2) -> Vec2 {
        Vec2::new(
            self.lx.map_or(r.x, |l| r.x.rem_euclid(l)),
            self.ly.map_or(r.y, |l| r.y.rem_euclid(l)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A pair's image gives back, bit for bit, the shift −L round(d/L) it was taken from:
    /// negative zeros (d just below 0), whole periods far from the seam and open axes.
    #[test]
    fn the_image_gives_back_the_shift_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let p = Periodic {
            lx: Some(0.37),
            ly: None,
        };
        let both = Periodic {
            lx: Some(0.37),
            ly: Some(1.9e-2),
        };
        let mut d: Vec<Vec2> = (0..20_000)
            .map(|_| {
                let scale = 10f64.powi(rng.random_range(-6..4));
                Vec2::new(
                    rng.random_range(-1.0..1.0) * scale,
                    rng.random_range(-1.0..1.0) * scale,
                )
            })
            .collect();
        d.extend([
            Vec2::new(-0.0, -0.0),
            Vec2::new(0.0, 0.0),
            Vec2::new(-1e-300, 1e-300),
        ]);
        for periodic in [p, both, Periodic::default()] {
            for &d in &d {
                let direct = |l: Option<Real>, x: Real| l.map_or(0.0, |l| -l * round(x / l));
                let expected = [direct(periodic.lx, d.x), direct(periodic.ly, d.y)];
                let got = periodic.shift(periodic.image(d));
                assert_eq!(
                    [got.x.to_bits(), got.y.to_bits()],
                    [expected[0].to_bits(), expected[1].to_bits()],
                    "d = {d:?} in {periodic:?}"
                );
            }
        }
    }
}
