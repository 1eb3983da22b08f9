//! Golden trajectories: the exact bits of a few thousand steps of representative scenes, so that
//! a refactor of the step (stage moves, contact-law slots, visibility changes) is proven not to
//! change the physics. The hash covers the kinematic state only: every body's integrator
//! derivatives, every listed pair with its spring, walls and blocks; not the snapshot layout.
//!
//! The values are those of this platform's floating-point library (sin/cos): a change in the
//! physics, the order of a floating-point sum or the platform changes them. Update them only
//! for a deliberate change of the physics, and say so in the commit.
//!
//! The polygon hashes were taken again when the touching pairs' overlap began to be built from
//! the two facing boundary chains (`clip::clip_chains`) instead of clipped: the same overlap up
//! to rounding. Before that they were 0xe4effda424c226ce, 0x81bf94fdc14c4db2,
//! 0x2a34227a7bc5a8f7, 0xa841a03294a397d1 (the four shear cells), 0xf5e613a85277a564 (the
//! polygon packing) and 0x12ec695c0ca4e327 (the polygon box).
//!
//! The shear cells' were taken again when contacts began to keep their crossings
//! (`clip::clip_crossings`): the same bits wherever the chains build the overlap, rounding
//! where they had left it to the clip. Before that they were 0xd01147ea5dc9bc62,
//! 0xf531d9d57541e56f, 0x6c740a7728d3d0db and 0x52dea817b4b1e0a7; the packing's and the box's
//! did not change.
//!
//! All but the polygon box's were taken again when the contact forces began to be summed by
//! blocks of bodies (each body's sum over its own block's pairs, plus its sum over the pairs
//! from earlier blocks) instead of in one pass over the list: the same terms, added in another
//! order. The polygon box is one block, so its sums did not change. Before that they were
//! 0x7e516446e2ab8c85, 0x0510df70feade854, 0x1b55f7b80902a58f, 0x97ca7e7d6af51f08 (the four
//! shear cells), 0x60f2bd41721a3034 (the polygon packing), 0xcb2f5eece4dfd8d3 (the disc
//! packing) and 0xfe02453919c9afa2 (the disc box).

use polydem_engine::boundary::{BlockVertical, Wall, WallControl, WallLength};
use polydem_engine::contact::{DampingSpec, TangentialModel};
use polydem_engine::math::{Real, Vec2};
use polydem_engine::scene::{
    dense_disc_packing, dense_polygon_packing, slow_shear, MaterialSpec, ParticleShape,
    ParticleSpec, SceneBuilder, SlowShearConfig, TimeStep,
};
use polydem_engine::shape::{ConvexPolygon, Disc};
use polydem_engine::snapshot::fnv1a;
use polydem_engine::world::{BodyLoad, LoadKind, Vec3};
use polydem_engine::World;

/// FNV-1a over the little-endian bytes of the kinematic state.
fn trajectory_hash(w: &World) -> u64 {
    let mut bytes = Vec::new();
    let mut u = |x: u64| bytes.extend_from_slice(&x.to_le_bytes());
    u(w.step_count());
    let b = w.bodies();
    u(b.len() as u64);
    for k in 0..b.len() {
        for d in b.derivatives(k) {
            d.iter().for_each(|x| u(x.to_bits()));
        }
    }
    u(w.neighbors().builds);
    u(w.neighbors().pairs.len() as u64);
    for p in &w.neighbors().pairs {
        u(p.i as u64);
        u(p.j as u64);
        p.shift(w.periodic()).iter().for_each(|x| u(x.to_bits()));
        u(p.hist.xi.to_bits());
        u(p.hist.touching as u64);
        u(p.hist.sliding as u64);
        p.hist.normal.iter().for_each(|x| u(x.to_bits()));
    }
    for wl in w.walls() {
        wl.derivatives().iter().for_each(|x| u(x.to_bits()));
        u(wl.load().to_bits());
    }
    for bl in w.blocks() {
        bl.derivatives().iter().for_each(|x| u(x.to_bits()));
        bl.force().iter().for_each(|x| u(x.to_bits()));
    }
    fnv1a(&bytes)
}

