//! What a packing run measures at large deformation and at its peak (thesis Secs. 3.3.1 and
//! 3.3.3): the steady state of each run with its means (Eq. 3.6–3.7 take them), the peak Mohr
//! circle and the mean-stress friction angle, and the fits across runs (the critical state line,
//! M, the anisotropy line of Fig. 3.12, the envelope of each μ).

use super::data::{PackingRun, Row};
use crate::analysis::critical_state::{
    self, CriticalStateLine, PackingError, Steadiness, SteadyRule, StressRatio, Tested,
};
use crate::analysis::mohr_coulomb::{self, Circle, Envelope};

/// Start of the window over which [`mean_friction`] averages the deviator stress, in axial
/// strain: past the elastic rise of a dense sample.
pub const MEAN_FROM_STRAIN: f64 = 0.02;

/// The samples a steady state is judged on: (strain, sin φ, row) in strain order, every sample
/// with a strain and sin φ (and a void ratio, when the run samples one).
pub struct Tested3 {
    /// The samples.
    pub rows: Vec<(f64, f64, Row)>,
    /// Whether the void ratio is tested besides sin φ.
    pub with_e: bool,
}

/// How a run's steady state came out.
pub enum Outcome {
    /// No test-phase sample has a strain and sin φ.
    NoSamples,
    /// The detection refused its input.
    Error(PackingError),
    /// Judged: steady, drifting or too short.
    Judged(Steadiness),
}

/// The mean and standard deviation of each quantity over a steady tail.
#[derive(Debug, Clone, Copy, Default)]
pub struct SteadyStats {
    /// Void ratio e_cs.
    pub e: Option<(f64, f64)>,
    /// Mean stress p′_cs (N/m).
    pub p: Option<(f64, f64)>,
    /// Deviatoric stress q_cs (N/m).
    pub q: Option<(f64, f64)>,
    /// sin φ_cs.
    pub sin_phi: Option<(f64, f64)>,
    /// Coordination number Z_cs.
    pub z: Option<(f64, f64)>,
    /// The thesis's deviatoric fabric of the run's kind ([`PackingRun::fabric_measure`]).
    pub fabric: Option<(f64, f64)>,
    /// F_yy − F_xx, whatever the kind.
    pub axial_fabric: Option<(f64, f64)>,
}

/// A run's steady state: the samples judged, the outcome and, when steady, its statistics.
pub struct RunSteady {
    /// The samples judged.
    pub tested: Tested3,
    /// The outcome.
    pub outcome: Outcome,
    /// The steady tail's statistics.
    pub stats: Option<SteadyStats>,
}

/// One steady run, as the fits across runs take it.
#[derive(Debug, Clone, Copy)]
pub struct SteadyPoint {
    /// The run.
    pub run: i64,
    /// Its confining pressure p₀ (N/m).
    pub p0: Option<f64>,
    /// p′_cs (N/m).
    pub p: Option<f64>,
    /// q_cs (N/m).
    pub q: Option<f64>,
    /// e_cs.
    pub e: Option<f64>,
    /// The deviatoric fabric at the steady state.
    pub fabric: Option<f64>,
    /// Z_cs.
    pub z: Option<f64>,
}

impl SteadyPoint {
    /// The point of `run` whose tail has the statistics `s`.
    pub fn of(run: &PackingRun, s: &SteadyStats) -> Self {
        let m = |x: Option<(f64, f64)>| x.map(|m| m.0);
        Self {
            run: run.id,
            p0: run.p0,
            p: m(s.p),
            q: m(s.q),
            e: m(s.e),
            fabric: m(s.fabric),
            z: m(s.z),
        }
    }
}

impl RunSteady {
    /// The run's point for the fits, when it is steady.
    pub fn point(&self, run: &PackingRun) -> Option<SteadyPoint> {
        Some(SteadyPoint::of(run, self.stats.as_ref()?))
    }
}

