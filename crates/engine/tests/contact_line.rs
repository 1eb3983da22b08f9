//! Energy conservation of elastic two-polygon collisions over impact parameters and
//! orientations: the worst error measures how far the overlap-area force is from a
//! conservative one, including the jumps of the contact normal.

mod common;

use common::*;
use polydem_engine::contact::NormalModel;
use polydem_engine::math::{Real, Vec2};
use polydem_engine::world::Vec3;
use polydem_engine::World;

/// Rotate `v` by `a` about the origin, then move by `c`.
fn placed(v: &[Vec2], a: Real, c: Vec2) -> Vec<Vec2> {
    let (s, co) = a.sin_cos();
    v.iter()
        .map(|p| Vec2::new(co * p.x - s * p.y, s * p.x + co * p.y) + c)
        .collect()
}

/// The relative change of kinetic energy over one elastic collision (ε_n = 1, μ = 0) of shape
/// `sj` turned by `aj`, fired along +x at impact parameter `b` at the resting `si` turned by
/// `ai`, at Δt = `f` t_c; `None` when they never touch.
fn collision(
    si: &[Vec2],
    sj: &[Vec2],
    (ai, aj, b): (Real, Real, Real),
    f: Real,
    model: NormalModel,
) -> Option<Real> {
    let kn = 1.0e5;
    let reach = |s: &[Vec2]| s.iter().map(|p| p.norm()).fold(0.0, Real::max);
    let d = reach(si) + reach(sj);
    let mut probe = builder(material(kn, 0.0, no_damping()), 1.0);
    probe
        .particles
        .push(polygon(&placed(si, ai, Vec2::zeros()), Vec3::zeros()));
    let tc = polydem_engine::scene::timestep_info(&probe.build().expect("probe")).contact_time;
    let v = 0.02 * 0.01 / tc;
    let mut sb = builder(material(kn, 0.0, no_damping()), f * tc);
    sb.particles
        .push(polygon(&placed(si, ai, Vec2::zeros()), Vec3::zeros()));
    sb.particles.push(polygon(
        &placed(sj, aj, Vec2::new(-1.01 * d, b)),
        Vec3::new(v, 0.0, 0.0),
    ));
    let mut w: World = sb.build().expect("scene");
    w.set_normal_model(model);
    let e0 = kinetic(&w);
    let (mut touched, mut steps) = (false, 0u64);
    let limit = (4.0 * d / v / (f * tc)) as u64 + 10_000;
    while steps < limit {
        w.step();
        steps += 1;
        let touching = !polydem_engine::measure::contact_points(&w).is_empty();
        if touching {
            touched = true;
        } else if touched {
            // Let the integrator's higher derivatives settle one step past separation.
            w.step();
            return Some((kinetic(&w) - e0) / e0);
        }
    }
    touched.then(|| (kinetic(&w) - e0) / e0)
}

/// The largest |ΔE/E| over the sweep of one pair of shapes, and where.
fn sweep(
    si: &[Vec2],
    sj: &[Vec2],
    f: Real,
    model: NormalModel,
) -> (Real, (Real, Real, Real), usize) {
    let mut worst = (0.0, (0.0, 0.0, 0.0), 0);
    let reach = si.iter().map(|p| p.norm()).fold(0.0, Real::max);
    for ai in 0..4 {
        for aj in 0..10 {
            for k in 0..9 {
                let case = (
                    ai as Real * 0.4,
                    aj as Real * std::f64::consts::FRAC_PI_2 / 10.0,
                    (k as Real / 4.0 - 1.0) * 0.9 * reach,
                );
                if let Some(e) = collision(si, sj, case, f, model) {
                    worst.2 += 1;
                    if e.abs() > worst.0 {
                        worst = (e.abs(), case, worst.2);
                    }
                }
            }
        }
    }
    worst
}

