//! Exact-reject test for the polygon contact (Sec. 2.2): a separating axis that proves two
//! convex polygons disjoint, so that [`clip`](super::clip::clip) is skipped for the near misses
//! of the Verlet list (pairs whose halo circles overlap while the polygons do not, Sec. 2.5).
//!
//! The test only ever rejects: a pair it does not prove separated is clipped as before, so the
//! contacts found, and every bit of their geometry, are those of the clip alone. A proof needs a
//! gap wider than [`SEPARATION_MARGIN`] times the pair's size, far above the rounding of both the
//! projections here and the clip's intersection points, so a pair the clip would find
//! overlapping (even by a sliver at its area threshold) is never rejected.
//!
//! A near miss stays a near miss for many steps, separated by the same edge: the pair
//! remembers that edge ([`SeparatingEdge`], kept in its contact history) and tries it first.

use crate::math::{cross, Real, Vec2};
use serde::{Deserialize, Serialize};

/// Smallest gap, relative to the pair's extent from i's centroid, that counts as a separation.
pub const SEPARATION_MARGIN: Real = 1e-9;

/// The edge whose normal last proved a pair disjoint, tried first at the pair's next test.
///
/// The polygons move little between steps, so the edge that separated a near miss almost
/// always still does: one pass over the other polygon's vertices then replaces the two support
/// searches of [`separated`]. It is only a guess: a hint that no longer separates (or that is
/// [`SeparatingEdge::NONE`]) falls back to the full test, so it changes which pairs are
/// clipped, never a contact.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeparatingEdge(u8);

impl SeparatingEdge {
    /// No remembered edge.
    pub const NONE: Self = Self(0);
    const J: u8 = 0x80;

    /// Edge k (from vertex k to k + 1) of polygon i.
    pub fn of_i(k: usize) -> Self {
        Self(1 + k as u8)
    }

    /// Edge k (from vertex k to k + 1) of polygon j.
    pub fn of_j(k: usize) -> Self {
        Self(Self::J | k as u8)
    }
}

/// Whether an axis among the centre line and the edge normals at the two support vertices along
/// it proves polygons i and j disjoint (both counter-clockwise, world frame; j's vertices taken at
/// its periodic image `shift_j`, `d` = r_j − r_i from i's centroid `ri`).
///
/// Two disjoint convex polygons are always separated along one of their edge normals; the
/// edges that face each other across the centre line are the likely ones, and the centre line
/// itself is the cheapest to test. `false` means only "not proven", never "overlapping".
#[inline]
pub fn separated(pi: &[Vec2], pj: &[Vec2], ri: Vec2, shift_j: Vec2, d: Vec2) -> bool {
    separating(pi, pj, ri, shift_j, d, false).is_some()
}

/// [`separated`], trying the edge `hint` first and updating it to the edge that proved the
/// pair disjoint ([`SeparatingEdge::NONE`] when none did, or only the centre line).
#[inline]
pub fn separated_hinted(
    pi: &[Vec2],
    pj: &[Vec2],
    ri: Vec2,
    shift_j: Vec2,
    d: Vec2,
    hint: &mut SeparatingEdge,
) -> bool {
    let off = shift_j - ri;
    let k = (hint.0 & !SeparatingEdge::J) as usize;
    let proven = if hint.0 & SeparatingEdge::J != 0 {
        k < pj.len() && {
            let b = pj[if k + 1 == pj.len() { 0 } else { k + 1 }];
            edge_separates(pj[k] + off, b + off, pi.iter().map(|p| p - ri))
        }
    } else {
        (1..=pi.len()).contains(&k) && {
            let k = k - 1;
            let b = pi[if k + 1 == pi.len() { 0 } else { k + 1 }];
            edge_separates(pi[k] - ri, b - ri, pj.iter().map(|p| p + off))
        }
    };
    if proven {
        return true;
    }
    match separating(pi, pj, ri, shift_j, d, true) {
        Some(edge) => {
            *hint = edge;
            true
        }
        None => {
            *hint = SeparatingEdge::NONE;
            false
        }
    }
}

/// Whether every point lies beyond the counter-clockwise edge a→b by more than
/// [`SEPARATION_MARGIN`] times the extent of the points and the edge from the origin: the
/// margin of [`separated`], with the extent measured over the points this test compares.
#[inline(always)]
fn edge_separates(a: Vec2, b: Vec2, points: impl Iterator<Item = Vec2>) -> bool {
    let e = b - a;
    let mut hi = Real::NEG_INFINITY;
    let mut q2 = a.norm_squared().max(b.norm_squared());
    for q in points {
        let c = cross(e, q - a);
        hi = if c > hi { c } else { hi };
        let r2 = q.norm_squared();
        q2 = if r2 > q2 { r2 } else { q2 };
    }
    let tol2 = SEPARATION_MARGIN * SEPARATION_MARGIN * 4.0 * q2;
    hi < 0.0 && hi * hi > tol2 * e.norm_squared()
}

/// The test of [`separated`], with the edge that proved the pair disjoint
/// ([`SeparatingEdge::NONE`] for the centre line). With `learn`, a pair the centre line
/// separates still has its two edges tried, so that it gets an edge to remember: the centre
/// line needs both support searches at every step, an edge only one pass.
#[inline]
fn separating(
    pi: &[Vec2],
    pj: &[Vec2],
    ri: Vec2,
    shift_j: Vec2,
    d: Vec2,
    learn: bool,
) -> Option<SeparatingEdge> {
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
    let by_centre_line = gap > 0.0 && gap * gap > tol2 * d.norm_squared();
    if by_centre_line && !learn {
        return Some(SeparatingEdge::NONE);
    }
    let prev = |k: usize, n: usize| if k == 0 { n - 1 } else { k - 1 };
    let next = |k: usize, n: usize| if k + 1 == n { 0 } else { k + 1 };
    // At each support vertex, the edge whose outward normal leans further towards the other.
    let (a, b, edge) = {
        let (p0, p1, p2) = (pi[prev(ki, ni)], pi[ki], pi[next(ki, ni)]);
        if lean(p1 - p0, p2 - p1, -d) {
            (p0 - ri, p1 - ri, prev(ki, ni))
        } else {
            (p1 - ri, p2 - ri, ki)
        }
    };
    if beyond_edge(a, b, pj.iter().map(|p| p + off), tol2) {
        return Some(SeparatingEdge::of_i(edge));
    }
    let (a, b, edge) = {
        let (p0, p1, p2) = (pj[prev(kj, nj)], pj[kj], pj[next(kj, nj)]);
        if lean(p1 - p0, p2 - p1, d) {
            (p0 + off, p1 + off, prev(kj, nj))
        } else {
            (p1 + off, p2 + off, kj)
        }
    };
    if beyond_edge(a, b, pi.iter().map(|p| p - ri), tol2) {
        return Some(SeparatingEdge::of_j(edge));
    }
    by_centre_line.then_some(SeparatingEdge::NONE)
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
