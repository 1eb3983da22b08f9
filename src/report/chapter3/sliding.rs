//! Sec. 3.2, the small-deformation stage: the drop-offs of the sliding contacts n_s in the
//! stress-controlled biaxial tests (Figs. 3.2–3.4, 3.6, 3.7), found by
//! `analysis::dropoffs`, with the thesis's statements about them as checks: four across tests
//! and three about the order of the drop-offs within one.

use super::data::PackingRun;
use crate::analysis::dropoffs::{self, DropOff};
use crate::report::{rank_correlation, Check};
use serde::Serialize;
use std::collections::BTreeMap;

/// The smallest rank correlation that counts as a trend (one swap of neighbours in five points
/// is 0.9).
pub const TREND: f64 = 0.8;
/// The friction up to which the thesis's frequency falls with μ (Fig. 3.7: "up to a certain
/// value around μ = 0.6").
pub const MU_FALLING: f64 = 0.6;
/// A drop-off "correlates with a jump of γ" when γ grows across it at least this many times
/// faster than between drop-offs.
pub const JUMP: f64 = 3.0;

/// One stress-controlled test's drop-offs.
#[derive(Debug, Clone, Serialize)]
pub struct SlidingRun {
    /// The run.
    pub run: i64,
    /// μ.
    pub mu: Option<f64>,
    /// N.
    pub grains: Option<i64>,
    /// Δσ of Eq. 3.4.
    pub delta_sigma: Option<f64>,
    /// The seed.
    pub seed: Option<i64>,
    /// The test's duration (s).
    pub duration: f64,
    /// The time of its last sample (s).
    pub last: f64,
    /// The largest n_s.
    pub peak: f64,
    /// Its drop-offs.
    pub events: Vec<DropOff>,
    /// How many of them fall to (almost) zero.
    pub complete: usize,
    /// The waiting times between them (s).
    pub waits: Vec<f64>,
    /// Per drop-off, γ's rate across it over its rate between drop-offs.
    pub gamma_jumps: Vec<Option<f64>>,
    /// Their median.
    pub gamma_jump: Option<f64>,
    /// The share of drop-offs across which γ grows [`JUMP`] times faster than between them.
    pub jumping: Option<f64>,
}

impl SlidingRun {
    /// The time of the first drop-off (s).
    pub fn first(&self) -> Option<f64> {
        self.events.first().map(|d| d.start)
    }
}

/// The drop-offs of one μ at one N and Δσ, pooled over runs (Figs. 3.6–3.7).
#[derive(Debug, Clone, Serialize)]
pub struct SlidingGroup {
    /// μ.
    pub mu: f64,
    /// N.
    pub grains: Option<i64>,
    /// Δσ of Eq. 3.4.
    pub delta_sigma: Option<f64>,
    /// Runs.
    pub runs: usize,
    /// Drop-offs.
    pub events: usize,
    /// The frequencies 1/w of all waiting times (1/s).
    pub frequencies: Vec<f64>,
    /// Their median (1/s).
    pub characteristic: Option<f64>,
}

/// The stress-controlled tests of a selection.
#[derive(Debug, Clone, Serialize)]
pub struct Sliding {
    /// Each test.
    pub runs: Vec<SlidingRun>,
    /// Per (N, Δσ, μ).
    pub groups: Vec<SlidingGroup>,
    /// The thesis's statements.
    pub checks: Vec<Check>,
}

/// (N, Δσ, μ) by their bits, the order of the groups.
type GroupKey = (Option<i64>, Option<u64>, u64);

