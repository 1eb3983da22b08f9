//! Per-contact state that must survive between steps (and checkpoints).

use crate::geometry::clip::Crossings;
use crate::geometry::separation::SeparatingEdge;
use crate::math::{Real, Vec2};
use serde::{Deserialize, Serialize};

/// The tangential spring of one pair: created at ξ = 0 when the pair starts to overlap, deleted
/// (reset) when it stops. Stored against the canonical pair (i < j) in the neighbour list, never
/// against a periodic image, so nothing is lost when a particle crosses the seam.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactHistory {
    /// Signed elongation ξ along t̂ (m), Eq. 2.4–2.5.
    pub xi: Real,
    /// Whether the pair overlapped at the last force evaluation.
    pub touching: bool,
    /// Whether the Coulomb limit |k_t ξ| = μ f_n held at the last evaluation.
    pub sliding: bool,
    /// Normal n̂ used at the last evaluation: the orientation reference of
    /// [`crate::geometry::ContactGeometry::oriented_like`].
    pub normal: Vec2,
    /// The edge that proved the pair disjoint at its last near miss: a pure speed-up, kept when
    /// the spring is reset, that never changes a contact.
    pub separating: SeparatingEdge,
    /// The edges that crossed at the pair's overlap at its last evaluation, if the chains built
    /// it: a contact whose overlap keeps that form is built from them.
    pub crossings: Crossings,
}

impl ContactHistory {
    /// The history of a pair that does not touch: no spring, only the separating edge kept.
    #[inline(always)]
    pub fn apart(&self) -> Self {
        Self {
            separating: self.separating,
            ..Self::default()
        }
    }
}
