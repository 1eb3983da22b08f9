//! What a job will cost before it runs: CPU time, memory per worker, checkpoint storage. The
//! rates are measured (see each constant) and deliberately rough: they decide whether to ask
//! before starting, not when a run will end (the progress view and `status` say that).

use super::{ExpandedRun, Job};
use polydem_engine::measure::Monitor;
use polydem_model::experiment::BuildContext;
use polydem_model::run_state::RunState;
use std::time::{Duration, Instant};

/// Particle-steps per second of one worker on a polygon packing (`polydem bench`, Gear, on a
/// 2-core Xeon: 1.3–1.7·10⁶).
pub const PARTICLE_STEPS_PER_SECOND: f64 = 1.5e6;
/// Checkpoint bytes per particle (140 520 B for the 256-particle slow-shear cell: bodies with
/// all derivatives and vertices, the pair list with its springs).
pub const CHECKPOINT_BYTES_PER_PARTICLE: f64 = 550.0;
/// Resident memory per particle of a worker (30.5 MB at 16 384 particles, 7.2 MB at 1 024).
pub const MEMORY_BYTES_PER_PARTICLE: f64 = 1_600.0;
/// Resident memory of a worker before its scene (runtime, database connections).
pub const MEMORY_BYTES_BASE: f64 = 6.0e6;
/// Checkpoint files kept per run (the newest and its fallback).
const CHECKPOINTS_KEPT: f64 = 2.0;

/// Above these a job asks before it starts.
pub const ASK_ABOVE_CPU_SECONDS: f64 = 24.0 * 3600.0;
/// Checkpoint storage of a whole job above which it asks (bytes).
pub const ASK_ABOVE_CHECKPOINT_BYTES: f64 = 10.0e9;

/// The cost of a job.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Runs of the job.
    pub runs: usize,
    /// Σ particles × steps over the runs.
    pub particle_steps: f64,
    /// CPU time of the whole job at [`PARTICLE_STEPS_PER_SECOND`] (s).
    pub cpu_seconds: f64,
    /// Resident memory of the largest run's worker (bytes).
    pub memory_per_worker: f64,
    /// Checkpoint storage of the whole job (bytes).
    pub checkpoint_bytes: f64,
}

/// Estimate a job.
pub fn estimate(job: &Job) -> Estimate {
    let mut e = Estimate {
        runs: job.runs.len(),
        particle_steps: 0.0,
        cpu_seconds: 0.0,
        memory_per_worker: 0.0,
        checkpoint_bytes: 0.0,
    };
    for r in &job.runs {
        let n = r.spec.scene.experiment().particles() as f64;
        e.particle_steps += n * r.total_steps as f64;
        e.memory_per_worker = e
            .memory_per_worker
            .max(MEMORY_BYTES_BASE + n * MEMORY_BYTES_PER_PARTICLE);
        e.checkpoint_bytes += CHECKPOINTS_KEPT * n * CHECKPOINT_BYTES_PER_PARTICLE;
    }
    e.cpu_seconds = e.particle_steps / PARTICLE_STEPS_PER_SECOND;
    e
}

impl Estimate {
    /// Why the job should be confirmed before it starts, if it should: CPU time, memory of
    /// `workers` workers against `memory_total` bytes of RAM, or checkpoint storage too large.
    pub fn concerns(&self, workers: usize, memory_total: Option<f64>) -> Vec<String> {
        let mut out = Vec::new();
        if self.cpu_seconds > ASK_ABOVE_CPU_SECONDS {
            out.push(format!(
                "about {} of CPU time",
                human_seconds(self.cpu_seconds)
            ));
        }
        let memory = self.memory_per_worker * workers.min(self.runs.max(1)) as f64;
        if let Some(total) = memory_total.filter(|&t| memory > 0.8 * t) {
            out.push(format!(
                "about {} of memory for {workers} worker(s), {} available",
                human_bytes(memory),
                human_bytes(total)
            ));
        }
        if self.checkpoint_bytes > ASK_ABOVE_CHECKPOINT_BYTES {
            out.push(format!(
                "about {} of checkpoints",
                human_bytes(self.checkpoint_bytes)
            ));
        }
        out
    }

    /// One line for the start of a job.
    pub fn describe(&self, workers: usize) -> String {
        let wall = self.cpu_seconds / workers.min(self.runs.max(1)).max(1) as f64;
        format!(
            "estimate: {:.2e} particle-steps ≈ {} of CPU, ≈ {} on {workers} worker(s); {} per worker, {} of checkpoints",
            self.particle_steps,
            human_seconds(self.cpu_seconds),
            human_seconds(wall),
            human_bytes(self.memory_per_worker),
            human_bytes(self.checkpoint_bytes)
        )
    }
}

