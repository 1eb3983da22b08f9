//! The envelope of a decaying oscillation and its relaxation time (Eq. 6.2): E_k(t) of a
//! ringing contact oscillates, and its maxima decay as exp(−t/t_R). The relaxation time is
//! fitted to the maxima, not to E_k itself, whose zeros would dominate a fit of ln E_k.
//!
//! A maximum is found from three successive samples (E rises, then falls) and refined by the
//! parabola through them, which puts it between steps: a fit to the raw largest sample would
//! carry an error of order (ω Δt)² per peak that varies with Δt, and a maximum over fixed
//! windows is not a peak at all when the window is shorter than the oscillation's period.

use crate::math::Real;
use serde::{Deserialize, Serialize};

/// A local maximum of a sampled signal, refined between samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Index of the largest of the three samples (the step).
    pub index: u64,
    /// Time of the maximum of the parabola through the three samples.
    pub time: Real,
    /// The parabola's maximum.
    pub value: Real,
}

/// Finds the local maxima of a signal sampled at a constant interval, one sample at a time.
/// Its state is two samples, so a checkpointed run carries it through a resume.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PeakDetector {
    /// The sample before the last: (index, time, value).
    older: Option<(u64, Real, Real)>,
    /// The last sample.
    last: Option<(u64, Real, Real)>,
}

impl PeakDetector {
    /// Take the sample `value` at `time` (index `index`), spaced `dt` from the previous one;
    /// returns the maximum the previous sample was, if it was one.
    pub fn push(&mut self, index: u64, time: Real, value: Real, dt: Real) -> Option<Peak> {
        let peak = match (self.older, self.last) {
            (Some((_, _, a)), Some((k, t, b))) if b > a && b >= value => {
                let curvature = a - 2.0 * b + value;
                let offset = if curvature < 0.0 {
                    (0.5 * (a - value) / curvature).clamp(-0.5, 0.5)
                } else {
                    0.0
                };
                Some(Peak {
                    index: k,
                    time: t + offset * dt,
                    value: b - 0.25 * (a - value) * offset,
                })
            }
            _ => None,
        };
        self.older = self.last;
        self.last = Some((index, time, value));
        peak
    }
}

/// A straight-line fit of ln E against t over a part of the envelope: E ∝ exp(−t/t_R).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DecayFit {
    /// Relaxation time t_R = −1/slope.
    pub relaxation_time: Real,
    /// Standard error of t_R from the residuals of the line.
    pub relaxation_time_se: Real,
    /// Peaks in the fitted range.
    pub points: usize,
    /// Start and end time of the fitted range.
    pub span: (Real, Real),
}

/// Fit the peaks whose value lies between e^{−from} and e^{−to} times the largest peak (a
/// range in e-folds of decay, e.g. 1 to 4): the start skips faster modes that have not died,
/// the end stays above the rounding floor. Only peaks after the largest one are used. `None`
/// when fewer than three peaks are in range or they do not decay.
pub fn fit_decay(peaks: &[Peak], from: Real, to: Real) -> Option<DecayFit> {
    let (top, max) = peaks
        .iter()
        .enumerate()
        .filter(|(_, p)| p.value > 0.0)
        .max_by(|a, b| a.1.value.total_cmp(&b.1.value))?;
    let lo = max.value.ln() - to;
    let hi = max.value.ln() - from;
    let pts: Vec<(Real, Real)> = peaks[top..]
        .iter()
        .filter(|p| p.value > 0.0)
        .map(|p| (p.time, p.value.ln()))
        .filter(|(_, y)| *y <= hi && *y >= lo)
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as Real;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / n, b + y / n));
    let (sxx, sxy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| {
        (a + (x - mx) * (x - mx), b + (x - mx) * (y - my))
    });
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    if slope >= 0.0 {
        return None;
    }
    let intercept = my - slope * mx;
    let ssr: Real = pts
        .iter()
        .map(|(x, y)| (y - intercept - slope * x).powi(2))
        .sum();
    let slope_se = if pts.len() > 2 {
        (ssr / (n - 2.0) / sxx).sqrt()
    } else {
        0.0
    };
    Some(DecayFit {
        relaxation_time: -1.0 / slope,
        relaxation_time_se: slope_se / (slope * slope),
        points: pts.len(),
        span: (pts[0].0, pts[pts.len() - 1].0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Peaks of E = e^{−t/τ} cos²(ω t), sampled coarsely, are found between samples and fit τ
    /// to well within the slope of the cos² envelope (ω ≫ 1/τ).
    #[test]
    fn fit_of_sampled_damped_oscillation_recovers_the_decay_time() {
        let (tau, omega, dt) = (50.0, 2.0, 0.13);
        let mut det = PeakDetector::default();
        let mut peaks = Vec::new();
        for k in 0..10_000u64 {
            let t = k as Real * dt;
            let e = (-t / tau).exp() * (omega * t).cos().powi(2);
            peaks.extend(det.push(k, t, e, dt));
        }
        // cos² peaks sit at t = nπ/ω: the refined times are close to them.
        for p in &peaks[1..5] {
            let n = (p.time * omega / std::f64::consts::PI).round();
            assert!(
                (p.time - n * std::f64::consts::PI / omega).abs() < 5e-3,
                "{p:?}"
            );
        }
        let fit = fit_decay(&peaks, 1.0, 4.0).unwrap();
        assert!(
            (fit.relaxation_time / tau - 1.0).abs() < 2e-3,
            "τ = {} for {tau}",
            fit.relaxation_time
        );
        assert!(fit.points > 50);
    }

    /// A sampled parabola's peak is found exactly, between the samples.
    #[test]
    fn parabolic_refinement_is_exact_for_a_parabola() {
        let mut det = PeakDetector::default();
        let f = |t: Real| 3.0 - (t - 1.234).powi(2);
        let mut found = None;
        for k in 0..5u64 {
            let t = k as Real * 0.5;
            found = found.or(det.push(k, t, f(t), 0.5));
        }
        let p = found.unwrap();
        assert!((p.time - 1.234).abs() < 1e-12 && (p.value - 3.0).abs() < 1e-12);
        assert_eq!(p.index, 2);
    }

    /// A growing or flat signal has no decay to fit.
    #[test]
    fn no_fit_without_decay() {
        let peaks: Vec<Peak> = (0..10)
            .map(|k| Peak {
                index: k,
                time: k as Real,
                value: 1.0,
            })
            .collect();
        assert!(fit_decay(&peaks, 0.0, 4.0).is_none());
    }
}
