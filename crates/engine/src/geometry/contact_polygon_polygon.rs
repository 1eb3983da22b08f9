//! Polygon–polygon contact (Sec. 2.2, Fig. 2.1–2.2): overlap area, contact point at the
//! overlap's centroid, contact line S from the boundary intersection points.

use super::clip::{
    area_centroid_line, clip, clip_in_slab, intersection_points, ClipBuffer, Crossings,
};
use super::separation::{separated_hinted, SeparatingEdge};
use super::ContactGeometry;
use crate::math::{perp, Real, Vec2};

/// Below this fraction of sqrt(A), |S| is blended with the fallback direction (see
/// [`polygon_polygon`]). Ordinary contacts have |S| ≳ 0.8 sqrt(A) even for a 20° vertex.
pub const LINE_FALLBACK_FRACTION: Real = 0.05;
/// Overlaps smaller than this fraction of the smaller polygon's area count as touching, not
/// overlapping: their centroid would be mostly rounding noise.
pub const MIN_RELATIVE_AREA: Real = 1e-13;

/// One polygon as the contact kernel sees it: world-frame vertices (counter-clockwise), centroid
/// and area, in the polygon's own (unshifted) periodic frame.
#[derive(Debug, Clone, Copy)]
pub struct PolygonPose<'a> {
    /// World-frame vertices, counter-clockwise.
    pub vertices: &'a [Vec2],
    /// Centroid.
    pub centroid: Vec2,
    /// Area A_p.
    pub area: Real,
}

/// Contact between polygons i and j, j taken at its periodic image `shift_j`.
///
/// n̂ is perp(t̂) with t̂ = S/|S|, so n̂ points from i into j by construction (S runs along j's
/// boundary with the overlap on its left). A vertex exactly on an edge has zero area and is no
/// contact. Degenerate cases get a continuous fallback, never NaN: when |S| < s₀ = 0.05 sqrt(A)
/// (containment, or a bar poking straight through a strip so that the chords cancel), S is
/// replaced by S + (s₀ − |S|) t̂₀, where t̂₀ is the tangent whose normal is the centre line
/// r_j − r_i.
///
/// `reference` is the pair's normal at the previous step (zero for a new contact). The result is
/// oriented like it ([`ContactGeometry::oriented_like`]), which keeps n̂ continuous where the
/// blended line passes through zero or the centre line reverses as one centroid passes the other;
/// and it is the fallback normal when the centroids coincide exactly (x̂ without a reference).
///
/// A pair that did not touch at the previous step (`reference` zero) and that a separating axis
/// proves disjoint ([`separated`](super::separation::separated)) returns `None` before the
/// clip; a pair that touched almost surely still does and goes straight to the clip. The
/// overlap is that of [`polygon_polygon_slab`], within the slab along the previous normal (or
/// the centre line) where the two polygons can meet: the contact of [`polygon_polygon_clipped`],
/// which clips i by every edge of j, up to rounding.
#[inline]
pub fn polygon_polygon(
    i: PolygonPose,
    j: PolygonPose,
    shift_j: Vec2,
    reference: Vec2,
    buf: &mut ClipBuffer,
) -> Option<ContactGeometry> {
    polygon_polygon_hinted(
        i,
        j,
        shift_j,
        reference,
        &mut SeparatingEdge::default(),
        &mut Crossings::default(),
        buf,
    )
}

/// [`polygon_polygon`] for a pair that remembers between steps the edge that last separated it
/// ([`SeparatingEdge`]) and the edges that cross at its overlap ([`Crossings`]): a near miss
/// tries that edge first, a contact checks whether its overlap still has that form before it
/// looks for the chains, and both hints are updated. The separating edge never changes the
/// result. The crossings give the bits of the chains wherever the chains build the overlap;
/// where they do not (rounding in a slab that holds a whole polygon, say) the overlap from the
/// crossings differs from [`polygon_polygon`]'s clip by rounding.
#[inline]
pub fn polygon_polygon_hinted(
    i: PolygonPose,
    j: PolygonPose,
    shift_j: Vec2,
    reference: Vec2,
    hint: &mut SeparatingEdge,
    crossings: &mut Crossings,
    buf: &mut ClipBuffer,
) -> Option<ContactGeometry> {
    let (ri, rj) = (i.centroid, j.centroid + shift_j);
    if reference == Vec2::zeros()
        && separated_hinted(i.vertices, j.vertices, ri, shift_j, rj - ri, hint)
    {
        return None;
    }
    slab_contact(i, j, shift_j, reference, crossings, buf)
}

