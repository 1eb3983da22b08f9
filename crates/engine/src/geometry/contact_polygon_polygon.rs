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
