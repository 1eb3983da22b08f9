//! Contact-network measurements: coordination, sliding fraction, stored energy, stress.

use crate::geometry::clip::ClipBuffer;
use crate::math::Real;
use crate::world::{transform_vertices, World};

/// Summary of the contacts at the current (corrected) positions.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactSummary {
    /// Number of touching pairs N_c.
    pub contacts: usize,
    /// Pairs at the Coulomb limit N_s (as of the last force evaluation).
    pub sliding: usize,
    /// Stored elastic energy Σ ½ (k_n δ² + k_t ξ²), δ = A/l_c for polygons (J).
    pub stored_energy: Real,
    /// Σ over contacts of l_ij ⊗ f (branch i→j times the elastic force on j), N·m; divide by the
    /// volume for σ (compression positive).
    pub moment: [[Real; 2]; 2],
}

impl ContactSummary {
    /// Fraction of sliding contacts n_s = N_s / N_c.
    pub fn sliding_fraction(&self) -> Real {
        if self.contacts == 0 {
            0.0
        } else {
            self.sliding as Real / self.contacts as Real
        }
    }
}

/// Recompute every touching pair's geometry at the current positions and summarise it.
pub fn contact_summary(w: &World) -> ContactSummary {
    let mat = &w.material;
    let mut buf = ClipBuffer::default();
    let mut verts = Vec::new();
    transform_vertices(&w.bodies, &mut verts);
    let mut s = ContactSummary::default();
    for p in &w.neighbors.pairs {
        let Some((g, delta)) = w.pair_geometry(p, &verts, &mut buf) else {
            continue;
        };
        s.contacts += 1;
        s.sliding += usize::from(p.hist.sliding);
        let stored = w.energy_measure(p, &g, delta);
        s.stored_energy += 0.5 * (mat.kn * stored * stored + mat.kt * p.hist.xi * p.hist.xi);
        let f_on_j = g.normal * (mat.kn * delta) + g.tangent * (mat.kt * p.hist.xi);
        let l = w.bodies.position(p.j as usize) + p.shift(&w.periodic)
            - w.bodies.position(p.i as usize);
        for a in 0..2 {
            for c in 0..2 {
                s.moment[a][c] += l[a] * f_on_j[c];
            }
        }
    }
    s
}
