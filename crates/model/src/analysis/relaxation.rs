//! The Chapter 6 time-step study: the relaxation time t_R of each two-particle run, fitted to
//! its E_k envelope (Eq. 6.2), and for each model (spring, loading, rotation, k_n, μ) the
//! largest admissible step T_t of Eq. 6.3: the largest Δt/t_c at which t_R, and t_R at every
//! smaller step of the study, is within a tolerance of its converged value (the closed-form
//! Δt → 0 limit where there is one, else the t_R at the smallest step run).

use polydem_engine::measure::envelope::{fit_decay, DecayFit, Peak};

/// The fitted range of the envelope, in e-folds of decay below its largest peak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitWindow {
    /// Start: later than the faster normal mode's decay (ν_n = 3 ν_t).
    pub from: f64,
    /// End.
    pub to: f64,
}

impl Default for FitWindow {
    fn default() -> Self {
        Self { from: 4.0, to: 8.0 }
    }
}

/// t_R of one run, in units of its contact time t_c.
pub fn relaxation_time(peaks: &[Peak], contact_time: f64, window: FitWindow) -> Option<DecayFit> {
    let fit = fit_decay(peaks, window.from, window.to)?;
    Some(DecayFit {
        relaxation_time: fit.relaxation_time / contact_time,
        relaxation_time_se: fit.relaxation_time_se / contact_time,
        points: fit.points,
        span: (fit.span.0 / contact_time, fit.span.1 / contact_time),
    })
}

/// The admissible step of one model from `(Δt/t_c, t_R)` pairs (any order): the reference t_R
/// (`limit`, the Δt → 0 value where it is known in closed form, else t_R at the smallest Δt)
/// and the largest Δt/t_c from which down every t_R is within `tolerance` (relative) of it;
/// `None` for the step when not even the smallest is. `None` altogether without points, or
/// with a single point and no limit to compare it with.
pub fn admissible_step(
    points: &[(f64, f64)],
    tolerance: f64,
    limit: Option<f64>,
) -> Option<(f64, Option<f64>)> {
    let mut sorted: Vec<(f64, f64)> = points.to_vec();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let &(_, smallest) = sorted.first()?;
    if sorted.len() < 2 && limit.is_none() {
        return None;
    }
    let reference = limit.unwrap_or(smallest);
    let mut largest = None;
    for &(dt, t_r) in &sorted {
        if (t_r / reference - 1.0).abs() <= tolerance {
            largest = Some(dt);
        } else {
            break;
        }
    }
    Some((reference, largest))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_admissible_step_is_the_largest_before_the_first_miss() {
        // t_R converges to 100 as Δt → 0, off by 5 % at 0.1 and within 1 % below 0.01; a
        // lucky crossing at 0.3 does not count, it is above a miss.
        let pts = [
            (0.3, 100.2),
            (0.1, 95.0),
            (0.01, 99.5),
            (0.001, 99.95),
            (0.0001, 100.0),
        ];
        assert_eq!(admissible_step(&pts, 0.01, None), Some((100.0, Some(0.01))));
        assert_eq!(
            admissible_step(&pts, 0.001, None).map(|p| p.1),
            Some(Some(0.001))
        );
        assert_eq!(admissible_step(&pts[..1], 0.01, None), None);
        // Against a known limit the smallest step may miss too.
        assert_eq!(
            admissible_step(&pts, 0.01, Some(101.5)),
            Some((101.5, None))
        );
        assert_eq!(
            admissible_step(&pts, 0.01, Some(100.5)),
            Some((100.5, Some(0.01)))
        );
    }

    #[test]
    fn relaxation_time_is_in_contact_times() {
        let peaks: Vec<Peak> = (0..200)
            .map(|k| Peak {
                index: k,
                time: k as f64 * 0.5,
                value: (-(k as f64) * 0.5 / 20.0).exp(),
            })
            .collect();
        let fit = relaxation_time(&peaks, 2.0, FitWindow::default()).unwrap();
        assert!((fit.relaxation_time - 10.0).abs() < 1e-9);
    }
}