/// A job is timed on its own scenes ([`wall_estimate`]) only when the fixed rate puts it above
/// this much CPU time (s): below it starting at once matters more than a better figure.
pub const CALIBRATE_ABOVE_CPU_SECONDS: f64 = 600.0;
/// Scenes larger than this are not built to be timed (building 10⁶ particles takes seconds
/// and gigabytes before the job has been confirmed); they take the timed scenes' mean rate.
const CALIBRATE_UP_TO_PARTICLES: usize = 100_000;
/// Steps a calibration runs before it starts its clock. The first 2000 steps of the Chapter 5
/// cell run at 0.6 of the speed of the next 26 000 (8700 against 13 500-14 500 steps/s):
/// first-touch page faults, cold caches, the first neighbour lists.
const WARM_UP_STEPS: u64 = 2_000;
/// Wall time a calibration's warm-up takes, at most.
const WARM_UP_TIME: Duration = Duration::from_millis(300);
/// Steps a calibration times, at most.
const CALIBRATION_STEPS: u64 = 5_000;
/// Wall time a calibration times, at most.
const CALIBRATION_TIME: Duration = Duration::from_millis(400);
/// Blocks the timed steps are cut into; their median is the calibration.
const BLOCKS: usize = 5;
/// Wall time all calibrations of a job may take; the scenes left over take the measured rate
/// per particle-step of the others.
const CALIBRATION_BUDGET: Duration = Duration::from_secs(6);

/// A run's speed measured on its own scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Steps timed.
    pub steps: u64,
    /// Particles of the scene.
    pub particles: usize,
    /// Wall seconds per step on one thread, the protocol, the observers, and the samples and
    /// health checks at the run's interval included (database commits are not).
    pub seconds_per_step: f64,
    /// Whether the scene was built from a prepared sample.
    pub prepared: bool,
}

/// Time a run's first steps on its own scene, as a worker steps it (protocol, observers,
/// health checks and samples) on one thread. A kind that must prepare a sample first
/// ([`polydem_model::experiment::Experiment::builds_quickly`]) is timed on its prepared
/// sample, which `ctx`'s store gives, or prepares now and keeps for the run itself (Sec. 4.2:
/// the run would prepare it anyway); without a store it is not timed (`None`), nor is a scene
/// of more than 10⁵ particles.
pub fn calibrate(run: &ExpandedRun, ctx: &BuildContext) -> Result<Option<Calibration>, String> {
    let experiment = run.spec.scene.experiment();
    if (!experiment.builds_quickly() && ctx.samples.is_none())
        || experiment.particles() > CALIBRATE_UP_TO_PARTICLES
    {
        return Ok(None);
    }
    let every = run.spec.sample_interval().map_err(|e| e.to_string())?;
    let mut health = Monitor::new(run.spec.run_health_limits(run.total_steps));
    let observers = run.spec.observers()?;
    let mut state = RunState::start(experiment, &run.spec.common(), ctx, observers)
        .map_err(|e| e.to_string())?;
    let mut step = |state: &mut RunState| {
        state.step();
        let step = state.world.step_count();
        if step % every == 0 {
            let _ = if Monitor::overlap_due(step, every) {
                health.check(&state.world)
            } else {
                health.check_without_overlap(&state.world)
            };
            let _ = state.sample();
        }
        let _ = state.drain_tables();
    };
    let warm = Instant::now();
    for _ in 0..WARM_UP_STEPS.min(run.total_steps) {
        step(&mut state);
        if warm.elapsed() >= WARM_UP_TIME {
            break;
        }
    }
    // The median of blocks: one block slowed by another process does not move it.
    let mut per_step = Vec::with_capacity(BLOCKS);
    let mut steps = 0;
    for _ in 0..BLOCKS {
        let clock = Instant::now();
        let mut n = 0;
        while n < CALIBRATION_STEPS / BLOCKS as u64
            && clock.elapsed() < CALIBRATION_TIME / BLOCKS as u32
        {
            step(&mut state);
            n += 1;
        }
        steps += n;
        per_step.push(clock.elapsed().as_secs_f64() / n.max(1) as f64);
    }
    per_step.sort_by(f64::total_cmp);
    Ok(Some(Calibration {
        steps,
        particles: state.world.bodies().len(),
        seconds_per_step: per_step[BLOCKS / 2],
        prepared: !experiment.builds_quickly(),
    }))
}

/// [`spec_speed_key`] of an expanded run.
fn speed_key(run: &ExpandedRun) -> String {
    spec_speed_key(&run.spec)
}

