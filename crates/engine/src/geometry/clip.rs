//! Overlap polygon of two convex polygons with edge provenance: by Sutherland–Hodgman clipping
//! ([`clip`], [`clip_slab`]) or, for the usual contact of two boundary intersection points,
//! built from the two boundary chains that face each other ([`clip_chains`]).
//!
//! Every output vertex carries the tag of the boundary piece that leaves it: an edge of polygon i
//! (`tag < J_TAG`) or a clipping edge of polygon j (`tag >= J_TAG`). The overlap boundary is thus
//! split into *i-chains* (i's boundary inside j) and *j-chains* (j's boundary inside i); the
//! intersection points P1, P2, … of Sec. 2.2 are exactly the vertices where the tag class changes.
//! Fixed-size stack buffers: no allocation in the step loop.

use crate::math::{cross, Real, Vec2};
use crate::shape::MAX_VERTICES;
use serde::{Deserialize, Serialize};

/// Tags at or above this value mark edges that lie on polygon j's boundary.
pub const J_TAG: u64 = 128;
/// Buffer capacity: each clip adds at most two vertices even under rounding.
pub(crate) const CLIP_CAPACITY: usize = 3 * MAX_VERTICES + 2;

/// One vertex of the overlap polygon and the provenance of the edge that leaves it.
#[derive(Debug, Clone, Copy, Default)]
pub struct ClipVertex {
    /// Position, relative to the origin passed to [`clip`].
    pub p: Vec2,
    /// Edge tag: `< J_TAG` for an edge of i, `>= J_TAG` for an edge of j. A full word, so that
    /// a vertex has no padding and copies as three words: copying a byte tag's padding cost
    /// a stalled store-to-load forwarding per kept vertex.
    pub tag: u64,
}

/// Scratch space for [`clip`]; reuse one per thread.
#[derive(Debug, Clone)]
pub struct ClipBuffer {
    a: [ClipVertex; CLIP_CAPACITY],
    b: [ClipVertex; CLIP_CAPACITY],
    d: [Real; CLIP_CAPACITY],
    n: usize,
    in_a: bool,
}

impl Default for ClipBuffer {
    fn default() -> Self {
        Self {
            a: [ClipVertex::default(); CLIP_CAPACITY],
            b: [ClipVertex::default(); CLIP_CAPACITY],
            d: [0.0; CLIP_CAPACITY],
            n: 0,
            in_a: true,
        }
    }
}

impl ClipBuffer {
    /// The overlap polygon of the last [`clip`], counter-clockwise.
    pub fn vertices(&self) -> &[ClipVertex] {
        if self.in_a {
            &self.a[..self.n]
        } else {
            &self.b[..self.n]
        }
    }
}

/// Clip convex polygon i by convex polygon j (both counter-clockwise, world frame); j's vertices
/// are first translated by `shift_j` (periodic image). Output coordinates are relative to
/// `origin`. Returns the number of overlap vertices (0 when the polygons are disjoint).
#[inline]
pub fn clip(pi: &[Vec2], pj: &[Vec2], origin: Vec2, shift_j: Vec2, buf: &mut ClipBuffer) -> usize {
    let ni = pi.len();
    let mut r2 = 0.0;
    for (k, p) in pi.iter().enumerate() {
        let q = p - origin;
        r2 = q.norm_squared().max(r2);
        buf.a[k] = ClipVertex {
            p: q,
            tag: k as u64,
        };
    }
    let mut n = ni;
    let mut in_a = true;
    let off = shift_j - origin;
    let nj = pj.len();
    for m in 0..nj {
        let qa = pj[m] + off;
        let qb = pj[if m + 1 == nj { 0 } else { m + 1 }] + off;
        let e = qb - qa;
        // The clipped polygon stays inside i, so a clip line farther than i's reach from the
        // origin keeps or removes it whole: decide without visiting the vertices.
        let d0 = cross(qa, e);
        if d0 * d0 > e.norm_squared() * r2 {
            if d0 > 0.0 {
                continue;
            }
            buf.n = 0;
            buf.in_a = in_a;
            return 0;
        }
        if !buf.cut(&mut n, &mut in_a, qa, e, J_TAG + m as u64) {
            return 0;
        }
    }
    buf.n = n;
    buf.in_a = in_a;
    n
}