/// Elastic (ε_n = 1, μ = 0) collisions of squares, 3:1 bars and hexagons, 360 per shape (4
/// orientations of the target × 10 of the projectile × 9 impact parameters, rotation free).
/// Under the thesis's law (Eq. 2.3) the worst collision gains or loses 7–14 % of its energy,
/// the same at Δt = 0.01 and 0.002 t_c: the force is not the gradient of an energy, and no
/// step size removes that. Under the area potential the worst error is that of the
/// integrator: below 10⁻⁴ at 0.01 t_c and falling with Δt.
#[test]
fn elastic_collisions_conserve_energy_under_the_area_potential() {
    let square = rect(Vec2::zeros(), 0.01, 0.01);
    let bar = rect(Vec2::zeros(), 0.0173, 0.00577);
    let hexagon = regular(6, 0.0062, Vec2::zeros(), 0.0);
    for (name, s) in [
        ("squares", &square),
        ("3:1 bars", &bar),
        ("hexagons", &hexagon),
    ] {
        let mut worst = Vec::new();
        for model in [NormalModel::Thesis, NormalModel::Potential] {
            for f in [0.01, 0.002] {
                let (e, case, n) = sweep(s, s, f, model);
                eprintln!(
                    "{name}, {model:?}, Δt = {f} t_c: {n} collisions, worst |ΔE/E| = {e:.3e} at (θ_i, θ_j, b) = {case:?}"
                );
                assert!(n > 300, "{name}: only {n} collisions touched");
                worst.push(e);
            }
        }
        let [thesis_coarse, thesis_fine, potential_coarse, potential_fine] = worst[..] else {
            unreachable!()
        };
        // The regularised line keeps the thesis's force: continuous, not conservative.
        let (regularised, case, _) = sweep(s, s, 0.01, NormalModel::Regularised);
        eprintln!(
            "{name}, Regularised, Δt = 0.01 t_c: worst |ΔE/E| = {regularised:.3e} at {case:?}"
        );
        assert!(
            (regularised - thesis_coarse).abs() < 0.5 * thesis_coarse,
            "{name}: regularised {regularised:.3e} against the thesis's {thesis_coarse:.3e}"
        );
        assert!(
            thesis_coarse > 0.05 && (thesis_fine - thesis_coarse).abs() < 0.1 * thesis_coarse,
            "{name}: the thesis's law's error {thesis_coarse:.3e} / {thesis_fine:.3e} is no longer a property of the law: tighten this test"
        );
        assert!(
            potential_coarse < 1e-4 && potential_fine < 0.3 * potential_coarse,
            "{name}: area potential {potential_coarse:.3e} at 0.01 t_c, {potential_fine:.3e} at 0.002 t_c"
        );
    }
}

