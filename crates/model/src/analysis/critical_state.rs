//! The critical state of sheared packings (thesis Sec. 3.3.1, Figs. 3.9–3.12): steady-state
//! detection on a run's series against strain, the state's mean values, and the fits across
//! runs: the critical state line of Eq. 3.6 and the stress ratio M of Eq. 3.7.
//!
//! # Steady state
//!
//! The thesis calls the state reached at large deformation, where the void ratio and the stress
//! ratio stop changing except for fluctuations, the critical (or steady) state
//! (`d sin φ/dt = 0`, Sec. 3.3.1). [`detect_steady`] finds it in sampled series `y(ε)` (the void
//! ratio `e` and `sin φ`, as the caller chooses), samples in order of increasing strain, by
//! this rule with a window `W` ([`SteadyRule::min_span`]) and a tolerance `τ`
//! ([`SteadyRule::tolerance`]):
//!
//! * The *window* starting at sample `j` holds the samples from `j` to the first one at least
//!   `W` of strain further on, and at least [`SteadyRule::min_samples`] samples. The *final
//!   window* is the last one that fits in the series.
//! * In each window every series is fitted with a straight line `y = a + b ε` by least squares.
//!   The window's *drift* is `|b|` times its strain span (the change of the line across it), its
//!   *offset* the difference between its mean and the final window's mean, its *fluctuation* `σ`
//!   the standard deviation of the residuals about the line. The window is steady in that series
//!   when drift and offset are both at most `max(τ σ, absolute)`, `absolute` being a floor
//!   ([`Tested::absolute`], [`ABSOLUTE_DRIFT`]) that matters only for noise-free series.
//! * The steady state is the longest tail of the series in which **every window** is steady in
//!   every series: windows are examined from the final one backwards, and the steady state
//!   starts at the first sample of the earliest window before the first that fails. Its
//!   statistics (means, standard deviations) are over all samples from that start to the end.
//! * If the final window already drifts, the run has no steady state
//!   ([`Steadiness::Drifting`]); if the series spans less than `W` or has too few samples, it is
//!   too short ([`Steadiness::TooShort`]). Neither is an error.
//!
//! Windows of a fixed span detect a trend equally well anywhere (a fit over a long tail would
//! dilute a transient at its start), the offsets catch a drift too slow to show within one
//! window, and demanding every window keeps a tail that runs through a minimum (a dense sample
//! contracting, then dilating, Fig. 3.9b) from passing. The start strain is where the remaining
//! transient has fallen to about `τ σ`; a slower drift than `τ σ` per tail cannot be told from
//! a steady state. When fluctuations are correlated in strain (stress drops, Sec. 3.3.4), `W`
//! should hold many correlation lengths, or a steady window fails by chance.
//!
//! # Critical state line and stress ratio
//!
//! Across runs, the steady states `(p′_cs, e_cs)` lie on the line of Eq. 3.6,
//! `e = e_ref exp(−n p′/p′_ref)`, fitted by [`fit_csl`] as the straight line
//! `ln e_cs = ln e_ref − n · (p′_cs/p′_ref)` by least squares, with `p′_ref` the caller's
//! reference (the thesis: the critical mean stress of the samples of the reference confining
//! pressure, Sec. 3.3.1). `(p′_cs, q_cs)` lie on `q = M p′` (Eq. 3.7); [`fit_stress_ratio`] fits
//! M through the origin and gives `φ_cs = asin(M/2)`.

#![warn(missing_docs)]

use thiserror::Error;

/// Default [`SteadyRule::min_span`]: 5 % strain.
pub const DEFAULT_MIN_SPAN: f64 = 0.05;
/// Default [`SteadyRule::tolerance`]: the drift across the tail may be twice the scatter.
pub const DEFAULT_TOLERANCE: f64 = 2.0;
/// Default [`SteadyRule::min_samples`].
pub const MIN_STEADY_SAMPLES: usize = 10;
/// Absolute drift floor for dimensionless series (`e`, `sin φ`): far below any measured
/// fluctuation, so it only decides for noise-free series.
pub const ABSOLUTE_DRIFT: f64 = 1e-4;

