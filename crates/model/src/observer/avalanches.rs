//! The avalanche detector (thesis Sec. 5.3): a streaming observer of the kinetic energy E_k
//! (Eq. 6.1, driven rows excluded) on its own interval. An avalanche opens when E_k rises above
//! the stationary level E_k⁰ and lasts while it stays above; its released energy is
//! E_r = Σ E_k over its evaluations (Eq. 5.2), recorded with the interval and with ∫E_k dt, which
//! does not depend on it. The detector's whole state (the open event, the level, the previous
//! evaluation) is checkpointed, so an event spanning a kill and a resume is recorded once and
//! identically.
//!
//! E_k⁰ is set once, when detection starts after the loading transient, and kept:
//! - `level = "median"` (default): a factor (default 3) times the median of E_k over a short
//!   calibration strain (default 0.05) — the level of the stationary state between avalanches as
//!   this engine measures it;
//! - `level = "profile"`: the thesis's definition, the kinetic energy of the free particles moving
//!   with the mean (linear) velocity profile of the shear, Σ ½ m (γ̇ (y − y_c))², times the factor
//!   (default 1). On the 16×16 cell at 40× the thesis's shear rate it is 1.4·10⁻⁷ J while the
//!   median E_k between events is 8.7·10⁻⁷ J: the signal hardly ever falls back below it, so one
//!   event would never end (the thesis notes the same non-zero floor, Sec. 5.3);
//! - or `threshold` gives E_k⁰ in J.

use super::Observer;
use crate::event::Avalanche;
use crate::experiment::Protocol;
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::{decode_part, encode_part, StateError};
use crate::table::{Cell, ObservedRow, TableSpec};
use polydem_engine::measure::{contact_summary, kinetic_energy};
use polydem_engine::World;
use serde::{Deserialize, Serialize};

/// The observer's name in checkpoints.
pub const NAME: &str = "avalanches";

/// The avalanche catalogue (`migrations/0006_avalanches.sql`): one row per event, complete at
/// the step of its end, so it is committed with the first checkpoint after the event ends.
pub const TABLE: TableSpec = TableSpec {
    name: "avalanches",
    step: "end_step",
    columns: &[
        "start_step",
        "start_time",
        "duration",
        "start_strain",
        "peak_kinetic_energy",
        "released_energy",
        "energy_integral",
        "interval",
        "threshold",
        "friction_drop",
        "stored_energy_drop",
        "sliding_before",
        "sliding_after",
        "stiffness_before",
    ],
};

/// An event as a row of [`TABLE`].
pub fn row(e: &Avalanche) -> ObservedRow {
    let real = |v: f64| Cell::Real(Some(v));
    TABLE.row(
        e.end_step,
        vec![
            Cell::Integer(Some(e.start_step)),
            real(e.start_time),
            real(e.duration),
            real(e.start_strain),
            real(e.peak_kinetic_energy),
            real(e.released_energy),
            real(e.energy_integral),
            real(e.interval),
            real(e.threshold),
            real(e.friction_drop),
            real(e.stored_energy_drop),
            real(e.sliding_before),
            real(e.sliding_after),
            Cell::Real(e.stiffness_before),
        ],
    )
}

/// `[avalanches]` of a job file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AvalancheConfig {
    /// Steps between two evaluations of E_k (default: the largest whole number of steps within
    /// one contact time t_c).
    #[serde(default)]
    pub every: Option<u64>,
    /// E_k⁰ in J; by default it is measured (see `level`).
    #[serde(default)]
    pub threshold: Option<f64>,
    /// How E_k⁰ is measured when no `threshold` is given.
    #[serde(default)]
    pub level: Level,
    /// Factor on the measured level (default 3 for `median`, 1 for `profile`).
    #[serde(default)]
    pub threshold_factor: Option<f64>,
    /// Strain after the transient over which the median level is measured (default 0.05).
    #[serde(default = "default_calibrate")]
    pub calibrate_strain: f64,
    /// Strain of the loading transient, during which nothing is detected (default 0.2: the
    /// intact tiling loads elastically up to γ ≈ 0.2 before it slips intermittently).
    #[serde(default = "default_discard")]
    pub discard_strain: f64,
}

