//! The `[scene]` keys of the Voronoi lattice (thesis Sec. 2.2) that every experiment built from
//! one shares — `nx`, `ny`, `cell`, `disorder`, `lambda`, `axis`, `random_rotation`, `seed` —
//! with their defaults and the checks of their ranges, written once. Each experiment keeps the
//! keys as its own fields (so that `deny_unknown_fields` still names a misspelt key) and checks
//! them here.

use super::KeyError;
use polydem_engine::tessellation::StretchAxis;

/// Largest Voronoi cell (m): beyond it the lattice's coordinates lose the precision the
/// overlap geometry needs.
pub const MAX_CELL: f64 = 10.0;

/// The default cell size ℓ = 1 cm of the thesis.
pub fn default_cell() -> f64 {
    0.01
}

/// The default disorder and aspect ratio.
pub fn one() -> f64 {
    1.0
}

/// The default seed.
pub fn one_u64() -> u64 {
    1
}

/// The default of switches that are on unless turned off.
pub fn yes() -> bool {
    true
}

/// The default stretch axis, along x (H).
pub fn default_axis() -> StretchAxis {
    StretchAxis::H
}

/// What an experiment allows of its lattice's size.
#[derive(Debug, Clone, Copy)]
pub struct SizeLimits {
    /// Largest nx × ny.
    pub max_particles: usize,
    /// Smallest nx, and the allowed range as the error states it.
    pub min_nx: (usize, &'static str),
    /// Smallest ny, and the allowed range as the error states it.
    pub min_ny: (usize, &'static str),
}

/// Check the lattice keys: the size against `limits`, then `cell`, `disorder` and `lambda`.
pub fn check(
    (nx, ny): (usize, usize),
    (cell, disorder, lambda): (f64, f64, f64),
    limits: SizeLimits,
) -> Result<(), KeyError> {
    if nx.saturating_mul(ny) > limits.max_particles {
        return Err(KeyError {
            key: "nx",
            message: format!(
                "nx × ny = {nx} × {ny} is too large; allowed: at most {} particles",
                limits.max_particles
            ),
        });
    }
    if nx < limits.min_nx.0 {
        return Err(KeyError::range("nx", nx as f64, limits.min_nx.1));
    }
    if ny < limits.min_ny.0 {
        return Err(KeyError::range("ny", ny as f64, limits.min_ny.1));
    }
    let ranges: [(&'static str, f64, bool, &str); 3] = [
        (
            "cell",
            cell,
            cell > 0.0 && cell <= MAX_CELL,
            "0 < cell <= 10 m (the thesis uses 0.01)",
        ),
        (
            "disorder",
            disorder,
            (0.0..=1.0).contains(&disorder),
            "0 <= disorder <= 1 (a/ℓ)",
        ),
        (
            "lambda",
            lambda,
            (1.0..=10.0).contains(&lambda),
            "1 <= lambda <= 10 (the thesis uses up to 4)",
        ),
    ];
    for (key, value, ok, allowed) in ranges {
        if !(ok && value.is_finite()) {
            return Err(KeyError::range(key, value, allowed));
        }
    }
    Ok(())
}
