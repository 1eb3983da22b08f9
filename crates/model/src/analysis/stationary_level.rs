//! The stationary level E_k⁰ of the kinetic energy between avalanches (thesis Sec. 5.3,
//! Fig. 5.5), by the three rules a catalogue can be built on:
//!
//! * [`profile_level`], the thesis's definition: "the value E_k⁰ obtained from the average
//!   velocity profile of the particles at [the steady] stage". The average velocity of each
//!   layer is measured over a window of the steady state from the particles' displacements
//!   between kept states ([`mean_velocity_profile`]), and E_k⁰ is the kinetic energy the free
//!   particles would have moving with that mean flow, Σ ½ M_l v̄_l² over the layers l. The time
//!   average of a velocity is its displacement over the window divided by the window's length,
//!   so the estimate does not depend on whether a kept state fell inside an avalanche, and
//!   velocity noise about the mean flow (the non-zero floor of Sec. 5.3) does not enter it.
//! * [`median_level`]: a factor times the median E_k over a calibration strain after the
//!   loading transient, the level of the floor between events as the engine measures it.
//! * a given value.
//!
//! Pure functions of arrays, no database.

#![warn(missing_docs)]

use super::power_law::FitError;

/// The free particles of one kept state, parallel arrays.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ParticleState {
    /// Simulated time (s).
    pub time: f64,
    /// Centroid x (m), wrapped into the periodic cell or not.
    pub x: Vec<f64>,
    /// Centroid y (m).
    pub y: Vec<f64>,
    /// Mass (kg).
    pub mass: Vec<f64>,
}

/// The mean velocity profile of a window: per layer of height, the time-averaged velocity v̄_x
/// of the particles in it and their mean total mass.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityProfile {
    /// Layer centres (m).
    pub height: Vec<f64>,
    /// Mass-weighted mean velocity along x of each layer (m/s).
    pub velocity: Vec<f64>,
    /// Mean mass in each layer (kg), over the intervals.
    pub mass: Vec<f64>,
    /// Number of particle-intervals averaged in each layer.
    pub count: Vec<usize>,
}

impl VelocityProfile {
    /// Kinetic energy Σ ½ M_l v̄_l² of the mean flow (J): the thesis's E_k⁰.
    pub fn kinetic_energy(&self) -> f64 {
        self.mass
            .iter()
            .zip(&self.velocity)
            .map(|(m, v)| 0.5 * m * v * v)
            .sum()
    }

    /// Least-squares slope dv̄_x/dy of the profile (1/s), weighted by the layers' counts; the
    /// local shear rate if the flow were affine.
    pub fn slope(&self) -> Option<f64> {
        let w: Vec<f64> = self.count.iter().map(|&c| c as f64).collect();
        let sw: f64 = w.iter().sum();
        if sw <= 0.0 {
            return None;
        }
        let my = self.height.iter().zip(&w).map(|(y, w)| y * w).sum::<f64>() / sw;
        let mv = self
            .velocity
            .iter()
            .zip(&w)
            .map(|(v, w)| v * w)
            .sum::<f64>()
            / sw;
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for ((y, v), w) in self.height.iter().zip(&self.velocity).zip(&w) {
            sxy += w * (y - my) * (v - mv);
            sxx += w * (y - my) * (y - my);
        }
        (sxx > 0.0).then(|| sxy / sxx)
    }
}