/// The steady state of one run (see `analysis::critical_state`): sin φ always, e where the run
/// samples it.
pub fn steady_state(run: &PackingRun, rule: &SteadyRule) -> RunSteady {
    let with_e = run.rows.iter().any(|r| r.e.is_some());
    let mut rows: Vec<(f64, f64, Row)> = run
        .rows
        .iter()
        .filter_map(|r| {
            let ok = !with_e || r.e.is_some();
            Some((r.strain?, r.sin_phi()?, *r)).filter(|_| ok)
        })
        .collect();
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let tested = Tested3 { rows, with_e };
    if tested.rows.is_empty() {
        return RunSteady {
            tested,
            outcome: Outcome::NoSamples,
            stats: None,
        };
    }
    let strain: Vec<f64> = tested.rows.iter().map(|r| r.0).collect();
    let sin_phi: Vec<f64> = tested.rows.iter().map(|r| r.1).collect();
    let e: Vec<f64> = tested.rows.iter().filter_map(|r| r.2.e).collect();
    let mut series = vec![Tested {
        name: "sin_phi",
        values: &sin_phi,
        absolute: critical_state::ABSOLUTE_DRIFT,
    }];
    if with_e {
        series.insert(
            0,
            Tested {
                name: "void_ratio",
                values: &e,
                absolute: critical_state::ABSOLUTE_DRIFT,
            },
        );
    }
    let (outcome, stats) = match critical_state::detect_steady(&strain, &series, rule) {
        Err(err) => (Outcome::Error(err), None),
        Ok(st) => {
            let stats = match &st {
                Steadiness::Steady(s) => Some(tail_stats(run, &tested.rows[s.start..])),
                _ => None,
            };
            (Outcome::Judged(st), stats)
        }
    };
    RunSteady {
        tested,
        outcome,
        stats,
    }
}

/// The final state of a run: the means over its last `span` of strain, as a point for the fits
/// across runs where the run has not reached a steady state by the rule (the thesis's error bars
/// are the spread of "the analyzed data" at large strain, Fig. 3.11).
pub fn final_state(run: &PackingRun, span: f64) -> Option<SteadyPoint> {
    let end = run
        .rows
        .iter()
        .filter_map(|r| r.strain)
        .fold(f64::NEG_INFINITY, f64::max);
    let tail: Vec<(f64, f64, Row)> = run
        .rows
        .iter()
        .filter_map(|r| Some((r.strain?, r.sin_phi()?, *r)))
        .filter(|r| r.0 >= end - span)
        .collect();
    (tail.len() >= 2).then(|| SteadyPoint::of(run, &tail_stats(run, &tail)))
}

/// The means and spreads of a steady tail.
fn tail_stats(run: &PackingRun, tail: &[(f64, f64, Row)]) -> SteadyStats {
    let stat = |f: &dyn Fn(&Row) -> Option<f64>| {
        critical_state::mean_sd(&tail.iter().filter_map(|r| f(&r.2)).collect::<Vec<f64>>())
    };
    let measure = run.fabric_measure();
    SteadyStats {
        e: stat(&|r| r.e),
        p: stat(&|r| r.p),
        q: stat(&|r| r.q),
        sin_phi: critical_state::mean_sd(&tail.iter().map(|r| r.1).collect::<Vec<f64>>()),
        z: stat(&|r| r.z),
        fabric: stat(&|r| measure.value(r.fxx?, r.fyy?, r.fxy)),
        axial_fabric: stat(&|r| Some(r.fyy? - r.fxx?)),
    }
}

/// The critical state line (Eq. 3.6) through the steady points with a void ratio and a mean
/// stress.
pub struct Csl {
    /// The points fitted.
    pub points: Vec<SteadyPoint>,
    /// p′_ref (N/m) and the runs it is the mean of.
    pub p_ref: Option<(f64, Vec<i64>)>,
    /// The fit, once there is a p′_ref.
    pub fit: Option<Result<CriticalStateLine, PackingError>>,
}

/// Fit Eq. 3.6 about p′_ref: the mean p′_cs of the steady runs of the lowest p₀ (Sec. 3.3.1),
/// or without any p₀ the lowest p′_cs.
pub fn csl(points: &[SteadyPoint]) -> Csl {
    let points: Vec<SteadyPoint> = points
        .iter()
        .filter(|s| s.p.is_some_and(|p| p > 0.0) && s.e.is_some_and(|e| e > 0.0))
        .copied()
        .collect();
    let p0: Vec<f64> = points.iter().map(|s| s.p0.unwrap_or(f64::NAN)).collect();
    let groups = critical_state::group_pressures(&p0);
    let reference: Vec<&SteadyPoint> = if groups.iter().any(Option::is_some) {
        points
            .iter()
            .zip(&groups)
            .filter(|(_, g)| **g == Some(0))
            .map(|(s, _)| s)
            .collect()
    } else {
        points
            .iter()
            .min_by(|a, b| a.p.unwrap_or(0.0).total_cmp(&b.p.unwrap_or(0.0)))
            .into_iter()
            .collect()
    };
    let p_ref =
        critical_state::mean_sd(&reference.iter().filter_map(|s| s.p).collect::<Vec<f64>>())
            .map(|m| (m.0, reference.iter().map(|s| s.run).collect()));
    let fit = p_ref.as_ref().map(|(p_ref, _)| {
        let p: Vec<f64> = points.iter().filter_map(|s| s.p).collect();
        let e: Vec<f64> = points.iter().filter_map(|s| s.e).collect();
        critical_state::fit_csl(&p, &e, *p_ref)
    });
    Csl { points, p_ref, fit }
}

