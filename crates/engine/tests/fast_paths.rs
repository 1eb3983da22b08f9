//! The fast paths of the polygon contact kernel agree with the plain clip of i by every edge of
//! j: the separating-axis reject never rejects a pair the clip finds overlapping; the clip in
//! the slab along the previous normal (or the centre line), whatever that axis, gives the plain
//! clip's contact up to rounding; and the remembered separating edge changes nothing, bit for
//! bit. On hand-built hard cases (touching, deep, contained, λ = 4 needles with 4 and 6
//! intersection points, parallel edges 10⁻¹² apart, across a periodic seam), on many seeded
//! random pairs (in the plane and across a seam), and on every listed pair of a dense packing
//! in motion.

mod common;
use common::{poly, Poly};
use polydem_engine::contact::TangentialModel;
use polydem_engine::geometry::clip::{
    area_centroid_line, clip_chains, clip_crossings, clip_in_slab, clip_slab, intersection_points,
    ClipBuffer, Crossings,
};
use polydem_engine::geometry::contact_polygon_polygon::{
    polygon_polygon, polygon_polygon_clipped, polygon_polygon_hinted, polygon_polygon_slab,
    PolygonPose,
};
use polydem_engine::geometry::separation::{separated, separated_hinted, SeparatingEdge};
use polydem_engine::geometry::ContactGeometry;
use polydem_engine::math::{Real, Vec2};
use polydem_engine::neighbor::Pair;
use polydem_engine::scene::dense_polygon_packing;
use polydem_engine::shape::ConvexPolygon;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn bits(g: &Option<ContactGeometry>) -> Option<[u64; 7]> {
    g.map(|g| {
        [
            g.overlap.to_bits(),
            g.branch_i.x.to_bits(),
            g.branch_i.y.to_bits(),
            g.normal.x.to_bits(),
            g.normal.y.to_bits(),
            g.tangent.x.to_bits(),
            g.tangent.y.to_bits(),
        ]
    })
}

/// What the kernel gives for the pair, asserted close to the plain clip's for `reference` and for
/// slabs along other axes (the reference is the slab's axis for a touching pair); whether the
/// reject test proved the pair disjoint, and the plain clip's contact.
fn agree(i: &Poly, j: &Poly, shift: Vec2, reference: Vec2) -> (bool, Option<ContactGeometry>) {
    let mut buf = ClipBuffer::default();
    let plain = polygon_polygon_clipped(i.pose(), j.pose(), shift, reference, &mut buf);
    let fast = polygon_polygon(i.pose(), j.pose(), shift, reference, &mut buf);
    close(&fast, &plain, i, j, shift);
    let d = j.c + shift - i.c;
    let back = if d == Vec2::zeros() {
        Vec2::y()
    } else {
        -d.normalize()
    };
    for axis in [Vec2::x(), -Vec2::y(), back, Vec2::new(0.6, 0.8)] {
        let plain = polygon_polygon_clipped(i.pose(), j.pose(), shift, axis, &mut buf);
        let slab = polygon_polygon_slab(i.pose(), j.pose(), shift, axis, &mut buf);
        close(&slab, &plain, i, j, shift);
    }
    let rejected = separated(&i.v, &j.v, i.c, shift, j.c + shift - i.c);
    assert!(
        !rejected || plain.is_none(),
        "rejected an overlapping pair: i {i:?}\nj {j:?}\nshift {shift:?}"
    );
    same_whatever_the_hint(i, j, shift, reference, &fast);
    (rejected, plain)
}

