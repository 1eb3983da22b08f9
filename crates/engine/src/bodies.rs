//! The particles in structure-of-arrays layout, and the body-wise stages of the step: predictor,
//! corrector and the world-frame vertex transform.

use crate::geometry::contact_polygon_polygon::PolygonPose;
use crate::integrate::Stepper;
use crate::isa::{multiversion, InstructionSet};
use crate::math::{Real, Vec2, Vec3};
use crate::team::Team;
use serde::{Deserialize, Serialize};

/// Bodies in structure-of-arrays layout.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Bodies {
    /// Integrator state per body, derivatives 0..2 of (x, y, θ): position and angle, velocity,
    /// acceleration. Positions are never wrapped. The contact stage reads the first two, so
    /// they are kept apart from the higher derivatives.
    pub(crate) kin: Vec<[Vec3; 3]>,
    /// Derivatives 3..5 of (x, y, θ) per body for Gear's predictor–corrector (Sec. 2.3); empty
    /// under Velocity Verlet, which does not carry them.
    pub(crate) higher: Vec<[Vec3; 3]>,
    /// Mass m = ρ A t (kg).
    pub(crate) mass: Vec<Real>,
    /// Polar moment of inertia I (kg m²).
    pub(crate) inertia: Vec<Real>,
    /// 1/m, or 0 when translation is disabled.
    pub(crate) inv_mass: Vec<Real>,
    /// 1/I, or 0 when rotation is disabled.
    pub(crate) inv_inertia: Vec<Real>,
    /// Halo radius R (polygons) or radius a (discs).
    pub(crate) radius: Vec<Real>,
    /// Area A_p (m²).
    pub(crate) area: Vec<Real>,
    /// c = sqrt(A_p/π), entering l_c = c_i + c_j (Eq. 2.3).
    pub(crate) char_radius: Vec<Real>,
    /// Rigid-group id: 0 for free bodies, b + 1 for members of driven block b.
    pub(crate) group: Vec<u32>,
    /// Offsets into `body_vertices`: body k owns `vertex_start[k]..vertex_start[k+1]`.
    pub(crate) vertex_start: Vec<u32>,
    /// Polygon vertices in body frames (empty for discs).
    pub(crate) body_vertices: Vec<Vec2>,
    /// Predicted (x, y, θ) of the previous step: the geometric spring's reference (Sec. 6.3);
    /// empty under any other spring, which never reads it.
    pub(crate) prev_predicted: Vec<Vec3>,
}

impl Bodies {
    /// Heap bytes of the per-body arrays and of the body-frame vertices.
    pub(crate) fn heap_bytes(&self) -> (usize, usize) {
        use crate::math::vec_bytes;
        let per_body = vec_bytes(&self.kin)
            + vec_bytes(&self.higher)
            + vec_bytes(&self.mass)
            + vec_bytes(&self.inertia)
            + vec_bytes(&self.inv_mass)
            + vec_bytes(&self.inv_inertia)
            + vec_bytes(&self.radius)
            + vec_bytes(&self.area)
            + vec_bytes(&self.char_radius)
            + vec_bytes(&self.group)
            + vec_bytes(&self.vertex_start)
            + vec_bytes(&self.prev_predicted);
        (per_body, vec_bytes(&self.body_vertices))
    }

    /// Give back the arrays' spare capacity: a scene is built body by body, which leaves up to
    /// as much again unused, and the bodies never grow after the build.
    pub(crate) fn shrink_to_fit(&mut self) {
        self.kin.shrink_to_fit();
        self.higher.shrink_to_fit();
        self.mass.shrink_to_fit();
        self.inertia.shrink_to_fit();
        self.inv_mass.shrink_to_fit();
        self.inv_inertia.shrink_to_fit();
        self.radius.shrink_to_fit();
        self.area.shrink_to_fit();
        self.char_radius.shrink_to_fit();
        self.group.shrink_to_fit();
        self.vertex_start.shrink_to_fit();
        self.body_vertices.shrink_to_fit();
        self.prev_predicted.shrink_to_fit();
    }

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

    /// Angle θ of body k (rad): its body frame's turn from the scene's reference orientation.
    #[inline(always)]
    pub fn angle(&self, k: usize) -> Real {
        self.kin[k][0].z
    }

    /// Angular velocity ω of body k (rad/s).
    #[inline(always)]
    pub fn angular_velocity(&self, k: usize) -> Real {
        self.kin[k][1].z
    }

    /// The integrator state of body k: derivatives 0..5 of (x, y, θ), unscaled (Sec. 2.3);
    /// Velocity Verlet carries only the first three, the rest are zero.
    pub fn derivatives(&self, k: usize) -> [Vec3; 6] {
        let [q, v, a] = self.kin[k];
        let [d3, d4, d5] = self.higher.get(k).copied().unwrap_or([Vec3::zeros(); 3]);
        [q, v, a, d3, d4, d5]
    }

