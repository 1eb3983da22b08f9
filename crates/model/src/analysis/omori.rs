//! Aftershock sequences and Omori's law (thesis Sec. 5.5, Eq. 5.3, Fig. 5.9).
//!
//! Events are `(time, energy)` pairs in time order: `time` is any monotone clock (seconds, or
//! shear strain), `energy` the released energy `E_r` of Eq. 5.2. The thesis's rule: the first
//! event is a mainshock; every following event with an energy below a tenth of the current
//! mainshock's is one of its aftershocks; an event at or above a tenth ends the sequence and
//! becomes the next mainshock ([`sequences`]).
//!
//! The waiting time of an aftershock is the time elapsed since *its mainshock* (not since the
//! previous aftershock): Omori's law `n(t) = c/(1+t)^p` (Eq. 5.3) is the rate of aftershocks at
//! time `t` after the mainshock, and Fig. 5.9 is the distribution of these times. Times are made
//! dimensionless by a caller-supplied `time_scale` (`t = Δt / time_scale`); the exponent depends
//! on that choice because of the `1` in `1 + t` (only for `t ≫ 1` is the law scale-free). For
//! simulation output, the sampling interval of the event detector or the thesis's strain
//! increment `dt = dγ/γ̇` are natural scales.
//!
//! [`fit`] estimates `p` by maximum likelihood, treating the pooled waiting times as independent
//! draws from the normalised density `f(t) = (1+t)^-p / Z(p)` on `[0, ∞)` (then `Z = 1/(p−1)`
//! and `p > 1` necessarily) or, if a truncation `t_max` is given, on `[0, t_max]` (then any `p`,
//! including the thesis's `p = 0.83` for λ = 2.3 H, is admissible). The amplitude `c` reported is
//! `1/Z(p)`, so `c/(1+t)^p` is directly comparable with the density of
//! [`waiting_time_distribution`]; multiply by the number of aftershocks to get a count per unit
//! `t`.

#![warn(missing_docs)]

use super::power_law::{log_binned, Bin, FitError};

/// An event at or above `1/MAINSHOCK_FACTOR` of the current mainshock's energy starts a new
/// sequence (thesis Sec. 5.5: "one order of magnitude smaller" makes an aftershock). The
/// comparison is `energy < mainshock_energy / MAINSHOCK_FACTOR`, so an event exactly at a tenth
/// is a new mainshock.
pub const MAINSHOCK_FACTOR: f64 = 10.0;

/// Minimum number of aftershocks (pooled over all sequences) for [`fit`].
pub const MIN_AFTERSHOCKS: usize = 10;

/// One mainshock and its aftershocks, as indices into the event slice passed to [`sequences`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sequence {
    /// Index of the mainshock.
    pub mainshock: usize,
    /// Indices of its aftershocks, in time order.
    pub aftershocks: Vec<usize>,
}

/// Omori fit `n(t) = c/(1+t)^p` of the pooled waiting times (Eq. 5.3).
#[derive(Debug, Clone, PartialEq)]
pub struct OmoriFit {
    /// Maximum-likelihood exponent (thesis: 1.57 for λ = 1, 1.61 for λ = 2.3 V, 0.83 for 2.3 H).
    pub p: f64,
    /// Standard error of `p` from the observed Fisher information.
    pub p_se: f64,
    /// Amplitude `1/Z(p)` of the normalised waiting-time density `c/(1+t)^p`.
    pub c: f64,
    /// Time scale the waiting times were divided by (1 for [`fit_waiting_times`], whose input is
    /// already dimensionless).
    pub time_scale: f64,
    /// Dimensionless truncation `t_max / time_scale` used, if any.
    pub t_max: Option<f64>,
    /// Number of sequences (mainshocks), including those without aftershocks; `None` when the
    /// fit was made from bare waiting times ([`fit_waiting_times`]).
    pub n_sequences: Option<usize>,
    /// Number of aftershock waiting times used in the fit.
    pub n_aftershocks: usize,
    /// Number of waiting times left out because they exceed `t_max`.
    pub n_beyond_t_max: usize,
}

