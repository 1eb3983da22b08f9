//! The simulation state and the step, which reads as the thesis's algorithm:
//! predict → neighbours → contact geometry + forces → boundaries → correct.
//!
//! Each stage's body lives in the room that owns it: the body-wise predictor and corrector next to
//! [`Bodies`] (`world/bodies.rs`), the pair kernel in `world/contacts.rs`, walls in
//! [`crate::boundary::wall`], driven blocks in [`crate::boundary::driven`], external loads and
//! background damping in [`crate::boundary::loads`].
//!
//! Everything a continuation reads is in [`World`] and serialisable; the `scratch` part is
//! rebuilt from it at every step, so a deserialised world continues bitwise identically. The
//! fields are private: the runner and the tests read the state through accessors, and the few
//! set-up changes tests need go through the documented setters below.

mod contacts;

pub(crate) use crate::bodies::transform_vertices;
pub use crate::bodies::Bodies;
pub use crate::boundary::loads::{BodyLoad, LoadKind};
pub use crate::math::Vec3;

use crate::boundary::{driven, loads, wall, DrivenBlock, Periodic, Wall, WallControl};
use crate::contact::{Material, NormalModel, TangentialModel};
use crate::geometry::clip::ClipBuffer;
use crate::integrate::{Integrator, Stepper};
use crate::isa::InstructionSet;
use crate::math::{Real, Vec2};
use crate::neighbor::NeighborList;
use crate::shape::ShapeFamily;
use crate::team::Team;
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

/// Heap bytes a world holds, by part: what a scene costs in memory, measured from the buffers'
/// capacities (so it does not depend on what the allocator kept from earlier scenes).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MemoryUse {
    /// Per-body arrays: the derivatives Gear keeps (Sec. 2.5), masses, radii, groups.
    pub bodies: usize,
    /// Polygon vertices in the body frame and in the world frame.
    pub vertices: usize,
    /// The Verlet list: every listed pair with its tangential spring.
    pub pairs: usize,
    /// The list's rebuild buffers: the previous list, the candidates, the link cells.
    pub neighbor_buffers: usize,
    /// The step's other work buffers: forces, turns, the blocks of the force sums.
    pub scratch: usize,
    /// Walls, driven blocks and loads.
    pub boundaries: usize,
}

impl MemoryUse {
    /// All parts.
    pub fn total(&self) -> usize {
        self.bodies
            + self.vertices
            + self.pairs
            + self.neighbor_buffers
            + self.scratch
            + self.boundaries
    }
}

/// Work buffers rebuilt every step; never serialised.
#[derive(Debug, Clone, Default)]
struct Scratch {
    world_vertices: Vec<Vec2>,
    force: Vec<Vec3>,
    positions: Vec<Vec2>,
    turn: Vec<(Real, Real)>,
    clip: ClipBuffer,
    /// Threads of the step; `None`: the calling thread alone.
    team: Option<std::sync::Arc<Team>>,
    /// The blocks of bodies and pairs that fix the order of the contact force sums.
    block_sums: contacts::BlockSums,
    /// One block's own sums L, on the calling thread alone.
    block_acc: Vec<Vec3>,
    /// The compiled copy of the hot loops that the step runs.
    isa: InstructionSet,
}

/// The threads of the step could not be started.
#[derive(Debug, thiserror::Error)]
#[error("cannot start {threads} threads: {reason}")]
pub struct ThreadsError {
    /// Threads asked for.
    pub threads: usize,
    /// The operating system's reason.
    pub reason: String,
}

/// This CPU does not run the instruction set asked for.
#[derive(Debug, thiserror::Error)]
#[error("this CPU does not run {}: use {} (or leave the choice to the engine)", .0.name(), InstructionSet::best().name())]
pub struct IsaError(pub InstructionSet);

/// The complete simulation state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct World {
    /// Shape family of every body.
    pub(crate) family: ShapeFamily,
    /// Contact material.
    pub(crate) material: Material,
    /// Tangential spring model.
    pub(crate) tangential: TangentialModel,
    /// Elastic normal force of polygon pairs.
    pub(crate) normal_model: NormalModel,
    /// Time integrator.
    pub(crate) integrator: Integrator,
    /// Time step Δt (s).
    pub(crate) dt: Real,
    /// Steps taken; time is `step · dt` (never accumulated).
    pub(crate) step: u64,
    /// The particles.
    pub(crate) bodies: Bodies,
    /// Verlet list with contact histories.
    pub(crate) neighbors: NeighborList,
    /// Rigid walls.
    pub(crate) walls: Vec<Wall>,
    /// Driven rigid layers.
    pub(crate) blocks: Vec<DrivenBlock>,
    /// Periodic axes.
    pub(crate) periodic: Periodic,
    /// External loads.
    pub(crate) loads: Vec<BodyLoad>,
    #[serde(skip)]
    scratch: Scratch,
}

