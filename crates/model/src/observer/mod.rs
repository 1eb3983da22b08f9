//! Stateful per-step observers: measurements that must look at every step, not only at the
//! sampled ones (a running peak, an event detector), and whose state is therefore part of the
//! checkpointed run state.
//!
//! An observer is one file here and one line in [`REGISTRY`]; a job switches it on by name in
//! `run.observers`. Its file declares what it writes: `samples` columns ([`Observer::columns`])
//! and tables of its own ([`TableSpec`], created by a migration), whose rows the worker, the
//! remote worker and the store carry as [`ObservedRow`]s without knowing the observer. The
//! avalanche detector has its own job section, `[avalanches]`, since it has settings.
//! Read-only: it takes `&World`, and the protocol for the experiment's own measures.

pub mod avalanches;
pub mod kinetic_energy_peak;
pub mod overlap_records;

use crate::experiment::Protocol;
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::StateError;
use crate::table::{ObservedRow, TableSpec};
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

    /// Rows of its own tables completed since the last call (after a step or a sample).
    fn drain_rows(&mut self) -> Vec<ObservedRow> {
        Vec::new()
    }

    /// Its state, encoded.
    fn save(&self) -> Result<Vec<u8>, StateError>;

    /// Take back a state written by [`Observer::save`].
    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError>;
}

/// Makes a fresh observer.
pub type Constructor = fn() -> Box<dyn Observer>;

/// An observer that jobs name in `run.observers`: its name, its constructor and the tables of
/// its own it writes to.
#[derive(Debug, Clone, Copy)]
pub struct Registration {
    /// Its name in job files and checkpoints.
    pub name: &'static str,
    /// A fresh one.
    pub make: Constructor,
    /// Its own tables (none: it writes `samples` columns only).
    pub tables: &'static [&'static TableSpec],
}

/// Every observer a job can name.
pub const REGISTRY: &[Registration] = &[
    kinetic_energy_peak::REGISTRATION,
    overlap_records::REGISTRATION,
];

/// Every observer table, the avalanche catalogue's included: the store inserts, discards and
/// forgets their rows by this list.
pub fn tables() -> impl Iterator<Item = &'static TableSpec> {
    REGISTRY
        .iter()
        .flat_map(|r| r.tables.iter().copied())
        .chain(std::iter::once(&avalanches::TABLE))
}

/// A fresh observer by name.
pub fn build(name: &str) -> Option<Box<dyn Observer>> {
    REGISTRY.iter().find(|r| r.name == name).map(|r| (r.make)())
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
                let known: Vec<&str> = REGISTRY.iter().map(|r| r.name).collect();
                format!("unknown observer {n:?}; known: {}", known.join(", "))
            })
        })
        .collect()
}
