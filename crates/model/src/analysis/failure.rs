//! Failure probability given the state before an avalanche (thesis Sec. 5.6, Eq. 5.4,
//! Figs. 5.12–5.13).
//!
//! The thesis discretises the stress–strain record into equal strain increments `dγ` (0.0016,
//! i.e. `dt = dγ/γ̇ = 128 s`), computes the stiffness `Δτ/Δγ` of every increment, and asks how
//! likely an avalanche `A_E` is to follow a given stiffness (or a given force ratio `F_s/F_n`).
//! It obtains `P(A_E | x)` by Bayes' theorem (Eq. 5.4),
//! `P(A_E | x) = P(x | A_E) · P(A_E) / P(x)`, from the histogram of `x` over the increments that
//! precede an event, `P(A_E)` = events / increments, and the histogram of `x` over all
//! increments. On a histogram this reduces exactly to "events in the bin / increments in the
//! bin", which [`conditional`] computes both ways.
//!
//! Convention (the thesis: "identifying the time t before an avalanche and calculating the
//! stiffness value for the interval t − dt to t"): the caller gives the grid `γ_0 < γ_1 < … <
//! γ_{N}` (resampled to equal increments) and the start strains of the events. Increment `k`
//! (from `γ_k` to `γ_{k+1}`) *precedes* an event starting at `γ_e` if
//! `γ_{k+1} < γ_e ≤ γ_{k+2}` (for the last increment, `γ_N < γ_e ≤ γ_N + (γ_N − γ_{N−1})`):
//! `γ_{k+1}` is the last grid point strictly before the event, so the increment's stress change
//! contains no part of the drop. Its stiffness is `(τ_{k+1} − τ_k)/(γ_{k+1} − γ_k)` and its force
//! ratio is the value at its end, `F_s/F_n` at `γ_{k+1}`. Events that start at or before `γ_1`
//! or after the last window have no preceding increment and are left out (counted).

#![warn(missing_docs)]

use super::power_law::{least_squares, FitError};

/// Minimum number of increments (`N`) for a conditional probability.
pub const MIN_INCREMENTS: usize = 10;
/// Fewest events a failure-probability fit takes.
pub const MIN_EVENTS: usize = 10;

/// How the conditioning variable is binned.
#[derive(Debug, Clone, PartialEq)]
pub enum Binning {
    /// `bins` equal-width bins spanning the finite values; centres are midpoints.
    Linear(usize),
    /// `bins` logarithmic bins spanning the positive finite values (non-positive values fall in
    /// no bin but still count in `P(x)`'s normalisation); centres are geometric means. Suited to
    /// the stiffness, whose `P(A_E | x)` the thesis finds logarithmic in `x`.
    Log(usize),
    /// Explicit strictly increasing edges; centres are midpoints. Values outside fall in no bin.
    Edges(Vec<f64>),
    /// Explicit strictly increasing positive edges; centres are geometric means.
    LogEdges(Vec<f64>),
}

/// One bin of a conditional probability.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionalBin {
    /// Lower edge (inclusive).
    pub lo: f64,
    /// Upper edge (exclusive, except for the last bin).
    pub hi: f64,
    /// Bin centre (midpoint or geometric mean, see [`Binning`]).
    pub centre: f64,
    /// Number of increments with `x` in the bin.
    pub n_increments: usize,
    /// Number of events preceded by an increment with `x` in the bin.
    pub n_events: usize,
    /// `P(x ∈ bin | A_E)`: fraction of events whose preceding increment is in the bin.
    pub p_given: f64,
    /// `P(x ∈ bin)`: fraction of all increments in the bin.
    pub p_marginal: f64,
    /// `P(A_E | x ∈ bin) = p_given · p_event / p_marginal` (Eq. 5.4); `None` for an empty bin.
    pub p_event_given: Option<f64>,
}