fn default_discard() -> f64 {
    0.2
}
fn default_calibrate() -> f64 {
    0.05
}

/// How the stationary level E_k⁰ is measured.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    /// A factor times the median E_k over the calibration strain.
    #[default]
    Median,
    /// A factor times the kinetic energy of the mean velocity profile (thesis Sec. 5.3).
    Profile,
}

impl AvalancheConfig {
    /// The factor on the measured level.
    pub fn factor(&self) -> f64 {
        self.threshold_factor.unwrap_or(match self.level {
            Level::Median => 3.0,
            Level::Profile => 1.0,
        })
    }
}

/// One evaluation of the signal: what the detector reads at a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    /// Step.
    pub step: u64,
    /// Simulated time (s).
    pub time: f64,
    /// The experiment's strain γ.
    pub strain: f64,
    /// Kinetic energy E_k (J).
    pub kinetic_energy: f64,
    /// F_s/F_n on the driving boundary.
    pub force_ratio: f64,
    /// Shear stress τ = F_s/L on the driving boundary (N/m).
    pub shear_stress: f64,
}

/// Stored energy and sliding fraction, measured only when an event opens or closes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactState {
    /// Σ ½ (k_n δ² + k_t ξ²) (J).
    pub stored_energy: f64,
    /// Fraction of sliding contacts n_s.
    pub sliding: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Open {
    start: Reading,
    before: Option<Reading>,
    anchor: Option<Reading>,
    contacts_before: ContactState,
    peak: f64,
    released: f64,
    integral: f64,
}

/// The detector's state machine, on readings (so that it can be tested on synthetic signals).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Detector {
    /// E_k⁰ (J), once known.
    pub threshold: Option<f64>,
    /// Seconds between readings.
    pub interval: f64,
    previous: Option<Reading>,
    /// Recent readings: the newest one at least [`STIFFNESS_STRAIN`] before the latest, and
    /// those after it (the anchor of the stiffness before an event).
    history: std::collections::VecDeque<Reading>,
    open: Option<Open>,
}

/// Strain increment dγ over which the stiffness Δτ/Δγ before an event is measured (the thesis's
/// increment of Sec. 5.6).
pub const STIFFNESS_STRAIN: f64 = 0.0016;

impl Detector {
    /// A detector with level `threshold` (`None`: set later) and readings `interval` s apart.
    pub fn new(threshold: Option<f64>, interval: f64) -> Self {
        Self {
            threshold,
            interval,
            previous: None,
            history: std::collections::VecDeque::new(),
            open: None,
        }
    }

    /// Whether an event is open.
    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// Take a reading; `contacts` measures the contact state (called only when an event opens
    /// or closes). Returns the event that this reading closes, if any.
    pub fn read(
        &mut self,
        r: Reading,
        contacts: impl FnOnce() -> ContactState,
    ) -> Option<Avalanche> {
        let anchor = self.anchor(r.strain);
        self.history.push_back(r);
        let Some(level) = self.threshold else {
            self.previous = Some(r);
            return None;
        };
        let above = r.kinetic_energy > level;
        let closed = match (&mut self.open, above) {
            (None, true) => {
                self.open = Some(Open {
                    start: r,
                    before: self.previous,
                    anchor,
                    contacts_before: contacts(),
                    peak: r.kinetic_energy,
                    released: r.kinetic_energy,
                    integral: r.kinetic_energy * self.interval,
                });
                None
            }
            (Some(o), true) => {
                o.peak = o.peak.max(r.kinetic_energy);
                o.released += r.kinetic_energy;
                o.integral += r.kinetic_energy * self.interval;
                None
            }
            (Some(_), false) => self.open.take().map(|o| self.close(o, &r, contacts())),
            (None, false) => None,
        };
        self.previous = Some(r);
        closed
    }