/// The contact by the plain clip of i by every edge of j, without the separating-axis reject
/// or the slab: the reference the kernel's fast paths are tested against.
#[inline]
pub fn polygon_polygon_clipped(
    i: PolygonPose,
    j: PolygonPose,
    shift_j: Vec2,
    reference: Vec2,
    buf: &mut ClipBuffer,
) -> Option<ContactGeometry> {
    let (ri, rj) = (i.centroid, j.centroid + shift_j);
    if clip(i.vertices, j.vertices, ri, shift_j, buf) < 3 {
        return None;
    }
    overlap_contact(i, j, rj - ri, reference, buf)
}

/// [`polygon_polygon_clipped`] with the overlap found within the slab along the previous
/// normal `reference`, or the centre line for a new contact (the plain clip when the centroids
/// coincide): the same contact up to rounding, without the separating-axis reject. The overlap
/// of grains touching at a vertex or across an edge, two boundary intersection points, is
/// built from the boundary chains that face each other; any other is clipped within the slab
/// ([`clip_in_slab`]).
#[inline]
pub fn polygon_polygon_slab(
    i: PolygonPose,
    j: PolygonPose,
    shift_j: Vec2,
    reference: Vec2,
    buf: &mut ClipBuffer,
) -> Option<ContactGeometry> {
    slab_contact(i, j, shift_j, reference, &mut Crossings::default(), buf)
}

/// [`polygon_polygon_slab`] trying the `crossings` of the previous overlap first
/// ([`clip_in_slab`]).
#[inline(always)]
fn slab_contact(
    i: PolygonPose,
    j: PolygonPose,
    shift_j: Vec2,
    reference: Vec2,
    crossings: &mut Crossings,
    buf: &mut ClipBuffer,
) -> Option<ContactGeometry> {
    let (ri, rj) = (i.centroid, j.centroid + shift_j);
    let d = rj - ri;
    let axis = if reference != Vec2::zeros() {
        reference
    } else {
        let len = d.norm();
        if len == 0.0 {
            return polygon_polygon_clipped(i, j, shift_j, reference, buf);
        }
        d / len
    };
    if clip_in_slab(i.vertices, j.vertices, ri, shift_j, axis, crossings, buf) < 3 {
        return None;
    }
    overlap_contact(i, j, d, reference, buf)
}

/// The contact of the overlap polygon in `buf` (relative to i's centroid), `d` = r_j − r_i.
#[inline(always)]
fn overlap_contact(
    i: PolygonPose,
    j: PolygonPose,
    d: Vec2,
    reference: Vec2,
    buf: &ClipBuffer,
) -> Option<ContactGeometry> {
    let (area, centroid, s) = area_centroid_line(buf.vertices());
    if area <= MIN_RELATIVE_AREA * i.area.min(j.area) {
        return None;
    }
    // |S| ≥ s₀ compared squared: only the blended line needs the square roots.
    let line = if s.norm_squared() >= LINE_FALLBACK_FRACTION.powi(2) * area {
        s
    } else {
        let s0 = LINE_FALLBACK_FRACTION * area.sqrt();
        s + fallback_tangent(d, reference) * (s0 - s.norm())
    };
    let tangent = line / line.norm();
    Some(
        ContactGeometry {
            overlap: area,
            branch_i: centroid,
            normal: perp(tangent),
            tangent,
        }
        .oriented_like(reference),
    )
}

/// Width of the band, as a fraction of the overlap measure δ = A/l_c, over which
/// [`regularised_line`] weighs a boundary point from outside (0) to inside (1).
pub const BAND_FRACTION: Real = 0.1;

