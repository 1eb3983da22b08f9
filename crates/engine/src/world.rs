//! The simulation state and the step, which reads as the thesis's algorithm:
//! predict → neighbours → contact geometry → contact forces → boundaries → correct.
//!
//! Everything a continuation reads is in [`World`] and serialisable; the `scratch` part is
//! rebuilt from it at every step, so a deserialised world continues bitwise identically.

use crate::boundary::{BlockVertical, DrivenBlock, Periodic, Wall, WallControl, WallLength};
use crate::contact::law::{normal_force, pair_force, reduced_mass};
use crate::contact::{Material, TangentialModel};
use crate::geometry::clip::ClipBuffer;
use crate::geometry::contact_disc_disc::disc_disc;
use crate::geometry::contact_disc_wall::disc_wall;
use crate::geometry::contact_polygon_polygon::{polygon_polygon, PolygonPose};
use crate::geometry::contact_polygon_wall::for_each_penetrating_vertex;
use crate::geometry::ContactGeometry;
use crate::integrate::{Integrator, Stepper};
use crate::math::{cross, cross_scalar, Real, Vec2};
use crate::neighbor::{NeighborList, Pair};
use crate::shape::ShapeFamily;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// (x, y, θ) of a body, or (f_x, f_y, τ).
pub type Vec3 = nalgebra::Vector3<Real>;

/// Bodies in structure-of-arrays layout.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Bodies {
    /// Integrator state per body: derivatives 0..5 of (x, y, θ); positions are never wrapped.
    pub kin: Vec<[Vec3; 6]>,
    /// Mass m = ρ A t (kg).
    pub mass: Vec<Real>,
    /// Polar moment of inertia I (kg m²).
    pub inertia: Vec<Real>,
    /// 1/m, or 0 when translation is disabled.
    pub inv_mass: Vec<Real>,
    /// 1/I, or 0 when rotation is disabled.
    pub inv_inertia: Vec<Real>,
    /// Halo radius R (polygons) or radius a (discs).
    pub radius: Vec<Real>,
    /// Area A_p (m²).
    pub area: Vec<Real>,
    /// c = sqrt(A_p/π), entering l_c = c_i + c_j (Eq. 2.3).
    pub char_radius: Vec<Real>,
    /// Rigid-group id: 0 for free bodies, b + 1 for members of driven block b.
    pub group: Vec<u32>,
    /// Offsets into `body_vertices`: body k owns `vertex_start[k]..vertex_start[k+1]`.
    pub vertex_start: Vec<u32>,
    /// Polygon vertices in body frames (empty for discs).
    pub body_vertices: Vec<Vec2>,
    /// Predicted (x, y, θ) of the previous step: the geometric spring's reference (Sec. 6.3).
    pub prev_predicted: Vec<Vec3>,
}

impl Bodies {
    /// Number of bodies.
    pub fn len(&self) -> usize {
        self.kin.len()
    }

    /// Whether there are no bodies.
    pub fn is_empty(&self) -> bool {
        self.kin.is_empty()
    }

    /// Position of body k.
    #[inline(always)]
    pub fn position(&self, k: usize) -> Vec2 {
        Vec2::new(self.kin[k][0].x, self.kin[k][0].y)
    }

    /// Velocity of body k.
    #[inline(always)]
    pub fn velocity(&self, k: usize) -> Vec2 {
        Vec2::new(self.kin[k][1].x, self.kin[k][1].y)
    }

    /// Body-frame vertices of body k.
    pub fn vertices(&self, k: usize) -> &[Vec2] {
        &self.body_vertices[self.vertex_start[k] as usize..self.vertex_start[k + 1] as usize]
    }

    /// Body k as the polygon contact kernel sees it, with its world vertices taken from
    /// `world_vertices` (all bodies, laid out like `body_vertices`).
    #[inline(always)]
    pub fn pose<'a>(&self, k: usize, world_vertices: &'a [Vec2]) -> PolygonPose<'a> {
        PolygonPose {
            vertices: &world_vertices
                [self.vertex_start[k] as usize..self.vertex_start[k + 1] as usize],
            centroid: self.position(k),
            area: self.area[k],
        }
    }
}

