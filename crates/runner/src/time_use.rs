//! Where an attempt's wall time goes: the step (split into the engine's stages, the protocol and
//! the observers) against sampling, health checks, checkpoint files and database commits.
//!
//! The work around the steps is rare and timed whenever it runs. The step itself is too short
//! to time every time at no cost, so one step in [`PROFILE_EVERY`] is timed part by part
//! ([`RunState::step_timed`], bitwise the same step) and the time left once everything else is
//! counted is split in the proportions those steps measured. A worker records the result with
//! each commit (`attempts.time_use`) and logs it when the attempt ends.

use polydem_model::run_state::{RunState, StepTimes};
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// One step in this many is timed part by part: at ~25 ns a clock reading, a few per
/// thousand of a 256-particle step, and over a run of 10⁶ steps some 15 000 samples.
pub const PROFILE_EVERY: u64 = 64;

/// The running account of one attempt.
#[derive(Debug)]
pub struct TimeUse {
    started: Instant,
    steps: u64,
    profiled: StepTimes,
    sampling: Duration,
    health: Duration,
    checkpoint_files: Duration,
    commits: Duration,
}

/// What a clock around one activity adds to.
#[derive(Debug, Clone, Copy)]
pub enum Activity {
    /// Measuring a sample row.
    Sampling,
    /// The health check, the Δt check included.
    Health,
    /// Encoding the run state and writing its checkpoint file.
    CheckpointFiles,
    /// Database transactions: samples, tables and the checkpoint row, heartbeats, pruning.
    Commits,
}

impl TimeUse {
    /// An account starting now.
    pub fn start() -> Self {
        Self {
            started: Instant::now(),
            steps: 0,
            profiled: StepTimes::default(),
            sampling: Duration::ZERO,
            health: Duration::ZERO,
            checkpoint_files: Duration::ZERO,
            commits: Duration::ZERO,
        }
    }

    /// Step `state` once, timing it part by part when `step` (the step about to be taken)
    /// is a multiple of [`PROFILE_EVERY`].
    pub fn step(&mut self, state: &mut RunState) {
        if state.world.step_count() % PROFILE_EVERY == 0 {
            state.step_timed(&mut self.profiled);
        } else {
            state.step();
        }
        self.steps += 1;
    }

    /// Run `f`, adding its wall time to `activity`.
    pub fn time<T>(&mut self, activity: Activity, f: impl FnOnce() -> T) -> T {
        let clock = Instant::now();
        let out = f();
        let spent = clock.elapsed();
        *match activity {
            Activity::Sampling => &mut self.sampling,
            Activity::Health => &mut self.health,
            Activity::CheckpointFiles => &mut self.checkpoint_files,
            Activity::Commits => &mut self.commits,
        } += spent;
        out
    }

    /// The account so far.
    pub fn report(&self) -> TimeReport {
        let wall = self.started.elapsed().as_secs_f64();
        let around = [
            self.sampling,
            self.health,
            self.checkpoint_files,
            self.commits,
        ]
        .iter()
        .map(Duration::as_secs_f64)
        .sum::<f64>();
        let stepping = (wall - around).max(0.0);
        let p = &self.profiled;
        let total = p.total();
        let part = |x: f64| {
            if total > 0.0 {
                stepping * x / total
            } else {
                0.0
            }
        };
        let share = |x: f64| if wall > 0.0 { x / wall } else { 0.0 };
        TimeReport {
            wall_seconds: wall,
            steps: self.steps,
            profiled_steps: p.steps,
            contacts: share(part(p.world.contacts)),
            neighbors: share(part(p.world.neighbors)),
            integration: share(part(p.world.integration)),
            boundaries: share(part(p.world.boundaries)),
            protocol: share(part(p.protocol)),
            observers: share(part(p.observers)),
            loop_overhead: share(if total > 0.0 { 0.0 } else { stepping }),
            sampling: share(self.sampling.as_secs_f64()),
            health: share(self.health.as_secs_f64()),
            checkpoint_files: share(self.checkpoint_files.as_secs_f64()),
            commits: share(self.commits.as_secs_f64()),
        }
    }
}

/// An attempt's wall time and the share of it each activity took (fractions of
/// `wall_seconds`, summing to 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeReport {
    /// Wall time of the attempt's step loop so far (s).
    pub wall_seconds: f64,
    /// Steps taken.
    pub steps: u64,
    /// Steps timed part by part.
    pub profiled_steps: u64,
    /// Contact geometry and forces (vertex transform included).
    pub contacts: f64,
    /// Verlet-list checks and rebuilds.
    pub neighbors: f64,
    /// Predictor and corrector.
    pub integration: f64,
    /// Walls, driven blocks, loads, background damping.
    pub boundaries: f64,
    /// The experiment's controls and bookkeeping around each step.
    pub protocol: f64,
    /// The observers (e.g. the avalanche detector) after each step.
    pub observers: f64,
    /// Stepping not split into parts (before the first timed step).
    pub loop_overhead: f64,
    /// Measuring sample rows.
    pub sampling: f64,
    /// Health checks, the Δt check included.
    pub health: f64,
    /// Encoding the state and writing checkpoint files.
    pub checkpoint_files: f64,
    /// Database transactions.
    pub commits: f64,
}

impl TimeReport {
    /// The step's engine part: contacts, neighbours, integration and boundaries.
    pub fn engine(&self) -> f64 {
        self.contacts + self.neighbors + self.integration + self.boundaries
    }

    /// Everything that is not the engine's step: the protocol, observers, samples, checks,
    /// checkpoints and commits.
    pub fn around_the_engine(&self) -> f64 {
        1.0 - self.engine() - self.loop_overhead
    }
}

impl std::fmt::Display for TimeReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let pc = |x: f64| 100.0 * x;
        write!(
            f,
            "{:.1} s over {} steps: engine {:.1} % (contacts {:.1}, neighbours {:.1}, integration {:.1}, boundaries {:.1}), protocol {:.1} %, observers {:.1} %, samples {:.1} %, health {:.1} %, checkpoint files {:.1} %, commits {:.1} %",
            self.wall_seconds,
            self.steps,
            pc(self.engine()),
            pc(self.contacts),
            pc(self.neighbors),
            pc(self.integration),
            pc(self.boundaries),
            pc(self.protocol),
            pc(self.observers),
            pc(self.sampling),
            pc(self.health),
            pc(self.checkpoint_files),
            pc(self.commits)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shares_add_up_to_the_wall_time() {
        let mut t = TimeUse::start();
        t.time(Activity::Sampling, || {
            std::thread::sleep(Duration::from_millis(30))
        });
        t.time(Activity::Commits, || {
            std::thread::sleep(Duration::from_millis(10))
        });
        std::thread::sleep(Duration::from_millis(20));
        let r = t.report();
        // No step was timed: what is not sampling or commits is loop overhead.
        assert_eq!(r.engine(), 0.0);
        let sum = r.loop_overhead + r.sampling + r.commits + r.health + r.checkpoint_files;
        assert!((sum - 1.0).abs() < 1e-12, "{r:?}");
        assert!(
            r.sampling > 2.0 * r.commits && r.loop_overhead > 0.0,
            "{r:?}"
        );
        assert!(r.wall_seconds >= 0.06, "{r:?}");
        assert!(r.to_string().contains("samples"), "{r}");
    }
}
