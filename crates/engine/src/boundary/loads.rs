//! External loads on single bodies and the background damping of Sec. 4.3.1: the forces of the
//! step that come from outside the contact network.

use crate::bodies::Bodies;
use crate::math::{Real, Vec2, Vec3};
use serde::{Deserialize, Serialize};

/// A constant external load on one body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadKind {
    /// A force of fixed direction at the centroid (N).
    Force(Vec2),
    /// A force of fixed magnitude always pointing at `center`: the loading of the two-particle
    /// relaxation test with rotation on (Sec. 6.2–6.3), which keeps the pair's normal fixed while the
    /// free disc rolls and slips.
    Central {
        /// Attracting point.
        center: Vec2,
        /// Force magnitude (N).
        magnitude: Real,
    },
    /// A force towards `center` proportional to the distance from it, f = k (c − r): the
    /// centripetal field of a sample preparation (Sec. 2.4.2) with k = m ω², under which every
    /// body reaches the centre at the same time, so a box of grains shrinks keeping its shape.
    Harmonic {
        /// Attracting point.
        center: Vec2,
        /// Stiffness k (N/m).
        stiffness: Real,
    },
}

/// An external load applied to `body` every step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BodyLoad {
    /// Body index.
    pub body: u32,
    /// The load.
    pub kind: LoadKind,
}

/// Background damping (Sec. 4.3.1): f −= m ν_b v, τ −= I ν_b ω on every free body. Members of
/// driven blocks follow their block and are not damped. Nothing is added when ν_b = 0.
pub(crate) fn background_damping(b: &Bodies, nu_b: Real, force: &mut [Vec3]) {
    if nu_b > 0.0 {
        for (k, f) in force.iter_mut().enumerate() {
            if b.group[k] != 0 {
                continue;
            }
            let d1 = b.kin[k][1];
            *f -= Vec3::new(b.mass[k] * d1.x, b.mass[k] * d1.y, b.inertia[k] * d1.z) * nu_b;
        }
    }
}

/// Add every external load, in list order, to `force` at the bodies' current (predicted)
/// positions. A central load on a body sitting exactly at its centre adds nothing.
pub(crate) fn apply_loads(loads: &[BodyLoad], b: &Bodies, force: &mut [Vec3]) {
    for l in loads {
        let k = l.body as usize;
        let f = match l.kind {
            LoadKind::Force(f) => f,
            LoadKind::Harmonic { center, stiffness } => (center - b.position(k)) * stiffness,
            LoadKind::Central { center, magnitude } => {
                let d = center - b.position(k);
                let len = d.norm();
                if len > 0.0 {
                    d * (magnitude / len)
                } else {
                    Vec2::zeros()
                }
            }
        };
        force[k] += Vec3::new(f.x, f.y, 0.0);
    }
}