/// The kernel's contact agrees with the plain clip's up to rounding: both or neither touch
/// (unless the overlap is within rounding of the touching threshold), and the area, contact
/// point and normal differ by no more than rounding amplified by the overlap's thinness: a
/// contact point is fixed to about ε L³/A and a normal to about ε L/sqrt(A) for an overlap of
/// area A between grains of size L.
fn close(
    fast: &Option<ContactGeometry>,
    plain: &Option<ContactGeometry>,
    i: &Poly,
    j: &Poly,
    shift: Vec2,
) {
    let here = || format!("fast {fast:?}\nplain {plain:?}\ni {i:?}\nj {j:?}\nshift {shift:?}");
    match (fast, plain) {
        (None, None) => {}
        (Some(f), Some(p)) => {
            let l = reach(i).max(reach(j));
            let eps = 64.0 * Real::EPSILON;
            let a = p.overlap;
            assert!((f.overlap - a).abs() <= eps * l * l, "area: {}", here());
            assert!(
                (f.branch_i - p.branch_i).norm() <= eps * l * (1.0 + l * l / a),
                "contact point: {}",
                here()
            );
            assert!(
                (f.normal - p.normal).norm() <= eps * (1.0 + l / a.sqrt()),
                "normal: {}",
                here()
            );
        }
        (Some(g), None) | (None, Some(g)) => assert!(
            g.overlap < 1e-12 * i.a.min(j.a),
            "one touches, the other not: {}",
            here()
        ),
    }
}

/// The hinted contact is the plain one for every remembered edge, the learnt one (twice, as at
/// two steps), none, and every edge of either polygon, right or stale; and a hint never rejects
/// an overlapping pair. The crossings learnt at one evaluation give the same bits at the next.
fn same_whatever_the_hint(
    i: &Poly,
    j: &Poly,
    shift: Vec2,
    reference: Vec2,
    plain: &Option<ContactGeometry>,
) {
    let mut buf = ClipBuffer::default();
    let d = j.c + shift - i.c;
    let mut learnt = SeparatingEdge::NONE;
    let hints = (0..i.v.len())
        .map(SeparatingEdge::of_i)
        .chain((0..j.v.len()).map(SeparatingEdge::of_j))
        .chain([SeparatingEdge::NONE]);
    let mut hinted = |hint: &mut SeparatingEdge, crossings: &mut Crossings| {
        polygon_polygon_hinted(
            i.pose(),
            j.pose(),
            shift,
            reference,
            hint,
            crossings,
            &mut buf,
        )
    };
    for h in [None, None].into_iter().chain(hints.map(Some)) {
        let mut hint = h.unwrap_or(learnt);
        let mut crossings = Crossings::NONE;
        let g = hinted(&mut hint, &mut crossings);
        assert_eq!(
            bits(&g),
            bits(plain),
            "hint {h:?}: i {i:?}\nj {j:?}\nshift {shift:?}"
        );
        let mut again = crossings;
        let g = hinted(&mut hint, &mut again);
        assert_eq!(
            (bits(&g), again),
            (bits(plain), crossings),
            "crossings {crossings:?} at the next evaluation: i {i:?}\nj {j:?}\nshift {shift:?}"
        );
        let mut hint = h.unwrap_or(learnt);
        let rejected = separated_hinted(&i.v, &j.v, i.c, shift, d, &mut hint);
        assert!(
            !rejected || plain.is_none(),
            "hint {h:?} rejected an overlapping pair: i {i:?}\nj {j:?}\nshift {shift:?}"
        );
        if h.is_none() {
            learnt = hint;
        }
    }
}