    /// The newest earlier reading at least [`STIFFNESS_STRAIN`] before `strain` (or the oldest
    /// kept), dropping those older than it.
    fn anchor(&mut self, strain: f64) -> Option<Reading> {
        while self.history.len() >= 2 && self.history[1].strain <= strain - STIFFNESS_STRAIN {
            self.history.pop_front();
        }
        self.history.front().copied()
    }

    fn close(&self, o: Open, end: &Reading, after: ContactState) -> Avalanche {
        let stiffness_before = o.anchor.and_then(|b| {
            let dg = o.start.strain - b.strain;
            (dg != 0.0).then(|| (o.start.shear_stress - b.shear_stress) / dg)
        });
        let ratio_before = o.before.map_or(o.start.force_ratio, |b| b.force_ratio);
        Avalanche {
            start_step: o.start.step,
            end_step: end.step,
            start_time: o.start.time,
            duration: end.time - o.start.time,
            start_strain: o.start.strain,
            peak_kinetic_energy: o.peak,
            released_energy: o.released,
            energy_integral: o.integral,
            interval: self.interval,
            threshold: self.threshold.unwrap_or(0.0),
            friction_drop: ratio_before - end.force_ratio,
            stored_energy_drop: o.contacts_before.stored_energy - after.stored_energy,
            sliding_before: o.contacts_before.sliding,
            sliding_after: after.sliding,
            stiffness_before,
        }
    }
}

/// The detector as an observer of a world.
#[derive(Debug, Clone)]
pub struct AvalancheObserver {
    config: AvalancheConfig,
    state: State,
    events: Vec<Avalanche>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct State {
    /// Steps between readings, fixed at the first step.
    every: Option<u64>,
    /// E_k of the readings of the calibration strain (median level), until E_k⁰ is set.
    calibration: Vec<f64>,
    detector: Detector,
}

impl AvalancheObserver {
    /// A fresh detector for a job's `[avalanches]`.
    pub fn new(config: AvalancheConfig) -> Self {
        Self {
            state: State {
                every: config.every,
                calibration: Vec::new(),
                detector: Detector::new(config.threshold, 0.0),
            },
            config,
            events: Vec::new(),
        }
    }

    fn reading(world: &World, protocol: &dyn Protocol) -> Reading {
        let (fs, fn_) = protocol.boundary_forces(world).unwrap_or((0.0, 0.0));
        let width = world.periodic().lx.unwrap_or(1.0);
        Reading {
            step: world.step_count(),
            time: world.time(),
            strain: protocol.strain(world).unwrap_or(0.0),
            kinetic_energy: kinetic_energy(world).total(),
            force_ratio: if fn_ != 0.0 { fs / fn_ } else { 0.0 },
            shear_stress: fs / width,
        }
    }
}

/// The median (mean of the middle two for an even count); 0 for none. Sorts `values`.
pub fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => 0.0,
        n if n % 2 == 1 => values[n / 2],
        n => 0.5 * (values[n / 2 - 1] + values[n / 2]),
    }
}

fn contacts_of(world: &World) -> ContactState {
    let c = contact_summary(world);
    ContactState {
        stored_energy: c.stored_energy,
        sliding: c.sliding_fraction(),
    }
}

