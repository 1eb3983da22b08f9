//! Gutenberg–Richter statistics of released energies (thesis Sec. 5.4, Figs. 5.7–5.8).
//!
//! Two estimates of the power-law exponent of the released energy `E_r` (Eq. 5.2) are provided,
//! because they answer different questions:
//!
//! * [`thesis_exponent`] reproduces the thesis's procedure: the number of avalanches per
//!   logarithmic bin ([`log_binned`]) plotted against the bin centre on log–log axes and a
//!   straight line fitted by least squares. The thesis reports the exponent `c = 0.87` for
//!   isotropic samples and `0.82 ≤ c ≤ 0.89` over particle shapes (Sec. 5.4). For a density
//!   `p(E) ∝ E^-α` the count in a logarithmic bin `[E, E·10^(1/b))` is `∝ E^(1-α)`, so this `c`
//!   is `α − 1`, not `α`: the thesis's `c ≈ 0.87` corresponds to a density exponent `α ≈ 1.87`.
//! * [`fit`] is the maximum-likelihood estimate of `α` for a continuous power law above a lower
//!   cut-off `x_min`, with `x_min` chosen by minimising the Kolmogorov–Smirnov distance
//!   (Clauset, Shalizi & Newman, SIAM Review 51, 661 (2009)). It has a standard error, does not
//!   depend on a binning, and is the estimate to quote with an uncertainty.
//!
//! All functions are pure functions of a list of values; non-positive and non-finite values
//! are skipped (and counted), never a cause of a panic.

#![warn(missing_docs)]

use thiserror::Error;

/// Minimum number of points in the tail `x ≥ x_min` for a power-law fit (and for the
/// Kolmogorov–Smirnov selection of `x_min`): with fewer, the KS distance of a tiny tail is
/// dominated by noise and the selection drifts to the largest values.
pub const MIN_TAIL: usize = 10;

/// Maximum number of candidate `x_min` values examined by [`fit`]. When the sample has more
/// unique values than this, a logarithmically spaced subset of them is used, which keeps the
/// search at `O(MAX_XMIN_CANDIDATES · n)` in the worst case (in practice much less, because the
/// KS sum is abandoned as soon as it exceeds the best distance found).
pub const MAX_XMIN_CANDIDATES: usize = 300;

/// Errors of the avalanche-statistics fits (shared by [`super::omori`] and [`super::failure`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum FitError {
    /// Not enough events (or tail points, aftershocks, increments) for the estimate.
    #[error("too few events: {got}, need at least {need}")]
    TooFewEvents {
        /// Number available.
        got: usize,
        /// Number required.
        need: usize,
    },
    /// Not enough non-empty histogram bins for a straight-line fit with a standard error.
    #[error("too few bins with data: {got}, need at least {need}")]
    TooFewBins {
        /// Number of usable bins.
        got: usize,
        /// Number required.
        need: usize,
    },
    /// A parameter passed by the caller is out of its domain.
    #[error("invalid {name} = {value}: expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// Two arrays that must be parallel have different lengths.
    #[error("length mismatch: {what} ({left} vs {right})")]
    LengthMismatch {
        /// Which arrays.
        what: &'static str,
        /// Length of the first.
        left: usize,
        /// Length of the second.
        right: usize,
    },
    /// A sequence that must be increasing (strain, time) is not.
    #[error("{what} is not increasing at index {index}")]
    NotIncreasing {
        /// Which sequence.
        what: &'static str,
        /// First offending index.
        index: usize,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{what} is not finite at index {index}")]
    NonFinite {
        /// Which array.
        what: &'static str,
        /// First offending index.
        index: usize,
    },
    /// The data admit no estimate (e.g. all values equal).
    #[error("degenerate data: {0}")]
    Degenerate(&'static str),
}

/// Maximum-likelihood power-law fit `p(x) = (α−1)/x_min · (x/x_min)^-α` for `x ≥ x_min`.
#[derive(Debug, Clone, PartialEq)]
pub struct PowerLawFit {
    /// Exponent `α̂ = 1 + n_tail / Σ ln(x_i/x_min)` of the density.
    pub alpha: f64,
    /// Standard error `(α̂ − 1)/√n_tail` (from the Fisher information of the exponent).
    pub alpha_se: f64,
    /// Lower cut-off of the power-law tail.
    pub xmin: f64,
    /// Number of values `x ≥ x_min` the exponent was estimated from.
    pub n_tail: usize,
    /// Kolmogorov–Smirnov distance between the empirical and the fitted CDF of the tail.
    pub ks: f64,
    /// Number of usable (positive, finite) values in the input.
    pub n: usize,
    /// Number of input values skipped because they were non-positive or non-finite.
    pub skipped: usize,
}

/// One logarithmic histogram bin `[lo, hi)` (the last bin of [`log_binned`] is closed).
#[derive(Debug, Clone, PartialEq)]
pub struct Bin {
    /// Lower edge.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// Geometric centre `√(lo·hi)`, the natural abscissa on log axes.
    pub centre: f64,
    /// Number of values in the bin.
    pub count: usize,
    /// Probability density estimate `count / (n · (hi − lo))`, `n` the number of binned values.
    pub density: f64,
}

/// The thesis's straight-line fit of Fig. 5.7: `log10(count) = intercept − c · log10(centre)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFit {
    /// Exponent `c` = minus the least-squares slope (thesis Sec. 5.4: `c ≈ 0.82–0.89`). For a
    /// density `∝ E^-α`, `c ≈ α − 1`.
    pub c: f64,
    /// Ordinary least-squares standard error of the slope (from the residual scatter; it
    /// ignores that the counts are Poisson, so treat it as indicative).
    pub c_se: f64,
    /// Intercept: `log10(count)` extrapolated to a bin centre of 1.
    pub intercept: f64,
    /// Number of non-empty bins used.
    pub n_bins: usize,
}

