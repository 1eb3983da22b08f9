//! Not tests: what ordering the particles along a space-filling curve would buy (run with
//! `--ignored --nocapture`; speed is measured, never asserted). The same jittered lattice of
//! discs, built once in random order (as discs dropped at random positions come) and once sorted by
//! the Morton code of the lattice site, is stepped on one thread.

use polydem_engine::boundary::Periodic;
use polydem_engine::integrate::Integrator;
use polydem_engine::math::Vec2;
use polydem_engine::scene::{bench_material, ParticleShape, ParticleSpec, SceneBuilder, TimeStep};
use polydem_engine::shape::Disc;
use polydem_engine::world::Vec3;
use polydem_engine::World;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};

/// Interleave the bits of x and y (each < 2¹⁶).
fn morton(x: u32, y: u32) -> u64 {
    let spread = |mut v: u64| {
        v &= 0xffff;
        v = (v | (v << 8)) & 0x00ff_00ff;
        v = (v | (v << 4)) & 0x0f0f_0f0f;
        v = (v | (v << 2)) & 0x3333_3333;
        (v | (v << 1)) & 0x5555_5555
    };
    spread(x as u64) | (spread(y as u64) << 1)
}

fn lattice(m: usize, sorted: bool) -> World {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let spacing = 0.0112;
    // The same particles in both orders: size, jitter and velocity belong to the site.
    let mut sites: Vec<((u32, u32), f64, Vec2, Vec3)> = (0..m * m)
        .map(|k| {
            let (x, y) = ((k % m) as u32, (k / m) as u32);
            let r = if rng.random::<bool>() { 0.005 } else { 0.006 };
            let pos = Vec2::new(
                (x as f64 + 0.5) * spacing + rng.random_range(-0.0002..0.0002),
                (y as f64 + 0.5) * spacing + rng.random_range(-0.0002..0.0002),
            );
            let v = Vec3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                0.0,
            );
            ((x, y), r, pos, v)
        })
        .collect();
    if sorted {
        sites.sort_by_key(|&((x, y), ..)| morton(x, y));
    } else {
        sites.shuffle(&mut rng);
    }
    let mut sb = SceneBuilder::new(bench_material(0.5), TimeStep::FractionOfContactTime(0.02));
    sb.integrator = Integrator::VelocityVerlet;
    let side = m as f64 * spacing;
    sb.periodic = Periodic {
        lx: Some(side),
        ly: Some(side),
    };
    for &(_, r, pos, v) in &sites {
        let mut p = ParticleSpec::new(ParticleShape::Disc(Disc::new(r).expect("disc")), pos);
        p.velocity = v;
        sb.particles.push(p);
    }
    sb.build().expect("lattice")
}

#[test]
#[ignore]
fn morton_order_against_random_order() {
    for m in [64, 316, 1000] {
        for sorted in [false, true] {
            let mut w = lattice(m, sorted);
            w.run(20);
            let steps = (2_000_000 / (m * m)).clamp(20, 500) as u64;
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                let t = std::time::Instant::now();
                w.run(steps);
                best = best.min(t.elapsed().as_secs_f64() / steps as f64);
            }
            println!(
                "{} discs, {}: {:.3e} particle-steps/s ({} pairs)",
                m * m,
                if sorted {
                    "Morton order"
                } else {
                    "random order"
                },
                (m * m) as f64 / best,
                w.neighbors().pairs.len()
            );
        }
    }
}
