//! The contact law, as two slots run in order for every contact:
//!
//! - the **normal slot** [`normal_force`]: elastic repulsion (k_n A / l_c for polygons, Eq. 2.3,
//!   or k_n A|S|/l_c² under [`super::NormalModel::Potential`]; k_n δ for discs) plus normal
//!   viscous damping (Eq. 2.8). Pairs and walls both use it;
//! - the **tangential slot** [`tangential_force`]: the spring ξ with Coulomb limit (Eqs. 2.4–2.7)
//!   plus tangential viscous damping (Eq. 2.8). Pairs only: walls are frictionless (Sec. 2.6.1).
//!
//! [`pair_force`] composes both for a particle pair.

use super::{ContactHistory, Material};
use crate::geometry::ContactGeometry;
use crate::math::{Real, Vec2};

/// Normal slot: the signed n̂ component of the normal force on body i of a contact whose normal
/// n̂ points from i to the other body, −f_el − m ν_n v_n.
///
/// - `f_el`: the repulsive elastic force (≥ 0), which pushes i along −n̂;
/// - `m`: the mass in the viscous force, the pair's reduced mass m_r, or the particle's own mass
///   against a wall (the wall counts as infinitely heavy);
/// - `vn`: the approach speed (v_i − v_other)·n̂ at the contact point, positive when closing.
///
/// The viscous force is −m ν_n v_n with ν in 1/s (the convention of
/// [`super::material`]), so damping acts against the approach and, while the bodies separate,
/// pulls them together.
#[inline(always)]
pub fn normal_force(mat: &Material, f_el: Real, m: Real, vn: Real) -> Real {
    -f_el - m * mat.nu_n * vn
}

/// Tangential slot: the signed t̂ component of the tangential force on body i of a pair,
/// −k_t ξ − m_r ν_t v_t, advancing the pair's spring in `hist`.
///
/// With `FRICTION` the spring ξ is created at 0 on a new contact (`hist.touching` false),
/// advanced by the increment `dxi` otherwise, and held at ±μ f_el / k_t when the Coulomb limit
/// |k_t ξ| > μ f_el is reached (Eq. 2.7), which marks the contact sliding. Without it (μ = 0 or
/// k_t = 0) no spring is kept and only the damping −m_r ν_t v_t remains. Reads
/// `hist.touching`; the caller marks the contact touching afterwards.
#[inline(always)]
pub fn tangential_force<const FRICTION: bool>(
    mat: &Material,
    f_el: Real,
    m_r: Real,
    vt: Real,
    dxi: Real,
    hist: &mut ContactHistory,
) -> Real {
    let mut ft = 0.0;
    if FRICTION {
        let mut xi = if hist.touching { hist.xi + dxi } else { 0.0 };
        let limit = mat.mu * f_el;
        let sliding = mat.kt * xi.abs() > limit;
        if sliding {
            xi = (limit / mat.kt).copysign(xi);
        }
        hist.xi = xi;
        hist.sliding = sliding;
        ft = -mat.kt * xi;
    }
    ft - m_r * mat.nu_t * vt
}

/// Force on particle i of one pair contact (j receives the opposite), updating the pair's spring:
/// the [`tangential_force`] slot, then the [`normal_force`] slot.
///
/// - `f_el`: the repulsive elastic normal force, k_n A / l_c for polygons (Eq. 2.3) or k_n δ for
///   discs, applied along −n̂ on i;
/// - `vc`: relative velocity of i's material point with respect to j's at the contact, Eq. 2.6;
/// - `dxi`: this step's spring increment from the selected [`super::TangentialModel`];
/// - `m_r`: the pair's reduced mass for the viscous force of Eq. 2.8 (ν in 1/s).
///
/// `g` must already be oriented like the pair's previous normal
/// ([`ContactGeometry::oriented_like`]); the normal used is recorded in `hist`.
#[inline(always)]
pub fn pair_force<const FRICTION: bool>(
    mat: &Material,
    f_el: Real,
    m_r: Real,
    g: &ContactGeometry,
    vc: Vec2,
    dxi: Real,
    hist: &mut ContactHistory,
) -> Vec2 {
    let vn = vc.dot(&g.normal);
    let vt = vc.dot(&g.tangent);
    let ft_total = tangential_force::<FRICTION>(mat, f_el, m_r, vt, dxi, hist);
    hist.touching = true;
    hist.normal = g.normal;
    let fn_total = normal_force(mat, f_el, m_r, vn);
    g.normal * fn_total + g.tangent * ft_total
}

/// Reduced mass for damping. A body whose translation is disabled counts as infinitely heavy
/// (the thesis's fixed disc i gives m_r = m_j); if both are, their physical masses are used.
#[inline(always)]
pub fn reduced_mass(inv_mi: Real, inv_mj: Real, mi: Real, mj: Real) -> Real {
    let s = inv_mi + inv_mj;
    if s > 0.0 {
        1.0 / s
    } else {
        mi * mj / (mi + mj)
    }
}