/// The contact line S regularised: S_ε = ½ (∫_{∂j} w(d_i) t̂_j dl − ∫_{∂i} w(d_j) t̂_i dl), the
/// tangent of each polygon's boundary weighted by w(d) = clamp(d/ε + ½, 0, 1) of its signed
/// depth d inside the other (positive inside), over a band ε = [`BAND_FRACTION`] A/l_c. With
/// ε → 0 it is the thesis's S (Fig. 2.2: the j-chains' chords, which the i-chains' equal with
/// the opposite sign); with ε > 0 it is a continuous function of the relative position, also
/// where an edge of one polygon comes to lie along an edge of the other and the chords jump by
/// the shared segment. Away from corners and parallel edges the band's two halves cancel and
/// S_ε equals S. `vi` and `vj` are in one frame (counter-clockwise).
pub fn regularised_line(vi: &[Vec2], vj: &[Vec2], area: Real, lc: Real) -> Vec2 {
    let eps = BAND_FRACTION * area / lc;
    if eps.is_nan() || eps <= 0.0 {
        return Vec2::zeros();
    }
    0.5 * (weighted_boundary(vj, vi, eps) - weighted_boundary(vi, vj, eps))
}

/// ∫_{∂a} w(d_b) t̂ dl: each edge of `a` times the exact mean, along it, of the weight of its
/// points' depth inside `b`, d_b = min over b's edges of the distance to the inside of the edge.
/// On a sub-interval without a kink of w or a change of the nearest edge the weight is linear,
/// so the mean is a sum of trapezoids between those breakpoints.
fn weighted_boundary(a: &[Vec2], b: &[Vec2], eps: Real) -> Vec2 {
    let nb = b.len();
    // Inward unit normals and offsets of b's edges: d_k(x) = n_k · x − c_k, positive inside.
    let mut lines = [(Vec2::zeros(), 0.0); crate::shape::MAX_VERTICES];
    for k in 0..nb {
        let (p, q) = (b[k], b[(k + 1) % nb]);
        let e = q - p;
        let n = Vec2::new(-e.y, e.x) / e.norm();
        lines[k] = (n, n.dot(&p));
    }
    let lines = &lines[..nb];
    let half = 0.5 * eps;
    let weight = |x: Vec2| {
        let d = lines
            .iter()
            .map(|(n, c)| n.dot(&x) - c)
            .fold(Real::INFINITY, Real::min);
        (d / eps + 0.5).clamp(0.0, 1.0)
    };
    let mut sum = Vec2::zeros();
    let na = a.len();
    for k in 0..na {
        let (p, q) = (a[k], a[(k + 1) % na]);
        let e = q - p;
        // Depth along the edge by b's edge m: g_m(s) = g0 + s (g1 − g0).
        let mut outside = false;
        let mut inside = true;
        let mut relevant = [(0.0, 0.0); crate::shape::MAX_VERTICES];
        let mut nrel = 0;
        for (n, c) in lines {
            let (g0, g1) = (n.dot(&p) - c, n.dot(&q) - c);
            if g0 < -half && g1 < -half {
                outside = true;
                break;
            }
            if g0.min(g1) < half {
                inside = false;
                relevant[nrel] = (g0, g1);
                nrel += 1;
            }
        }
        if outside {
            continue;
        }
        if inside {
            sum += e;
            continue;
        }
        let relevant = &relevant[..nrel];
        let mut cuts = [0.0; 2
            + 2 * crate::shape::MAX_VERTICES
            + crate::shape::MAX_VERTICES * crate::shape::MAX_VERTICES / 2];
        let mut ncut = 0;
        let mut cut = |s: Real| {
            if s > 0.0 && s < 1.0 && ncut < cuts.len() {
                cuts[ncut] = s;
                ncut += 1;
            }
        };
        for (m, &(g0, g1)) in relevant.iter().enumerate() {
            let dg = g1 - g0;
            if dg != 0.0 {
                cut((half - g0) / dg);
                cut((-half - g0) / dg);
            }
            for &(h0, h1) in &relevant[m + 1..] {
                let dd = (g1 - g0) - (h1 - h0);
                if dd != 0.0 {
                    cut((h0 - g0) / dd);
                }
            }
        }
        let cuts = &mut cuts[..ncut];
        cuts.sort_by(Real::total_cmp);
        let mut mean = 0.0;
        let (mut s0, mut w0) = (0.0, weight(p));
        for &s1 in cuts.iter().chain(std::iter::once(&1.0)) {
            let w1 = weight(p + e * s1);
            mean += 0.5 * (w0 + w1) * (s1 - s0);
            (s0, w0) = (s1, w1);
        }
        sum += e * mean;
    }
    sum
}