/// Conditional failure probability `P(A_E | x)` on a histogram of `x` (Eq. 5.4).
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionalProbability {
    /// The bins, in increasing `x`.
    pub bins: Vec<ConditionalBin>,
    /// `P(A_E)` = number of events / number of increments (both over increments with finite `x`).
    pub p_event: f64,
    /// Number of increments with a finite `x`.
    pub n_increments: usize,
    /// Number of events attributed to those increments.
    pub n_events: usize,
    /// Largest number of events preceded by one increment. If it exceeds 1, `P(A_E | x)` is an
    /// expected number of events per increment rather than a probability: choose a smaller `dγ`.
    pub max_events_per_increment: usize,
}

/// Least-squares fit `P(A_E | x) ≈ a + q · log10(x)` (thesis Sec. 5.6: "P ~ q log(Δτ/Δγ)").
#[derive(Debug, Clone, PartialEq)]
pub struct LogDecayFit {
    /// Slope per decade of `x` (base-10 logarithm), in the units of `P(A_E | x)`: events per
    /// increment, since the thesis defines `P(A_E)` as avalanches over increments (Sec. 5.6),
    /// which exceeds 1 where increments hold several events (about 10 per increment at the
    /// thesis's rate on the 16×16 cell). In those units the thesis's `q = −42.1` for λ = 1 needs
    /// no per-cent reading; the thesis does not say which logarithm it uses.
    pub q: f64,
    /// Ordinary least-squares standard error of `q`.
    pub q_se: f64,
    /// Intercept `a`: `P(A_E | x = 1)`.
    pub a: f64,
    /// Standard error of `a`.
    pub a_se: f64,
    /// Number of bins used.
    pub n_bins: usize,
}

/// Events attributed to increments by the convention of the module documentation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Attribution {
    /// `per_increment[k]`: number of events that increment `k` precedes (length `N`).
    pub per_increment: Vec<usize>,
    /// Events with no preceding increment on the grid (before `γ_1`, after the last window, or
    /// with a non-finite start strain).
    pub n_outside: usize,
}

fn check_grid(strain: &[f64]) -> Result<(), FitError> {
    if strain.len() < MIN_INCREMENTS + 1 {
        return Err(FitError::TooFewEvents {
            got: strain.len().saturating_sub(1),
            need: MIN_INCREMENTS,
        });
    }
    for (i, g) in strain.iter().enumerate() {
        if !g.is_finite() {
            return Err(FitError::NonFinite {
                what: "strain",
                index: i,
            });
        }
        if i > 0 && strain[i] <= strain[i - 1] {
            return Err(FitError::NotIncreasing {
                what: "strain",
                index: i,
            });
        }
    }
    Ok(())
}

/// Stiffness `Δτ/Δγ = (τ_{k+1} − τ_k)/(γ_{k+1} − γ_k)` of every increment (length `N`).
/// `stress` may be the shear stress `τ` or the shear force `F_s` (the thesis's Fig. 5.11); the
/// units of the stiffness follow.
///
/// # Errors
/// [`FitError::LengthMismatch`], [`FitError::TooFewEvents`] with fewer than
/// [`MIN_INCREMENTS`] increments, [`FitError::NonFinite`] / [`FitError::NotIncreasing`] for a bad
/// strain grid. Non-finite stresses give non-finite stiffnesses, which [`conditional`] skips.
pub fn stiffness(strain: &[f64], stress: &[f64]) -> Result<Vec<f64>, FitError> {
    if strain.len() != stress.len() {
        return Err(FitError::LengthMismatch {
            what: "strain and stress",
            left: strain.len(),
            right: stress.len(),
        });
    }
    check_grid(strain)?;
    Ok(strain
        .windows(2)
        .zip(stress.windows(2))
        .map(|(g, t)| (t[1] - t[0]) / (g[1] - g[0]))
        .collect())
}

