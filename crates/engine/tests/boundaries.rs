//! Walls, driven blocks and periodic seams against closed-form expectations and invariances.

mod common;
use common::*;
use polydem_engine::boundary::{BlockVertical, Wall, WallControl, WallLength};
use polydem_engine::contact::DampingSpec;
use polydem_engine::math::Vec2;
use polydem_engine::measure::{contact_summary, kinetic_energy};
use polydem_engine::scene::{slow_shear, SlowShearConfig};
use polydem_engine::world::Vec3;

/// A square bouncing flat on a frictionless undamped wall keeps its speed (two vertices, 1-D
/// motion, so the vertex springs are conservative); with damping the wall restitution follows
/// the oscillator formula with the two vertex dashpots −m ν_n v each.
#[test]
fn square_bounces_off_a_wall() {
    for nu in [0.0, 200.0] {
        let mut sb = builder(
            material(
                1.0e5,
                0.0,
                DampingSpec::Viscosity {
                    nu_n: nu,
                    nu_t: 0.0,
                },
            ),
            2.0e-7,
        );
        sb.particles.push(polygon(
            &rect(Vec2::new(0.0, 0.0051), 0.01, 0.01),
            Vec3::new(0.0, -0.1, 0.0),
        ));
        sb.walls.push(Wall::new(
            Vec2::zeros(),
            Vec2::new(0.0, 1.0),
            WallControl::Velocity(0.0),
        ));
        let mut w = sb.build().unwrap();
        w.run(20_000);
        let v = w.bodies().velocity(0);
        let m = w.bodies().mass(0);
        // Two vertices: stiffness 2 k_n, damping 2 m ν → m ẍ = −2k x − 2 m ν ẋ.
        let (k2, c) = (2.0e5, 2.0 * nu);
        let omega = (k2 / m - c * c / 4.0).sqrt();
        let eps = (-c / 2.0 * std::f64::consts::PI / omega).exp();
        assert!(v.y > 0.0, "did not bounce: {v:?}");
        assert!(
            (v.y / 0.1 - eps).abs() < 1e-4,
            "ν = {nu}: restitution {} vs {eps}",
            v.y / 0.1
        );
        assert!(
            v.x.abs() < 1e-12 && w.bodies().angular_velocity(0).abs() < 1e-9,
            "symmetric bounce got sideways motion"
        );
    }
}

/// A stress-controlled wall comes to rest where the particles push back with p·L, and a
/// strain-controlled wall moves at exactly its velocity.
#[test]
fn stress_controlled_wall_reaches_its_pressure() {
    let damping = DampingSpec::Restitution {
        eps_n: 0.3,
        eps_t: 0.3,
    };
    let mut sb = builder(material(1.0e5, 0.5, damping), 2.0e-6);
    sb.particles.push(polygon(
        &rect(Vec2::new(0.0, 0.005), 0.01, 0.01),
        Vec3::zeros(),
    ));
    sb.walls.push(Wall::new(
        Vec2::zeros(),
        Vec2::new(0.0, 1.0),
        WallControl::Velocity(0.0),
    ));
    let (p, len) = (50.0, 0.02);
    sb.walls.push(Wall::new(
        Vec2::new(0.0, 0.0102),
        Vec2::new(0.0, -1.0),
        WallControl::Stress {
            pressure: p,
            mass: 5e-3,
            length: WallLength::Fixed(len),
        },
    ));
    sb.walls.push(Wall::new(
        Vec2::new(-0.05, 0.0),
        Vec2::new(1.0, 0.0),
        WallControl::Velocity(1e-3),
    ));
    let mut w = sb.build().unwrap();
    w.run(100_000);
    let top = &w.walls()[1];
    assert!(
        (top.load() - p * len).abs() < 1e-6 * p * len,
        "wall load {} vs p L = {}",
        top.load(),
        p * len
    );
    assert!(
        top.velocity().abs() < 1e-9,
        "wall still moving at {}",
        top.velocity()
    );
    // Two vertices on each wall share the load: δ = pL / (2 k_n) at top and bottom.
    let delta = p * len / 2.0e5;
    let gap = -top.offset() - w.walls()[0].offset();
    assert!(
        (gap - (0.01 - 2.0 * delta)).abs() < 1e-9,
        "gap {gap} vs {}",
        0.01 - 2.0 * delta
    );
    let side = &w.walls()[2];
    assert_eq!(side.offset(), -0.05 + 1e-3 * w.time());
    // The side walls' span form: distance between two facing walls.
    assert_eq!(
        polydem_engine::boundary::wall::separation(&w.walls()[0], &w.walls()[1]),
        gap
    );
}