/// M = q/p′ of the steady points (Eq. 3.7) and the angle φ_cs it gives.
pub fn stress_ratio(points: &[SteadyPoint]) -> Result<StressRatio, PackingError> {
    let (p, q): (Vec<f64>, Vec<f64>) = points
        .iter()
        .filter_map(|s| Some((s.p.filter(|p| *p > 0.0)?, s.q?)))
        .unzip();
    critical_state::fit_stress_ratio(&p, &q)
}

/// The anisotropy line of Fig. 3.12: the steady deviatoric fabric against p′_cs, fitted by a
/// straight line `f = f₀ + k p′`; (k per N/m, its error, f₀, its error) with 3 points or more.
pub fn anisotropy_line(points: &[SteadyPoint]) -> Option<(f64, f64, f64, f64)> {
    let (p, f): (Vec<f64>, Vec<f64>) = points
        .iter()
        .filter_map(|s| Some((s.p?, s.fabric?)))
        .unzip();
    crate::analysis::power_law::least_squares(&p, &f)
}

/// The standard deviation of a series about its least-squares line over the points with
/// x ≥ `from` (n − 2 degrees of freedom): the fluctuation of sin φ at large strain with the slow
/// drift of a small sample taken out. `None` with fewer than 3 points.
pub fn detrended_sd(series: &[(f64, f64)], from: f64) -> Option<f64> {
    let (x, y): (Vec<f64>, Vec<f64>) = series.iter().filter(|p| p.0 >= from).copied().unzip();
    let (slope, _, intercept, _) = crate::analysis::power_law::least_squares(&x, &y)?;
    let rss: f64 = x
        .iter()
        .zip(&y)
        .map(|(x, y)| (y - intercept - slope * x).powi(2))
        .sum();
    Some((rss / (x.len() as f64 - 2.0)).sqrt())
}

/// The friction angle (degrees) of the mean deviator stress over the samples from
/// [`MEAN_FROM_STRAIN`] on, sin φ = ⟨σ₁ − σ₂⟩/⟨σ₁ + σ₂⟩, and the standard deviation of the
/// samples' sin φ about their mean there. The thesis gives its φ_macro at φ_micro = 0 this way
/// (Sec. 3.3.3, "calculated from the average of the deviator stress"): without friction a
/// sample has no peak above its critical state, and the largest sample of a fluctuating sin φ,
/// which the peak is, lies above the mean by about as many standard deviations as the test has
/// independent stretches.
pub fn mean_friction(rows: &[Row]) -> Option<(f64, f64)> {
    mean_friction_over(rows, MEAN_FROM_STRAIN, f64::INFINITY)
}

/// [`mean_friction`] over the samples with `from ≤ ε < to`.
pub fn mean_friction_over(rows: &[Row], from: f64, to: f64) -> Option<(f64, f64)> {
    let late: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter(|r| r.strain.is_some_and(|e| e >= from && e < to))
        .filter_map(|r| {
            let (dev, sum) = match (r.sigma_1, r.sigma_2, r.p, r.q) {
                (Some(s1), Some(s2), _, _) => (s1 - s2, s1 + s2),
                (_, _, Some(p), Some(q)) => (q, 2.0 * p),
                _ => return None,
            };
            Some((dev, sum, r.sin_phi()?))
        })
        .collect();
    if late.len() < 2 {
        return None;
    }
    let n = late.len() as f64;
    let (dev, sum) = late.iter().fold((0.0, 0.0), |(d, s), r| (d + r.0, s + r.1));
    if sum <= 0.0 {
        return None;
    }
    let mean_sin = late.iter().map(|r| r.2).sum::<f64>() / n;
    let var = late.iter().map(|r| (r.2 - mean_sin).powi(2)).sum::<f64>() / (n - 1.0);
    Some(((dev / sum).clamp(-1.0, 1.0).asin().to_degrees(), var.sqrt()))
}

/// A run's peak state (Sec. 3.3.3): the sample of its largest sin φ and its Mohr circle.
#[derive(Debug, Clone, Copy)]
pub struct PeakState {
    /// The peak's strain.
    pub strain: Option<f64>,
    /// sin φ at the peak.
    pub sin_phi: f64,
    /// The peak's circle, from σ₁, σ₂ or from p′ ± q/2, if the sample has either.
    pub circle: Option<Circle>,
    /// Whether the circle came from the principal stresses (else p′ and q).
    pub from_principal: bool,
    /// The run's [`mean_friction`].
    pub mean: Option<(f64, f64)>,
}

