//! `kind = "biaxial"`: the biaxial test of thesis Sec. 3.1 on a prepared sample
//! (`[scene.prepare]`, Sec. 2.4.2). Direction 1 is the vertical (axial) one, 2 the lateral one.
//! The side walls keep σ₂ = p₀; the top and bottom walls either move at a constant axial strain
//! rate ε̇₁ (strain control, Sec. 3.3 and 4.2) or push with σ₁(t) = p₀ [1 + Δσ f(t)],
//! f(t) = ½ (1 − cos 2πt/t_a) (stress control, Eq. 3.4–3.5), with the period given as
//! t_a √(k_n/⟨m⟩) (the thesis's 10⁷).
//!
//! Strains are ε₁ = (L₁⁰ − L₁)/L₁⁰ and ε₂ = (L₂⁰ − L₂)/L₂⁰ (Eq. 3.1–3.2) from the wall
//! separations at the start of the test; the run's strain measure (`strain`, `run.strain`) is
//! ε₁, and γ = ε₁ − ε₂ (Eq. 3.3) is `strain_1 - strain_2`. σ₁, σ₂, p′, q and sin φ are the
//! walls' stresses; the contact stress tensor is recorded beside them.

use super::packing::{self, measure, Snapshots};
use super::prepare::{box_volume, set_boundary_stresses, PrepareConfig};
use super::{BuildContext, BuildError, Common, Experiment, KeyError, Protocol};
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::{decode_part, encode_part, StateError};
use crate::table::Tables;
use polydem_engine::boundary::wall::separation;
use polydem_engine::boundary::{WallControl, WallLength};
use polydem_engine::scene::{BOX_BOTTOM, BOX_LEFT, BOX_RIGHT, BOX_TOP};
use polydem_engine::World;
use serde::{Deserialize, Serialize};

/// How the axial load is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Control {
    /// Top and bottom walls at a constant axial strain rate.
    #[default]
    Strain,
    /// σ₁(t) of Eq. 3.4–3.5.
    Stress,
}

/// `[scene]` of a biaxial test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Biaxial {
    /// The sample preparation the test starts from.
    pub prepare: PrepareConfig,
    /// "strain" (default) or "stress".
    #[serde(default)]
    pub control: Control,
    /// Axial strain rate ε̇₁ (1/s), strain control.
    pub strain_rate: Option<f64>,
    /// Δσ of Eq. 3.4, stress control.
    pub delta_sigma: Option<f64>,
    /// t_a √(k_n/⟨m⟩) of Eq. 3.5 (the thesis's 10⁷), stress control.
    #[serde(default = "default_period")]
    pub period: f64,
    /// Axial strains ε₁ at which to record profiles and distributions.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub snapshots: Vec<f64>,
    /// Layers of the profiles (default: ny).
    pub layers: Option<u32>,
}

fn default_period() -> f64 {
    1.0e7
}

impl Biaxial {
    fn sorted_snapshots(&self) -> Vec<f64> {
        let mut s = self.snapshots.clone();
        s.sort_by(f64::total_cmp);
        s
    }
}

impl Experiment for Biaxial {
    fn check(&self) -> Result<(), KeyError> {
        self.prepare.check_keys().map_err(|e| KeyError {
            key: super::prepare::nested_key(e.key),
            message: e.message,
        })?;
        match self.control {
            Control::Strain => {
                match self.strain_rate {
                    Some(r) if r.is_finite() && r > 0.0 => {}
                    Some(r) => {
                        return Err(KeyError::range(
                            "strain_rate",
                            r,
                            "strain_rate > 0 1/s (the axial strain rate)",
                        ))
                    }
                    None => return Err(KeyError {
                        key: "strain_rate",
                        message:
                            "missing: a strain-controlled test needs the axial strain rate ε̇₁ (1/s)"
                                .into(),
                    }),
                }
            }
            Control::Stress => {
                match self.delta_sigma {
                    Some(d) if d.is_finite() && d > 0.0 => {}
                    Some(d) => return Err(KeyError::range("delta_sigma", d, "delta_sigma > 0")),
                    None => return Err(KeyError {
                        key: "delta_sigma",
                        message:
                            "missing: a stress-controlled test needs Δσ of σ₁ = p₀ (1 + Δσ f(t))"
                                .into(),
                    }),
                }
            }
        }
        if !(self.period.is_finite() && self.period > 0.0) {
            return Err(KeyError::range("period", self.period, "period > 0"));
        }
        if let Some(s) = self.snapshots.iter().find(|s| !s.is_finite()) {
            return Err(KeyError::range("snapshots", *s, "finite strains"));
        }
        Ok(())
    }

    fn particles(&self) -> usize {
        self.prepare.particles()
    }

    fn mean_particle_area(&self) -> f64 {
        self.prepare.mean_particle_area()
    }

    fn strain_rate(&self) -> Option<f64> {
        match self.control {
            Control::Strain => self.strain_rate,
            Control::Stress => None,
        }
    }

    fn width_ratio(&self, common: &Common) -> Result<f64, BuildError> {
        self.prepare.width_ratio(common)
    }

    fn builds_quickly(&self) -> bool {
        false
    }

    fn build(&self, common: &Common, ctx: &BuildContext) -> Result<World, BuildError> {
        let mut w = self.prepare.prepared(common, ctx)?;
        w.reset_clock();
        let p0 = self.prepare.pressure;
        let height = separation(&w.walls()[BOX_BOTTOM], &w.walls()[BOX_TOP]);
        for k in [BOX_BOTTOM, BOX_TOP] {
            let control = match (self.control, w.walls()[k].control()) {
                (Control::Strain, _) => {
                    WallControl::Velocity(0.5 * self.strain_rate.unwrap_or(0.0) * height)
                }
                (Control::Stress, WallControl::Stress { mass, .. }) => WallControl::Stress {
                    pressure: p0,
                    mass,
                    length: WallLength::Between(BOX_LEFT, BOX_RIGHT),
                },
                (Control::Stress, other) => other,
            };
            w.set_wall_control(k, control);
        }
        Ok(w)
    }

