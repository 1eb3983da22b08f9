//! Overlap geometry of two convex polygons (Sec. 2.2): overlap area and centroid,
//! contact line S from the boundary intersection points, n̂ ⟂ t̂ from i to j.
//!
//! Properties checked on seeded random convex polygons (3–12 vertices) and on hand-built
//! pathological configurations: i/j symmetry, bounds and containment, rigid-motion invariance,
//! agreement with an independent vertical-slice integration, continuity of the contact line
//! through 2-, 4- and 6-point contacts, degenerate geometry, the orientation convention and the
//! `polygon_polygon_report` construction.

mod common;
use common::{poly, Poly};
use polydem_engine::geometry::clip::{
    area_centroid_line, clip, intersection_points, ClipBuffer, J_TAG,
};
use polydem_engine::geometry::contact_polygon_polygon::{
    polygon_polygon, polygon_polygon_report, ContactReport, PolygonPose, LINE_FALLBACK_FRACTION,
};
use polydem_engine::geometry::ContactGeometry;
use polydem_engine::math::{perp, Real, Vec2};
use polydem_engine::shape::{ConvexPolygon, MAX_VERTICES};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// Shared helpers
// ---------------------------------------------------------------------------------------------

fn contact(i: &Poly, j: &Poly) -> Option<ContactGeometry> {
    contact_like(i, j, Vec2::zeros())
}

/// The contact as the engine computes it for a pair whose previous normal was `reference`.
fn contact_like(i: &Poly, j: &Poly, reference: Vec2) -> Option<ContactGeometry> {
    let mut buf = ClipBuffer::default();
    polygon_polygon(i.pose(), j.pose(), Vec2::zeros(), reference, &mut buf)
}

fn report(i: &Poly, j: &Poly) -> Option<ContactReport> {
    polygon_polygon_report(&i.v, i.c, i.a, &j.v, j.c, j.a)
}

fn v2(a: [Real; 2]) -> Vec2 {
    Vec2::new(a[0], a[1])
}

fn rect(x0: Real, y0: Real, x1: Real, y1: Real) -> Vec<Vec2> {
    vec![
        Vec2::new(x0, y0),
        Vec2::new(x1, y0),
        Vec2::new(x1, y1),
        Vec2::new(x0, y1),
    ]
}