/// Attribute each event start strain to the increment that precedes it (see the module
/// documentation for the exact window `γ_{k+1} < γ_e ≤ γ_{k+2}`). Event strains need not be
/// sorted.
///
/// # Errors
/// As [`stiffness`] for the grid.
pub fn attribute_events(strain: &[f64], event_strains: &[f64]) -> Result<Attribution, FitError> {
    check_grid(strain)?;
    let n = strain.len() - 1; // increments
    let last = strain[n];
    let end = last + (last - strain[n - 1]);
    let mut per_increment = vec![0usize; n];
    let mut n_outside = 0;
    for &ge in event_strains {
        if !ge.is_finite() || ge > end {
            n_outside += 1;
            continue;
        }
        // j = index of the last grid point strictly below the event start.
        let j = strain.partition_point(|&g| g < ge);
        if j < 2 {
            n_outside += 1;
            continue;
        }
        per_increment[j - 2] += 1;
    }
    Ok(Attribution {
        per_increment,
        n_outside,
    })
}

/// Resolved bin edges and whether centres are geometric.
fn edges_for(binning: &Binning, x: &[f64]) -> Result<(Vec<f64>, bool), FitError> {
    let finite = x.iter().copied().filter(|v| v.is_finite());
    let make = |bins: usize, lo: f64, hi: f64, log: bool| -> Result<(Vec<f64>, bool), FitError> {
        if bins == 0 {
            return Err(FitError::InvalidParameter {
                name: "bins",
                value: 0.0,
                expected: "at least 1",
            });
        }
        // lo, hi are ±∞ when there are no values, never NaN.
        if hi <= lo {
            return Err(FitError::Degenerate("all values of x are equal"));
        }
        let edges = (0..=bins)
            .map(|i| {
                let f = i as f64 / bins as f64;
                if i == bins {
                    hi
                } else if log {
                    (lo.ln() + f * (hi.ln() - lo.ln())).exp()
                } else {
                    lo + f * (hi - lo)
                }
            })
            .collect();
        Ok((edges, log))
    };
    let checked = |edges: &[f64], log: bool| -> Result<(Vec<f64>, bool), FitError> {
        if edges.len() < 2 {
            return Err(FitError::InvalidParameter {
                name: "number of edges",
                value: edges.len() as f64,
                expected: "at least 2",
            });
        }
        for (i, e) in edges.iter().enumerate() {
            if !e.is_finite() || (log && *e <= 0.0) {
                return Err(FitError::InvalidParameter {
                    name: "bin edge",
                    value: *e,
                    expected: if log { "positive and finite" } else { "finite" },
                });
            }
            if i > 0 && edges[i] <= edges[i - 1] {
                return Err(FitError::NotIncreasing {
                    what: "bin edges",
                    index: i,
                });
            }
        }
        Ok((edges.to_vec(), log))
    };
    match binning {
        Binning::Linear(bins) => {
            let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            make(*bins, lo, hi, false)
        }
        Binning::Log(bins) => {
            let (lo, hi) = finite
                .filter(|&v| v > 0.0)
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(v), b.max(v))
                });
            make(*bins, lo, hi, true)
        }
        Binning::Edges(e) => checked(e, false),
        Binning::LogEdges(e) => checked(e, true),
    }
}

