//! The two models of the tangential-spring increment: Cundall–Strack (Eq. 2.5) and the
//! thesis's geometric one (Sec. 6.3).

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
    /// without the per-particle split, so that both models agree as Δt → 0). Its error has the
    /// integrator's order.
    Geometric,
}
