//! Pure contact geometry: what touches, where and in which direction. Knows nothing of forces.
//!
//! One file per shape pair, in the manner of parry's `query/contact/`. Every function takes the
//! positions it needs and returns a [`ContactGeometry`] (or `None` when the shapes do not touch).

pub mod clip;
pub mod contact_disc_disc;
pub mod contact_disc_wall;
pub mod contact_polygon_polygon;
pub mod contact_polygon_wall;
pub mod separation;

use crate::math::{Real, Vec2};
use serde::{Deserialize, Serialize};

/// The geometric description of one contact between particles i and j.
///
/// `normal` points from i to j; `tangent` is the contact-line direction with
/// `perp(tangent) == normal`. `branch_i` is the vector from i's centroid to the contact point
/// (the branch vector l_i of Eq. 2.1b); the caller derives l_j from the centre distance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactGeometry {
    /// Overlap measure: area A for polygons (m²), penetration δ for discs (m).
    pub overlap: Real,
    /// Branch vector from i's centroid to the contact point.
    pub branch_i: Vec2,
    /// Unit normal n̂, from i towards j.
    pub normal: Vec2,
    /// Unit tangent t̂ along the contact line S (Sec. 2.2).
    pub tangent: Vec2,
}

impl ContactGeometry {
    /// The same contact with n̂ and t̂ reversed if n̂ points against `previous`, the normal the
    /// pair had at the last step.
    ///
    /// For a regular contact S changes continuously and never turns by 90° in one step, so this
    /// changes nothing. In the degenerate cases it keeps the orientation continuous where the
    /// geometry alone cannot: when the contact line passes through zero (a strip pushed across a
    /// polygon so that the chords cancel, or the blended fallback line crossing zero) or the
    /// centre-line fallback turns as one centroid passes the other inside a containment. The
    /// spring ξ, a scalar along t̂, then keeps its meaning too.
    #[inline(always)]
    pub fn oriented_like(self, previous: Vec2) -> Self {
        if self.normal.dot(&previous) < 0.0 {
            Self {
                normal: -self.normal,
                tangent: -self.tangent,
                ..self
            }
        } else {
            self
        }
    }
}