fn rotate(p: Vec2, th: Real) -> Vec2 {
    let (s, c) = th.sin_cos();
    Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// n vertices on an ellipse with semi-axes (λ r, r), turned by `psi`, around `centre`.
fn ellipse(n: usize, lambda: Real, r: Real, psi: Real, centre: Vec2) -> Poly {
    poly(
        (0..n)
            .map(|k| {
                let t = 2.0 * PI * k as Real / n as Real + 0.1;
                centre + rotate(Vec2::new(lambda * r * t.cos(), r * t.sin()), psi)
            })
            .collect(),
    )
}

fn rect(x0: Real, y0: Real, x1: Real, y1: Real) -> Poly {
    poly(vec![
        Vec2::new(x0, y0),
        Vec2::new(x1, y0),
        Vec2::new(x1, y1),
        Vec2::new(x0, y1),
    ])
}

/// A random convex polygon of 3–12 vertices, jittered on an ellipse of aspect up to `max_lambda`,
/// like a stretched Voronoi grain.
fn random_polygon(rng: &mut ChaCha8Rng, centre: Vec2, scale: Real, max_lambda: Real) -> Poly {
    loop {
        let n = rng.random_range(3..=12usize);
        let phase = rng.random::<f64>() * 2.0 * PI;
        let psi = rng.random::<f64>() * PI;
        let lambda = 1.0 + (max_lambda - 1.0) * rng.random::<f64>();
        let v: Vec<Vec2> = (0..n)
            .map(|k| {
                let jitter = 0.35 * (2.0 * rng.random::<f64>() - 1.0);
                let t = phase + 2.0 * PI * (k as Real + jitter) / n as Real;
                centre + rotate(Vec2::new(scale * t.cos(), scale * t.sin() / lambda), psi)
            })
            .collect();
        if let Ok((p, c)) = ConvexPolygon::from_world(&v) {
            return Poly { v, c, a: p.area };
        }
    }
}

fn reach(p: &Poly) -> Real {
    p.v.iter().map(|v| (v - p.c).norm()).fold(0.0, Real::max)
}

#[test]
fn hand_built_cases_agree_and_overlaps_are_never_rejected() {
    let square = rect(0.0, 0.0, 1.0, 1.0);
    // Touching by a sliver, and a vertex just clear of an edge.
    for gap in [-1e-6, -1e-9, 0.0, 1e-9, 1e-6, 1e-3] {
        let (_, g) = agree(
            &square,
            &rect(1.0 + gap, 0.2, 2.0, 1.2),
            Vec2::zeros(),
            Vec2::zeros(),
        );
        assert_eq!(g.is_some(), gap < 0.0, "gap {gap}");
        let diamond = poly(vec![
            Vec2::new(1.0 + gap, 0.5),
            Vec2::new(1.5, 0.0),
            Vec2::new(2.0, 0.5),
            Vec2::new(1.5, 1.0),
        ]);
        let (_, g) = agree(&square, &diamond, Vec2::zeros(), Vec2::zeros());
        assert_eq!(g.is_some(), gap < -1e-7, "diamond gap {gap}");
    }
    // Parallel edges at ±1e-12: overlapping by 1e-12 is not rejected, apart by 1e-12 is not
    // proven separated either (below the margin) and goes to the clip.
    for gap in [-1e-12, 0.0, 1e-12] {
        let j = rect(0.3, 1.0 + gap, 1.3, 2.0);
        let (rejected, _) = agree(&square, &j, Vec2::zeros(), Vec2::zeros());
        assert!(!rejected, "gap {gap} rejected");
        let (rejected, _) = agree(&j, &square, Vec2::zeros(), Vec2::zeros());
        assert!(!rejected, "gap {gap} rejected (swapped)");
    }
    // A clear gap is rejected, on either side.
    let (rejected, _) = agree(
        &square,
        &rect(1.1, 0.0, 2.0, 1.0),
        Vec2::zeros(),
        Vec2::zeros(),
    );
    assert!(rejected);
    // Deep and contained.
    let (_, g) = agree(
        &square,
        &rect(0.2, 0.2, 1.5, 0.9),
        Vec2::zeros(),
        Vec2::zeros(),
    );
    assert!(g.is_some());
    let (_, g) = agree(
        &square,
        &rect(0.2, 0.2, 0.8, 0.8),
        Vec2::zeros(),
        Vec2::zeros(),
    );
    assert!(g.is_some());
    let (_, g) = agree(
        &rect(0.2, 0.2, 0.8, 0.8),
        &square,
        Vec2::zeros(),
        Vec2::new(1.0, 0.0),
    );
    assert!(g.is_some());
    // λ = 4 needles crossed at right angles (4 intersection points) and at a shallow angle;
    // a star of two triangles (6).
    let a = ellipse(6, 4.0, 0.25, 0.0, Vec2::zeros());
    let b = ellipse(6, 4.0, 0.25, PI / 2.0, Vec2::new(0.1, 0.05));
    let (_, g) = agree(&a, &b, Vec2::zeros(), Vec2::zeros());
    assert!(g.is_some());
    assert_eq!(points(&a, &b), 4);
    let t1 = ellipse(3, 1.0, 1.0, 0.0, Vec2::zeros());
    let t2 = ellipse(3, 1.0, 1.0, PI / 3.0, Vec2::new(0.01, 0.0));
    assert!(agree(&t1, &t2, Vec2::zeros(), Vec2::zeros()).1.is_some());
    assert_eq!(points(&t1, &t2), 6);
    let n1 = ellipse(6, 4.0, 0.25, 0.0, Vec2::zeros());
    let n2 = ellipse(6, 4.0, 0.25, 0.12, Vec2::new(0.05, 0.32));
    assert!(agree(&n1, &n2, Vec2::zeros(), Vec2::zeros()).1.is_some());
    // Across the periodic seam: j stored one box length away.
    let l = 7.0;
    let j = rect(1.05, 0.0, 2.0, 1.0).moved(Vec2::new(-l, 0.0));
    let (rejected, _) = agree(&square, &j, Vec2::new(l, 0.0), Vec2::zeros());
    assert!(rejected);
    let j = rect(0.95, 0.0, 2.0, 1.0).moved(Vec2::new(0.0, l));
    let (rejected, g) = agree(&square, &j, Vec2::new(0.0, -l), Vec2::zeros());
    assert!(!rejected && g.is_some());
}

fn points(i: &Poly, j: &Poly) -> usize {
    let mut buf = ClipBuffer::default();
    polygon_polygon_clipped(i.pose(), j.pose(), Vec2::zeros(), Vec2::zeros(), &mut buf)
        .expect("overlapping");
    intersection_points(buf.vertices()).len()
}

/// Whether [`clip_chains`] built the overlap of the pair along `axis` itself (a polygon of two
/// intersection points) rather than leaving it to the clip. `polygon_polygon_slab`, which
/// [`agree`] holds to the plain clip, takes the chains' polygon whenever there is one.
fn chains_built(i: &Poly, j: &Poly, shift: Vec2, axis: Vec2) -> bool {
    let mut buf = ClipBuffer::default();
    match clip_chains(&i.v, &j.v, i.c, shift, axis, &mut buf) {
        Some(n) if n >= 3 => {
            assert_eq!(
                intersection_points(buf.vertices()).len(),
                2,
                "chains: i {i:?}\nj {j:?}\nshift {shift:?}\naxis {axis:?}"
            );
            true
        }
        _ => false,
    }
}

/// Many seeded random pairs, centres within reach of each other (so both near misses and
/// overlaps are common), round and λ = 4 grains, in the plane and across a seam: the reject
/// never drops an overlap and the contacts are bitwise equal. The loop must exercise rejects,
/// overlaps with 2, 4 and 6 intersection points, and near-touching pairs.
#[test]
fn random_pairs_agree() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eb_a2a7e);
    let (mut rejected, mut clipped_empty, mut overlapping) = (0, 0, 0);
    let mut by_points = [0usize; 8];
    let mut by_chains = [0usize; 8];
    for case in 0..200_000 {
        let max_lambda = if case % 2 == 0 { 1.5 } else { 4.0 };
        let ci = Vec2::new(rng.random::<f64>() * 4.0, rng.random::<f64>() * 4.0);
        let si = 0.5 + rng.random::<f64>();
        let i = random_polygon(&mut rng, ci, si, max_lambda);
        let sj = 0.5 + rng.random::<f64>();
        let t = rng.random::<f64>() * 2.0 * PI;
        let d = rng.random::<f64>().sqrt() * (reach(&i) + sj);
        let mut j = random_polygon(
            &mut rng,
            ci + Vec2::new(d * t.cos(), d * t.sin()),
            sj,
            max_lambda,
        );
        // Every eighth pair: pushed to a contact just touching along the centre line.
        if case % 8 == 1 {
            j = nudge_to_touch(&i, &j, &mut rng);
        }
        let shift = match case % 3 {
            0 => Vec2::zeros(),
            1 => Vec2::new(13.0, 0.0),
            _ => Vec2::new(-13.0, 13.0),
        };
        let j = j.moved(-shift);
        let reference = if case % 5 == 0 {
            Vec2::new(t.cos(), t.sin())
        } else {
            Vec2::zeros()
        };
        let (r, g) = agree(&i, &j, shift, reference);
        if r {
            rejected += 1;
        } else if g.is_none() {
            clipped_empty += 1;
        } else {
            overlapping += 1;
            let axis = if reference == Vec2::zeros() {
                (j.c + shift - i.c).normalize()
            } else {
                reference
            };
            let built = chains_built(&i, &j, shift, axis);
            if shift == Vec2::zeros() {
                let k = points(&i, &j).min(7);
                by_points[k] += 1;
                by_chains[k] += built as usize;
            }
        }
    }
    assert!(rejected > 20_000, "{rejected} rejected");
    assert!(overlapping > 20_000, "{overlapping} overlapping");
    assert!(clipped_empty > 0, "no near miss left to the clip");
    assert!(
        by_points[2] > 1000 && by_points[4] > 10 && by_points[6] > 0,
        "{by_points:?}"
    );
    // The chains build most two-point overlaps, and never one of four or six points.
    assert!(
        by_chains[2] * 2 > by_points[2] && by_chains[4] + by_chains[6] == 0,
        "chains built {by_chains:?} of {by_points:?}"
    );
}