    fn protocol(&self) -> Box<dyn Protocol> {
        Box::new(BiaxialProtocol {
            control: self.control,
            p0: self.prepare.pressure,
            delta_sigma: self.delta_sigma.unwrap_or(0.0),
            period: self.period,
            snapshots: self.sorted_snapshots(),
            layers: self.layers.unwrap_or(self.prepare.ny as u32),
            state: BiaxialState::default(),
            tables: Tables::default(),
            period_seconds: None,
        })
    }

    fn columns(&self) -> &'static [Quantity] {
        COLUMNS
    }

    fn accuracy_observables(&self) -> &'static [Quantity] {
        &[
            Quantity::Sigma1,
            Quantity::Sigma2,
            Quantity::MeanStress,
            Quantity::DeviatoricStress,
            Quantity::VoidRatio,
            Quantity::Coordination,
            Quantity::KineticEnergy,
        ]
    }

    fn progress(&self, step: u64, dt: f64) -> String {
        match self.control {
            Control::Strain => format!(
                "ε₁ = {:.3e}",
                self.strain_rate.unwrap_or(0.0) * dt * step as f64
            ),
            Control::Stress => format!("t = {:.3e} s", dt * step as f64),
        }
    }
}

const COLUMNS: &[Quantity] = crate::packing_columns!(Time, Phase, Strain, Strain1, Strain2);

/// What the test remembers: the sample's size and the particles' angles at its start, and
/// the snapshots taken.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
struct BiaxialState {
    /// (L₁⁰, L₂⁰): vertical and horizontal wall separations at step 0.
    start: Option<(f64, f64)>,
    /// Free particles' angles at step 0.
    reference: Vec<f64>,
    snapshots: Snapshots,
}

/// The biaxial protocol.
#[derive(Debug, Clone)]
pub struct BiaxialProtocol {
    control: Control,
    p0: f64,
    delta_sigma: f64,
    period: f64,
    snapshots: Vec<f64>,
    layers: u32,
    state: BiaxialState,
    tables: Tables,
    /// t_a in seconds, computed once from the masses (they do not change).
    period_seconds: Option<f64>,
}

/// (L₁, L₂): the vertical and horizontal separations of a box's walls.
pub fn box_lengths(w: &World) -> (f64, f64) {
    let walls = w.walls();
    (
        separation(&walls[BOX_BOTTOM], &walls[BOX_TOP]),
        separation(&walls[BOX_LEFT], &walls[BOX_RIGHT]),
    )
}

impl BiaxialProtocol {
    /// (ε₁, ε₂) now; 0 before the test's first step.
    fn strains(&self, w: &World) -> (f64, f64) {
        let (l1, l2) = box_lengths(w);
        let (l10, l20) = self.state.start.unwrap_or((l1, l2));
        ((l10 - l1) / l10, (l20 - l2) / l20)
    }

    /// σ₁(t) = p₀ [1 + Δσ f(t)], f = ½ (1 − cos 2πt/t_a) (Eq. 3.4–3.5), t_a from the period
    /// in units of √(⟨m⟩/k_n).
    fn axial_stress(&mut self, w: &World, t: f64) -> f64 {
        let ta = *self.period_seconds.get_or_insert_with(|| {
            let b = w.bodies();
            let mean_mass = (0..b.len()).map(|k| b.mass(k)).sum::<f64>() / b.len().max(1) as f64;
            self.period * (mean_mass / w.material().kn).sqrt()
        });
        let f = 0.5 * (1.0 - (std::f64::consts::TAU * t / ta).cos());
        self.p0 * (1.0 + self.delta_sigma * f)
    }
}

impl Protocol for BiaxialProtocol {
    fn before_step(&mut self, w: &mut World) {
        if self.state.start.is_none() {
            self.state.start = Some(box_lengths(w));
            self.state.reference = packing::free_angles(w);
        }
        if self.control == Control::Stress {
            let t = (w.step_count() + 1) as f64 * w.dt();
            let pressure = self.axial_stress(w, t);
            for k in [BOX_BOTTOM, BOX_TOP] {
                if let WallControl::Stress { mass, length, .. } = w.walls()[k].control() {
                    w.set_wall_control(
                        k,
                        WallControl::Stress {
                            pressure,
                            mass,
                            length,
                        },
                    );
                }
            }
        }
    }

    fn after_step(&mut self, w: &World) {
        let (e1, _) = self.strains(w);
        if self.state.snapshots.due(&self.snapshots, e1) {
            packing::snapshot(
                w,
                &self.state.reference,
                Some(e1),
                self.layers,
                &mut self.tables,
            );
        }
    }

    fn drain_tables(&mut self) -> Tables {
        std::mem::take(&mut self.tables)
    }

    fn strain(&self, w: &World) -> Option<f64> {
        Some(self.strains(w).0)
    }

    fn sample(&self, w: &World) -> Sample {
        let (e1, e2) = self.strains(w);
        let mut row = Sample::at(w.step_count());
        row.set(Quantity::Time, w.time())
            .set(Quantity::Phase, 3.0)
            .set(Quantity::Strain, e1)
            .set(Quantity::Strain1, e1)
            .set(Quantity::Strain2, e2);
        measure(w, box_volume(w), &self.state.reference, &mut row);
        set_boundary_stresses(w, &mut row);
        row
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        encode_part(&self.state)
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        self.state = decode_part(bytes)?;
        Ok(())
    }
}