/// Errors of the packing fits (shared with [`super::mohr_coulomb`]).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PackingError {
    /// Not enough points (samples, runs, circles) for the estimate.
    #[error("too few {what}: {got}, need at least {need}")]
    TooFew {
        /// What was counted.
        what: &'static str,
        /// Number available.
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
    /// A value that must be finite (or positive) is not.
    #[error("{what} at index {index} is {value}: expected {expected}")]
    BadValue {
        /// Which array.
        what: &'static str,
        /// First offending index.
        index: usize,
        /// The value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// The data admit no estimate (e.g. all pressures equal).
    #[error("degenerate data: {0}")]
    Degenerate(&'static str),
}

/// The steady-state rule of [`detect_steady`] (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyRule {
    /// Smallest strain span of a steady tail (`max ε − min ε`).
    pub min_span: f64,
    /// Largest drift across a tail, in units of the fluctuation about its fitted line.
    pub tolerance: f64,
    /// Fewest samples in a steady tail (at least 3: a line and a scatter).
    pub min_samples: usize,
}

impl Default for SteadyRule {
    fn default() -> Self {
        Self {
            min_span: DEFAULT_MIN_SPAN,
            tolerance: DEFAULT_TOLERANCE,
            min_samples: MIN_STEADY_SAMPLES,
        }
    }
}

impl SteadyRule {
    fn check(&self) -> Result<(), PackingError> {
        if !(self.min_span.is_finite() && self.min_span > 0.0) {
            return Err(PackingError::InvalidParameter {
                name: "minimum span",
                value: self.min_span,
                expected: "a positive strain",
            });
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(PackingError::InvalidParameter {
                name: "tolerance",
                value: self.tolerance,
                expected: "a finite number >= 0",
            });
        }
        if self.min_samples < 3 {
            return Err(PackingError::InvalidParameter {
                name: "minimum samples",
                value: self.min_samples as f64,
                expected: "at least 3",
            });
        }
        Ok(())
    }
}

/// One series tested for steadiness: its values (parallel to the strain) and its absolute
/// drift floor.
#[derive(Debug, Clone, Copy)]
pub struct Tested<'a> {
    /// Name, for the report (`void_ratio`, `sin_phi`).
    pub name: &'static str,
    /// Values at the samples.
    pub values: &'a [f64],
    /// Drift that is always accepted (e.g. [`ABSOLUTE_DRIFT`]).
    pub absolute: f64,
}

/// One series in one window.
#[derive(Debug, Clone, PartialEq)]
pub struct Drift {
    /// The series.
    pub name: &'static str,
    /// `|b| · span`: change of the fitted line across the window.
    pub drift: f64,
    /// `|mean − mean of the final window|`.
    pub offset: f64,
    /// Standard deviation of the residuals about the line.
    pub fluctuation: f64,
    /// `max(tolerance · fluctuation, absolute)`: the largest drift and offset accepted.
    pub allowed: f64,
    /// Strain at the window's first sample.
    pub window_start: f64,
}

impl Drift {
    /// Whether drift and offset are accepted.
    pub fn steady(&self) -> bool {
        self.drift <= self.allowed && self.offset <= self.allowed
    }

    /// `max(drift, offset) / allowed` (≤ 1 when steady; 0 when both are 0).
    pub fn ratio(&self) -> f64 {
        let worst = self.drift.max(self.offset);
        if worst == 0.0 {
            0.0
        } else {
            worst / self.allowed
        }
    }
}

/// The steady tail of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct SteadyState {
    /// Index of its first sample.
    pub start: usize,
    /// Strain at its first sample.
    pub start_strain: f64,
    /// Strain span of the tail.
    pub span: f64,
    /// Number of samples in it.
    pub samples: usize,
    /// For each tested series, its window of the tail closest to failing (largest
    /// [`Drift::ratio`]).
    pub worst: Vec<Drift>,
}

/// What [`detect_steady`] found.
#[derive(Debug, Clone, PartialEq)]
pub enum Steadiness {
    /// A steady state.
    Steady(SteadyState),
    /// The final window already drifts in some series: still in a transient, or drifting
    /// throughout.
    Drifting {
        /// Strain at the start of the final window.
        start_strain: f64,
        /// Its span.
        span: f64,
        /// Each series in it.
        drifts: Vec<Drift>,
    },
    /// No window fits: the series spans less than the window or has too few samples.
    TooShort {
        /// Strain span of the whole series.
        span: f64,
        /// Number of samples.
        samples: usize,
    },
}

/// Check that `values` parallels `strain` and is finite.
fn check_series(what: &'static str, strain: &[f64], values: &[f64]) -> Result<(), PackingError> {
    if values.len() != strain.len() {
        return Err(PackingError::LengthMismatch {
            what,
            left: strain.len(),
            right: values.len(),
        });
    }
    finite(what, values)
}

fn finite(what: &'static str, values: &[f64]) -> Result<(), PackingError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(PackingError::BadValue {
            what,
            index,
            value: values[index],
            expected: "a finite number",
        }),
        None => Ok(()),
    }
}

/// Sums over a window of samples, centred on the whole series' means so that adding and
/// removing samples loses little precision; recomputed from scratch every [`RESUM`] updates.
#[derive(Debug, Clone)]
struct Window {
    n: usize,
    sx: f64,
    sxx: f64,
    /// Per series: Σy, Σxy, Σy² of the centred values.
    sy: Vec<[f64; 3]>,
}

/// Updates of a [`Window`] between recomputations.
const RESUM: usize = 256;

impl Window {
    fn new(series: usize) -> Self {
        Self {
            n: 0,
            sx: 0.0,
            sxx: 0.0,
            sy: vec![[0.0; 3]; series],
        }
    }

