//! Time integrators (Sec. 2.3): a predictor moves every state forward by Taylor series, forces
//! are evaluated at the prediction, a corrector applies the acceleration mismatch Δa.
//!
//! Both integrators share one state layout, the unscaled derivatives `[q, q̇, q̈, q⁽³⁾, q⁽⁴⁾, q⁽⁵⁾]`
//! of each coordinate (x, y and θ of a body, the offset of a wall, the height of a block), and one
//! corrector form `q⁽ᵏ⁾ += c_k Δa`; they differ in how many derivatives they carry and in `c`.

pub mod gear;
pub mod verlet;

use crate::math::Real;
use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Sub};

/// Which integrator a scene uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Gear 5th-order predictor–corrector, Eqs. 2.10–2.12.
    Gear5,
    /// Velocity Verlet (2nd order): the cheap alternative for speed-against-error comparisons.
    VelocityVerlet,
}

/// How many times faster than ν the fastest damping mode of a dense packing relaxes: every
/// particle is damped by its Z ≈ 4–6 contacts at once, and the off-centre contact forces damp
/// its rotation as well. Measured with Gear on the 16 × 16 λ = 1 shear cell of Chapter 5 (ε_n =
/// 0.5, ν_t = ν_n/3): converged at ν_n Δt = 0.0225, E_k 20 times too hot at 0.028, 4000 times at
/// 0.035 (where the run blew up at γ = 0.68), a factor 5.8–7.3 on [`Integrator::damping_limit`];
/// and on a 10 × 10 loose preparation at ν Δt = 0.013 (stable) and 0.045 (unbounded). 8 keeps a
/// margin.
pub const DENSE_DAMPING_FACTOR: Real = 8.0;

impl Integrator {
    /// The largest ν Δt at which the stepper still damps the decay mode q̈ = −ν q̇ (and, a little
    /// lower, a stiff contact oscillator): about 0.1636 for Gear's predictor–corrector, whose
    /// velocity-dependent force is evaluated at the predicted velocity and corrected only once,
    /// and 1.0 for velocity Verlet. Measured on the stepper in `tests/integrators.rs`. Above it
    /// viscous damping pumps energy in instead of taking it out.
    pub fn damping_limit(self) -> Real {
        match self {
            Integrator::Gear5 => 0.1636,
            Integrator::VelocityVerlet => 1.0,
        }
    }

    /// The largest Δt, as a fraction of the shape's contact time t_c* (t_c scaled by the
    /// particles' smallest dimension, [`crate::scene::TimestepInfo::shape_contact_time`]), at
    /// which the stepper keeps a dense packing's kinetic energy at its converged value.
    /// Measured with `polydem accuracy` (docs/accuracy.md): on the Chapter 5 cell (16 × 16, to
    /// γ = 0.02) Gear's mean E_k is within 3·10⁻³ at 0.104, 0.105 and 0.117 t_c* (λ = 1, 2.3,
    /// 4) and 28, 4.6 and 3.1 times too high at 0.116, 0.120 and 0.137 t_c*; a 10 × 10
    /// preparation of λ = 4 needles under 64 kPa holds at 0.078 t_c* and blows up at
    /// 0.098 t_c*. Velocity Verlet holds to 0.23, 0.26 and 0.33 t_c*, and E_k is 2.2 and 380
    /// times too high at 0.30 and 0.39 t_c* (λ = 2.3, 4). The many contacts of a packing make its fastest
    /// mode faster than one contact's, so Gear's limit is well below the thesis's t_c/5
    /// (Sec. 2.7), which holds for a single contact.
    pub fn packing_step_limit(self) -> Real {
        match self {
            Integrator::Gear5 => PACKING_STEP_LIMIT_GEAR,
            Integrator::VelocityVerlet => PACKING_STEP_LIMIT_VERLET,
        }
    }

    /// The largest ν Δt of a contact damping ν in a dense packing:
    /// [`Self::damping_limit`] / [`DENSE_DAMPING_FACTOR`] (0.020 for Gear, 0.125 for Verlet).
    pub fn dense_damping_limit(self) -> Real {
        self.damping_limit() / DENSE_DAMPING_FACTOR
    }
}