    /// Keep the higher derivatives that `integrator` carries: zeros for a Gear state that has
    /// none, nothing for Velocity Verlet.
    pub(crate) fn carry_higher(&mut self, integrator: crate::integrate::Integrator) {
        match integrator {
            crate::integrate::Integrator::Gear5 => {
                self.higher.resize(self.kin.len(), [Vec3::zeros(); 3])
            }
            crate::integrate::Integrator::VelocityVerlet => self.higher = Vec::new(),
        }
    }

    /// Mass m = ρ A t of body k (kg).
    pub fn mass(&self, k: usize) -> Real {
        self.mass[k]
    }

    /// Polar moment of inertia I of body k about its centroid (kg m²).
    pub fn inertia(&self, k: usize) -> Real {
        self.inertia[k]
    }

    /// Halo radius R of polygon k (largest centroid–vertex distance, Sec. 2.5), or radius a of
    /// disc k (m).
    pub fn radius(&self, k: usize) -> Real {
        self.radius[k]
    }

    /// Area A_p of body k (m²).
    pub fn area(&self, k: usize) -> Real {
        self.area[k]
    }

    /// Whether body k is a member of a driven block (its motion is prescribed).
    pub fn is_driven(&self, k: usize) -> bool {
        self.group[k] != 0
    }

    /// Body-frame vertices of body k (empty for discs).
    pub fn vertices(&self, k: usize) -> &[Vec2] {
        &self.body_vertices[self.vertex_start[k] as usize..self.vertex_start[k + 1] as usize]
    }