/// The overlap polygon of [`clip`], computed inside the slab along `axis` where the two
/// polygons can meet.
///
/// For a unit vector `axis`, i ∩ j lies in the slab lo ≤ axis·x ≤ hi between j's nearest and
/// i's farthest extent along it, which is thin when `axis` is near the contact normal (from i
/// towards j). So i is first cut down to its cap beyond lo (less a margin far above rounding),
/// and only the edges of j that reach below hi clip it: the part of j below hi is the
/// intersection of those edges' half-planes with one that holds all of i. The overlap is
/// exactly that of [`clip`] in exact arithmetic; in floating point its vertices differ by
/// rounding, because the cap's chord and the skipped edges change the order of the cuts. A pair
/// of touching grains overlaps by a small fraction of either, so the cap has 3–4 vertices where
/// i has 6–7, and two or three edges of j clip it where [`clip`] tries most of j's edges. A pair
/// disjoint along `axis` gives 0 at once. The chord's pieces, if rounding leaves any, are tagged
/// as i's edges ([`CHORD_TAG`]), so the contact line S is that of the true overlap.
#[inline]
pub fn clip_slab(
    pi: &[Vec2],
    pj: &[Vec2],
    origin: Vec2,
    shift_j: Vec2,
    axis: Vec2,
    buf: &mut ClipBuffer,
) -> usize {
    in_slab(pi, pj, origin, shift_j, axis, buf, 0, |slab, buf| {
        clip_within(slab, pi, pj, origin, buf)
    })
}

/// The overlap of [`clip_slab`] once the two polygons are known to meet along the axis.
#[inline(always)]
fn clip_within(slab: &Slab, pi: &[Vec2], pj: &[Vec2], origin: Vec2, buf: &mut ClipBuffer) -> usize {
    let (ni, nj) = (pi.len(), pj.len());
    let Slab {
        ref si,
        ref sj,
        lo_i,
        hi,
        lo,
        off,
        ..
    } = *slab;
    let margin = SLAB_MARGIN * (hi - lo_i);
    let level = lo - margin;
    let mut n = 0;
    for k in 0..ni {
        let k1 = if k + 1 == ni { 0 } else { k + 1 };
        let (ta, tb) = (si[k] - level, si[k1] - level);
        let (va, vb) = (pi[k] - origin, pi[k1] - origin);
        if ta >= 0.0 {
            buf.a[n] = ClipVertex {
                p: va,
                tag: k as u64,
            };
            n += 1;
            if tb < 0.0 {
                buf.a[n] = ClipVertex {
                    p: va + (vb - va) * (ta / (ta - tb)),
                    tag: CHORD_TAG,
                };
                n += 1;
            }
        } else if tb >= 0.0 {
            buf.a[n] = ClipVertex {
                p: va + (vb - va) * (ta / (ta - tb)),
                tag: k as u64,
            };
            n += 1;
        }
    }
    if n < 3 {
        return 0;
    }
    let mut in_a = true;
    let reach = hi + margin;
    for m in 0..nj {
        let m1 = if m + 1 == nj { 0 } else { m + 1 };
        if sj[m].min(sj[m1]) > reach {
            continue;
        }
        let qa = pj[m] + off;
        let e = pj[m1] + off - qa;
        if !buf.cut(&mut n, &mut in_a, qa, e, J_TAG + m as u64) {
            return 0;
        }
    }
    buf.n = n;
    buf.in_a = in_a;
    n
}