    fn add(&mut self, x: &[f64], ys: &[Vec<f64>], k: usize, sign: f64) {
        let dx = x[k];
        if sign > 0.0 {
            self.n += 1;
        } else {
            self.n -= 1;
        }
        self.sx += sign * dx;
        self.sxx += sign * dx * dx;
        for (s, y) in self.sy.iter_mut().zip(ys) {
            let dy = y[k];
            s[0] += sign * dy;
            s[1] += sign * dx * dy;
            s[2] += sign * dy * dy;
        }
    }

    fn fill(&mut self, x: &[f64], ys: &[Vec<f64>], from: usize, to: usize) {
        *self = Window::new(ys.len());
        for k in from..=to {
            self.add(x, ys, k, 1.0);
        }
    }

    /// (mean, drift over `span`, residual standard deviation) of series `i`, in centred units.
    fn line(&self, i: usize, span: f64) -> (f64, f64, f64) {
        let n = self.n as f64;
        let [sy, sxy, syy] = self.sy[i];
        let cxx = (self.sxx - self.sx * self.sx / n).max(0.0);
        let cxy = sxy - self.sx * sy / n;
        let cyy = (syy - sy * sy / n).max(0.0);
        let slope = if cxx > 0.0 { cxy / cxx } else { 0.0 };
        let rss = (cyy - slope * cxy).max(0.0);
        (sy / n, slope.abs() * span, (rss / (n - 2.0)).sqrt())
    }
}