/// `P(A_E | x)` by Bayes' theorem (Eq. 5.4) for a conditioning variable `x[k]` given per
/// increment (e.g. from [`stiffness`]) and the number of events `events[k]` each increment
/// precedes (from [`attribute_events`]).
///
/// Increments with a non-finite `x` are left out entirely (from `P(x)`, `P(A_E)` and
/// `P(x | A_E)`), so the three distributions refer to the same population and Eq. 5.4 equals the
/// direct ratio `n_events / n_increments` of each bin, to rounding.
///
/// # Errors
/// [`FitError::LengthMismatch`], [`FitError::TooFewEvents`] with fewer than
/// [`MIN_INCREMENTS`] finite increments or no event at all, binning errors
/// ([`FitError::InvalidParameter`], [`FitError::NotIncreasing`], [`FitError::Degenerate`]).
pub fn conditional(
    x: &[f64],
    events: &[usize],
    binning: &Binning,
) -> Result<ConditionalProbability, FitError> {
    if x.len() != events.len() {
        return Err(FitError::LengthMismatch {
            what: "x and events per increment",
            left: x.len(),
            right: events.len(),
        });
    }
    let (n_inc, n_ev, max_ev) = x
        .iter()
        .zip(events)
        .filter(|(v, _)| v.is_finite())
        .fold((0usize, 0usize, 0usize), |(a, b, c), (_, &e)| {
            (a + 1, b + e, c.max(e))
        });
    if n_inc < MIN_INCREMENTS {
        return Err(FitError::TooFewEvents {
            got: n_inc,
            need: MIN_INCREMENTS,
        });
    }
    if n_ev == 0 {
        return Err(FitError::TooFewEvents { got: 0, need: 1 });
    }
    let (edges, geometric) = edges_for(binning, x)?;
    let nb = edges.len() - 1;
    let mut inc = vec![0usize; nb];
    let mut ev = vec![0usize; nb];
    let (first, last) = (edges[0], edges[nb]);
    for (&v, &e) in x.iter().zip(events) {
        if !v.is_finite() || v < first || v > last {
            continue;
        }
        // Bin b with edges[b] ≤ v < edges[b+1]; the last bin is closed.
        let b = (edges.partition_point(|&g| g <= v) - 1).min(nb - 1);
        inc[b] += 1;
        ev[b] += e;
    }
    let p_event = n_ev as f64 / n_inc as f64;
    let bins = (0..nb)
        .map(|b| {
            let (lo, hi) = (edges[b], edges[b + 1]);
            let p_given = ev[b] as f64 / n_ev as f64;
            let p_marginal = inc[b] as f64 / n_inc as f64;
            ConditionalBin {
                lo,
                hi,
                centre: if geometric {
                    (lo * hi).sqrt()
                } else {
                    0.5 * (lo + hi)
                },
                n_increments: inc[b],
                n_events: ev[b],
                p_given,
                p_marginal,
                p_event_given: (inc[b] > 0).then(|| p_given * p_event / p_marginal),
            }
        })
        .collect();
    Ok(ConditionalProbability {
        bins,
        p_event,
        n_increments: n_inc,
        n_events: n_ev,
        max_events_per_increment: max_ev,
    })
}

/// `P(A_E | Δτ/Δγ)` (thesis Fig. 5.12a) from a stress–strain record on strain increments and the
/// event start strains: [`stiffness`], [`attribute_events`], then [`conditional`].
///
/// # Errors
/// As those functions.
pub fn stiffness_conditional(
    strain: &[f64],
    stress: &[f64],
    event_strains: &[f64],
    binning: &Binning,
) -> Result<ConditionalProbability, FitError> {
    let k = stiffness(strain, stress)?;
    let a = attribute_events(strain, event_strains)?;
    conditional(&k, &a.per_increment, binning)
}

/// `P(A_E | F_s/F_n)` (thesis Fig. 5.13a): the force ratio of increment `k` is its value at the
/// end of the increment, `force_ratio[k+1]`; otherwise as [`stiffness_conditional`].
///
/// # Errors
/// As [`stiffness_conditional`].
pub fn force_ratio_conditional(
    strain: &[f64],
    force_ratio: &[f64],
    event_strains: &[f64],
    binning: &Binning,
) -> Result<ConditionalProbability, FitError> {
    if strain.len() != force_ratio.len() {
        return Err(FitError::LengthMismatch {
            what: "strain and force ratio",
            left: strain.len(),
            right: force_ratio.len(),
        });
    }
    let a = attribute_events(strain, event_strains)?;
    conditional(&force_ratio[1..], &a.per_increment, binning)
}