/// Keep the positive finite values; return them and the number skipped.
fn usable(values: &[f64]) -> (Vec<f64>, usize) {
    let kept: Vec<f64> = values
        .iter()
        .copied()
        .filter(|x| x.is_finite() && *x > 0.0)
        .collect();
    let skipped = values.len() - kept.len();
    (kept, skipped)
}

/// KS distance between the empirical CDF of the sorted tail (with logarithms `ln_tail`) and the
/// power-law CDF `1 − (x/x_min)^(1−α)`. Stops early and returns a value `> give_up` as soon as
/// the running maximum exceeds `give_up`; a result `≤ give_up` is the exact distance. Ties are handled correctly without special casing:
/// within a run of equal values the extreme one-sided differences occur at the run's ends.
fn ks_distance(ln_tail: &[f64], ln_xmin: f64, alpha: f64, give_up: f64) -> f64 {
    let m = ln_tail.len() as f64;
    let mut d = 0.0_f64;
    for (j, &lx) in ln_tail.iter().enumerate() {
        let f = -((1.0 - alpha) * (lx - ln_xmin)).exp_m1();
        let below = f - j as f64 / m;
        let above = (j + 1) as f64 / m - f;
        d = d.max(below).max(above);
        if d > give_up {
            break;
        }
    }
    d
}

/// Maximum-likelihood exponent for a fixed, known lower cut-off `xmin` (Clauset et al. 2009,
/// Eq. 3.1): `α̂ = 1 + n / Σ ln(x_i/x_min)` over the values `x_i ≥ x_min`, with standard error
/// `(α̂ − 1)/√n`.
///
/// This is the estimator [`fit`] applies at its selected `x_min`; with `x_min` known it is
/// exactly the MLE, and its reported standard error has the nominal coverage. Measured in this
/// module's tests (1000 seeds per α, n = 10³, α = 1.5 / 2.0 / 2.5): the fraction of estimates
/// within 1σ of the truth is 0.665 / 0.691 / 0.691 and within 2σ 0.959 / 0.954 / 0.961
/// (nominal 0.683 and 0.954).
///
/// # Errors
/// [`FitError::InvalidParameter`] if `xmin` is not positive and finite,
/// [`FitError::TooFewEvents`] if fewer than [`MIN_TAIL`] values are `≥ xmin`,
/// [`FitError::Degenerate`] if all tail values equal `xmin`.
pub fn fit_with_xmin(values: &[f64], xmin: f64) -> Result<PowerLawFit, FitError> {
    if !(xmin.is_finite() && xmin > 0.0) {
        return Err(FitError::InvalidParameter {
            name: "xmin",
            value: xmin,
            expected: "a positive finite number",
        });
    }
    let (mut xs, skipped) = usable(values);
    let n = xs.len();
    xs.retain(|&x| x >= xmin);
    if xs.len() < MIN_TAIL {
        return Err(FitError::TooFewEvents {
            got: xs.len(),
            need: MIN_TAIL,
        });
    }
    xs.sort_by(f64::total_cmp);
    let ln_xmin = xmin.ln();
    let ln_tail: Vec<f64> = xs.iter().map(|x| x.ln()).collect();
    let s: f64 = ln_tail.iter().map(|l| l - ln_xmin).sum();
    if s <= 0.0 {
        return Err(FitError::Degenerate("all tail values equal x_min"));
    }
    let m = xs.len();
    let alpha = 1.0 + m as f64 / s;
    Ok(PowerLawFit {
        alpha,
        alpha_se: (alpha - 1.0) / (m as f64).sqrt(),
        xmin,
        n_tail: m,
        ks: ks_distance(&ln_tail, ln_xmin, alpha, f64::INFINITY),
        n,
        skipped,
    })
}

