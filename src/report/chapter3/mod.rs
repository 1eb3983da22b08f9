//! `polydem report chapter3`: the thesis's Chapter 3 (Sec. 3.3, Table 3.1, Figs. 3.9–3.15)
//! computed from a database's biaxial tests and written as one markdown page with its figures,
//! next to the thesis's numbers.
//!
//! The runs are taken apart by sample size N (the thesis uses 900 grains for the critical state
//! and 400 for the friction study) and by μ. Within one (N, μ):
//! - **critical state** (Sec. 3.3.1): each run's steady state by the rule of
//!   `analysis::critical_state`, the critical state line of Eq. 3.6, M and φ_cs of Eq. 3.7, Z_cs
//!   and the anisotropy line of Fig. 3.12 over the steady runs; for each dense and loose sample of
//!   one seed and p₀ the void ratio after preparation (Table 3.1), at the end of the test, and
//!   the strain at which the two samples' e and Z come together (the thesis: Z first);
//! - **friction** (Sec. 3.3.3): the Mohr–Coulomb envelope of the peak circles, the mean-stress
//!   angle φ_mean of the thesis's frictionless value, the angle of the last 0.1 of strain (φ_cs
//!   of Fig. 3.15), and across μ the power law φ_peak = a φ_micro^b + d.

pub mod bands;
pub mod data;
pub mod figures;
pub mod models;
mod page;
pub mod sliding;

pub use page::write;

use crate::analysis::critical_state::{self, SteadyRule};
use crate::analysis::mohr_coulomb;
use data::PackingRun;
use serde::Serialize;

/// Strain bins in which the dense and loose samples' series are compared.
pub const BIN: f64 = 0.01;
/// The dense and loose samples have come together in a quantity once their difference stays
/// within this fraction of its value at the start of the test.
pub const CONVERGED: f64 = 0.25;
/// The span of strain at the end of a test over which its final state is averaged: the final e
/// of a pair, φ_cs of the friction study.
pub const FINAL_SPAN: f64 = 0.1;
/// The strain from which the fluctuations of sin φ are measured (about their trend).
pub const FLUCTUATION_FROM: f64 = 0.1;

/// The report of a selection of biaxial tests.
pub struct Report {
    /// The runs.
    pub runs: Vec<PackingRun>,
    /// Each run's steady state, in the order of `runs`.
    pub steady: Vec<models::RunSteady>,
    /// The steady-state rule.
    pub rule: SteadyRule,
    /// The page's numbers.
    pub summary: Summary,
}

/// A dense and a loose sample of one seed and p₀ (Figs. 3.9–3.10, Table 3.1).
#[derive(Debug, Clone, Serialize)]
pub struct Pair {
    /// p₀ (N/m).
    pub p0: f64,
    /// The seed.
    pub seed: Option<i64>,
    /// The dense and the loose run.
    pub runs: (i64, i64),
    /// e at the start of the test, dense and loose.
    pub e_start: (f64, f64),
    /// Mean e over the last [`FINAL_SPAN`] of strain, dense and loose.
    pub e_end: (f64, f64),
    /// The strain from which on the two samples' e differ by at most [`CONVERGED`] of their
    /// first bin's difference.
    pub e_meet: Option<f64>,
    /// The same for Z.
    pub z_meet: Option<f64>,
    /// The test's largest strain.
    pub strain_end: f64,
}

/// The critical state of one (N, μ).
#[derive(Debug, Clone, Serialize)]
pub struct Critical {
    /// μ.
    pub mu: f64,
    /// Runs.
    pub runs: usize,
    /// Steady runs.
    pub steady_runs: usize,
    /// Whether the fits below are over the steady states (at two pressures or more), or else
    /// over every run's final state (the last [`FINAL_SPAN`] of strain).
    pub steady_basis: bool,
    /// The points the fits are over.
    #[serde(skip)]
    pub points: Vec<models::SteadyPoint>,
    /// The protocols present.
    pub protocols: Vec<String>,
    /// Distinct p₀ among the points fitted.
    pub pressures: usize,
    /// The dense/loose pairs.
    pub pairs: Vec<Pair>,
    /// Eq. 3.6.
    pub csl: Option<Line>,
    /// Why there is no line.
    pub csl_error: Option<String>,
    /// Eq. 3.7.
    pub m: Option<Ratio>,
    /// Z_cs: mean and standard deviation over the points' means.
    pub z_cs: Option<(f64, f64)>,
    /// The range of e_cs over the points.
    pub e_cs: Option<(f64, f64)>,
    /// Fig. 3.12: the steady deviatoric fabric against p′ (slope per kN/m, its error, intercept,
    /// its error).
    pub anisotropy: Option<(f64, f64, f64, f64)>,
}

