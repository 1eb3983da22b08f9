//! `kinetic_energy_peak`: the largest kinetic energy E_k (Eq. 6.1) reached at any step since the
//! previous sample. An avalanche lasting less than the output interval shows in it even when it
//! falls between two sampled steps (Sec. 5.3); its running maximum is carried through
//! checkpoints, so a resumed run reports the same peaks.

use super::Observer;
use crate::experiment::Protocol;
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::{decode_part, encode_part, StateError};
use polydem_engine::measure::kinetic_energy;
use polydem_engine::World;

/// The observer's name.
pub const NAME: &str = "kinetic_energy_peak";

/// Its entry in the registry: a `samples` column, no table of its own.
pub const REGISTRATION: super::Registration = super::Registration {
    name: NAME,
    make: KineticEnergyPeak::boxed,
    tables: &[],
};

/// Running maximum of E_k over the current output interval.
#[derive(Debug, Clone, Default)]
pub struct KineticEnergyPeak {
    /// Largest E_k since the last sample (J); `None` before the first step of an interval.
    peak: Option<f64>,
}

impl KineticEnergyPeak {
    /// A fresh observer.
    pub fn boxed() -> Box<dyn Observer> {
        Box::new(Self::default())
    }
}

impl Observer for KineticEnergyPeak {
    fn name(&self) -> &'static str {
        NAME
    }

    fn after_step(&mut self, world: &World, _protocol: &dyn Protocol) {
        let e = kinetic_energy(world).total();
        self.peak = Some(self.peak.map_or(e, |p| p.max(e)));
    }

    fn sample(&mut self, world: &World, row: &mut Sample) {
        let now = kinetic_energy(world).total();
        let peak = self.peak.take().map_or(now, |p| p.max(now));
        row.set(Quantity::KineticEnergyPeak, peak);
    }

    fn columns(&self) -> &'static [Quantity] {
        &[Quantity::KineticEnergyPeak]
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        encode_part(&self.peak)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        self.peak = decode_part(bytes)?;
        Ok(())
    }
}