/// Every form of [`Crossings`] tried on a pair: the overlap of each form that holds has the
/// plain clip's area and centroid up to rounding, and the number of forms that hold.
fn forms_that_hold(i: &Poly, j: &Poly, shift: Vec2) -> usize {
    let mut buf = ClipBuffer::default();
    let plain = polygon_polygon_clipped(i.pose(), j.pose(), shift, Vec2::zeros(), &mut buf);
    let (ni, nj) = (i.v.len(), j.v.len());
    let l = reach(i).max(reach(j));
    let eps = 64.0 * Real::EPSILON;
    let mut held = 0;
    for form in 0..ni * nj * ni * nj {
        let (ia, ja) = (form % ni, form / ni % nj);
        let (ib, jb) = (form / (ni * nj) % ni, form / (ni * nj * ni));
        let known = Crossings::new(ia, ja, ib, jb);
        if clip_crossings(&i.v, &j.v, i.c, shift, known, &mut buf) == 0 {
            continue;
        }
        held += 1;
        let (area, centroid, _) = area_centroid_line(buf.vertices());
        let here = || format!("form {known:?}, plain {plain:?}\ni {i:?}\nj {j:?}\nshift {shift:?}");
        let p = plain.unwrap_or_else(|| panic!("a form holds for a pair apart: {}", here()));
        assert!((area - p.overlap).abs() <= eps * l * l, "area: {}", here());
        assert!(
            (centroid - p.branch_i).norm() <= eps * l * (1.0 + l * l / p.overlap),
            "centroid: {}",
            here()
        );
    }
    held
}

