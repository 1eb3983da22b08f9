//! `kind = "slow_shear"`: the Chapter 5 fault-gouge cell. The intact tiling of an nx × ny
//! vectorizable random lattice (Sec. 2.4, 5.2), periodic in x, whose bottom and top rows are
//! driven rigid blocks moving at ∓γ̇h/2 at constant volume. Its protocol has one phase, the
//! prescribed shear; the shear strain is γ = D_x/h with D_x the relative displacement of the
//! blocks and h the sample height.

use super::lattice::{self, SizeLimits};
use super::{BuildContext, BuildError, Common, Experiment, KeyError, Protocol};
use crate::quantity::{Quantity, Sample};
use crate::state_encoding::StateError;
use polydem_engine::measure::{contact_summary, kinetic_energy, StressTensor};
use polydem_engine::scene::{slow_shear, SlowShearConfig};
use polydem_engine::tessellation::StretchAxis;
use polydem_engine::World;
use serde::{Deserialize, Serialize};

/// Largest scene a job may ask for.
const MAX_PARTICLES: usize = 10_000_000;

/// `[scene]` of a slow-shear job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlowShear {
    /// Lattice cells along x.
    pub nx: usize,
    /// Lattice cells along y, including the two driven rows.
    pub ny: usize,
    /// Voronoi cell size ℓ (m).
    #[serde(default = "lattice::default_cell")]
    pub cell: f64,
    /// Disorder a/ℓ ∈ [0, 1] of the lattice.
    #[serde(default = "lattice::one")]
    pub disorder: f64,
    /// Aspect ratio λ ≥ 1.
    #[serde(default = "lattice::one")]
    pub lambda: f64,
    /// Stretch axis, "H" (along the shear) or "V".
    #[serde(default = "lattice::default_axis")]
    pub axis: StretchAxis,
    /// Random rotation of each polygon (HR/VR samples).
    #[serde(default)]
    pub random_rotation: bool,
    /// Seed of the tessellation.
    #[serde(default = "lattice::one_u64")]
    pub seed: u64,
    /// Whether gouge particles may rotate.
    #[serde(default = "lattice::yes")]
    pub rotation: bool,
    /// Shear rate γ̇ (1/s).
    pub shear_rate: f64,
}

impl SlowShear {
    /// The engine's configuration of the cell.
    pub fn engine_config(&self, common: &Common) -> SlowShearConfig {
        SlowShearConfig {
            nx: self.nx,
            ny: self.ny,
            ell: self.cell,
            disorder: self.disorder,
            lambda: self.lambda,
            axis: self.axis,
            random_rotation: self.random_rotation,
            seed: self.seed,
            material: common.material,
            dt: common.dt,
            shear_rate: self.shear_rate,
            integrator: common.integrator,
            tangential: common.tangential,
            rotation: self.rotation,
        }
    }

    /// Sample height h = ny ℓ s, with s the area-preserving stretch of the y axis (1/√λ for H,
    /// √λ for V): the length the shear strain γ = D_x/h is measured against.
    pub fn height(&self) -> f64 {
        let stretch = match self.axis {
            StretchAxis::H => 1.0 / self.lambda.sqrt(),
            StretchAxis::V => self.lambda.sqrt(),
        };
        self.ny as f64 * self.cell * stretch
    }
}

impl Experiment for SlowShear {
    fn check(&self) -> Result<(), KeyError> {
        lattice::check(
            (self.nx, self.ny),
            (self.cell, self.disorder, self.lambda),
            SizeLimits {
                max_particles: MAX_PARTICLES,
                min_nx: (3, "nx >= 3 (periodic axis)"),
                min_ny: (3, "ny >= 3 (two driven rows and a gouge)"),
            },
        )?;
        if !((0.0..=1.0e6).contains(&self.shear_rate) && self.shear_rate.is_finite()) {
            return Err(KeyError::range(
                "shear_rate",
                self.shear_rate,
                "0 <= shear_rate <= 1e6 1/s",
            ));
        }
        Ok(())
    }

    fn particles(&self) -> usize {
        self.nx.saturating_mul(self.ny)
    }

    fn mean_particle_area(&self) -> f64 {
        // The stretch preserves area and the tiling covers the nx × ny cells of area ℓ².
        self.cell * self.cell
    }

    fn strain_rate(&self) -> Option<f64> {
        Some(self.shear_rate)
    }

    fn boundary_length(&self) -> Option<f64> {
        // The periodic width: nx ℓ stretched by √λ (H) or 1/√λ (V), area-preserving.
        let stretch = match self.axis {
            StretchAxis::H => self.lambda.sqrt(),
            StretchAxis::V => 1.0 / self.lambda.sqrt(),
        };
        Some(self.nx as f64 * self.cell * stretch)
    }

    fn build(&self, common: &Common, _ctx: &BuildContext) -> Result<World, BuildError> {
        let mut w = slow_shear(&self.engine_config(common))?;
        w.set_normal_model(common.normal);
        Ok(w)
    }

    fn width_ratio(&self, common: &Common) -> Result<f64, BuildError> {
        let patch = SlowShearConfig {
            nx: self.nx.min(super::FACE_PATCH),
            ny: self.ny.min(super::FACE_PATCH),
            ..self.engine_config(common)
        };
        Ok(polydem_engine::scene::width_ratio(
            slow_shear(&patch)?.bodies(),
        ))
    }