/// Tag of the chord that closes i's cap in [`clip_slab`]: an edge of i's class, so that it never
/// counts towards S.
pub const CHORD_TAG: u64 = J_TAG - 1;
/// Margin of [`clip_slab`]'s cap below j's nearest extent, relative to i's width along the axis:
/// far above the rounding of the projections, so the chord lies outside j.
pub const SLAB_MARGIN: Real = 1e-9;

impl ClipBuffer {
    /// Clip the current polygon (`n` vertices, in `a` or `b` as `in_a` says) by the line through
    /// `qa` along `e`, keeping its left side; new vertices on the line get `jtag`. Returns false,
    /// with the buffer emptied, when nothing is left.
    #[inline(always)]
    fn cut(&mut self, n: &mut usize, in_a: &mut bool, qa: Vec2, e: Vec2, jtag: u64) -> bool {
        let (cur, nxt) = if *in_a {
            (&self.a, &mut self.b)
        } else {
            (&self.b, &mut self.a)
        };
        let mut all_in = true;
        let mut all_out = true;
        for (v, dk) in cur[..*n].iter().zip(self.d.iter_mut()) {
            *dk = cross(e, v.p - qa);
            all_in &= *dk >= 0.0;
            all_out &= *dk < 0.0;
        }
        if all_out {
            self.n = 0;
            self.in_a = *in_a;
            return false;
        }
        if all_in {
            return true;
        }
        let mut o = 0;
        for k in 0..*n {
            let k1 = if k + 1 == *n { 0 } else { k + 1 };
            let (va, da) = (cur[k], self.d[k]);
            let (vb, db) = (cur[k1], self.d[k1]);
            if da >= 0.0 {
                nxt[o] = va;
                o += 1;
                if db < 0.0 {
                    let t = da / (da - db);
                    nxt[o] = ClipVertex {
                        p: va.p + (vb.p - va.p) * t,
                        tag: jtag,
                    };
                    o += 1;
                }
            } else if db >= 0.0 {
                let t = da / (da - db);
                nxt[o] = ClipVertex {
                    p: va.p + (vb.p - va.p) * t,
                    tag: va.tag,
                };
                o += 1;
            }
        }
        *n = o;
        *in_a = !*in_a;
        if o < 3 {
            self.n = 0;
            self.in_a = *in_a;
            return false;
        }
        true
    }
}

/// Area, centroid and contact-line vector S of an overlap polygon.
///
/// S is the sum of the j-chain edges, which telescopes to P1P2 (+ P3P4 + P5P6) with the points
/// numbered along the overlap boundary from the start of a j-chain (Sec. 2.2, Fig. 2.2). Because
/// a chain that splits keeps its chord sum and a new chain is born with zero length, S changes
/// continuously when the number of intersection points changes.
#[inline]
pub fn area_centroid_line(v: &[ClipVertex]) -> (Real, Vec2, Vec2) {
    let o = v[0].p;
    let mut a2 = 0.0;
    let mut c = Vec2::zeros();
    let mut s = Vec2::zeros();
    let mut edge = |p: Vec2, q: Vec2, tag: u64| {
        let w = cross(p, q);
        a2 += w;
        c += (p + q) * w;
        // Masked rather than branched on (which edges are j's differs from pair to pair):
        // adding +0 leaves every bit of the sum as it is.
        s += (q - p) * ((tag >= J_TAG) as u8 as Real);
    };
    // Each edge starts where the last ended: the first at v[0] − o, which is +0 exactly for
    // finite coordinates, and the last ends there.
    let mut p = Vec2::zeros();
    for w in v.windows(2) {
        let q = w[1].p - o;
        edge(p, q, w[0].tag);
        p = q;
    }
    edge(p, Vec2::zeros(), v[v.len() - 1].tag);
    if a2 <= 0.0 {
        return (0.0, o, s);
    }
    (0.5 * a2, o + c / (3.0 * a2), s)
}