/// Find the steady state of the series `tested` against `strain` (samples in order of
/// non-decreasing strain) by the rule of the module documentation.
///
/// Errors: [`PackingError::InvalidParameter`] for a bad rule, [`PackingError::LengthMismatch`]
/// for series not parallel to the strain, [`PackingError::BadValue`] for a non-finite value or
/// a strain smaller than the one before, [`PackingError::TooFew`] without any series to test.
/// Runs in `O(samples · series)`.
pub fn detect_steady(
    strain: &[f64],
    tested: &[Tested<'_>],
    rule: &SteadyRule,
) -> Result<Steadiness, PackingError> {
    check_steady_inputs(strain, tested, rule)?;
    let total = strain.len();
    let span_all = match (strain.first(), strain.last()) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    // The final window starts at the last sample j with strain[end] − strain[j] ≥ W and at
    // least min_samples samples to the end.
    let last = total.saturating_sub(1);
    let final_start = (0..total)
        .rev()
        .find(|&j| strain[last] - strain[j] >= rule.min_span && total - j >= rule.min_samples);
    let Some(final_start) = final_start else {
        return Ok(Steadiness::TooShort {
            span: span_all,
            samples: total,
        });
    };
    let (x, ys) = centred(strain, tested);
    let mut window = Window::new(tested.len());
    window.fill(&x, &ys, final_start, last);
    let mut end = last;
    let mut reference: Vec<f64> = Vec::new();
    let mut worst: Vec<Option<Drift>> = vec![None; tested.len()];
    let mut start = None;
    let mut updates = 0;
    for j in (0..=final_start).rev() {
        if j < final_start {
            window.add(&x, &ys, j, 1.0);
            updates += 1;
            // Shrink to the smallest window from j that spans W with enough samples.
            while end > j
                && end - j + 1 > rule.min_samples
                && strain[end - 1] - strain[j] >= rule.min_span
            {
                window.add(&x, &ys, end, -1.0);
                end -= 1;
                updates += 1;
            }
            if updates >= RESUM {
                window.fill(&x, &ys, j, end);
                updates = 0;
            }
        }
        let span = strain[end] - strain[j];
        let drifts = window_drifts(&window, tested, rule, (span, strain[j]), &mut reference);
        if !drifts.iter().all(Drift::steady) {
            if start.is_none() {
                return Ok(Steadiness::Drifting {
                    start_strain: strain[j],
                    span,
                    drifts,
                });
            }
            break;
        }
        for (w, d) in worst.iter_mut().zip(drifts) {
            if w.as_ref().is_none_or(|w| d.ratio() > w.ratio()) {
                *w = Some(d);
            }
        }
        start = Some(j);
    }
    let start = start.unwrap_or(final_start);
    Ok(Steadiness::Steady(SteadyState {
        start,
        start_strain: strain[start],
        span: strain[last] - strain[start],
        samples: total - start,
        worst: worst.into_iter().flatten().collect(),
    }))
}

/// The checks of [`detect_steady`]'s arguments, with its errors.
fn check_steady_inputs(
    strain: &[f64],
    tested: &[Tested<'_>],
    rule: &SteadyRule,
) -> Result<(), PackingError> {
    rule.check()?;
    if tested.is_empty() {
        return Err(PackingError::TooFew {
            what: "tested series",
            got: 0,
            need: 1,
        });
    }
    finite("strain", strain)?;
    if let Some(i) = strain.windows(2).position(|w| w[1] < w[0]) {
        return Err(PackingError::BadValue {
            what: "strain",
            index: i + 1,
            value: strain[i + 1],
            expected: "a strain not below the previous sample's (sort the samples by strain)",
        });
    }
    for t in tested {
        check_series(t.name, strain, t.values)?;
    }
    Ok(())
}

/// The strain and each tested series centred on their means, so that the running sums of the
/// window's line fits stay well conditioned.
fn centred(strain: &[f64], tested: &[Tested<'_>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let total = strain.len() as f64;
    let cx = strain.iter().sum::<f64>() / total;
    let x: Vec<f64> = strain.iter().map(|v| v - cx).collect();
    let ys = tested
        .iter()
        .map(|t| {
            let c = t.values.iter().sum::<f64>() / total;
            t.values.iter().map(|v| v - c).collect()
        })
        .collect();
    (x, ys)
}

/// Each tested series' drift in the current window (`span`, starting at strain
/// `window_start`); the first window's means become the `reference` the offsets are taken from.
fn window_drifts(
    window: &Window,
    tested: &[Tested<'_>],
    rule: &SteadyRule,
    (span, window_start): (f64, f64),
    reference: &mut Vec<f64>,
) -> Vec<Drift> {
    tested
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let (mean, drift, fluctuation) = window.line(i, span);
            if reference.len() < tested.len() {
                reference.push(mean);
            }
            Drift {
                name: t.name,
                drift,
                offset: (mean - reference[i]).abs(),
                fluctuation,
                allowed: (rule.tolerance * fluctuation).max(t.absolute),
                window_start,
            }
        })
        .collect()
}

/// Mean and sample standard deviation (`n − 1` in the denominator; 0 for one value), as the
/// thesis's error bars of one standard deviation (Fig. 3.11). `None` for no values.
pub fn mean_sd(values: &[f64]) -> Option<(f64, f64)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() == 1 {
        return Some((mean, 0.0));
    }
    let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
    Some((mean, (ss / (n - 1.0)).sqrt()))
}

/// Confining pressures p₀ within this relative distance of the smallest of a group are one
/// pressure ([`group_pressures`]): runs prepared at one nominal p₀ whose p₀ is measured (the
/// mean stress at the start of the test) differ by a little.
pub const PRESSURE_TOLERANCE: f64 = 0.02;

/// Group pressures: sorted ascending, a value more than `PRESSURE_TOLERANCE` above the first
/// of the current group starts a new group. Returns each value's group (0 = the lowest) in the
/// input order; non-finite values get no group.
pub fn group_pressures(p0: &[f64]) -> Vec<Option<usize>> {
    let mut order: Vec<usize> = (0..p0.len()).filter(|&i| p0[i].is_finite()).collect();
    order.sort_by(|&a, &b| p0[a].total_cmp(&p0[b]));
    let mut out = vec![None; p0.len()];
    let mut group = 0;
    let mut first: Option<f64> = None;
    for i in order {
        match first {
            Some(f) if p0[i] <= f + PRESSURE_TOLERANCE * f.abs() => {}
            Some(_) => {
                group += 1;
                first = Some(p0[i]);
            }
            None => first = Some(p0[i]),
        }
        out[i] = Some(group);
    }
    out
}

/// Which scalar of the fabric tensor ⟨F⟩ (Eq. 2.16–2.17) measures its deviatoric part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FabricMeasure {
    /// The thesis's `F₁₁ − F₂₂` of a biaxial test with 1 the vertical axial direction
    /// (Fig. 3.10a): `F_yy − F_xx`, positive when contacts align with the loading. Signed,
    /// and meaningful because the principal axes stay on the sample's axes.
    Axial,
    /// `F₁ − F₂ = √((F_xx − F_yy)² + 4 F_xy²)`, the difference of the principal values: in a
    /// shear cell the principal axes turn to about 45° from the walls, where `F_xx − F_yy`
    /// says little.
    Principal,
}

impl FabricMeasure {
    /// The deviatoric fabric from the components; `None` when `Principal` lacks `F_xy`.
    pub fn value(self, xx: f64, yy: f64, xy: Option<f64>) -> Option<f64> {
        match self {
            FabricMeasure::Axial => Some(yy - xx),
            FabricMeasure::Principal => xy.map(|xy| ((xx - yy) * (xx - yy) + 4.0 * xy * xy).sqrt()),
        }
    }

    /// How the value is defined, for reports.
    pub fn definition(self) -> &'static str {
        match self {
            FabricMeasure::Axial => "F11-F22 = fabric_yy - fabric_xx (1 = vertical axial)",
            FabricMeasure::Principal => "F1-F2 = sqrt((fabric_xx - fabric_yy)^2 + 4 fabric_xy^2)",
        }
    }
}