/// The stress-controlled tests' drop-offs, `None` when the selection has none with n_s.
pub fn analyse(runs: &[PackingRun]) -> Option<Sliding> {
    let tests: Vec<SlidingRun> = runs
        .iter()
        .filter(|r| r.control.as_deref() == Some("stress"))
        .filter_map(sliding_run)
        .collect();
    if tests.is_empty() {
        return None;
    }
    let mut by: BTreeMap<GroupKey, Vec<&SlidingRun>> = BTreeMap::new();
    for t in &tests {
        if let Some(mu) = t.mu {
            by.entry((t.grains, t.delta_sigma.map(f64::to_bits), mu.to_bits()))
                .or_default()
                .push(t);
        }
    }
    let groups: Vec<SlidingGroup> = by
        .into_iter()
        .map(|((grains, delta_sigma, mu), members)| {
            let waits: Vec<f64> = members.iter().flat_map(|t| t.waits.clone()).collect();
            SlidingGroup {
                mu: f64::from_bits(mu),
                grains,
                delta_sigma: delta_sigma.map(f64::from_bits),
                runs: members.len(),
                events: members.iter().map(|t| t.events.len()).sum(),
                frequencies: waits
                    .iter()
                    .filter(|w| **w > 0.0)
                    .map(|w| 1.0 / w)
                    .collect(),
                characteristic: dropoffs::characteristic_frequency(&waits),
            }
        })
        .collect();
    let checks = checks(&tests, &groups);
    Some(Sliding {
        runs: tests,
        groups,
        checks,
    })
}

fn sliding_run(r: &PackingRun) -> Option<SlidingRun> {
    let ns = crate::report::series(&r.rows, |x| x.time, |x| x.sliding);
    let (first, last) = (ns.first()?.0, ns.last()?.0);
    let events = dropoffs::detect(&ns);
    let gamma = crate::report::series(&r.rows, |x| x.time, |x| x.gamma);
    let gamma_jumps = dropoffs::jump_ratios(&events, &gamma);
    let ratios: Vec<f64> = gamma_jumps.iter().flatten().copied().collect();
    let mut sorted = ratios.clone();
    sorted.sort_by(f64::total_cmp);
    Some(SlidingRun {
        run: r.id,
        mu: r.mu,
        grains: r.grains,
        delta_sigma: r.delta_sigma,
        seed: r.seed,
        duration: last - first,
        last,
        peak: ns.iter().map(|p| p.1).fold(0.0, f64::max),
        complete: events.iter().filter(|d| d.complete()).count(),
        waits: dropoffs::waiting_times(&events),
        gamma_jump: sorted.get(sorted.len() / 2).copied(),
        gamma_jumps,
        jumping: (!ratios.is_empty())
            .then(|| ratios.iter().filter(|&&x| x >= JUMP).count() as f64 / ratios.len() as f64),
        events,
    })
}

fn listing(points: &[(f64, f64)], unit: &str) -> String {
    points
        .iter()
        .map(|(x, y)| format!("{x}: {}{unit}", crate::report::num(*y)))
        .collect::<Vec<_>>()
        .join(", ")
}

