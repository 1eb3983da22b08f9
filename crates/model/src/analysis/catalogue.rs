//! The avalanche catalogue rebuilt from a run's recorded signal (thesis Sec. 5.3, Eq. 5.2), so
//! that every definition of E_k⁰ and every reading interval can be applied to one simulation
//! afterwards. The signal is the run's `samples` rows taken at the detector's readings; the
//! events come from the same state machine as the online catalogue
//! ([`crate::observer::avalanches::Detector`]), so the online rule applied here to the same
//! readings gives the same rows.

#![warn(missing_docs)]

use crate::event::Avalanche;
use crate::observer::avalanches::{ContactState, Detector, Reading};

/// One reading of the signal with the contact state at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalPoint {
    /// E_k, F_s/F_n and τ at the reading.
    pub reading: Reading,
    /// Stored energy and n_s at the reading.
    pub contacts: ContactState,
}

/// The events of `signal` above the level `threshold` (J), reading every `stride`-th point of
/// it (so the interval between readings is `stride × interval`, with `interval` the signal's
/// own spacing in s). Eq. 5.2 sums E_k over the readings of an event, so E_r scales roughly
/// with 1/stride for events longer than the interval, while ∫E_k dt does not.
pub fn detect(
    signal: &[SignalPoint],
    threshold: f64,
    interval: f64,
    stride: usize,
) -> Vec<Avalanche> {
    let stride = stride.max(1);
    let mut d = Detector::new(Some(threshold), interval * stride as f64);
    signal
        .iter()
        .step_by(stride)
        .filter_map(|p| d.read(p.reading, || p.contacts))
        .collect()
}

/// Fraction of the readings of `signal` above `threshold`: near 1 the level sits under the
/// floor of the signal between events, and events merge.
pub fn fraction_above(signal: &[SignalPoint], threshold: f64) -> f64 {
    if signal.is_empty() {
        return 0.0;
    }
    signal
        .iter()
        .filter(|p| p.reading.kinetic_energy > threshold)
        .count() as f64
        / signal.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(ek: &[f64]) -> Vec<SignalPoint> {
        ek.iter()
            .enumerate()
            .map(|(k, &e)| SignalPoint {
                reading: Reading {
                    step: 10 * k as u64,
                    time: 0.5 * k as f64,
                    strain: 0.01 * k as f64,
                    kinetic_energy: e,
                    force_ratio: 0.5,
                    shear_stress: k as f64,
                },
                contacts: ContactState {
                    stored_energy: 1.0,
                    sliding: 0.1,
                },
            })
            .collect()
    }

    #[test]
    fn a_coarser_interval_sums_fewer_readings() {
        // One event of eight readings at 4 J: E_r = 32 J read every point, 16 J every second;
        // the integral ∫E_k dt is 16 J s either way.
        let mut ek = vec![0.1; 4];
        ek.extend([4.0; 8]);
        ek.extend([0.1; 4]);
        let s = signal(&ek);
        let one = detect(&s, 1.0, 0.5, 1);
        let two = detect(&s, 1.0, 0.5, 2);
        assert_eq!((one.len(), two.len()), (1, 1));
        assert_eq!(one[0].released_energy, 32.0);
        assert_eq!(two[0].released_energy, 16.0);
        assert_eq!(one[0].energy_integral, 16.0);
        assert_eq!(two[0].energy_integral, 16.0);
        assert_eq!(two[0].interval, 1.0);
        assert_eq!(fraction_above(&s, 1.0), 0.5);
    }

    #[test]
    fn a_lower_level_merges_events() {
        let ek = [0.1, 5.0, 0.5, 6.0, 0.1, 0.1];
        let s = signal(&ek);
        assert_eq!(detect(&s, 1.0, 0.5, 1).len(), 2);
        let merged = detect(&s, 0.2, 0.5, 1);
        assert_eq!(merged.len(), 1);
        assert_eq!(merged[0].released_energy, 11.5);
    }
}
