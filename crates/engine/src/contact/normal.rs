//! Which elastic normal force a polygon pair feels.
//!
//! The thesis's law (Eq. 2.3) pushes with k_n A/l_c along the normal of the contact line S
//! (Fig. 2.2), at the overlap's centroid. That force is not the gradient of any energy: its
//! magnitude does not follow from the area alone (the gradient of A with respect to j's
//! position is |S| n̂, not a function of A), and the torque of a force at the centroid is not
//! the derivative of A with respect to the angles. An elastic collision of two polygons
//! therefore gains or loses energy (up to 14 % for squares) however small Δt is.
//!
//! [`NormalModel::Potential`] is the force of the thesis's own elastic energy of a contact,
//! U = ½ k_n (A/l_c)² (Sec. 2.8): F_j = −∇_{r_j} U = k_n A |S|/l_c² n̂ along the same normal,
//! and torques −∂U/∂θ, which make it act along the line through the point where the moment of
//! j's boundary inside i balances (computed from the intersection points, see
//! [`crate::geometry::clip::chain_line_and_moment`]). A face contact of length |S| = l_c feels
//! the thesis's force; shorter contact lines (a vertex poking into a face) are softer. Energy is
//! then conserved up to the integrator's error, and the health check's stored energy is exact.
//! Discs and walls are unchanged: k_n δ and the penetrating-vertex springs already derive from
//! an energy.
//!
//! Neither force can be continuous where a side of one polygon passes a parallel side of the
//! other: the area itself has a kink there, so its gradient jumps. [`NormalModel::Regularised`]
//! keeps the thesis's force and smooths its contact line over a thin band instead, which makes
//! the normal continuous everywhere, at the price of the energy.

use serde::{Deserialize, Serialize};

/// The elastic normal force of polygon pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NormalModel {
    /// k_n A/l_c along the contact line's normal at the overlap's centroid (Eq. 2.3).
    #[default]
    Thesis,
    /// The gradient of U = ½ k_n (A/l_c)² (Sec. 2.8): energy-conserving.
    Potential,
    /// The thesis's force along the normal of the regularised contact line
    /// ([`crate::geometry::contact_polygon_polygon::regularised_line`]): continuous in the
    /// relative position, also where a side passes a parallel side; not energy-conserving.
    Regularised,
}
