//! Whether Δt is small enough, asked of the state itself: step two copies of it over the same
//! short stretch of time, one at Δt and one at Δt/2, and compare their mean kinetic energy.
//!
//! A time step too large for the contacts' stiffness does not always blow up: in a driven scene
//! Gear's predictor–corrector (Sec. 2.5) can settle at a kinetic energy tens or thousands of
//! times the converged one and still look bounded to every other check. What gives it away is
//! that the answer depends on Δt: halving Δt from the same state removes most of the spurious
//! energy within a few contact times t_c, while at a converged Δt the two copies agree to the
//! integrator's order. The copies are clones; the world itself is not touched, so the check
//! changes nothing that a run computes.

use crate::math::Real;
use crate::measure::energy::kinetic_energy;
use crate::world::World;

/// The two copies' means over one window: the kinetic energy of the free particles (Eq. 6.1)
/// at Δt and at Δt/2, sampled at the same instants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepError {
    /// Steps of Δt the window spans.
    pub steps: u64,
    /// Mean E_k over the window at Δt (J).
    pub kinetic: Real,
    /// Mean E_k over the window at Δt/2 (J).
    pub kinetic_half: Real,
}

impl StepError {
    /// E_k at Δt over E_k at Δt/2 (∞ when only the half-step copy is at rest, 1 when both are).
    pub fn ratio(&self) -> Real {
        if self.kinetic_half > 0.0 {
            self.kinetic / self.kinetic_half
        } else if self.kinetic > 0.0 {
            Real::INFINITY
        } else {
            1.0
        }
    }
}

/// Step a copy of `w` `steps` times at its Δt and another 2 `steps` times at Δt/2, both from
/// `w`'s state, and return their mean kinetic energies over the same instants. The copies are
/// made one after the other, so the check holds at most one extra state in memory.
pub fn step_error(w: &World, steps: u64) -> StepError {
    let mean = |mut copy: World, per_instant: usize| {
        let mut sum = 0.0;
        for _ in 0..steps {
            for _ in 0..per_instant {
                copy.step();
            }
            sum += kinetic_energy(&copy).total();
        }
        sum / steps.max(1) as Real
    };
    StepError {
        steps,
        kinetic: mean(w.clone(), 1),
        kinetic_half: mean(w.halved_step(), 2),
    }
}