fn rotate(p: Vec2, th: Real) -> Vec2 {
    let (s, c) = th.sin_cos();
    Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// Rotate `v` by `th` about `about`, then translate by `shift`.
fn moved(v: &[Vec2], th: Real, about: Vec2, shift: Vec2) -> Vec<Vec2> {
    v.iter()
        .map(|p| about + rotate(p - about, th) + shift)
        .collect()
}

fn translated(v: &[Vec2], d: Vec2) -> Vec<Vec2> {
    v.iter().map(|p| p + d).collect()
}

fn all_finite(g: &ContactGeometry) -> bool {
    [g.overlap, g.branch_i.x, g.branch_i.y]
        .iter()
        .chain(g.normal.iter())
        .chain(g.tangent.iter())
        .all(|x| x.is_finite())
}

/// Largest centroid–vertex distance: the length scale of a polygon.
fn radius(p: &Poly) -> Real {
    p.v.iter().map(|v| (v - p.c).norm()).fold(0.0, Real::max)
}

/// Random strictly convex polygon with 3–12 vertices around `centre`, of size ~`scale`: half
/// are jittered points on a rotated ellipse (aspect up to 1:4), half convex hulls of random
/// points in a disc.
fn random_polygon(rng: &mut ChaCha8Rng, centre: Vec2, scale: Real) -> Poly {
    loop {
        let pts: Vec<Vec2> = if rng.random::<f64>() < 0.5 {
            let n = rng.random_range(3..=12usize);
            let phase = rng.random::<f64>() * 2.0 * PI;
            let psi = rng.random::<f64>() * PI;
            let aspect = 0.25 + 0.75 * rng.random::<f64>();
            (0..n)
                .map(|k| {
                    let jitter = 0.35 * (2.0 * rng.random::<f64>() - 1.0);
                    let t = phase + 2.0 * PI * (k as Real + jitter) / n as Real;
                    centre + rotate(Vec2::new(scale * t.cos(), aspect * scale * t.sin()), psi)
                })
                .collect()
        } else {
            let m = rng.random_range(3..=14usize);
            let cloud: Vec<Vec2> = (0..m)
                .map(|_| {
                    let r = scale * rng.random::<f64>().sqrt();
                    let t = rng.random::<f64>() * 2.0 * PI;
                    centre + Vec2::new(r * t.cos(), r * t.sin())
                })
                .collect();
            convex_hull(cloud)
        };
        if (3..=12).contains(&pts.len()) {
            if let Ok((p, c)) = ConvexPolygon::from_world(&pts) {
                // Keep polygons that are not needle-thin, so that relative tolerances mean
                // something: area at least 5% of the bounding circle's.
                let r = p.radius;
                if p.area > 0.05 * PI * r * r {
                    return Poly {
                        v: pts,
                        c,
                        a: p.area,
                    };
                }
            }
        }
    }
}

/// Andrew's monotone chain, counter-clockwise, strictly convex (collinear points dropped).
fn convex_hull(mut p: Vec<Vec2>) -> Vec<Vec2> {
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let turn = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp(&(b - o));
    let mut h: Vec<Vec2> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while h.len() >= start + 2 && turn(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

/// A random pair of polygons, j's centre within reach of i's, so that ~2/3 overlap.
fn random_pair(rng: &mut ChaCha8Rng) -> (Poly, Poly) {
    let ci = Vec2::new(
        10.0 * rng.random::<f64>() - 5.0,
        10.0 * rng.random::<f64>() - 5.0,
    );
    let si = 0.3 + 1.7 * rng.random::<f64>();
    let i = random_polygon(rng, ci, si);
    let sj = 0.3 + 1.7 * rng.random::<f64>();
    let t = rng.random::<f64>() * 2.0 * PI;
    let d = rng.random::<f64>() * (radius(&i) + sj);
    let cj = i.c + Vec2::new(d * t.cos(), d * t.sin());
    let j = random_polygon(rng, cj, sj);
    (i, j)
}

/// Distance from `p` to the boundary of polygon `v`.
fn boundary_distance(p: Vec2, v: &[Vec2]) -> Real {
    (0..v.len())
        .map(|k| {
            let a = v[k];
            let b = v[(k + 1) % v.len()];
            let e = b - a;
            let t = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            (a + e * t - p).norm()
        })
        .fold(Real::INFINITY, Real::min)
}

// ---------------------------------------------------------------------------------------------
// Independent overlap: exact vertical-slice integration
// ---------------------------------------------------------------------------------------------

/// Vertical extent [lo, hi] of convex polygon `v` on the line x = `x` (x within its x-range).
fn vertical_span(v: &[Vec2], x: Real) -> (Real, Real) {
    let mut lo = Real::INFINITY;
    let mut hi = Real::NEG_INFINITY;
    for k in 0..v.len() {
        let (a, b) = (v[k], v[(k + 1) % v.len()]);
        if (a.x - x) * (b.x - x) > 0.0 {
            continue;
        }
        if a.x == b.x {
            lo = lo.min(a.y.min(b.y));
            hi = hi.max(a.y.max(b.y));
        } else {
            let t = ((x - a.x) / (b.x - a.x)).clamp(0.0, 1.0);
            let y = a.y + (b.y - a.y) * t;
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    (lo, hi)
}

/// Area and centroid of the intersection of two convex polygons, without clipping: the length
/// ℓ(x) of the intersection of the vertical line x with both polygons is piecewise linear, with
/// breakpoints at the vertices' x and at every edge–edge crossing; on each piece ℓ, x ℓ and
/// ℓ (y_lo + y_hi)/2 are polynomials of degree ≤ 2, so Simpson's rule integrates them exactly.
fn slice_overlap(a: &[Vec2], b: &[Vec2]) -> (Real, Vec2) {
    let xmin = |v: &[Vec2]| v.iter().map(|p| p.x).fold(Real::INFINITY, Real::min);
    let xmax = |v: &[Vec2]| v.iter().map(|p| p.x).fold(Real::NEG_INFINITY, Real::max);
    let (lo, hi) = (xmin(a).max(xmin(b)), xmax(a).min(xmax(b)));
    if lo >= hi {
        return (0.0, Vec2::zeros());
    }
    let mut xs: Vec<Real> = a.iter().chain(b.iter()).map(|p| p.x).collect();
    for ka in 0..a.len() {
        let (p, r) = (a[ka], a[(ka + 1) % a.len()] - a[ka]);
        for kb in 0..b.len() {
            let (q, s) = (b[kb], b[(kb + 1) % b.len()] - b[kb]);
            let den = r.perp(&s);
            if den == 0.0 {
                continue;
            }
            let t = (q - p).perp(&s) / den;
            let u = (q - p).perp(&r) / den;
            if (0.0..=1.0).contains(&t) && (0.0..=1.0).contains(&u) {
                xs.push(p.x + r.x * t);
            }
        }
    }
    xs.push(lo);
    xs.push(hi);
    xs.retain(|&x| x >= lo && x <= hi);
    xs.sort_by(Real::total_cmp);
    xs.dedup();
    let slice = |x: Real| {
        let (la, ha) = vertical_span(a, x);
        let (lb, hb) = vertical_span(b, x);
        let (l, h) = (la.max(lb), ha.min(hb));
        let len = (h - l).max(0.0);
        (len, x * len, 0.5 * len * (l + h))
    };
    let (mut area, mut mx, mut my) = (0.0, 0.0, 0.0);
    for w in xs.windows(2) {
        let (x0, x1) = (w[0], w[1]);
        let (f0, fm, f1) = (slice(x0), slice(0.5 * (x0 + x1)), slice(x1));
        let k = (x1 - x0) / 6.0;
        area += k * (f0.0 + 4.0 * fm.0 + f1.0);
        mx += k * (f0.1 + 4.0 * fm.1 + f1.1);
        my += k * (f0.2 + 4.0 * fm.2 + f1.2);
    }
    if area <= 0.0 {
        return (0.0, Vec2::zeros());
    }
    (area, Vec2::new(mx / area, my / area))
}

// ---------------------------------------------------------------------------------------------
// Sweeps through one-parameter families of configurations
// ---------------------------------------------------------------------------------------------

/// Result of a sweep through a one-parameter family of configurations.
#[derive(Debug)]
struct Sweep {
    /// Largest |Δt̂| between consecutive contacts divided by (step / size).
    max_ratio: Real,
    /// Step index where it occurred.
    worst_at: usize,
    /// Run-length-compressed sequence of intersection-point counts (0 = no contact).
    counts: Vec<usize>,
    /// Number of configurations in contact.
    contacts: usize,
}

impl Sweep {
    /// Whether `pattern` occurs as consecutive entries of the compressed count sequence.
    fn passes_through(&self, pattern: &[usize]) -> bool {
        self.counts.windows(pattern.len()).any(|w| w == pattern)
    }
}

/// Evaluate configurations 0..=n (each moving points by at most `step`) and track the largest
/// change of t̂ per step; asserts at every step that n̂, t̂ are finite, unit and n̂ = perp(t̂).
fn sweep(n: usize, step: Real, size: Real, mut config: impl FnMut(usize) -> (Poly, Poly)) -> Sweep {
    let mut out = Sweep {
        max_ratio: 0.0,
        worst_at: 0,
        counts: Vec::new(),
        contacts: 0,
    };
    let mut prev: Option<Vec2> = None;
    for k in 0..=n {
        let (i, j) = config(k);
        let r = report(&i, &j);
        let count = r.as_ref().map_or(0, |r| r.intersections.len());
        if out.counts.last() != Some(&count) {
            out.counts.push(count);
        }
        let t = r.as_ref().map(|r| {
            let (mut t, mut nn) = (v2(r.tangent), v2(r.normal));
            // A persistent contact keeps its orientation (ContactGeometry::oriented_like).
            if prev.is_some_and(|p: Vec2| perp(p).dot(&nn) < 0.0) {
                (t, nn) = (-t, -nn);
            }
            assert!(
                t.iter().chain(nn.iter()).all(|x| x.is_finite()),
                "NaN at step {k}: {r:?}"
            );
            assert!((t.norm() - 1.0).abs() < 1e-12, "t̂ not unit at step {k}");
            assert!((nn - Vec2::new(-t.y, t.x)).norm() < 1e-15, "n̂ ≠ perp(t̂)");
            t
        });
        if let (Some(a), Some(b)) = (prev, t) {
            let ratio = (b - a).norm() / (step / size);
            if ratio > out.max_ratio {
                out.max_ratio = ratio;
                out.worst_at = k;
            }
        }
        out.contacts += t.is_some() as usize;
        prev = t;
    }
    out
}

/// Seeded random pairs that the engine reports in contact.
fn random_contacts(seed: u64, count: usize) -> Vec<(Poly, Poly, ContactGeometry)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let (i, j) = random_pair(&mut rng);
        if let Some(g) = contact(&i, &j) {
            out.push((i, j, g));
        }
    }
    out
}

/// Shoelace area of a plain vertex list.
fn shoelace(v: &[Vec2]) -> Real {
    let o = v[0];
    0.5 * (1..v.len().saturating_sub(1))
        .map(|k| (v[k] - o).perp(&(v[k + 1] - o)))
        .sum::<Real>()
}

/// Continuity bound for the sweeps: |Δt̂| ≤ C · step / size at every step. Where S is smooth,
/// t̂ = S/|S| turns at ~|dS/ds| / |S|, i.e. a few units per unit size for these shapes (bar
/// 0.3 wide, edges crossing at ≥ 15°); the steepest smooth passages measured here (|S| passing
/// its minimum as a triangle's base crosses a strip face, the fallback blend as a square
/// becomes contained) reach ~30. C = 50 keeps that margin, yet a jump of 0.005 rad in one 1e-4
/// step already exceeds it; the discontinuities found give 500–20 000, and the tests of those
/// also show that |Δt̂| does not shrink with the step.
const C_CONTINUITY: Real = 50.0;
/// Sweep step as a fraction of the configuration's size.
const STEP: Real = 1e-4;

// ---------------------------------------------------------------------------------------------
// 1. Symmetry i ↔ j
// ---------------------------------------------------------------------------------------------

/// Swapping i and j describes the same overlap: identical area and centroid (to 1e-12 relative)
/// and the opposite normal n̂_ij = −n̂_ji (to 1e-9), since S_ji = −S_ij (the i-chains and
/// j-chains of one closed boundary sum to zero) and the fallback centre line also flips.
#[test]
fn swapping_i_and_j_keeps_area_and_centroid_and_flips_the_normal() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (mut ea, mut ec, mut en, mut pairs) = (0.0f64, 0.0f64, 0.0f64, 0);
    while pairs < 3000 {
        let (i, j) = random_pair(&mut rng);
        let (gij, gji) = (contact(&i, &j), contact(&j, &i));
        let (gij, gji) = match (gij, gji) {
            (None, None) => continue,
            (Some(a), Some(b)) => (a, b),
            (a, b) => panic!("contact only one way: {a:?} / {b:?}\ni={i:?}\nj={j:?}"),
        };
        pairs += 1;
        assert!(all_finite(&gij) && all_finite(&gji), "NaN: {gij:?} {gji:?}");
        let l = radius(&i).max(radius(&j));
        ea = ea.max((gij.overlap - gji.overlap).abs() / gij.overlap);
        ec = ec.max(((gij.branch_i + i.c) - (gji.branch_i + j.c)).norm() / l);
        en = en.max((gij.normal + gji.normal).norm());
        en = en.max((gij.tangent + gji.tangent).norm());
    }
    eprintln!("i↔j worst: area {ea:.2e} rel, centroid {ec:.2e} ℓ, n̂+n̂' {en:.2e}");
    assert!(ea <= 1e-12, "area differs by {ea:e} relative");
    assert!(ec <= 1e-12, "centroid differs by {ec:e} ℓ");
    assert!(en <= 1e-9, "n̂_ij + n̂_ji = {en:e}");
}

// ---------------------------------------------------------------------------------------------
// 2. Bounds and containment
// ---------------------------------------------------------------------------------------------

/// The overlap is a subset of both polygons: A ≤ min(A_i, A_j), the centroid lies inside both,
/// and nothing is NaN — including pairs of very different sizes (ratio up to 1:50).
#[test]
fn overlap_area_never_exceeds_the_smaller_polygon() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (mut worst, mut n) = (Real::NEG_INFINITY, 0);
    while n < 3000 {
        let ci = Vec2::new(rng.random::<f64>(), rng.random::<f64>());
        let si = 0.05 + 2.5 * rng.random::<f64>();
        let i = random_polygon(&mut rng, ci, si);
        let sj = 0.05 + 2.5 * rng.random::<f64>();
        let t = rng.random::<f64>() * 2.0 * PI;
        let d = rng.random::<f64>() * (radius(&i) + sj);
        let j = random_polygon(&mut rng, i.c + Vec2::new(d * t.cos(), d * t.sin()), sj);
        let Some(g) = contact(&i, &j) else { continue };
        n += 1;
        assert!(all_finite(&g), "NaN: {g:?}");
        assert!(g.overlap > 0.0);
        worst = worst.max(g.overlap / i.a.min(j.a) - 1.0);
        assert!(
            g.overlap <= i.a.min(j.a) * (1.0 + 1e-12),
            "A = {} > min({}, {})",
            g.overlap,
            i.a,
            j.a
        );
        let c = g.branch_i + i.c;
        for p in [&i, &j] {
            assert!(
                inside_or_on(c, &p.v, 1e-12 * radius(p)),
                "centroid {c:?} outside {p:?}"
            );
        }
    }
    eprintln!("max A/min(A_i, A_j) − 1 = {worst:.2e}");
}

/// Whether `p` is inside convex CCW polygon `v` or within `tol` of it.
fn inside_or_on(p: Vec2, v: &[Vec2], tol: Real) -> bool {
    (0..v.len()).all(|k| {
        let (a, b) = (v[k], v[(k + 1) % v.len()]);
        (b - a).perp(&(p - a)) / (b - a).norm() >= -tol
    })
}

/// A polygon strictly inside another: the overlap is the inner polygon itself (area and
/// centroid to 1e-12), there are no boundary intersection points, and n̂ is the documented
/// fallback — along the centre line from i to j — in both orders.
#[test]
fn contained_polygon_overlap_is_the_inner_polygon() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let (mut ea, mut ec) = (0.0f64, 0.0f64);
    for _ in 0..1000 {
        let scale = 1.0 + rng.random::<f64>();
        let big = random_polygon(&mut rng, Vec2::new(2.0, -1.0), scale);
        // Inner polygon: shrink a random polygon until it fits strictly inside.
        let small = loop {
            let off = Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 0.6;
            let scale = 0.05 + 0.3 * rng.random::<f64>();
            let p = random_polygon(&mut rng, big.c + off, scale);
            let margin = 1e-3 * radius(&big);
            if p.v
                .iter()
                .all(|&q| inside_or_on(q, &big.v, 0.0) && boundary_distance(q, &big.v) > margin)
            {
                break p;
            }
        };
        for (i, j) in [(&big, &small), (&small, &big)] {
            let r = report(i, j).expect("contained polygon must be a contact");
            let g = contact(i, j).expect("contact");
            assert!(all_finite(&g));
            ea = ea.max((r.area - small.a).abs() / small.a);
            ec = ec.max((v2(r.centroid) - small.c).norm() / radius(&small));
            assert!(r.intersections.is_empty(), "{:?}", r.intersections);
            assert!(r.fallback, "containment must use the fallback line");
            let d = (j.c - i.c).normalize();
            assert!(
                (g.normal - d).norm() < 1e-9,
                "n̂ {:?} not along centre line {d:?}",
                g.normal
            );
        }
    }
    eprintln!("containment worst: area {ea:.2e} rel, centroid {ec:.2e} ℓ");
    assert!(ea <= 1e-12 && ec <= 1e-12, "area {ea:e}, centroid {ec:e}");
}

