//! The simulation state and the step, which reads as the thesis's algorithm:
//! predict → neighbours → contact geometry + forces → boundaries → correct.
//!
//! Each stage's body lives in the room that owns it: the body-wise predictor and corrector in
//! [`bodies`], the pair kernel in [`contacts`], walls in [`crate::boundary::wall`], driven blocks
//! in [`crate::boundary::driven`], external loads and background damping in
//! [`crate::boundary::loads`].
//!
//! Everything a continuation reads is in [`World`] and serialisable; the `scratch` part is
//! rebuilt from it at every step, so a deserialised world continues bitwise identically.

pub mod bodies;
pub mod contacts;

pub use crate::boundary::loads::{BodyLoad, LoadKind};
pub use crate::math::Vec3;
pub use bodies::{transform_vertices, Bodies};

use crate::boundary::{driven, loads, wall, DrivenBlock, Periodic, Wall};
use crate::contact::{Material, TangentialModel};
use crate::geometry::clip::ClipBuffer;
use crate::integrate::{Integrator, Stepper};
use crate::math::{Real, Vec2};
use crate::neighbor::NeighborList;
use crate::shape::ShapeFamily;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Seconds spent in each stage of the step (see [`World::step_profiled`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StageTimes {
    /// Predictor, corrector, block kinematics.
    pub integration: f64,
    /// Verlet-list check and rebuilds.
    pub neighbors: f64,
    /// Contact geometry and contact forces (vertex transform included).
    pub contacts: f64,
    /// Walls, background damping, external loads.
    pub boundaries: f64,
}

/// Work buffers rebuilt every step; never serialised.
#[derive(Debug, Clone, Default)]
struct Scratch {
    world_vertices: Vec<Vec2>,
    force: Vec<Vec3>,
    positions: Vec<Vec2>,
    turn: Vec<(Real, Real)>,
    clip: ClipBuffer,
}

/// The complete simulation state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct World {
    /// Shape family of every body.
    pub family: ShapeFamily,
    /// Contact material.
    pub material: Material,
    /// Tangential spring model.
    pub tangential: TangentialModel,
    /// Time integrator.
    pub integrator: Integrator,
    /// Time step Δt (s).
    pub dt: Real,
    /// Steps taken; time is `step · dt` (never accumulated).
    pub step: u64,
    /// The particles.
    pub bodies: Bodies,
    /// Verlet list with contact histories.
    pub neighbors: NeighborList,
    /// Rigid walls.
    pub walls: Vec<Wall>,
    /// Driven rigid layers.
    pub blocks: Vec<DrivenBlock>,
    /// Periodic axes.
    pub periodic: Periodic,
    /// External loads.
    pub loads: Vec<BodyLoad>,
    /// Random stream of the run (sample generation, perturbations), part of the state.
    pub rng: ChaCha8Rng,
    #[serde(skip)]
    scratch: Scratch,
}

/// Which optional physics a scene uses; the contact kernel is monomorphised over it so that a
/// scene without rotation, friction or periodicity does not pay for them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Features {
    /// Some body rotates.
    pub rotation: bool,
    /// μ > 0 and k_t > 0.
    pub friction: bool,
    /// Some axis is periodic.
    pub periodic: bool,
    /// Geometric tangential model.
    pub geometric: bool,
}

