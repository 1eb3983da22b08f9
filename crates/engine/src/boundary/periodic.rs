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
        let sx = self.lx.map_or(0.0, |l| -l * round(d.x / l));
        let sy = self.ly.map_or(0.0, |l| -l * round(d.y / l));
        Vec2::new(sx, sy)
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