fn checks(tests: &[SlidingRun], groups: &[SlidingGroup]) -> Vec<Check> {
    let mut checks = Vec::new();
    let with = tests.iter().filter(|t| !t.events.is_empty()).count();
    let total: usize = tests.iter().map(|t| t.events.len()).sum();
    let complete: usize = tests.iter().map(|t| t.complete).sum();
    checks.push(Check {
        source: "Sec. 3.2, Fig. 3.2",
        thesis: "n_s increases in time, interrupted from time to time by drop-offs, in some of \
                 which all the contacts stop sliding",
        measured: format!(
            "{with} of {} tests have drop-offs; {total} in all, {complete} of them complete",
            tests.len()
        ),
        rule: format!(
            "every test has a fall of n_s to at most {} of its running peak, and one of them to \
             at most {} of it",
            1.0 - dropoffs::DROP,
            dropoffs::COMPLETE
        ),
        pass: Some(with == tests.len() && complete > 0),
        why: (with < tests.len()).then(|| {
            "a test without one never came near failure: the thesis does not give Δσ, and \
             σ₁ must approach the peak strength (sin φ_peak) for the packing to collapse"
                .into()
        }),
    });
    let jumps: Vec<f64> = tests.iter().filter_map(|t| t.jumping).collect();
    let share = (!jumps.is_empty()).then(|| jumps.iter().sum::<f64>() / jumps.len() as f64);
    checks.push(Check {
        source: "Sec. 3.2, Fig. 3.4",
        thesis: "a direct relationship between the increase of γ and the decay of n_s, also in \
                 the smaller collapses",
        measured: share.map_or("no drop-offs".into(), |s| {
            format!(
                "γ jumps across {:.0} % of the drop-offs (median rate {} × the rate between them)",
                100.0 * s,
                crate::report::num({
                    let mut m: Vec<f64> = tests.iter().filter_map(|t| t.gamma_jump).collect();
                    m.sort_by(f64::total_cmp);
                    m.get(m.len() / 2).copied().unwrap_or(f64::NAN)
                })
            )
        }),
        rule: format!(
            "across at least 80 % of the drop-offs (over the fall of n_s, from its peak to its lowest value) γ = ε₁ − ε₂ \
             grows at least {JUMP} × faster than between them"
        ),
        pass: share.map(|s| s >= 0.8),
        why: None,
    });
    // Fig. 3.7 at the N with the most μ, whatever Δσ each μ was loaded to.
    let mut by_n: BTreeMap<Option<i64>, Vec<&SlidingGroup>> = BTreeMap::new();
    for g in groups {
        by_n.entry(g.grains).or_default().push(g);
    }
    let widest = by_n.values().max_by_key(|v| v.len());
    let falling: Vec<(f64, f64)> = widest
        .map(|v| {
            v.iter()
                .filter(|g| g.mu <= MU_FALLING)
                .filter_map(|g| Some((g.mu, g.characteristic?)))
                .collect()
        })
        .unwrap_or_default();
    let rho = rank_correlation(&falling);
    checks.push(Check {
        source: "Sec. 3.2, Figs. 3.6–3.7",
        thesis: "the characteristic frequency of the drop-offs decreases as μ grows, up to μ ≈ 0.6",
        measured: format!(
            "median 1/w at {}: {} (rank correlation {})",
            widest
                .and_then(|v| v.first())
                .map_or("–".into(), |g| super::size_label(g.grains)),
            listing(&falling, " 1/s"),
            rho.map_or("–".into(), |r| format!("{r:.2}"))
        ),
        rule: format!(
            "rank correlation of the median frequency with μ ≤ {MU_FALLING} at most −{TREND} \
             (three μ or more with two drop-offs each)"
        ),
        pass: rho.map(|r| r <= -TREND),
        why: None,
    });
    // Fig. 3.2: the first event later for bigger systems, at the μ with the most N.
    let mut by_mu: BTreeMap<(u64, Option<u64>), BTreeMap<i64, Vec<f64>>> = BTreeMap::new();
    for t in tests {
        if let (Some(mu), Some(n), Some(f)) = (t.mu, t.grains, t.first()) {
            by_mu
                .entry((mu.to_bits(), t.delta_sigma.map(f64::to_bits)))
                .or_default()
                .entry(n)
                .or_default()
                .push(f);
        }
    }
    let sizes = by_mu.iter().max_by_key(|(_, v)| v.len());
    let firsts: Vec<(f64, f64)> = sizes
        .map(|(_, v)| {
            v.iter()
                .map(|(n, f)| (*n as f64, f.iter().sum::<f64>() / f.len() as f64))
                .collect()
        })
        .unwrap_or_default();
    let order = if firsts.len() == 2 {
        Some(if firsts[1].1 > firsts[0].1 { 1.0 } else { -1.0 })
    } else {
        rank_correlation(&firsts)
    };
    checks.push(Check {
        source: "Sec. 3.2, Fig. 3.2",
        thesis: "the time at which the first event occurs is later for bigger systems",
        measured: format!(
            "first drop-off at μ = {}: N {}",
            sizes.map_or("–".into(), |((mu, ds), _)| format!(
                "{}{}",
                f64::from_bits(*mu),
                ds.map_or(String::new(), |d| format!(", Δσ = {}", f64::from_bits(d)))
            )),
            listing(&firsts, " s")
        ),
        rule: format!(
            "the first drop-off's time rises with N (two sizes: in order; more: rank correlation \
             ≥ {TREND})"
        ),
        pass: order.map(|r| r >= TREND),
        why: None,
    });
    checks.extend(sequence_checks(tests));
    checks
}

