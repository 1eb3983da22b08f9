//! Rows of the snapshot tables `profiles` and `distributions`: what an experiment measures at
//! chosen strains rather than at every sample (per-layer rotation profiles, rotation PDFs, polar
//! distributions of contact directions and particle orientations; thesis Sec. 3.2, 4.3.3–4.3.4);
//! and of `envelope`, the maxima of E_k of a relaxation (Eq. 6.2), taken when they occur; and
//! the rows observers write to tables of their own ([`ObservedRow`], declared by a
//! [`TableSpec`]), which the worker, the remote worker and the store carry without knowing the
//! observer. Written by the worker in the same transaction as the checkpoint that follows them, like
//! samples and avalanches, so a kill and a resume neither lose nor repeat one.

use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// One layer of a profile along the sample height.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileRow {
    /// Step of the snapshot.
    pub step: u64,
    /// The experiment's strain at the snapshot.
    pub strain: Option<f64>,
    /// What is profiled, e.g. `rotation_mean`.
    pub name: Cow<'static, str>,
    /// Layer index from the bottom.
    pub bin: u32,
    /// Layer centre height y (m).
    pub position: f64,
    /// The layer's mean; `None` for an empty layer.
    pub value: Option<f64>,
    /// Particles in the layer.
    pub count: u64,
}

/// One bin of a distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DistributionRow {
    /// Step of the snapshot.
    pub step: u64,
    /// The experiment's strain at the snapshot.
    pub strain: Option<f64>,
    /// What is distributed, e.g. `rotation_pdf`.
    pub name: Cow<'static, str>,
    /// Bin index.
    pub bin: u32,
    /// Lower bin edge.
    pub lo: f64,
    /// Upper bin edge.
    pub hi: f64,
    /// Probability density: count / (total · width).
    pub value: f64,
    /// Entries in the bin.
    pub count: u64,
}

/// A local maximum of the kinetic energy, refined between steps (the envelope of Eq. 6.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvelopeRow {
    /// The step nearest the maximum.
    pub step: u64,
    /// Time of the maximum (s).
    pub time: f64,
    /// E_k at the maximum (J).
    pub kinetic_energy: f64,
}

/// An observer's own output table: its name, the column holding the step a row is complete at
/// (the step that orders it before or after a checkpoint), and its other columns. Declared in
/// the observer's file; the table itself is created by a migration.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TableSpec {
    /// The table's name.
    pub name: &'static str,
    /// The column of [`ObservedRow::step`].
    pub step: &'static str,
    /// The other columns, in the order of [`ObservedRow::cells`].
    pub columns: &'static [&'static str],
}

impl TableSpec {
    /// A row of this table complete at `step`; `cells` in the order of [`TableSpec::columns`].
    pub fn row(&'static self, step: u64, cells: Vec<Cell>) -> ObservedRow {
        debug_assert_eq!(cells.len(), self.columns.len(), "{}", self.name);
        ObservedRow {
            table: Cow::Borrowed(self.name),
            step,
            cells,
        }
    }
}

/// One value of an [`ObservedRow`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Cell {
    /// An integer column (a step, a particle index); `None` is NULL.
    Integer(Option<u64>),
    /// A real column; `None` is NULL.
    Real(Option<f64>),
}

/// One row of an observer's table ([`TableSpec`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservedRow {
    /// The table's name.
    pub table: Cow<'static, str>,
    /// The value of the table's step column: the step the row is complete at.
    pub step: u64,
    /// The other columns' values, in the order of the table's [`TableSpec::columns`].
    pub cells: Vec<Cell>,
}

/// Snapshot and observer rows waiting for the next checkpoint.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Tables {
    /// `profiles` rows.
    pub profiles: Vec<ProfileRow>,
    /// `distributions` rows.
    pub distributions: Vec<DistributionRow>,
    /// `envelope` rows.
    pub envelope: Vec<EnvelopeRow>,
    /// Rows of the observers' own tables, in the order they were taken.
    #[serde(default)]
    pub observed: Vec<ObservedRow>,
}

impl Tables {
    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.profiles.is_empty()
            && self.distributions.is_empty()
            && self.envelope.is_empty()
            && self.observed.is_empty()
    }

    /// Move `other`'s rows to the end of these.
    pub fn append(&mut self, other: &mut Tables) {
        self.profiles.append(&mut other.profiles);
        self.distributions.append(&mut other.distributions);
        self.envelope.append(&mut other.envelope);
        self.observed.append(&mut other.observed);
    }

    /// Forget every row.
    pub fn clear(&mut self) {
        self.profiles.clear();
        self.distributions.clear();
        self.envelope.clear();
        self.observed.clear();
    }

    /// Keep only the rows complete after `step` (all for `None`): the rows a catalogue whose
    /// newest checkpoint is at `step` does not hold yet.
    pub fn retain_after(&mut self, step: Option<u64>) {
        let fresh = |s: u64| step.is_none_or(|n| s > n);
        self.profiles.retain(|r| fresh(r.step));
        self.distributions.retain(|r| fresh(r.step));
        self.envelope.retain(|r| fresh(r.step));
        self.observed.retain(|r| fresh(r.step));
    }

    /// The last step any row belongs to.
    pub fn last_step(&self) -> Option<u64> {
        let p = self.profiles.iter().map(|r| r.step);
        let d = self.distributions.iter().map(|r| r.step);
        let e = self.envelope.iter().map(|r| r.step);
        let o = self.observed.iter().map(|r| r.step);
        p.chain(d).chain(e).chain(o).max()
    }
}

/// A normalised histogram of `values` over `bins` equal bins on [lo, hi) as rows named `name`
/// (values outside the range are dropped; densities integrate to 1 over the kept entries).
pub fn histogram(
    name: &'static str,
    step: u64,
    strain: Option<f64>,
    values: impl Iterator<Item = f64>,
    (lo, hi, bins): (f64, f64, u32),
) -> Vec<DistributionRow> {
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0u64; bins as usize];
    for v in values {
        if v >= lo && v < hi {
            let b = (((v - lo) / width) as usize).min(bins as usize - 1);
            counts[b] += 1;
        }
    }
    let total: u64 = counts.iter().sum();
    counts
        .iter()
        .enumerate()
        .map(|(b, &count)| DistributionRow {
            step,
            strain,
            name: Cow::Borrowed(name),
            bin: b as u32,
            lo: lo + b as f64 * width,
            hi: lo + (b + 1) as f64 * width,
            value: if total == 0 {
                0.0
            } else {
                count as f64 / (total as f64 * width)
            },
            count,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_histogram_is_a_density() {
        let rows = histogram(
            "x",
            7,
            Some(0.5),
            [0.1, 0.2, 0.6, 0.9, 1.5, -0.1].into_iter(),
            (0.0, 1.0, 4),
        );
        let counts: Vec<u64> = rows.iter().map(|r| r.count).collect();
        assert_eq!(counts, [2, 0, 1, 1]);
        let integral: f64 = rows.iter().map(|r| r.value * (r.hi - r.lo)).sum();
        assert!((integral - 1.0).abs() < 1e-12);
        assert_eq!(rows[2].lo, 0.5);
        assert!(rows.iter().all(|r| r.step == 7 && r.strain == Some(0.5)));
    }
}