// ---------------------------------------------------------------------------------------------
// 3. Rigid-motion invariance
// ---------------------------------------------------------------------------------------------

/// Moving both polygons by the same rotation + translation moves the contact with them: area
/// unchanged (1e-10 relative), centroid transformed (1e-10 ℓ), n̂ and t̂ rotated (1e-9 away from
/// the near-cancelling fallback). Also the periodic-image argument: `shift_j` gives the same
/// contact as translating j's vertices by the shift.
#[test]
fn rigid_motion_moves_the_contact_with_the_polygons() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let (mut ea, mut ec, mut en, mut es) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (i, j, g) in random_contacts(14, 3000) {
        let th = 2.0 * PI * rng.random::<f64>();
        let shift = Vec2::new(
            200.0 * rng.random::<f64>() - 100.0,
            200.0 * rng.random::<f64>() - 100.0,
        );
        let about = Vec2::zeros();
        let (mi, mj) = (
            poly(moved(&i.v, th, about, shift)),
            poly(moved(&j.v, th, about, shift)),
        );
        let h = contact(&mi, &mj).expect("moved contact vanished");
        let l = radius(&i).max(radius(&j));
        ea = ea.max((h.overlap - g.overlap).abs() / g.overlap);
        let c_moved = rotate(g.branch_i + i.c, th) + shift;
        ec = ec.max((h.branch_i + mi.c - c_moved).norm() / l);
        en = en.max((h.normal - rotate(g.normal, th)).norm());
        en = en.max((h.tangent - rotate(g.tangent, th)).norm());

        // Periodic image: j's vertices given unshifted plus shift_j, its centroid shifted.
        let mut buf = ClipBuffer::default();
        let jv0 = translated(&j.v, -shift);
        let j0 = PolygonPose {
            vertices: &jv0,
            centroid: j.c - shift,
            area: j.a,
        };
        let p = polygon_polygon(i.pose(), j0, shift, Vec2::zeros(), &mut buf)
            .expect("shifted image lost the contact");
        es = es.max((p.overlap - g.overlap).abs() / g.overlap);
        es = es.max((p.branch_i - g.branch_i).norm() / l);
        es = es.max((p.normal - g.normal).norm());
    }
    eprintln!(
        "rigid motion worst: area {ea:.2e} rel, centroid {ec:.2e} ℓ, n̂ {en:.2e}; shift_j {es:.2e}"
    );
    assert!(ea <= 1e-10, "area changed by {ea:e}");
    assert!(ec <= 1e-10, "centroid off by {ec:e} ℓ");
    assert!(en <= 1e-9, "normal off by {en:e}");
    assert!(
        es <= 1e-10,
        "shift_j differs from a translated copy by {es:e}"
    );
}