/// Maximum-likelihood power-law fit with the lower cut-off `x_min` chosen by minimising the
/// Kolmogorov–Smirnov distance between the tail's empirical CDF and the fitted CDF (Clauset,
/// Shalizi & Newman 2009, Sec. 3.3).
///
/// Candidates for `x_min` are the sorted unique values that leave at least [`MIN_TAIL`] points
/// in the tail; when there are more than [`MAX_XMIN_CANDIDATES`], a logarithmically spaced
/// subset of them (each target value rounded up to the next sample value) is searched. Exact
/// ties in the KS distance go to the smaller `x_min`. For each candidate the exponent is the closed-form
/// MLE of [`fit_with_xmin`]. On 10⁵ values the search takes a few tens of milliseconds in a
/// release build.
///
/// Applied to released energies `E_r` (Eq. 5.2) the result `alpha` is the density exponent;
/// compare the thesis's binned exponent `c` (Sec. 5.4) with `alpha − 1`.
///
/// # Errors
/// [`FitError::TooFewEvents`] with fewer than [`MIN_TAIL`] usable values,
/// [`FitError::Degenerate`] if no candidate tail has two distinct values.
pub fn fit(values: &[f64]) -> Result<PowerLawFit, FitError> {
    let (mut xs, skipped) = usable(values);
    let n = xs.len();
    if n < MIN_TAIL {
        return Err(FitError::TooFewEvents {
            got: n,
            need: MIN_TAIL,
        });
    }
    xs.sort_by(f64::total_cmp);
    let ln_x: Vec<f64> = xs.iter().map(|x| x.ln()).collect();
    // Suffix sums of ln x, accumulated from the top so that short tails are exact.
    let mut suffix = vec![0.0; n + 1];
    for i in (0..n).rev() {
        suffix[i] = suffix[i + 1] + ln_x[i];
    }
    // Start indices of runs of equal values that leave at least MIN_TAIL points above.
    let unique: Vec<usize> = (0..=n - MIN_TAIL)
        .filter(|&i| i == 0 || xs[i] != xs[i - 1])
        .collect();
    let candidates: Vec<usize> = if unique.len() <= MAX_XMIN_CANDIDATES {
        unique
    } else {
        let lo = xs[unique[0]].ln();
        let hi = xs[*unique.last().unwrap_or(&0)].ln();
        let mut picked: Vec<usize> = Vec::with_capacity(MAX_XMIN_CANDIDATES);
        for k in 0..MAX_XMIN_CANDIDATES {
            let target = lo + (hi - lo) * k as f64 / (MAX_XMIN_CANDIDATES - 1) as f64;
            let pos = unique.partition_point(|&i| ln_x[i] < target);
            let idx = unique[pos.min(unique.len() - 1)];
            if picked.last() != Some(&idx) {
                picked.push(idx);
            }
        }
        picked
    };

    // A coarse pass first (every 16th candidate) so that a good bound for the early exit of the
    // KS sum is known before the long tails of small x_min are summed; the result does not
    // depend on the order (exact ties go to the smaller x_min).
    let order = candidates.iter().step_by(16).chain(
        candidates
            .iter()
            .enumerate()
            .filter(|(k, _)| k % 16 != 0)
            .map(|(_, i)| i),
    );
    let mut best: Option<(f64, usize, f64)> = None; // (ks, start index, alpha)
    for &i in order {
        let m = n - i;
        let ln_xmin = ln_x[i];
        let s = suffix[i] - m as f64 * ln_xmin;
        if s.is_nan() || s <= 0.0 {
            continue;
        }
        let alpha = 1.0 + m as f64 / s;
        let give_up = best.map_or(f64::INFINITY, |b| b.0);
        let d = ks_distance(&ln_x[i..], ln_xmin, alpha, give_up);
        let better = match best {
            None => true,
            Some((bd, bi, _)) => d < bd || (d == bd && i < bi),
        };
        if better {
            best = Some((d, i, alpha));
        }
    }
    let (ks, i, alpha) = best.ok_or(FitError::Degenerate(
        "no candidate tail has two distinct values",
    ))?;
    let m = n - i;
    Ok(PowerLawFit {
        alpha,
        alpha_se: (alpha - 1.0) / (m as f64).sqrt(),
        xmin: xs[i],
        n_tail: m,
        ks,
        n,
        skipped,
    })
}

/// Histogram of the positive finite `values` on logarithmic bins, `bins_per_decade` bins per
/// factor of ten, with edges at `10^(k / bins_per_decade)` for integer `k` (so bins from
/// different runs line up). This is the "logarithmic binning" of the thesis's Figs. 5.7–5.9.
///
/// Bins run from the one containing the smallest value to the one containing the largest;
/// empty bins in between are included (count 0) so the caller sees the gaps. Returns an empty
/// vector if there are no usable values or `bins_per_decade` is 0.
pub fn log_binned(values: &[f64], bins_per_decade: usize) -> Vec<Bin> {
    let (xs, _) = usable(values);
    if xs.is_empty() || bins_per_decade == 0 {
        return Vec::new();
    }
    let b = bins_per_decade as f64;
    let edge = |k: i64| 10f64.powf(k as f64 / b);
    // Bin index with the floating-point rounding of log10 corrected against the edges.
    let index = |x: f64| {
        let mut k = (x.log10() * b).floor() as i64;
        if x < edge(k) {
            k -= 1;
        } else if x >= edge(k + 1) {
            k += 1;
        }
        k
    };
    let (mut kmin, mut kmax) = (i64::MAX, i64::MIN);
    for &x in &xs {
        let k = index(x);
        kmin = kmin.min(k);
        kmax = kmax.max(k);
    }
    let nbins = (kmax - kmin + 1) as usize;
    let mut counts = vec![0usize; nbins];
    for &x in &xs {
        counts[(index(x) - kmin) as usize] += 1;
    }
    let total = xs.len() as f64;
    counts
        .iter()
        .enumerate()
        .map(|(j, &count)| {
            let k = kmin + j as i64;
            let (lo, hi) = (edge(k), edge(k + 1));
            Bin {
                lo,
                hi,
                centre: (lo * hi).sqrt(),
                count,
                density: count as f64 / (total * (hi - lo)),
            }
        })
        .collect()
}

/// Ordinary least squares `y = intercept + slope · x`; returns
/// `(slope, slope_se, intercept, intercept_se)`, or `None` with fewer than 3 points or no
/// spread in `x` (the standard errors need `n − 2 > 0` degrees of freedom).
pub fn least_squares(x: &[f64], y: &[f64]) -> Option<(f64, f64, f64, f64)> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx.is_nan() || sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let rss: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| {
            let r = b - intercept - slope * a;
            r * r
        })
        .sum();
    let s2 = rss / (nf - 2.0);
    let slope_se = (s2 / sxx).sqrt();
    let intercept_se = (s2 * (1.0 / nf + mx * mx / sxx)).sqrt();
    Some((slope, slope_se, intercept, intercept_se))
}