    /// Body k as the polygon contact kernel sees it, with its world vertices taken from
    /// `world_vertices` (all bodies, laid out like `body_vertices`).
    #[inline(always)]
    pub(crate) fn pose<'a>(&self, k: usize, world_vertices: &'a [Vec2]) -> PolygonPose<'a> {
        PolygonPose {
            vertices: &world_vertices
                [self.vertex_start[k] as usize..self.vertex_start[k + 1] as usize],
            centroid: self.position(k),
            area: self.area[k],
        }
    }

    /// Predictor stage (Eq. 2.10) for every body, on `team` when it is given and the scene is
    /// large enough to pay for it ([`par_chunk`]); each body is independent, so the result is
    /// the same bits either way. With `vertices` (polygons), each body's world-frame vertices
    /// are computed right after its prediction ([`transform_vertices`]), while its position is
    /// still in cache, instead of in a pass of their own; with `turn`, likewise the (cos, sin)
    /// of its predicted turn since the previous step, which the geometric spring reads
    /// ([`Self::turn`]).
    pub(crate) fn predict(
        &mut self,
        stepper: &Stepper,
        team: Option<&Team>,
        isa: InstructionSet,
        vertices: Option<&mut Vec<Vec2>>,
        turn: Option<&mut Vec<(Real, Real)>>,
    ) {
        let n = self.len();
        // Every vertex and turn is written below, so the previous step's values need not be
        // cleared.
        let mut no_vertices = Vec::new();
        let (out, with_vertices) = match vertices {
            Some(out) => {
                out.resize(self.body_vertices.len(), Vec2::zeros());
                (out, true)
            }
            None => (&mut no_vertices, false),
        };
        let mut no_turn = Vec::new();
        let (turns, with_turn) = match turn {
            Some(t) => {
                t.resize(n, (1.0, 0.0));
                (t, true)
            }
            None => (&mut no_turn, false),
        };
        let ctx = PredictContext {
            stepper,
            start: &self.vertex_start,
            local: &self.body_vertices,
            prev: &self.prev_predicted,
            with_vertices,
        };
        let gear = !self.higher.is_empty();
        let Some((team, chunk)) = par_chunk(team, n) else {
            let run = BodyRun {
                k0: 0,
                kin: &mut self.kin,
                higher: &mut self.higher,
                vertices: out,
                turn: turns,
            };
            return predict_run(isa, &ctx, run);
        };
        let mut items = Vec::with_capacity(n.div_ceil(chunk));
        let mut rest = out.as_mut_slice();
        let mut rest_turn = turns.as_mut_slice();
        let mut rest_high = self.higher.as_mut_slice();
        let start = &self.vertex_start;
        for (c, ds) in self.kin.chunks_mut(chunk).enumerate() {
            let (k0, k1) = (c * chunk, c * chunk + ds.len());
            let along = if with_vertices {
                (start[k1] - start[k0]) as usize
            } else {
                0
            };
            let (part, tail) = std::mem::take(&mut rest).split_at_mut(along);
            rest = tail;
            let (t, tail) =
                std::mem::take(&mut rest_turn).split_at_mut(if with_turn { ds.len() } else { 0 });
            rest_turn = tail;
            let (hs, tail) =
                std::mem::take(&mut rest_high).split_at_mut(if gear { ds.len() } else { 0 });
            rest_high = tail;
            items.push(BodyRun {
                k0,
                kin: ds,
                higher: hs,
                vertices: part,
                turn: t,
            });
        }
        team.for_each(items, || (), |_, run| predict_run(isa, &ctx, run));
    }

    /// (cos, sin) of the turn from the previous step's prediction `prev` to the pose `pose`.
    #[inline(always)]
    pub(crate) fn turn(pose: Vec3, prev: Vec3) -> (Real, Real) {
        let (s, c) = (pose.z - prev.z).sin_cos();
        (c, s)
    }

    /// Recompute the world-frame vertices of the bodies `ks` in `out` (laid out like
    /// `body_vertices`), after their positions were set outside the predictor.
    pub(crate) fn retransform(&self, ks: impl IntoIterator<Item = usize>, out: &mut [Vec2]) {
        for k in ks {
            let range = self.vertex_start[k] as usize..self.vertex_start[k + 1] as usize;
            world_vertices(
                self.kin[k][0],
                &self.body_vertices[range.clone()],
                &mut out[range],
            );
        }
    }

    /// Corrector stage (Eqs. 2.11–2.12) for every body with the total force and torque `force`
    /// evaluated at the prediction; with `record`, first records the prediction as the next
    /// step's geometric spring reference (Sec. 6.3), which nothing else reads. A body with
    /// translation or rotation disabled has 1/m or 1/I zero, so its acceleration is 0 there.
    /// Body-wise on `team` like [`Self::predict`].
    pub(crate) fn correct(
        &mut self,
        stepper: &Stepper,
        force: &[Vec3],
        team: Option<&Team>,
        isa: InstructionSet,
        record: bool,
    ) {
        let n = self.len();
        let gear = !self.higher.is_empty();
        let ctx = CorrectContext {
            stepper,
            force: &force[..n],
            inv_mass: &self.inv_mass,
            inv_inertia: &self.inv_inertia,
        };
        let Some((team, chunk)) = par_chunk(team, n) else {
            let prev: &mut [Vec3] = if record {
                &mut self.prev_predicted
            } else {
                &mut []
            };
            let run = (0, &mut self.kin[..], &mut self.higher[..], prev);
            return correct_run(isa, &ctx, run);
        };
        let mut items = Vec::with_capacity(n.div_ceil(chunk));
        let (mut rest_high, mut rest_prev) = (
            self.higher.as_mut_slice(),
            self.prev_predicted.as_mut_slice(),
        );
        for (c, ds) in self.kin.chunks_mut(chunk).enumerate() {
            let (hs, tail) =
                std::mem::take(&mut rest_high).split_at_mut(if gear { ds.len() } else { 0 });
            rest_high = tail;
            let (ps, tail) =
                std::mem::take(&mut rest_prev).split_at_mut(if record { ds.len() } else { 0 });
            rest_prev = tail;
            items.push((c * chunk, ds, hs, ps));
        }
        team.for_each(items, || (), |_, run| correct_run(isa, &ctx, run));
    }
}

/// A run of consecutive bodies from `k0` for the predictor: their states, their higher
/// derivatives (empty under Velocity Verlet), their world-frame vertices (empty unless they
/// are wanted) and their turns (empty unless wanted).
struct BodyRun<'a> {
    k0: usize,
    kin: &'a mut [[Vec3; 3]],
    higher: &'a mut [[Vec3; 3]],
    vertices: &'a mut [Vec2],
    turn: &'a mut [(Real, Real)],
}

/// What the predictor reads besides a run's own slices.
struct PredictContext<'a> {
    stepper: &'a Stepper,
    start: &'a [u32],
    local: &'a [Vec2],
    prev: &'a [Vec3],
    with_vertices: bool,
}

multiversion! {
    /// The predictor over one run of bodies, in the instruction set `isa`.
    fn predict_run(ctx: &PredictContext, run: BodyRun<'_>) {
        let (start, local) = (ctx.start, ctx.local);
        let base = if ctx.with_vertices {
            start[run.k0] as usize
        } else {
            0
        };
        for (c, d) in run.kin.iter_mut().enumerate() {
            let k = run.k0 + c;
            let h = run.higher.get_mut(c).map_or(&mut [][..], |h| &mut h[..]);
            ctx.stepper.predict_parts(d, h);
            if ctx.with_vertices {
                let range = start[k] as usize..start[k + 1] as usize;
                let part = &mut run.vertices[range.start - base..range.end - base];
                world_vertices(d[0], &local[range], part);
            }
            if let Some(t) = run.turn.get_mut(c) {
                *t = Bodies::turn(d[0], ctx.prev[k]);
            }
        }
    }
}