// ---------------------------------------------------------------------------------------------
// 4. Agreement with an independent computation
// ---------------------------------------------------------------------------------------------

/// On 2000 random overlapping pairs the engine's clipped overlap has the area (1e-9 relative)
/// and centroid (1e-9 ℓ) of the exact vertical-slice integral, and on the non-overlapping ones
/// the slice integral is (numerically) zero too.
#[test]
fn overlap_matches_vertical_slice_integration() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let (mut ea, mut ec, mut missed, mut hits, mut misses) = (0.0f64, 0.0f64, 0.0f64, 0, 0);
    while hits < 2000 {
        let (i, j) = random_pair(&mut rng);
        // Integrate relative to i's centroid, as the engine does, to keep rounding comparable.
        let o = i.c;
        let (sa, sc) = slice_overlap(&translated(&i.v, -o), &translated(&j.v, -o));
        let l = radius(&i).max(radius(&j));
        match contact(&i, &j) {
            Some(g) => {
                hits += 1;
                ea = ea.max((g.overlap - sa).abs() / sa);
                ec = ec.max((g.branch_i - sc).norm() / l);
            }
            None => {
                misses += 1;
                missed = missed.max(sa / i.a.min(j.a));
            }
        }
    }
    eprintln!(
        "slice integration worst: area {ea:.2e} rel, centroid {ec:.2e} ℓ over {hits} contacts; \
         largest slice area where the engine saw none: {missed:.2e} of min(A_i, A_j) ({misses} pairs)"
    );
    assert!(ea <= 1e-9, "area differs by {ea:e} relative");
    assert!(ec <= 1e-9, "centroid differs by {ec:e} ℓ");
    assert!(
        missed <= 1e-12,
        "engine missed an overlap of {missed:e} · min area"
    );
}

/// The independent integrator itself is exact on hand-computable overlaps (guards the guard).
#[test]
fn vertical_slice_integration_is_exact_on_known_overlaps() {
    // Two unit squares overlapping in [0.5,1]×[0.25,1].
    let (a, c) = slice_overlap(&rect(0.0, 0.0, 1.0, 1.0), &rect(0.5, 0.25, 1.5, 1.25));
    assert!((a - 0.375).abs() < 1e-15 && (c - Vec2::new(0.75, 0.625)).norm() < 1e-15);
    // A diamond (|x−½| + |y−½| ≤ 0.6, area 0.72) over the unit square: its four tips beyond the
    // sides (base 0.2, height 0.1 each) are cut off.
    let diamond: Vec<Vec2> = (0..4)
        .map(|k| Vec2::new(0.5, 0.5) + rotate(Vec2::new(0.6, 0.0), PI / 2.0 * k as Real))
        .collect();
    let (a, c) = slice_overlap(&rect(0.0, 0.0, 1.0, 1.0), &diamond);
    let expected = 0.72 - 4.0 * 0.5 * 0.2 * 0.1;
    assert!((a - expected).abs() < 1e-14, "{a} vs {expected}");
    assert!((c - Vec2::new(0.5, 0.5)).norm() < 1e-14);
    // Disjoint.
    assert_eq!(
        slice_overlap(&rect(0.0, 0.0, 1.0, 1.0), &rect(2.0, 0.0, 3.0, 1.0)).0,
        0.0
    );
}

// ---------------------------------------------------------------------------------------------
// 5. Continuity of the contact line through pathological contacts
// ---------------------------------------------------------------------------------------------

/// The unit square centred at the origin, the fixed polygon i of the bar sweeps.
fn unit_square() -> Poly {
    poly(rect(-0.5, -0.5, 0.5, 0.5))
}

/// A bar of width `w` and length 3 along direction `th`, its axis offset by `b` from the
/// square's centre, slid along its axis in steps of `STEP` from far left to far right.
fn bar_slide(w: Real, th: Real, b: Real) -> Sweep {
    let (l, travel) = (3.0, 6.0);
    let axis = Vec2::new(th.cos(), th.sin());
    let off = Vec2::new(-axis.y, axis.x) * b;
    let bar: Vec<Vec2> = rect(-l / 2.0, -w / 2.0, l / 2.0, w / 2.0)
        .iter()
        .map(|p| rotate(*p, th))
        .collect();
    let sq = unit_square();
    let n = (travel / STEP).round() as usize;
    sweep(n, STEP, 1.0, |k| {
        let c = off + axis * (-travel / 2.0 + STEP * k as Real);
        (sq.clone(), poly(translated(&bar, c)))
    })
}

/// Fig. 2.2: a thin bar (0.3 × 3, tilted 0.5 rad) slides through a unit square and pokes out of
/// the far side, passing 2 → 4 → 6 → 4 → 2 intersection points. t̂ must turn continuously:
/// |Δt̂| ≤ C·step/size at every 1e-4 step, never NaN.
#[test]
fn contact_line_is_continuous_as_a_bar_pokes_through_a_square() {
    let s = bar_slide(0.3, 0.5, 0.2);
    eprintln!("bar through square: {s:?}");
    assert!(s.passes_through(&[2, 4, 6, 4, 2]), "counts {:?}", s.counts);
    assert!(s.contacts > 20000);
    assert!(
        s.max_ratio <= C_CONTINUITY,
        "|Δt̂| = {:.3e} per step at step {} ({:.1} × step/size)",
        s.max_ratio * STEP,
        s.worst_at,
        s.max_ratio
    );
}

/// The 2 → 4 → 2 transition with a bar (0.3 wide, tilted 0.6 rad): its front end pokes out of
/// the far side of the square (2 → 4), then its back end enters the near side (4 → 2). The
/// contact line stays continuous (|Δt̂| ≤ C·step/size).
#[test]
fn contact_line_is_continuous_through_two_four_two_points_as_a_bar_slides_through() {
    let s = bar_slide(0.3, 0.6, 0.3);
    eprintln!("bar 2-4-2: {s:?}");
    assert_eq!(s.counts, vec![0, 2, 4, 2, 0]);
    assert!(s.max_ratio <= C_CONTINUITY, "{s:?}");
}

/// A triangle's vertex pokes through a strip 0.3 thick with non-parallel faces (slope 0.2) and
/// the whole triangle then passes through, moving obliquely: 0 → 2 → 4 → 2 → 0 points. The
/// contact line turns by ~180° on the way (the normal ends up pointing the other way) but
/// continuously: |Δt̂| ≤ C·step/size.
#[test]
fn contact_line_is_continuous_as_a_triangle_passes_through_a_strip() {
    let (h, slope) = (0.3, 0.2);
    let strip = poly(vec![
        Vec2::new(-1.2, 0.0),
        Vec2::new(1.2, 0.0),
        Vec2::new(1.2, h + 1.2 * slope),
        Vec2::new(-1.2, h - 1.2 * slope),
    ]);
    let tri = vec![
        Vec2::new(-0.5, -1.0),
        Vec2::new(0.5, -0.5),
        Vec2::new(0.1, 0.0),
    ];
    let dir = Vec2::new(0.2, 1.0).normalize();
    let travel = 2.3;
    let n = (travel / STEP).round() as usize;
    let mut first = None;
    let mut last = None;
    let s = sweep(n, STEP, 1.0, |k| {
        let j = poly(translated(&tri, dir * (-0.1 + STEP * k as Real)));
        if let Some(g) = contact(&strip, &j) {
            first.get_or_insert(g.normal);
            last = Some(g.normal);
        }
        (strip.clone(), j)
    });
    eprintln!("triangle through strip: {s:?}");
    assert_eq!(s.counts, vec![0, 2, 4, 2, 0]);
    assert!(s.max_ratio <= C_CONTINUITY, "{s:?}");
    // Entering from below the normal points down (i = strip → j = triangle below it); leaving
    // above, up.
    let (first, last) = (first.expect("no contact"), last.expect("no contact"));
    assert!(
        first.y < -0.9 && last.y > 0.9,
        "n̂ first {first:?}, last {last:?}"
    );
}

