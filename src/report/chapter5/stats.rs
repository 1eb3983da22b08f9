//! The Chapter 5 statistics of one run under one definition of the stationary level: the
//! catalogue it gives (Sec. 5.3), Gutenberg–Richter both ways (Sec. 5.4), Omori (Sec. 5.5) and
//! the weakening statistics of Sec. 5.6.

use super::data::RunData;
use crate::analysis::catalogue::{detect, fraction_above, SignalPoint};
use crate::analysis::power_law::{self, least_squares, GutenbergRichter, PowerLawFit};
use crate::analysis::stationary_level::{median_level, profile_level, VelocityProfile};
use crate::analysis::{failure, omori};
use crate::event::Avalanche;

/// Logarithmic bins per decade of the histograms (the thesis's Figs. 5.7–5.9 use about five).
pub const BINS_PER_DECADE: usize = 5;
/// The thesis's strain increment of Sec. 5.6 (dt = 128 s at its rate).
pub const DGAMMA: f64 = 0.0016;
/// Bootstrap samples of the power-law goodness of fit.
pub const GOF_SAMPLES: usize = 200;

/// The definitions of E_k⁰ a report compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelRule {
    /// Sec. 5.3: the kinetic energy of the measured mean velocity profile.
    Profile,
    /// The kinetic energy of the affine profile γ̇ (y − y_c).
    Affine,
    /// 3 × the median E_k over the calibration strain (the online default).
    Median,
    /// A value given by the user (`--threshold`).
    Given,
}

impl LevelRule {
    /// All rules, the thesis's first.
    pub const ALL: [LevelRule; 4] = [
        LevelRule::Profile,
        LevelRule::Affine,
        LevelRule::Median,
        LevelRule::Given,
    ];

    /// Short name.
    pub fn name(self) -> &'static str {
        match self {
            LevelRule::Profile => "profile",
            LevelRule::Affine => "affine",
            LevelRule::Median => "median",
            LevelRule::Given => "given",
        }
    }
}

/// The three levels of a run and the profile they come from.
#[derive(Debug, Clone)]
pub struct Levels {
    /// Measured-profile E_k⁰ (J) and the profile.
    pub profile: Option<(f64, VelocityProfile)>,
    /// Affine-profile E_k⁰ (J).
    pub affine: Option<f64>,
    /// 3 × median (J).
    pub median: Option<f64>,
    /// The given value (J).
    pub given: Option<f64>,
}

impl Levels {
    /// The level of `rule`, if it could be measured.
    pub fn of(&self, rule: LevelRule) -> Option<f64> {
        match rule {
            LevelRule::Profile => self.profile.as_ref().map(|p| p.0),
            LevelRule::Affine => self.affine,
            LevelRule::Median => self.median,
            LevelRule::Given => self.given,
        }
    }
}

/// The levels of `run`: the profile over its kept states after the transient, in `layers`
/// layers; `given` a value of the user's.
pub fn levels(run: &RunData, layers: usize, given: Option<f64>) -> Levels {
    let (lo, hi) = run.height_range;
    let period = Some(run.length);
    let profile = profile_level(&run.states, period, layers.max(1), lo, hi, 1.0).ok();
    let affine = run.states.first().map(|s| {
        let yc = 0.5 * (lo + hi);
        s.y.iter()
            .zip(&s.mass)
            .map(|(y, m)| 0.5 * m * (run.shear_rate * (y - yc)).powi(2))
            .sum()
    });
    // The readings the online rule calibrates on: from the transient up to and including the
    // first at or past its end.
    let calibration = &run.signal[..run.signal.len() - detection_window(run).len()];
    let g: Vec<f64> = calibration.iter().map(|p| p.reading.strain).collect();
    let e: Vec<f64> = calibration
        .iter()
        .map(|p| p.reading.kinetic_energy)
        .collect();
    let span = g.last().map_or(0.0, |last| last - run.discard_strain);
    let median = median_level(&g, &e, run.discard_strain, span, 3.0).ok();
    Levels {
        profile,
        affine,
        median,
        given,
    }
}

/// The readings after the calibration strain, where every rule detects (so that the rules
/// compare on one window, the one the online median rule detects on).
pub fn detection_window(run: &RunData) -> &[SignalPoint] {
    let end = run.discard_strain + run.calibrate_strain;
    let k = run
        .signal
        .iter()
        .position(|p| p.reading.strain >= end)
        .map_or(run.signal.len(), |k| k + 1);
    &run.signal[k.min(run.signal.len())..]
}

/// Gutenberg–Richter both ways (Sec. 5.4), on the report's bins and bootstrap.
pub fn gutenberg_richter(energies: &[f64], seed: u64) -> GutenbergRichter {
    power_law::gutenberg_richter(energies, BINS_PER_DECADE, GOF_SAMPLES, seed)
}