/// What decides a run's speed: its parameters without its length, seed and output files, so
/// that the runs of a sweep over seeds or strains share one calibration.
pub fn spec_speed_key(spec: &super::schema::RunSpec) -> String {
    let mut v = serde_json::to_value(spec).unwrap_or_default();
    if let Some(o) = v.as_object_mut() {
        o.remove("job");
        if let Some(scene) = o.get_mut("scene").and_then(|s| s.as_object_mut()) {
            scene.remove("seed");
        }
        if let Some(r) = o.get_mut("run").and_then(|s| s.as_object_mut()) {
            for k in [
                "steps",
                "time",
                "time_over_tc",
                "strain",
                "checkpoint_every",
                "checkpoint_minutes",
                "frames_every",
                "threads",
            ] {
                r.remove(k);
            }
        }
    }
    v.to_string()
}

/// A job's wall time from its runs' own measured speeds.
#[derive(Debug, Clone, PartialEq)]
pub struct WallEstimate {
    /// Each run's estimated wall time on one thread (s), in job order.
    pub per_run: Vec<f64>,
    /// Runs whose time comes from a calibration of their own scene (or one with the same
    /// parameters but seed and length).
    pub measured: usize,
    /// Distinct scenes timed.
    pub calibrations: usize,
    /// The measured particle-steps per second, slowest and fastest scene.
    pub rates: Option<(f64, f64)>,
    /// Distinct scenes timed on a prepared sample ([`calibrate`]).
    pub prepared: usize,
    /// Runs whose time comes from attempts this database recorded of runs with the same
    /// parameters but seed and length, rather than from a calibration.
    pub from_history: usize,
}

/// Steps per second this machine recorded for runs like `run`: total steps over total wall
/// time of the recorded attempts of runs with its [`spec_speed_key`] (`history`: parameters JSON,
/// steps, wall seconds, as [`crate::store::Store::measured_speeds`] reads them). Attempts
/// shorter than a minute are left out: their start-up is a large part of them.
fn recorded_speed(run: &ExpandedRun, history: &[(String, f64, f64)]) -> Option<f64> {
    let key = speed_key(run);
    let (steps, wall) = history
        .iter()
        .filter(|(k, _, wall)| *k == key && *wall >= 60.0)
        .fold((0.0, 0.0), |(s, w), (_, steps, wall)| (s + steps, w + wall));
    (wall > 0.0).then(|| steps / wall)
}

/// [`crate::store::Store::measured_speeds`] keyed by [`spec_speed_key`] (rows whose
/// parameters no longer parse are left out).
pub fn history_by_key(rows: &[(String, u64, f64)]) -> Vec<(String, f64, f64)> {
    rows.iter()
        .filter_map(|(params, steps, wall)| {
            let spec: super::schema::RunSpec = serde_json::from_str(params).ok()?;
            Some((spec_speed_key(&spec), *steps as f64, *wall))
        })
        .collect()
}

/// Time each distinct scene of `job` ([`calibrate`], [`spec_speed_key`]) within a budget of a few
/// seconds and give every run its wall time at its scene's speed; runs left untimed (past the
/// budget, which a first preparation may use up alone, or kinds that prepare first when `ctx`
/// has no store of samples) take the mean measured rate per particle-step, or
/// [`PARTICLE_STEPS_PER_SECOND`] when nothing was measured.
pub fn wall_estimate(
    job: &Job,
    history: &[(String, f64, f64)],
    ctx: &BuildContext,
) -> Result<WallEstimate, String> {
    let started = Instant::now();
    let mut timed: std::collections::BTreeMap<String, Option<Calibration>> = Default::default();
    for run in &job.runs {
        let key = speed_key(run);
        if timed.contains_key(&key)
            || recorded_speed(run, history).is_some()
            || started.elapsed() >= CALIBRATION_BUDGET
        {
            continue;
        }
        timed.insert(key, calibrate(run, ctx)?);
    }
    let rate = |c: &Calibration| c.particles as f64 / c.seconds_per_step;
    let measured_rates: Vec<f64> = timed.values().flatten().map(rate).collect();
    let fallback = if measured_rates.is_empty() {
        PARTICLE_STEPS_PER_SECOND
    } else {
        measured_rates.iter().sum::<f64>() / measured_rates.len() as f64
    };
    let (mut measured, mut from_history) = (0, 0);
    let per_run = job
        .runs
        .iter()
        .map(
            |run| match (recorded_speed(run, history), timed.get(&speed_key(run))) {
                (Some(steps_per_s), _) => {
                    from_history += 1;
                    run.total_steps as f64 / steps_per_s
                }
                (None, Some(Some(c))) => {
                    measured += 1;
                    c.seconds_per_step * run.total_steps as f64
                }
                _ => {
                    run.spec.scene.experiment().particles() as f64 * run.total_steps as f64
                        / fallback
                }
            },
        )
        .collect();
    let rates = measured_rates
        .iter()
        .fold(None, |acc: Option<(f64, f64)>, &r| {
            Some(acc.map_or((r, r), |(lo, hi)| (lo.min(r), hi.max(r))))
        });
    Ok(WallEstimate {
        per_run,
        measured,
        calibrations: measured_rates.len(),
        rates,
        prepared: timed.values().flatten().filter(|c| c.prepared).count(),
        from_history,
    })
}

