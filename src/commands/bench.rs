//! `polydem bench`: particle-steps per second of the standard scenes, single thread, with a
//! breakdown by stage and the cost of the blow-up check in steps (a worker runs it at each sample
//! and checkpoint, so it adds `check / sample_every` to a run's time). Speed is measured here,
//! never by timed assertions in tests.

use crate::cli::BenchArgs;
use polydem_engine::contact::TangentialModel;
use polydem_engine::measure::{Limits, Monitor};
use polydem_engine::scene::{
    dense_disc_packing, dense_polygon_packing, slow_shear, SlowShearConfig,
};
use polydem_engine::world::StageTimes;
use polydem_engine::World;
use std::time::Instant;

mod lammps;

type Builder = Box<dyn Fn() -> anyhow::Result<World>>;

/// Timed blocks per scene; the fastest is reported.
const BLOCKS: u64 = 5;

fn shear(n: usize, tangential: TangentialModel) -> Builder {
    Box::new(move || {
        Ok(slow_shear(&SlowShearConfig {
            nx: n,
            ny: n,
            tangential,
            ..SlowShearConfig::default()
        })?)
    })
}

fn scenes() -> Vec<(&'static str, Builder)> {
    use TangentialModel::{Cundall, Geometric};
    vec![
        ("shear-16x16 gear+cundall", shear(16, Cundall)),
        ("shear-16x16 gear+geometric", shear(16, Geometric)),
        ("shear-32x32 gear+cundall", shear(32, Cundall)),
        ("shear-32x32 gear+geometric", shear(32, Geometric)),
        (
            "polygons-4096 gear+cundall",
            Box::new(|| Ok(dense_polygon_packing(64, 0.9995, 0.02, 0.01, Cundall, 7)?)),
        ),
        (
            "polygons-4096 gear+geometric",
            Box::new(|| Ok(dense_polygon_packing(64, 0.9995, 0.02, 0.01, Geometric, 7)?)),
        ),
        (
            "discs-4096 verlet+cundall",
            Box::new(|| Ok(dense_disc_packing(4096, 0.84, 0.01, 7)?)),
        ),
    ]
}

/// Run the benchmark scenes and print one line each, or with `--write-lammps` write the LAMMPS
/// twin of the one disc scene `--only` names.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    if let (Some(dir), Some(only)) = (&args.write_lammps, &args.only) {
        let mut picked = scenes()
            .into_iter()
            .filter(|(name, _)| name.contains(only.as_str()));
        let (Some((name, build)), None) = (picked.next(), picked.next()) else {
            anyhow::bail!("--write-lammps needs --only to name exactly one scene");
        };
        return lammps::write(&build()?, name, dir);
    }
    println!(
        "{:<30} {:>6} {:>9} {:>9} {:>12}  {:>6} {:>6} {:>6} {:>6} {:>6} {:>7}",
        "scene",
        "N",
        "pairs/N",
        "cont/N",
        "psteps/s",
        "neigh%",
        "geom%",
        "force%",
        "integ%",
        "bound%",
        "check"
    );
    for (name, build) in scenes() {
        if args.only.as_deref().is_some_and(|o| !name.contains(o)) {
            continue;
        }
        let mut w = build()?;
        w.run(20);
        // Best of several blocks: the machines are shared, and the fastest block is the one least
        // disturbed by other load.
        let block = (args.steps / BLOCKS).max(1);
        let mut best: Option<(f64, StageTimes)> = None;
        for _ in 0..BLOCKS {
            let mut t = StageTimes::default();
            let start = Instant::now();
            for _ in 0..block {
                w.step_profiled(Some(&mut t));
            }
            let wall = start.elapsed().as_secs_f64();
            if best.is_none_or(|(b, _)| wall < b) {
                best = Some((wall, t));
            }
        }
        let Some((wall, t)) = best else { continue };
        let mut geom = f64::INFINITY;
        let mut contacts = 0;
        for _ in 0..BLOCKS {
            let g0 = Instant::now();
            for _ in 0..block.min(50) {
                contacts = w.geometry_pass();
            }
            geom = geom.min(g0.elapsed().as_secs_f64() * block as f64 / block.min(50) as f64);
        }
        let mut check = f64::INFINITY;
        let mut monitor = Monitor::new(Limits::default());
        for _ in 0..BLOCKS {
            let c0 = Instant::now();
            // A benchmark scene that fails the check still costs what it costs.
            let _ = monitor.check(&w);
            check = check.min(c0.elapsed().as_secs_f64());
        }
        let n = w.bodies().len() as f64;
        let total = t.integration + t.neighbors + t.contacts + t.boundaries;
        let pct = |x: f64| 100.0 * x / total;
        println!(
            "{:<30} {:>6} {:>9.2} {:>9.2} {:>12.3e}  {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>7.2}",
            name,
            w.bodies().len(),
            w.neighbors().pairs.len() as f64 / n,
            contacts as f64 / n,
            n * block as f64 / wall,
            pct(t.neighbors),
            pct(geom.min(t.contacts)),
            pct((t.contacts - geom).max(0.0)),
            pct(t.integration),
            pct(t.boundaries),
            check * block as f64 / wall,
        );
    }
    Ok(())
}