/// The contact-line vector S and the moment M = ∫ x × n̂_j dl of j's boundary inside i (x
/// relative to the overlap's frame origin, n̂_j j's outward normal), of an overlap polygon.
///
/// Along a j-chain edge from p to q, n̂_j dl integrates to the edge turned by −90° and
/// ∫ x × n̂_j dl to −(|q|² − |p|²)/2, so M telescopes, like S, to the intersection points:
/// M = −½ Σ (|P2|² − |P1|²) over the j-chains. ∫ n̂_j dl = (S_y, −S_x) is ∂A/∂r_j and
/// M − r_j × (S_y, −S_x) is ∂A/∂θ_j, the derivatives of the overlap area that
/// [`crate::contact::NormalModel::Potential`] takes its force and torque from.
pub fn chain_line_and_moment(v: &[ClipVertex]) -> (Vec2, Real) {
    let n = v.len();
    let o = v[0].p;
    let mut s = Vec2::zeros();
    let mut m = 0.0;
    for k in 0..n {
        if v[k].tag < J_TAG {
            continue;
        }
        let k1 = if k + 1 == n { 0 } else { k + 1 };
        let p = v[k].p - o;
        let q = v[k1].p - o;
        s += q - p;
        m -= 0.5 * (q.norm_squared() - p.norm_squared());
    }
    (s, m + cross(o, Vec2::new(s.y, -s.x)))
}

/// Intersection points of the two boundaries, in counter-clockwise order along the overlap
/// boundary starting at the beginning of a j-chain (so pairs (P1,P2), (P3,P4), … span j-chains).
pub fn intersection_points(v: &[ClipVertex]) -> Vec<Vec2> {
    let n = v.len();
    let is_j = |k: usize| v[k].tag >= J_TAG;
    let crossings: Vec<usize> = (0..n)
        .filter(|&k| is_j((k + n - 1) % n) != is_j(k))
        .collect();
    let start = crossings.iter().position(|&k| is_j(k)).unwrap_or(0);
    (0..crossings.len())
        .map(|m| v[crossings[(start + m) % crossings.len()]].p)
        .collect()
}

/// The overlap polygon of [`clip_slab`] for the usual contact, built from the two boundary
/// chains that face each other across the slab along `axis` instead of by clipping; `None`
/// where the contact is not of that kind, and the caller clips.
///
/// The chain I is i's boundary from its last vertex below j's nearest extent lo along `axis`,
/// over its farthest vertex, to the next vertex below lo; the chain J is j's boundary from its
/// last vertex beyond i's farthest extent hi, over its nearest, to the next beyond hi. The
/// overlap lies in the slab between lo and hi, where i is bounded by I's edges and j by J's, so
/// a vertex of I is inside j when it is inside every edge of J, and the other way round. When
/// the vertices of I inside j form one run, those of J inside i one run, and the edge leaving
/// each run meets the edge entering the other within both, the two boundaries cross exactly
/// twice (Sec. 2.2, Fig. 2.2), at P_a and P_b, and the overlap is P_a, I's run, P_b, J's run.
/// That is the contact of two grains touching at a vertex or across an edge. Each crossing is
/// one intersection of two segments, and no vertex outside the overlap is interpolated. Anything
/// else returns `None`: a polygon wholly in the slab, a needle across the other (four
/// crossings), an overlap without a vertex of either polygon, parallel crossing edges, or
/// rounding that breaks the checks. The vertices and their tags (the edge leaving each vertex,
/// on i or on j) are those of [`clip`] up to rounding.
#[inline]
pub fn clip_chains(
    pi: &[Vec2],
    pj: &[Vec2],
    origin: Vec2,
    shift_j: Vec2,
    axis: Vec2,
    buf: &mut ClipBuffer,
) -> Option<usize> {
    in_slab(pi, pj, origin, shift_j, axis, buf, Some(0), |slab, buf| {
        chains_within(slab, pi, pj, origin, buf).map(|(n, _)| n)
    })
}

