//! The drop-offs of the fraction of sliding contacts n_s = N_s/N_c in the small-deformation
//! stage of a stress-controlled biaxial test (thesis Sec. 3.2, Figs. 3.2–3.7): n_s grows as σ₁
//! rises and, from time to time, collapses, to zero or to a fraction of its value, while the
//! strain jumps and the grains rotate. The thesis counts the collapses, histograms the
//! frequencies 1/w of the waiting times w between them (Fig. 3.6) and plots the characteristic
//! frequency against μ (Fig. 3.7).
//!
//! A drop-off here is a fall of n_s to at most `1 − DROP` of the running peak since the last
//! drop-off; it starts at that peak and ends at the lowest value before n_s has climbed back by
//! [`REARM`] of the fall (hysteresis, so that the sampling noise of a low n_s is not a train of
//! events). It is *complete* when n_s falls to at most [`COMPLETE`] of the peak ("all the
//! contacts stop sliding"). Falls from a peak below [`FLOOR`] of the series' largest n_s are
//! not counted: at the start of a test a single contact that stops sliding halves n_s.

use serde::Serialize;

/// The smallest relative fall of n_s from its running peak that counts as a drop-off.
pub const DROP: f64 = 0.3;
/// A drop-off ends once n_s has climbed back by this fraction of its fall.
pub const REARM: f64 = 0.25;
/// A drop-off is complete when n_s falls to at most this fraction of its peak.
pub const COMPLETE: f64 = 0.05;
/// The smallest peak a drop-off falls from, as a fraction of the series' largest n_s.
pub const FLOOR: f64 = 0.2;
/// A drop-off starts at the last sample within this fraction of [`DROP`] below its peak: n_s
/// may stay on a plateau at the peak for a while before it falls.
pub const NEAR: f64 = 1.0 / 3.0;

/// One drop-off of n_s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DropOff {
    /// Time it starts to fall from its peak: the last sample within [`NEAR`] × [`DROP`] of the
    /// peak (s).
    pub start: f64,
    /// Time of its lowest value (s).
    pub end: f64,
    /// Time n_s had climbed back by [`REARM`] of the fall, or the series' end (s).
    pub recovered: f64,
    /// n_s at the peak.
    pub peak: f64,
    /// n_s at its lowest.
    pub low: f64,
}

impl DropOff {
    /// Whether n_s fell to at most [`COMPLETE`] of its peak.
    pub fn complete(&self) -> bool {
        self.low <= COMPLETE * self.peak
    }

    /// The relative fall (peak − low)/peak.
    pub fn fall(&self) -> f64 {
        (self.peak - self.low) / self.peak
    }
}

/// The drop-offs of `series`, (time, n_s) in time order. A fall still under way when the
/// series ends counts, ending at its lowest value so far.
pub fn detect(series: &[(f64, f64)]) -> Vec<DropOff> {
    let floor = FLOOR
        * series
            .iter()
            .map(|p| p.1)
            .filter(|n| n.is_finite())
            .fold(0.0, f64::max);
    let mut events = Vec::new();
    // The running peak (time, n_s) and the last time n_s was near it, where a fall begins.
    let mut peak: Option<(f64, f64)> = None;
    let mut near = 0.0;
    let mut falling: Option<DropOff> = None;
    for &(t, n) in series {
        if !(t.is_finite() && n.is_finite()) {
            continue;
        }
        if let Some(d) = falling.as_mut() {
            if n < d.low {
                d.low = n;
                d.end = t;
            } else if n >= d.low + REARM * (d.peak - d.low) {
                d.recovered = t;
                events.push(*d);
                falling = None;
                peak = Some((t, n));
                near = t;
            }
            continue;
        }
        match peak {
            Some((_, p)) if n > p => {
                peak = Some((t, n));
                near = t;
            }
            None => {
                peak = Some((t, n));
                near = t;
            }
            Some((_, p)) if p > 0.0 && p >= floor && n <= (1.0 - DROP) * p => {
                falling = Some(DropOff {
                    start: near,
                    end: t,
                    recovered: t,
                    peak: p,
                    low: n,
                });
            }
            Some((_, p)) if n >= (1.0 - NEAR * DROP) * p => near = t,
            _ => {}
        }
    }
    let last = series.last().map_or(0.0, |p| p.0);
    events.extend(falling.map(|d| DropOff {
        recovered: last,
        ..d
    }));
    events
}