fn mat(kn: f64, mu: f64, nu_b: f64) -> MaterialSpec {
    MaterialSpec {
        kn,
        kt_over_kn: 1.0 / 3.0,
        mu,
        damping: DampingSpec::Restitution {
            eps_n: 0.5,
            eps_t: 0.6,
        },
        nu_b,
        density: 1000.0,
        thickness: 0.01,
    }
}

/// Polygons in a biaxial box: fixed bottom, stress-controlled top acting on the side-wall span,
/// a moving side wall, background damping, a constant and a central load.
fn polygon_box() -> World {
    let mut sb = SceneBuilder::new(mat(1.0e5, 0.4, 5.0), TimeStep::Seconds(2.0e-6));
    let s = 0.01;
    for r in 0..4 {
        for c in 0..5 {
            let ctr = Vec2::new(
                0.006 + c as f64 * 0.0105 + 0.001 * (r % 2) as f64,
                0.006 + r as f64 * 0.0105,
            );
            let n = 4 + (r * 5 + c) % 4;
            let v: Vec<Vec2> = (0..n)
                .map(|k| {
                    let t = 0.3 * (r + c) as f64 + 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                    ctr + Vec2::new(0.5 * s * t.cos(), 0.5 * s * t.sin())
                })
                .collect();
            let (poly, cen) = ConvexPolygon::from_world(&v).unwrap();
            let mut p = ParticleSpec::new(ParticleShape::Polygon(poly), cen);
            p.velocity = Vec3::new(
                0.01 * ((r * 7 + c * 3) % 5) as f64 - 0.02,
                -0.05,
                1.0 * (c as f64 - 2.0),
            );
            sb.particles.push(p);
        }
    }
    sb.walls.push(Wall::new(
        Vec2::zeros(),
        Vec2::new(0.0, 1.0),
        WallControl::Velocity(0.0),
    ));
    sb.walls.push(Wall::new(
        Vec2::zeros(),
        Vec2::new(1.0, 0.0),
        WallControl::Velocity(0.0),
    ));
    sb.walls.push(Wall::new(
        Vec2::new(0.055, 0.0),
        Vec2::new(-1.0, 0.0),
        WallControl::Velocity(-0.01),
    ));
    sb.walls.push(Wall::new(
        Vec2::new(0.0, 0.045),
        Vec2::new(0.0, -1.0),
        WallControl::Stress {
            pressure: 20.0,
            mass: 5e-3,
            length: WallLength::Between(1, 2),
        },
    ));
    sb.loads.push(BodyLoad {
        body: 3,
        kind: LoadKind::Force(Vec2::new(0.0, -0.2)),
    });
    sb.loads.push(BodyLoad {
        body: 7,
        kind: LoadKind::Central {
            center: Vec2::new(0.03, 0.0),
            magnitude: 0.1,
        },
    });
    sb.build().unwrap()
}

/// Discs in a box with a stress-controlled fixed-length lid, plus a loaded driven block.
fn disc_box() -> World {
    let mut sb = SceneBuilder::new(mat(1.0e4, 0.3, 0.0), TimeStep::FractionOfContactTime(0.02));
    sb.integrator = polydem_engine::integrate::Integrator::VelocityVerlet;
    let mut k = 0;
    for r in 0..6 {
        for c in 0..6 {
            let rad = if k % 2 == 0 { 0.004 } else { 0.0055 };
            let mut p = ParticleSpec::new(
                ParticleShape::Disc(Disc::new(rad).unwrap()),
                Vec2::new(
                    0.006 + c as f64 * 0.012 + 0.0007 * (r % 2) as f64,
                    0.006 + r as f64 * 0.012,
                ),
            );
            p.velocity = Vec3::new(
                0.02 * ((k * 5) % 7) as f64 - 0.06,
                -0.03,
                3.0 * ((k % 3) as f64 - 1.0),
            );
            sb.particles.push(p);
            k += 1;
        }
    }
    sb.walls.push(Wall::new(
        Vec2::zeros(),
        Vec2::new(0.0, 1.0),
        WallControl::Velocity(0.0),
    ));
    sb.walls.push(Wall::new(
        Vec2::zeros(),
        Vec2::new(1.0, 0.0),
        WallControl::Velocity(0.0),
    ));
    sb.walls.push(Wall::new(
        Vec2::new(0.072, 0.0),
        Vec2::new(-1.0, 0.0),
        WallControl::Velocity(0.0),
    ));
    sb.walls.push(Wall::new(
        Vec2::new(0.0, 0.08),
        Vec2::new(0.0, -1.0),
        WallControl::Stress {
            pressure: 5.0,
            mass: 1e-2,
            length: WallLength::Fixed(0.072),
        },
    ));
    sb.blocks.push((
        vec![32, 33],
        1e-3,
        BlockVertical::Load {
            force_y: -0.05,
            mass: 0.01,
        },
    ));
    sb.build().unwrap()
}