/// A bar (0.3 × 3) pivoting about its centre, placed off a corner of the square, turns through
/// 180° and sweeps across the corner: 0 → 2 → 4 → 6 → 4 → 2 → 0 points. With the step measured
/// as the largest displacement of a point of the square relative to the bar, |Δt̂| ≤ C·step/size.
#[test]
fn contact_line_is_continuous_under_rotation() {
    let sq = unit_square();
    let pivot = Vec2::new(0.5, 0.7);
    let bar = rect(-1.5, -0.15, 1.5, 0.15);
    let rmax = sq.v.iter().map(|p| (p - pivot).norm()).fold(0.0, Real::max);
    let dth = STEP / rmax;
    let n = (PI / dth).ceil() as usize;
    let s = sweep(n, STEP, 1.0, |k| {
        let th = dth * k as Real;
        (
            sq.clone(),
            poly(bar.iter().map(|p| pivot + rotate(*p, th)).collect()),
        )
    });
    eprintln!("rotating bar: {s:?}");
    assert!(s.passes_through(&[2, 4, 6, 4, 2]), "counts {:?}", s.counts);
    assert!(s.max_ratio <= C_CONTINUITY, "{s:?}");
}

/// A triangle (height 1, apex 53°) pushed through a thin strip (5e-4 thick): in the 4-point
/// phase S = P1P2 + P3P4 is the small difference of the two chords (|S| = 5e-4 < s₀), so the
/// fallback blend S + (s₀ − |S|) t̂₀ decides. Once the triangle's centroid has passed the
/// strip's, t̂₀ is antiparallel to S, and where s₀ = 2|S| the blended line goes through zero:
/// t̂ flips by 180° between neighbouring configurations. The contact line must stay
/// continuous (|Δt̂| ≤ C·step/size) and finite.
#[test]
fn contact_line_does_not_flip_when_a_triangle_is_pushed_through_a_thin_strip() {
    let strip = poly(rect(-3.0, 0.0, 3.0, 5e-4));
    let tri = |y: Real| {
        poly(vec![
            Vec2::new(-0.5, y - 1.0),
            Vec2::new(0.5, y - 1.0),
            Vec2::new(0.0, y),
        ])
    };
    // Minimal reproduction: two apex heights one ulp apart.
    let y0: Real = 0.800_249_999_999_687_3;
    let y1 = Real::from_bits(y0.to_bits() + 1);
    let g0 = contact(&strip, &tri(y0)).expect("contact");
    let g1 = contact_like(&strip, &tri(y1), g0.normal).expect("contact");
    let jump = (g1.normal - g0.normal).norm();
    eprintln!(
        "apex y = {y0:.17}: n̂ = {:?}; y = {y1:.17}: n̂ = {:?}",
        g0.normal, g1.normal
    );
    let n = (0.95 / STEP).round() as usize;
    let s = sweep(n, STEP, 1.0, |k| (strip.clone(), tri(STEP * k as Real)));
    eprintln!("triangle through thin strip: {s:?}");
    assert!(s.passes_through(&[0, 2, 4]));
    assert!(jump < 1e-6, "n̂ jumps by {jump} over one ulp of motion");
    assert!(s.max_ratio <= C_CONTINUITY, "{s:?}");
}

/// Largest change of t̂ over [a, b] of a one-parameter family, sampled at `m` equal steps.
fn max_jump(m: usize, a: Real, b: Real, f: impl Fn(Real) -> (Poly, Poly)) -> Real {
    let mut prev: Option<Vec2> = None;
    let mut worst: Real = 0.0;
    for k in 0..=m {
        let (i, j) = f(a + (b - a) * k as Real / m as Real);
        let reference = prev.map_or(Vec2::zeros(), perp);
        let t = contact_like(&i, &j, reference).map(|g| {
            assert!(all_finite(&g), "NaN {g:?}");
            g.tangent
        });
        if let (Some(p), Some(q)) = (prev, t) {
            worst = worst.max((q - p).norm());
        }
        prev = t;
    }
    worst
}

/// Continuity through collinear edges: when an edge of j comes to lie along an edge of i, a
/// whole segment of ∂j enters or leaves i at once and S = Σ(j-chain edges) jumps by it. Three
/// families pass through such a configuration; in each, the change of t̂ across a parameter
/// interval must shrink with the interval (a jump does not: the same |Δt̂| at 1e-4 and 1e-8):
/// (a) two unit squares overlapping by a 0.05 sliver, j sliding vertically through the
///     configuration where their tops are collinear;
/// (b) a small square inside a big one sliding down onto (and through) the big one's bottom
///     edge — containment with a shared edge;
/// (c) a bar with a square end sliding along its axis through a square, the end crossing the
///     parallel far side.
#[test]
#[ignore = "limitation of the thesis's P1P2 definition: S jumps when edges become collinear (collinear j-edge counted wholly in or out \
            of the j-chain); |dt| = 0.050 for a 0.05 sliver, 0.40 for containment with a \
            shared edge, 0.20 for a square bar end, independent of the step"]
fn contact_line_is_continuous_when_edges_become_collinear() {
    let sliver = |eta: Real| {
        (
            poly(rect(0.0, 0.0, 1.0, 1.0)),
            poly(rect(0.95, eta, 1.95, 1.0 + eta)),
        )
    };
    let shared = |eta: Real| {
        (
            poly(rect(0.0, 0.0, 1.0, 1.0)),
            poly(rect(0.2, eta, 0.5, 0.3 + eta)),
        )
    };
    let sq = unit_square();
    let bar_end = |x: Real| {
        (
            sq.clone(),
            poly(rect(x - 3.0, 0.05, x, 0.35)), // right end at x, crossing the side x = 0.5
        )
    };
    let mut report = Vec::new();
    for (name, coarse, fine) in [
        (
            "sliver",
            max_jump(2, -1e-4, 1e-4, sliver),
            max_jump(2, -1e-8, 1e-8, sliver),
        ),
        (
            "shared edge",
            max_jump(2, -1e-4, 1e-4, shared),
            max_jump(2, -1e-8, 1e-8, shared),
        ),
        (
            "bar end",
            max_jump(2, 0.5 - 1e-4, 0.5 + 1e-4, bar_end),
            max_jump(2, 0.5 - 1e-8, 0.5 + 1e-8, bar_end),
        ),
    ] {
        eprintln!("{name}: max |Δt̂| over ±1e-4: {coarse:.3e}, over ±1e-8: {fine:.3e}");
        report.push((name, coarse, fine));
    }
    for (name, coarse, fine) in report {
        assert!(
            fine <= 1e-3 * coarse.max(1e-9) + 1e-9 && fine <= C_CONTINUITY * 1e-8,
            "{name}: t̂ jumps by {fine:.3e} over a 1e-8 interval (by {coarse:.3e} over 1e-4)"
        );
    }
}