/// A driven top block under a constant normal load sinks onto a particle resting on a fixed
/// bottom block until the contact force carries the load; the horizontal motion is prescribed.
#[test]
fn loaded_driven_block_carries_its_normal_force() {
    let damping = DampingSpec::Restitution {
        eps_n: 0.3,
        eps_t: 0.3,
    };
    let mut sb = builder(material(1.0e5, 0.5, damping), 2.0e-6);
    sb.particles.push(polygon(
        &rect(Vec2::new(0.0, 0.0), 0.03, 0.01),
        Vec3::zeros(),
    ));
    sb.particles.push(polygon(
        &rect(Vec2::new(0.0, 0.01), 0.01, 0.01),
        Vec3::zeros(),
    ));
    sb.particles.push(polygon(
        &rect(Vec2::new(0.0, 0.0201), 0.03, 0.01),
        Vec3::zeros(),
    ));
    let load = 0.5;
    sb.blocks.push((vec![0], 0.0, BlockVertical::Fixed));
    sb.blocks.push((
        vec![2],
        1e-4,
        BlockVertical::Load {
            force_y: -load,
            mass: 0.01,
        },
    ));
    let mut w = sb.build().unwrap();
    w.run(100_000);
    let top = &w.blocks()[1];
    assert!(
        (top.force().y - load).abs() < 1e-6 * load,
        "block carries {} of {load}",
        top.force().y
    );
    let x0 = w.blocks()[1].reference()[0].0.x;
    assert_eq!(w.bodies().position(2).x, x0 + 1e-4 * w.time());
    assert_eq!(w.bodies().angle(2), 0.0, "a driven block must not rotate");
    // The middle particle is dragged by friction but held by the bottom block: F_s on the top
    // block is what the spring transmits, below μ F_n.
    assert!(
        top.force().x.abs() <= 0.5 * load * 1.0001,
        "F_s = {} exceeds μ F_n",
        top.force().x
    );
}

/// The periodic shear cell is invariant under a shift of every particle by a fraction of the
/// period: particles then cross the seam at other moments, yet the measured signals agree.
#[test]
fn shear_cell_is_invariant_under_a_shift_across_the_seam() {
    let mut cfg = SlowShearConfig::default();
    cfg.shear_rate *= 400.0;
    let mut a = slow_shear(&cfg).unwrap();
    let mut b = slow_shear(&cfg).unwrap();
    let l = b.periodic().lx.unwrap();
    let shift = l / 3.0 + 1e-4;
    b.translate(Vec2::new(shift, 0.0));
    for _ in 0..10 {
        a.run(300);
        b.run(300);
        let (ea, eb) = (kinetic_energy(&a).total(), kinetic_energy(&b).total());
        let (ca, cb) = (contact_summary(&a), contact_summary(&b));
        assert!(
            (ea - eb).abs() <= 1e-6 * ea,
            "E_k {ea} vs {eb} at step {}",
            a.step_count()
        );
        assert!((ca.stored_energy - cb.stored_energy).abs() <= 1e-6 * ca.stored_energy);
        assert_eq!(ca.contacts, cb.contacts);
    }
    let seam_pairs = a
        .neighbors()
        .pairs
        .iter()
        .filter(|p| p.image[0] != 0.0 && p.hist.touching)
        .count();
    assert!(seam_pairs > 0, "no contact across the seam");
}
