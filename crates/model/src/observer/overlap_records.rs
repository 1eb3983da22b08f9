//! `overlap_records`: the deepest overlap of the run so far, recorded each time it grows by
//! [`GROWTH`]. The overlap-area force of Eq. 2.10 holds particles apart only as deep as the
//! stiffness k_n allows; a soft material at constant volume (Chapter 5's cell) can drive one
//! pair into an overlap of a sizeable part of a particle, which `numerics.max_overlap_fraction`
//! then stops. These rows say when and where the deepest overlap grew: a query, not a scan of
//! the kept states.
//!
//! Evaluated at the samples, not after every step: the overlap of every contact costs as much
//! as a force evaluation, so a sample interval of n steps adds about 1/n of a step's cost.

use super::Observer;
use crate::experiment::Protocol;
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::{decode_part, encode_part, StateError};
use crate::table::{Cell, ObservedRow, TableSpec};
use polydem_engine::measure::health::{max_overlap, Contact};
use polydem_engine::World;

/// The observer's name.
pub const NAME: &str = "overlap_records";

/// A new record is written when the deepest overlap exceeds the last one written by this
/// factor: about 140 rows from 10⁻⁴ of a particle to one half.
pub const GROWTH: f64 = 1.0625;

/// `migrations/0014_overlap_records.sql`: one row per record, at the sample that found it.
pub const TABLE: TableSpec = TableSpec {
    name: "overlap_records",
    step: "step",
    columns: &["fraction", "body_i", "body_j", "wall"],
};

/// Its entry in the registry.
pub const REGISTRATION: super::Registration = super::Registration {
    name: NAME,
    make: OverlapRecords::boxed,
    tables: &[&TABLE],
};

/// The deepest overlap written so far, and the rows not yet drained.
#[derive(Debug, Clone, Default)]
pub struct OverlapRecords {
    /// The fraction of the last row written; `None` before the first.
    record: Option<f64>,
    pending: Vec<ObservedRow>,
}

impl OverlapRecords {
    /// A fresh observer.
    pub fn boxed() -> Box<dyn Observer> {
        Box::new(Self::default())
    }
}

/// The row of a record: a pair's two particles, or a particle and the wall it crosses.
fn row(step: u64, fraction: f64, contact: Contact) -> ObservedRow {
    let index = |k: usize| Cell::Integer(Some(k as u64));
    let (i, j, wall) = match contact {
        Contact::Pair { i, j } => (index(i), index(j), Cell::Integer(None)),
        Contact::Wall { body, wall } => (index(body), Cell::Integer(None), index(wall)),
    };
    TABLE.row(step, vec![Cell::Real(Some(fraction)), i, j, wall])
}

impl Observer for OverlapRecords {
    fn name(&self) -> &'static str {
        NAME
    }

    fn after_step(&mut self, _world: &World, _protocol: &dyn Protocol) {}

    fn sample(&mut self, world: &World, _row: &mut Sample) {
        let Some(deepest) = max_overlap(world) else {
            return;
        };
        if self.record.is_none_or(|r| deepest.fraction > r * GROWTH) {
            self.record = Some(deepest.fraction);
            self.pending
                .push(row(world.step_count(), deepest.fraction, deepest.contact));
        }
    }

    fn columns(&self) -> &'static [Quantity] {
        &[]
    }

    fn drain_rows(&mut self) -> Vec<ObservedRow> {
        std::mem::take(&mut self.pending)
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        encode_part(&self.record)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        self.record = decode_part(bytes)?;
        Ok(())
    }
}
