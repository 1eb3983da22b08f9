//! The step on several threads gives the serial trajectory bit for bit, on scenes large enough
//! that every stage runs on the pool (predictor, vertex transform, the blocks of pairs, the
//! pass over their cross terms, corrector), across neighbour-list rebuilds, and across a checkpoint resumed on another thread
//! count. The small scenes of `golden.rs`, below the pool's threshold for the body-wise stages,
//! cover the pair stage alone.

use polydem_engine::contact::TangentialModel;
use polydem_engine::scene::{dense_disc_packing, slow_shear, SlowShearConfig};
use polydem_engine::snapshot::{decode, encode, state_hash};
use polydem_engine::World;

/// A 32 × 32 polygon cell sheared 400× faster than the thesis (springs load, the list rebuilds).
fn sheared_polygons(tangential: TangentialModel) -> World {
    let mut cfg = SlowShearConfig {
        nx: 32,
        ny: 32,
        tangential,
        ..SlowShearConfig::default()
    };
    cfg.shear_rate *= 400.0;
    slow_shear(&cfg).expect("sheared cell")
}

/// A periodic packing of 2048 discs (Velocity Verlet, Cundall springs).
fn disc_packing() -> World {
    dense_disc_packing(2048, 0.84, 0.05, 3).expect("disc packing")
}