impl OmoriFit {
    /// The fitted density `c/(1+t)^p` at dimensionless waiting time `t`.
    pub fn density(&self, t: f64) -> f64 {
        self.c * (1.0 + t).powf(-self.p)
    }
}

/// Split a time-ordered event list into mainshock/aftershock sequences by the thesis's rule
/// (Sec. 5.5): the first event is a mainshock; an event with
/// `energy < mainshock_energy / MAINSHOCK_FACTOR` is an aftershock of the current mainshock;
/// any other event becomes the new mainshock.
///
/// Events with a non-finite time or a non-finite or negative energy are ignored (they belong to
/// no sequence); indices in the result refer to the input slice. Time order is not checked here
/// ([`waiting_times`] does).
pub fn sequences(events: &[(f64, f64)]) -> Vec<Sequence> {
    let mut out: Vec<Sequence> = Vec::new();
    let mut main_energy = f64::NAN;
    for (i, &(t, e)) in events.iter().enumerate() {
        if !(t.is_finite() && e.is_finite() && e >= 0.0) {
            continue;
        }
        match out.last_mut() {
            Some(seq) if e < main_energy / MAINSHOCK_FACTOR => seq.aftershocks.push(i),
            _ => {
                out.push(Sequence {
                    mainshock: i,
                    aftershocks: Vec::new(),
                });
                main_energy = e;
            }
        }
    }
    out
}

fn check_scale(name: &'static str, value: f64) -> Result<(), FitError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(FitError::InvalidParameter {
            name,
            value,
            expected: "a positive finite number",
        })
    }
}

/// The valid events' times must not decrease.
fn check_time_order(events: &[(f64, f64)]) -> Result<(), FitError> {
    let mut last = f64::NEG_INFINITY;
    for (i, &(t, e)) in events.iter().enumerate() {
        if !(t.is_finite() && e.is_finite() && e >= 0.0) {
            continue;
        }
        if t < last {
            return Err(FitError::NotIncreasing {
                what: "event time",
                index: i,
            });
        }
        last = t;
    }
    Ok(())
}

/// Dimensionless waiting times `(t_aftershock − t_mainshock) / time_scale` of all aftershocks,
/// sequence by sequence, and the number of sequences.
fn pooled_waiting_times(
    events: &[(f64, f64)],
    time_scale: f64,
) -> Result<(Vec<f64>, usize), FitError> {
    check_scale("time_scale", time_scale)?;
    check_time_order(events)?;
    let seqs = sequences(events);
    let w = seqs
        .iter()
        .flat_map(|s| {
            let t0 = events[s.mainshock].0;
            s.aftershocks
                .iter()
                .map(move |&a| (events[a].0 - t0) / time_scale)
        })
        .collect();
    Ok((w, seqs.len()))
}

/// Waiting times of all aftershocks since their mainshock (see [`sequences`]), divided by
/// `time_scale`, pooled over sequences in time order.
///
/// # Errors
/// [`FitError::InvalidParameter`] for a non-positive or non-finite `time_scale`,
/// [`FitError::NotIncreasing`] if the (valid) event times decrease.
pub fn waiting_times(events: &[(f64, f64)], time_scale: f64) -> Result<Vec<f64>, FitError> {
    pooled_waiting_times(events, time_scale).map(|(w, _)| w)
}