/// The check of remembered crossings, against every form a pair's crossings could take, right
/// or stale, on seeded random pairs of 3–8 vertices (round and λ = 4, in the plane and across
/// a seam) and on the hand-built hard cases: a form holds only for the true overlap, exactly
/// one form holds for an overlap with two intersection points (the one the chains learn, where
/// they build it), and none for four or six points, containment or a pair apart.
#[test]
fn every_form_of_remembered_crossings_is_checked() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xc2_0551);
    let mut by_points = [0usize; 8];
    for case in 0..3000 {
        let max_lambda = if case % 2 == 0 { 1.5 } else { 4.0 };
        let ci = Vec2::new(rng.random::<f64>() * 4.0, rng.random::<f64>() * 4.0);
        let (i, j) = loop {
            let si = 0.5 + rng.random::<f64>();
            let i = random_polygon(&mut rng, ci, si, max_lambda);
            let sj = 0.5 + rng.random::<f64>();
            let t = rng.random::<f64>() * 2.0 * PI;
            let d = rng.random::<f64>() * (reach(&i) + sj);
            let j = random_polygon(
                &mut rng,
                ci + Vec2::new(d * t.cos(), d * t.sin()),
                sj,
                max_lambda,
            );
            if i.v.len() <= 8 && j.v.len() <= 8 {
                break (i, j);
            }
        };
        let shift = if case % 3 == 0 {
            Vec2::new(-13.0, 13.0)
        } else {
            Vec2::zeros()
        };
        let j = j.moved(-shift);
        let held = forms_that_hold(&i, &j, shift);
        let mut buf = ClipBuffer::default();
        let (mut hint, mut learnt) = (SeparatingEdge::NONE, Crossings::NONE);
        let touching = polygon_polygon_hinted(
            i.pose(),
            j.pose(),
            shift,
            Vec2::zeros(),
            &mut hint,
            &mut learnt,
            &mut buf,
        )
        .is_some();
        let k = if touching {
            intersection_points(buf.vertices()).len().min(7)
        } else {
            0
        };
        by_points[k] += 1;
        let here = format!("i {i:?}\nj {j:?}\nshift {shift:?}");
        assert_eq!(held, (k == 2) as usize, "{k} points: {here}");
        if learnt != Crossings::NONE {
            assert!(
                clip_crossings(&i.v, &j.v, i.c, shift, learnt, &mut buf) > 0,
                "the learnt form does not hold: {here}"
            );
        }
    }
    assert!(
        by_points[0] > 300 && by_points[2] > 1000 && by_points[4] > 10,
        "{by_points:?}"
    );
    // Hand-built: a vertex into an edge, a sliver and a pair across a seam (one form each);
    // containment, needles crossed at right angles (four points) and two triangles (six): none.
    let square = rect(0.0, 0.0, 1.0, 1.0);
    let diamond = poly(vec![
        Vec2::new(0.9, 0.5),
        Vec2::new(1.5, 0.0),
        Vec2::new(2.0, 0.5),
        Vec2::new(1.5, 1.0),
    ]);
    assert_eq!(forms_that_hold(&square, &diamond, Vec2::zeros()), 1);
    let sliver = rect(1.0 - 1e-9, 0.2, 2.0, 1.2);
    assert_eq!(forms_that_hold(&square, &sliver, Vec2::zeros()), 1);
    let inner = rect(0.2, 0.2, 0.8, 0.8);
    assert_eq!(forms_that_hold(&square, &inner, Vec2::zeros()), 0);
    assert_eq!(forms_that_hold(&inner, &square, Vec2::zeros()), 0);
    let a = ellipse(6, 4.0, 0.25, 0.0, Vec2::zeros());
    let b = ellipse(6, 4.0, 0.25, PI / 2.0, Vec2::new(0.1, 0.05));
    assert_eq!(forms_that_hold(&a, &b, Vec2::zeros()), 0);
    let t1 = ellipse(3, 1.0, 1.0, 0.0, Vec2::zeros());
    let t2 = ellipse(3, 1.0, 1.0, PI / 3.0, Vec2::new(0.01, 0.0));
    assert_eq!(forms_that_hold(&t1, &t2, Vec2::zeros()), 0);
    // Collinear edges (every crossing at a corner): whatever form holds gives the overlap.
    forms_that_hold(&square, &rect(0.95, 0.0, 2.0, 1.0), Vec2::zeros());
    let l = 7.0;
    let j = rect(0.95, 0.1, 2.0, 1.1).moved(Vec2::new(0.0, l));
    assert_eq!(forms_that_hold(&square, &j, Vec2::new(0.0, -l)), 1);
    let j = diamond.moved(Vec2::new(l, 0.0));
    assert_eq!(forms_that_hold(&square, &j, Vec2::new(-l, 0.0)), 1);
}

