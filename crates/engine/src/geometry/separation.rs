//! Exact-reject test for the polygon contact (Sec. 2.2): a separating axis that proves two
//! convex polygons disjoint, so that [`clip`](super::clip::clip) is skipped for the near misses
//! of the Verlet list (pairs whose halo circles overlap while the polygons do not, Sec. 2.5).
//!
//! The test only ever rejects: a pair it does not prove separated is clipped as before, so the
//! contacts found, and every bit of their geometry, are those of the clip alone. A proof needs a
//! gap wider than [`SEPARATION_MARGIN`] times the pair's size, far above the rounding of both the
//! projections here and the clip's intersection points, so a pair the clip would find
//! overlapping (even by a sliver at its area threshold) is never rejected.

use crate::math::{cross, Real, Vec2};

/// Smallest gap, relative to the pair's extent from i's centroid, that counts as a separation.
pub const SEPARATION_MARGIN: Real = 1e-9;

/// Whether an axis among the centre line and the edge normals at the two support vertices along
/// it proves polygons i and j disjoint (both counter-clockwise, world frame; j's vertices taken at
/// its periodic image `shift_j`, `d` = r_j − r_i from i's centroid `ri`).
///
/// Two disjoint convex polygons are always separated along one of their edge normals; the
/// edges that face each other across the centre line are the likely ones, and the centre line
/// itself is the cheapest to test. `false` means only "not proven", never "overlapping".
#[inline]
pub fn separated(pi: &[Vec2], pj: &[Vec2], ri: Vec2, shift_j: Vec2, d: Vec2) -> bool {
    let off = shift_j - ri;
    let (ni, nj) = (pi.len(), pj.len());
    let (mut hi_i, mut ki, mut q2) = (Real::NEG_INFINITY, 0, 0.0 as Real);
    for (k, p) in pi.iter().enumerate() {
        let q = p - ri;
        let s = q.dot(&d);
        let r2 = q.norm_squared();
        q2 = if r2 > q2 { r2 } else { q2 };
        let up = s > hi_i;
        hi_i = if up { s } else { hi_i };
        ki = if up { k } else { ki };
    }
    let (mut lo_j, mut kj) = (Real::INFINITY, 0);
    for (k, p) in pj.iter().enumerate() {
        let q = p + off;
        let s = q.dot(&d);
        let r2 = q.norm_squared();
        q2 = if r2 > q2 { r2 } else { q2 };
        let down = s < lo_j;
        lo_j = if down { s } else { lo_j };
        kj = if down { k } else { kj };
    }
    // Every point compared below lies within 2 sqrt(q2) of every other.
    let tol2 = SEPARATION_MARGIN * SEPARATION_MARGIN * 4.0 * q2;
    let gap = lo_j - hi_i;
    if gap > 0.0 && gap * gap > tol2 * d.norm_squared() {
        return true;
    }
    let prev = |k: usize, n: usize| if k == 0 { n - 1 } else { k - 1 };
    let next = |k: usize, n: usize| if k + 1 == n { 0 } else { k + 1 };
    // At each support vertex, the edge whose outward normal leans further towards the other.
    let (a, b) = {
        let (p0, p1, p2) = (pi[prev(ki, ni)], pi[ki], pi[next(ki, ni)]);
        if lean(p1 - p0, p2 - p1, -d) {
            (p0 - ri, p1 - ri)
        } else {
            (p1 - ri, p2 - ri)
        }
    };
    if beyond_edge(a, b, pj.iter().map(|p| p + off), tol2) {
        return true;
    }
    let (a, b) = {
        let (p0, p1, p2) = (pj[prev(kj, nj)], pj[kj], pj[next(kj, nj)]);
        if lean(p1 - p0, p2 - p1, d) {
            (p0 + off, p1 + off)
        } else {
            (p1 + off, p2 + off)
        }
    };
    beyond_edge(a, b, pi.iter().map(|p| p - ri), tol2)
}

/// Whether the outward normal of counter-clockwise edge `e0` makes a smaller angle with `-w` than
/// that of `e1` (`w` = −d for i, d for j), compared without square roots.
#[inline(always)]
fn lean(e0: Vec2, e1: Vec2, w: Vec2) -> bool {
    let (c0, c1) = (cross(e0, w), cross(e1, w));
    c0 * c0.abs() * e1.norm_squared() >= c1 * c1.abs() * e0.norm_squared()
}

/// Whether every point lies on the outer (right) side of the counter-clockwise edge a→b by more
/// than the margin `sqrt(tol2)`.
#[inline(always)]
fn beyond_edge(a: Vec2, b: Vec2, points: impl Iterator<Item = Vec2>, tol2: Real) -> bool {
    let e = b - a;
    let mut hi = Real::NEG_INFINITY;
    for q in points {
        let c = cross(e, q - a);
        hi = if c > hi { c } else { hi };
    }
    hi < 0.0 && hi * hi > tol2 * e.norm_squared()
}
