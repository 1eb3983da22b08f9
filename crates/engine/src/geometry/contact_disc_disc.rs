//! Disc–disc contact: linear penetration δ along the line of centres (Chapter 6).

use super::ContactGeometry;
use crate::math::{Real, Vec2};

/// Contact of disc i (centre `ri`, radius `ai`) with disc j (centre `rj` including any periodic
/// shift, radius `aj`). The contact point lies mid-overlap on the line of centres: the branch
/// length from i is a_i − δ/2. Coincident centres give no contact (the normal is undefined).
#[inline]
pub fn disc_disc(ri: Vec2, ai: Real, rj: Vec2, aj: Real) -> Option<ContactGeometry> {
    let d = rj - ri;
    let dist2 = d.norm_squared();
    let sum = ai + aj;
    if dist2 >= sum * sum || dist2 == 0.0 {
        return None;
    }
    let dist = dist2.sqrt();
    let normal = d / dist;
    let delta = sum - dist;
    Some(ContactGeometry {
        overlap: delta,
        branch_i: normal * (ai - 0.5 * delta),
        normal,
        tangent: Vec2::new(normal.y, -normal.x),
    })
}