/// The waiting times between consecutive drop-offs' starts (s).
pub fn waiting_times(events: &[DropOff]) -> Vec<f64> {
    events.windows(2).map(|w| w[1].start - w[0].start).collect()
}

/// The characteristic frequency of a set of waiting times: the median of 1/w (1/s), the
/// centre of Fig. 3.6's histograms that a handful of events per run can give. `None` without
/// waiting times.
pub fn characteristic_frequency(waits: &[f64]) -> Option<f64> {
    let mut f: Vec<f64> = waits
        .iter()
        .filter(|w| **w > 0.0 && w.is_finite())
        .map(|w| 1.0 / w)
        .collect();
    if f.is_empty() {
        return None;
    }
    f.sort_by(f64::total_cmp);
    let m = f.len() / 2;
    Some(if f.len() % 2 == 1 {
        f[m]
    } else {
        0.5 * (f[m - 1] + f[m])
    })
}

/// How much faster `value` (e.g. the deviatoric strain γ, or ⟨Θ⟩) changes across each drop-off
/// than between drop-offs (Figs. 3.3–3.4: "a direct relationship between the increase of γ and
/// the decay in n_s", while "between collapses γ grows almost linearly"): its rate over the fall
/// itself, from the start of the fall to its lowest n_s (at least one sample interval), over its
/// rate outside every drop-off, the change summed over the stretches between them (each
/// drop-off taken out until n_s has recovered) over their total time. A window to the recovery
/// would average a jump over the time n_s stays low and dilute it. `series` is (time, value);
/// one ratio per drop-off, `None` for one without a later sample, and none at all without a
/// change between drop-offs.
pub fn jump_ratios(events: &[DropOff], series: &[(f64, f64)]) -> Vec<Option<f64>> {
    let (Some(&first), Some(&last)) = (series.first(), series.last()) else {
        return Vec::new();
    };
    // The last sample at or before t, and the first sample after it.
    let at = |t: f64| -> (f64, f64) {
        let k = series.partition_point(|p| p.0 <= t);
        series[k.saturating_sub(1)]
    };
    let after = |t: f64| series.get(series.partition_point(|p| p.0 <= t)).copied();
    // The samples that bound a stretch from the start of the fall to `until`.
    let span = |d: &DropOff, until: f64| {
        let a = at(d.start);
        let b = if until > a.0 {
            at(until)
        } else {
            after(a.0).unwrap_or(a)
        };
        let b = if b.0 > a.0 {
            b
        } else {
            after(a.0).unwrap_or(a)
        };
        (a, b)
    };
    let spans: Vec<((f64, f64), (f64, f64))> =
        events.iter().map(|d| span(d, d.recovered)).collect();
    let falls: Vec<((f64, f64), (f64, f64))> = events.iter().map(|d| span(d, d.end)).collect();
    let (mut change, mut time, mut from) = (0.0, 0.0, first);
    for &(a, b) in &spans {
        if a.0 > from.0 {
            change += (a.1 - from.1).abs();
            time += a.0 - from.0;
        }
        if b.0 > from.0 {
            from = b;
        }
    }
    if last.0 > from.0 {
        change += (last.1 - from.1).abs();
        time += last.0 - from.0;
    }
    if !(time > 0.0 && change > 0.0) {
        return Vec::new();
    }
    let between = change / time;
    falls
        .iter()
        .map(|(a, b)| (b.0 > a.0).then(|| (b.1 - a.1).abs() / (b.0 - a.0) / between))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// n_s climbing linearly from 0.05 and collapsing at `at` to `low`, sampled every 0.01 s.
    fn sawtooth(at: &[(f64, f64)], end: f64) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        let (mut base_t, mut base) = (0.0, 0.05);
        let mut next = at.iter().copied().peekable();
        let mut k = 0;
        loop {
            let t = k as f64 * 0.01;
            if t > end {
                break;
            }
            if let Some(&(ta, low)) = next.peek() {
                if t >= ta {
                    base_t = t;
                    base = low;
                    next.next();
                }
            }
            let noise = 0.002 * (((k * 7919) % 11) as f64 - 5.0) / 5.0;
            out.push((t, (base + 0.2 * (t - base_t) + noise).max(0.0)));
            k += 1;
        }
        out
    }

    #[test]
    fn collapses_of_a_sawtooth_are_found_with_their_depth_and_waiting_times() {
        let series = sawtooth(&[(1.0, 0.0), (1.8, 0.05), (2.4, 0.0)], 3.0);
        let events = detect(&series);
        assert_eq!(events.len(), 3, "{events:?}");
        let starts: Vec<f64> = events.iter().map(|d| d.start).collect();
        for (s, want) in starts.iter().zip([0.99, 1.79, 2.39]) {
            assert!((s - want).abs() < 0.011, "{starts:?}");
        }
        assert!(events[0].complete() && !events[1].complete() && events[2].complete());
        assert!(
            (events[1].fall() - (1.0 - 0.05 / 0.158)).abs() < 0.03,
            "{events:?}"
        );
        let waits = waiting_times(&events);
        assert!((waits[0] - 0.8).abs() < 0.011 && (waits[1] - 0.6).abs() < 0.011);
        // Median of 1/0.8 and 1/0.6.
        let f = characteristic_frequency(&waits).unwrap();
        assert!((f - 0.5 * (1.25 + 1.0 / 0.6)).abs() < 0.03, "{f}");
        assert_eq!(characteristic_frequency(&waits[..0]), None);
    }

    #[test]
    fn noise_and_shallow_dips_are_not_drop_offs() {
        // ±1 % noise on a slow rise, and a dip to 80 % of the peak.
        let series: Vec<(f64, f64)> = (0..400)
            .map(|k| {
                let t = k as f64 * 0.01;
                let dip = if (2.0..2.1).contains(&t) { 0.8 } else { 1.0 };
                (
                    t,
                    dip * (0.2 + 0.05 * t) * (1.0 + 0.01 * ((k % 3) as f64 - 1.0)),
                )
            })
            .collect();
        assert!(detect(&series).is_empty());
        // A count flickering between 2, 1 and 0 sliding contacts at the start of a test (of
        // 0.1 at the end) is not a train of drop-offs.
        let mut start: Vec<(f64, f64)> = [0.01, 0.005, 0.0, 0.01, 0.0, 0.005]
            .iter()
            .enumerate()
            .map(|(k, n)| (k as f64 * 0.01, *n))
            .collect();
        start.push((0.06, 0.1));
        assert!(detect(&start).is_empty());
        // A fall at the very end counts, ending at the last sample.
        let mut cut = series.clone();
        cut.push((4.0, 0.01));
        let events = detect(&cut);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].end, 4.0);
    }

    #[test]
    fn a_strain_jump_at_each_drop_off_shows_in_its_rate() {
        // γ grows at 0.001/s and jumps by 0.01 between 0.99 and 1.05 s, when n_s collapses.
        let ns = sawtooth(&[(1.0, 0.0)], 2.0);
        let events = detect(&ns);
        assert_eq!(events.len(), 1);
        let gamma: Vec<(f64, f64)> = ns
            .iter()
            .map(|&(t, _)| {
                let jump = 0.01 * ((t - 0.99) / 0.06).clamp(0.0, 1.0);
                (t, 0.001 * t + jump)
            })
            .collect();
        let r = jump_ratios(&events, &gamma);
        assert_eq!(r.len(), 1);
        assert!(r[0].is_some_and(|x| x > 10.0), "{r:?}");
        // A jump during the fall, followed by a long stretch at the background rate while n_s
        // stays low, is still a jump: the window is the fall, not the time to recovery.
        let slow: Vec<(f64, f64)> = (0..300)
            .map(|k| {
                let t = k as f64 * 0.01;
                let ns = if t < 1.0 {
                    0.05 + 0.2 * t
                } else if t < 2.0 {
                    0.001
                } else {
                    0.001 + 0.2 * (t - 2.0)
                };
                (t, ns)
            })
            .collect();
        let events = detect(&slow);
        assert_eq!(events.len(), 1, "{events:?}");
        assert!(events[0].recovered - events[0].end > 0.9, "{events:?}");
        let gamma: Vec<(f64, f64)> = slow
            .iter()
            .map(|&(t, _)| (t, 0.001 * t + 0.002 * ((t - 0.99) / 0.01).clamp(0.0, 1.0)))
            .collect();
        let r = jump_ratios(&events, &gamma);
        assert!(r[0].is_some_and(|x| x > 50.0), "{r:?}");
        let events = detect(&ns);
        // Without the jump γ grows as fast across the drop-off as between.
        let steady: Vec<(f64, f64)> = ns.iter().map(|&(t, _)| (t, 0.001 * t)).collect();
        let r = jump_ratios(&events, &steady);
        assert!(r[0].is_some_and(|x| (x - 1.0).abs() < 1e-6), "{r:?}");
    }
}