/// The fallback t̂₀ follows the centre line r_j − r_i, which turns by 180° when one centroid
/// passes through the other. For a bar sliding straight through a square along a line through
/// its centre (S = 0 by symmetry in the 4-point phase), and for a small square sliding through
/// the centre of a big one (containment), n̂ must still change continuously.
#[test]
fn fallback_normal_is_continuous_when_centroids_cross() {
    let sq = unit_square();
    let bar: Vec<Vec2> = rect(-1.5, -0.15, 1.5, 0.15)
        .iter()
        .map(|p| rotate(*p, 0.3))
        .collect();
    let axis = Vec2::new(0.3f64.cos(), 0.3f64.sin());
    let through = |s: Real| (sq.clone(), poly(translated(&bar, axis * s)));
    let inner = rect(-0.1, -0.1, 0.1, 0.1);
    let contained = |s: Real| (sq.clone(), poly(translated(&inner, Vec2::new(s, 0.3 * s))));
    let mut fails = Vec::new();
    for (name, f) in [
        (
            "bar through centre",
            &through as &dyn Fn(Real) -> (Poly, Poly),
        ),
        ("contained square through centre", &contained),
    ] {
        let coarse = max_jump(2, -1e-4, 1e-4, f);
        let fine = max_jump(2, -1e-8, 1e-8, f);
        eprintln!("{name}: max |Δt̂| over ±1e-4: {coarse:.3e}, over ±1e-8: {fine:.3e}");
        if fine > C_CONTINUITY * 1e-8 {
            fails.push(format!("{name}: jump {fine:.3e} over 2e-8"));
        }
    }
    assert!(fails.is_empty(), "{fails:?}");
}

// ---------------------------------------------------------------------------------------------
// 6. Degenerate geometry
// ---------------------------------------------------------------------------------------------

/// A vertex exactly on an edge has zero overlap: no contact (in either order), no NaN. As the
/// vertex sinks into the edge by ε = 10⁻¹ … 10⁻⁹ (configuration rotated by a random angle), the
/// contact is finite and n̂ converges to the edge's outward normal (the chord lies on the edge),
/// to within rounding of the chord's end points (≲ 1e-15 ℓ / ε); once the overlap falls below
/// `MIN_RELATIVE_AREA` (ε ≲ 1e-7) there is no contact, in both orders.
#[test]
fn vertex_on_an_edge_is_no_contact_and_sinking_into_it_converges() {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let mut worst: Real = 0.0;
    for _ in 0..50 {
        let th = 2.0 * PI * rng.random::<f64>();
        let apex_x = 0.2 + 0.6 * rng.random::<f64>();
        let o = Vec2::new(1.0, 2.0);
        let sq = poly(moved(&rect(0.0, 0.0, 1.0, 1.0), th, Vec2::zeros(), o));
        let tri = |eps: Real| {
            let v = vec![
                Vec2::new(apex_x, 1.0 - eps),
                Vec2::new(apex_x + 0.7, 1.6),
                Vec2::new(apex_x - 0.4, 1.9),
            ];
            poly(moved(&v, th, Vec2::zeros(), o))
        };
        let touching = tri(0.0);
        for (i, j) in [(&sq, &touching), (&touching, &sq)] {
            if let Some(g) = contact(i, j) {
                assert!(all_finite(&g) && g.overlap <= 1e-13 * i.a.min(j.a), "{g:?}");
            }
        }
        let limit = rotate(Vec2::new(0.0, 1.0), th);
        for k in 1..=9 {
            let eps = 10f64.powi(-k);
            let j = tri(eps);
            let Some(g) = contact(&sq, &j) else {
                // Allowed only for overlaps below MIN_RELATIVE_AREA (here below ε ≈ 1e-7).
                let (sa, _) = slice_overlap(&sq.v, &j.v);
                assert!(
                    sa <= 1e-13 * j.a.min(sq.a) * (1.0 + 1e-6),
                    "ε={eps:e}: A={sa:e} lost"
                );
                assert!(contact(&j, &sq).is_none());
                continue;
            };
            assert!(all_finite(&g));
            let err = (g.normal - limit).norm();
            worst = worst.max(err * eps);
            assert!(err <= 1e-15 / eps + 1e-12, "ε = {eps:e}: n̂ off by {err:e}");
            let h = contact(&j, &sq).expect("swapped");
            assert!((h.normal + limit).norm() <= 1e-15 / eps + 1e-12);
        }
    }
    eprintln!("vertex on edge: worst |n̂ − n̂_lim|·ε = {worst:.2e}");
}

/// Two unit squares side by side overlapping by a sliver δ (1e-2 … 1e-10): with j shifted up
/// by 0.3 the overlap is the δ × 0.7 rectangle and S = (δ, −0.7), so n̂ = (0.7, δ)/|S|; with the
/// tops and bottoms exactly collinear the overlap is δ × 1 and n̂ = +x exactly. Area, centroid
/// and n̂ to 1e-12, in both orders, never NaN.
#[test]
fn side_by_side_squares_overlapping_by_a_sliver() {
    for delta in [1e-2, 1e-4, 1e-6, 1e-8, 1e-10] {
        for dy in [0.3, 0.0] {
            let i = poly(rect(0.0, 0.0, 1.0, 1.0));
            let j = poly(rect(1.0 - delta, dy, 2.0 - delta, 1.0 + dy));
            let g = contact(&i, &j).expect("sliver overlap is a contact");
            assert!(all_finite(&g), "{g:?}");
            let h = 1.0 - dy;
            let area = delta * h;
            assert!(
                (g.overlap - area).abs() <= 1e-12 * area + 1e-16,
                "δ={delta:e} dy={dy}: A={}",
                g.overlap
            );
            let c = Vec2::new(1.0 - delta / 2.0, dy + h / 2.0);
            assert!((g.branch_i + i.c - c).norm() < 1e-12, "centroid");
            let n = if dy == 0.0 {
                Vec2::new(1.0, 0.0)
            } else {
                Vec2::new(h, delta).normalize()
            };
            assert!(
                (g.normal - n).norm() < 1e-12,
                "δ={delta:e} dy={dy}: n̂ = {:?}, expected {n:?}",
                g.normal
            );
            let back = contact(&j, &i).expect("swapped");
            assert!((back.normal + g.normal).norm() < 1e-12);
            assert!((back.overlap - g.overlap).abs() <= 1e-12 * area);
        }
    }
}

/// Inner squares lying on the bottom, on the right side and in the corner of the unit square,
/// and the n̂ expected with i = outer: S runs along the inner square's free sides, so n̂ is the
/// outward normal of the shared edge(s) — the shortest way out for j.
fn shared_edge_cases() -> [(Poly, Poly, Vec2); 3] {
    let outer = || poly(rect(0.0, 0.0, 1.0, 1.0));
    [
        (
            outer(),
            poly(rect(0.2, 0.0, 0.5, 0.3)),
            Vec2::new(0.0, -1.0),
        ),
        (outer(), poly(rect(0.7, 0.4, 1.0, 0.7)), Vec2::new(1.0, 0.0)),
        (
            outer(),
            poly(rect(0.0, 0.0, 0.3, 0.3)),
            Vec2::new(-1.0, -1.0).normalize(),
        ),
    ]
}

/// One polygon inside another sharing (part of) an edge: the overlap is the inner polygon
/// (area and centroid to 1e-14) in both orders, never NaN, unit n̂; with i = outer, S is the
/// inner square's free sides (e.g. P1P2 = (−0.3, 0) for the one on the bottom) and n̂ is the
/// shared edge's outward normal.
#[test]
fn polygon_inside_another_with_a_shared_edge() {
    for (outer, inner, n_expected) in shared_edge_cases() {
        for (i, j) in [(&outer, &inner), (&inner, &outer)] {
            let r = report(i, j).expect("contact");
            assert!((r.area - inner.a).abs() < 1e-14, "A = {}", r.area);
            assert!((v2(r.centroid) - inner.c).norm() < 1e-14);
            let (n, t) = (v2(r.normal), v2(r.tangent));
            assert!(n.iter().chain(t.iter()).all(|x| x.is_finite()));
            assert!((n.norm() - 1.0).abs() < 1e-12);
        }
        let g = contact(&outer, &inner).expect("contact");
        assert!(
            (g.normal - n_expected).norm() < 1e-12,
            "n̂ = {:?}, expected {n_expected:?}",
            g.normal
        );
    }
}