/// The overlap the contact kernel uses: that of the contact's last [`Crossings`] where they
/// still hold ([`clip_crossings`]), else [`clip_chains`], else [`clip_slab`], with the
/// projections onto the axis computed once for the last two. `crossings` is updated to those
/// of the overlap built, [`Crossings::NONE`] when it was clipped.
#[inline]
pub fn clip_in_slab(
    pi: &[Vec2],
    pj: &[Vec2],
    origin: Vec2,
    shift_j: Vec2,
    axis: Vec2,
    crossings: &mut Crossings,
    buf: &mut ClipBuffer,
) -> usize {
    let n = clip_crossings(pi, pj, origin, shift_j, *crossings, buf);
    if n > 0 {
        return n;
    }
    in_slab(
        pi,
        pj,
        origin,
        shift_j,
        axis,
        buf,
        0,
        |slab, buf| match chains_within(slab, pi, pj, origin, buf) {
            Some((n, found)) => {
                *crossings = found;
                n
            }
            None => {
                *crossings = Crossings::NONE;
                clip_within(slab, pi, pj, origin, buf)
            }
        },
    )
}

/// The edges that meet at the two boundary intersection points of an overlap built from the
/// facing chains ([`clip_chains`]): edge `ia` of i and `ja` of j at P_a, where i's boundary
/// enters j, and `ib` of i and `jb` of j at P_b, where it leaves (edge k runs from vertex k to
/// k + 1). The overlap is P_a, i's vertices after `ia` up to `ib`, P_b, j's vertices after `jb`
/// up to `ja`.
///
/// A contact changes this combinatorial form only when a vertex of one grain slides past a
/// vertex of the other, so the pair keeps it from step to step in its contact history, and
/// [`clip_crossings`] checks it instead of finding the chains again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Crossings {
    ia: u8,
    ja: u8,
    ib: u8,
    jb: u8,
}

impl Crossings {
    /// No known crossings: the overlap is found from the slab.
    pub const NONE: Self = Self {
        ia: u8::MAX,
        ja: u8::MAX,
        ib: u8::MAX,
        jb: u8::MAX,
    };

    /// The form with edges `ia` (of i) and `ja` (of j) crossing at P_a, `ib` and `jb` at P_b;
    /// [`Crossings::NONE`] where an index does not fit a polygon.
    pub fn new(ia: usize, ja: usize, ib: usize, jb: usize) -> Self {
        match [ia, ja, ib, jb].map(|k| {
            u8::try_from(k)
                .ok()
                .filter(|&k| (k as usize) < MAX_VERTICES)
        }) {
            [Some(ia), Some(ja), Some(ib), Some(jb)] => Self { ia, ja, ib, jb },
            _ => Self::NONE,
        }
    }
}

impl Default for Crossings {
    fn default() -> Self {
        Self::NONE
    }
}