/// Fit `P(A_E | x) ≈ a + q · log10(x)` by ordinary least squares over the bins with increments
/// and a positive centre (thesis Sec. 5.6: `P(A_E | Δτ/Δγ) ~ q log(Δτ/Δγ)`, `q = −42.1` for
/// λ = 1, `−28.6` for 2.3 V, `−30.78` for 2.3 H, in the thesis's units). `min_increments`
/// excludes bins with fewer increments than that (their ratio is too noisy); pass 1 to use all
/// non-empty bins.
///
/// # Errors
/// [`FitError::TooFewEvents`] with fewer than [`MIN_EVENTS`] events in all (a slope through a
/// handful of events is noise with an error bar); [`FitError::TooFewBins`] with fewer than 3
/// usable bins (or no spread in their centres).
pub fn log_decay(
    cp: &ConditionalProbability,
    min_increments: usize,
) -> Result<LogDecayFit, FitError> {
    let events: usize = cp.bins.iter().map(|b| b.n_events).sum();
    if events < MIN_EVENTS {
        return Err(FitError::TooFewEvents {
            got: events,
            need: MIN_EVENTS,
        });
    }
    let (x, y): (Vec<f64>, Vec<f64>) = cp
        .bins
        .iter()
        .filter(|b| b.n_increments >= min_increments.max(1) && b.centre > 0.0)
        .filter_map(|b| b.p_event_given.map(|p| (b.centre.log10(), p)))
        .unzip();
    let got = x.len();
    let (q, q_se, a, a_se) = least_squares(&x, &y).ok_or(FitError::TooFewBins { got, need: 3 })?;
    Ok(LogDecayFit {
        q,
        q_se,
        a,
        a_se,
        n_bins: got,
    })
}

/// Resample the series `values` (each parallel to the increasing `strain`) on the grid
/// `γ_0, γ_0 + dγ, …` up to the last strain, by linear interpolation: the equal increments the
/// thesis discretises its stress–strain record into (Sec. 5.6). Returns the grid and each
/// series on it; empty for no points.
pub fn resample(strain: &[f64], values: &[&[f64]], dgamma: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut grid = Vec::new();
    let mut out: Vec<Vec<f64>> = vec![Vec::new(); values.len()];
    let (Some(&first), Some(&last)) = (strain.first(), strain.last()) else {
        return (grid, out);
    };
    let n = strain.len();
    let mut k = 0;
    let mut x = first;
    while x <= last {
        while k + 1 < n && strain[k + 1] < x {
            k += 1;
        }
        let j = (k + 1).min(n - 1);
        let w = if strain[j] > strain[k] {
            (x - strain[k]) / (strain[j] - strain[k])
        } else {
            0.0
        };
        grid.push(x);
        for (o, v) in out.iter_mut().zip(values) {
            o.push(v[k] + w * (v[j] - v[k]));
        }
        x = first + grid.len() as f64 * dgamma;
    }
    (grid, out)
}