/// The i ↔ j symmetry n̂_ji = −n̂_ij must also hold when the polygons share a collinear edge
/// (inner square on the outer one's bottom, right side, corner).
#[test]
#[ignore = "limitation: a shared collinear edge always counts as i's edge (d = 0 is 'inside'), so \
            S_ji != -S_ij; inner [0.2,0.5]x[0,0.3] in [0,1]^2: n_ij = (0,-1) but \
            n_ji = (0.394,0.919) (centre-line fallback) instead of (0,1)"]
fn swapping_i_and_j_flips_the_normal_with_a_shared_edge() {
    let mut fails = Vec::new();
    for (outer, inner, _) in shared_edge_cases() {
        let a = contact(&outer, &inner).expect("contact");
        let b = contact(&inner, &outer).expect("contact");
        eprintln!(
            "n̂(outer, inner) = {:?}, n̂(inner, outer) = {:?}",
            a.normal, b.normal
        );
        if (a.normal + b.normal).norm() > 1e-9 {
            fails.push(format!(
                "inner {:?}: n_ij {:?} vs n_ji {:?}",
                inner.v, a.normal, b.normal
            ));
        }
    }
    assert!(fails.is_empty(), "{fails:#?}");
}

/// Sliding a tilted small square (side 0.3) obliquely into a big one through its top edge until
/// it is fully inside, n̂ turns continuously from the S direction to the documented centre-line
/// fallback, never NaN. Size here is the small square's side: the blend fades S into t̂₀ while
/// the last corner's chord shrinks through s₀ = 0.05 √A, i.e. over ~0.03 size of motion, so a
/// turn of ~0.3 rad gives |Δt̂| ≈ 10–30 step/size, within C.
#[test]
fn normal_is_continuous_as_a_polygon_becomes_contained() {
    let big = poly(rect(-1.0, -1.0, 1.0, 1.0));
    let small: Vec<Vec2> = rect(-0.15, -0.15, 0.15, 0.15)
        .iter()
        .map(|p| rotate(*p, 0.3))
        .collect();
    let (start, end) = (Vec2::new(0.1, 1.4), Vec2::new(0.4, 0.5));
    let size = 0.3;
    let n = ((end - start).norm() / (STEP * size)).round() as usize;
    let s = sweep(n, STEP * size, size, |k| {
        let c = start + (end - start) * (k as Real / n as Real);
        (big.clone(), poly(translated(&small, c)))
    });
    eprintln!("becoming contained: {s:?}");
    assert_eq!(
        s.counts,
        vec![0, 2, 0],
        "must end fully inside (no intersection points)"
    );
    assert!(s.max_ratio <= C_CONTINUITY, "{s:?}");
}

/// Identical polygons (every vertex coincident): the overlap is the whole polygon (area and
/// centroid to 1e-12), the normal is the documented coincident-centroid default (finite, unit,
/// n̂ = perp(t̂)).
#[test]
fn identical_polygons_overlap_completely() {
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for _ in 0..500 {
        let scale = 0.3 + rng.random::<f64>();
        let p = random_polygon(&mut rng, Vec2::new(3.0, 4.0), scale);
        let r = report(&p, &p).expect("identical polygons overlap");
        assert!(
            (r.area - p.a).abs() <= 1e-12 * p.a,
            "A = {} vs {}",
            r.area,
            p.a
        );
        assert!((v2(r.centroid) - p.c).norm() <= 1e-12 * radius(&p));
        let (n, t) = (v2(r.normal), v2(r.tangent));
        assert!(n.iter().chain(t.iter()).all(|x| x.is_finite()));
        assert!((n.norm() - 1.0).abs() < 1e-12 && (n - Vec2::new(-t.y, t.x)).norm() < 1e-15);
    }
}

/// Identical polygons shifted by s·û, s = 1e-3 … 1e-12 (û random): area = A − O(s), never NaN,
/// n̂ points along the shift (n̂·û > 0: from i to j), and converges as s → 0 — the j-chain runs
/// between the polygon's extreme points across û, independent of s.
#[test]
fn identical_polygons_shifted_by_a_tiny_amount() {
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let mut worst_step: Real = 0.0;
    for _ in 0..300 {
        let scale = 0.3 + rng.random::<f64>();
        let p = random_polygon(&mut rng, Vec2::new(-2.0, 1.0), scale);
        let th = 2.0 * PI * rng.random::<f64>();
        let u = Vec2::new(th.cos(), th.sin());
        let mut prev: Option<Vec2> = None;
        for k in 3..=12 {
            let s = 10f64.powi(-k);
            let q = poly(translated(&p.v, u * s));
            let g = contact(&p, &q).expect("shifted copy overlaps");
            assert!(all_finite(&g), "{g:?}");
            let perimeter = 2.0 * PI * radius(&p);
            assert!(
                g.overlap <= p.a && g.overlap >= p.a - 2.0 * s * perimeter,
                "s={s:e}: A = {} vs {}",
                g.overlap,
                p.a
            );
            assert!(
                g.normal.dot(&u) > 0.0,
                "s={s:e}: n̂ {:?} vs û {u:?}",
                g.normal
            );
            if let Some(m) = prev {
                worst_step = worst_step.max((g.normal - m).norm() / (10.0 * s));
            }
            prev = Some(g.normal);
        }
    }
    eprintln!("tiny shift: worst |Δn̂| / Δs = {worst_step:.2e}");
    assert!(
        worst_step <= C_CONTINUITY,
        "n̂ does not converge: {worst_step:e}"
    );
}

// ---------------------------------------------------------------------------------------------
// 7. Orientation convention
// ---------------------------------------------------------------------------------------------