/// A constant external load on one body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadKind {
    /// A force of fixed direction at the centroid (N).
    Force(Vec2),
    /// A force of fixed magnitude always pointing at `center` (the rotation-on loading of the
    /// two-particle test, SPEC §10).
    Central {
        /// Attracting point.
        center: Vec2,
        /// Force magnitude (N).
        magnitude: Real,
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
        w.apply_block_kinematics(0.0);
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
        let n = self.bodies.len();
        self.scratch.force.clear();
        self.scratch.force.resize(n, Vec3::zeros());

        // 1. predict
        for d in self.bodies.kin.iter_mut() {
            stepper.predict(d);
        }
        let t_next = (self.step + 1) as Real * self.dt;
        for w in self.walls.iter_mut() {
            stepper.predict(&mut w.state);
            w.apply_prescribed(t_next);
        }
        for b in self.blocks.iter_mut() {
            stepper.predict(&mut b.state);
            if b.vertical == BlockVertical::Fixed {
                b.state = [0.0; 6];
            }
        }
        self.apply_block_kinematics(t_next);
        lap(|t| &mut t.integration, &mut times);

        // 2. neighbours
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
        lap(|t| &mut t.neighbors, &mut times);

        // 3–4. contact geometry and forces
        self.contact_forces();
        lap(|t| &mut t.contacts, &mut times);

        // 5. boundaries and external loads
        self.wall_forces();
        self.external_forces();
        lap(|t| &mut t.boundaries, &mut times);

        // 6. correct
        for k in 0..n {
            self.bodies.prev_predicted[k] = self.bodies.kin[k][0];
            let f = self.scratch.force[k];
            let a = Vec3::new(
                f.x * self.bodies.inv_mass[k],
                f.y * self.bodies.inv_mass[k],
                f.z * self.bodies.inv_inertia[k],
            );
            stepper.correct(&mut self.bodies.kin[k], a);
        }
        self.correct_walls(&stepper);
        self.correct_blocks(&stepper);
        self.apply_block_kinematics(t_next);
        self.step += 1;
        lap(|t| &mut t.integration, &mut times);
    }

    /// Run only the contact-geometry stage at the current positions and count overlapping pairs
    /// of the Verlet list (no forces, no state change). Benchmarks time it to split the contact
    /// stage into geometry and force parts.
    pub fn geometry_pass(&mut self) -> usize {
        let mut verts = std::mem::take(&mut self.scratch.world_vertices);
        let mut clip = std::mem::take(&mut self.scratch.clip);
        transform_vertices(&self.bodies, &mut verts);
        let count = self
            .neighbors
            .pairs
            .iter()
            .filter(|p| self.pair_geometry(p, &verts, &mut clip).is_some())
            .count();
        self.scratch.world_vertices = verts;
        self.scratch.clip = clip;
        count
    }

    /// Geometry of one listed pair at the current positions, oriented like its history, with the
    /// elastic overlap measure δ (A/l_c for polygons). `vertices` are all world-frame vertices in
    /// body order ([`transform_vertices`]; empty for discs).
    pub fn pair_geometry(
        &self,
        p: &Pair,
        vertices: &[Vec2],
        buf: &mut ClipBuffer,
    ) -> Option<(ContactGeometry, Real)> {
        let b = &self.bodies;
        let (i, j) = (p.i as usize, p.j as usize);
        let ri = b.position(i);
        let rj = b.position(j) + p.shift;
        match self.family {
            ShapeFamily::Polygon => {
                let rsum = b.radius[i] + b.radius[j];
                if (rj - ri).norm_squared() >= rsum * rsum {
                    return None;
                }
                let reference = if p.hist.touching {
                    p.hist.normal
                } else {
                    Vec2::zeros()
                };
                let g = polygon_polygon(
                    b.pose(i, vertices),
                    b.pose(j, vertices),
                    p.shift,
                    reference,
                    buf,
                )?;
                Some((g, g.overlap / (b.char_radius[i] + b.char_radius[j])))
            }
            ShapeFamily::Disc => {
                disc_disc(ri, b.radius[i], rj, b.radius[j]).map(|g| (g, g.overlap))
            }
        }
    }

    fn apply_block_kinematics(&mut self, t: Real) {
        for b in &self.blocks {
            let dx = b.displacement(t);
            for (m, &(r0, th0)) in b.members.iter().zip(&b.reference) {
                let d = &mut self.bodies.kin[*m as usize];
                *d = [Vec3::zeros(); 6];
                d[0] = Vec3::new(r0.x + dx, r0.y + b.state[0], th0);
                d[1] = Vec3::new(b.vx, b.state[1], 0.0);
            }
        }
    }

    fn update_world_vertices(&mut self) {
        transform_vertices(&self.bodies, &mut self.scratch.world_vertices);
    }

    fn contact_forces(&mut self) {
        let f = self.features();
        if f.geometric && f.rotation {
            let b = &self.bodies;
            self.scratch.turn.clear();
            self.scratch
                .turn
                .extend(b.kin.iter().zip(&b.prev_predicted).map(|(q, p)| {
                    let (s, c) = (q[0].z - p.z).sin_cos();
                    (c, s)
                }));
        }
        macro_rules! dispatch {
            ($poly:literal) => {
                match (f.periodic, f.rotation, f.friction, f.geometric) {
                    (false, false, false, _) => {
                        self.pair_kernel::<false, false, false, false, $poly>()
                    }
                    (false, false, true, false) => {
                        self.pair_kernel::<false, false, true, false, $poly>()
                    }
                    (false, false, true, true) => {
                        self.pair_kernel::<false, false, true, true, $poly>()
                    }
                    (false, true, false, _) => {
                        self.pair_kernel::<false, true, false, false, $poly>()
                    }
                    (false, true, true, false) => {
                        self.pair_kernel::<false, true, true, false, $poly>()
                    }
                    (false, true, true, true) => {
                        self.pair_kernel::<false, true, true, true, $poly>()
                    }
                    (true, false, false, _) => {
                        self.pair_kernel::<true, false, false, false, $poly>()
                    }
                    (true, false, true, false) => {
                        self.pair_kernel::<true, false, true, false, $poly>()
                    }
                    (true, false, true, true) => {
                        self.pair_kernel::<true, false, true, true, $poly>()
                    }
                    (true, true, false, _) => self.pair_kernel::<true, true, false, false, $poly>(),
                    (true, true, true, false) => {
                        self.pair_kernel::<true, true, true, false, $poly>()
                    }
                    (true, true, true, true) => self.pair_kernel::<true, true, true, true, $poly>(),
                }
            };
        }
        match self.family {
            ShapeFamily::Polygon => {
                self.update_world_vertices();
                dispatch!(true)
            }
            ShapeFamily::Disc => dispatch!(false),
        }
    }

    /// The contact loop over the Verlet list, monomorphised over the scene's features and shape
    /// family (`POLY`): geometry, then the law, then accumulation into `scratch.force`.
    fn pair_kernel<
        const PERIODIC: bool,
        const ROT: bool,
        const FRICTION: bool,
        const GEOM: bool,
        const POLY: bool,
    >(
        &mut self,
    ) {
        let b = &self.bodies;
        let wv = &self.scratch.world_vertices;
        let force = &mut self.scratch.force;
        let clip = &mut self.scratch.clip;
        let ctx = PairContext {
            bodies: b,
            material: self.material,
            dt: self.dt,
            turn: &self.scratch.turn,
        };
        let kn = self.material.kn;
        for p in self.neighbors.pairs.iter_mut() {
            let (i, j) = (p.i as usize, p.j as usize);
            let shift = if PERIODIC { p.shift } else { Vec2::zeros() };
            let ri = b.position(i);
            let rj = b.position(j) + shift;
            let contact = if POLY {
                let rsum = b.radius[i] + b.radius[j];
                if (rj - ri).norm_squared() < rsum * rsum {
                    let reference = if p.hist.touching {
                        p.hist.normal
                    } else {
                        Vec2::zeros()
                    };
                    polygon_polygon(b.pose(i, wv), b.pose(j, wv), shift, reference, clip)
                        .map(|g| (g, kn * g.overlap / (b.char_radius[i] + b.char_radius[j])))
                } else {
                    None
                }
            } else {
                disc_disc(ri, b.radius[i], rj, b.radius[j]).map(|g| (g, kn * g.overlap))
            };
            let Some((g, f_el)) = contact else {
                p.hist = Default::default();
                continue;
            };
            apply_pair::<ROT, FRICTION, GEOM>(&ctx, force, i, j, ri, rj, &g, f_el, &mut p.hist);
        }
    }

    fn wall_forces(&mut self) {
        if self.walls.is_empty() {
            return;
        }
        let b = &self.bodies;
        let wv = &self.scratch.world_vertices;
        let force = &mut self.scratch.force;
        let mat = self.material;
        let kn = self.material.kn;
        for w in self.walls.iter_mut() {
            let (n, s, vw) = (w.normal, w.state[0], w.state[1]);
            let mut load = 0.0;
            for k in 0..b.len() {
                let r = b.position(k);
                if n.dot(&r) - s >= b.radius[k] {
                    continue;
                }
                let v = b.velocity(k);
                let omega = b.kin[k][1].z;
                let mut push = |arm: Vec2, delta: Real| {
                    let vn = -((v + cross_scalar(omega, arm)).dot(&n) - vw);
                    let fmag = -normal_force(&mat, kn * delta, b.mass[k], vn);
                    let f = n * fmag;
                    force[k] += Vec3::new(f.x, f.y, cross(arm, f));
                    load += fmag;
                };
                match self.family {
                    ShapeFamily::Polygon => {
                        let verts = &wv[b.vertex_start[k] as usize..b.vertex_start[k + 1] as usize];
                        for_each_penetrating_vertex(verts, n, s, |m, delta| {
                            push(verts[m] - r, delta)
                        });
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

    fn external_forces(&mut self) {
        let b = &self.bodies;
        let force = &mut self.scratch.force;
        let nu_b = self.material.nu_b;
        if nu_b > 0.0 {
            for (k, f) in force.iter_mut().enumerate() {
                if b.group[k] != 0 {
                    continue; // driven-block members follow their block, undamped
                }
                let d1 = b.kin[k][1];
                *f -= Vec3::new(b.mass[k] * d1.x, b.mass[k] * d1.y, b.inertia[k] * d1.z) * nu_b;
            }
        }
        for l in &self.loads {
            let k = l.body as usize;
            let f = match l.kind {
                LoadKind::Force(f) => f,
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

    fn correct_walls(&mut self, stepper: &Stepper) {
        for idx in 0..self.walls.len() {
            let a = match self.walls[idx].control {
                WallControl::Velocity(_) => 0.0,
                WallControl::Stress {
                    pressure,
                    mass,
                    length,
                } => {
                    let len = match length {
                        WallLength::Fixed(l) => l,
                        WallLength::Between(p, q) => {
                            crate::boundary::wall::separation(&self.walls[p], &self.walls[q])
                        }
                    };
                    (pressure * len - self.walls[idx].load) / mass
                }
            };
            let t = (self.step + 1) as Real * self.dt;
            let w = &mut self.walls[idx];
            stepper.correct(&mut w.state, a);
            w.apply_prescribed(t);
        }
    }

    fn correct_blocks(&mut self, stepper: &Stepper) {
        for b in self.blocks.iter_mut() {
            let mut f = Vec2::zeros();
            for &m in &b.members {
                let fm = self.scratch.force[m as usize];
                f += Vec2::new(fm.x, fm.y);
            }
            b.force = f;
            match b.vertical {
                BlockVertical::Fixed => b.state = [0.0; 6],
                BlockVertical::Load { force_y, mass } => {
                    stepper.correct(&mut b.state, (force_y + f.y) / mass)
                }
            }
        }
    }
}

/// World-frame vertices of every polygon, in body order (the layout of `vertex_start`).
pub fn transform_vertices(b: &Bodies, out: &mut Vec<Vec2>) {
    out.clear();
    out.reserve(b.body_vertices.len());
    for k in 0..b.len() {
        let d = b.kin[k][0];
        let (s, c) = d.z.sin_cos();
        let r = Vec2::new(d.x, d.y);
        out.extend(
            b.vertices(k)
                .iter()
                .map(|v| r + crate::math::rotate(*v, c, s)),
        );
    }
}

/// What the pair kernels read besides the pair itself.
struct PairContext<'a> {
    bodies: &'a Bodies,
    material: Material,
    dt: Real,
    /// (cos, sin) of each body's predicted turn since the previous step (geometric spring only).
    turn: &'a [(Real, Real)],
}

/// Relative velocity, spring increment, law and accumulation for one touching pair; `rj`
/// includes the periodic image shift.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn apply_pair<const ROT: bool, const FRICTION: bool, const GEOM: bool>(
    ctx: &PairContext,
    force: &mut [Vec3],
    i: usize,
    j: usize,
    ri: Vec2,
    rj: Vec2,
    g: &ContactGeometry,
    f_el: Real,
    hist: &mut crate::contact::ContactHistory,
) {
    let (b, mat) = (ctx.bodies, &ctx.material);
    let li = g.branch_i;
    let lj = li + ri - rj;
    let (di, dj) = (b.kin[i][1], b.kin[j][1]);
    let mut vc = Vec2::new(di.x - dj.x, di.y - dj.y);
    if ROT {
        vc += cross_scalar(di.z, li) - cross_scalar(dj.z, lj);
    }
    let dxi = if !FRICTION {
        0.0
    } else if GEOM {
        let (pi, pj) = (b.prev_predicted[i], b.prev_predicted[j]);
        let (qi, qj) = (b.kin[i][0], b.kin[j][0]);
        let mut disp = Vec2::new(qi.x - pi.x - (qj.x - pj.x), qi.y - pi.y - (qj.y - pj.y));
        if ROT {
            disp += rotation_chord(ctx.turn[i], li) - rotation_chord(ctx.turn[j], lj);
        }
        disp.dot(&g.tangent)
    } else {
        vc.dot(&g.tangent) * ctx.dt
    };
    let m_r = reduced_mass(b.inv_mass[i], b.inv_mass[j], b.mass[i], b.mass[j]);
    let f = pair_force::<FRICTION>(mat, f_el, m_r, g, vc, dxi, hist);
    force[i] += Vec3::new(f.x, f.y, cross(li, f));
    force[j] -= Vec3::new(f.x, f.y, cross(lj, f));
}

/// Displacement of a material point now at branch `l` caused by turning the body by Δθ, given
/// as (cos Δθ, sin Δθ): l − R(−Δθ) l.
#[inline(always)]
fn rotation_chord((c, s): (Real, Real), l: Vec2) -> Vec2 {
    l - crate::math::rotate(l, c, -s)
}
