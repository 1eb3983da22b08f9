//! Driven layers of a shear cell (Sec. 4.3, 5.2): rows of particles moved as rigid blocks.
//!
//! Members neither rotate nor move against each other: each step their positions are set to
//! `reference + (v_x t, Y(t))`. Horizontally the block follows the prescribed velocity exactly
//! (computed from the step count, so it does not depend on how a run is split); vertically it is
//! either fixed (constant volume, Chapter 5) or integrated under a constant normal force
//! (Chapter 4) with the summed contact forces of its members.

use crate::bodies::Bodies;
use crate::integrate::Stepper;
use crate::math::{Real, Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// Vertical behaviour of a driven block.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlockVertical {
    /// Height fixed: constant volume.
    Fixed,
    /// Free vertically with mass `mass` under the applied vertical force `force_y` (N; negative
    /// pushes down, e.g. −p₀ L on the top block).
    Load {
        /// Applied vertical force (N).
        force_y: Real,
        /// Block mass (kg).
        mass: Real,
    },
}

/// A rigid block of particles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DrivenBlock {
    /// Member particle indices (ascending).
    pub(crate) members: Vec<u32>,
    /// Member (x, y, θ) at the reference time t = 0.
    pub(crate) reference: Vec<(Vec2, Real)>,
    /// Prescribed horizontal velocity (m/s).
    pub(crate) vx: Real,
    /// Vertical behaviour.
    pub(crate) vertical: BlockVertical,
    /// Integrator state of the vertical displacement Y from the reference.
    pub(crate) state: [Real; 6],
    /// Total contact force on the members at the last step: (F_s, F_n) = (Σf_x, Σf_y).
    pub(crate) force: Vec2,
}

impl DrivenBlock {
    /// Horizontal displacement D_x at time `t`.
    pub fn displacement(&self, t: Real) -> Real {
        self.vx * t
    }

    /// Total contact force on the members at the last step: (F_s, F_n) = (Σf_x, Σf_y) (N).
    pub fn force(&self) -> Vec2 {
        self.force
    }

    /// Member particle indices (ascending).
    pub fn members(&self) -> &[u32] {
        &self.members
    }

    /// Member (position, angle) at the reference time t = 0.
    pub fn reference(&self) -> &[(Vec2, Real)] {
        &self.reference
    }

    /// Prescribed horizontal velocity v_x (m/s).
    pub fn velocity_x(&self) -> Real {
        self.vx
    }

    /// Vertical behaviour.
    pub fn vertical(&self) -> BlockVertical {
        self.vertical
    }

    /// Vertical displacement Y from the reference (m): 0 for a fixed block.
    pub fn vertical_displacement(&self) -> Real {
        self.state[0]
    }

    /// Integrator state of Y: derivatives Y, Ẏ, Ÿ, … (unscaled, Sec. 2.3).
    pub fn derivatives(&self) -> &[Real; 6] {
        &self.state
    }

    /// Predictor stage of the vertical displacement Y; a fixed block stays at Y = 0.
    pub(crate) fn predict(&mut self, stepper: &Stepper) {
        stepper.predict(&mut self.state);
        if self.vertical == BlockVertical::Fixed {
            self.state = [0.0; 6];
        }
    }

    /// Corrector stage: records the members' total contact force `force` (summed over the
    /// members' entries of the per-body `forces`, in member order) and, for a loaded block,
    /// corrects Y with (F_y + Σf_y) / M.
    fn correct(&mut self, forces: &[Vec3], stepper: &Stepper) {
        let mut f = Vec2::zeros();
        for &m in &self.members {
            let fm = forces[m as usize];
            f += Vec2::new(fm.x, fm.y);
        }
        self.force = f;
        match self.vertical {
            BlockVertical::Fixed => self.state = [0.0; 6],
            BlockVertical::Load { force_y, mass } => {
                stepper.correct(&mut self.state, (force_y + f.y) / mass)
            }
        }
    }
}

/// Block kinematics: set every member's state to its block's rigid motion at time `t`, position
/// `reference + (D_x(t), Y)` with the reference angle, velocity (v_x, Ẏ, 0) and all higher
/// derivatives zero, so members neither rotate nor accelerate in the integrator.
pub(crate) fn apply_block_kinematics(blocks: &[DrivenBlock], bodies: &mut Bodies, t: Real) {
    for b in blocks {
        let dx = b.displacement(t);
        for (m, &(r0, th0)) in b.members.iter().zip(&b.reference) {
            let k = *m as usize;
            bodies.kin[k] = [
                Vec3::new(r0.x + dx, r0.y + b.state[0], th0),
                Vec3::new(b.vx, b.state[1], 0.0),
                Vec3::zeros(),
            ];
            if let Some(h) = bodies.higher.get_mut(k) {
                *h = [Vec3::zeros(); 3];
            }
        }
    }
}

/// Corrector stage of every block from the per-body contact forces `forces` of this step.
pub(crate) fn correct_blocks(blocks: &mut [DrivenBlock], forces: &[Vec3], stepper: &Stepper) {
    for b in blocks.iter_mut() {
        b.correct(forces, stepper);
    }
}