impl Observer for AvalancheObserver {
    fn name(&self) -> &'static str {
        NAME
    }

    fn after_step(&mut self, world: &World, protocol: &dyn Protocol) {
        let every = *self.state.every.get_or_insert_with(|| {
            let tc = polydem_engine::scene::timestep_info(world).contact_time;
            ((tc / world.dt()).floor() as u64).max(1)
        });
        if world.step_count() % every != 0 {
            return;
        }
        let r = Self::reading(world, protocol);
        if r.strain < self.config.discard_strain {
            return;
        }
        let state = &mut self.state;
        state.detector.interval = every as f64 * world.dt();
        if state.detector.threshold.is_none() {
            let factor = self.config.factor();
            state.detector.threshold = match self.config.level {
                Level::Profile => protocol.profile_kinetic_energy(world).map(|e| e * factor),
                Level::Median => {
                    state.calibration.push(r.kinetic_energy);
                    let done =
                        r.strain >= self.config.discard_strain + self.config.calibrate_strain;
                    done.then(|| factor * median(&mut state.calibration))
                }
            };
            if state.detector.threshold.is_some() {
                state.calibration = Vec::new();
            }
            return;
        }
        let d = &mut state.detector;
        if let Some(event) = d.read(r, || contacts_of(world)) {
            self.events.push(event);
        }
    }

    fn sample(&mut self, _world: &World, _row: &mut Sample) {}

    fn columns(&self) -> &'static [Quantity] {
        &[]
    }

    fn drain_rows(&mut self) -> Vec<ObservedRow> {
        std::mem::take(&mut self.events).iter().map(row).collect()
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        encode_part(&self.state)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        self.state = decode_part(bytes)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(ek: &[f64]) -> Vec<Reading> {
        ek.iter()
            .enumerate()
            .map(|(k, &e)| Reading {
                step: 10 * k as u64,
                time: 0.5 * k as f64,
                strain: 0.01 * k as f64,
                kinetic_energy: e,
                force_ratio: 0.6 - 0.01 * k as f64,
                shear_stress: 2.0 * k as f64,
            })
            .collect()
    }

    fn events(ek: &[f64]) -> Vec<Avalanche> {
        let mut d = Detector::new(Some(1.0), 0.5);
        signal(ek)
            .into_iter()
            .filter_map(|r| {
                d.read(r, || ContactState {
                    stored_energy: r.kinetic_energy,
                    sliding: 0.1,
                })
            })
            .collect()
    }

    #[test]
    fn synthetic_signal_gives_exactly_its_events() {
        // An event at the very start (readings 0–1), one that only touches the threshold
        // (reading 3, not an event), one of three readings (5–7), one still open at the end.
        let ek = [3.0, 2.0, 0.5, 1.0, 0.2, 5.0, 9.0, 4.0, 1.0, 0.5, 7.0];
        let ev = events(&ek);
        assert_eq!(ev.len(), 2, "{ev:?}");
        assert_eq!((ev[0].start_step, ev[0].end_step), (0, 20));
        assert_eq!(ev[0].released_energy, 5.0);
        assert_eq!(ev[0].peak_kinetic_energy, 3.0);
        assert_eq!(ev[0].energy_integral, 2.5);
        assert_eq!(ev[0].stiffness_before, None, "no reading before the first");
        assert_eq!((ev[1].start_step, ev[1].end_step), (50, 80));
        assert_eq!(ev[1].released_energy, 18.0);
        assert_eq!(ev[1].peak_kinetic_energy, 9.0);
        assert_eq!(ev[1].duration, 1.5);
        assert_eq!(ev[1].start_strain, 0.05);
        // Stiffness over the reading before the start: (τ5 − τ4)/(γ5 − γ4) = 2/0.01.
        assert!((ev[1].stiffness_before.unwrap_or(0.0) - 200.0).abs() < 1e-9);
        // Friction drop from the reading before the start (0.56) to the closing one (0.52).
        assert!((ev[1].friction_drop - 0.04).abs() < 1e-12);
        // Stored energy is measured at the opening (5.0) and the closing reading (1.0).
        assert_eq!(ev[1].stored_energy_drop, 4.0);
    }

    #[test]
    fn the_state_survives_a_save_between_readings() {
        let ek = [0.5, 3.0, 4.0, 2.0, 0.5, 6.0, 0.1];
        let whole = events(&ek);
        let r = signal(&ek);
        let mut d = Detector::new(Some(1.0), 0.5);
        let mut got = Vec::new();
        let contacts = |r: &Reading| ContactState {
            stored_energy: r.kinetic_energy,
            sliding: 0.1,
        };
        for x in &r[..3] {
            got.extend(d.read(*x, || contacts(x)));
        }
        let bytes = encode_part(&d).expect("encode");
        let mut d: Detector = decode_part(&bytes).expect("decode");
        assert!(d.is_open());
        for x in &r[3..] {
            got.extend(d.read(*x, || contacts(x)));
        }
        assert_eq!(got, whole);
    }
}