/// Waiting times of all aftershocks counted from the *end* of their mainshock:
/// `(t_aftershock − t_mainshock − d_mainshock) / time_scale`, with `durations[i]` the duration of
/// `events[i]`. Sec. 5.5 measures "the time after the mainshock" without saying from which end
/// of it; [`waiting_times`] counts from its start. An event lasting `d` shifts every one of its
/// aftershocks' waiting times by `d`, which moves the rising part of `n(t)` (waiting times
/// shorter than the mainshock) and, through the `1` in `1 + t`, the fitted `p`.
///
/// # Errors
/// [`FitError::LengthMismatch`] if `durations` and `events` differ in length,
/// [`FitError::InvalidParameter`] for a negative or non-finite duration of a valid event or an
/// aftershock that starts before its mainshock ends (overlapping events), otherwise as
/// [`waiting_times`].
pub fn waiting_times_since_end(
    events: &[(f64, f64)],
    durations: &[f64],
    time_scale: f64,
) -> Result<Vec<f64>, FitError> {
    if durations.len() != events.len() {
        return Err(FitError::LengthMismatch {
            what: "events and durations",
            left: events.len(),
            right: durations.len(),
        });
    }
    check_scale("time_scale", time_scale)?;
    check_time_order(events)?;
    let mut out = Vec::new();
    for s in sequences(events) {
        let d = durations[s.mainshock];
        if !(d.is_finite() && d >= 0.0) {
            return Err(FitError::InvalidParameter {
                name: "mainshock duration",
                value: d,
                expected: "a non-negative finite number",
            });
        }
        let end = events[s.mainshock].0 + d;
        for &a in &s.aftershocks {
            let w = events[a].0 - end;
            if w < 0.0 {
                return Err(FitError::InvalidParameter {
                    name: "aftershock start minus mainshock end",
                    value: w,
                    expected:
                        "events that do not overlap (an aftershock starts after its mainshock ends)",
                });
            }
            out.push(w / time_scale);
        }
    }
    Ok(out)
}

/// The distribution `n(t)` of dimensionless waiting times on logarithmic bins (thesis Fig. 5.9):
/// [`log_binned`] with `bins_per_decade` bins per decade, its density normalised by the number
/// of *all* waiting times (zero waiting times cannot be placed on a logarithmic axis and are left
/// out of the bins but counted in the normalisation), so it estimates the density fitted by
/// [`fit`] and can be compared with [`OmoriFit::density`].
///
/// # Errors
/// As [`waiting_times`].
pub fn waiting_time_distribution(
    events: &[(f64, f64)],
    time_scale: f64,
    bins_per_decade: usize,
) -> Result<Vec<Bin>, FitError> {
    let w = waiting_times(events, time_scale)?;
    let positive = w.iter().filter(|&&t| t > 0.0).count();
    let mut bins = log_binned(&w, bins_per_decade);
    let scale = positive as f64 / w.len().max(1) as f64;
    for b in &mut bins {
        b.density *= scale;
    }
    Ok(bins)
}

/// Mean of `s ∈ [0, 1]` under the density `∝ exp(−x s)`: `1/x − 1/(eˣ − 1)`, stable near 0.
fn tilted_mean(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        0.5 - x / 12.0 + x * x * x / 720.0
    } else {
        1.0 / x - 1.0 / x.exp_m1()
    }
}

/// Variance of `s ∈ [0, 1]` under the density `∝ exp(−x s)`: `1/x² − 1/(4 sinh²(x/2))`.
fn tilted_var(x: f64) -> f64 {
    if x.abs() < 1e-2 {
        let x2 = x * x;
        1.0 / 12.0 - x2 / 240.0 + x2 * x2 / 6048.0
    } else {
        let s = (0.5 * x).sinh();
        1.0 / (x * x) - 1.0 / (4.0 * s * s)
    }
}