/// Omori statistics of a catalogue (Sec. 5.5), time in seconds.
#[derive(Debug, Clone)]
pub struct Omori {
    /// Sequences (mainshocks).
    pub sequences: usize,
    /// Aftershocks.
    pub aftershocks: usize,
    /// Maximum-likelihood p on [0, ∞) (needs p > 1).
    pub ml: Option<omori::OmoriFit>,
    /// Maximum-likelihood p truncated at the longest waiting time.
    pub ml_truncated: Option<omori::OmoriFit>,
    /// The thesis's way: least squares of log10 n(t) against log10(1 + t) over the log bins:
    /// (p, se).
    pub binned: Option<(f64, f64)>,
    /// The decay past the peak of n(t): the maximum-likelihood power law t^−p of the waiting
    /// times above the t_min that minimises the KS distance (the estimator of the energies'
    /// α applied to the times; for t ≫ 1 it is Eq. 5.3's p, whatever the unit of t).
    pub tail: Option<PowerLawFit>,
    /// The log-binned n(t).
    pub bins: Vec<power_law::Bin>,
    /// The other reading of Sec. 5.5: waiting times counted from the mainshock's end. Its
    /// maximum-likelihood p on [0, ∞).
    pub ml_from_end: Option<omori::OmoriFit>,
    /// Its decay past the peak, as [`Omori::tail`].
    pub tail_from_end: Option<PowerLawFit>,
    /// Median duration of the mainshocks (s), the shift between the two readings.
    pub mainshock_duration: Option<f64>,
}

/// Omori's law on a catalogue in time order, time in seconds from each event's start.
pub fn omori_stats(catalogue: &[Avalanche]) -> Omori {
    let timed: Vec<(f64, f64)> = catalogue
        .iter()
        .map(|e| (e.start_time, e.released_energy))
        .collect();
    let events = &timed[..];
    let durations: Vec<f64> = catalogue.iter().map(|e| e.duration).collect();
    let seqs = omori::sequences(events);
    let waits = omori::waiting_times(events, 1.0).unwrap_or_default();
    let from_end = omori::waiting_times_since_end(events, &durations, 1.0).unwrap_or_default();
    let mut main_durations: Vec<f64> = seqs.iter().map(|s| durations[s.mainshock]).collect();
    main_durations.sort_by(f64::total_cmp);
    let t_max = waits.iter().copied().fold(0.0, f64::max);
    let bins = omori::waiting_time_distribution(events, 1.0, BINS_PER_DECADE).unwrap_or_default();
    let (x, y): (Vec<f64>, Vec<f64>) = bins
        .iter()
        .filter(|b| b.count > 0)
        .map(|b| ((1.0 + b.centre).log10(), b.density.log10()))
        .unzip();
    Omori {
        sequences: seqs.len(),
        aftershocks: waits.len(),
        ml: omori::fit(events, 1.0, None).ok(),
        ml_truncated: (t_max > 0.0)
            .then(|| omori::fit(events, 1.0, Some(t_max)).ok())
            .flatten(),
        binned: least_squares(&x, &y).map(|(s, se, _, _)| (-s, se)),
        tail: power_law::fit(&waits).ok(),
        bins,
        ml_from_end: omori::fit_waiting_times(&from_end, None).ok(),
        tail_from_end: power_law::fit(&from_end).ok(),
        mainshock_duration: main_durations.get(main_durations.len() / 2).copied(),
    }
}

