//! `polydem bench`: particle-steps per second of the standard scenes, on one thread or on each
//! count of `--threads` (and each instruction set of `--isa`) with the speedup over the first,
//! with a
//! breakdown by stage and the cost of the blow-up check in steps (a worker runs it at each sample
//! and checkpoint, so it adds `check / sample_every` to a run's time). Speed is measured here,
//! never by timed assertions in tests.

use crate::cli::BenchArgs;
use polydem_engine::contact::TangentialModel;
use polydem_engine::isa::InstructionSet;
use polydem_engine::measure::{Limits, Monitor};
use polydem_engine::scene::{
    dense_disc_packing, dense_polygon_packing, disc_shear, slow_shear, SlowShearConfig,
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
        (
            "discs-shear-4096 verlet+cundall",
            Box::new(|| Ok(disc_shear(4096, 0.84, 0.01, DISC_SHEAR_RATE, 7)?)),
        ),
        scale_polygons("scale-polygons-1000", 1_000),
        scale_polygons("scale-polygons-10000", 10_000),
        scale_polygons("scale-polygons-100000", 100_000),
        scale_polygons("scale-polygons-1000000", 1_000_000),
        scale_discs("scale-discs-1000", 1_000),
        scale_discs("scale-discs-10000", 10_000),
        scale_discs("scale-discs-100000", 100_000),
        scale_discs("scale-discs-1000000", 1_000_000),
    ]
}

/// Nominal shear rate γ̇ (1/s) of discs-shear-4096 over the gouge between its layers: inertial
/// number I = γ̇ d / √(P/ρt) ≈ 1·10⁻³ at the pressure P ≈ 1.4·10³ N/m of the packing (d the mean
/// diameter, ρt the areal density), slow dense flow.
pub(super) const DISC_SHEAR_RATE: f64 = 1.0;

/// Prefix of the scaling family: the scenes of 10³ to 10⁶ particles, run only when `--only`
/// names them (the largest take minutes and gigabytes to build).
const SCALE: &str = "scale";

/// The polygons-4096 packing (Gear + Cundall) with about `n` polygons: the nearest square
/// `m × m`.
fn scale_polygons(name: &'static str, n: usize) -> (&'static str, Builder) {
    let m = (n as f64).sqrt().round() as usize;
    let build: Builder = Box::new(move || {
        Ok(dense_polygon_packing(
            m,
            0.9995,
            0.02,
            0.01,
            TangentialModel::Cundall,
            7,
        )?)
    });
    (name, build)
}

/// The discs-4096 packing (Velocity Verlet + Cundall) with `n` discs.
fn scale_discs(name: &'static str, n: usize) -> (&'static str, Builder) {
    let build: Builder = Box::new(move || Ok(dense_disc_packing(n, 0.84, 0.01, 7)?));
    (name, build)
}

/// Whether `--only` selects the scene `name`: the scene of that exact name if there is one
/// (`scale-polygons-1000` is not also the 10⁴, 10⁵ and 10⁶ scenes), otherwise by substring, and
/// the scaling family only when `--only` itself names it.
fn selected(name: &str, only: Option<&str>) -> bool {
    match only {
        None => !name.starts_with(SCALE),
        Some(o) if scenes_named(o) => name == o,
        Some(o) => name.contains(o) && (!name.starts_with(SCALE) || o.contains(SCALE)),
    }
}

/// Whether some scene is called exactly `name`.
fn scenes_named(name: &str) -> bool {
    scenes().iter().any(|(n, _)| *n == name)
}

