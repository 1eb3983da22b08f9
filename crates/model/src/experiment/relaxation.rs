//! `kind = "relaxation"`: the two-particle relaxation test of Sec. 6.2–6.3 (Fig. 6.3, 6.9).
//! Particle j touches a fixed particle i at 45° and is loaded by a constant force; in the
//! elastic regime its kinetic energy decays as exp(−t/t_R) (Eq. 6.2), and how t_R depends on
//! Δt/t_c measures the error of the tangential spring model. The protocol records every maximum
//! of E_k in the `envelope` table as it occurs and ends the run once the envelope has decayed by
//! `decay` e-folds from its largest peak; `polydem analyze relaxation` fits t_R to it.

use super::{BuildContext, BuildError, Common, Experiment, KeyError, Protocol};
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::{decode_part, encode_part, StateError};
use crate::table::{EnvelopeRow, Tables};
use polydem_engine::measure::envelope::PeakDetector;
use polydem_engine::measure::{contact_summary, kinetic_energy};
use polydem_engine::scene::two_particle::{PairLoading, PairShape, TwoParticle};
use polydem_engine::World;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Shape of the two particles, as job files name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// Two discs (Fig. 6.3).
    Disc,
    /// Two regular polygons face to face (Fig. 6.9).
    Polygon,
}

/// `[scene]` of `kind = "relaxation"`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Relaxation {
    /// `disc` or `polygon`.
    #[serde(default = "default_shape")]
    pub shape: Shape,
    /// Vertices of the polygons (even, ≥ 4).
    #[serde(default = "default_sides")]
    pub sides: usize,
    /// Disc radius or polygon circumradius a (m).
    #[serde(default = "default_radius")]
    pub radius: f64,
    /// `thesis` (a force along −x at j's centre; rotation off) or `central` (a force towards
    /// i's centre, j starting at the normal equilibrium with a rolling-free slip).
    #[serde(default = "default_loading")]
    pub loading: PairLoading,
    /// Whether j rotates.
    #[serde(default)]
    pub rotation: bool,
    /// Load F in units of k_n a.
    #[serde(default = "default_load")]
    pub load: f64,
    /// Initial slip speed of the central loading in units of δ sqrt(k_n/m_r).
    #[serde(default = "default_slip")]
    pub slip: f64,
    /// The run ends when the latest E_k maximum is below e^{−decay} times the largest.
    #[serde(default = "default_decay")]
    pub decay: f64,
}

fn default_shape() -> Shape {
    Shape::Disc
}
fn default_sides() -> usize {
    6
}
fn default_radius() -> f64 {
    0.005
}
fn default_loading() -> PairLoading {
    PairLoading::Thesis
}
fn default_load() -> f64 {
    1e-3
}
fn default_slip() -> f64 {
    0.1
}
fn default_decay() -> f64 {
    9.0
}

impl Relaxation {
    /// The engine's set-up for these keys and the job's material and numerics.
    pub fn engine_config(&self, common: &Common) -> TwoParticle {
        TwoParticle {
            radius: self.radius,
            shape: match self.shape {
                Shape::Disc => PairShape::Disc,
                Shape::Polygon => PairShape::Polygon { sides: self.sides },
            },
            loading: self.loading,
            rotation: self.rotation,
            load: self.load,
            slip: self.slip,
            material: common.material,
            dt: common.dt,
            integrator: common.integrator,
            tangential: common.tangential,
        }
    }
}

impl Experiment for Relaxation {
    fn check(&self) -> Result<(), KeyError> {
        if self.shape == Shape::Polygon && (self.sides < 4 || self.sides % 2 != 0) {
            return Err(KeyError::range(
                "sides",
                self.sides as f64,
                "an even number >= 4 (opposite faces parallel)",
            ));
        }
        if self.shape == Shape::Polygon && self.sides > 64 {
            return Err(KeyError::range("sides", self.sides as f64, "at most 64"));
        }
        if self.shape == Shape::Disc && self.rotation && self.loading == PairLoading::Thesis {
            return Err(KeyError {
                key: "loading",
                message: "\"thesis\" with rotation = true rolls a free disc off the fixed one \
                          (rolling does not stretch the spring); use loading = \"central\", or \
                          rotation = false"
                    .into(),
            });
        }
        let ranges: [(&'static str, f64, bool, &str); 4] = [
            (
                "radius",
                self.radius,
                self.radius > 0.0 && self.radius <= 10.0,
                "0 < radius <= 10 m",
            ),
            (
                "load",
                self.load,
                self.load > 0.0 && self.load < 0.1,
                "0 < load < 0.1 (F/(k_n a))",
            ),
            (
                "slip",
                self.slip,
                (0.0..=10.0).contains(&self.slip),
                "0 <= slip <= 10",
            ),
            (
                "decay",
                self.decay,
                self.decay > 1.0 && self.decay <= 30.0,
                "1 < decay <= 30 e-folds",
            ),
        ];
        for (key, value, ok, allowed) in ranges {
            if !(ok && value.is_finite()) {
                return Err(KeyError::range(key, value, allowed));
            }
        }
        Ok(())
    }

    fn particles(&self) -> usize {
        2
    }

    fn mean_particle_area(&self) -> f64 {
        let a = self.radius;
        match self.shape {
            Shape::Disc => PI * a * a,
            Shape::Polygon => {
                let n = self.sides as f64;
                0.5 * n * a * a * (2.0 * PI / n).sin()
            }
        }
    }

    fn strain_rate(&self) -> Option<f64> {
        None
    }

    fn build(&self, common: &Common, _ctx: &BuildContext) -> Result<World, BuildError> {
        let mut w = self.engine_config(common).build()?;
        w.set_normal_model(common.normal);
        Ok(w)
    }

    fn width_ratio(&self, common: &Common) -> Result<f64, BuildError> {
        Ok(polydem_engine::scene::width_ratio(
            self.build(common, &BuildContext::default())?.bodies(),
        ))
    }

    /// Two particles and one contact: the single oscillator the thesis's t_c/5 (Sec. 2.7) is
    /// the stability limit of, for both integrators, in t_c* of the pair (t_c for discs).
    fn step_limit(&self, _integrator: polydem_engine::Integrator) -> super::StepLimit {
        super::StepLimit {
            fraction: SINGLE_CONTACT_STEP_LIMIT,
            basis: "a single contact (the thesis's t_c/5, Sec. 2.7)",
        }
    }

    fn protocol(&self) -> Box<dyn Protocol> {
        Box::new(RelaxationProtocol {
            decay: self.decay,
            state: EnvelopeState::default(),
            pending: Vec::new(),
        })
    }

    fn columns(&self) -> &'static [Quantity] {
        &COLUMNS
    }

