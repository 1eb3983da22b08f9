//! Two-body collisions against analytic results: restitution and contact time of the linear
//! spring-dashpot, energy conservation without damping, momentum conservation always.

mod common;
use common::*;
use polydem_engine::contact::material::{contact_time, viscosity_from_restitution};
use polydem_engine::contact::DampingSpec;
use polydem_engine::integrate::Integrator;
use polydem_engine::math::{Real, Vec2};
use polydem_engine::world::Vec3;

/// Head-on collision of two equal discs: returns (ε measured, t_c measured, t_c predicted).
fn head_on(eps: Real, integrator: Integrator) -> (Real, Real, Real) {
    let (r, kn, v0) = (0.005, 1.0e5, 0.1);
    let mut sb = builder(
        material(
            kn,
            0.0,
            DampingSpec::Restitution {
                eps_n: eps,
                eps_t: eps,
            },
        ),
        1.0,
    );
    sb.particles
        .push(disc(r, Vec2::new(0.0, 0.0), Vec3::new(v0, 0.0, 0.0)));
    sb.particles.push(disc(
        r,
        Vec2::new(2.0 * r + 1e-4, 0.0),
        Vec3::new(-v0, 0.0, 0.0),
    ));
    sb.integrator = integrator;
    let mut w = sb.clone().build().unwrap();
    let m = w.bodies().mass(0);
    let nu = viscosity_from_restitution(eps, kn, m / 2.0);
    let tc = contact_time(kn, m / 2.0, nu);
    w.set_dt(tc / 2000.0);
    let p0 = momentum(&w);
    let mut t_in = None;
    let mut t_out = None;
    for _ in 0..200_000 {
        w.step();
        let pm = momentum(&w);
        assert!(
            (pm - p0).norm() <= 1e-15 * m * v0,
            "momentum drift {:?}",
            pm - p0
        );
        let touching = w.neighbors().pairs.iter().any(|p| p.hist.touching);
        if touching && t_in.is_none() {
            t_in = Some(w.time());
        }
        if !touching && t_in.is_some() {
            t_out = Some(w.time());
            break;
        }
    }
    let dur = t_out.unwrap() - t_in.unwrap();
    let vrel = w.bodies().velocity(1).x - w.bodies().velocity(0).x;
    (vrel / (2.0 * v0), dur, tc)
}

#[test]
fn head_on_disc_collision_reproduces_restitution_and_contact_time() {
    for integrator in [Integrator::Gear5, Integrator::VelocityVerlet] {
        for eps in [0.9875, 0.8, 0.5] {
            let (e, dur, tc) = head_on(eps, integrator);
            assert!(
                (e - eps).abs() < 0.01 * eps,
                "{integrator:?} ε={eps}: measured {e}"
            );
            assert!(
                (dur - tc).abs() < 0.01 * tc,
                "{integrator:?} ε={eps}: t_c {dur} vs {tc}"
            );
        }
    }
}

/// The overlap-area law is not the gradient of a potential (∇A is |S| n̂, not A n̂), so energy is
/// conserved only along paths with one degree of freedom: a symmetric head-on collision, vertex
/// of a pentagon into the flat side of a hexagon, with rotation allowed but not excited.
#[test]
fn frictionless_undamped_polygon_collision_conserves_energy() {
    for integrator in [Integrator::Gear5, Integrator::VelocityVerlet] {
        let mut sb = builder(material(1.0e5, 0.0, no_damping()), 2.0e-7);
        sb.integrator = integrator;
        let pi6 = std::f64::consts::PI / 6.0;
        sb.particles.push(polygon(
            &regular(5, 0.006, Vec2::new(0.0, 0.0), 0.0),
            Vec3::new(0.2, 0.0, 0.0),
        ));
        sb.particles.push(polygon(
            &regular(6, 0.005, Vec2::new(0.0115, 0.0), pi6),
            Vec3::new(-0.1, 0.0, 0.0),
        ));
        let mut w = sb.build().unwrap();
        let e0 = kinetic(&w);
        let mut touched = false;
        for _ in 0..40_000 {
            w.step();
            touched |= w.neighbors().pairs.iter().any(|p| p.hist.touching);
        }
        assert!(touched, "the polygons never collided");
        assert!(
            !w.neighbors().pairs.iter().any(|p| p.hist.touching),
            "still in contact"
        );
        let e1 = kinetic(&w);
        assert!(
            ((e1 - e0) / e0).abs() < 1e-6,
            "{integrator:?}: energy {e0} -> {e1}"
        );
    }
}

/// An oblique, spinning, damped, frictional collision: whatever the energy does, linear momentum
/// is conserved to rounding because every contact force acts with its opposite at the same point.
/// Angular momentum is conserved by the forces too, but the discrete integrator moves r during
/// the step, so it drifts at the (small) truncation-error level, not at rounding.
#[test]
fn oblique_polygon_collision_conserves_momentum() {
    let damping = DampingSpec::Restitution {
        eps_n: 0.7,
        eps_t: 0.7,
    };
    let mut sb = builder(material(1.0e5, 0.5, damping), 1.0e-6);
    sb.particles.push(polygon(
        &regular(5, 0.006, Vec2::new(0.0, 0.0), 0.1),
        Vec3::new(0.2, 0.01, 3.0),
    ));
    sb.particles.push(polygon(
        &regular(6, 0.005, Vec2::new(0.0115, 0.002), 0.3),
        Vec3::new(-0.2, 0.0, -1.0),
    ));
    let mut w = sb.build().unwrap();
    let p0 = momentum(&w);
    let scale: Real = (0..2)
        .map(|k| w.bodies().mass(k) * w.bodies().velocity(k).norm())
        .sum();
    let l0 = angular_momentum(&w);
    let mut touched = false;
    for _ in 0..20_000 {
        w.step();
        touched |= w.neighbors().pairs.iter().any(|p| p.hist.touching);
        let pm = momentum(&w);
        assert!(
            (pm - p0).norm() <= 1e-14 * scale,
            "momentum drift {:?}",
            pm - p0
        );
        let l1 = angular_momentum(&w);
        assert!(
            (l1 - l0).abs() <= 1e-7 * l0.abs(),
            "angular momentum {l0} -> {l1}"
        );
    }
    assert!(touched, "the polygons never collided");
}

fn angular_momentum(w: &polydem_engine::World) -> Real {
    let b = &w.bodies();
    (0..b.len())
        .map(|k| {
            let r = b.position(k);
            let v = b.velocity(k);
            b.mass(k) * (r.x * v.y - r.y * v.x) + b.inertia(k) * b.angular_velocity(k)
        })
        .sum()
}
