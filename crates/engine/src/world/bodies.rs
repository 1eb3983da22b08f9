//! The particles in structure-of-arrays layout, and the body-wise stages of the step: predictor,
//! corrector and the world-frame vertex transform.

use crate::geometry::contact_polygon_polygon::PolygonPose;
use crate::integrate::Stepper;
use crate::math::{Real, Vec2, Vec3};
use crate::team::Team;
use serde::{Deserialize, Serialize};

/// Bodies in structure-of-arrays layout.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Bodies {
    /// Integrator state per body: derivatives 0..5 of (x, y, θ); positions are never wrapped.
    pub(crate) kin: Vec<[Vec3; 6]>,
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
    /// Predicted (x, y, θ) of the previous step: the geometric spring's reference (Sec. 6.3).
    pub(crate) prev_predicted: Vec<Vec3>,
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
    /// Velocity Verlet carries only the first three, the rest stay zero.
    pub fn derivatives(&self, k: usize) -> &[Vec3; 6] {
        &self.kin[k]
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
        let (start, local, prev) = (
            &self.vertex_start,
            &self.body_vertices,
            &self.prev_predicted,
        );
        let body = |d: &mut [Vec3; 6], k: usize, part: &mut [Vec2], turn: &mut [(Real, Real)]| {
            stepper.predict(d);
            if with_vertices {
                let range = start[k] as usize..start[k + 1] as usize;
                world_vertices(d[0], &local[range], part);
            }
            if let Some(t) = turn.first_mut() {
                *t = Self::turn(d[0], prev[k]);
            }
        };
        let Some((team, chunk)) = par_chunk(team, n) else {
            for (k, d) in self.kin.iter_mut().enumerate() {
                let part = if with_vertices {
                    &mut out[start[k] as usize..start[k + 1] as usize]
                } else {
                    &mut []
                };
                let t = if with_turn {
                    &mut turns[k..k + 1]
                } else {
                    &mut []
                };
                body(d, k, part, t);
            }
            return;
        };
        let mut items = Vec::with_capacity(n.div_ceil(chunk));
        let mut rest = out.as_mut_slice();
        let mut rest_turn = turns.as_mut_slice();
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
            items.push((k0, ds, part, t));
        }
        team.for_each(
            items,
            || (),
            |_, (k0, ds, part, t)| {
                let base = if with_vertices { start[k0] as usize } else { 0 };
                for (c, (d, k)) in ds.iter_mut().zip(k0..).enumerate() {
                    let range = if with_vertices {
                        start[k] as usize - base..start[k + 1] as usize - base
                    } else {
                        0..0
                    };
                    let turn = if with_turn { &mut t[c..c + 1] } else { &mut [] };
                    body(d, k, &mut part[range], turn);
                }
            },
        );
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
    /// evaluated at the prediction; first records the prediction as the next step's geometric
    /// spring reference (Sec. 6.3). A body with translation or rotation disabled has 1/m or 1/I
    /// zero, so its acceleration is 0 there. Body-wise on `team` like [`Self::predict`].
    pub(crate) fn correct(&mut self, stepper: &Stepper, force: &[Vec3], team: Option<&Team>) {
        let n = self.len();
        let body = |kin: &mut [Vec3; 6], prev: &mut Vec3, f: Vec3, im: Real, ii: Real| {
            *prev = kin[0];
            stepper.correct(kin, Vec3::new(f.x * im, f.y * im, f.z * ii));
        };
        match par_chunk(team, n) {
            Some((team, chunk)) => team.for_each(
                self.kin
                    .chunks_mut(chunk)
                    .zip(self.prev_predicted.chunks_mut(chunk))
                    .zip(force[..n].chunks(chunk))
                    .zip(self.inv_mass.chunks(chunk))
                    .zip(self.inv_inertia.chunks(chunk))
                    .collect(),
                || (),
                |_, ((((kin, prev), f), im), ii)| {
                    for k in 0..kin.len() {
                        body(&mut kin[k], &mut prev[k], f[k], im[k], ii[k]);
                    }
                },
            ),
            None => {
                for (k, &f) in force.iter().enumerate().take(n) {
                    body(
                        &mut self.kin[k],
                        &mut self.prev_predicted[k],
                        f,
                        self.inv_mass[k],
                        self.inv_inertia[k],
                    );
                }
            }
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