/// The critical state line of Eq. 3.6 as the page shows it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Line {
    /// e_ref and its error.
    pub e_ref: (f64, Option<f64>),
    /// n and its error.
    pub n: (f64, Option<f64>),
    /// p′_ref (N/m).
    pub p_ref: f64,
    /// Steady runs fitted.
    pub points: usize,
    /// rms residual of ln e.
    pub rms_ln_e: f64,
}

/// M and φ_cs of Eq. 3.7 as the page shows them.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Ratio {
    /// M and its error.
    pub m: (f64, Option<f64>),
    /// φ_cs (degrees) and its error.
    pub phi_cs: Option<(f64, Option<f64>)>,
}

/// The envelope of one (N, μ) with its mean and final angles (Figs. 3.14–3.15).
#[derive(Debug, Clone, Serialize)]
pub struct Friction {
    /// μ.
    pub mu: f64,
    /// φ_micro = atan μ (degrees).
    pub phi_micro: f64,
    /// Runs.
    pub runs: usize,
    /// Distinct confining pressures.
    pub pressures: usize,
    /// The envelope's φ_peak and its error (degrees), and the cohesion (N/m).
    pub phi_peak: Option<(f64, Option<f64>, f64)>,
    /// Why there is no envelope.
    pub error: Option<String>,
    /// φ_mean over the runs (degrees) and its standard error.
    pub phi_mean: Option<(f64, Option<f64>)>,
    /// φ of the mean deviator stress over the last [`FINAL_SPAN`] of each run, mean over the
    /// runs and its standard error (degrees).
    pub phi_cs: Option<(f64, Option<f64>)>,
    /// The standard deviation of sin φ about its trend from ε₁ = [`FLUCTUATION_FROM`], mean over
    /// the runs and its standard error.
    pub fluctuation: Option<(f64, Option<f64>)>,
}

/// The friction law of Fig. 3.15 over one N.
#[derive(Debug, Clone, Serialize)]
pub struct Law {
    /// a, b, d.
    pub abd: (f64, f64, f64),
    /// Their errors.
    pub se: Option<(f64, f64, f64)>,
    /// Points fitted.
    pub points: usize,
    /// rms residual (degrees).
    pub rms: f64,
    /// b at the end of its searched range.
    pub b_at_bound: bool,
}

/// One sample size's results.
#[derive(Debug, Clone, Serialize)]
pub struct Size {
    /// N (`None`: not recorded).
    pub grains: Option<i64>,
    /// Runs.
    pub runs: usize,
    /// Per μ with a critical state line or a dense/loose pair.
    pub critical: Vec<Critical>,
    /// Per μ.
    pub friction: Vec<Friction>,
    /// The friction law over the μ > 0 envelopes.
    pub law: Option<Law>,
    /// Why there is no law.
    pub law_error: Option<String>,
    /// rms of the envelopes' φ_peak about the thesis's law (degrees).
    pub thesis_rms: Option<f64>,
}

/// The page's numbers, also printed by `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Runs in the selection.
    pub runs: usize,
    /// Their wall time (s), where recorded.
    pub wall_seconds: f64,
    /// The steady-state window and tolerance.
    pub rule: (f64, f64),
    /// Per N (the strain-controlled tests).
    pub sizes: Vec<Size>,
    /// The stress-controlled tests' drop-offs of n_s (Sec. 3.2).
    pub sliding: Option<sliding::Sliding>,
    /// The shear bands of the strain-controlled tests that kept frames (Sec. 3.3.2), read
    /// from their kept states by [`bands::load`] and set by the caller.
    pub bands: Option<bands::Bands>,
}