/// The thesis's Gutenberg–Richter exponent (Sec. 5.4, Fig. 5.7): the least-squares straight line
/// through `log10(count)` against `log10(centre)` over the non-empty bins of [`log_binned`],
/// returned as `c` = −slope.
///
/// For a density `∝ E^-α` the expected count in a logarithmic bin is `∝ E^(1−α)`, so `c ≈ α − 1`
/// (checked on synthetic data in the tests); the thesis's `c = 0.82–0.89` means `α ≈ 1.82–1.89`.
/// Sparse high-energy bins (counts of a few, where `log10(count)` of a Poisson count that
/// happened to be non-zero is biased upwards) pull the line flatter, a property of the thesis's
/// method that grows with the number of sparse bins. Measured on 10⁵ synthetic values at 5 bins
/// per decade: `α = 1.87` gives `c = 0.851` over all non-empty bins (`0.865` over bins with at
/// least 10 counts), `α = 1.5` gives `0.438` (`0.501`), `α = 2.2` gives `1.095` (`1.196`). To
/// reduce the bias, pass only the well-populated bins; [`fit`] does not have it. Returns `None`
/// with fewer than three non-empty bins.
pub fn thesis_exponent(bins: &[Bin]) -> Option<LineFit> {
    let (x, y): (Vec<f64>, Vec<f64>) = bins
        .iter()
        .filter(|b| b.count > 0 && b.centre > 0.0 && b.centre.is_finite())
        .map(|b| (b.centre.log10(), (b.count as f64).log10()))
        .unzip();
    if x.len() < 3 {
        // A line through two points has no error to quote.
        return None;
    }
    let (slope, slope_se, intercept, _) = least_squares(&x, &y)?;
    Some(LineFit {
        c: -slope,
        c_se: slope_se,
        intercept,
        n_bins: x.len(),
    })
}

/// The straight line through the log-binned counts over the tail only, the binned exponent made
/// consistent with [`fit`]: the bins whose lower edge is at or above `xmin` and that hold at
/// least `min_count` values, fitted by least squares weighted by their counts (the variance of
/// `log10` of a Poisson count `N` is `1/(N ln²10)`), so that a sparse bin counts for what it is
/// worth. On a power law of density exponent `α` its `c` estimates `α − 1` (tested below for
/// α = 1.5, 1.87, 2.2). `c_se` is the weighted least-squares error from the Poisson weights.
/// Returns `None` with fewer than three such bins.
pub fn tail_exponent(bins: &[Bin], xmin: f64, min_count: usize) -> Option<LineFit> {
    let used: Vec<&Bin> = bins
        .iter()
        .filter(|b| b.lo >= xmin * (1.0 - 1e-12) && b.count >= min_count.max(1))
        .collect();
    if used.len() < 3 {
        return None;
    }
    let ln10 = std::f64::consts::LN_10;
    let (mut sw, mut swx, mut swy) = (0.0, 0.0, 0.0);
    for b in &used {
        let w = b.count as f64 * ln10 * ln10;
        sw += w;
        swx += w * b.centre.log10();
        swy += w * (b.count as f64).log10();
    }
    let (mx, my) = (swx / sw, swy / sw);
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for b in &used {
        let w = b.count as f64 * ln10 * ln10;
        let dx = b.centre.log10() - mx;
        sxx += w * dx * dx;
        sxy += w * dx * ((b.count as f64).log10() - my);
    }
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    Some(LineFit {
        c: -slope,
        c_se: (1.0 / sxx).sqrt(),
        intercept: my - slope * mx,
        n_bins: used.len(),
    })
}

/// The semi-parametric bootstrap p-value of a power-law fit (Clauset, Shalizi & Newman 2009,
/// Sec. 4.1): `samples` synthetic data sets of the input's size, each value drawn with
/// probability `n_tail/n` from the fitted power law above `x_min` and otherwise from the
/// observed values below it, are fitted by [`fit`] (with its own `x_min`); the p-value is the
/// fraction whose KS distance is at least the observed one. `p < 0.1` rules the power law out;
/// a large p says only that the data do not contradict it. Seeded, so repeatable.
///
/// # Errors
/// As [`fit`] on the input, and [`FitError::InvalidParameter`] for `samples = 0`.
pub fn goodness_of_fit(values: &[f64], samples: usize, seed: u64) -> Result<f64, FitError> {
    use rand::{Rng, SeedableRng};
    if samples == 0 {
        return Err(FitError::InvalidParameter {
            name: "samples",
            value: 0.0,
            expected: "at least one bootstrap sample",
        });
    }
    let observed = fit(values)?;
    let (xs, _) = usable(values);
    let below: Vec<f64> = xs.iter().copied().filter(|&x| x < observed.xmin).collect();
    let n = xs.len();
    let p_tail = observed.n_tail as f64 / n as f64;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut at_least = 0usize;
    let mut synthetic = Vec::with_capacity(n);
    for _ in 0..samples {
        synthetic.clear();
        for _ in 0..n {
            let u: f64 = rng.random();
            if below.is_empty() || u < p_tail {
                let v: f64 = rng.random();
                synthetic.push(observed.xmin * (1.0 - v).powf(-1.0 / (observed.alpha - 1.0)));
            } else {
                synthetic.push(below[rng.random_range(0..below.len())]);
            }
        }
        // A replicate that admits no fit is as far from a power law as can be.
        if fit(&synthetic).map_or(true, |f| f.ks >= observed.ks) {
            at_least += 1;
        }
    }
    Ok(at_least as f64 / samples as f64)
}

