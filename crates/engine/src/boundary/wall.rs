//! Rigid frictionless walls, strain- or stress-controlled (Sec. 2.6.1), and their stages of the
//! step: predict, forces on the particles, correct.
//!
//! A wall touches a polygon at every vertex that crosses it (Eq. 2.13) and a disc at its rim; each
//! such contact gets the normal slot of the contact law ([`normal_force`]: k_n δ plus normal
//! damping with the particle's own mass, the wall counting as infinitely heavy) and no tangential
//! force, since walls are frictionless.

use crate::bodies::Bodies;
use crate::contact::law::normal_force;
use crate::contact::Material;
use crate::geometry::contact_disc_wall::disc_wall;
use crate::geometry::contact_polygon_wall::for_each_penetrating_vertex;
use crate::integrate::Stepper;
use crate::math::{cross, cross_scalar, Real, Vec2, Vec3};
use crate::shape::ShapeFamily;
use serde::{Deserialize, Serialize};

/// How a wall moves.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallControl {
    /// Strain-controlled: constant velocity along its normal (0 for a fixed wall).
    Velocity(Real),
    /// Stress-controlled: the wall has mass and is pushed into the domain by `pressure` × length.
    Stress {
        /// Force per length p (N/m), pushing along the wall normal.
        pressure: Real,
        /// Wall mass (kg).
        mass: Real,
        /// The length the pressure acts on.
        length: WallLength,
    },
}

/// Length over which a stress-controlled wall's pressure acts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallLength {
    /// A constant length (m).
    Fixed(Real),
    /// The current distance between two parallel walls facing each other (indices into the
    /// scene's walls), e.g. the side walls of a biaxial box acting on the top–bottom height.
    Between(usize, usize),
}

/// A half-plane wall {x : n̂·x ≥ offset}; particles live on the side n̂ points to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wall {
    /// Unit normal pointing into the domain.
    pub(crate) normal: Vec2,
    /// Integrator state of the offset s (n̂·x = s on the wall): derivatives s, ṡ, s̈, …
    pub(crate) state: [Real; 6],
    /// How the wall moves.
    pub(crate) control: WallControl,
    /// Normal force the particles exerted on the wall at the last step (N), along −n̂ positive.
    pub(crate) load: Real,
    /// Offset at t = 0: a strain-controlled wall sits at `origin + v t`, computed from the time
    /// (never accumulated, so it does not depend on how a run is split).
    pub(crate) origin: Real,
}

impl Wall {
    /// A wall through `point` with inward normal `normal` (normalised here).
    pub fn new(point: Vec2, normal: Vec2, control: WallControl) -> Self {
        let n = normal / normal.norm();
        let v = match control {
            WallControl::Velocity(v) => v,
            WallControl::Stress { .. } => 0.0,
        };
        Self {
            normal: n,
            state: [n.dot(&point), v, 0.0, 0.0, 0.0, 0.0],
            control,
            load: 0.0,
            origin: n.dot(&point),
        }
    }

    /// Set the prescribed state of a strain-controlled wall at time `t`; no-op otherwise.
    pub(crate) fn apply_prescribed(&mut self, t: Real) {
        if let WallControl::Velocity(v) = self.control {
            self.state = [self.origin + v * t, v, 0.0, 0.0, 0.0, 0.0];
        }
    }

    /// Unit normal n̂, pointing into the domain.
    pub fn normal(&self) -> Vec2 {
        self.normal
    }

    /// How the wall moves.
    pub fn control(&self) -> WallControl {
        self.control
    }

    /// Normal force the particles exerted on the wall at the last step (N), positive when they
    /// push it outwards (along −n̂).
    pub fn load(&self) -> Real {
        self.load
    }

    /// Integrator state of the offset: derivatives s, ṡ, s̈, … (unscaled, Sec. 2.3).
    pub fn derivatives(&self) -> &[Real; 6] {
        &self.state
    }