fn check(name: &str, mut w: World, steps: u64, expected: u64) {
    w.run(steps);
    assert!(w.is_finite(), "{name}: blew up");
    let h = trajectory_hash(&w);
    assert_eq!(
        h, expected,
        "{name}: trajectory hash {h:016x}, expected {expected:016x}"
    );
}

fn shear(tangential: TangentialModel, rate_factor: Real) -> World {
    let mut cfg = SlowShearConfig {
        tangential,
        ..SlowShearConfig::default()
    };
    cfg.shear_rate *= rate_factor;
    slow_shear(&cfg).unwrap()
}

#[test]
fn slow_shear_trajectories_are_unchanged() {
    use TangentialModel::{Cundall, Geometric};
    check(
        "shear Cundall",
        shear(Cundall, 1.0),
        3000,
        0x86f9090328531069,
    );
    check(
        "shear ×400 Cundall",
        shear(Cundall, 400.0),
        3000,
        0x15eef60480192fcb,
    );
    check(
        "shear Geometric",
        shear(Geometric, 1.0),
        3000,
        0x977cb0472e8cf1db,
    );
    check(
        "shear ×400 Geometric",
        shear(Geometric, 400.0),
        3000,
        0x15ae1058989ec662,
    );
}

#[test]
fn periodic_packing_trajectories_are_unchanged() {
    let polygons = dense_polygon_packing(16, 1.0, 0.1, 0.05, TangentialModel::Geometric, 3);
    check(
        "polygon packing",
        polygons.unwrap(),
        2000,
        0x3c5283b400f7cc10,
    );
    // The disc packing's hash changed (from 0xb63409c62cc97898) when the builder began to
    // renumber the relaxed discs in space and restart them without contact history.
    let discs = dense_disc_packing(256, 0.84, 0.05, 3).unwrap();
    check("disc packing", discs, 3000, 0x2ff0a3ecb5a2864e);
}

#[test]
fn wall_and_block_trajectories_are_unchanged() {
    check("polygon box", polygon_box(), 5000, 0xea2c3b67e53947e2);
    check("disc box", disc_box(), 5000, 0x7bc363daac08b1ad);
}

