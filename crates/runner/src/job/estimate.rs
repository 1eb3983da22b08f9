//! What a job will cost before it runs: CPU time, memory per worker, checkpoint storage. The
//! rates are measured (see each constant) and deliberately rough: they decide whether to ask
//! before starting, not when a run will end (the progress view and `status` say that).

use super::Job;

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