/// Judge every run and fit each sample size's studies.
pub fn analyse(runs: Vec<PackingRun>, rule: SteadyRule) -> Report {
    let steady: Vec<models::RunSteady> = runs
        .iter()
        .map(|r| models::steady_state(r, &rule))
        .collect();
    // The small-deformation tests under a rising σ₁ are not critical states or peaks.
    let large = |r: &PackingRun| r.control.as_deref() != Some("stress");
    let mut grains: Vec<Option<i64>> = runs.iter().filter(|r| large(r)).map(|r| r.grains).collect();
    grains.sort();
    grains.dedup();
    let sizes = grains
        .into_iter()
        .map(|n| {
            let members: Vec<usize> = (0..runs.len())
                .filter(|&i| runs[i].grains == n && large(&runs[i]))
                .collect();
            size(&runs, &steady, n, &members)
        })
        .collect();
    let summary = Summary {
        runs: runs.len(),
        wall_seconds: runs.iter().filter_map(|r| r.wall_seconds).sum(),
        rule: (rule.min_span, rule.tolerance),
        sizes,
        sliding: sliding::analyse(&runs),
        bands: None,
    };
    Report {
        runs,
        steady,
        rule,
        summary,
    }
}

/// The μ values of `members`, in order.
fn mus(runs: &[PackingRun], members: &[usize]) -> Vec<f64> {
    let mut mus: Vec<f64> = members.iter().filter_map(|&i| runs[i].mu).collect();
    mus.sort_by(f64::total_cmp);
    mus.dedup();
    mus
}

fn size(
    runs: &[PackingRun],
    steady: &[models::RunSteady],
    grains: Option<i64>,
    members: &[usize],
) -> Size {
    let mut critical = Vec::new();
    for mu in mus(runs, members) {
        let of_mu: Vec<usize> = members
            .iter()
            .copied()
            .filter(|&i| runs[i].mu == Some(mu))
            .collect();
        if let Some(c) = critical_of(runs, steady, mu, &of_mu) {
            critical.push(c);
        }
    }
    let peaks = models::peaks(members.iter().map(|&i| &runs[i]));
    let groups = models::envelope_groups(&peaks);
    let friction = groups
        .iter()
        .map(|g| {
            let of_group = || {
                g.runs
                    .iter()
                    .filter_map(|id| runs.iter().find(|r| r.id == *id))
            };
            let fluctuations: Vec<f64> = of_group()
                .filter_map(|r| models::detrended_sd(&r.series(|x| x.sin_phi()), FLUCTUATION_FROM))
                .collect();
            let finals: Vec<f64> = of_group()
                .filter_map(|r| {
                    let end = r.rows.iter().filter_map(|x| x.strain).fold(0.0, f64::max);
                    models::mean_friction_over(&r.rows, end - FINAL_SPAN, f64::INFINITY)
                })
                .map(|m| m.0)
                .collect();
            Friction {
                mu: g.mu,
                phi_micro: g.phi_micro,
                runs: g.runs.len(),
                pressures: g.pressures,
                phi_peak: g
                    .fit
                    .as_ref()
                    .ok()
                    .map(|f| (f.phi_deg, f.phi_se_deg, f.cohesion)),
                error: g.fit.as_ref().err().map(|e| e.to_string()),
                phi_mean: g.phi_mean,
                phi_cs: mean_se(&finals),
                fluctuation: mean_se(&fluctuations),
            }
        })
        .collect();
    let points = models::law_points(&groups);
    let (x, y): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
    let fit = mohr_coulomb::fit_friction_law(&x, &y);
    let thesis = &mohr_coulomb::THESIS_LAW;
    let thesis_rms = (!points.is_empty()).then(|| {
        (points
            .iter()
            .map(|(m, p)| (p - thesis.phi_peak(*m)).powi(2))
            .sum::<f64>()
            / points.len() as f64)
            .sqrt()
    });
    Size {
        grains,
        runs: members.len(),
        critical,
        friction,
        law: fit.as_ref().ok().map(|f| Law {
            abd: (f.a, f.b, f.d),
            se: f.se,
            points: f.points,
            rms: f.rms,
            b_at_bound: f.b_at_bound,
        }),
        law_error: fit.err().map(|e| e.to_string()),
        thesis_rms,
    }
}

/// "N = 900" or "N unrecorded".
fn size_label(grains: Option<i64>) -> String {
    grains.map_or("N unrecorded".into(), |n| format!("N = {n}"))
}

/// The mean of `values` and its standard error (with two or more).
fn mean_se(values: &[f64]) -> Option<(f64, Option<f64>)> {
    critical_state::mean_sd(values).map(|(m, sd)| {
        (
            m,
            (values.len() > 1).then(|| sd / (values.len() as f64).sqrt()),
        )
    })
}