/// The peak state of a run; `None` when no test-phase sample has sin φ.
pub fn peak(run: &PackingRun) -> Option<PeakState> {
    let rows: Vec<(f64, &Row)> = run
        .rows
        .iter()
        .filter_map(|r| Some((r.sin_phi()?, r)))
        .collect();
    let sin_phi: Vec<f64> = rows.iter().map(|r| r.0).collect();
    let (peak, row) = rows[mohr_coulomb::peak_index(&sin_phi)?];
    let (circle, from_principal) = match (row.sigma_1, row.sigma_2, row.p, row.q) {
        (Some(s1), Some(s2), _, _) => (Some(Circle::from_principal(s1, s2)), true),
        (_, _, Some(p), Some(q)) => (Some(Circle::from_invariants(p, q)), false),
        _ => (None, false),
    };
    Some(PeakState {
        strain: row.strain,
        sin_phi: peak,
        circle,
        from_principal,
        mean: mean_friction(&run.rows),
    })
}

/// One peak circle of an envelope: the run, μ, the confining pressure (p₀, or σ₂ at the peak),
/// the circle and the run's φ_mean.
#[derive(Debug, Clone, Copy)]
pub struct Peak {
    /// The run.
    pub run: i64,
    /// μ.
    pub mu: f64,
    /// Confining pressure (N/m).
    pub confining: f64,
    /// The peak circle.
    pub circle: Circle,
    /// φ_mean (degrees).
    pub phi_mean: Option<f64>,
}

impl Peak {
    /// The circle `run` adds to its μ's envelope at its peak `state`: `None` without a circle
    /// or a μ. The confining pressure is p₀, or σ₂ at the peak when the run has none.
    pub fn of(run: &PackingRun, state: &PeakState) -> Option<Self> {
        let circle = state.circle?;
        Some(Self {
            run: run.id,
            mu: run.mu?,
            confining: run.p0.unwrap_or(circle.principal().1),
            circle,
            phi_mean: state.mean.map(|m| m.0),
        })
    }
}

/// The peak circles of `runs` (those that have one).
pub fn peaks<'a>(runs: impl IntoIterator<Item = &'a PackingRun>) -> Vec<Peak> {
    runs.into_iter()
        .filter_map(|r| Peak::of(r, &peak(r)?))
        .collect()
}

/// The Mohr–Coulomb envelope of the runs of one μ.
pub struct EnvelopeGroup {
    /// μ.
    pub mu: f64,
    /// φ_micro = atan μ (degrees).
    pub phi_micro: f64,
    /// Its runs.
    pub runs: Vec<i64>,
    /// Distinct confining pressures among them.
    pub pressures: usize,
    /// The mean of the runs' φ_mean and its standard error (with two runs or more).
    pub phi_mean: Option<(f64, Option<f64>)>,
    /// The envelope; with one pressure, the line through the origin (c = 0 assumed).
    pub fit: Result<Envelope, PackingError>,
}

/// The Mohr–Coulomb envelope of each μ (Sec. 3.3.3), in increasing μ (grouped exactly: μ is a
/// parameter).
pub fn envelope_groups(peaks: &[Peak]) -> Vec<EnvelopeGroup> {
    let mut mus: Vec<f64> = peaks.iter().map(|p| p.mu).collect();
    mus.sort_by(f64::total_cmp);
    mus.dedup();
    mus.into_iter()
        .map(|mu| {
            let members: Vec<&Peak> = peaks.iter().filter(|p| p.mu == mu).collect();
            let circles: Vec<Circle> = members.iter().map(|p| p.circle).collect();
            let p0: Vec<f64> = members.iter().map(|p| p.confining).collect();
            let pressures = critical_state::group_pressures(&p0)
                .into_iter()
                .flatten()
                .max()
                .map_or(0, |g| g + 1);
            let means: Vec<f64> = members.iter().filter_map(|p| p.phi_mean).collect();
            let phi_mean = critical_state::mean_sd(&means).map(|(m, sd)| {
                (
                    m,
                    (means.len() > 1).then(|| sd / (means.len() as f64).sqrt()),
                )
            });
            let fit = if pressures >= 2 {
                mohr_coulomb::envelope(&circles)
            } else {
                mohr_coulomb::envelope_without_cohesion(&circles)
            };
            EnvelopeGroup {
                mu,
                phi_micro: mohr_coulomb::micro_friction_angle_deg(mu),
                runs: members.iter().map(|p| p.run).collect(),
                pressures,
                phi_mean,
                fit,
            }
        })
        .collect()
}

/// The (φ_micro, φ_peak) points of the groups with μ > 0 and an envelope, for the friction law
/// of Fig. 3.15.
pub fn law_points(groups: &[EnvelopeGroup]) -> Vec<(f64, f64)> {
    groups
        .iter()
        .filter(|g| g.mu > 0.0)
        .filter_map(|g| Some((g.phi_micro, g.fit.as_ref().ok()?.phi_deg)))
        .collect()
}
