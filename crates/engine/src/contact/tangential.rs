//! The two models of the tangential-spring increment: Cundall–Strack (Eq. 2.5) and the
//! thesis's geometric one (Sec. 6.3), in the form this code uses.
//!
//! # The geometric increment is not Eq. 6.4 as printed
//! Eq. 6.4–6.5 split the increment per particle: ξ_j += a_i/(a_i+a_j) ΔR_ij·t̂ + a_j Δθ_j. Taken
//! literally this has two defects, both visible on a disc j touching a fixed disc i of the same
//! radius:
//! - **Translation.** j moving by s along t̂ stretches a physical spring by s (and Cundall's
//!   v_t Δt gives s), but the factor a_i/(a_i+a_j) = ½ gives s/2: the pair would feel half the
//!   tangential stiffness k_t, so the Δt → 0 limit of the model would not be the contact law of
//!   Eq. 2.5 and the two spring models would describe different materials.
//! - **Rolling.** j rolling on i without slip (the material points at the contact do not move
//!   relative to each other) turns by Δθ_j while its centre advances by (a_i+a_j)Δφ; the literal
//!   sum a_i Δφ + a_j Δθ_j = −a_j Δφ is not zero, so rolling would load the spring, against the
//!   thesis's own reading that rolling is free (Sec. 6.2, and the rolling mode of Fig. 6.3).
//!
//! The code therefore keeps the thesis's idea — the increment from the positions and angles of
//! two successive predictor steps, not from a velocity times Δt, so that its error has the
//! integrator's order — but takes the relative displacement of the two material points that are
//! at the contact point: [`geometric_increment`]. For discs its rotation part is a Δθ as in
//! Eq. 6.5; its translation part is the whole relative centre displacement; for polygons the
//! branch vectors are those to the overlap centroid (the thesis's contact point, Sec. 6.3). It
//! agrees with Cundall's increment to first order in Δt, vanishes under rolling without slip, and
//! gives the stiffness k_t for a fixed-i pair (tests in `tests/tangential_increment.rs`).

use crate::math::{Real, Vec2};
use serde::{Deserialize, Serialize};

/// How the elongation ξ of the tangential spring advances in one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TangentialModel {
    /// Cundall–Strack, Eq. 2.5: ξ(t+Δt) = ξ(t) + v_t Δt with the predicted relative velocity.
    /// O(Δt²) per step whatever the integrator.
    Cundall,
    /// The thesis's improvement (Sec. 6.3): the increment is the relative displacement of the two
    /// material points now at the contact point, taken from the *predicted* positions and angles of
    /// this and the previous step only: Δ = Δr_i − Δr_j + (I − R(−Δθ_i)) l_i − (I − R(−Δθ_j)) l_j,
    /// projected on t̂. The rotation part is the exact chord of the branch vector turned by Δθ
    /// (for discs a Δθ, Eq. 6.5); the translation part the relative centre displacement (Eq. 6.4
    /// without the per-particle split, so that both models agree as Δt → 0; see the module
    /// documentation). Its error has the integrator's order.
    Geometric,
}

/// The geometric spring's increment for one step: the displacement along t̂ of the material
/// point of i now at the contact relative to that of j, from the predicted poses of the previous
/// step and this one. `dr_i`, `dr_j` are the centre displacements; `turn_i`, `turn_j` the
/// (cos Δθ, sin Δθ) of the bodies' turns (ignored unless `ROT`); `l_i`, `l_j` the branch vectors
/// from the centroids to the contact point now. A material point now at branch l was at
/// R(−Δθ) l before the turn, so the turn moved it by the chord l − R(−Δθ) l.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn geometric_increment<const ROT: bool>(
    dr_i: Vec2,
    dr_j: Vec2,
    turn_i: (Real, Real),
    turn_j: (Real, Real),
    l_i: Vec2,
    l_j: Vec2,
    tangent: Vec2,
) -> Real {
    let mut disp = Vec2::new(dr_i.x - dr_j.x, dr_i.y - dr_j.y);
    if ROT {
        disp += rotation_chord(turn_i, l_i) - rotation_chord(turn_j, l_j);
    }
    disp.dot(&tangent)
}

/// Displacement of a material point now at branch `l` caused by turning the body by Δθ, given
/// as (cos Δθ, sin Δθ): l − R(−Δθ) l.
#[inline(always)]
fn rotation_chord((c, s): (Real, Real), l: Vec2) -> Vec2 {
    l - crate::math::rotate(l, c, -s)
}