/// [`Integrator::packing_step_limit`] of Gear's predictor–corrector.
const PACKING_STEP_LIMIT_GEAR: Real = 0.075;
/// [`Integrator::packing_step_limit`] of velocity Verlet.
const PACKING_STEP_LIMIT_VERLET: Real = 0.2;

/// A state coordinate the integrators work on: `f64` or a vector of them.
pub trait Coord: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Real, Output = Self> {}
impl<T: Copy + Add<Output = T> + Sub<Output = T> + Mul<Real, Output = T>> Coord for T {}

/// Precomputed step-size factors of one integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stepper {
    /// Derivatives carried: 6 for Gear, 3 for Verlet.
    pub order: usize,
    /// Δtᵏ/k! for k = 0..5.
    pub taylor: [Real; 6],
    /// Corrector coefficients c_k: q⁽ᵏ⁾ += c_k Δa.
    pub corr: [Real; 6],
}

impl Stepper {
    /// Factors for `integrator` at step `dt`.
    pub fn new(integrator: Integrator, dt: Real) -> Self {
        let mut taylor = [1.0; 6];
        for k in 1..6 {
            taylor[k] = taylor[k - 1] * dt / k as Real;
        }
        match integrator {
            Integrator::Gear5 => Self {
                order: 6,
                taylor,
                corr: gear::corrector(dt),
            },
            Integrator::VelocityVerlet => Self {
                order: 3,
                taylor,
                corr: verlet::corrector(dt),
            },
        }
    }

    /// Predictor: Taylor expansion of every derivative (Eq. 2.10).
    #[inline(always)]
    pub fn predict<T: Coord>(&self, d: &mut [T; 6]) {
        let (low, high) = d.split_at_mut(3);
        self.predict_parts(low, high);
    }

    /// Corrector with the acceleration `a` evaluated at the prediction (Eqs. 2.11–2.12).
    #[inline(always)]
    pub fn correct<T: Coord>(&self, d: &mut [T; 6], a: T) {
        let (low, high) = d.split_at_mut(3);
        self.correct_parts(low, high, a);
    }

    /// [`Self::predict`] on a state kept in two parts: `low` = (q, q̇, q̈) and `high` =
    /// (q⁽³⁾, q⁽⁴⁾, q⁽⁵⁾), which Velocity Verlet does not carry (it may be empty then). Bodies
    /// keep their state so, to leave Verlet's working set at the three derivatives it uses.
    #[inline(always)]
    pub fn predict_parts<T: Coord>(&self, low: &mut [T], high: &mut [T]) {
        let t = &self.taylor;
        if self.order == 6 {
            let (d, h) = (low, high);
            d[0] = d[0] + d[1] * t[1] + d[2] * t[2] + h[0] * t[3] + h[1] * t[4] + h[2] * t[5];
            d[1] = d[1] + d[2] * t[1] + h[0] * t[2] + h[1] * t[3] + h[2] * t[4];
            d[2] = d[2] + h[0] * t[1] + h[1] * t[2] + h[2] * t[3];
            h[0] = h[0] + h[1] * t[1] + h[2] * t[2];
            h[1] = h[1] + h[2] * t[1];
        } else {
            let d = low;
            d[0] = d[0] + d[1] * t[1] + d[2] * t[2];
            d[1] = d[1] + d[2] * t[1];
        }
    }

    /// [`Self::correct`] on a state kept in two parts, as [`Self::predict_parts`].
    #[inline(always)]
    pub fn correct_parts<T: Coord>(&self, low: &mut [T], high: &mut [T], a: T) {
        let c = &self.corr;
        if self.order == 6 {
            let da = a - low[2];
            for k in 0..3 {
                low[k] = low[k] + da * c[k];
                high[k] = high[k] + da * c[k + 3];
            }
        } else {
            let da = a - low[2];
            low[1] = low[1] + da * c[1];
            low[2] = a;
        }
    }
}