/// The share of `values` that hold `keep`, as "k of n", and whether at least [`MOST`] of them
/// do (`None` without values).
fn most(values: &[f64], keep: impl Fn(f64) -> bool) -> (String, Option<bool>) {
    let k = values.iter().filter(|&&v| keep(v)).count();
    (
        format!("{k} of {}", values.len()),
        (!values.is_empty()).then_some(k as f64 >= MOST * values.len() as f64),
    )
}

/// The share of the tests that must show a within-test trend for it to pass.
pub const MOST: f64 = 2.0 / 3.0;

/// The thesis's statements about the order of the drop-offs within one test (Sec. 3.2): they
/// come more often as the test goes on, partial ones keep n_s low for a shorter time than
/// complete ones, and the peak of n_s before each grows event by event.
fn sequence_checks(tests: &[SlidingRun]) -> Vec<Check> {
    let order = |v: &[f64]| {
        rank_correlation(
            &v.iter()
                .enumerate()
                .map(|(k, &x)| (k as f64, x))
                .collect::<Vec<_>>(),
        )
    };
    let waits: Vec<f64> = tests
        .iter()
        .filter(|t| t.waits.len() >= 3)
        .filter_map(|t| order(&t.waits))
        .collect();
    let (waits_share, waits_pass) = most(&waits, |r| r < 0.0);
    let peaks: Vec<f64> = tests
        .iter()
        .filter(|t| t.events.len() >= 3)
        .filter_map(|t| order(&t.events.iter().map(|d| d.peak).collect::<Vec<_>>()))
        .collect();
    let (peaks_share, peaks_pass) = most(&peaks, |r| r > 0.0);
    // How long n_s stays low after each fall, for the drop-offs it recovered from.
    let (mut partial, mut complete) = (Vec::new(), Vec::new());
    for t in tests {
        for d in t.events.iter().filter(|d| d.recovered < t.last) {
            let low = d.recovered - d.end;
            if d.complete() {
                complete.push(low);
            } else {
                partial.push(low);
            }
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let (mp, mc) = (mean(&partial), mean(&complete));
    let num = |x: Option<f64>| x.map_or("–".into(), crate::report::num);
    vec![
        Check {
            source: "Sec. 3.2, Fig. 3.2",
            thesis: "the frequency with which these abrupt changes occur increases as the \
                     experiment continues",
            measured: format!(
                "the waiting times fall in time (rank correlation with their order < 0) in \
                 {waits_share} tests with three or more"
            ),
            rule: "at least two-thirds of the tests with three waiting times or more".into(),
            pass: waits_pass,
            why: None,
        },
        Check {
            source: "Sec. 3.2, Fig. 3.2",
            thesis: "in a partial decay n_s remains low for a shorter time than in a drop-off to \
                     zero",
            measured: format!(
                "from the lowest n_s until it has climbed back: partial {} s ({} drop-offs), \
                 complete {} s ({})",
                num(mp),
                partial.len(),
                num(mc),
                complete.len()
            ),
            rule: "the mean time low of the partial drop-offs is shorter than that of the \
                   complete ones (drop-offs still low at the test's end left out)"
                .into(),
            pass: mp.zip(mc).map(|(p, c)| p < c),
            why: None,
        },
        Check {
            source: "Sec. 3.2",
            thesis: "the maximum value of n_s before a new drop-off increases event by event \
                     (the system gets denser after each collapse)",
            measured: format!(
                "the peaks rise (rank correlation with their order > 0) in {peaks_share} tests \
                 with three drop-offs or more"
            ),
            rule: "at least two-thirds of the tests with three drop-offs or more".into(),
            pass: peaks_pass,
            why: None,
        },
    ]
}

/// "N = 625, Δσ = 1.5".
pub fn group_label(g: &SlidingGroup) -> String {
    format!(
        "{}{}",
        super::size_label(g.grains),
        g.delta_sigma
            .map_or(String::new(), |d| format!(", Δσ = {d}"))
    )
}