/// The critical state of the runs of one μ: `None` unless they hold a dense/loose pair or
/// steady runs at two pressures or more.
fn critical_of(
    runs: &[PackingRun],
    steady: &[models::RunSteady],
    mu: f64,
    members: &[usize],
) -> Option<Critical> {
    let pressures = |points: &[models::SteadyPoint]| {
        let p0: Vec<f64> = points.iter().map(|p| p.p0.unwrap_or(f64::NAN)).collect();
        critical_state::group_pressures(&p0)
            .into_iter()
            .flatten()
            .max()
            .map_or(0, |g| g + 1)
    };
    let steady_points: Vec<models::SteadyPoint> = members
        .iter()
        .filter_map(|&i| steady[i].point(&runs[i]))
        .collect();
    let steady_runs = steady_points.len();
    let pairs = pairs(runs, members);
    // Without steady states at two pressures, the line is drawn through the final states.
    let (points, steady_basis) = if pressures(&steady_points) >= 2 {
        (steady_points, true)
    } else {
        let finals: Vec<models::SteadyPoint> = members
            .iter()
            .filter_map(|&i| models::final_state(&runs[i], FINAL_SPAN))
            .collect();
        (finals, false)
    };
    let pressures = pressures(&points);
    if pairs.is_empty() && pressures < 2 {
        return None;
    }
    let mut protocols: Vec<String> = members
        .iter()
        .filter_map(|&i| runs[i].protocol.clone())
        .collect();
    protocols.sort();
    protocols.dedup();
    let csl = models::csl(&points);
    let (line, csl_error) = match &csl.fit {
        Some(Ok(f)) => (
            Some(Line {
                e_ref: (f.e_ref, f.e_ref_se),
                n: (f.n, f.n_se),
                p_ref: f.p_ref,
                points: f.points,
                rms_ln_e: f.rms_ln_e,
            }),
            None,
        ),
        Some(Err(e)) => (None, Some(e.to_string())),
        None => (None, Some("no run with e and p′".to_string())),
    };
    let m = models::stress_ratio(&points).ok().map(|r| Ratio {
        m: (r.m, r.m_se),
        phi_cs: r.phi_cs_deg.map(|p| (p, r.phi_cs_se_deg)),
    });
    let z: Vec<f64> = points.iter().filter_map(|p| p.z).collect();
    let e: Vec<f64> = points.iter().filter_map(|p| p.e).collect();
    Some(Critical {
        mu,
        runs: members.len(),
        steady_runs,
        steady_basis,
        protocols,
        pressures,
        pairs,
        csl: line,
        csl_error,
        m,
        z_cs: critical_state::mean_sd(&z),
        e_cs: (!e.is_empty()).then(|| {
            e.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                })
        }),
        anisotropy: models::anisotropy_line(&points)
            .map(|(k, k_se, f0, f0_se)| (k * 1e3, k_se * 1e3, f0, f0_se)),
        points,
    })
}

/// The dense and loose runs of one seed and p₀ among `members`.
fn pairs(runs: &[PackingRun], members: &[usize]) -> Vec<Pair> {
    fn of<'a>(
        runs: &'a [PackingRun],
        members: &'a [usize],
        protocol: &'static str,
    ) -> impl Iterator<Item = &'a PackingRun> {
        members
            .iter()
            .map(|&i| &runs[i])
            .filter(move |r| r.protocol.as_deref() == Some(protocol))
    }
    let mut out = Vec::new();
    for d in of(runs, members, "dense") {
        let Some(p0) = d.p0 else { continue };
        let Some(l) = of(runs, members, "loose")
            .find(|l| l.seed == d.seed && l.p0.is_some_and(|q| (q / p0 - 1.0).abs() < 1e-9))
        else {
            continue;
        };
        let (de, le) = (d.series(|r| r.e), l.series(|r| r.e));
        let (Some(ds), Some(ls)) = (de.first(), le.first()) else {
            continue;
        };
        let end = de
            .last()
            .map_or(0.0, |p| p.0)
            .min(le.last().map_or(0.0, |p| p.0));
        let tail = |s: &[(f64, f64)]| {
            let v: Vec<f64> = s
                .iter()
                .filter(|p| p.0 >= end - FINAL_SPAN)
                .map(|p| p.1)
                .collect();
            critical_state::mean_sd(&v).map_or(f64::NAN, |m| m.0)
        };
        out.push(Pair {
            p0,
            seed: d.seed,
            runs: (d.id, l.id),
            e_start: (ds.1, ls.1),
            e_end: (tail(&de), tail(&le)),
            e_meet: meeting_strain(&de, &le),
            z_meet: meeting_strain(&d.series(|r| r.z), &l.series(|r| r.z)),
            strain_end: end,
        });
    }
    out.sort_by(|a, b| a.p0.total_cmp(&b.p0).then(a.seed.cmp(&b.seed)));
    out
}