/// A least-squares straight line `y = intercept + slope · x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Line {
    pub slope: f64,
    pub intercept: f64,
    /// Residual sum of squares.
    pub rss: f64,
    /// Points.
    pub n: usize,
    /// Variances and covariance of (slope, intercept), with 3 points or more.
    pub var_slope: Option<f64>,
    pub var_intercept: Option<f64>,
    pub cov: Option<f64>,
}

/// The least-squares line through at least two points with distinct x; `None` otherwise.
pub(crate) fn line_fit(x: &[f64], y: &[f64]) -> Option<Line> {
    let n = x.len();
    if n < 2 || y.len() != n || x.iter().all(|v| *v == x[0]) {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<f64>() / nf;
    let my = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|v| (v - mx) * (v - mx)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx.is_nan() || sxx <= 0.0 || !sxy.is_finite() {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let rss: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - intercept - slope * a).powi(2))
        .sum();
    let (var_slope, var_intercept, cov) = if n >= 3 {
        let s2 = rss / (nf - 2.0);
        (
            Some(s2 / sxx),
            Some(s2 * (1.0 / nf + mx * mx / sxx)),
            Some(-mx * s2 / sxx),
        )
    } else {
        (None, None, None)
    };
    Some(Line {
        slope,
        intercept,
        rss,
        n,
        var_slope,
        var_intercept,
        cov,
    })
}

/// Check parallel, finite arrays of fit points; `positive` also requires values > 0.
pub(crate) fn check_points(
    what: (&'static str, &'static str),
    x: &[f64],
    y: &[f64],
    positive: (bool, bool),
) -> Result<(), PackingError> {
    if x.len() != y.len() {
        return Err(PackingError::LengthMismatch {
            what: what.0,
            left: x.len(),
            right: y.len(),
        });
    }
    for (name, values, pos) in [(what.0, x, positive.0), (what.1, y, positive.1)] {
        let bad = |v: f64| !v.is_finite() || (pos && v <= 0.0);
        if let Some(index) = values.iter().position(|&v| bad(v)) {
            return Err(PackingError::BadValue {
                what: name,
                index,
                value: values[index],
                expected: if pos {
                    "a finite number > 0"
                } else {
                    "a finite number"
                },
            });
        }
    }
    Ok(())
}

/// The critical state line of Eq. 3.6, `e = e_ref exp(−n p′/p′_ref)`.
#[derive(Debug, Clone, PartialEq)]
pub struct CriticalStateLine {
    /// `e_ref` (the void ratio the line extrapolates to at p′ = 0).
    pub e_ref: f64,
    /// Its standard error (from that of `ln e_ref`), with 3 points or more.
    pub e_ref_se: Option<f64>,
    /// The exponent n.
    pub n: f64,
    /// Its standard error, with 3 points or more.
    pub n_se: Option<f64>,
    /// The reference mean stress p′_ref the fit was made with (N/m).
    pub p_ref: f64,
    /// Number of steady states fitted.
    pub points: usize,
    /// Root-mean-square residual of `ln e`.
    pub rms_ln_e: f64,
    /// Root-mean-square residual of `e` itself.
    pub rms_e: f64,
}

impl CriticalStateLine {
    /// The line's void ratio at mean stress `p`.
    pub fn void_ratio(&self, p: f64) -> f64 {
        self.e_ref * (-self.n * p / self.p_ref).exp()
    }
}

/// Fit Eq. 3.6 to steady states `(p′_cs, e_cs)`: least squares of
/// `ln e_cs = ln e_ref − n · p′_cs/p′_ref`.
///
/// Errors: [`PackingError::LengthMismatch`], [`PackingError::BadValue`] for a non-positive or
/// non-finite p′ or e, [`PackingError::InvalidParameter`] for a bad `p_ref`,
/// [`PackingError::TooFew`] with fewer than 2 points, [`PackingError::Degenerate`] when all p′
/// are equal.
pub fn fit_csl(p_cs: &[f64], e_cs: &[f64], p_ref: f64) -> Result<CriticalStateLine, PackingError> {
    check_points(("p_cs", "e_cs"), p_cs, e_cs, (true, true))?;
    if !(p_ref.is_finite() && p_ref > 0.0) {
        return Err(PackingError::InvalidParameter {
            name: "p_ref",
            value: p_ref,
            expected: "a positive mean stress",
        });
    }
    if p_cs.len() < 2 {
        return Err(PackingError::TooFew {
            what: "steady states",
            got: p_cs.len(),
            need: 2,
        });
    }
    let x: Vec<f64> = p_cs.iter().map(|p| p / p_ref).collect();
    let y: Vec<f64> = e_cs.iter().map(|e| e.ln()).collect();
    let line = line_fit(&x, &y).ok_or(PackingError::Degenerate(
        "all critical mean stresses are equal",
    ))?;
    let e_ref = line.intercept.exp();
    let n = -line.slope;
    let m = line.n as f64;
    let rms_e = (x
        .iter()
        .zip(e_cs)
        .map(|(x, e)| (e - e_ref * (-n * x).exp()).powi(2))
        .sum::<f64>()
        / m)
        .sqrt();
    Ok(CriticalStateLine {
        e_ref,
        e_ref_se: line.var_intercept.map(|v| e_ref * v.sqrt()),
        n,
        n_se: line.var_slope.map(f64::sqrt),
        p_ref,
        points: line.n,
        rms_ln_e: (line.rss / m).sqrt(),
        rms_e,
    })
}