    /// Current offset s.
    pub fn offset(&self) -> Real {
        self.state[0]
    }

    /// Current velocity ṡ along the normal.
    pub fn velocity(&self) -> Real {
        self.state[1]
    }

    /// Predictor stage: Taylor step of the offset, then the prescribed state at `t` (the end of
    /// the step) for a strain-controlled wall.
    pub(crate) fn predict(&mut self, stepper: &Stepper, t: Real) {
        stepper.predict(&mut self.state);
        self.apply_prescribed(t);
    }

    /// Acceleration s̈ of the offset from the wall's equation of motion: 0 for a
    /// strain-controlled wall, (p L − load) / M for a stress-controlled one, with L the fixed
    /// length or the current separation of the two walls named (read from `walls`).
    fn acceleration(&self, walls: &[Wall]) -> Real {
        match self.control {
            WallControl::Velocity(_) => 0.0,
            WallControl::Stress {
                pressure,
                mass,
                length,
            } => {
                let len = match length {
                    WallLength::Fixed(l) => l,
                    WallLength::Between(p, q) => separation(&walls[p], &walls[q]),
                };
                (pressure * len - self.load) / mass
            }
        }
    }
}

/// Force stage of the walls: every particle contact with a wall gets the normal slot of the
/// contact law, added to `force` (f_x, f_y, τ per body); each wall's `load` becomes the sum of
/// the normal forces it exerts. `world_vertices` are the polygons' world-frame vertices in body
/// order (unused for discs).
pub(crate) fn wall_forces(
    walls: &mut [Wall],
    b: &Bodies,
    world_vertices: &[Vec2],
    family: ShapeFamily,
    mat: &Material,
    force: &mut [Vec3],
) {
    let kn = mat.kn;
    for w in walls.iter_mut() {
        let (n, s, vw) = (w.normal, w.state[0], w.state[1]);
        let mut load = 0.0;
        for k in 0..b.len() {
            let r = b.position(k);
            if n.dot(&r) - s >= b.radius[k] {
                continue;
            }
            let v = b.velocity(k);
            let omega = b.kin[k][1].z;
            // The particle is body i of the contact and n̂ = −n points at the wall: the approach
            // speed is −(v_point·n − ṡ) and the force on the particle is n times minus the slot.
            let mut push = |arm: Vec2, delta: Real| {
                let vn = -((v + cross_scalar(omega, arm)).dot(&n) - vw);
                let fmag = -normal_force(mat, kn * delta, b.mass[k], vn);
                let f = n * fmag;
                force[k] += Vec3::new(f.x, f.y, cross(arm, f));
                load += fmag;
            };
            match family {
                ShapeFamily::Polygon => {
                    let verts =
                        &world_vertices[b.vertex_start[k] as usize..b.vertex_start[k + 1] as usize];
                    for_each_penetrating_vertex(verts, n, s, |m, delta| push(verts[m] - r, delta));
                }
                ShapeFamily::Disc => {
                    if let Some(delta) = disc_wall(r, b.radius[k], n, s) {
                        push(-n * (b.radius[k] - 0.5 * delta), delta);
                    }
                }
            }
        }
        w.load = load;
    }
}

/// Corrector stage of the walls (Eqs. 2.11–2.12 on the offset), in wall order: a
/// stress-controlled wall whose length is the separation of other walls reads them as already
/// corrected when they come first. A strain-controlled wall is then reset to its prescribed
/// state at `t`.
pub(crate) fn correct_walls(walls: &mut [Wall], stepper: &Stepper, t: Real) {
    for idx in 0..walls.len() {
        let a = walls[idx].acceleration(walls);
        let w = &mut walls[idx];
        stepper.correct(&mut w.state, a);
        w.apply_prescribed(t);
    }
}

/// Distance between two parallel walls facing each other.
pub fn separation(a: &Wall, b: &Wall) -> Real {
    -(a.offset() + b.offset())
}