/// The mean velocity profile over consecutive kept states `states` (same particles in the same
/// order, times increasing): each particle's displacement along x between two consecutive
/// states, taken as the minimum image in a cell of period `period` (m; `None` for no periodic
/// axis), is divided by the interval and attributed to the layer of its mean height. `layers`
/// equal layers span `[y_lo, y_hi)`; particles outside fall in no layer.
///
/// The mass of a layer is the mean over intervals of the mass whose mean height lies in it.
///
/// # Errors
/// [`FitError::TooFewEvents`] with fewer than two states, [`FitError::LengthMismatch`] when a
/// state's arrays differ in length from the first's, [`FitError::NotIncreasing`] when the times
/// do not increase, [`FitError::InvalidParameter`] for no layers or an empty height range.
pub fn mean_velocity_profile(
    states: &[ParticleState],
    period: Option<f64>,
    layers: usize,
    y_lo: f64,
    y_hi: f64,
) -> Result<VelocityProfile, FitError> {
    if states.len() < 2 {
        return Err(FitError::TooFewEvents {
            got: states.len(),
            need: 2,
        });
    }
    if layers == 0 {
        return Err(FitError::InvalidParameter {
            name: "layers",
            value: 0.0,
            expected: "at least one layer",
        });
    }
    if !(y_hi > y_lo && (y_hi - y_lo).is_finite()) {
        return Err(FitError::InvalidParameter {
            name: "y_hi - y_lo",
            value: y_hi - y_lo,
            expected: "a positive finite height range",
        });
    }
    let n = states[0].x.len();
    for s in states {
        for (what, len) in [("y", s.y.len()), ("x", s.x.len()), ("mass", s.mass.len())] {
            if len != n {
                return Err(FitError::LengthMismatch {
                    what,
                    left: n,
                    right: len,
                });
            }
        }
    }
    let width = (y_hi - y_lo) / layers as f64;
    let mut momentum = vec![0.0; layers];
    let mut mass_time = vec![0.0; layers];
    let mut count = vec![0usize; layers];
    let mut total_time = 0.0;
    for (k, pair) in states.windows(2).enumerate() {
        let (a, b) = (&pair[0], &pair[1]);
        let dt = b.time - a.time;
        if dt.is_nan() || dt <= 0.0 {
            return Err(FitError::NotIncreasing {
                what: "state time",
                index: k + 1,
            });
        }
        total_time += dt;
        for i in 0..n {
            let mut dx = b.x[i] - a.x[i];
            if let Some(l) = period {
                dx -= l * (dx / l).round();
            }
            let y = 0.5 * (a.y[i] + b.y[i]);
            let layer = ((y - y_lo) / width).floor();
            if !(layer >= 0.0 && layer < layers as f64) {
                continue;
            }
            let l = layer as usize;
            let m = a.mass[i];
            momentum[l] += m * dx;
            mass_time[l] += m * dt;
            count[l] += 1;
        }
    }
    Ok(VelocityProfile {
        height: (0..layers)
            .map(|l| y_lo + (l as f64 + 0.5) * width)
            .collect(),
        velocity: momentum
            .iter()
            .zip(&mass_time)
            .map(|(p, mt)| if *mt > 0.0 { p / mt } else { 0.0 })
            .collect(),
        mass: mass_time.iter().map(|m| m / total_time).collect(),
        count,
    })
}

/// E_k⁰ by the thesis's rule (Sec. 5.3): the kinetic energy of the mean velocity profile of
/// [`mean_velocity_profile`], times `factor`.
///
/// # Errors
/// As [`mean_velocity_profile`].
pub fn profile_level(
    states: &[ParticleState],
    period: Option<f64>,
    layers: usize,
    y_lo: f64,
    y_hi: f64,
    factor: f64,
) -> Result<(f64, VelocityProfile), FitError> {
    let p = mean_velocity_profile(states, period, layers, y_lo, y_hi)?;
    Ok((factor * p.kinetic_energy(), p))
}