/// Means of a series in strain bins of [`BIN`] (bin k covers [k BIN, (k + 1) BIN)).
fn binned(series: &[(f64, f64)]) -> Vec<Option<f64>> {
    let bins = series
        .iter()
        .map(|p| (p.0 / BIN).floor() as usize + 1)
        .max()
        .unwrap_or(0);
    let mut sums = vec![(0.0, 0usize); bins];
    for &(x, y) in series {
        let k = (x / BIN).floor() as usize;
        sums[k].0 += y;
        sums[k].1 += 1;
    }
    sums.into_iter()
        .map(|(s, n)| (n > 0).then(|| s / n as f64))
        .collect()
}

/// Fewest bins a converged tail must span: a difference that falls within [`CONVERGED`] only in
/// the test's last bins has not been seen to stay there.
pub const MEET_BINS: usize = 3;

/// The strain from which on the binned difference of two series stays within [`CONVERGED`] of
/// the first bin's, for at least [`MEET_BINS`] bins to the end; `None` if they never come
/// together, or start together.
pub fn meeting_strain(a: &[(f64, f64)], b: &[(f64, f64)]) -> Option<f64> {
    let gaps: Vec<Option<f64>> = binned(a)
        .into_iter()
        .zip(binned(b))
        .map(|(x, y)| Some(x? - y?))
        .collect();
    let first = gaps.iter().flatten().next().copied()?;
    if first == 0.0 {
        return None;
    }
    let apart = |g: &Option<f64>| g.is_some_and(|g| g.abs() > CONVERGED * first.abs());
    let start = gaps.iter().rposition(apart).map_or(0, |k| k + 1);
    (start + MEET_BINS <= gaps.len()).then_some(start as f64 * BIN)
}

/// The pair of the critical state the thesis shows (Figs. 3.9–3.10): the p₀ nearest 64 kN/m.
pub const THESIS_P0: f64 = 64e3;

impl Critical {
    /// The pairs at the p₀ nearest [`THESIS_P0`].
    pub fn thesis_pairs(&self) -> Vec<&Pair> {
        let best = self
            .pairs
            .iter()
            .map(|p| (p.p0 - THESIS_P0).abs())
            .fold(f64::INFINITY, f64::min);
        self.pairs
            .iter()
            .filter(|p| (p.p0 - THESIS_P0).abs() <= best * (1.0 + 1e-9))
            .collect()
    }
}

impl Summary {
    /// The critical state the thesis's rows are read from: the one with the most dense/loose
    /// pairs, at the largest N.
    pub fn critical(&self) -> Option<(&Size, &Critical)> {
        self.sizes
            .iter()
            .flat_map(|s| s.critical.iter().map(move |c| (s, c)))
            .max_by_key(|(s, c)| (c.pairs.len(), c.steady_runs, s.grains))
    }

    /// The friction study the thesis's rows are read from: the size with the most envelopes,
    /// then the largest N.
    pub fn friction(&self) -> Option<&Size> {
        self.sizes
            .iter()
            .filter(|s| !s.friction.is_empty())
            .max_by_key(|s| {
                (
                    s.friction.iter().filter(|f| f.phi_peak.is_some()).count(),
                    s.grains,
                )
            })
    }
}

#[cfg(test)]
mod tests {
    use super::data::{PackingRun, Row};
    use super::*;