impl WallEstimate {
    /// The wall time of the runs on `workers` workers of one thread each, taken in job order
    /// by whichever worker is free first, as the scheduler does.
    pub fn makespan(&self, workers: usize) -> f64 {
        let mut free = vec![0.0_f64; workers.max(1)];
        for &t in &self.per_run {
            let (k, _) = free
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(b.1))
                .unwrap_or((0, &0.0));
            free[k] += t;
        }
        free.iter().copied().fold(0.0, f64::max)
    }

    /// One line for the start of a job: here on `workers` workers, and on a batch allocation
    /// of one node per run (the longest run).
    pub fn describe(&self, workers: usize) -> String {
        let longest = self.per_run.iter().copied().fold(0.0, f64::max);
        let mut parts = Vec::new();
        if self.from_history > 0 {
            parts.push(format!(
                "{} at the speed this database recorded for runs like them",
                self.from_history
            ));
        }
        if let Some((lo, hi)) = self.rates {
            let rates = if (hi - lo) <= 0.005 * hi {
                format!("{lo:.3e}")
            } else {
                format!("{lo:.3e} … {hi:.3e}")
            };
            let prepared = match self.prepared {
                0 => String::new(),
                k => format!(" ({k} of them on its prepared sample, kept for the runs)"),
            };
            parts.push(format!(
                "{} timed on {} of the job's scenes{prepared} at {rates} particle-steps/s on one thread",
                self.measured, self.calibrations
            ));
        }
        let rest = self.per_run.len() - self.from_history - self.measured;
        if rest > 0 {
            parts.push(format!(
                "{rest} at {} particle-steps/s",
                if self.rates.is_some() {
                    "the timed scenes' mean"
                } else {
                    "the default 1.5e6"
                }
            ));
        }
        format!(
            "wall time (of {} run(s): {}): ≈ {} here on {workers} worker(s), ≈ {} with one Slurm node per run (the longest run)",
            self.per_run.len(),
            parts.join(", "),
            human_seconds(self.makespan(workers)),
            human_seconds(longest),
        )
    }
}

/// `42 s`, `12 min`, `3.5 h`, `2.1 d`.
pub fn human_seconds(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else if s < 172_800.0 {
        format!("{:.1} h", s / 3600.0)
    } else {
        format!("{:.1} d", s / 86_400.0)
    }
}

/// `512 kB`, `3.4 MB`, `12.0 GB`.
pub fn human_bytes(b: f64) -> String {
    if b < 1e6 {
        format!("{:.0} kB", b / 1e3)
    } else if b < 1e9 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} GB", b / 1e9)
    }
}

