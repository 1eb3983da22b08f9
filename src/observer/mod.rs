//! Stateful per-step observers: measurements that must look at every step, not only at the
//! sampled ones (a running peak, an event detector), and whose state is therefore part of the
//! checkpointed run state.
//!
//! An observer is one file here and one line in [`REGISTRY`]; a job switches it on by name in
//! `run.observers`. The avalanche detector has its own job section, `[avalanches]`, since it has
//! settings. Read-only: it takes `&World`, and the protocol for the experiment's own measures.

pub mod avalanches;
pub mod kinetic_energy_peak;

use crate::event::Avalanche;
use crate::experiment::Protocol;
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::StateError;
use polydem_engine::World;

/// A per-step observer.
pub trait Observer: Send {
    /// Its name in job files and checkpoints.
    fn name(&self) -> &'static str;

    /// After every step; `protocol` gives the experiment's strain, boundary forces and mean
    /// velocity profile.
    fn after_step(&mut self, world: &World, protocol: &dyn Protocol);

    /// At a sample: add its columns to `row` (and start its next interval).
    fn sample(&mut self, world: &World, row: &mut Sample);

    /// The `samples` columns it fills.
    fn columns(&self) -> &'static [Quantity];

    /// Events detected since the last call (the rows of `avalanches`).
    fn drain_events(&mut self) -> Vec<Avalanche> {
        Vec::new()
    }

    /// Its state, encoded.
    fn save(&self) -> Result<Vec<u8>, StateError>;

    /// Take back a state written by [`Observer::save`].
    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError>;
}

/// Makes a fresh observer.
pub type Constructor = fn() -> Box<dyn Observer>;

/// Name and constructor of every observer.
pub const REGISTRY: &[(&str, Constructor)] = &[(
    kinetic_energy_peak::NAME,
    kinetic_energy_peak::KineticEnergyPeak::boxed,
)];

/// A fresh observer by name.
pub fn build(name: &str) -> Option<Box<dyn Observer>> {
    REGISTRY
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, make)| make())
}

/// The observers a run is configured with: those named in `run.observers`, then the avalanche
/// detector when the job has an `[avalanches]` section.
pub fn configured(
    names: &[String],
    avalanches: Option<&avalanches::AvalancheConfig>,
) -> Result<Vec<Box<dyn Observer>>, String> {
    let mut out = build_all(names)?;
    if let Some(config) = avalanches {
        out.push(Box::new(avalanches::AvalancheObserver::new(config.clone())));
    }
    Ok(out)
}

/// Fresh observers for `names`; an unknown name is an error naming the known ones.
pub fn build_all(names: &[String]) -> Result<Vec<Box<dyn Observer>>, String> {
    names
        .iter()
        .map(|n| {
            build(n).ok_or_else(|| {
                let known: Vec<&str> = REGISTRY.iter().map(|(n, _)| *n).collect();
                format!("unknown observer {n:?}; known: {}", known.join(", "))
            })
        })
        .collect()
}