/// The thesis's contact `g` with its line S replaced by [`regularised_line`] of the two
/// polygons (j at its image `shift_j`): the same overlap and contact point, the normal of S_ε
/// with the same small-|S| fallback and orientation.
pub fn regularised_contact(
    i: PolygonPose,
    j: PolygonPose,
    shift_j: Vec2,
    reference: Vec2,
    lc: Real,
    g: ContactGeometry,
) -> ContactGeometry {
    let ri = i.centroid;
    let mut vi = [Vec2::zeros(); crate::shape::MAX_VERTICES];
    let mut vj = [Vec2::zeros(); crate::shape::MAX_VERTICES];
    for (o, v) in vi.iter_mut().zip(i.vertices) {
        *o = v - ri;
    }
    for (o, v) in vj.iter_mut().zip(j.vertices) {
        *o = v + shift_j - ri;
    }
    let s = regularised_line(
        &vi[..i.vertices.len()],
        &vj[..j.vertices.len()],
        g.overlap,
        lc,
    );
    let d = j.centroid + shift_j - ri;
    let area = g.overlap;
    let line = if s.norm_squared() >= LINE_FALLBACK_FRACTION.powi(2) * area {
        s
    } else {
        let s0 = LINE_FALLBACK_FRACTION * area.sqrt();
        s + fallback_tangent(d, reference) * (s0 - s.norm())
    };
    let tangent = line / line.norm();
    ContactGeometry {
        normal: perp(tangent),
        tangent,
        ..g
    }
    .oriented_like(reference)
}

/// Tangent whose +90° rotation is the unit centre line, or the reference normal (x̂ without
/// one) when the centres coincide.
fn fallback_tangent(d: Vec2, reference: Vec2) -> Vec2 {
    let len = d.norm();
    let rlen = reference.norm();
    if len > 0.0 {
        Vec2::new(d.y / len, -d.x / len)
    } else if rlen > 0.0 {
        Vec2::new(reference.y / rlen, -reference.x / rlen)
    } else {
        Vec2::new(0.0, -1.0)
    }
}

/// Everything `polydem inspect contact` prints: the overlap polygon and its construction.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ContactReport {
    /// Overlap polygon, world frame, counter-clockwise.
    pub overlap_polygon: Vec<[Real; 2]>,
    /// Overlap area A.
    pub area: Real,
    /// Centroid of the overlap (the contact point), world frame.
    pub centroid: [Real; 2],
    /// Boundary intersection points P1, P2, … (world frame), paired along j-chains.
    pub intersections: Vec<[Real; 2]>,
    /// Contact-line vector S (before normalisation).
    pub contact_line: [Real; 2],
    /// Whether the degenerate-case fallback direction contributed.
    pub fallback: bool,
    /// Unit normal, from i to j.
    pub normal: [Real; 2],
    /// Unit tangent along S.
    pub tangent: [Real; 2],
    /// Branch vector from i's centroid to the contact point.
    pub branch_i: [Real; 2],
    /// Branch vector from j's centroid to the contact point.
    pub branch_j: [Real; 2],
}

/// The full construction of a polygon–polygon contact, for inspection and tests (allocates).
pub fn polygon_polygon_report(
    vi: &[Vec2],
    ri: Vec2,
    area_i: Real,
    vj: &[Vec2],
    rj: Vec2,
    area_j: Real,
) -> Option<ContactReport> {
    let mut buf = ClipBuffer::default();
    let pose_i = PolygonPose {
        vertices: vi,
        centroid: ri,
        area: area_i,
    };
    let pose_j = PolygonPose {
        vertices: vj,
        centroid: rj,
        area: area_j,
    };
    let g = polygon_polygon(pose_i, pose_j, Vec2::zeros(), Vec2::zeros(), &mut buf)?;
    let verts = buf.vertices();
    let (_, _, s) = area_centroid_line(verts);
    let arr = |v: Vec2| [v.x, v.y];
    Some(ContactReport {
        overlap_polygon: verts.iter().map(|v| arr(v.p + ri)).collect(),
        area: g.overlap,
        centroid: arr(g.branch_i + ri),
        intersections: intersection_points(verts)
            .into_iter()
            .map(|p| arr(p + ri))
            .collect(),
        contact_line: arr(s),
        fallback: s.norm() < LINE_FALLBACK_FRACTION * g.overlap.sqrt(),
        normal: arr(g.normal),
        tangent: arr(g.tangent),
        branch_i: arr(g.branch_i),
        branch_j: arr(g.branch_i + ri - rj),
    })
}