/// The derivatives the area potential takes its force and torque from, against finite
/// differences of the overlap area: ∂A/∂r_j = (S_y, −S_x) and ∂A/∂θ_j = M − (r_j − r_i) ×
/// ∂A/∂r_j, for random pairs of random convex polygons overlapping in every way (vertex in
/// face, face on face, crossing needles with four intersection points).
#[test]
fn the_area_derivatives_match_finite_differences() {
    use polydem_engine::geometry::clip::chain_line_and_moment;
    use polydem_engine::geometry::clip::ClipBuffer;
    use polydem_engine::geometry::contact_polygon_polygon::{polygon_polygon_clipped, PolygonPose};
    let shapes = [
        rect(Vec2::zeros(), 0.01, 0.01),
        rect(Vec2::zeros(), 0.02, 0.004),
        regular(6, 0.006, Vec2::zeros(), 0.1),
        regular(3, 0.007, Vec2::zeros(), 0.0),
        regular(5, 0.006, Vec2::zeros(), 0.3),
    ];
    let area = |vi: &[Vec2], pi: &Poly, vj: &[Vec2], pj: &Poly| -> Option<(Real, Vec2, Real)> {
        let mut buf = ClipBuffer::default();
        let g = polygon_polygon_clipped(
            PolygonPose {
                vertices: vi,
                centroid: pi.c,
                area: pi.a,
            },
            PolygonPose {
                vertices: vj,
                centroid: pj.c,
                area: pj.a,
            },
            Vec2::zeros(),
            Vec2::zeros(),
            &mut buf,
        )?;
        let (s, m) = chain_line_and_moment(buf.vertices());
        let grad = Vec2::new(s.y, -s.x);
        Some((
            g.overlap,
            grad,
            m - polydem_engine::math::cross(pj.c - pi.c, grad),
        ))
    };
    let mut checked = 0;
    let mut state: u64 = 12345;
    let mut rand = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as Real / (1u64 << 53) as Real
    };
    for si in &shapes {
        for sj in &shapes {
            for _ in 0..20 {
                let vi = placed(si, 6.3 * rand(), Vec2::zeros());
                let (aj, d) = (6.3 * rand(), Vec2::new(rand() - 0.5, rand() - 0.5) * 0.012);
                let vj = placed(sj, aj, d);
                let (pi, pj) = (poly(vi.clone()), poly(vj.clone()));
                let Some((a, grad, torque)) = area(&vi, &pi, &vj, &pj) else {
                    continue;
                };
                if a < 1e-3 * pi.a.min(pj.a) {
                    continue;
                }
                let h = 1e-7;
                let at = |dr: Vec2, dth: Real| {
                    let v: Vec<Vec2> = vj
                        .iter()
                        .map(|p| {
                            let q = p - pj.c;
                            let (s, c) = dth.sin_cos();
                            pj.c + dr + Vec2::new(c * q.x - s * q.y, s * q.x + c * q.y)
                        })
                        .collect();
                    let pv = poly(v.clone());
                    area(&vi, &pi, &v, &pv).map_or(0.0, |x| x.0)
                };
                let fd = Vec2::new(
                    (at(Vec2::new(h, 0.0), 0.0) - at(Vec2::new(-h, 0.0), 0.0)) / (2.0 * h),
                    (at(Vec2::new(0.0, h), 0.0) - at(Vec2::new(0.0, -h), 0.0)) / (2.0 * h),
                );
                let fd_theta = (at(Vec2::zeros(), h) - at(Vec2::zeros(), -h)) / (2.0 * h);
                let scale = grad.norm().max(1e-3 * a.sqrt());
                assert!(
                    (fd - grad).norm() < 1e-5 * scale,
                    "∂A/∂r_j {grad:?} against finite differences {fd:?}"
                );
                assert!(
                    (fd_theta - torque).abs() < 1e-5 * scale * 0.01,
                    "∂A/∂θ_j {torque:e} against finite differences {fd_theta:e}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 150, "only {checked} overlapping pairs");
}

/// The thesis's contact and the regularised one of polygons `vi`, `vj` (world frame).
fn both_contacts(
    vi: &[Vec2],
    vj: &[Vec2],
    reference: Vec2,
) -> Option<(
    polydem_engine::geometry::ContactGeometry,
    polydem_engine::geometry::ContactGeometry,
)> {
    use polydem_engine::geometry::clip::ClipBuffer;
    use polydem_engine::geometry::contact_polygon_polygon::{polygon_polygon, regularised_contact};
    let (pi, pj) = (poly(vi.to_vec()), poly(vj.to_vec()));
    let lc = (pi.a / std::f64::consts::PI).sqrt() + (pj.a / std::f64::consts::PI).sqrt();
    let g = polygon_polygon(
        pi.pose(),
        pj.pose(),
        Vec2::zeros(),
        reference,
        &mut ClipBuffer::default(),
    )?;
    let r = regularised_contact(pi.pose(), pj.pose(), Vec2::zeros(), reference, lc, g);
    Some((g, r))
}

/// A one-parameter family of polygon pairs (world frame).
type Family<'a> = &'a dyn Fn(Real) -> (Vec<Vec2>, Vec<Vec2>);

/// The largest change of t̂ (thesis's, regularised) over [a, b] in `m` steps of a family.
fn tangent_jumps(m: usize, a: Real, b: Real, f: Family) -> (Real, Real) {
    let (mut prev, mut worst): (Option<(Vec2, Vec2)>, (Real, Real)) = (None, (0.0, 0.0));
    for k in 0..=m {
        let (vi, vj) = f(a + (b - a) * k as Real / m as Real);
        let reference = prev.map_or(Vec2::zeros(), |(_, t)| Vec2::new(-t.y, t.x));
        let (g, r) = both_contacts(&vi, &vj, reference).expect("touching");
        if let Some((pt, pr)) = prev {
            worst = (
                worst.0.max((g.tangent - pt).norm()),
                worst.1.max((r.tangent - pr).norm()),
            );
        }
        prev = Some((g.tangent, r.tangent));
    }
    worst
}

/// Where a side of one polygon comes to lie along a side of the other, the thesis's contact line
/// jumps by the shared segment (t̂ turns by 0.05–0.4 in an interval of 10⁻⁸ of the size); the
/// regularised line turns by an amount that shrinks with the interval: it is continuous. Away
/// from such configurations (a vertex in a face, crossing needles) it is the thesis's line.
#[test]
fn the_regularised_contact_line_is_continuous_through_parallel_sides() {
    let s = 0.01;
    let box_at = |x0: Real, y0: Real, x1: Real, y1: Real| {
        vec![
            Vec2::new(x0, y0),
            Vec2::new(x1, y0),
            Vec2::new(x1, y1),
            Vec2::new(x0, y1),
        ]
    };
    let sliver = |eta: Real| {
        (
            box_at(0.0, 0.0, s, s),
            box_at(0.95 * s, eta, 1.95 * s, s + eta),
        )
    };
    let shared = |eta: Real| {
        (
            box_at(0.0, 0.0, s, s),
            box_at(0.2 * s, eta, 0.5 * s, 0.3 * s + eta),
        )
    };
    let bar_end = |x: Real| {
        (
            box_at(0.0, 0.0, s, s),
            box_at(x - 3.0 * s, 0.05 * s, x, 0.35 * s),
        )
    };
    let families: [(&str, Family, Real); 3] = [
        ("sliver", &sliver, 0.0),
        ("shared edge", &shared, 0.0),
        ("bar end", &bar_end, s),
    ];
    for (name, f, at) in families {
        let (thesis_coarse, reg_coarse) = tangent_jumps(2, at - 1e-4 * s, at + 1e-4 * s, f);
        let (thesis_fine, reg_fine) = tangent_jumps(2, at - 1e-8 * s, at + 1e-8 * s, f);
        eprintln!(
            "{name}: thesis |Δt̂| {thesis_coarse:.3e} over ±1e-4, {thesis_fine:.3e} over ±1e-8; regularised {reg_coarse:.3e}, {reg_fine:.3e}"
        );
        assert!(
            thesis_fine > 0.01,
            "{name}: the thesis's line no longer jumps ({thesis_fine:e})"
        );
        assert!(
            reg_fine < 1e-5 && reg_fine < 1e-2 * reg_coarse.max(1e-9),
            "{name}: the regularised line jumps by {reg_fine:e} (by {reg_coarse:e} over 1e-4)"
        );
    }
    // A turned square's vertex in a face, and needles crossing (four intersection points).
    let turned: Vec<Vec2> = regular(4, 0.7 * s, Vec2::new(0.0, 1.15 * s), 0.3);
    let needle = |a: Real| placed(&rect(Vec2::zeros(), 3.0 * s, 0.2 * s), a, Vec2::zeros());
    for (name, vi, vj) in [
        (
            "vertex in face",
            rect(Vec2::zeros(), 2.0 * s, 2.0 * s),
            turned,
        ),
        ("crossing needles", needle(0.0), needle(1.2)),
    ] {
        let (g, r) = both_contacts(&vi, &vj, Vec2::zeros()).expect("touching");
        assert!(
            (g.normal - r.normal).norm() < 1e-12,
            "{name}: {:?} against {:?}",
            g.normal,
            r.normal
        );
    }
}