/// j moved along the centre line until its gap to i is within ~1e-10 of zero (either sign).
fn nudge_to_touch(i: &Poly, j: &Poly, rng: &mut ChaCha8Rng) -> Poly {
    let u = (j.c - i.c).normalize();
    let (mut lo, mut hi) = (-(reach(i) + reach(j)), reach(i) + reach(j));
    let mut buf = ClipBuffer::default();
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let jm = j.moved(u * mid);
        let hit =
            polygon_polygon_clipped(i.pose(), jm.pose(), Vec2::zeros(), Vec2::zeros(), &mut buf)
                .is_some();
        if hit {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let s = if rng.random::<bool>() { lo } else { hi };
    j.moved(u * (s + (rng.random::<f64>() - 0.5) * 1e-10))
}

/// Every listed pair of the dense benchmark packing in motion, across its periodic seams: with
/// and without the reject, bitwise equal, and a good share of the near misses rejected.
#[test]
fn dense_packing_pairs_agree_while_it_moves() {
    let mut w =
        dense_polygon_packing(16, 0.9995, 0.02, 0.01, TangentialModel::Cundall, 3).expect("scene");
    let (mut rejected, mut misses, mut touching, mut built, mut kept) = (0, 0, 0, 0, 0);
    for step in 0..400 {
        w.step();
        if step % 20 != 0 {
            continue;
        }
        let b = w.bodies();
        let verts: Vec<Vec<Vec2>> = (0..b.len()).map(|k| w.world_vertices(k)).collect();
        let pose = |k: usize| Poly {
            v: verts[k].clone(),
            c: b.position(k),
            a: b.area(k),
        };
        for p in &w.neighbors().pairs {
            let (i, j) = (pose(p.i as usize), pose(p.j as usize));
            let (r, g) = agree(&i, &j, p.shift(w.periodic()), p.hist.normal);
            misses += g.is_none() as usize;
            rejected += r as usize;
            if p.hist.touching && g.is_some() {
                touching += 1;
                built += chains_built(&i, &j, p.shift(w.periodic()), p.hist.normal) as usize;
                let mut buf = ClipBuffer::default();
                kept += (clip_crossings(
                    &i.v,
                    &j.v,
                    i.c,
                    p.shift(w.periodic()),
                    p.hist.crossings,
                    &mut buf,
                ) > 0) as usize;
            }
        }
    }
    assert!(rejected > 0 && rejected <= misses, "{rejected} of {misses}");
    // Grains touching at a vertex or across an edge: the chains build nearly every contact.
    assert!(
        touching > 1000 && built * 100 >= touching * 99,
        "chains built {built} of {touching} contacts"
    );
    // Most contacts keep the form of their overlap from one step to the next.
    assert!(
        kept * 100 >= touching * 99,
        "{kept} of {touching} contacts kept their crossings"
    );
}

/// Where the contact stage's time goes on the dense benchmark packing (64×64 grains): per
/// particle and step, the halo test, the clip of the pairs it passes split into contacts and
/// near misses, the separating-axis test alone, and the whole step. Timing only, run by hand:
/// `cargo test --release -p polydem-engine --test fast_paths -- --ignored --nocapture`.
#[test]
#[ignore]
fn profile_the_contact_stage() {
    use std::hint::black_box;
    use std::time::Instant;
    let mut w =
        dense_polygon_packing(64, 0.9995, 0.02, 0.01, TangentialModel::Cundall, 7).expect("scene");
    for _ in 0..20 {
        w.step();
    }
    let n = w.bodies().len() as f64;
    let reps = 20;
    let t = Instant::now();
    for _ in 0..reps {
        w.step();
    }
    let step = t.elapsed().as_secs_f64() / reps as f64 / n * 1e9;
    let b = w.bodies();
    let t = Instant::now();
    let mut verts: Vec<Vec<Vec2>> = Vec::new();
    for _ in 0..reps {
        verts = (0..b.len()).map(|k| w.world_vertices(k)).collect();
        black_box(&verts);
    }
    let transform = t.elapsed().as_secs_f64() / reps as f64 / n * 1e9;
    let pose = |k: usize| PolygonPose {
        vertices: &verts[k],
        centroid: b.position(k),
        area: b.area(k),
    };
    let pairs = &w.neighbors().pairs;
    let mut buf = ClipBuffer::default();
    let halo: Vec<&Pair> = pairs
        .iter()
        .filter(|p| {
            let (i, j) = (p.i as usize, p.j as usize);
            let r = b.radius(i) + b.radius(j);
            (b.position(j) + p.shift(w.periodic()) - b.position(i)).norm_squared() < r * r
        })
        .collect();
    let (touch, miss): (Vec<&Pair>, Vec<&Pair>) = halo.iter().copied().partition(|p| {
        polygon_polygon_clipped(
            pose(p.i as usize),
            pose(p.j as usize),
            p.shift(w.periodic()),
            Vec2::zeros(),
            &mut buf,
        )
        .is_some()
    });
    let sat_rejects = miss
        .iter()
        .filter(|p| {
            let (i, j) = (p.i as usize, p.j as usize);
            separated(
                &verts[i],
                &verts[j],
                b.position(i),
                p.shift(w.periodic()),
                b.position(j) + p.shift(w.periodic()) - b.position(i),
            )
        })
        .count();
    let mut time = |set: &[&Pair], which: u8| {
        let t = Instant::now();
        for _ in 0..reps {
            for p in set {
                let (i, j) = (p.i as usize, p.j as usize);
                let shift = p.shift(w.periodic());
                let reference = if p.hist.touching {
                    p.hist.normal
                } else {
                    Vec2::zeros()
                };
                let r = match which {
                    0 => polygon_polygon_clipped(pose(i), pose(j), shift, Vec2::zeros(), &mut buf)
                        .is_some(),
                    1 => polygon_polygon(pose(i), pose(j), shift, reference, &mut buf).is_some(),
                    3 => {
                        polygon_polygon_slab(pose(i), pose(j), shift, reference, &mut buf).is_some()
                    }
                    _ => separated(
                        &verts[i],
                        &verts[j],
                        b.position(i),
                        shift,
                        b.position(j) + shift - b.position(i),
                    ),
                };
                black_box(r);
            }
        }
        t.elapsed().as_secs_f64() / reps as f64 / n * 1e9
    };
    println!(
        "per particle: {:.2} listed, {:.2} pass the halo, {:.2} touch, {:.2} near misses of which {:.2} SAT-rejected",
        pairs.len() as f64 / n,
        halo.len() as f64 / n,
        touch.len() as f64 / n,
        miss.len() as f64 / n,
        sat_rejects as f64 / n
    );
    println!(
        "ns per particle-step: whole step {step:.0}, world vertices (allocating) {transform:.0}"
    );
    println!(
        "  clip only: contacts {:.0}, near misses {:.0}",
        time(&touch, 0),
        time(&miss, 0)
    );
    println!(
        "  reject (pairs not touching before) + clip: contacts {:.0}, near misses {:.0}",
        time(&touch, 1),
        time(&miss, 1)
    );
    println!(
        "  reject test alone: contacts {:.0}, near misses {:.0}",
        time(&touch, 2),
        time(&miss, 2)
    );
    for _ in 0..3 {
        let c = time(&touch, 0);
        let s = time(&touch, 3);
        println!("  contacts: plain clip {c:.0}, slab clip {s:.0}");
    }
    // The overlap construction alone, per touching pair along its previous normal.
    let touching: Vec<&Pair> = pairs.iter().filter(|p| p.hist.touching).collect();
    let mut overlap = |how: u8| {
        let t = Instant::now();
        for _ in 0..reps {
            for p in &touching {
                let (i, j) = (p.i as usize, p.j as usize);
                let (pi, pj, o) = (&verts[i][..], &verts[j][..], b.position(i));
                let n = match how {
                    0 => clip_slab(pi, pj, o, p.shift(w.periodic()), p.hist.normal, &mut buf),
                    1 => clip_chains(pi, pj, o, p.shift(w.periodic()), p.hist.normal, &mut buf)
                        .unwrap_or(0),
                    _ => {
                        let mut crossings = p.hist.crossings;
                        clip_in_slab(
                            pi,
                            pj,
                            o,
                            p.shift(w.periodic()),
                            p.hist.normal,
                            &mut crossings,
                            &mut buf,
                        )
                    }
                };
                black_box(n);
            }
        }
        t.elapsed().as_secs_f64() / reps as f64 / touching.len() as f64 * 1e9
    };
    for _ in 0..3 {
        let (s, c, k) = (overlap(0), overlap(1), overlap(2));
        println!(
            "  overlap per touching pair: slab clip {s:.1}, chains {c:.1}, kept crossings {k:.1} ns"
        );
    }
}