    /// A biaxial run whose e and Z relax exponentially from their start to 0.24 and 3.6, on
    /// strain scales `e_scale` and `z_scale`, sampled every 0.002 to ε₁ = 0.3.
    fn relaxing(id: i64, protocol: &str, e0: f64, z0: f64, scales: (f64, f64)) -> PackingRun {
        let rows = (0..=150)
            .map(|k| {
                let eps = 0.002 * k as f64;
                Row {
                    strain: Some(eps),
                    e: Some(0.24 + (e0 - 0.24) * (-eps / scales.0).exp()),
                    z: Some(3.6 + (z0 - 3.6) * (-eps / scales.1).exp()),
                    p: Some(64e3),
                    q: Some(50e3),
                    ..Row::default()
                }
            })
            .collect();
        PackingRun {
            id,
            kind: Some("biaxial".into()),
            p0: Some(64e3),
            mu: Some(0.5),
            protocol: Some(protocol.into()),
            seed: Some(1),
            grains: Some(900),
            rows,
            ..PackingRun::default()
        }
    }

    /// The difference of two exponential relaxations on one scale s falls to a quarter at
    /// ε = s ln 4: the meeting strain is the start of the first bin past it (the bins' means lie
    /// a little above the curve's value at their start), so within one bin of s ln 4.
    #[test]
    fn dense_and_loose_meet_where_their_difference_falls_to_a_quarter() {
        let runs = vec![
            relaxing(1, "dense", 0.145, 4.0, (0.05, 0.02)),
            relaxing(2, "loose", 0.27, 3.2, (0.05, 0.02)),
        ];
        let pairs = pairs(&runs, &[0, 1]);
        assert_eq!(pairs.len(), 1);
        let p = &pairs[0];
        assert_eq!(p.runs, (1, 2));
        assert_eq!(p.e_start, (0.145, 0.27));
        let (e_meet, z_meet) = (p.e_meet.expect("e meets"), p.z_meet.expect("Z meets"));
        let ln4 = 4f64.ln();
        assert!(
            e_meet > 0.05 * ln4 - 1e-12 && e_meet <= 0.05 * ln4 + BIN,
            "{e_meet}"
        );
        assert!(
            z_meet > 0.02 * ln4 - 1e-12 && z_meet <= 0.02 * ln4 + BIN,
            "{z_meet}"
        );
        // Over the last 0.1 of strain both are within 0.125 e^{-4} of 0.24.
        assert!((p.e_end.0 - 0.24).abs() < 0.003 && (p.e_end.1 - 0.24).abs() < 0.003);
        // Series that never come together, or start together, have no meeting strain.
        let apart = [(0.0, 1.0), (0.1, 1.0), (0.2, 1.0)];
        let zero = [(0.0, 0.0), (0.1, 0.0), (0.2, 0.0)];
        assert_eq!(meeting_strain(&apart, &zero), None);
        assert_eq!(meeting_strain(&zero, &zero), None);

        let report = analyse(runs, SteadyRule::default());
        let (size, c) = report.summary.critical().expect("a critical state");
        assert_eq!(size.grains, Some(900));
        assert_eq!(c.thesis_pairs().len(), 1);
        assert_eq!(c.protocols, vec!["dense".to_string(), "loose".to_string()]);
    }

    /// Runs that never become steady (sin φ still climbing) get their line through the final
    /// states: two pressures with constant e give Eq. 3.6 through both points exactly.
    #[test]
    fn without_steady_states_the_line_goes_through_the_final_states() {
        let run = |id, p0: f64, e: f64| PackingRun {
            id,
            kind: Some("biaxial".into()),
            p0: Some(p0),
            mu: Some(0.5),
            protocol: Some("dense".into()),
            grains: Some(900),
            rows: (0..=150)
                .map(|k| {
                    let eps = 0.002 * k as f64;
                    Row {
                        strain: Some(eps),
                        e: Some(e),
                        p: Some(p0),
                        q: Some(p0 * eps),
                        ..Row::default()
                    }
                })
                .collect(),
            ..PackingRun::default()
        };
        let report = analyse(
            vec![run(1, 64e3, 0.25), run(2, 320e3, 0.2)],
            SteadyRule::default(),
        );
        let c = &report.summary.sizes[0].critical[0];
        assert_eq!(c.steady_runs, 0);
        assert!(!c.steady_basis);
        let line = c.csl.expect("a line through the final states");
        let n = (0.25f64 / 0.2).ln() / (320.0 / 64.0 - 1.0);
        assert!((line.n.0 - n).abs() < 1e-12, "{line:?}");
        assert!((line.e_ref.0 - 0.25 * n.exp()).abs() < 1e-12, "{line:?}");
        assert_eq!(line.p_ref, 64e3);
    }
}