/// A power law against a lognormal on the same tail (Clauset et al. 2009, Sec. 5; Vuong's test).
#[derive(Debug, Clone, PartialEq)]
pub struct LognormalComparison {
    /// Location μ of the maximum-likelihood lognormal truncated at `x_min` (of ln x).
    pub mu: f64,
    /// Scale σ of that lognormal (of ln x).
    pub sigma: f64,
    /// Log-likelihood ratio R = Σ ln p_PL(xᵢ) − ln p_LN(xᵢ) over the tail: positive favours the
    /// power law.
    pub ratio: f64,
    /// R / (s √n), s the standard deviation of the pointwise differences.
    pub normalized: f64,
    /// Two-sided p-value of Vuong's test that the sign of R is due to chance,
    /// `erfc(|R| / (s √(2n)))`: below 0.1 the sign of R is significant.
    pub p: f64,
}

/// Log-density of the lognormal (μ, σ) truncated to `x ≥ xmin`, at `ln x`.
fn ln_lognormal(ln_x: f64, mu: f64, sigma: f64, ln_xmin: f64) -> f64 {
    use statrs::function::erf::erfc;
    let z = (ln_x - mu) / sigma;
    let tail = 0.5 * erfc((ln_xmin - mu) / (sigma * std::f64::consts::SQRT_2));
    -ln_x - sigma.ln() - 0.5 * (std::f64::consts::TAU).ln() - 0.5 * z * z - tail.max(1e-300).ln()
}

/// Maximum of a unimodal `f` on `[lo, hi]` by golden-section search (`iterations` steps).
fn golden_max(mut lo: f64, mut hi: f64, iterations: usize, f: impl Fn(f64) -> f64) -> f64 {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - r * (hi - lo), lo + r * (hi - lo));
    let (mut fa, mut fb) = (f(a), f(b));
    for _ in 0..iterations {
        if fa < fb {
            lo = a;
            a = b;
            fa = fb;
            b = lo + r * (hi - lo);
            fb = f(b);
        } else {
            hi = b;
            b = a;
            fb = fa;
            a = hi - r * (hi - lo);
            fa = f(a);
        }
    }
    0.5 * (lo + hi)
}

/// Compare the power law of exponent `alpha` above `xmin` with the maximum-likelihood lognormal
/// truncated at `xmin`, on the values `≥ xmin` (Vuong's likelihood-ratio test). The lognormal is
/// fitted by nested golden-section searches over σ ∈ [0.05, 50] and, for each σ, μ within 40σ
/// of the tail's logarithms.
///
/// # Errors
/// [`FitError::TooFewEvents`] with fewer than [`MIN_TAIL`] values in the tail,
/// [`FitError::Degenerate`] when all tail values are equal.
pub fn compare_lognormal(
    values: &[f64],
    xmin: f64,
    alpha: f64,
) -> Result<LognormalComparison, FitError> {
    let (xs, _) = usable(values);
    let ln_x: Vec<f64> = xs.iter().filter(|&&x| x >= xmin).map(|x| x.ln()).collect();
    let n = ln_x.len();
    if n < MIN_TAIL {
        return Err(FitError::TooFewEvents {
            got: n,
            need: MIN_TAIL,
        });
    }
    let ln_xmin = xmin.ln();
    let (lo, hi) = ln_x
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if hi <= lo {
        return Err(FitError::Degenerate("all tail values are equal"));
    }
    let loglik = |mu: f64, sigma: f64| -> f64 {
        ln_x.iter()
            .map(|&l| ln_lognormal(l, mu, sigma, ln_xmin))
            .sum()
    };
    let best_mu = |sigma: f64| {
        golden_max(lo - 40.0 * sigma, hi + 2.0 * sigma, 80, |m| {
            loglik(m, sigma)
        })
    };
    let ln_sigma = golden_max(0.05f64.ln(), 50f64.ln(), 60, |s| {
        let sigma = s.exp();
        loglik(best_mu(sigma), sigma)
    });
    let sigma = ln_sigma.exp();
    let mu = best_mu(sigma);
    let diffs: Vec<f64> = ln_x
        .iter()
        .map(|&l| {
            let pl = (alpha - 1.0).ln() - ln_xmin - alpha * (l - ln_xmin);
            pl - ln_lognormal(l, mu, sigma, ln_xmin)
        })
        .collect();
    let ratio: f64 = diffs.iter().sum();
    let mean = ratio / n as f64;
    let var = diffs.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / n as f64;
    let s = var.sqrt();
    let (normalized, p) = if s > 0.0 {
        (
            ratio / (s * (n as f64).sqrt()),
            statrs::function::erf::erfc(ratio.abs() / (s * (2.0 * n as f64).sqrt())),
        )
    } else {
        (0.0, 1.0)
    };
    Ok(LognormalComparison {
        mu,
        sigma,
        ratio,
        normalized,
        p,
    })
}