/// E_k⁰ by the median rule: `factor` times the median of the readings `kinetic_energy` whose
/// strain lies in `[from, from + span]` (readings parallel to `strain`). The online detector
/// applies the same rule to the same readings (`[avalanches] level = "median"`).
///
/// # Errors
/// [`FitError::LengthMismatch`] for arrays of different lengths, [`FitError::TooFewEvents`]
/// with no reading in the window.
pub fn median_level(
    strain: &[f64],
    kinetic_energy: &[f64],
    from: f64,
    span: f64,
    factor: f64,
) -> Result<f64, FitError> {
    if strain.len() != kinetic_energy.len() {
        return Err(FitError::LengthMismatch {
            what: "strain and kinetic energy",
            left: strain.len(),
            right: kinetic_energy.len(),
        });
    }
    let mut window: Vec<f64> = strain
        .iter()
        .zip(kinetic_energy)
        .filter(|(g, _)| **g >= from && **g <= from + span)
        .map(|(_, e)| *e)
        .collect();
    if window.is_empty() {
        return Err(FitError::TooFewEvents { got: 0, need: 1 });
    }
    Ok(factor * crate::observer::avalanches::median(&mut window))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A 16 × 16 packing sheared affinely at `rate` in a cell of period 0.16 m, its positions
    /// jittered by a uniform noise of amplitude `jitter` (m) at every kept state, and velocities
    /// of the same noise of amplitude `jitter / interval`.
    fn sheared(rate: f64, jitter: f64, seed: u64) -> (Vec<ParticleState>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (nx, ny, ell) = (16, 16, 0.01);
        let period = nx as f64 * ell;
        let yc = 0.5 * ny as f64 * ell;
        let mut x0 = Vec::new();
        let mut y0 = Vec::new();
        let mut mass = Vec::new();
        for j in 0..ny {
            for i in 0..nx {
                x0.push((i as f64 + 0.5) * ell);
                y0.push((j as f64 + 0.5) * ell);
                mass.push(0.3 * (1.0 + 0.2 * rng.random::<f64>()));
            }
        }
        let interval = 400.0;
        let states = (0..60)
            .map(|k| {
                let t = k as f64 * interval;
                let mut noise = || jitter * (2.0 * rng.random::<f64>() - 1.0);
                let x = x0
                    .iter()
                    .zip(&y0)
                    .map(|(x, y)| (x + rate * (y - yc) * t + noise()).rem_euclid(period))
                    .collect();
                let y = y0.iter().map(|y| y + noise()).collect();
                ParticleState {
                    time: t,
                    x,
                    y,
                    mass: mass.clone(),
                }
            })
            .collect();
        let affine = y0
            .iter()
            .zip(&mass)
            .map(|(y, m)| 0.5 * m * (rate * (y - yc)).powi(2))
            .collect();
        (states, affine)
    }

    #[test]
    fn a_linear_profile_with_noise_gives_the_energy_of_the_linear_profile() {
        let rate = 1.25e-5;
        for jitter in [0.0, 2e-4, 1e-3] {
            let (states, affine) = sheared(rate, jitter, 7);
            let expected: f64 = affine.iter().sum();
            let (level, profile) =
                profile_level(&states, Some(0.16), 16, 0.0, 0.16, 1.0).expect("profile");
            // The noise enters the mean velocity of a layer as (jitter/window)/√16 at most; over
            // 59 intervals of 400 s that is ≤ 5 % of the edge layers' velocity.
            let rel = (level - expected).abs() / expected;
            assert!(rel < 0.03, "jitter {jitter}: {level} vs {expected} ({rel})");
            let slope = profile.slope().expect("slope");
            assert!((slope - rate).abs() < 0.02 * rate, "{slope}");
        }
    }

    #[test]
    fn the_profile_follows_a_shear_band() {
        // Two plugs moving at ±V with all the shear in the middle layer: E_k⁰ = Σ ½ m V²,
        // three times the affine profile of the same boundary velocities.
        let (v, period) = (1e-6, 0.16);
        let n = 160;
        let y: Vec<f64> = (0..n).map(|k| 0.001 * k as f64).collect();
        let mass = vec![0.3; n];
        let state = |t: f64| ParticleState {
            time: t,
            x: y.iter()
                .map(|&yy| {
                    let u = if yy < 0.08 { -v } else { v };
                    (0.05 + u * t).rem_euclid(period)
                })
                .collect(),
            y: y.clone(),
            mass: mass.clone(),
        };
        let states: Vec<_> = (0..5).map(|k| state(1000.0 * k as f64)).collect();
        let p = mean_velocity_profile(&states, Some(period), 16, 0.0, 0.16).expect("profile");
        let expected = 0.5 * 0.3 * n as f64 * v * v;
        assert!((p.kinetic_energy() - expected).abs() < 1e-9 * expected);
        assert!(p.velocity[0] < 0.0 && p.velocity[15] > 0.0);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let s = ParticleState {
            time: 0.0,
            x: vec![0.0],
            y: vec![0.0],
            mass: vec![1.0],
        };
        assert!(matches!(
            mean_velocity_profile(std::slice::from_ref(&s), None, 4, 0.0, 1.0),
            Err(FitError::TooFewEvents { .. })
        ));
        assert!(matches!(
            mean_velocity_profile(&[s.clone(), s.clone()], None, 4, 0.0, 1.0),
            Err(FitError::NotIncreasing { .. })
        ));
        let short = ParticleState {
            time: 1.0,
            x: vec![],
            ..s.clone()
        };
        assert!(matches!(
            mean_velocity_profile(&[s.clone(), short], None, 4, 0.0, 1.0),
            Err(FitError::LengthMismatch { .. })
        ));
        assert!(mean_velocity_profile(&[s.clone(), s], None, 0, 0.0, 1.0).is_err());
    }

    #[test]
    fn the_median_rule_takes_the_median_of_its_window() {
        let g = [0.1, 0.2, 0.21, 0.22, 0.23, 0.3];
        let e = [9.0, 4.0, 1.0, 3.0, 2.0, 9.0];
        assert_eq!(median_level(&g, &e, 0.2, 0.05, 3.0), Ok(7.5));
        assert_eq!(median_level(&g, &e, 0.2, 0.025, 1.0), Ok(3.0));
        assert!(median_level(&g, &e, 0.5, 0.05, 1.0).is_err());
    }
}