/// 4096 bidisperse discs dropped at random into a periodic square at φ = 0.84 and pushed apart
/// under strong background damping, as a packing starts before it is relaxed and renumbered.
/// In random index order nearly every listed pair joins two blocks of the force sums, so the
/// cross terms (some 9000) are many enough for their pass to run on the team.
fn random_order_discs() -> World {
    use polydem_engine::boundary::Periodic;
    use polydem_engine::math::Vec2;
    use polydem_engine::scene::{
        bench_material, ParticleShape, ParticleSpec, SceneBuilder, TimeStep,
    };
    use polydem_engine::shape::Disc;
    use rand::{Rng, SeedableRng};
    let mut material = bench_material(0.5);
    material.nu_b = 200.0;
    let mut sb = SceneBuilder::new(material, TimeStep::FractionOfContactTime(0.02));
    sb.integrator = polydem_engine::Integrator::VelocityVerlet;
    let (n, r1, r2) = (4096, 0.005, 0.007);
    let side = (n as f64 / 2.0 * std::f64::consts::PI * (r1 * r1 + r2 * r2) / 0.84).sqrt();
    sb.periodic = Periodic {
        lx: Some(side),
        ly: Some(side),
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for k in 0..n {
        let r = if k % 2 == 0 { r1 } else { r2 };
        let pos = Vec2::new(rng.random::<f64>() * side, rng.random::<f64>() * side);
        let disc = Disc::new(r).expect("disc");
        sb.particles
            .push(ParticleSpec::new(ParticleShape::Disc(disc), pos));
    }
    sb.build().expect("random discs")
}

/// `steps` steps of `make()` on `threads` threads: the state hash and the neighbour-list builds.
fn run_on(make: fn() -> World, threads: usize, steps: u64) -> (u64, u64) {
    let mut w = make();
    w.set_threads(threads).expect("thread pool");
    assert_eq!(w.threads(), threads);
    let builds = w.neighbors().builds;
    w.run(steps);
    assert!(w.is_finite(), "blew up on {threads} threads");
    (
        state_hash(&w).expect("state encodes"),
        w.neighbors().builds - builds,
    )
}

type Scene = (&'static str, fn() -> World, u64);

const SCENES: [Scene; 4] = [
    (
        "sheared polygons, Cundall",
        || sheared_polygons(TangentialModel::Cundall),
        2000,
    ),
    (
        "sheared polygons, geometric",
        || sheared_polygons(TangentialModel::Geometric),
        2000,
    ),
    ("disc packing", disc_packing, 3000),
    ("discs in random order", random_order_discs, 400),
];

#[test]
fn large_scenes_are_bitwise_the_same_on_one_to_four_threads() {
    for (name, make, steps) in SCENES {
        let (serial, builds) = run_on(make, 1, steps);
        assert!(
            builds > 1,
            "{name}: the list was built {builds} times; the test must cross rebuilds"
        );
        for threads in [2, 3, 4] {
            let (h, _) = run_on(make, threads, steps);
            assert_eq!(
                h, serial,
                "{name}: state hash on {threads} threads {h:016x}, serial {serial:016x}"
            );
        }
    }
}

#[test]
fn a_checkpoint_resumed_on_another_thread_count_continues_bitwise() {
    for (name, make, steps) in SCENES {
        let mut straight = make();
        straight.run(steps);
        let expected = encode(&straight).expect("encodes");
        for (before, after) in [(1, 2), (2, 1), (3, 4)] {
            let mut w = make();
            w.set_threads(before).expect("thread pool");
            w.run(steps / 2);
            let mut resumed = decode(&encode(&w).expect("encodes")).expect("decodes");
            assert_eq!(resumed.threads(), 1, "the thread count is not state");
            resumed.set_threads(after).expect("thread pool");
            resumed.run(steps - steps / 2);
            assert!(
                encode(&resumed).expect("encodes") == expected,
                "{name}: run on {before} threads, resumed on {after}, differs from the \
                 uninterrupted serial run"
            );
        }
    }
}

/// The copies of the hot loops compiled for each instruction set the CPU runs give the baseline
/// copy's trajectory bit for bit, on one thread and on a team (where the pairs run in the
/// blocks' own loop).
#[test]
fn every_instruction_set_gives_the_baseline_bits() {
    use polydem_engine::isa::InstructionSet;
    let others: Vec<_> = [InstructionSet::Avx2]
        .into_iter()
        .filter(|isa| isa.is_available())
        .collect();
    if others.is_empty() {
        eprintln!("this CPU runs only the baseline copy: nothing to compare");
        return;
    }
    for (name, make, steps) in SCENES {
        for threads in [1, 2] {
            let run = |isa: InstructionSet| {
                let mut w = make();
                w.set_instruction_set(isa).expect("available");
                w.set_threads(threads).expect("thread pool");
                w.run(steps);
                state_hash(&w).expect("state encodes")
            };
            let baseline = run(InstructionSet::Baseline);
            for &isa in &others {
                let h = run(isa);
                assert_eq!(
                    h,
                    baseline,
                    "{name} on {threads} thread(s): {} copy {h:016x}, baseline {baseline:016x}",
                    isa.name()
                );
            }
        }
    }
}

/// Not a test: what bounds the 256-particle cell's speedup (run with `--ignored --nocapture`;
/// speed is measured, never asserted). Prints the step time on 1 and 2 threads and the cost of
/// one stage of two empty items on the step's 2-thread team, the fixed cost each parallel stage
/// of a step pays.
#[test]
#[ignore]
fn what_bounds_the_small_cell() {
    let steps = 2000;
    let mut per_step = Vec::new();
    for threads in [1, 2] {
        let mut w = slow_shear(&SlowShearConfig::default()).expect("cell");
        w.set_threads(threads).expect("pool");
        w.run(20);
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = std::time::Instant::now();
            w.run(steps / 5);
            best = best.min(t.elapsed().as_secs_f64() / (steps / 5) as f64);
        }
        println!(
            "{threads} thread(s): {:.1} µs per step, {:.3e} particle-steps/s, {} pairs",
            best * 1e6,
            w.bodies().len() as f64 / best,
            w.neighbors().pairs.len()
        );
        per_step.push(best);
    }
    let team = polydem_engine::team::Team::new(2).expect("team");
    let mut sync = f64::INFINITY;
    for _ in 0..5 {
        let t = std::time::Instant::now();
        for _ in 0..1000 {
            team.for_each(vec![(), ()], || (), |_, ()| ());
        }
        sync = sync.min(t.elapsed().as_secs_f64() / 1000.0);
    }
    println!(
        "one 2-thread synchronisation: {:.1} µs ({:.1} % of the serial step)",
        sync * 1e6,
        100.0 * sync / per_step[0]
    );
}

/// What one parallel stage costs on a 2-thread rayon pool and on the step's 2-thread team when
/// its work is tiny (4096 multiplications, about 2 µs), right after the previous stage and after
/// a stretch of serial work: the time to wake the other thread, which a step pays at each of its
/// parallel stages. Timing only, run by hand:
/// `cargo test --release -p polydem-engine --test threads waking -- --ignored --nocapture`.
#[test]
#[ignore]
fn what_waking_the_pool_costs() {
    use rayon::prelude::*;
    use std::time::Instant;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    let mut v = vec![1.0f64; 4096];
    for gap_us in [0u128, 50, 200, 1000] {
        let (mut best, mut sum) = (f64::MAX, 0.0);
        for _ in 0..200 {
            let t = Instant::now();
            while t.elapsed().as_micros() < gap_us {}
            let t = Instant::now();
            pool.install(|| {
                v.par_chunks_mut(512)
                    .for_each(|c| c.iter_mut().for_each(|x| *x *= 1.000_000_1))
            });
            let e = t.elapsed().as_secs_f64() * 1e6;
            best = best.min(e);
            sum += e;
        }
        println!(
            "rayon: after {gap_us} µs of serial work: a parallel stage takes {best:.1} µs at best, {:.1} µs on average",
            sum / 200.0
        );
    }
    let team = polydem_engine::team::Team::new(2).expect("team");
    for gap_us in [0u128, 50, 200, 1000, 10_000] {
        let (mut best, mut sum) = (f64::MAX, 0.0);
        let rounds = if gap_us > 1000 { 50 } else { 200 };
        for _ in 0..rounds {
            let t = Instant::now();
            while t.elapsed().as_micros() < gap_us {}
            let t = Instant::now();
            team.for_each(
                v.chunks_mut(512).collect(),
                || (),
                |_, c| c.iter_mut().for_each(|x| *x *= 1.000_000_1),
            );
            let e = t.elapsed().as_secs_f64() * 1e6;
            best = best.min(e);
            sum += e;
        }
        println!(
            "team: after {gap_us} µs of serial work: a parallel stage takes {best:.1} µs at best, {:.1} µs on average",
            sum / rounds as f64
        );
    }
}