/// The overlap of convex polygons i and j (counter-clockwise, world frame; j at its periodic
/// image `shift_j`, coordinates relative to `origin`) if it still has the form `known`, else 0.
///
/// The form holds when edge `ia` of i meets edge `ja` of j within both segments, `ib` meets
/// `jb` likewise, and i's vertices after `ia` up to `ib` are inside j, j's after `jb` up to
/// `ja` inside i. The boundary of i between the two crossings then lies in j (j is convex and
/// holds its ends and vertices) and that of j between them in i, so both lie on the boundary of
/// i ∩ j, and together they close a curve: the whole boundary of the convex i ∩ j. At least one
/// of the runs is not empty and is followed counter-clockwise, so the overlap is
/// counter-clockwise. Its vertices are computed as [`clip_chains`] computes them, in the same
/// order from P_a, so where the chains build this overlap it is the same bits.
#[inline]
pub fn clip_crossings(
    pi: &[Vec2],
    pj: &[Vec2],
    origin: Vec2,
    shift_j: Vec2,
    known: Crossings,
    buf: &mut ClipBuffer,
) -> usize {
    let (ni, nj) = (pi.len(), pj.len());
    let Crossings { ia, ja, ib, jb } = known;
    let [ia, ja, ib, jb] = [ia, ja, ib, jb].map(usize::from);
    if ia >= ni || ib >= ni || ja >= nj || jb >= nj || (ia == ib && ja == jb) {
        return 0;
    }
    let neg = -origin;
    let off = shift_j - origin;
    let next_i = |k: usize| if k + 1 == ni { 0 } else { k + 1 };
    let next_j = |k: usize| if k + 1 == nj { 0 } else { k + 1 };
    let at_i = |k: usize| pi[k] + neg;
    let at_j = |k: usize| pj[k] + off;
    let Some(pa) = crossing(at_i(ia), at_i(next_i(ia)), at_j(ja), at_j(next_j(ja))) else {
        return 0;
    };
    let Some(pb) = crossing(at_i(ib), at_i(next_i(ib)), at_j(jb), at_j(next_j(jb))) else {
        return 0;
    };
    let mut inside = true;
    let mut n = 0;
    buf.a[n] = ClipVertex {
        p: pa,
        tag: ia as u64,
    };
    n += 1;
    let mut k = ia;
    while k != ib {
        k = next_i(k);
        let v = at_i(k);
        inside &= inside_polygon(v, pj, off);
        buf.a[n] = ClipVertex {
            p: v,
            tag: k as u64,
        };
        n += 1;
    }
    buf.a[n] = ClipVertex {
        p: pb,
        tag: J_TAG + jb as u64,
    };
    n += 1;
    let mut k = jb;
    while k != ja {
        k = next_j(k);
        let v = at_j(k);
        inside &= inside_polygon(v, pi, neg);
        buf.a[n] = ClipVertex {
            p: v,
            tag: J_TAG + k as u64,
        };
        n += 1;
    }
    if !inside {
        return 0;
    }
    buf.n = n;
    buf.in_a = true;
    n
}

/// Whether `p` is inside or on every edge of the convex counter-clockwise polygon `b` taken at
/// `b + offset`.
#[inline(always)]
fn inside_polygon(p: Vec2, b: &[Vec2], offset: Vec2) -> bool {
    let mut inside = true;
    let mut a = b[b.len() - 1] + offset;
    for q in b {
        let c = q + offset;
        inside &= cross(c - a, p - a) >= 0.0;
        a = c;
    }
    inside
}

/// The projections onto `axis`, the buffer emptied, and `apart` where the polygons are disjoint
/// along it, else what `within` makes of them.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn in_slab<R>(
    pi: &[Vec2],
    pj: &[Vec2],
    origin: Vec2,
    shift_j: Vec2,
    axis: Vec2,
    buf: &mut ClipBuffer,
    apart: R,
    within: impl FnOnce(&Slab, &mut ClipBuffer) -> R,
) -> R {
    let slab = Slab::new(pi, pj, origin, shift_j, axis);
    buf.n = 0;
    buf.in_a = true;
    if slab.apart() {
        return apart;
    }
    within(&slab, buf)
}

/// The vertices' projections onto a slab's axis and the extents of [`clip_slab`] and
/// [`clip_chains`]: i's nearest (`lo_i`) and farthest (`hi`, at vertex `top`) along it, j's
/// nearest (`lo`, at vertex `bottom`), with `off` = j's shift less the origin.
#[derive(Clone, Copy)]
struct Slab {
    si: [Real; MAX_VERTICES],
    sj: [Real; MAX_VERTICES],
    lo_i: Real,
    hi: Real,
    lo: Real,
    top: usize,
    bottom: usize,
    off: Vec2,
}