/// [`log_decay`] over the tail only: the bins from the most populated one (the mode of
/// `P(x)`) upwards, where the thesis fits its q (Sec. 5.6: "the coefficients of the tail of the
/// distributions").
///
/// # Errors
/// As [`log_decay`].
pub fn tail_log_decay(
    cp: &ConditionalProbability,
    min_increments: usize,
) -> Result<LogDecayFit, FitError> {
    let mode = cp
        .bins
        .iter()
        .enumerate()
        .max_by_key(|(_, b)| b.n_increments)
        .map_or(0, |(k, _)| k);
    let tail = ConditionalProbability {
        bins: cp.bins[mode..].to_vec(),
        ..cp.clone()
    };
    log_decay(&tail, min_increments)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const DG: f64 = 0.0016;

    /// Stress record whose increments have the given stiffnesses.
    fn record(stiff: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let strain: Vec<f64> = (0..=stiff.len()).map(|k| k as f64 * DG).collect();
        let mut stress = vec![1.0];
        for (k, s) in stiff.iter().enumerate() {
            stress.push(stress[k] + s * DG);
        }
        (strain, stress)
    }

    #[test]
    fn resampling_interpolates_on_equal_increments() {
        // Uneven samples of τ = 2 + 3γ and F_n = 1: the grid is γ_0 + k dγ up to the last
        // strain, and the line comes back exactly.
        let strain = [0.2, 0.2004, 0.2011, 0.2031, 0.2055];
        let tau: Vec<f64> = strain.iter().map(|g| 2.0 + 3.0 * g).collect();
        let ones = vec![1.0; strain.len()];
        let (grid, v) = resample(&strain, &[&tau, &ones], 0.001);
        assert_eq!(grid.len(), 6);
        for (k, g) in grid.iter().enumerate() {
            assert!((g - (0.2 + 0.001 * k as f64)).abs() < 1e-15);
            assert!((v[0][k] - (2.0 + 3.0 * g)).abs() < 1e-12);
            assert_eq!(v[1][k], 1.0);
        }
        assert!(resample(&[], &[&[]], 0.001).0.is_empty());
    }

    #[test]
    fn attribution_convention() {
        let strain: Vec<f64> = (0..=10).map(|k| k as f64).collect();
        let ev = [
            1.0,  // at γ_1: no complete increment ends strictly before → outside
            1.5,  // (γ_1, γ_2] → increment 0
            2.0,  // (γ_1, γ_2] → increment 0
            2.01, // (γ_2, γ_3] → increment 1
            10.5, // (γ_10, γ_10 + 1] → increment 9
            11.0, // still in the last window → increment 9
            11.5, // beyond → outside
            f64::NAN,
        ];
        let a = attribute_events(&strain, &ev).unwrap();
        assert_eq!(a.per_increment, vec![2, 1, 0, 0, 0, 0, 0, 0, 0, 2]);
        assert_eq!(a.n_outside, 3);
    }

    #[test]
    fn bayes_equals_direct_ratio_and_low_stiffness_fails_more() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 50_000;
        let (a_true, q_true) = (0.5, -0.15);
        let stiff: Vec<f64> = (0..n)
            .map(|_| 10f64.powf(3.0 * rng.random::<f64>()))
            .collect();
        let (strain, stress) = record(&stiff);
        // An event follows increment k with probability a + q log10(stiffness_k).
        let mut event_strains = Vec::new();
        for (k, s) in stiff.iter().enumerate() {
            if rng.random::<f64>() < a_true + q_true * s.log10() {
                event_strains.push(strain[k + 1] + DG * (0.01 + 0.98 * rng.random::<f64>()));
            }
        }
        let cp =
            stiffness_conditional(&strain, &stress, &event_strains, &Binning::Log(12)).unwrap();
        assert_eq!(cp.n_increments, n);
        assert_eq!(cp.n_events, event_strains.len());
        assert_eq!(cp.max_events_per_increment, 1);
        let total: usize = cp.bins.iter().map(|b| b.n_increments).sum();
        assert_eq!(total, n);
        for b in &cp.bins {
            let bayes = b.p_event_given.unwrap();
            let direct = b.n_events as f64 / b.n_increments as f64;
            assert!((bayes - direct).abs() < 1e-12, "{b:?}");
        }
        let first = cp.bins.first().unwrap().p_event_given.unwrap();
        let last = cp.bins.last().unwrap().p_event_given.unwrap();
        assert!(first > 0.4 && last < 0.1, "first {first}, last {last}");
        let fit = log_decay(&cp, 1).unwrap();
        eprintln!("{fit:?}");
        assert!((fit.q - q_true).abs() < 4.0 * fit.q_se, "{fit:?}");
        assert!((fit.a - a_true).abs() < 4.0 * fit.a_se, "{fit:?}");
    }

    #[test]
    fn log_decay_recovers_known_q_exactly() {
        // 1000 increments at each stiffness 10^j, j = 0..4; P(A_E) = 0.6 − 0.125 j exactly.
        let (a, q) = (0.6, -0.125);
        let mut stiff = Vec::new();
        let mut fails = Vec::new();
        for j in 0..5 {
            let e = (1000.0 * (a + q * j as f64)).round() as usize;
            for i in 0..1000 {
                stiff.push(10f64.powi(j));
                fails.push(i < e);
            }
        }
        let (strain, stress) = record(&stiff);
        let event_strains: Vec<f64> = fails
            .iter()
            .enumerate()
            .filter(|(_, &f)| f)
            .map(|(k, _)| strain[k + 1] + 0.5 * DG)
            .collect();
        let edges: Vec<f64> = (0..=5).map(|j| 10f64.powf(j as f64 - 0.5)).collect();
        let cp = stiffness_conditional(&strain, &stress, &event_strains, &Binning::LogEdges(edges))
            .unwrap();
        for (j, b) in cp.bins.iter().enumerate() {
            assert_eq!(b.n_increments, 1000);
            assert!((b.p_event_given.unwrap() - (a + q * j as f64)).abs() < 1e-12);
        }
        let fit = log_decay(&cp, 1).unwrap();
        assert!(
            (fit.q - q).abs() < 1e-12 && (fit.a - a).abs() < 1e-12,
            "{fit:?}"
        );
        assert!(fit.q_se < 1e-12);
        assert_eq!(fit.n_bins, 5);
    }

    #[test]
    fn force_ratio_raises_failure_probability() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 20_000;
        let fr: Vec<f64> = (0..=n).map(|_| 0.2 + 0.4 * rng.random::<f64>()).collect();
        let strain: Vec<f64> = (0..=n).map(|k| k as f64 * DG).collect();
        // Events follow increments ending at a high force ratio.
        let event_strains: Vec<f64> = (0..n)
            .filter(|&k| rng.random::<f64>() < (fr[k + 1] - 0.2))
            .map(|k| strain[k + 1] + 0.3 * DG)
            .collect();
        let cp =
            force_ratio_conditional(&strain, &fr, &event_strains, &Binning::Linear(8)).unwrap();
        let p: Vec<f64> = cp.bins.iter().map(|b| b.p_event_given.unwrap()).collect();
        assert!(p[0] < 0.1 && p[7] > 0.3, "{p:?}");
        for b in &cp.bins {
            let direct = b.n_events as f64 / b.n_increments as f64;
            assert!((b.p_event_given.unwrap() - direct).abs() < 1e-12);
        }
        let s: f64 = cp.bins.iter().map(|b| b.p_given).sum();
        assert!((s - 1.0).abs() < 1e-12);
    }

    #[test]
    fn errors() {
        let strain: Vec<f64> = (0..20).map(|k| k as f64).collect();
        let stress = vec![0.0; 19];
        assert!(matches!(
            stiffness(&strain, &stress),
            Err(FitError::LengthMismatch { .. })
        ));
        assert_eq!(
            stiffness(&strain[..5], &strain[..5]),
            Err(FitError::TooFewEvents { got: 4, need: 10 })
        );
        let mut bad = strain.clone();
        bad[7] = bad[6];
        assert_eq!(
            stiffness(&bad, &strain),
            Err(FitError::NotIncreasing {
                what: "strain",
                index: 7
            })
        );
        let x: Vec<f64> = (0..19).map(|k| k as f64).collect();
        assert_eq!(
            conditional(&x, &[0; 19], &Binning::Linear(3)),
            Err(FitError::TooFewEvents { got: 0, need: 1 })
        );
        let mut ev = vec![0; 19];
        ev[3] = 1;
        assert!(matches!(
            conditional(&x, &ev, &Binning::Linear(0)),
            Err(FitError::InvalidParameter { .. })
        ));
        assert!(matches!(
            conditional(&x, &ev, &Binning::Edges(vec![1.0, 1.0])),
            Err(FitError::NotIncreasing { .. })
        ));
        assert!(matches!(
            conditional(&x, &ev, &Binning::LogEdges(vec![0.0, 1.0])),
            Err(FitError::InvalidParameter { .. })
        ));
        assert!(matches!(
            conditional(&[1.0; 19], &ev, &Binning::Linear(3)),
            Err(FitError::Degenerate(_))
        ));
        let cp = conditional(&x, &ev, &Binning::Linear(3)).unwrap();
        assert_eq!(
            log_decay(&cp, 1),
            Err(FitError::TooFewEvents { got: 1, need: 10 })
        );
        let many = vec![1; 19];
        let cp = conditional(&x, &many, &Binning::Linear(2)).unwrap();
        assert_eq!(
            log_decay(&cp, 1),
            Err(FitError::TooFewBins { got: 2, need: 3 })
        );
    }
}