/// The critical stress ratio `M = q_cs/p′_cs = 2 sin φ_cs` (Eq. 3.7).
#[derive(Debug, Clone, PartialEq)]
pub struct StressRatio {
    /// M.
    pub m: f64,
    /// Its standard error, with 2 points or more.
    pub m_se: Option<f64>,
    /// `φ_cs = asin(M/2)` in degrees; `None` if M/2 is outside [−1, 1].
    pub phi_cs_deg: Option<f64>,
    /// Standard error of φ_cs in degrees, `se(M) / (2 cos φ_cs)`.
    pub phi_cs_se_deg: Option<f64>,
    /// Number of steady states fitted.
    pub points: usize,
    /// Root-mean-square residual of q (N/m).
    pub rms_q: f64,
}

/// Fit `q_cs = M p′_cs` through the origin by least squares, `M = Σ q p / Σ p²`, with the
/// standard error `√(s² / Σ p²)`, `s² = RSS/(n − 1)`; then φ_cs from Eq. 3.7.
///
/// Errors: [`PackingError::LengthMismatch`], [`PackingError::BadValue`] (p′ must be positive),
/// [`PackingError::TooFew`] without points.
pub fn fit_stress_ratio(p_cs: &[f64], q_cs: &[f64]) -> Result<StressRatio, PackingError> {
    check_points(("p_cs", "q_cs"), p_cs, q_cs, (true, false))?;
    let n = p_cs.len();
    if n == 0 {
        return Err(PackingError::TooFew {
            what: "steady states",
            got: 0,
            need: 1,
        });
    }
    let spp: f64 = p_cs.iter().map(|p| p * p).sum();
    let spq: f64 = p_cs.iter().zip(q_cs).map(|(p, q)| p * q).sum();
    let m = spq / spp;
    let rss: f64 = p_cs
        .iter()
        .zip(q_cs)
        .map(|(p, q)| (q - m * p).powi(2))
        .sum();
    let m_se = (n >= 2).then(|| (rss / (n - 1) as f64 / spp).sqrt());
    let phi = (m.abs() <= 2.0).then(|| (m / 2.0).asin());
    Ok(StressRatio {
        m,
        m_se,
        phi_cs_deg: phi.map(f64::to_degrees),
        phi_cs_se_deg: match (phi, m_se) {
            (Some(phi), Some(se)) if phi.cos() > 0.0 => Some((se / (2.0 * phi.cos())).to_degrees()),
            _ => None,
        },
        points: n,
        rms_q: (rss / n as f64).sqrt(),
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Deterministic pseudo-noise, uniform in [−1, 1) (splitmix64 of `k` and `stream`).
    pub(crate) fn noise(k: usize, stream: u64) -> f64 {
        let mut z = (k as u64)
            .wrapping_add(stream.wrapping_mul(0x9e37_79b9_7f4a_7c15))
            .wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    fn strains(n: usize, to: f64) -> Vec<f64> {
        (0..n).map(|k| to * k as f64 / (n - 1) as f64).collect()
    }

    fn tested<'a>(e: &'a [f64], s: &'a [f64]) -> [Tested<'a>; 2] {
        [
            Tested {
                name: "void_ratio",
                values: e,
                absolute: ABSOLUTE_DRIFT,
            },
            Tested {
                name: "sin_phi",
                values: s,
                absolute: ABSOLUTE_DRIFT,
            },
        ]
    }

    #[test]
    fn a_plateau_after_a_transient_is_found_where_the_transient_has_decayed() {
        let eps = strains(2001, 0.4);
        let e: Vec<f64> = eps
            .iter()
            .enumerate()
            .map(|(k, x)| 0.24 + 0.1 * (-x / 0.03).exp() + 0.004 * noise(k, 1))
            .collect();
        let s: Vec<f64> = eps
            .iter()
            .enumerate()
            .map(|(k, x)| 0.42 + 0.15 * (-x / 0.02).exp() + 0.01 * noise(k, 2))
            .collect();
        let got = detect_steady(&eps, &tested(&e, &s), &SteadyRule::default()).unwrap();
        let Steadiness::Steady(st) = got else {
            panic!("no steady state: {got:?}")
        };
        eprintln!("{st:?}");
        // The transient 0.1 exp(−ε/0.03) equals the scatter (σ ≈ 0.0023) near ε = 0.11; the
        // start lies where it is a few σ.
        assert!(
            (0.05..0.15).contains(&st.start_strain),
            "start {}",
            st.start_strain
        );
        assert_eq!(st.samples, eps.len() - st.start);
        let (e_cs, e_sd) = mean_sd(&e[st.start..]).unwrap();
        assert!((e_cs - 0.24).abs() < 0.002, "e_cs {e_cs}");
        assert!((e_sd - 0.004 / 3f64.sqrt()).abs() < 0.001, "sd {e_sd}");
        let (s_cs, _) = mean_sd(&s[st.start..]).unwrap();
        assert!((s_cs - 0.42).abs() < 0.003, "sin phi {s_cs}");
        assert!(st.worst.iter().all(|d| d.steady() && d.ratio() <= 1.0));
    }

    #[test]
    fn a_series_still_drifting_has_no_steady_state() {
        let eps = strains(2001, 0.4);
        let e: Vec<f64> = eps
            .iter()
            .enumerate()
            .map(|(k, x)| 0.30 - 0.2 * x + 0.004 * noise(k, 3))
            .collect();
        let s: Vec<f64> = eps
            .iter()
            .enumerate()
            .map(|(k, _)| 0.4 + 0.01 * noise(k, 4))
            .collect();
        match detect_steady(&eps, &tested(&e, &s), &SteadyRule::default()).unwrap() {
            Steadiness::Drifting { drifts, span, .. } => {
                assert!(span >= DEFAULT_MIN_SPAN);
                let e = &drifts[0];
                assert!(!e.steady() && (e.drift - 0.2 * span).abs() < 0.003, "{e:?}");
                assert!(drifts[1].steady(), "{:?}", drifts[1]);
            }
            other => panic!("steady state found in a drifting series: {other:?}"),
        }
    }

    #[test]
    fn a_dense_sample_minimum_is_not_taken_for_a_steady_state() {
        // Contraction to a minimum near ε = 0.05, dilation, then a plateau from ε ≈ 0.25: a tail
        // through the minimum has a flat line but a shorter tail drifts upward.
        let eps = strains(2001, 0.5);
        let e: Vec<f64> = eps
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let shape = if x < 0.05 {
                    0.16 + 0.04 * (1.0 - x / 0.05).powi(2)
                } else if x < 0.25 {
                    0.16 + 0.08 * (x - 0.05) / 0.2
                } else {
                    0.24
                };
                shape + 0.002 * noise(k, 5)
            })
            .collect();
        let s: Vec<f64> = eps.iter().map(|_| 0.4).collect();
        let got = detect_steady(&eps, &tested(&e, &s), &SteadyRule::default()).unwrap();
        let Steadiness::Steady(st) = got else {
            panic!("{got:?}")
        };
        assert!(st.start_strain > 0.2, "start {}", st.start_strain);
    }

    #[test]
    fn noise_free_series_use_the_absolute_floor_and_short_ones_are_too_short() {
        let eps = strains(1001, 0.4);
        let e: Vec<f64> = eps.iter().map(|x| 0.24 + 0.1 * (-x / 0.03).exp()).collect();
        let one = [Tested {
            name: "void_ratio",
            values: &e,
            absolute: ABSOLUTE_DRIFT,
        }];
        let Steadiness::Steady(st) = detect_steady(&eps, &one, &SteadyRule::default()).unwrap()
        else {
            panic!("no steady state")
        };
        // The drift across the tail is at most 1e-4: 0.1 exp(−ε/0.03) < 1e-4 beyond ε ≈ 0.21.
        assert!(
            (0.15..0.25).contains(&st.start_strain),
            "{}",
            st.start_strain
        );
        let short = &eps[..100]; // spans 0.04 < 0.05
        let one = [Tested {
            name: "void_ratio",
            values: &e[..100],
            absolute: ABSOLUTE_DRIFT,
        }];
        assert!(matches!(
            detect_steady(short, &one, &SteadyRule::default()).unwrap(),
            Steadiness::TooShort { samples: 100, .. }
        ));
        assert!(matches!(
            detect_steady(
                &eps[..5],
                &[Tested {
                    values: &e[..4],
                    ..one[0]
                }],
                &SteadyRule::default()
            ),
            Err(PackingError::LengthMismatch { .. })
        ));
        let rule = SteadyRule {
            tolerance: f64::NAN,
            ..SteadyRule::default()
        };
        assert!(matches!(
            detect_steady(&eps, &[], &rule),
            Err(PackingError::InvalidParameter { .. })
        ));
        let mut bad = e.clone();
        bad[7] = f64::NAN;
        assert!(matches!(
            detect_steady(
                &eps,
                &[Tested {
                    values: &bad,
                    ..one[0]
                }],
                &SteadyRule::default()
            ),
            Err(PackingError::BadValue { index: 7, .. })
        ));
    }

    #[test]
    fn the_critical_state_line_is_recovered_from_exact_points() {
        let (e_ref, n, p_ref) = (0.25f64, 0.08f64, 20e3f64);
        let p = [20e3, 40e3, 80e3, 160e3, 320e3];
        let e: Vec<f64> = p.iter().map(|p| e_ref * (-n * p / p_ref).exp()).collect();
        let f = fit_csl(&p, &e, p_ref).unwrap();
        assert!((f.e_ref - e_ref).abs() < 1e-12, "{f:?}");
        assert!((f.n - n).abs() < 1e-12, "{f:?}");
        assert!(f.rms_ln_e < 1e-12 && f.rms_e < 1e-12);
        assert!(f.n_se.is_some_and(|s| s < 1e-9));
        assert_eq!(f.points, 5);
        assert!((f.void_ratio(80e3) - e[2]).abs() < 1e-12);
        // Two points: exact, without standard errors.
        let two = fit_csl(&p[..2], &e[..2], p_ref).unwrap();
        assert!((two.n - n).abs() < 1e-12 && two.n_se.is_none());
        assert!(matches!(
            fit_csl(&[1.0, 1.0], &[0.2, 0.3], 1.0),
            Err(PackingError::Degenerate(_))
        ));
        assert!(matches!(
            fit_csl(&[1.0], &[0.2], 1.0),
            Err(PackingError::TooFew { got: 1, .. })
        ));
        assert!(matches!(
            fit_csl(&[1.0, 2.0], &[0.2, -0.3], 1.0),
            Err(PackingError::BadValue { index: 1, .. })
        ));
        assert!(matches!(
            fit_csl(&[1.0, 2.0], &[0.2, 0.3], 0.0),
            Err(PackingError::InvalidParameter { .. })
        ));
    }

    #[test]
    fn m_and_phi_cs_from_exact_points() {
        let m = 2.0 * 26f64.to_radians().sin();
        let p: Vec<f64> = (1..=12).map(|k| 8e3 * k as f64).collect();
        let q: Vec<f64> = p.iter().map(|p| m * p).collect();
        let f = fit_stress_ratio(&p, &q).unwrap();
        assert!((f.m - m).abs() < 1e-12);
        assert!((f.phi_cs_deg.unwrap() - 26.0).abs() < 1e-9);
        assert!(f.m_se.unwrap() < 1e-9 && f.phi_cs_se_deg.unwrap() < 1e-9);
        // Scatter gives a standard error that covers the truth.
        let q: Vec<f64> = p
            .iter()
            .enumerate()
            .map(|(k, p)| m * p * (1.0 + 0.03 * noise(k, 9)))
            .collect();
        let f = fit_stress_ratio(&p, &q).unwrap();
        let se = f.m_se.unwrap();
        assert!(se > 0.0 && (f.m - m).abs() < 4.0 * se, "{f:?}");
        assert!(fit_stress_ratio(&p[..1], &q[..1]).unwrap().m_se.is_none());
        assert!(fit_stress_ratio(&[1.0], &[3.0])
            .unwrap()
            .phi_cs_deg
            .is_none());
        assert!(matches!(
            fit_stress_ratio(&[], &[]),
            Err(PackingError::TooFew { .. })
        ));
    }

    #[test]
    fn white_noise_is_steady_from_the_start() {
        let eps = strains(2001, 0.4);
        for stream in 20..40 {
            let e: Vec<f64> = (0..eps.len())
                .map(|k| 0.2 + 0.003 * noise(k, stream))
                .collect();
            let s: Vec<f64> = (0..eps.len())
                .map(|k| 0.4 + 0.02 * noise(k, 99 + stream))
                .collect();
            match detect_steady(&eps, &tested(&e, &s), &SteadyRule::default()).unwrap() {
                Steadiness::Steady(st) => assert_eq!(st.start, 0, "stream {stream}: {st:?}"),
                other => panic!("stream {stream}: {other:?}"),
            }
        }
    }

    #[test]
    fn pressures_group_within_the_tolerance() {
        let g = group_pressures(&[64e3, 16e3, 16.2e3, f64::NAN, 32e3, 63.5e3, 15.9e3]);
        assert_eq!(
            g,
            vec![Some(2), Some(0), Some(0), None, Some(1), Some(2), Some(0)]
        );
        assert!(group_pressures(&[]).is_empty());
    }

    #[test]
    fn fabric_measures() {
        assert_eq!(FabricMeasure::Axial.value(1.6, 2.0, None), Some(2.0 - 1.6));
        assert_eq!(FabricMeasure::Principal.value(1.6, 2.0, None), None);
        let v = FabricMeasure::Principal
            .value(1.8, 1.8, Some(0.15))
            .unwrap();
        assert!((v - 0.3).abs() < 1e-12);
        assert_eq!(mean_sd(&[]), None);
        assert_eq!(mean_sd(&[2.0]), Some((2.0, 0.0)));
        let (m, s) = mean_sd(&[1.0, 2.0, 3.0]).unwrap();
        assert!((m - 2.0).abs() < 1e-15 && (s - 1.0).abs() < 1e-15);
    }
}