/// A scene for the thread test: name, builder, steps, expected hash.
type Scene = (&'static str, fn() -> World, u64, u64);

/// The contact stage on 2, 3 and 4 threads gives the serial trajectories bit for bit: a sheared
/// polygon cell (both springs), a periodic polygon packing, a disc packing and the walled boxes.
#[test]
fn every_thread_count_gives_the_same_trajectories() {
    use TangentialModel::{Cundall, Geometric};
    let scenes: [Scene; 6] = [
        (
            "shear ×400 Cundall",
            || shear(Cundall, 400.0),
            3000,
            0x15eef60480192fcb,
        ),
        (
            "shear ×400 Geometric",
            || shear(Geometric, 400.0),
            3000,
            0x15ae1058989ec662,
        ),
        (
            "polygon packing",
            || dense_polygon_packing(16, 1.0, 0.1, 0.05, Geometric, 3).expect("polygon packing"),
            2000,
            0x3c5283b400f7cc10,
        ),
        (
            "disc packing",
            || dense_disc_packing(256, 0.84, 0.05, 3).expect("disc packing"),
            3000,
            0x2ff0a3ecb5a2864e,
        ),
        ("polygon box", polygon_box, 5000, 0xea2c3b67e53947e2),
        ("disc box", disc_box, 5000, 0x7bc363daac08b1ad),
    ];
    for threads in [2, 3, 4] {
        for (name, build, steps, expected) in scenes {
            let mut w = build();
            w.set_threads(threads).expect("thread pool");
            assert_eq!(w.threads(), threads);
            check(&format!("{name} on {threads} threads"), w, steps, expected);
        }
    }
}

/// Not a test: wall time of the 64×64 polygon packing on 1 and 2 threads (run with
/// `--ignored --nocapture`; speed is measured, never asserted).
#[test]
#[ignore]
fn thread_speedup_of_a_polygon_packing() {
    for threads in [1, 2] {
        let mut w = dense_polygon_packing(64, 1.0, 0.1, 0.05, TangentialModel::Cundall, 3)
            .expect("packing");
        w.set_threads(threads).expect("pool");
        w.run(20);
        let t = std::time::Instant::now();
        w.run(300);
        let s = t.elapsed().as_secs_f64();
        println!(
            "{threads} thread(s): {:.3e} particle-steps/s",
            300.0 * w.bodies().len() as f64 / s
        );
    }
}

/// Not a test: wall time of the read-only geometry pass (every listed pair's overlap, no
/// writes but a count) on 1 and 2 threads, against the whole step: whether the pair geometry
/// itself scales (run with `--ignored --nocapture`).
#[test]
#[ignore]
fn thread_speedup_of_the_geometry_pass() {
    for threads in [1, 2, 1, 2] {
        let mut w = dense_polygon_packing(64, 1.0, 0.1, 0.05, TangentialModel::Cundall, 3)
            .expect("packing");
        w.set_threads(threads).expect("pool");
        w.run(20);
        let t = std::time::Instant::now();
        let mut n = 0;
        for _ in 0..300 {
            n += w.geometry_pass();
        }
        let geometry = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        w.run(300);
        let step = t.elapsed().as_secs_f64();
        println!(
            "{threads} thread(s): geometry pass {:.1} µs, step {:.1} µs ({n} overlaps)",
            geometry / 300.0 * 1e6,
            step / 300.0 * 1e6
        );
    }
}

/// Not a test: whether a plain rayon loop of pure arithmetic scales on this machine.
#[test]
#[ignore]
fn thread_speedup_of_plain_arithmetic() {
    use rayon::prelude::*;
    let xs: Vec<f64> = (0..18_000).map(|k| k as f64 * 1e-3).collect();
    for threads in [1, 2, 1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("pool");
        let t = std::time::Instant::now();
        let mut total = 0.0;
        for _ in 0..300 {
            total += pool.install(|| {
                xs.par_iter()
                    .with_min_len(64)
                    .map(|x| (0..40).fold(*x, |a, _| (a.sin() + 1.1).sqrt()))
                    .sum::<f64>()
            });
        }
        println!(
            "{threads} thread(s): {:.1} µs per pass ({total:.3})",
            t.elapsed().as_secs_f64() / 300.0 * 1e6
        );
    }
}

/// Not a test: two threads each running the serial geometry pass on their own copy of one
/// packing (nothing shared), the copies made by each thread itself or both by the main thread,
/// against one thread alone: the most two threads can give this kernel on this machine, and
/// whether where the memory was first written matters.
#[test]
#[ignore]
fn two_threads_on_independent_copies() {
    let mut w =
        dense_polygon_packing(64, 1.0, 0.1, 0.05, TangentialModel::Cundall, 3).expect("packing");
    w.set_threads(1).expect("pool");
    w.run(20);
    let time = |mut w: World| {
        w.geometry_pass();
        let t = std::time::Instant::now();
        for _ in 0..300 {
            w.geometry_pass();
        }
        t.elapsed().as_secs_f64() / 300.0 * 1e6
    };
    for round in 0..5 {
        let alone = time(w.clone());
        let own: Vec<f64> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..2)
                .map(|_| {
                    let w = &w;
                    s.spawn(move || time(w.clone()))
                })
                .collect();
            hs.into_iter().map(|h| h.join().expect("thread")).collect()
        });
        let copies = [w.clone(), w.clone()];
        let main: Vec<f64> = std::thread::scope(|s| {
            let hs: Vec<_> = copies
                .into_iter()
                .map(|c| s.spawn(move || time(c)))
                .collect();
            hs.into_iter().map(|h| h.join().expect("thread")).collect()
        });
        println!(
            "round {round}: alone {alone:.0} µs; two threads, own copies {own:.0?} µs; copies made by main {main:.0?} µs"
        );
    }
}