/// Which optional physics a scene uses; the contact kernel is monomorphised over it so that a
/// scene without rotation, friction or periodicity does not pay for them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Features {
    /// Some body rotates.
    pub(crate) rotation: bool,
    /// μ > 0 and k_t > 0.
    pub(crate) friction: bool,
    /// Some axis is periodic.
    pub(crate) periodic: bool,
    /// Geometric tangential model.
    pub(crate) geometric: bool,
}

impl World {
    /// Assemble a world from its parts (through [`crate::scene::SceneBuilder::build`]); block
    /// members are put at their blocks' motion at t = 0.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_parts(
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
    ) -> Self {
        let mut w = Self {
            family,
            material,
            tangential,
            normal_model: NormalModel::Thesis,
            integrator,
            dt,
            step: 0,
            bodies,
            neighbors: NeighborList::new(skin),
            walls,
            blocks,
            periodic,
            loads,
            scratch: Scratch::default(),
        };
        if tangential == TangentialModel::Geometric {
            w.bodies.prev_predicted = w.bodies.kin.iter().map(|d| d[0]).collect();
        }
        w.bodies.carry_higher(integrator);
        w.bodies.shrink_to_fit();
        driven::apply_block_kinematics(&w.blocks, &mut w.bodies, 0.0);
        w
    }

    /// Steps taken since the scene was built (`step` advances it by one).
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// Simulated time t = step · Δt, computed from the step count, never accumulated.
    pub fn time(&self) -> Real {
        self.step as Real * self.dt
    }

    /// Time step Δt (s).
    pub fn dt(&self) -> Real {
        self.dt
    }

    /// The particles.
    pub fn bodies(&self) -> &Bodies {
        &self.bodies
    }

    /// Driven rigid layers (Sec. 4.3, 5.2), in scene order.
    pub fn blocks(&self) -> &[DrivenBlock] {
        &self.blocks
    }

    /// Rigid walls (Sec. 2.6.1), in scene order.
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// External loads, applied in this order each step.
    pub fn loads(&self) -> &[BodyLoad] {
        &self.loads
    }

    /// Resolved contact material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// The Verlet list: candidate pairs with their contact histories.
    pub fn neighbors(&self) -> &NeighborList {
        &self.neighbors
    }

    /// Periodic axes.
    pub fn periodic(&self) -> &Periodic {
        &self.periodic
    }

    /// Shape family of every body.
    pub fn family(&self) -> ShapeFamily {
        self.family
    }

    /// Time integrator.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// Tangential spring model.
    pub fn tangential(&self) -> TangentialModel {
        self.tangential
    }

    /// Elastic normal force of polygon pairs.
    pub fn normal_model(&self) -> NormalModel {
        self.normal_model
    }

    /// Choose the elastic normal force of polygon pairs (the thesis's by default); discs and
    /// walls are the same under both.
    pub fn set_normal_model(&mut self, model: NormalModel) {
        self.normal_model = model;
    }

    /// The heap bytes this world holds, by part ([`MemoryUse`]).
    pub fn memory(&self) -> MemoryUse {
        use crate::math::vec_bytes;
        let (bodies, body_vertices) = self.bodies.heap_bytes();
        let (pairs, neighbor_buffers) = self.neighbors.heap_bytes();
        let s = &self.scratch;
        MemoryUse {
            bodies,
            vertices: body_vertices + vec_bytes(&s.world_vertices),
            pairs,
            neighbor_buffers,
            scratch: vec_bytes(&s.force)
                + vec_bytes(&s.positions)
                + vec_bytes(&s.turn)
                + vec_bytes(&s.block_acc)
                + s.block_sums.heap_bytes(),
            boundaries: vec_bytes(&self.walls)
                + vec_bytes(&self.blocks)
                + self
                    .blocks
                    .iter()
                    .map(|b| vec_bytes(&b.members))
                    .sum::<usize>()
                + vec_bytes(&self.loads),
        }
    }

    /// Whether every body's position and angle is finite: false once a run has blown up (Δt too
    /// large for the stiffness, or an unphysical material), after which the state means nothing.
    pub fn is_finite(&self) -> bool {
        self.bodies
            .kin
            .iter()
            .all(|d| d[0].iter().all(|x| x.is_finite()))
    }

    /// Set the time step Δt (s). Time is step · Δt, so this is meant before the first step,
    /// e.g. to choose Δt from the masses the scene builder computed; later it also rescales the
    /// elapsed time and the prescribed motions that depend on it.
    pub fn set_dt(&mut self, dt: Real) {
        self.dt = dt;
    }

    /// A copy at Δt/2 at the same time (twice the step count), for
    /// [`crate::measure::step_check`]: prescribed motions read time as step · Δt, so both
    /// change together.
    pub(crate) fn halved_step(&self) -> World {
        let mut w = self.clone();
        w.dt = 0.5 * self.dt;
        w.step = 2 * self.step;
        w
    }

    /// Step on `threads` threads (1: the calling thread only): the predictor, corrector and
    /// vertex transform body-wise, and the listed pairs by blocks of bodies, whose force sums
    /// have an order fixed by the list and the body count alone (`contacts::BlockSums`). So the
    /// trajectory is bitwise the same for every thread count. The setting is not part of the state: a restored
    /// checkpoint runs on one thread until set.
    pub fn set_threads(&mut self, threads: usize) -> Result<(), ThreadsError> {
        self.scratch.team = if threads <= 1 {
            None
        } else {
            let team = Team::new(threads).map_err(|e| ThreadsError {
                threads,
                reason: e.to_string(),
            })?;
            Some(std::sync::Arc::new(team))
        };
        Ok(())
    }

    /// Threads the step runs on.
    pub fn threads(&self) -> usize {
        self.scratch.team.as_ref().map_or(1, |t| t.threads())
    }

    /// Run the step's hot loops in the copy compiled for `isa` (by default the best this CPU
    /// runs, [`InstructionSet::best`]). Every copy gives bitwise the same trajectory, so this
    /// is for measuring what a copy buys and for testing that claim; like the thread count it
    /// is not part of the state.
    pub fn set_instruction_set(&mut self, isa: InstructionSet) -> Result<(), IsaError> {
        if !isa.is_available() {
            return Err(IsaError(isa));
        }
        self.scratch.isa = isa;
        Ok(())
    }

    /// The instruction set the step's hot loops run in.
    pub fn instruction_set(&self) -> InstructionSet {
        self.scratch.isa
    }

    /// The contact material, for changes between steps: e.g. switching background damping off
    /// after a damped relaxation (the forces of the next step use the new values).
    pub fn material_mut(&mut self) -> &mut Material {
        &mut self.material
    }

    /// Set body k's velocity (v_x, v_y, ω), for set-up between steps. A member of a driven block
    /// is reset to its block's motion at the end of the next step.
    pub fn set_velocity(&mut self, k: usize, v: Vec3) {
        self.bodies.kin[k][1] = v;
    }

    /// Set derivative `order` (0 position and angle, 1 velocity, 2 acceleration, … up to 5) of
    /// body k's integrator state, for set-up between steps: e.g. starting Gear's predictor from
    /// derivatives consistent with a known force law. Velocity Verlet carries only the first
    /// three and leaves the higher ones at zero.
    pub fn set_derivative(&mut self, k: usize, order: usize, value: Vec3) {
        match order {
            0..=2 => self.bodies.kin[k][order] = value,
            _ => {
                if let Some(h) = self.bodies.higher.get_mut(k) {
                    h[order - 3] = value;
                }
            }
        }
    }

    /// Replace the external loads (e.g. switch the centripetal gravity of a sample preparation
    /// on or off, Sec. 2.4.2); the next step applies the new list.
    pub fn set_loads(&mut self, loads: Vec<BodyLoad>) {
        self.loads = loads;
    }

    /// Change how wall `index` moves, continuously: a wall made strain-controlled moves on from
    /// where it is now at its new velocity (its origin is set so that `origin + v t` is the
    /// current offset); a wall made stress-controlled keeps its position and velocity. Used by
    /// protocols with stages, e.g. a biaxial test after the isotropic compression (Sec. 3.1).
    pub fn set_wall_control(&mut self, index: usize, control: WallControl) {
        let t = self.time();
        let w = &mut self.walls[index];
        w.control = control;
        if let WallControl::Velocity(v) = control {
            w.origin = w.state[0] - v * t;
            w.apply_prescribed(t);
        }
    }

    /// Build the neighbour list at the current positions, as the next step would, so that
    /// measurements of a freshly built world (which read the list) see its contacts. The list
    /// and its contact histories are state: calling this changes nothing that follows except
    /// when a later rebuild happens.
    pub fn refresh_neighbors(&mut self) {
        self.update_neighbors();
    }

    /// Start the clock again at step 0 with the state as it is: strain-controlled walls and
    /// driven blocks take their present positions as their t = 0 positions, so nothing moves.
    /// For a test that starts from a prepared sample, whose strains and prescribed motions
    /// count from the start of the test.
    pub fn reset_clock(&mut self) {
        self.step = 0;
        for w in self.walls.iter_mut() {
            w.origin = w.state[0];
            w.apply_prescribed(0.0);
        }
        for b in self.blocks.iter_mut() {
            for (r, &m) in b.reference.iter_mut().zip(&b.members) {
                let d = self.bodies.kin[m as usize][0];
                *r = (Vec2::new(d.x, d.y), d.z);
            }
            b.state = [0.0; 6];
        }
    }

    /// Translate the whole scene rigidly by `shift`: bodies (with the geometric spring's
    /// reference), driven-block references and walls. For invariance tests, e.g. moving a
    /// periodic packing across its seam; the contacts and their histories do not change.
    pub fn translate(&mut self, shift: Vec2) {
        for d in self.bodies.kin.iter_mut() {
            d[0].x += shift.x;
            d[0].y += shift.y;
        }
        for p in self.bodies.prev_predicted.iter_mut() {
            p.x += shift.x;
            p.y += shift.y;
        }
        for b in self.blocks.iter_mut() {
            for r in b.reference.iter_mut() {
                r.0 += shift;
            }
        }
        for w in self.walls.iter_mut() {
            let ds = w.normal.dot(&shift);
            w.state[0] += ds;
            w.origin += ds;
        }
    }

    /// The optional physics in use.
    pub(crate) fn features(&self) -> Features {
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
    /// members to their blocks' rigid motion at `t_next`; polygons get their world-frame
    /// vertices at the predicted poses, which the contact stages read.
    fn predict(&mut self, stepper: &Stepper, t_next: Real) {
        let polygons = self.family == ShapeFamily::Polygon;
        let f = self.features();
        let geometric_turn = f.geometric && f.rotation;
        let vertices = polygons.then_some(&mut self.scratch.world_vertices);
        let turn = geometric_turn.then_some(&mut self.scratch.turn);
        let (team, isa) = (self.scratch.team.as_deref(), self.scratch.isa);
        self.bodies.predict(stepper, team, isa, vertices, turn);
        for w in self.walls.iter_mut() {
            w.predict(stepper, t_next);
        }
        for b in self.blocks.iter_mut() {
            b.predict(stepper);
        }
        driven::apply_block_kinematics(&self.blocks, &mut self.bodies, t_next);
        if geometric_turn {
            for &m in self.blocks.iter().flat_map(|b| b.members.iter()) {
                let k = m as usize;
                self.scratch.turn[k] =
                    Bodies::turn(self.bodies.kin[k][0], self.bodies.prev_predicted[k]);
            }
        }
        if polygons {
            let members = self.blocks.iter().flat_map(|b| b.members.iter());
            self.bodies.retransform(
                members.map(|&m| m as usize),
                &mut self.scratch.world_vertices,
            );
        }
    }

    /// Stage 2: rebuild the Verlet list if some body moved more than half the skin.
    fn update_neighbors(&mut self) {
        let kin = &self.bodies.kin;
        if !self
            .neighbors
            .moved_out(kin.iter().map(|d| Vec2::new(d[0].x, d[0].y)))
        {
            return;
        }
        self.scratch.positions.clear();
        self.scratch
            .positions
            .extend(self.bodies.kin.iter().map(|d| Vec2::new(d[0].x, d[0].y)));
        self.neighbors.rebuild(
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
        let geometric = self.tangential == TangentialModel::Geometric;
        let team = self.scratch.team.as_deref();
        let isa = self.scratch.isa;
        self.bodies
            .correct(stepper, &self.scratch.force, team, isa, geometric);
        wall::correct_walls(&mut self.walls, stepper, t_next);
        driven::correct_blocks(&mut self.blocks, &self.scratch.force, stepper);
        driven::apply_block_kinematics(&self.blocks, &mut self.bodies, t_next);
        self.step += 1;
    }
}