    fn protocol(&self) -> Box<dyn Protocol> {
        Box::new(ShearProtocol {
            height: self.height(),
        })
    }

    fn columns(&self) -> &'static [Quantity] {
        &COLUMNS
    }

    fn accuracy_observables(&self) -> &'static [Quantity] {
        &[
            Quantity::ShearForce,
            Quantity::NormalForce,
            Quantity::MeanStress,
            Quantity::DeviatoricStress,
            Quantity::Coordination,
            Quantity::KineticEnergy,
        ]
    }

    fn progress(&self, step: u64, dt: f64) -> String {
        format!("γ = {:.3e}", self.shear_rate * dt * step as f64)
    }
}

const COLUMNS: [Quantity; 17] = [
    Quantity::Time,
    Quantity::Strain,
    Quantity::KineticEnergy,
    Quantity::RotationalEnergy,
    Quantity::StoredEnergy,
    Quantity::Contacts,
    Quantity::SlidingFraction,
    Quantity::ShearForce,
    Quantity::NormalForce,
    Quantity::StressXx,
    Quantity::StressYy,
    Quantity::StressXy,
    Quantity::MeanStress,
    Quantity::DeviatoricStress,
    Quantity::SinPhi,
    Quantity::VoidRatio,
    Quantity::Coordination,
];

/// The prescribed shear: the engine's driven blocks follow γ̇ from the step count, so the
/// protocol controls nothing step by step and keeps no state of its own.
#[derive(Debug, Clone)]
pub struct ShearProtocol {
    height: f64,
}

impl Protocol for ShearProtocol {
    fn strain(&self, w: &World) -> Option<f64> {
        let t = w.time();
        let (bottom, top) = (w.blocks().first()?, w.blocks().last()?);
        Some((top.displacement(t) - bottom.displacement(t)) / self.height)
    }

    fn boundary_forces(&self, w: &World) -> Option<(f64, f64)> {
        let f = w.blocks().last()?.force();
        Some((-f.x, f.y))
    }

    fn profile_kinetic_energy(&self, w: &World) -> Option<f64> {
        // The linear profile between the blocks: v_x(y) = γ̇ (y − y_c), y_c midway between
        // the blocks' mean heights, γ̇ = (v_top − v_bottom)/h.
        let (bottom, top) = (w.blocks().first()?, w.blocks().last()?);
        let b = w.bodies();
        let mean_y = |members: &[u32]| {
            members
                .iter()
                .map(|&m| b.position(m as usize).y)
                .sum::<f64>()
                / members.len().max(1) as f64
        };
        let yc = 0.5 * (mean_y(bottom.members()) + mean_y(top.members()));
        let rate = (top.velocity_x() - bottom.velocity_x()) / self.height;
        Some(
            (0..b.len())
                .filter(|&k| !b.is_driven(k))
                .map(|k| {
                    let v = rate * (b.position(k).y - yc);
                    0.5 * b.mass(k) * v * v
                })
                .sum(),
        )
    }

    fn sample(&self, w: &World) -> Sample {
        let e = kinetic_energy(w);
        let c = contact_summary(w);
        let t = w.time();
        let (bottom, top) = (w.blocks().first(), w.blocks().last());
        let dx = top.map_or(0.0, |b| b.displacement(t)) - bottom.map_or(0.0, |b| b.displacement(t));
        let f = top.map(|b| b.force()).unwrap_or_default();
        let width = w.periodic().lx.unwrap_or(0.0);
        let volume = width * self.height;
        let b = w.bodies();
        let solid: f64 = (0..b.len()).map(|k| b.area(k)).sum();
        let stress = StressTensor::from_moment(&c.moment, volume);
        let mut s = Sample::at(w.step_count());
        s.set(Quantity::Time, t)
            .set(Quantity::Strain, dx / self.height)
            .set(Quantity::KineticEnergy, e.total())
            .set(Quantity::RotationalEnergy, e.rotational)
            .set(Quantity::StoredEnergy, c.stored_energy)
            .set(Quantity::Contacts, c.contacts as f64)
            .set(Quantity::SlidingFraction, c.sliding_fraction())
            .set(Quantity::ShearForce, -f.x)
            .set(Quantity::NormalForce, f.y)
            .set(
                Quantity::VoidRatio,
                super::packing::void_ratio(volume, solid, b.len()),
            )
            .set(
                Quantity::Coordination,
                2.0 * c.contacts as f64 / b.len().max(1) as f64,
            )
            .set(Quantity::StressXx, stress.xx)
            .set(Quantity::StressYy, stress.yy)
            .set(Quantity::StressXy, stress.xy)
            .set(Quantity::MeanStress, stress.mean())
            .set(Quantity::DeviatoricStress, stress.deviator())
            .set(Quantity::SinPhi, stress.sin_phi());
        s
    }

    fn save(&self) -> Result<Vec<u8>, StateError> {
        Ok(Vec::new())
    }

    fn restore(&mut self, bytes: &[u8]) -> Result<(), StateError> {
        if bytes.is_empty() {
            Ok(())
        } else {
            Err(StateError::Part {
                part: "slow_shear protocol".into(),
                reason: format!("expected no state, found {} bytes", bytes.len()),
            })
        }
    }
}