/// Maximum-likelihood fit of Omori's law (Eq. 5.3) to the aftershock waiting times of
/// [`sequences`], in units of `time_scale` (see the module documentation).
///
/// With `u = ln(1+t)`, the density `(1+t)^-p / Z` becomes an exponential density of `u` with rate
/// `p − 1`, truncated at `L = ln(1 + t_max/time_scale)` if `t_max` is given. Hence:
///
/// * `t_max = None`: `p̂ = 1 + n / Σ ln(1+tᵢ)` in closed form, `se = (p̂−1)/√n`, `c = p̂ − 1`;
/// * `t_max = Some(T)` (same units as the event times): `p̂` solves the one-dimensional
///   likelihood equation `E_p[u] = ū` (a monotone function of `p`, solved by bisection), and
///   `se = 1/√(n · Var_p[u])` from the observed information. Waiting times beyond `T` are left
///   out and counted in `n_beyond_t_max`. A natural `T` is the largest waiting time, or the
///   longest sequence duration.
///
/// # Errors
/// [`FitError::InvalidParameter`] for a bad `time_scale` or `t_max`,
/// [`FitError::NotIncreasing`] for unordered events, [`FitError::TooFewEvents`] with fewer than
/// [`MIN_AFTERSHOCKS`] waiting times, [`FitError::Degenerate`] if all waiting times are zero (or,
/// truncated, all at `t_max`).
pub fn fit(
    events: &[(f64, f64)],
    time_scale: f64,
    t_max: Option<f64>,
) -> Result<OmoriFit, FitError> {
    let (w, n_sequences) = pooled_waiting_times(events, time_scale)?;
    if let Some(t) = t_max {
        check_scale("t_max", t)?;
    }
    let mut f = fit_waiting_times(&w, t_max.map(|t| t / time_scale))?;
    f.time_scale = time_scale;
    f.n_sequences = Some(n_sequences);
    Ok(f)
}

/// Maximum-likelihood Omori fit (as [`fit`]) of waiting times that are already dimensionless,
/// e.g. pooled from several runs' [`waiting_times`] so that no sequence spans two runs.
/// `t_max`, if given, is dimensionless too.
///
/// # Errors
/// [`FitError::NonFinite`] or [`FitError::InvalidParameter`] for a non-finite or negative
/// waiting time, otherwise as [`fit`].
pub fn fit_waiting_times(waiting_times: &[f64], t_max: Option<f64>) -> Result<OmoriFit, FitError> {
    check_waiting_times(waiting_times, t_max)?;
    let w = waiting_times;
    let total = w.len();
    let used: Vec<f64> = match t_max {
        Some(tm) => w.iter().copied().filter(|&t| t <= tm).collect(),
        None => w.to_vec(),
    };
    let n = used.len();
    if n < MIN_AFTERSHOCKS {
        return Err(FitError::TooFewEvents {
            got: n,
            need: MIN_AFTERSHOCKS,
        });
    }
    let nf = n as f64;
    let mean_u = used.iter().map(|t| t.ln_1p()).sum::<f64>() / nf;
    if mean_u.is_nan() || mean_u <= 0.0 {
        return Err(FitError::Degenerate("all waiting times are zero"));
    }
    let (p, p_se, c) = match t_max {
        None => {
            let beta = 1.0 / mean_u;
            (1.0 + beta, beta / nf.sqrt(), beta)
        }
        Some(tm) => truncated_fit(mean_u, tm, nf)?,
    };
    Ok(OmoriFit {
        p,
        p_se,
        c,
        time_scale: 1.0,
        t_max,
        n_sequences: None,
        n_aftershocks: n,
        n_beyond_t_max: total - n,
    })
}

/// The waiting times are finite and non-negative, `t_max` a valid scale.
fn check_waiting_times(waiting_times: &[f64], t_max: Option<f64>) -> Result<(), FitError> {
    for (i, &t) in waiting_times.iter().enumerate() {
        if !t.is_finite() {
            return Err(FitError::NonFinite {
                what: "waiting time",
                index: i,
            });
        }
        if t < 0.0 {
            return Err(FitError::InvalidParameter {
                name: "waiting time",
                value: t,
                expected: "a non-negative number",
            });
        }
    }
    if let Some(t) = t_max {
        check_scale("dimensionless t_max", t)?;
    }
    Ok(())
}