/// What the corrector reads besides a run's own slices.
struct CorrectContext<'a> {
    stepper: &'a Stepper,
    force: &'a [Vec3],
    inv_mass: &'a [Real],
    inv_inertia: &'a [Real],
}

/// A run of consecutive bodies from its first index for the corrector: states, higher
/// derivatives (empty under Velocity Verlet), and the geometric spring's references (empty
/// unless recorded).
type CorrectRun<'a> = (
    usize,
    &'a mut [[Vec3; 3]],
    &'a mut [[Vec3; 3]],
    &'a mut [Vec3],
);

multiversion! {
    /// The corrector over one run of bodies, in the instruction set `isa`.
    fn correct_run(ctx: &CorrectContext, run: CorrectRun<'_>) {
        let (k0, kin, higher, prev) = run;
        let n = kin.len();
        let (force, im, ii) = (
            &ctx.force[k0..k0 + n],
            &ctx.inv_mass[k0..k0 + n],
            &ctx.inv_inertia[k0..k0 + n],
        );
        for (c, d) in kin.iter_mut().enumerate() {
            if let Some(p) = prev.get_mut(c) {
                *p = d[0];
            }
            let h = higher.get_mut(c).map_or(&mut [][..], |h| &mut h[..]);
            let f = force[c];
            let a = Vec3::new(f.x * im[c], f.y * im[c], f.z * ii[c]);
            ctx.stepper.correct_parts(d, h, a);
        }
    }
}

/// Fewest bodies for which a body-wise stage runs on the team: below it, handing the stage to
/// the team costs more than the stage (a Gear predictor or corrector takes some 20 ns per body).
pub(crate) const PAR_MIN_BODIES: usize = 256;

/// The team and the chunk length for a body-wise stage over `n` items, or `None` to run it on
/// the calling thread: without a team, or with fewer than [`PAR_MIN_BODIES`] items. A few
/// chunks per thread balance the load without many items.
pub(crate) fn par_chunk(team: Option<&Team>, n: usize) -> Option<(&Team, usize)> {
    let team = team.filter(|_| n >= PAR_MIN_BODIES)?;
    Some((team, n.div_ceil(4 * team.threads()).max(1)))
}

/// The world-frame vertices `out` of a polygon at pose `q` = (x, y, θ) with body-frame
/// vertices `local`: the one formula every transform of the step uses, so they agree bitwise.
#[inline(always)]
fn world_vertices(q: Vec3, local: &[Vec2], out: &mut [Vec2]) {
    let (s, c) = q.z.sin_cos();
    let r = Vec2::new(q.x, q.y);
    for (o, v) in out.iter_mut().zip(local) {
        *o = r + crate::math::rotate(*v, c, s);
    }
}

/// World-frame vertices of every polygon, in body order (the layout of `vertex_start`).
pub(crate) fn transform_vertices(b: &Bodies, out: &mut Vec<Vec2>) {
    out.clear();
    out.resize(b.body_vertices.len(), Vec2::zeros());
    b.retransform(0..b.len(), out);
}

/// [`transform_vertices`] on `team` (when given and the scene is large enough): chunks of bodies
/// each write their own vertex range, with the same arithmetic, so the output is the same bits.
pub(crate) fn transform_vertices_on(b: &Bodies, out: &mut Vec<Vec2>, team: Option<&Team>) {
    let Some((team, chunk)) = par_chunk(team, b.len()) else {
        return transform_vertices(b, out);
    };
    // Every vertex is written below, so the previous step's values need not be cleared.
    out.resize(b.body_vertices.len(), Vec2::zeros());
    let mut parts = Vec::with_capacity(b.len().div_ceil(chunk));
    let mut rest = out.as_mut_slice();
    for k0 in (0..b.len()).step_by(chunk) {
        let k1 = (k0 + chunk).min(b.len());
        let len = (b.vertex_start[k1] - b.vertex_start[k0]) as usize;
        let (part, tail) = std::mem::take(&mut rest).split_at_mut(len);
        parts.push((k0..k1, part));
        rest = tail;
    }
    team.for_each(
        parts,
        || (),
        |_, (bodies, part)| {
            let base = b.vertex_start[bodies.start] as usize;
            for k in bodies {
                let range = b.vertex_start[k] as usize..b.vertex_start[k + 1] as usize;
                let local = &b.body_vertices[range.clone()];
                world_vertices(
                    b.kin[k][0],
                    local,
                    &mut part[range.start - base..range.end - base],
                );
            }
        },
    );
}