/// Total RAM of this machine (bytes), from `/proc/meminfo`.
pub fn memory_total() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(nx: usize, steps: u64) -> Job {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../jobs/smoke-sweep.toml"
        ))
        .expect("smoke job")
        .replace("nx = 16", &format!("nx = {nx}"))
        .replace("steps = 6000", &format!("steps = {steps}"));
        super::super::parse(std::path::Path::new("smoke.toml"), &text).expect("job")
    }

    #[test]
    fn runs_that_differ_only_in_seed_or_length_share_a_calibration() {
        let text = |extra: &str| {
            std::fs::read_to_string(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../jobs/smoke-sweep.toml"
            ))
            .expect("smoke job")
            .replace("steps = 6000", "steps = 3000")
            .replace("[sweep]\nmaterial.mu = [0.5, 5.0]", extra)
        };
        let parse = |t: &str| super::super::parse(std::path::Path::new("s.toml"), t).expect("job");
        let seeds = parse(&text("[sweep]\nscene.seed = [1, 2]"));
        assert_eq!(speed_key(&seeds.runs[0]), speed_key(&seeds.runs[1]));
        let lambdas = parse(&text("[sweep]\nscene.lambda = [1.0, 2.3]"));
        assert_ne!(speed_key(&lambdas.runs[0]), speed_key(&lambdas.runs[1]));

        let w = wall_estimate(&seeds, &[], &BuildContext::default()).expect("timed");
        assert_eq!((w.calibrations, w.measured), (1, 2), "{w:?}");
        assert_eq!(w.per_run[0], w.per_run[1], "one calibration for both");
        let (lo, hi) = w.rates.expect("a rate");
        assert!(lo == hi && lo > 1e4, "{w:?}");
        // 256 particles × 3000 steps at the measured rate.
        assert!((w.per_run[0] - 256.0 * 3000.0 / lo).abs() < 1e-9 * w.per_run[0]);
        assert!((w.makespan(1) - 2.0 * w.per_run[0]).abs() < 1e-12);
        assert_eq!(w.makespan(2), w.per_run[0]);
        assert!(
            w.describe(2)
                .contains("(of 2 run(s): 2 timed on 1 of the job's scenes at"),
            "{}",
            w.describe(2)
        );
        // A database that ran a run like them (another seed, another length) for 2 minutes at
        // 1000 steps/s: both take that speed, and nothing is timed.
        let history = vec![(speed_key(&lambdas.runs[0]), 120_000.0, 120.0)];
        let w = wall_estimate(&seeds, &history, &BuildContext::default()).expect("from history");
        assert_eq!(
            (w.from_history, w.measured, w.calibrations),
            (2, 0, 0),
            "{w:?}"
        );
        assert_eq!(w.per_run, vec![3.0, 3.0]);
        assert!(w
            .describe(1)
            .contains("(of 2 run(s): 2 at the speed this database recorded"));
        // Attempts shorter than a minute do not count.
        let short = vec![(speed_key(&seeds.runs[0]), 1000.0, 1.0)];
        assert_eq!(
            wall_estimate(&seeds, &short, &BuildContext::default())
                .expect("timed")
                .from_history,
            0
        );
    }

    /// A kind that prepares a sample first is timed on it when the database's store of samples
    /// is given: prepared once, kept there for the run (and for the next estimate, which reads
    /// it instead of preparing again), and not timed at all without a store.
    #[test]
    fn a_kind_that_prepares_is_timed_on_its_prepared_sample() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../jobs/shape-shear-cell-small.toml"
        ))
        .expect("shear cell job")
        .replace("nx = 24", "nx = 8")
        .replace("ny = 8", "ny = 4");
        let mut job = super::super::parse(std::path::Path::new("s.toml"), &text).expect("job");
        job.runs.truncate(1);
        let untimed = wall_estimate(&job, &[], &BuildContext::default()).expect("estimate");
        assert_eq!((untimed.measured, untimed.calibrations), (0, 0));
        assert!(untimed.describe(1).contains("the default 1.5e6"));

        let dir = tempfile::tempdir().expect("tempdir");
        let store = crate::prepared::PreparedSamples::of_database(&dir.path().join("p.db"));
        let ctx = BuildContext {
            samples: Some(std::sync::Arc::new(store.clone())),
        };
        let w = wall_estimate(&job, &[], &ctx).expect("estimate");
        assert_eq!((w.measured, w.calibrations, w.prepared), (1, 1, 1), "{w:?}");
        let (rate, _) = w.rates.expect("a rate");
        assert!(
            (w.per_run[0] - 32.0 * job.runs[0].total_steps as f64 / rate).abs()
                < 1e-9 * w.per_run[0]
        );
        assert!(
            w.describe(1)
                .contains("1 of them on its prepared sample, kept for the runs"),
            "{}",
            w.describe(1)
        );
        let kept: Vec<_> = std::fs::read_dir(store.root())
            .expect("the store holds the sample")
            .flatten()
            .collect();
        assert_eq!(kept.len(), 1, "one prepared sample");
        assert!(kept[0].path().join("prepare.json").exists());
    }

    #[test]
    fn small_jobs_pass_and_large_ones_ask() {
        let small = estimate(&job(16, 6000));
        assert_eq!(small.runs, 2);
        assert_eq!(small.particle_steps, 2.0 * 256.0 * 6000.0);
        assert!(small.concerns(2, Some(24e9)).is_empty());
        // 100 000 × 16 cells, 10⁶ steps: 3.2·10¹² particle-steps, weeks of CPU.
        let big = estimate(&job(100_000, 1_000_000));
        let why = big.concerns(2, Some(24e9));
        assert!(why.iter().any(|w| w.contains("CPU")), "{why:?}");
        assert!(big.memory_per_worker > 2.5e9);
        assert!(estimate(&job(100_000, 10))
            .concerns(2, Some(4e9))
            .iter()
            .any(|w| w.contains("memory")));
    }
}