/// Pearson's correlation coefficient of the finite pairs; `None` with fewer than 3.
pub fn correlation(pairs: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<&(f64, f64)> = pairs
        .iter()
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .collect();
    if p.len() < 3 {
        return None;
    }
    let n = p.len() as f64;
    let (ma, mb) = (
        p.iter().map(|q| q.0).sum::<f64>() / n,
        p.iter().map(|q| q.1).sum::<f64>() / n,
    );
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (a, b) in p {
        sab += (a - ma) * (b - mb);
        saa += (a - ma) * (a - ma);
        sbb += (b - mb) * (b - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// Sec. 5.6 on one run: the increments dγ, their stiffness and F_s/F_n, the events after each.
#[derive(Debug, Clone)]
pub struct Weakening {
    /// Increments.
    pub increments: usize,
    /// Events attributed to an increment.
    pub events: usize,
    /// P(A_E) = events / increments (the thesis's definition; above 1 when increments hold
    /// several events).
    pub p_event: f64,
    /// P(A_E | Δτ/Δγ) on log bins of the positive stiffnesses.
    pub by_stiffness: Option<failure::ConditionalProbability>,
    /// Its fitted decay a + q log10(Δτ/Δγ) over all bins with at least 5 increments.
    pub q: Option<failure::LogDecayFit>,
    /// The same over the tail, from the most populated bin up (the thesis's q).
    pub q_tail: Option<failure::LogDecayFit>,
    /// P(A_E | F_s/F_n) on linear bins.
    pub by_ratio: Option<failure::ConditionalProbability>,
    /// Slope (se) of P(A_E | F_s/F_n) against F_s/F_n.
    pub ratio_slope: Option<(f64, f64)>,
    /// Mean and standard deviation of F_s/F_n over the increments before events (the normal
    /// fit of P(F_s/F_n | A_E)).
    pub ratio_at_failure: Option<(f64, f64)>,
    /// Correlation of n_s with the stiffness at failure, over the events.
    pub r_sliding_stiffness: Option<f64>,
    /// Correlation of log10 E_r with the stiffness at failure.
    pub r_energy_stiffness: Option<f64>,
}

/// Sec. 5.6 for the events `events` of the window.
pub fn weakening(window: &[SignalPoint], events: &[Avalanche], bins: usize) -> Option<Weakening> {
    let strain: Vec<f64> = window.iter().map(|p| p.reading.strain).collect();
    let tau: Vec<f64> = window.iter().map(|p| p.reading.shear_stress).collect();
    let ratio: Vec<f64> = window.iter().map(|p| p.reading.force_ratio).collect();
    let (g, on_grid) = failure::resample(&strain, &[&tau, &ratio], DGAMMA);
    let (tau, ratio) = (&on_grid[0], &on_grid[1]);
    let k = failure::stiffness(&g, tau).ok()?;
    let starts: Vec<f64> = events.iter().map(|e| e.start_strain).collect();
    let a = failure::attribute_events(&g, &starts).ok()?;
    let r_end = ratio[1..].to_vec();
    let n = a.per_increment.iter().sum::<usize>();
    let by_stiffness =
        failure::conditional(&k, &a.per_increment, &failure::Binning::Log(bins)).ok();
    let q = by_stiffness
        .as_ref()
        .and_then(|cp| failure::log_decay(cp, 5).ok());
    let q_tail = by_stiffness
        .as_ref()
        .and_then(|cp| failure::tail_log_decay(cp, 5).ok());
    let by_ratio =
        failure::conditional(&r_end, &a.per_increment, &failure::Binning::Linear(bins)).ok();
    let ratio_slope = by_ratio.as_ref().and_then(|cp| {
        let (x, y): (Vec<f64>, Vec<f64>) = cp
            .bins
            .iter()
            .filter(|b| b.n_increments >= 5)
            .filter_map(|b| b.p_event_given.map(|p| (b.centre, p)))
            .unzip();
        least_squares(&x, &y).map(|(s, se, _, _)| (s, se))
    });
    let at_failure: Vec<f64> = r_end
        .iter()
        .zip(&a.per_increment)
        .flat_map(|(r, &c)| std::iter::repeat_n(*r, c))
        .collect();
    let ratio_at_failure = (at_failure.len() >= 2).then(|| {
        let m = at_failure.iter().sum::<f64>() / at_failure.len() as f64;
        let v = at_failure.iter().map(|x| (x - m) * (x - m)).sum::<f64>()
            / (at_failure.len() - 1) as f64;
        (m, v.sqrt())
    });
    let pairs = |f: &dyn Fn(&Avalanche) -> f64| -> Vec<(f64, f64)> {
        events
            .iter()
            .filter_map(|e| e.stiffness_before.map(|s| (s, f(e))))
            .collect()
    };
    Some(Weakening {
        increments: k.len(),
        events: n,
        p_event: n as f64 / k.len().max(1) as f64,
        by_stiffness,
        q,
        q_tail,
        by_ratio,
        ratio_slope,
        ratio_at_failure,
        r_sliding_stiffness: correlation(&pairs(&|e| e.sliding_before)),
        r_energy_stiffness: correlation(&pairs(&|e| e.released_energy.log10())),
    })
}

/// A run's catalogue under one rule and reading stride, and its statistics.
#[derive(Debug, Clone)]
pub struct RuleResult {
    /// The rule.
    pub rule: LevelRule,
    /// E_k⁰ (J).
    pub level: f64,
    /// Fraction of the window's readings above it.
    pub above: f64,
    /// Readings skipped between two used (1: every reading).
    pub stride: usize,
    /// The catalogue.
    pub events: Vec<Avalanche>,
    /// Gutenberg–Richter.
    pub gr: GutenbergRichter,
    /// Omori.
    pub omori: Omori,
}

/// The catalogue of `window` at `level` read every `stride`-th reading, with its statistics.
pub fn rule_result(
    window: &[SignalPoint],
    interval: f64,
    rule: LevelRule,
    level: f64,
    stride: usize,
    seed: u64,
) -> RuleResult {
    let events = detect(window, level, interval, stride);
    let energies: Vec<f64> = events.iter().map(|e| e.released_energy).collect();
    RuleResult {
        rule,
        level,
        above: fraction_above(window, level),
        stride,
        gr: gutenberg_richter(&energies, seed),
        omori: omori_stats(&events),
        events,
    }
}

/// α and p of the events that start before one strain.
#[derive(Debug, Clone)]
pub struct WindowFit {
    /// The window's end γ.
    pub end: f64,
    /// Events in it.
    pub events: usize,
    /// Maximum-likelihood power law.
    pub alpha: Option<PowerLawFit>,
    /// Maximum-likelihood Omori fit.
    pub omori: Option<omori::OmoriFit>,
}

/// α and p from the events that start before each strain of `ends`.
pub fn convergence(events: &[Avalanche], ends: &[f64]) -> Vec<WindowFit> {
    ends.iter()
        .map(|&end| {
            let sel: Vec<&Avalanche> = events.iter().filter(|e| e.start_strain <= end).collect();
            let energies: Vec<f64> = sel.iter().map(|e| e.released_energy).collect();
            let timed: Vec<(f64, f64)> = sel
                .iter()
                .map(|e| (e.start_time, e.released_energy))
                .collect();
            WindowFit {
                end,
                events: sel.len(),
                alpha: power_law::fit(&energies).ok(),
                omori: omori::fit(&timed, 1.0, None).ok(),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::avalanches::{ContactState, Reading};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_planted_dependence_of_failure_on_stiffness_is_found() {
        // A stress record of increments whose stiffness is drawn log-uniformly over three
        // decades; an event follows an increment with probability 0.9 − 0.25 log10(k/10), the
        // thesis's logarithmic decay with q = −0.25 per decade.
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        let mut window = Vec::new();
        let mut events = Vec::new();
        let (mut tau, mut g) = (1.0, 0.2);
        let readings_per_increment = 8;
        for k in 0..4000 {
            let stiffness = 10f64.powf(1.0 + 3.0 * rng.random::<f64>());
            for j in 0..readings_per_increment {
                let step = (k * readings_per_increment + j) as u64;
                window.push(SignalPoint {
                    reading: Reading {
                        step,
                        time: step as f64,
                        strain: g,
                        kinetic_energy: 0.0,
                        force_ratio: 0.4,
                        shear_stress: tau,
                    },
                    contacts: ContactState::default(),
                });
                let dg = DGAMMA / readings_per_increment as f64;
                g += dg;
                tau += stiffness * dg;
            }
            let p = 0.9 - 0.25 * (stiffness / 10.0).log10();
            if rng.random::<f64>() < p {
                events.push(Avalanche {
                    start_step: 0,
                    end_step: 0,
                    start_time: 0.0,
                    duration: 0.0,
                    start_strain: g + 0.5 * DGAMMA,
                    peak_kinetic_energy: 0.0,
                    released_energy: 1.0,
                    energy_integral: 0.0,
                    interval: 0.0,
                    threshold: 0.0,
                    friction_drop: 0.0,
                    stored_energy_drop: 0.0,
                    sliding_before: 0.0,
                    sliding_after: 0.0,
                    stiffness_before: Some(stiffness),
                });
            }
        }
        let w = weakening(&window, &events, 12).expect("weakening");
        let q = w.q.expect("q");
        assert!((q.q + 0.25).abs() < 3.0 * q.q_se.max(0.01), "{q:?}");
        let tail = w.q_tail.expect("q of the tail");
        assert!(tail.n_bins >= 3 && tail.n_bins <= q.n_bins, "{tail:?}");
        assert!(
            (tail.q + 0.25).abs() < 3.0 * tail.q_se.max(0.01),
            "{tail:?}"
        );
        assert!((w.p_event - 0.525).abs() < 0.05, "{}", w.p_event);
        let (m, s) = w.ratio_at_failure.expect("ratio");
        assert!((m - 0.4).abs() < 1e-9 && s < 1e-9);
    }

    #[test]
    fn correlation_of_a_line_is_one() {
        let p: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 2.0 * k as f64 + 1.0)).collect();
        assert!((correlation(&p).unwrap() - 1.0).abs() < 1e-12);
        let n: Vec<(f64, f64)> = p.iter().map(|(a, b)| (*a, -b)).collect();
        assert!((correlation(&n).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(correlation(&p[..2]), None);
    }
}