impl Slab {
    #[inline(always)]
    fn new(pi: &[Vec2], pj: &[Vec2], origin: Vec2, shift_j: Vec2, axis: Vec2) -> Self {
        let off = shift_j - origin;
        let mut si = [0.0; MAX_VERTICES];
        let mut sj = [0.0; MAX_VERTICES];
        let (mut lo_i, mut hi, mut top) = (Real::INFINITY, Real::NEG_INFINITY, 0);
        for (k, p) in pi.iter().enumerate() {
            let s = axis.dot(&(p - origin));
            si[k] = s;
            lo_i = lo_i.min(s);
            let up = s > hi;
            hi = if up { s } else { hi };
            top = if up { k } else { top };
        }
        let (mut lo, mut bottom) = (Real::INFINITY, 0);
        for (m, p) in pj.iter().enumerate() {
            let s = axis.dot(&(p + off));
            sj[m] = s;
            let down = s < lo;
            lo = if down { s } else { lo };
            bottom = if down { m } else { bottom };
        }
        Self {
            si,
            sj,
            lo_i,
            hi,
            lo,
            top,
            bottom,
            off,
        }
    }

    /// Whether the polygons are disjoint along the axis.
    #[inline(always)]
    fn apart(&self) -> bool {
        self.lo > self.hi
    }
}

/// The overlap of [`clip_chains`] once the two polygons are known to meet along the axis, and
/// its crossings.
///
/// Kept as one function although it is long: it is the inner loop of the contact kernel,
/// inlined into it, and its two chain walks share the cursor, buffer and crossing state that a
/// split would pass through calls on the hottest path of the step.
#[inline(always)]
fn chains_within(
    slab: &Slab,
    pi: &[Vec2],
    pj: &[Vec2],
    origin: Vec2,
    buf: &mut ClipBuffer,
) -> Option<(usize, Crossings)> {
    let Slab {
        ref si,
        ref sj,
        lo_i,
        hi,
        lo,
        top,
        bottom,
        off,
    } = *slab;
    let margin = SLAB_MARGIN * (hi - lo_i);
    let level = lo - margin;
    let reach = hi + margin;
    let mut ii = [0u8; MAX_VERTICES];
    let mut vi = [Vec2::zeros(); MAX_VERTICES];
    let li = chain(pi, si, top, |s| s >= level, -origin, &mut ii, &mut vi)?;
    let mut jj = [0u8; MAX_VERTICES];
    let mut vj = [Vec2::zeros(); MAX_VERTICES];
    let lj = chain(pj, sj, bottom, |s| s <= reach, off, &mut jj, &mut vj)?;

    let (i_from, i_to) = run_inside(&vi[..li], &vj[..lj])?;
    let (j_from, j_to) = run_inside(&vj[..lj], &vi[..li])?;
    if i_from == 0 && j_from == 0 {
        return None;
    }
    // The edges (chain positions of their first vertex) that meet at P_a, where I enters j,
    // and at P_b, where it leaves.
    let (ia, ib) = match (i_from, i_to) {
        (0, 0) => {
            let e = entry_edge(vj[j_from - 1], vj[j_from], &vi[..li])?;
            (e, e)
        }
        _ => (i_from - 1, i_to),
    };
    let (ja, jb) = match (j_from, j_to) {
        (0, 0) => {
            let e = entry_edge(vi[i_from - 1], vi[i_from], &vj[..lj])?;
            (e, e)
        }
        _ => (j_to, j_from - 1),
    };
    let pa = crossing(vi[ia], vi[ia + 1], vj[ja], vj[ja + 1])?;
    let pb = crossing(vi[ib], vi[ib + 1], vj[jb], vj[jb + 1])?;

    let mut n = 0;
    buf.a[n] = ClipVertex {
        p: pa,
        tag: ii[ia] as u64,
    };
    n += 1;
    for c in i_from..i_to + (i_from > 0) as usize {
        buf.a[n] = ClipVertex {
            p: vi[c],
            tag: ii[c] as u64,
        };
        n += 1;
    }
    buf.a[n] = ClipVertex {
        p: pb,
        tag: J_TAG + jj[jb] as u64,
    };
    n += 1;
    for c in j_from..j_to + (j_from > 0) as usize {
        buf.a[n] = ClipVertex {
            p: vj[c],
            tag: J_TAG + jj[c] as u64,
        };
        n += 1;
    }
    buf.n = n;
    Some((
        n,
        Crossings {
            ia: ii[ia],
            ja: jj[ja],
            ib: ii[ib],
            jb: jj[jb],
        },
    ))
}

