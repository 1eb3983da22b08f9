//! The state of one run: the engine's world, the experiment's protocol and every observer,
//! checkpointed as one versioned payload in which each part serialises itself.
//!
//! The encoding is bincode (fixed-width integers, as the engine's snapshots) of [`Saved`]: the
//! whole world (every body with all integrator derivatives, the sorted pair list with every
//! tangential spring, walls, blocks, step), then the protocol's bytes, then each observer's name
//! and bytes. A new protocol or observer never edits this file: it writes its own state through
//! [`Protocol::save`] / [`Observer::save`].

use crate::experiment::{BuildContext, BuildError, Common, Experiment, Protocol};
use crate::observer::Observer;
use crate::quantity::Sample;
use crate::table::Tables;
use polydem_engine::world::StageTimes;
use polydem_engine::World;
use std::time::Instant;

use crate::state_encoding::SavedRef;
pub use crate::state_encoding::{decode_part, encode_part, encode_world, Saved, StateError};

/// Wall-clock seconds of the parts of [`RunState::step_timed`] steps, summed.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepTimes {
    /// Steps timed.
    pub steps: u64,
    /// The engine's stages.
    pub world: StageTimes,
    /// The protocol's controls before and its bookkeeping after each step.
    pub protocol: f64,
    /// The observers' look after each step.
    pub observers: f64,
}

impl StepTimes {
    /// Seconds of all parts.
    pub fn total(&self) -> f64 {
        let w = &self.world;
        w.integration + w.neighbors + w.contacts + w.boundaries + self.protocol + self.observers
    }
}

/// A run in memory: what one step reads and writes.
pub struct RunState {
    /// The engine state.
    pub world: World,
    protocol: Box<dyn Protocol>,
    observers: Vec<Box<dyn Observer>>,
}

impl RunState {
    /// The state at step 0: the experiment's world, a fresh protocol, the run's fresh
    /// observers.
    pub fn start(
        experiment: &dyn Experiment,
        common: &Common,
        ctx: &BuildContext,
        observers: Vec<Box<dyn Observer>>,
    ) -> Result<Self, BuildError> {
        let world = experiment.build(common, ctx)?;
        Ok(Self {
            world,
            protocol: experiment.protocol(),
            observers,
        })
    }

    /// Put a saved state back together with the run's experiment and its fresh observers (the
    /// same ones, in the same order, as the saved state holds).
    pub fn restore(
        saved: Saved,
        experiment: &dyn Experiment,
        mut observers: Vec<Box<dyn Observer>>,
    ) -> Result<Self, StateError> {
        let names: Vec<&str> = saved.observers.iter().map(|(n, _)| n.as_str()).collect();
        let configured: Vec<&str> = observers.iter().map(|o| o.name()).collect();
        if names != configured {
            return Err(StateError::Observers {
                saved: names.join(", "),
                configured: configured.join(", "),
            });
        }
        let mut protocol = experiment.protocol();
        protocol.restore(&saved.protocol)?;
        for (o, (_, bytes)) in observers.iter_mut().zip(&saved.observers) {
            o.restore(bytes)?;
        }
        Ok(Self {
            world: saved.world,
            protocol,
            observers,
        })
    }

    /// Encode the whole state (the checkpoint payload).
    pub fn save(&self) -> Result<Vec<u8>, StateError> {
        let observers = self
            .observers
            .iter()
            .map(|o| Ok((o.name().to_string(), o.save()?)))
            .collect::<Result<_, StateError>>()?;
        encode_part(&SavedRef {
            world: &self.world,
            protocol: self.protocol.save()?,
            observers,
        })
    }

    /// One step: the protocol sets its controls, the engine steps, the observers look.
    pub fn step(&mut self) {
        self.protocol.before_step(&mut self.world);
        self.world.step();
        self.protocol.after_step(&self.world);
        for o in &mut self.observers {
            o.after_step(&self.world, self.protocol.as_ref());
        }
    }

    /// [`RunState::step`], adding the wall-clock time of its parts to `times`: the same state
    /// changes, so a profiled step is bitwise the step it times.
    pub fn step_timed(&mut self, times: &mut StepTimes) {
        let t0 = Instant::now();
        self.protocol.before_step(&mut self.world);
        let t1 = Instant::now();
        self.world.step_profiled(Some(&mut times.world));
        let t2 = Instant::now();
        self.protocol.after_step(&self.world);
        let t3 = Instant::now();
        for o in &mut self.observers {
            o.after_step(&self.world, self.protocol.as_ref());
        }
        let t4 = Instant::now();
        times.protocol += ((t1 - t0) + (t3 - t2)).as_secs_f64();
        times.observers += (t4 - t3).as_secs_f64();
        times.steps += 1;
    }

    /// The snapshot rows the protocol took and the rows the observers completed since the
    /// last call (after steps and samples alike).
    pub fn drain_tables(&mut self) -> Tables {
        let mut tables = self.protocol.drain_tables();
        for o in &mut self.observers {
            tables.observed.extend(o.drain_rows());
        }
        tables
    }

    /// The experiment's strain measure now, if it has one.
    pub fn strain(&self) -> Option<f64> {
        self.protocol.strain(&self.world)
    }

    /// Whether the experiment has reached its own end.
    pub fn finished(&self) -> bool {
        self.protocol.finished(&self.world)
    }

    /// The row measured now: the protocol's columns and the observers'.
    pub fn sample(&mut self) -> Sample {
        let mut row = self.protocol.sample(&self.world);
        for o in &mut self.observers {
            o.sample(&self.world, &mut row);
        }
        row
    }
}