/// Gutenberg–Richter statistics of a list of released energies.
#[derive(Debug, Clone)]
pub struct GutenbergRichter {
    /// Events.
    pub n: usize,
    /// log10(max E_r / min E_r).
    pub decades: f64,
    /// Maximum-likelihood power law with the KS x_min.
    pub fit: Option<PowerLawFit>,
    /// Bootstrap goodness-of-fit p of that power law.
    pub gof_p: Option<f64>,
    /// The power law against a lognormal on the same tail.
    pub lognormal: Option<LognormalComparison>,
    /// The thesis's line through all non-empty log bins.
    pub c_all: Option<LineFit>,
    /// The weighted line through the bins of the tail (≥ x_min, ≥ 5 counts).
    pub c_tail: Option<LineFit>,
    /// The log bins.
    pub bins: Vec<Bin>,
}

/// Gutenberg–Richter both ways (Sec. 5.4): the maximum-likelihood power law with its bootstrap
/// p-value (`bootstrap` samples, seeded by `seed`; none for 0) and its ratio against a
/// lognormal, and the thesis's and the tail's lines through `bins_per_decade` log bins.
pub fn gutenberg_richter(
    energies: &[f64],
    bins_per_decade: usize,
    bootstrap: usize,
    seed: u64,
) -> GutenbergRichter {
    let fit = fit(energies).ok();
    let bins = log_binned(energies, bins_per_decade);
    let (lo, hi) = energies
        .iter()
        .filter(|e| **e > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), &e| (a.min(e), b.max(e)));
    GutenbergRichter {
        n: energies.len(),
        decades: if hi > lo { (hi / lo).log10() } else { 0.0 },
        gof_p: fit
            .as_ref()
            .filter(|_| bootstrap > 0)
            .and_then(|_| goodness_of_fit(energies, bootstrap, seed).ok()),
        lognormal: fit
            .as_ref()
            .and_then(|f| compare_lognormal(energies, f.xmin, f.alpha).ok()),
        // No line from fewer events than the maximum-likelihood fit takes.
        c_all: (energies.len() >= MIN_TAIL)
            .then(|| thesis_exponent(&bins))
            .flatten(),
        c_tail: fit.as_ref().and_then(|f| tail_exponent(&bins, f.xmin, 5)),
        fit,
        bins,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Inverse-transform sample of the continuous power law with exponent `alpha` above `xmin`.
    fn sample(rng: &mut ChaCha8Rng, n: usize, alpha: f64, xmin: f64) -> Vec<f64> {
        (0..n)
            .map(|_| {
                let u: f64 = rng.random();
                xmin * (1.0 - u).powf(-1.0 / (alpha - 1.0))
            })
            .collect()
    }

    #[test]
    fn known_xmin_coverage_matches_standard_error() {
        // Measured (1000 seeds per α, n = 1000): within 1σ 0.665 / 0.691 / 0.691, within 2σ
        // 0.959 / 0.954 / 0.961 for α = 1.5 / 2.0 / 2.5 (nominal 0.683 / 0.954). With 200 seeds
        // (binomial spread ±0.033) the 1σ fractions were 0.610 / 0.660 / 0.650.
        for &alpha in &[1.5, 2.0, 2.5] {
            let seeds = 1000;
            let (mut in1, mut in2) = (0, 0);
            for seed in 0..seeds {
                // Distinct seeds per α: with shared seeds (α̂−1)/(α−1) is the same for every α.
                let mut rng = ChaCha8Rng::seed_from_u64((alpha * 1e6) as u64 + seed);
                let xs = sample(&mut rng, 1000, alpha, 1.0);
                let f = fit_with_xmin(&xs, 1.0).unwrap();
                let z = ((f.alpha - alpha) / f.alpha_se).abs();
                in1 += (z <= 1.0) as usize;
                in2 += (z <= 2.0) as usize;
            }
            let (c1, c2) = (in1 as f64 / seeds as f64, in2 as f64 / seeds as f64);
            eprintln!("alpha {alpha}: coverage 1σ {c1:.3}, 2σ {c2:.3}");
            assert!(
                (0.6..=0.76).contains(&c1),
                "alpha {alpha}: 1σ coverage {c1}"
            );
            assert!(c2 >= 0.92, "alpha {alpha}: 2σ coverage {c2}");
        }
    }

    #[test]
    fn fit_recovers_alpha_at_all_sizes() {
        for &alpha in &[1.5, 2.0, 2.5] {
            for (k, &n) in [1_000usize, 10_000, 100_000].iter().enumerate() {
                let mut rng = ChaCha8Rng::seed_from_u64((alpha * 1e6) as u64 + 1000 + k as u64);
                let xs = sample(&mut rng, n, alpha, 3.0);
                let known = fit_with_xmin(&xs, 3.0).unwrap();
                assert_eq!(known.n_tail, n);
                assert!(
                    (known.alpha - alpha).abs() < 3.0 * known.alpha_se,
                    "known xmin: alpha {alpha} n {n}: {known:?}"
                );
                let t0 = std::time::Instant::now();
                let sel = fit(&xs).unwrap();
                let dt = t0.elapsed();
                eprintln!("alpha {alpha} n {n}: {sel:?} in {dt:?}");
                // With a pure power law the selected x_min may sit anywhere in the tail; the
                // exponent must still be consistent.
                assert!(
                    (sel.alpha - alpha).abs() < 3.0 * sel.alpha_se,
                    "selected xmin: alpha {alpha} n {n}: {sel:?}"
                );
                assert!(sel.xmin >= 3.0 && sel.n_tail >= MIN_TAIL);
                assert!(dt.as_secs_f64() < 5.0, "fit of {n} values took {dt:?}");
            }
        }
    }

    #[test]
    fn fit_is_fast_without_a_power_law() {
        // Log-normal data: no early exit helps much, the worst case for the x_min search.
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let xs: Vec<f64> = (0..100_000)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random(), rng.random());
                let z = (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos();
                (2.0 * z).exp()
            })
            .collect();
        let t0 = std::time::Instant::now();
        let f = fit(&xs).unwrap();
        let dt = t0.elapsed();
        eprintln!("log-normal n = 1e5: {f:?} in {dt:?}");
        assert!(f.n_tail >= MIN_TAIL && f.alpha > 1.0);
        assert!(dt.as_secs_f64() < 5.0, "took {dt:?}");
    }

    #[test]
    fn xmin_selection_finds_the_onset_of_the_tail() {
        let x0 = 10.0;
        let alpha = 2.5;
        for seed in 0..5u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(77 + seed);
            let n = 10_000;
            let n_body = 3 * n / 10;
            let mut xs: Vec<f64> = (0..n_body).map(|_| x0 * rng.random::<f64>()).collect();
            xs.extend(sample(&mut rng, n - n_body, alpha, x0));
            let f = fit(&xs).unwrap();
            eprintln!("uniform body, seed {seed}: {f:?}");
            assert!(f.xmin > x0 / 2.0 && f.xmin < 2.0 * x0, "{f:?}");
            assert!((f.alpha - alpha).abs() < 3.0 * f.alpha_se, "{f:?}");

            // Exponential body truncated below x0.
            let mut ys: Vec<f64> = (0..n_body)
                .map(|_| {
                    let u: f64 = rng.random();
                    // Exponential with mean 3, truncated to [0, x0) by inverse transform.
                    -3.0 * (1.0 - u * (1.0 - (-x0 / 3.0f64).exp())).ln()
                })
                .collect();
            ys.extend(sample(&mut rng, n - n_body, alpha, x0));
            let g = fit(&ys).unwrap();
            eprintln!("exponential body, seed {seed}: {g:?}");
            assert!(g.xmin > x0 / 2.0 && g.xmin < 2.0 * x0, "{g:?}");
            assert!((g.alpha - alpha).abs() < 3.0 * g.alpha_se, "{g:?}");
        }
    }

    #[test]
    fn skips_bad_values_and_reports_errors() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut xs = sample(&mut rng, 500, 2.0, 1.0);
        xs.extend([0.0, -1.0, f64::NAN, f64::INFINITY]);
        let f = fit(&xs).unwrap();
        assert_eq!(f.n, 500);
        assert_eq!(f.skipped, 4);
        let g = fit_with_xmin(&xs, 1.0).unwrap();
        assert_eq!((g.n, g.skipped, g.n_tail), (500, 4, 500));

        let few = [1.0, 2.0, 3.0];
        // Neither the fit nor the thesis's line comes from three events, nor a line from two
        // bins.
        let gr = gutenberg_richter(&[1.0, 10.0, 100.0], 5, 0, 1);
        assert!(gr.fit.is_none() && gr.c_all.is_none() && gr.c_tail.is_none());
        let two_bins = log_binned(&[1.0, 1.1, 1.2, 100.0, 110.0], 1);
        assert_eq!(two_bins.iter().filter(|b| b.count > 0).count(), 2);
        assert!(thesis_exponent(&two_bins).is_none());
        let e = fit(&few).unwrap_err();
        assert_eq!(e, FitError::TooFewEvents { got: 3, need: 10 });
        assert_eq!(e.to_string(), "too few events: 3, need at least 10");
        assert!(matches!(
            fit_with_xmin(&xs, 0.0),
            Err(FitError::InvalidParameter { .. })
        ));
        assert!(matches!(
            fit_with_xmin(&xs, 1e9),
            Err(FitError::TooFewEvents { .. })
        ));
        assert!(matches!(fit(&[4.0; 50]), Err(FitError::Degenerate(_))));
        assert!(matches!(
            fit_with_xmin(&[4.0; 50], 4.0),
            Err(FitError::Degenerate(_))
        ));
        assert!(log_binned(&[], 5).is_empty());
        assert!(log_binned(&[1.0], 0).is_empty());
        assert!(thesis_exponent(&log_binned(&[1.0, 2.0], 5)).is_none());
    }

    #[test]
    fn ties_are_handled() {
        // Rounded power-law data has many ties; the fit must still work and stay sane.
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let xs: Vec<f64> = sample(&mut rng, 5000, 2.0, 1.0)
            .into_iter()
            .map(|x| (x * 10.0).round() / 10.0)
            .collect();
        let f = fit(&xs).unwrap();
        assert!(f.ks < 0.1 && (f.alpha - 2.0).abs() < 0.2, "{f:?}");
    }

    #[test]
    fn log_bins_are_consistent() {
        let xs = [1.0, 1.5, 10.0, 99.0, 100.0, 1000.0];
        let bins = log_binned(&xs, 1);
        // Edges exactly at powers of ten go to the bin above.
        let counts: Vec<usize> = bins.iter().map(|b| b.count).collect();
        assert_eq!(counts, vec![2, 2, 1, 1]);
        assert_eq!(bins[0].lo, 1.0);
        assert!((bins[3].lo - 1000.0).abs() < 1e-9);
        let total: f64 = bins.iter().map(|b| b.density * (b.hi - b.lo)).sum();
        assert!((total - 1.0).abs() < 1e-12);
        for w in bins.windows(2) {
            assert_eq!(w[0].hi, w[1].lo);
        }
    }

    #[test]
    fn thesis_exponent_is_alpha_minus_one() {
        // Densities with α = 1.87 (the thesis's c = 0.87), 1.5 and 2.2, 10⁵ values, 5 bins per
        // decade. Measured c over all non-empty bins: see the eprintln output and the doc of
        // `thesis_exponent`; with bins of fewer than 10 counts dropped, c = α − 1 within 0.03.
        for (seed, &alpha) in [1.87, 1.5, 2.2].iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(300 + seed as u64);
            let xs = sample(&mut rng, 100_000, alpha, 1e-3);
            let bins = log_binned(&xs, 5);
            let all = thesis_exponent(&bins).unwrap();
            let populated: Vec<Bin> = bins.iter().filter(|b| b.count >= 10).cloned().collect();
            let line = thesis_exponent(&populated).unwrap();
            eprintln!("alpha {alpha}: all bins {all:?}; bins with >= 10 counts {line:?}");
            assert!(
                (line.c - (alpha - 1.0)).abs() < 0.03,
                "alpha {alpha}: c = {} ± {}",
                line.c,
                line.c_se
            );
            if alpha == 1.87 {
                // The thesis's case: all non-empty bins, as in Fig. 5.7.
                assert!(
                    (all.c - (alpha - 1.0)).abs() < 0.03,
                    "alpha {alpha}: {all:?}"
                );
            }
            // Sparse tail bins can only flatten the all-bins line.
            assert!(all.c < line.c + 0.01);
            // The density itself falls with slope −α.
            let (x, y): (Vec<f64>, Vec<f64>) = populated
                .iter()
                .map(|b| (b.centre.log10(), b.density.log10()))
                .unzip();
            let (slope, _, _, _) = least_squares(&x, &y).unwrap();
            assert!((slope + alpha).abs() < 0.03, "density slope {slope}");
        }
    }

    /// Lognormal samples exp(μ + σ z).
    fn lognormal(rng: &mut ChaCha8Rng, n: usize, mu: f64, sigma: f64) -> Vec<f64> {
        (0..n)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random(), rng.random());
                let z = (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos();
                (mu + sigma * z).exp()
            })
            .collect()
    }

    #[test]
    fn the_binned_tail_line_and_the_likelihood_give_the_same_exponent() {
        // A catalogue's size (3000 events) over the thesis's range of exponents: the weighted
        // line through the tail's log bins and the maximum-likelihood α agree, c = α − 1.
        for (seed, &alpha) in [1.5, 1.87, 2.2].iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(900 + seed as u64);
            let xs = sample(&mut rng, 3000, alpha, 1e-8);
            let ml = fit(&xs).unwrap();
            let bins = log_binned(&xs, 5);
            let line = tail_exponent(&bins, ml.xmin, 5).unwrap();
            let se = (line.c_se.powi(2) + ml.alpha_se.powi(2)).sqrt();
            eprintln!("alpha {alpha}: c {line:?}, ml {ml:?}");
            assert!(
                (line.c - (ml.alpha - 1.0)).abs() < 3.0 * se,
                "alpha {alpha}: c {} ± {}, α̂ − 1 = {} ± {}",
                line.c,
                line.c_se,
                ml.alpha - 1.0,
                ml.alpha_se
            );
            assert!((line.c - (alpha - 1.0)).abs() < 3.0 * line.c_se.max(0.01));
        }
    }

    #[test]
    fn the_bootstrap_keeps_a_power_law_and_rejects_a_lognormal() {
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let pl = sample(&mut rng, 1500, 1.8, 1e-6);
        let p = goodness_of_fit(&pl, 100, 5).unwrap();
        assert!(p > 0.1, "a power law is ruled out: p = {p}");
        assert_eq!(goodness_of_fit(&pl, 100, 5).unwrap(), p, "seeded");
        let ln = lognormal(&mut rng, 5000, 0.0, 1.0);
        let p = goodness_of_fit(&ln, 100, 5).unwrap();
        assert!(p < 0.1, "a lognormal passes as a power law: p = {p}");
        assert!(goodness_of_fit(&pl, 0, 5).is_err());
    }

    #[test]
    fn the_likelihood_ratio_prefers_the_true_distribution() {
        let mut rng = ChaCha8Rng::seed_from_u64(41);
        // A lognormal tail above its median, fitted as a power law there.
        let ln = lognormal(&mut rng, 5000, 0.0, 1.0);
        let f = fit_with_xmin(&ln, 1.0).unwrap();
        let c = compare_lognormal(&ln, 1.0, f.alpha).unwrap();
        assert!(c.ratio < 0.0 && c.p < 0.01, "{c:?}");
        assert!((c.sigma - 1.0).abs() < 0.15 && c.mu.abs() < 0.3, "{c:?}");
        // A power law: the lognormal is not significantly better.
        let pl = sample(&mut rng, 3000, 1.87, 1.0);
        let f = fit_with_xmin(&pl, 1.0).unwrap();
        let c = compare_lognormal(&pl, 1.0, f.alpha).unwrap();
        assert!(!(c.ratio < 0.0 && c.p < 0.1), "{c:?}");
        assert!(compare_lognormal(&pl, 1e9, 1.87).is_err());
    }
}