/// (p, its standard error, c) of the waiting-time law truncated at `tm`, from the mean
/// `mean_u` of ln(1 + t) over `nf` waiting times: the tilted exponential's mean matched by
/// bisection.
fn truncated_fit(mean_u: f64, tm: f64, nf: f64) -> Result<(f64, f64, f64), FitError> {
    let l = tm.ln_1p();
    let r = mean_u / l;
    if r.is_nan() || r >= 1.0 {
        return Err(FitError::Degenerate("all waiting times are at t_max"));
    }
    // tilted_mean is decreasing from 1 (x → −∞) to 0 (x → ∞); bracket and bisect.
    let (mut lo, mut hi) = (-1.0_f64, 1.0_f64);
    while tilted_mean(lo) <= r && lo > -1e12 {
        lo *= 2.0;
    }
    while tilted_mean(hi) >= r && hi < 1e12 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        if tilted_mean(mid) > r {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let x = 0.5 * (lo + hi);
    let var_u = l * l * tilted_var(x);
    // Z = ∫₀ᴸ e^{−βu} du = L (1 − e^{−x})/x with x = βL.
    let z = if x.abs() < 1e-8 {
        l * (1.0 - 0.5 * x)
    } else {
        l * (-(-x).exp_m1()) / x
    };
    Ok((1.0 + x / l, 1.0 / (nf * var_u).sqrt(), 1.0 / z))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Waiting time from (p−1)(1+t)^−p by inverse transform.
    fn lomax(rng: &mut ChaCha8Rng, p: f64) -> f64 {
        let u: f64 = rng.random();
        (1.0 - u).powf(-1.0 / (p - 1.0)) - 1.0
    }

    /// Waiting time from (1+t)^−p truncated to [0, tm].
    fn truncated(rng: &mut ChaCha8Rng, p: f64, tm: f64) -> f64 {
        let l = tm.ln_1p();
        let x = (p - 1.0) * l;
        let v: f64 = rng.random();
        let s = if x.abs() < 1e-12 {
            v
        } else {
            -(-v * (-(-x).exp_m1())).ln_1p() / x
        };
        (s * l).exp_m1()
    }

    /// Catalogue of `n_seq` sequences with `per_seq` aftershocks each; waiting times (in units of
    /// `scale`) from `draw`, sorted within each sequence; mainshocks well separated.
    fn catalogue(
        rng: &mut ChaCha8Rng,
        n_seq: usize,
        per_seq: usize,
        scale: f64,
        mut draw: impl FnMut(&mut ChaCha8Rng) -> f64,
    ) -> Vec<(f64, f64)> {
        let mut events = Vec::new();
        let mut t0 = 0.0;
        for _ in 0..n_seq {
            let e_main = 1e6 * (1.0 + rng.random::<f64>());
            events.push((t0, e_main));
            let mut ws: Vec<f64> = (0..per_seq).map(|_| draw(rng)).collect();
            ws.sort_by(f64::total_cmp);
            for w in &ws {
                let e = 1e5 * rng.random::<f64>(); // below a tenth of any mainshock
                events.push((t0 + w * scale, e));
            }
            t0 += ws.last().copied().unwrap_or(0.0) * scale + 1.0;
        }
        events
    }

    #[test]
    fn sequence_rule_on_a_hand_made_list() {
        let events = [
            (0.0, 100.0), // 0: mainshock
            (1.0, 5.0),   // 1: aftershock (5 < 10)
            (2.0, 9.999), // 2: aftershock
            (3.0, 10.0),  // 3: exactly a tenth → new mainshock
            (4.0, 0.999), // 4: aftershock of 3 (< 1)
            (5.0, 1.0),   // 5: exactly a tenth of 10 → new mainshock
            (6.0, 50.0),  // 6: larger → new mainshock
            (7.0, 4.0),   // 7: aftershock of 6
            (8.0, 0.0),   // 8: zero energy: aftershock of 6
        ];
        let s = sequences(&events);
        let got: Vec<(usize, Vec<usize>)> = s
            .into_iter()
            .map(|q| (q.mainshock, q.aftershocks))
            .collect();
        assert_eq!(
            got,
            vec![(0, vec![1, 2]), (3, vec![4]), (5, vec![]), (6, vec![7, 8]),]
        );
        // Waiting times are measured from the mainshock.
        let w = waiting_times(&events, 2.0).unwrap();
        assert_eq!(w, vec![0.5, 1.0, 0.5, 0.5, 1.0]);
        // A tenth computed by division is also exactly at the threshold.
        let e0 = 3.0_f64;
        let s = sequences(&[(0.0, e0), (1.0, e0 / 10.0), (2.0, e0 / 100.0 * 0.999)]);
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].aftershocks, vec![2]);
        // Invalid events are ignored.
        let s = sequences(&[(0.0, f64::NAN), (1.0, 100.0), (f64::NAN, 1.0), (2.0, -1.0)]);
        assert_eq!(
            s,
            vec![Sequence {
                mainshock: 1,
                aftershocks: vec![]
            }]
        );
        assert!(sequences(&[]).is_empty());
    }

    #[test]
    fn waiting_times_since_the_mainshocks_end() {
        // Two sequences: mainshock 0 lasts 1.5, mainshock 3 lasts 0.5.
        let events = [
            (0.0, 100.0),
            (2.0, 5.0),
            (4.0, 1.0),
            (5.0, 50.0),
            (6.0, 1.0),
        ];
        let durations = [1.5, 0.2, 0.2, 0.5, 0.1];
        let w = waiting_times_since_end(&events, &durations, 0.5).unwrap();
        assert_eq!(w, vec![1.0, 5.0, 1.0]);
        assert_eq!(waiting_times(&events, 0.5).unwrap(), vec![4.0, 8.0, 2.0]);
        assert!(matches!(
            waiting_times_since_end(&events, &durations[..4], 1.0),
            Err(FitError::LengthMismatch { .. })
        ));
        // A mainshock still going on when its "aftershock" starts is not a catalogue.
        let long = [3.0, 0.2, 0.2, 0.5, 0.1];
        assert!(matches!(
            waiting_times_since_end(&events, &long, 1.0),
            Err(FitError::InvalidParameter { .. })
        ));
        let bad = [f64::NAN, 0.2, 0.2, 0.5, 0.1];
        assert!(waiting_times_since_end(&events, &bad, 1.0).is_err());
    }

    #[test]
    fn counting_from_the_start_biases_p_when_mainshocks_last() {
        // Aftershocks drawn from Omori's law with p = 1.6 counted from each mainshock's end,
        // mainshocks lasting 3 time units: the end-origin fit recovers p, the start-origin one
        // sees every waiting time shifted by 3 and a flatter law.
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (p, d) = (1.6, 3.0);
        let mut events = Vec::new();
        let mut durations = Vec::new();
        let mut t0 = 0.0;
        for _ in 0..400 {
            events.push((t0, 1e6));
            durations.push(d);
            let mut ws: Vec<f64> = (0..10).map(|_| lomax(&mut rng, p)).collect();
            ws.sort_by(f64::total_cmp);
            for w in &ws {
                events.push((t0 + d + w, 1e4));
                durations.push(0.0);
            }
            t0 += d + ws.last().copied().unwrap_or(0.0) + 1.0;
        }
        let from_end = waiting_times_since_end(&events, &durations, 1.0).unwrap();
        let fit_end = fit_waiting_times(&from_end, None).unwrap();
        assert!(
            (fit_end.p - p).abs() < 3.0 * fit_end.p_se,
            "end-origin p {} ± {}",
            fit_end.p,
            fit_end.p_se
        );
        let fit_start = fit(&events, 1.0, None).unwrap();
        assert!(
            fit_start.p < p - 10.0 * fit_start.p_se,
            "start-origin p {} ± {}",
            fit_start.p,
            fit_start.p_se
        );
    }

    #[test]
    fn untruncated_mle_recovers_p() {
        for (k, &p) in [1.3, 1.6, 2.0].iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(40 + k as u64);
            let scale = 128.0;
            let events = catalogue(&mut rng, 50, 40, scale, |r| lomax(r, p));
            let f = fit(&events, scale, None).unwrap();
            eprintln!("p {p}: {f:?}");
            assert_eq!(f.n_sequences, Some(50));
            // The same fit from the bare, dimensionless waiting times.
            let g = fit_waiting_times(&waiting_times(&events, scale).unwrap(), None).unwrap();
            assert_eq!((g.p, g.p_se, g.c, g.n_sequences), (f.p, f.p_se, f.c, None));
            assert_eq!(f.n_aftershocks, 2000);
            assert!((f.p - p).abs() < 3.0 * f.p_se, "p {p}: {f:?}");
            assert!((f.c - (f.p - 1.0)).abs() < 1e-12);
            // The binned distribution follows the fitted density where it is well sampled.
            let bins = waiting_time_distribution(&events, scale, 4).unwrap();
            let mass: f64 = bins.iter().map(|b| b.density * (b.hi - b.lo)).sum();
            assert!(mass <= 1.0 + 1e-12);
            for b in bins.iter().filter(|b| b.count >= 100) {
                let ratio = b.density / f.density(b.centre);
                assert!((0.7..1.4).contains(&ratio), "bin {b:?}: ratio {ratio}");
            }
        }
    }

    #[test]
    fn truncated_mle_recovers_p_including_below_one() {
        for (k, &p) in [0.83, 1.0, 1.3, 1.6, 2.0].iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(60 + k as u64);
            let tm = 1000.0;
            let events = catalogue(&mut rng, 40, 50, 1.0, |r| truncated(r, p, tm));
            let f = fit(&events, 1.0, Some(tm)).unwrap();
            eprintln!("truncated p {p}: {f:?}");
            assert_eq!(f.n_beyond_t_max, 0);
            assert!((f.p - p).abs() < 3.0 * f.p_se, "p {p}: {f:?}");
            // c normalises the truncated density: ∫₀^tm c (1+t)^−p dt = 1.
            let integral = if (f.p - 1.0).abs() < 1e-12 {
                f.c * tm.ln_1p()
            } else {
                f.c * ((1.0 + tm).powf(1.0 - f.p) - 1.0) / (1.0 - f.p)
            };
            assert!((integral - 1.0).abs() < 1e-9, "integral {integral}");
        }
    }

    #[test]
    fn standard_error_has_nominal_coverage() {
        // 200 catalogues of 200 aftershocks with p = 1.6, untruncated.
        let mut within = 0;
        for seed in 0..200 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let events = catalogue(&mut rng, 10, 20, 1.0, |r| lomax(r, 1.6));
            let f = fit(&events, 1.0, None).unwrap();
            within += ((f.p - 1.6).abs() <= f.p_se) as usize;
        }
        let cov = within as f64 / 200.0;
        eprintln!("Omori 1σ coverage {cov}");
        assert!((0.6..=0.76).contains(&cov), "coverage {cov}");
    }

    #[test]
    fn errors() {
        let ev = [(0.0, 100.0), (1.0, 1.0), (0.5, 1.0)];
        assert_eq!(
            waiting_times(&ev, 1.0),
            Err(FitError::NotIncreasing {
                what: "event time",
                index: 2
            })
        );
        assert!(matches!(
            fit(&[(0.0, 1.0)], 0.0, None),
            Err(FitError::InvalidParameter { .. })
        ));
        let ev: Vec<(f64, f64)> = (0..5)
            .map(|i| (i as f64, if i == 0 { 1e3 } else { 1.0 }))
            .collect();
        assert_eq!(
            fit(&ev, 1.0, None),
            Err(FitError::TooFewEvents { got: 4, need: 10 })
        );
        let ev: Vec<(f64, f64)> = (0..20)
            .map(|i| (0.0, if i == 0 { 1e3 } else { 1.0 }))
            .collect();
        assert!(matches!(fit(&ev, 1.0, None), Err(FitError::Degenerate(_))));
        assert!(matches!(
            fit(&ev, 1.0, Some(-1.0)),
            Err(FitError::InvalidParameter { .. })
        ));
        assert!(matches!(
            fit_waiting_times(&[1.0, -1.0], None),
            Err(FitError::InvalidParameter { .. })
        ));
        assert_eq!(
            fit_waiting_times(&[1.0, f64::NAN], None),
            Err(FitError::NonFinite {
                what: "waiting time",
                index: 1
            })
        );
    }
}