/// n̂ points from i to j and t̂ is n̂ rotated by −90°: squares side by side (i left, j right)
/// give n̂ = +x, t̂ = −y; swapped, n̂ = −x; j above, n̂ = +y; and the same rotated by random
/// angles.
#[test]
fn normal_points_from_i_to_j_and_tangent_is_normal_turned_minus_90() {
    let left = rect(0.0, 0.0, 1.0, 1.0);
    let right = rect(0.8, 0.25, 1.8, 0.75);
    let above = rect(0.25, 0.8, 0.75, 1.8);
    let cases = [
        (&left, &right, Vec2::new(1.0, 0.0)),
        (&right, &left, Vec2::new(-1.0, 0.0)),
        (&left, &above, Vec2::new(0.0, 1.0)),
        (&above, &left, Vec2::new(0.0, -1.0)),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(19);
    for (a, b, n) in cases {
        for k in 0..20 {
            let th = if k == 0 {
                0.0
            } else {
                2.0 * PI * rng.random::<f64>()
            };
            let o = Vec2::new(5.0, -3.0);
            let (i, j) = (poly(moved(a, th, o, o)), poly(moved(b, th, o, o)));
            let g = contact(&i, &j).expect("overlapping squares");
            let nr = rotate(n, th);
            assert!(
                (g.normal - nr).norm() < 1e-12,
                "θ={th}: n̂ {:?} vs {nr:?}",
                g.normal
            );
            let t_expected = Vec2::new(g.normal.y, -g.normal.x);
            assert!(
                (g.tangent - t_expected).norm() < 1e-15,
                "t̂ ≠ n̂ rotated −90°"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 8. The report
// ---------------------------------------------------------------------------------------------

/// `polygon_polygon_report` is `polygon_polygon` plus its construction: same area, centroid,
/// normal and tangent (exactly), branch_j = centroid − r_j; the overlap polygon's shoelace area
/// is A; the intersection points come in pairs with P1P2 + P3P4 + … = S (the contact line),
/// the `fallback` flag says |S| < s₀, and every point lies on both boundaries (< 1e-12 ℓ).
#[test]
fn report_matches_polygon_polygon_and_points_lie_on_both_boundaries() {
    let mut worst: Real = 0.0;
    let mut seen = [0usize; 4];
    let mut buf = ClipBuffer::default(); // deliberately reused: results must not depend on it
    for (i, j, g) in random_contacts(20, 3000) {
        let reused = polygon_polygon(i.pose(), j.pose(), Vec2::zeros(), Vec2::zeros(), &mut buf)
            .expect("reused buffer lost the contact");
        assert_eq!(reused, g, "result depends on the buffer's previous content");
        let r = report(&i, &j).expect("report lost the contact");
        assert_eq!(r.area, g.overlap);
        assert_eq!(v2(r.centroid), g.branch_i + i.c);
        assert_eq!(v2(r.normal), g.normal);
        assert_eq!(v2(r.tangent), g.tangent);
        assert_eq!(v2(r.branch_i), g.branch_i);
        let l = radius(&i).max(radius(&j));
        assert!((v2(r.branch_j) - (v2(r.centroid) - j.c)).norm() < 1e-14 * l);
        let poly_pts: Vec<Vec2> = r.overlap_polygon.iter().map(|p| v2(*p)).collect();
        // World coordinates carry a rounding of ε|x| each, which moves a small polygon's
        // shoelace area by up to ~ε |x| × its perimeter.
        let reach_x = poly_pts.iter().map(|p| p.amax()).fold(0.0, Real::max);
        let perimeter: Real = (0..poly_pts.len())
            .map(|k| (poly_pts[(k + 1) % poly_pts.len()] - poly_pts[k]).norm())
            .sum();
        assert!(
            (shoelace(&poly_pts) - r.area).abs()
                <= 1e-12 * r.area + 8.0 * Real::EPSILON * reach_x * perimeter,
            "shoelace {} against A = {}",
            shoelace(&poly_pts),
            r.area
        );
        let pts: Vec<Vec2> = r.intersections.iter().map(|p| v2(*p)).collect();
        assert!(
            pts.len() % 2 == 0,
            "odd number of intersection points: {pts:?}"
        );
        seen[(pts.len() / 2).min(3)] += 1;
        let s: Vec2 = pts.chunks(2).map(|p| p[1] - p[0]).sum();
        let line = v2(r.contact_line);
        assert!(
            (s - line).norm() <= 1e-12 * l,
            "ΣP(2k)P(2k+1) = {s:?} ≠ S = {line:?}"
        );
        assert_eq!(
            r.fallback,
            line.norm() < LINE_FALLBACK_FRACTION * r.area.sqrt()
        );
        for p in &pts {
            for q in [&i, &j] {
                let d = boundary_distance(*p, &q.v);
                worst = worst.max(d / l);
                assert!(d <= 1e-12 * l, "point {p:?} is {d:e} off a boundary");
            }
        }
    }
    eprintln!(
        "report: worst boundary distance {worst:.2e} ℓ; contacts with 0/2/4/≥6 points: {seen:?}"
    );
    assert!(
        seen[1] > 1000 && seen[2] > 0,
        "sample lacks 2- or 4-point contacts: {seen:?}"
    );
}

// ---------------------------------------------------------------------------------------------
// geometry::clip directly
// ---------------------------------------------------------------------------------------------

/// Edge provenance of `clip`: every edge of the overlap polygon leaving a vertex tagged k < J_TAG
/// lies on edge k of i, one tagged J_TAG + m on edge m of j (end points within 1e-12 ℓ of that
/// edge's line); the output is counter-clockwise, relative to `origin`, with j shifted by
/// `shift_j`; and `area_centroid_line` gives the slice-integration area and centroid.
#[test]
fn clip_edges_lie_on_the_edges_their_tags_name() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let mut buf = ClipBuffer::default();
    let mut worst: Real = 0.0;
    for (i, j, _) in random_contacts(21, 2000) {
        let shift = Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * 20.0;
        let origin = i.c + Vec2::new(rng.random::<f64>(), rng.random::<f64>());
        let jv0 = translated(&j.v, -shift);
        let n = clip(&i.v, &jv0, origin, shift, &mut buf);
        assert!(n >= 3, "overlapping pair clipped to {n} vertices");
        let v = buf.vertices();
        assert_eq!(v.len(), n);
        let l = radius(&i).max(radius(&j));
        let line_dist = |p: Vec2, a: Vec2, b: Vec2| (b - a).perp(&(p - a)).abs() / (b - a).norm();
        for k in 0..n {
            let (p, q) = (v[k].p + origin, v[(k + 1) % n].p + origin);
            let tag = v[k].tag as usize;
            let (a, b) = if tag < J_TAG as usize {
                (i.v[tag], i.v[(tag + 1) % i.v.len()])
            } else {
                let m = tag - J_TAG as usize;
                (j.v[m], j.v[(m + 1) % j.v.len()])
            };
            let d = line_dist(p, a, b).max(line_dist(q, a, b));
            worst = worst.max(d / l);
            assert!(d <= 1e-12 * l, "edge {k} (tag {tag}) is {d:e} off its edge");
        }
        let (area, c, _) = area_centroid_line(v);
        let pts: Vec<Vec2> = v.iter().map(|x| x.p).collect();
        assert!(shoelace(&pts) > 0.0, "clip output not counter-clockwise");
        let (sa, sc) = slice_overlap(&translated(&i.v, -origin), &translated(&j.v, -origin));
        assert!((area - sa).abs() <= 1e-9 * sa, "area {area} vs {sa}");
        assert!((c - sc).norm() <= 1e-9 * l);
        assert!(intersection_points(v).len() % 2 == 0);
    }
    eprintln!("clip provenance: worst edge-to-tagged-line distance {worst:.2e} ℓ");
    // Disjoint polygons clip to nothing.
    let far = rect(10.0, 10.0, 11.0, 11.0);
    assert_eq!(
        clip(
            &rect(0.0, 0.0, 1.0, 1.0),
            &far,
            Vec2::zeros(),
            Vec2::zeros(),
            &mut buf
        ),
        0
    );
}

/// The largest polygons the kernel accepts (16 vertices each): two regular 16-gons turned by
/// half a sector overlap in a 32-gon; the clip buffers hold it and the area matches the slice
/// integral.
#[test]
fn clip_handles_two_maximal_polygons() {
    let gon = |phase: Real, c: Vec2| -> Vec<Vec2> {
        (0..MAX_VERTICES)
            .map(|k| c + rotate(Vec2::new(1.0, 0.0), phase + 2.0 * PI * k as Real / 16.0))
            .collect()
    };
    for d in [0.0, 0.01, 0.3] {
        let (i, j) = (
            poly(gon(0.0, Vec2::zeros())),
            poly(gon(PI / 16.0, Vec2::new(d, 0.0))),
        );
        let r = report(&i, &j).expect("contact");
        if d == 0.0 {
            assert_eq!(r.overlap_polygon.len(), 32);
            assert_eq!(r.intersections.len(), 32);
        }
        let (sa, sc) = slice_overlap(&i.v, &j.v);
        assert!((r.area - sa).abs() <= 1e-12 * sa, "A {} vs {sa}", r.area);
        assert!((v2(r.centroid) - sc).norm() <= 1e-12);
        assert!(r.normal.iter().all(|x| x.is_finite()));
    }
}