impl World {
    /// Assemble a world from its parts (normally through `crate::scene`).
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        family: ShapeFamily,
        material: Material,
        tangential: TangentialModel,
        integrator: Integrator,
        dt: Real,
        bodies: Bodies,
        skin: Real,
        walls: Vec<Wall>,
        blocks: Vec<DrivenBlock>,
        periodic: Periodic,
        loads: Vec<BodyLoad>,
        rng: ChaCha8Rng,
    ) -> Self {
        let mut w = Self {
            family,
            material,
            tangential,
            integrator,
            dt,
            step: 0,
            bodies,
            neighbors: NeighborList::new(skin),
            walls,
            blocks,
            periodic,
            loads,
            rng,
            scratch: Scratch::default(),
        };
        w.bodies.prev_predicted = w.bodies.kin.iter().map(|d| d[0]).collect();
        driven::apply_block_kinematics(&w.blocks, &mut w.bodies, 0.0);
        w
    }

    /// Simulated time t = step · Δt.
    pub fn time(&self) -> Real {
        self.step as Real * self.dt
    }

    /// The optional physics in use.
    pub fn features(&self) -> Features {
        Features {
            rotation: self.bodies.inv_inertia.iter().any(|&x| x > 0.0),
            friction: self.material.mu > 0.0 && self.material.kt > 0.0,
            periodic: self.periodic.any(),
            geometric: self.tangential == TangentialModel::Geometric,
        }
    }

    /// World-frame vertices of body k as of the last step (polygons only).
    pub fn world_vertices(&self, k: usize) -> Vec<Vec2> {
        let d = self.bodies.kin[k][0];
        let (s, c) = d.z.sin_cos();
        let r = Vec2::new(d.x, d.y);
        self.bodies
            .vertices(k)
            .iter()
            .map(|v| r + crate::math::rotate(*v, c, s))
            .collect()
    }

    /// Advance `n` steps.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// One time step.
    pub fn step(&mut self) {
        self.step_profiled(None);
    }

    /// One time step, adding the wall-clock time of each stage to `times` when given.
    pub fn step_profiled(&mut self, mut times: Option<&mut StageTimes>) {
        let mut clock = times.as_ref().map(|_| std::time::Instant::now());
        let mut lap = |slot: fn(&mut StageTimes) -> &mut f64,
                       times: &mut Option<&mut StageTimes>| {
            if let (Some(t), Some(c)) = (times.as_deref_mut(), clock.as_mut()) {
                let now = std::time::Instant::now();
                *slot(t) += (now - *c).as_secs_f64();
                *c = now;
            }
        };
        let stepper = Stepper::new(self.integrator, self.dt);
        // Prescribed motions are functions of the end-of-step time, never accumulated.
        let t_next = (self.step + 1) as Real * self.dt;

        // 1. predict
        self.predict(&stepper, t_next);
        lap(|t| &mut t.integration, &mut times);

        // 2. neighbours
        self.update_neighbors();
        lap(|t| &mut t.neighbors, &mut times);

        // 3–4. contact geometry and forces
        self.contact_forces();
        lap(|t| &mut t.contacts, &mut times);

        // 5. boundaries and external loads
        self.boundary_forces();
        lap(|t| &mut t.boundaries, &mut times);

        // 6. correct
        self.correct(&stepper, t_next);
        lap(|t| &mut t.integration, &mut times);
    }

    /// Stage 1: predict bodies, walls and blocks to the end of the step, then set the block
    /// members to their blocks' rigid motion at `t_next`.
    fn predict(&mut self, stepper: &Stepper, t_next: Real) {
        self.bodies.predict(stepper);
        for w in self.walls.iter_mut() {
            w.predict(stepper, t_next);
        }
        for b in self.blocks.iter_mut() {
            b.predict(stepper);
        }
        driven::apply_block_kinematics(&self.blocks, &mut self.bodies, t_next);
    }

    /// Stage 2: rebuild the Verlet list if some body moved more than half the skin.
    fn update_neighbors(&mut self) {
        self.scratch.positions.clear();
        self.scratch
            .positions
            .extend(self.bodies.kin.iter().map(|d| Vec2::new(d[0].x, d[0].y)));
        self.neighbors.update(
            &self.scratch.positions,
            &self.bodies.radius,
            &self.bodies.group,
            &self.periodic,
        );
    }

    /// Stage 5: wall contacts, then background damping, then external loads, added to the
    /// contact forces.
    fn boundary_forces(&mut self) {
        let force = &mut self.scratch.force;
        wall::wall_forces(
            &mut self.walls,
            &self.bodies,
            &self.scratch.world_vertices,
            self.family,
            &self.material,
            force,
        );
        loads::background_damping(&self.bodies, self.material.nu_b, force);
        loads::apply_loads(&self.loads, &self.bodies, force);
    }

    /// Stage 6: correct bodies, walls and blocks with the forces at the prediction, re-impose
    /// the block kinematics at `t_next` and count the step.
    fn correct(&mut self, stepper: &Stepper, t_next: Real) {
        self.bodies.correct(stepper, &self.scratch.force);
        wall::correct_walls(&mut self.walls, stepper, t_next);
        driven::correct_blocks(&mut self.blocks, &self.scratch.force, stepper);
        driven::apply_block_kinematics(&self.blocks, &mut self.bodies, t_next);
        self.step += 1;
    }
}