/// The chain of [`clip_chains`] around vertex `peak` of polygon `p` (projections `s`): the run
/// of vertices where `keep` holds, with the vertex before and the vertex after it, counter-
/// clockwise, as indices into `p` and positions `p + offset`. Returns its length, `None` when
/// the run leaves fewer than two vertices out.
#[inline(always)]
fn chain(
    p: &[Vec2],
    s: &[Real; MAX_VERTICES],
    peak: usize,
    keep: impl Fn(Real) -> bool,
    offset: Vec2,
    index: &mut [u8; MAX_VERTICES],
    at: &mut [Vec2; MAX_VERTICES],
) -> Option<usize> {
    let n = p.len();
    let prev = |k: usize| if k == 0 { n - 1 } else { k - 1 };
    let next = |k: usize| if k + 1 == n { 0 } else { k + 1 };
    let mut first = peak;
    let mut len = 3;
    while keep(s[prev(first)]) {
        first = prev(first);
        len += 1;
        if len > n {
            return None;
        }
    }
    let mut k = next(peak);
    while keep(s[k]) {
        k = next(k);
        len += 1;
        if len > n {
            return None;
        }
    }
    let mut k = prev(first);
    for c in 0..len {
        index[c] = k as u8;
        at[c] = p[k] + offset;
        k = next(k);
    }
    Some(len)
}

/// The inner vertices of chain `a` inside every edge of chain `b` (both counter-clockwise):
/// their first and last positions, (0, 0) for none, `None` when they do not form one run.
#[inline(always)]
fn run_inside(a: &[Vec2], b: &[Vec2]) -> Option<(usize, usize)> {
    let (mut from, mut to) = (0, 0);
    for (c, &p) in a.iter().enumerate().take(a.len() - 1).skip(1) {
        let mut inside = true;
        for e in 0..b.len() - 1 {
            inside &= cross(b[e + 1] - b[e], p - b[e]) >= 0.0;
        }
        if inside {
            if from == 0 {
                from = c;
            } else if to + 1 != c {
                return None;
            }
            to = c;
        }
    }
    Some((from, to))
}

/// The edge of chain `b` (the position of its first vertex) through which the segment from `c`
/// to `d`, a point inside every edge of `b`, enters: of the edges `c` lies outside of, the one
/// crossed last (Cyrus–Beck), compared without division. `None` when `c` is inside them all.
#[inline(always)]
fn entry_edge(c: Vec2, d: Vec2, b: &[Vec2]) -> Option<usize> {
    let mut found = None;
    let (mut num, mut den) = (0.0, -1.0);
    for e in 0..b.len() - 1 {
        let f = b[e + 1] - b[e];
        let (fc, fd) = (cross(f, c - b[e]), cross(f, d - b[e]));
        // The crossing is at fc / (fc − fd), with fc − fd < 0.
        if fc < 0.0 && fc * den > num * (fc - fd) {
            found = Some(e);
            (num, den) = (fc, fc - fd);
        }
    }
    found
}

/// The intersection of segments a→b and c→d, `None` when they are parallel or meet outside
/// either (beyond a relative 10⁻⁹, far above rounding): then the contact is not what
/// [`clip_chains`] takes it for.
#[inline(always)]
fn crossing(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> Option<Vec2> {
    let (e, f) = (b - a, d - c);
    let den = cross(e, f);
    let (tn, sn) = (cross(c - a, f), cross(c - a, e));
    let slack = 1e-9 * den.abs();
    let within = |x: Real| {
        if den > 0.0 {
            x >= -slack && x <= den + slack
        } else {
            x <= slack && x >= den - slack
        }
    };
    if den == 0.0 || !within(tn) || !within(sn) {
        return None;
    }
    Some(a + e * (tn / den))
}