    fn accuracy_observables(&self) -> &'static [Quantity] {
        // Two particles are not chaotic: their energies converge at every instant.
        &[
            Quantity::KineticEnergy,
            Quantity::StoredEnergy,
            Quantity::RotationalEnergy,
        ]
    }

    fn progress(&self, step: u64, dt: f64) -> String {
        format!("t = {:.4e} s", step as f64 * dt)
    }
}

const COLUMNS: [Quantity; 6] = [
    Quantity::Time,
    Quantity::KineticEnergy,
    Quantity::RotationalEnergy,
    Quantity::StoredEnergy,
    Quantity::Contacts,
    Quantity::SlidingFraction,
];

/// What the protocol carries through a checkpoint: the peak detector's last two samples and
/// the envelope so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct EnvelopeState {
    detector: PeakDetector,
    /// Largest maximum so far (J).
    largest: f64,
    /// Latest maximum (J).
    latest: f64,
    /// Maxima so far.
    peaks: u64,
}

/// Tracks the maxima of E_k step by step.
#[derive(Debug, Clone)]
pub struct RelaxationProtocol {
    decay: f64,
    state: EnvelopeState,
    pending: Vec<EnvelopeRow>,
}

impl Protocol for RelaxationProtocol {
    fn after_step(&mut self, w: &World) {
        let e = kinetic_energy(w).total();
        let s = &mut self.state;
        if let Some(p) = s.detector.push(w.step_count(), w.time(), e, w.dt()) {
            s.largest = s.largest.max(p.value);
            s.latest = p.value;
            s.peaks += 1;
            self.pending.push(EnvelopeRow {
                step: p.index,
                time: p.time,
                kinetic_energy: p.value,
            });
        }
    }

    fn finished(&self, _w: &World) -> bool {
        let s = &self.state;
        s.peaks >= 3 && s.latest < s.largest * (-self.decay).exp()
    }

    fn drain_tables(&mut self) -> Tables {
        Tables {
            envelope: std::mem::take(&mut self.pending),
            ..Tables::default()
        }
    }

    fn sample(&self, w: &World) -> Sample {
        let e = kinetic_energy(w);
        let c = contact_summary(w);
        let mut s = Sample::at(w.step_count());
        s.set(Quantity::Time, w.time())
            .set(Quantity::KineticEnergy, e.total())
            .set(Quantity::RotationalEnergy, e.rotational)
            .set(Quantity::StoredEnergy, c.stored_energy)
            .set(Quantity::Contacts, c.contacts as f64)
            .set(Quantity::SlidingFraction, c.sliding_fraction());
        s
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        encode_part(&self.state)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        self.state = decode_part(bytes)?;
        Ok(())
    }
}

/// The largest Δt/t_c of a single contact: the thesis's t_c/5 (Sec. 2.7), within the
/// stability of both integrators for one oscillator.
pub const SINGLE_CONTACT_STEP_LIMIT: f64 = 0.2;

#[cfg(test)]
mod tests {
    use super::*;

    fn config(toml_text: &str) -> Relaxation {
        toml::from_str(toml_text).unwrap()
    }

    #[test]
    fn the_thesis_loading_of_a_rolling_disc_is_refused_with_the_fix() {
        let e = config("rotation = true").check().unwrap_err();
        assert_eq!(e.key, "loading");
        assert!(e.message.contains("central"), "{e}");
        assert!(config("rotation = true\nloading = \"central\"")
            .check()
            .is_ok());
    }

    #[test]
    fn polygon_sides_must_be_even() {
        let e = config("shape = \"polygon\"\nsides = 5")
            .check()
            .unwrap_err();
        assert_eq!(e.key, "sides");
    }

    #[test]
    fn mean_area_is_the_built_particles_area() {
        for text in ["", "shape = \"polygon\"\nsides = 8"] {
            let r = config(text);
            let common = Common {
                material: polydem_engine::scene::MaterialSpec {
                    kn: 1e5,
                    kt_over_kn: 1.0 / 3.0,
                    mu: 500.0,
                    damping: polydem_engine::contact::DampingSpec::Viscosity {
                        nu_n: 0.0,
                        nu_t: 0.0,
                    },
                    nu_b: 0.0,
                    density: 1000.0,
                    thickness: 0.01,
                },
                dt: polydem_engine::scene::TimeStep::FractionOfContactTime(0.01),
                integrator: polydem_engine::Integrator::Gear5,
                tangential: polydem_engine::TangentialModel::Geometric,
                normal: Default::default(),
                health: Default::default(),
            };
            let w = r.build(&common, &BuildContext::default()).unwrap();
            let area = w.bodies().area(1);
            assert!((area / r.mean_particle_area() - 1.0).abs() < 1e-12);
        }
    }
}