/// Run the benchmark scenes and print one line each (or, with `--json`, one JSON report), or with `--write-lammps` write the LAMMPS
/// twin of the one disc scene `--only` names.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    if let (Some(dir), Some(only)) = (&args.write_lammps, &args.only) {
        let mut picked = scenes()
            .into_iter()
            .filter(|(name, _)| selected(name, Some(only)));
        let (Some((name, build)), None) = (picked.next(), picked.next()) else {
            anyhow::bail!("--write-lammps needs --only to name exactly one scene");
        };
        return lammps::write(&build()?, name, dir);
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let busy = crate::cores::claimed_by_others(&crate::cores::claims_dir(), cores);
    if busy > 0 {
        tracing::warn!(
            "{busy} of the {cores} cores are held by polydem workers: these figures are not a \
             quiet machine's, and the thread speed-ups least of all"
        );
    }
    // The table prints each row as it is measured, the largest scenes taking minutes; JSON is
    // one document at the end.
    if !args.json {
        print_header();
    }
    let mut rows = Vec::new();
    for (name, build) in scenes() {
        if !selected(name, args.only.as_deref()) {
            continue;
        }
        let built = build()?;
        let isas = if args.isa.is_empty() {
            vec![InstructionSet::best()]
        } else {
            args.isa.clone()
        };
        let variants: Vec<_> = args
            .threads
            .iter()
            .flat_map(|&t| isas.iter().map(move |&isa| (t, isa)))
            .collect();
        let worlds = variant_worlds(built, &variants)?;
        let mut first: Option<f64> = None;
        for (at, (w, mut r)) in measure(name, worlds, args.steps).into_iter().enumerate() {
            let base = *first.get_or_insert(r.particle_steps_per_s);
            if variants.len() > 1 {
                r.speedup = Some(r.particle_steps_per_s / base);
            }
            if name.starts_with(SCALE) && at == 0 {
                let cost = checkpoint_cost(&w)?;
                r.checkpoint_bytes = Some(cost.bytes);
                r.checkpoint_write_s = Some(cost.write_s);
                r.checkpoint_read_s = Some(cost.read_s);
            }
            if !args.json {
                print_row(&r);
            }
            rows.push(r);
        }
    }
    if args.json {
        let report = Report {
            version: env!("CARGO_PKG_VERSION"),
            date: utc_now(),
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            steps: args.steps,
            scenes: rows,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(())
}

/// The table's header line.
fn print_header() {
    println!(
        "{:<30} {:>7} {:>3} {:>8} {:>9} {:>9} {:>12} {:>7}  {:>6} {:>6} {:>6} {:>6} {:>6} {:>7} {:>7} {:>9} {:>7} {:>7}",
        "scene",
        "N",
        "T",
        "isa",
        "pairs/N",
        "cont/N",
        "psteps/s",
        "speedup",
        "neigh%",
        "geom%",
        "force%",
        "integ%",
        "bound%",
        "check",
        "B/part",
        "ckpt MB",
        "write s",
        "read s"
    );
}

/// One world per (threads, instruction set) variant: copies of the built scene, the last
/// variant taking the original.
fn variant_worlds(built: World, variants: &[(u64, InstructionSet)]) -> anyhow::Result<Vec<World>> {
    let mut built = Some(built);
    let mut worlds = Vec::with_capacity(variants.len());
    for (at, &(threads, isa)) in variants.iter().enumerate() {
        let mut w = match (at + 1 == variants.len(), built.take()) {
            (true, Some(w)) => w,
            (_, Some(w)) => {
                let copy = w.clone();
                built = Some(w);
                copy
            }
            (_, None) => unreachable!("the scene is taken only by the last count"),
        };
        w.set_threads(usize::try_from(threads)?)?;
        w.set_instruction_set(isa)?;
        worlds.push(w);
    }
    Ok(worlds)
}

/// One row of the table, as soon as it is measured.
fn print_row(r: &Row) {
    println!(
        "{:<30} {:>7} {:>3} {:>8} {:>9.2} {:>9.2} {:>12.3e} {:>7}  {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>6.1} {:>7.2} {:>7} {:>9} {:>7} {:>7}",
        r.scene,
        r.n,
        r.threads,
        r.isa,
        r.pairs_per_particle,
        r.contacts_per_particle,
        r.particle_steps_per_s,
        r.speedup.map_or_else(|| "-".to_owned(), |x| format!("{x:.2}")),
        r.neighbors_pct,
        r.geometry_pct,
        r.force_pct,
        r.integration_pct,
        r.boundaries_pct,
        r.check_steps,
        r.bytes_per_particle
            .map_or_else(|| "-".to_owned(), |b| format!("{b:.0}")),
        r.checkpoint_bytes
            .map_or_else(|| "-".to_owned(), |b| format!("{:.1}", b as f64 / 1e6)),
        r.checkpoint_write_s
            .map_or_else(|| "-".to_owned(), |t| format!("{t:.3}")),
        r.checkpoint_read_s
            .map_or_else(|| "-".to_owned(), |t| format!("{t:.3}")),
    );
}

/// One scene's measurement: a row of the table, an element of `--json`'s `scenes`.
#[derive(Debug, serde::Serialize)]
struct Row {
    /// Scene name.
    scene: &'static str,
    /// Number of particles.
    n: usize,
    /// Threads the scene was stepped on.
    threads: usize,
    /// Instruction set of the step's hot loops (`baseline`, `avx2`).
    isa: &'static str,
    /// With several `--threads` counts or `--isa` sets: particle-steps per second over those of
    /// the first variant of the same scene.
    speedup: Option<f64>,
    /// Neighbour-list pairs per particle.
    pairs_per_particle: f64,
    /// Touching pairs (contacts) per particle.
    contacts_per_particle: f64,
    /// Particle-steps per second of the fastest block.
    particle_steps_per_s: f64,
    /// Share of the step time spent building the neighbour list, in percent.
    neighbors_pct: f64,
    /// Share in contact geometry (detection and overlap), in percent.
    geometry_pct: f64,
    /// Share in contact forces, in percent.
    force_pct: f64,
    /// Share in integration, in percent.
    integration_pct: f64,
    /// Share in boundaries, in percent.
    boundaries_pct: f64,
    /// Cost of one blow-up check, in steps.
    check_steps: f64,
    /// Heap bytes of the world per particle after the timed steps ([`World::memory`]: its
    /// arrays' capacities, the neighbour list and its rebuild buffers included), so that it
    /// does not depend on what the allocator kept from the scenes before.
    bytes_per_particle: Option<f64>,
    /// Scaling family only: size of the scene's checkpoint file, bytes.
    checkpoint_bytes: Option<u64>,
    /// Scaling family only: time to encode and write that checkpoint, seconds.
    checkpoint_write_s: Option<f64>,
    /// Scaling family only: time to read that checkpoint back, verify its checksum and decode
    /// the world, seconds (what a resume pays before its first step).
    checkpoint_read_s: Option<f64>,
}

/// What `--json` prints: the rows with what is needed to compare them across machines and
/// versions.
#[derive(Debug, serde::Serialize)]
struct Report {
    /// Version of polydem that measured.
    version: &'static str,
    /// When the measurement ended, UTC, ISO 8601.
    date: String,
    /// Cores available to the process (each row says the threads it ran on).
    cores: usize,
    /// Steps measured per scene (`--steps`).
    steps: u64,
    /// One row per selected scene.
    scenes: Vec<Row>,
}

/// Time `steps` steps of each world of `worlds` (one scene on each thread count, after a
/// warm-up), best of [`BLOCKS`] blocks, and break them down by stage. The worlds' blocks are
/// interleaved, so that load from other processes disturbs every count alike; the worlds stay
/// bitwise equal, so every count times the same steps.
fn measure(name: &'static str, mut worlds: Vec<World>, steps: u64) -> Vec<(World, Row)> {
    let block = (steps / BLOCKS).max(1);
    for w in worlds.iter_mut() {
        w.run(20);
    }
    // Best of several blocks: the machines are shared, and the fastest block is the one least
    // disturbed by other load.
    let mut best = vec![(f64::INFINITY, StageTimes::default()); worlds.len()];
    for _ in 0..BLOCKS {
        for (w, best) in worlds.iter_mut().zip(best.iter_mut()) {
            let mut t = StageTimes::default();
            let start = Instant::now();
            for _ in 0..block {
                w.step_profiled(Some(&mut t));
            }
            let wall = start.elapsed().as_secs_f64();
            if wall < best.0 {
                *best = (wall, t);
            }
        }
    }
    worlds
        .into_iter()
        .zip(best)
        .map(|(w, best)| breakdown(name, w, block, best))
        .collect()
}

/// The row of world `w` whose best block of `block` steps took `best` (wall seconds, stages).
fn breakdown(
    name: &'static str,
    mut w: World,
    block: u64,
    best: (f64, StageTimes),
) -> (World, Row) {
    let (wall, t) = best;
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
    let row = Row {
        scene: name,
        n: w.bodies().len(),
        threads: w.threads(),
        isa: w.instruction_set().name(),
        speedup: None,
        pairs_per_particle: w.neighbors().pairs.len() as f64 / n,
        contacts_per_particle: contacts as f64 / n,
        particle_steps_per_s: n * block as f64 / wall,
        neighbors_pct: pct(t.neighbors),
        geometry_pct: pct(geom.min(t.contacts)),
        force_pct: pct((t.contacts - geom).max(0.0)),
        integration_pct: pct(t.integration),
        boundaries_pct: pct(t.boundaries),
        check_steps: check * block as f64 / wall,
        bytes_per_particle: Some(w.memory().total() as f64 / n),
        checkpoint_bytes: None,
        checkpoint_write_s: None,
        checkpoint_read_s: None,
    };
    (w, row)
}

/// Size, write time (encoding included) and read-back time (checksum and decoding included) of
/// the checkpoint of `w` as a worker writes it (world only, no protocol or observers), in a
/// temporary folder removed afterwards; the world read back must encode to the same bytes.
fn checkpoint_cost(w: &World) -> anyhow::Result<CheckpointCost> {
    let dir = std::env::temp_dir().join(format!("polydem-bench-{}", std::process::id()));
    let start = Instant::now();
    let payload = crate::state_encoding::encode_world(w)?;
    let written = crate::checkpoint::write(&dir, w.step_count(), &payload)?;
    let write_s = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let saved = crate::checkpoint::read(&written.path)?;
    let read_s = start.elapsed().as_secs_f64();
    std::fs::remove_dir_all(&dir)?;
    anyhow::ensure!(
        crate::state_encoding::encode_world(&saved.world)? == payload,
        "{}: the checkpoint read back does not encode to the bytes written",
        written.path.display()
    );
    Ok(CheckpointCost {
        bytes: written.bytes,
        write_s,
        read_s,
    })
}

/// What a scene's checkpoint costs: its size, and the time to write it and to read it back.
struct CheckpointCost {
    bytes: u64,
    write_s: f64,
    read_s: f64,
}

/// The current time, UTC, as ISO 8601 to the second (the days-to-civil conversion of the
/// proleptic Gregorian calendar, so that no date crate is needed for one timestamp).
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}
