//! Contact stages of the step (steps 3–4 of the thesis's algorithm): the geometry of
//! every listed pair and its force, in the pair kernel monomorphised over the scene's
//! [`Features`](super::Features) and shape family.

use super::{Bodies, World};
use crate::contact::law::{pair_force, reduced_mass};
use crate::contact::tangential::geometric_increment;
use crate::contact::{ContactHistory, Material};
use crate::geometry::clip::ClipBuffer;
use crate::geometry::contact_disc_disc::disc_disc;
use crate::geometry::contact_polygon_polygon::polygon_polygon_hinted;
use crate::geometry::ContactGeometry;
use crate::math::{cross, cross_scalar, Real, Vec2, Vec3};
use crate::neighbor::Pair;
use crate::shape::ShapeFamily;

use super::bodies::{par_chunk, transform_vertices_on};
use crate::team::Team;
use std::sync::atomic::{AtomicU64, Ordering};

impl World {
    /// Run only the contact-geometry stage at the current positions and count overlapping pairs
    /// of the Verlet list (no forces, no state change), on the contact stage's threads.
    /// Benchmarks time it to split the contact stage into geometry and force parts.
    pub fn geometry_pass(&mut self) -> usize {
        let mut verts = std::mem::take(&mut self.scratch.world_vertices);
        let mut clip = std::mem::take(&mut self.scratch.clip);
        let team = self.scratch.team.clone();
        transform_vertices_on(&self.bodies, &mut verts, team.as_deref());
        let pairs = &self.neighbors.pairs;
        let count = match team {
            None => pairs
                .iter()
                .filter(|p| self.pair_geometry(p, &verts, &mut clip).is_some())
                .count(),
            Some(team) => {
                let chunk = pair_chunk(pairs.len(), &team);
                let mut counts = vec![0; pairs.len().div_ceil(chunk)];
                team.for_each(
                    pairs.chunks(chunk).zip(counts.iter_mut()).collect(),
                    ClipBuffer::default,
                    |clip, (ps, count)| {
                        *count = ps
                            .iter()
                            .filter(|p| self.pair_geometry(p, &verts, clip).is_some())
                            .count();
                    },
                );
                counts.iter().sum()
            }
        };
        self.scratch.world_vertices = verts;
        self.scratch.clip = clip;
        count
    }

    /// Geometry of one listed pair at the current positions, oriented like its history, with the
    /// elastic overlap measure δ (A/l_c for polygons). `vertices` are all world-frame vertices in
    /// body order ([`transform_vertices`](super::bodies::transform_vertices); empty for discs).
    pub(crate) fn pair_geometry(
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
                let mut hint = p.hist.separating;
                let mut crossings = p.hist.crossings;
                let g = polygon_polygon_hinted(
                    b.pose(i, vertices),
                    b.pose(j, vertices),
                    p.shift,
                    reference,
                    &mut hint,
                    &mut crossings,
                    buf,
                )?;
                Some((g, g.overlap / (b.char_radius[i] + b.char_radius[j])))
            }
            ShapeFamily::Disc => {
                disc_disc(ri, b.radius[i], rj, b.radius[j]).map(|g| (g, g.overlap))
            }
        }
    }

    /// Contact stage: zero the force accumulators, then geometry and law for every listed pair,
    /// through the pair kernel specialised for this scene's features.
    pub(super) fn contact_forces(&mut self) {
        // The serial loop accumulates into zeroed sums; the team's per-body sums overwrite them.
        let n = self.bodies.len();
        if self.scratch.team.is_none() {
            self.scratch.force.clear();
        }
        self.scratch.force.resize(n, Vec3::zeros());
        // The geometric spring's turns were computed with the prediction.
        let f = self.features();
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
            // The world-frame vertices were computed with the prediction.
            ShapeFamily::Polygon => dispatch!(true),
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
        let ctx = PairContext {
            bodies: b,
            material: self.material,
            dt: self.dt,
            turn: &self.scratch.turn,
        };
        let kn = self.material.kn;
        // The contributions (on i, and subtracted from j) of one listed pair; a pair that does
        // not touch loses its history.
        let pair = |p: &mut Pair, clip: &mut ClipBuffer| -> Option<(Vec3, Vec3)> {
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
                    polygon_polygon_hinted(
                        b.pose(i, wv),
                        b.pose(j, wv),
                        shift,
                        reference,
                        &mut p.hist.separating,
                        &mut p.hist.crossings,
                        clip,
                    )
                    .map(|g| (g, kn * g.overlap / (b.char_radius[i] + b.char_radius[j])))
                } else {
                    None
                }
            } else {
                disc_disc(ri, b.radius[i], rj, b.radius[j]).map(|g| (g, kn * g.overlap))
            };
            let Some((g, f_el)) = contact else {
                p.hist = p.hist.apart();
                return None;
            };
            Some(pair_contribution::<ROT, FRICTION, GEOM>(
                &ctx,
                i,
                j,
                ri,
                rj,
                &g,
                f_el,
                &mut p.hist,
            ))
        };
        let force = &mut self.scratch.force;
        let pairs = &mut self.neighbors.pairs;
        match &self.scratch.team {
            None => {
                let clip = &mut self.scratch.clip;
                for p in pairs.iter_mut() {
                    if let Some((on_i, on_j)) = pair(p, clip) {
                        force[p.i as usize] += on_i;
                        force[p.j as usize] -= on_j;
                    }
                }
            }
            Some(team) => {
                // Pairs are independent (each owns its history), so they are computed on the
                // team in any partition; the sums are then taken in list order, the order of
                // the serial loop, so the result is bitwise the same for every thread count.
                let sums = &mut self.scratch.pair_sums;
                sums.refresh(pairs, force.len(), self.neighbors.builds);
                let sums = &*sums;
                let chunk = pair_chunk(pairs.len(), team);
                team.for_each(
                    pairs.chunks_mut(chunk).enumerate().collect(),
                    ClipBuffer::default,
                    |clip, (c, ps)| {
                        for (d, p) in ps.iter_mut().enumerate() {
                            sums.store(c * chunk + d, pair(p, clip));
                        }
                    },
                );
                let bodies = par_chunk(Some(team), force.len());
                sums.reduce(force, bodies);
            }
        }
    }
}

/// The per-body form of the serial sum over the list, for the pairs computed on the team: each
/// body's row holds one term per listed pair it belongs to, in list order (compressed rows,
/// rebuilt whenever the list is). The pair stage writes each pair's contribution into the two
/// slots of its bodies, and each body then sums its row from zero: exactly the additions and
/// subtractions the serial loop does for that body, in the same order, so the forces are the
/// same bits, while different bodies are summed on different threads. The row is contiguous,
/// so the sums read memory in order; the scattered accesses are the pair stage's stores.
#[derive(Debug, Default)]
pub(super) struct PairSums {
    /// Body k's slots are `start[k]..start[k + 1]`.
    start: Vec<u32>,
    /// The slots of pair `at`'s contribution to its i and to its j.
    slots: Vec<[u32; 2]>,
    /// The list these rows were built from: its build count, pair count and body count.
    built_for: Option<(u64, usize, usize)>,
    /// One term per slot: the bits of (F_x, F_y, τ) as added to the body (negated for the
    /// pair's j: x − y is x + (−y) exactly), +0 for a pair that does not touch. Atomics so that
    /// the threads of the pair stage can store into any slot; relaxed atomic stores and loads
    /// are plain moves.
    terms: Vec<[AtomicU64; 3]>,
}

impl Clone for PairSums {
    /// The rows are rebuilt and the terms rewritten at the next step, so a clone starts empty.
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl PairSums {
    /// Rebuild the rows if the list changed since they were built (`builds` counts its builds).
    fn refresh(&mut self, pairs: &[Pair], bodies: usize, builds: u64) {
        let key = (builds, pairs.len(), bodies);
        if self.built_for == Some(key) {
            return;
        }
        self.start.clear();
        self.start.resize(bodies + 1, 0);
        for p in pairs {
            self.start[p.i as usize + 1] += 1;
            self.start[p.j as usize + 1] += 1;
        }
        for k in 0..bodies {
            self.start[k + 1] += self.start[k];
        }
        let mut next = self.start.clone();
        self.slots.clear();
        self.slots.extend(pairs.iter().map(|p| {
            [p.i, p.j].map(|body| {
                let slot = &mut next[body as usize];
                *slot += 1;
                *slot - 1
            })
        }));
        self.terms.resize_with(2 * pairs.len(), Default::default);
        self.built_for = Some(key);
    }

    /// Record the contributions of pair `at` (on i, to subtract from j), or that it does not
    /// touch.
    #[inline(always)]
    fn store(&self, at: usize, contribution: Option<(Vec3, Vec3)>) {
        let [si, sj] = self.slots[at];
        let (ti, tj) = (&self.terms[si as usize], &self.terms[sj as usize]);
        let (on_i, on_j) = contribution.unwrap_or((Vec3::zeros(), Vec3::zeros()));
        for (t, v) in ti.iter().zip([on_i.x, on_i.y, on_i.z]) {
            t.store(v.to_bits(), Ordering::Relaxed);
        }
        for (t, v) in tj.iter().zip([-on_j.x, -on_j.y, -on_j.z]) {
            t.store(v.to_bits(), Ordering::Relaxed);
        }
    }

    /// Body k's total contact force and torque: its row summed in order from +0. A pair that
    /// does not touch adds +0, which leaves every bit of the sum as the serial loop, which skips
    /// it, has it: x + 0 = x for every x but −0, and a sum started at +0 is never −0 (a sum is
    /// −0 only when both terms are). So the sum needs no branch on whether a listed pair
    /// touches, which is close to a coin flip that a branch predictor cannot learn.
    #[inline(always)]
    fn sum(&self, k: usize) -> Vec3 {
        let mut f = Vec3::zeros();
        for t in &self.terms[self.start[k] as usize..self.start[k + 1] as usize] {
            let [x, y, z] = t
                .each_ref()
                .map(|b| Real::from_bits(b.load(Ordering::Relaxed)));
            f += Vec3::new(x, y, z);
        }
        f
    }

    /// Every body's total contact force and torque, chunks of `chunk` bodies on `team`, or on
    /// the calling thread without one.
    fn reduce(&self, force: &mut [Vec3], team: Option<(&Team, usize)>) {
        match team {
            Some((team, chunk)) => team.for_each(
                force.chunks_mut(chunk).enumerate().collect(),
                || (),
                |_, (c, fs)| {
                    for (d, f) in fs.iter_mut().enumerate() {
                        *f = self.sum(c * chunk + d);
                    }
                },
            ),
            None => {
                for (k, f) in force.iter_mut().enumerate() {
                    *f = self.sum(k);
                }
            }
        }
    }
}

/// Pairs per item of the pair stage on `team`: some eight items per thread, so that a thread
/// slowed by the machine leaves its share to the others.
fn pair_chunk(pairs: usize, team: &Team) -> usize {
    (pairs / (8 * team.threads())).clamp(16, 1024)
}

/// What the pair kernels read besides the pair itself.
struct PairContext<'a> {
    bodies: &'a Bodies,
    material: Material,
    dt: Real,
    /// (cos, sin) of each body's predicted turn since the previous step (geometric spring only).
    turn: &'a [(Real, Real)],
}

/// Relative velocity, spring increment and law for one touching pair: the force and torque on
/// i, and those to subtract from j; `rj` includes the periodic image shift.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pair_contribution<const ROT: bool, const FRICTION: bool, const GEOM: bool>(
    ctx: &PairContext,
    i: usize,
    j: usize,
    ri: Vec2,
    rj: Vec2,
    g: &ContactGeometry,
    f_el: Real,
    hist: &mut ContactHistory,
) -> (Vec3, Vec3) {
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
        let dr_i = Vec2::new(qi.x - pi.x, qi.y - pi.y);
        let dr_j = Vec2::new(qj.x - pj.x, qj.y - pj.y);
        let (ti, tj) = if ROT {
            (ctx.turn[i], ctx.turn[j])
        } else {
            ((1.0, 0.0), (1.0, 0.0))
        };
        geometric_increment::<ROT>(dr_i, dr_j, ti, tj, li, lj, g.tangent)
    } else {
        vc.dot(&g.tangent) * ctx.dt
    };
    let m_r = reduced_mass(b.inv_mass[i], b.inv_mass[j], b.mass[i], b.mass[j]);
    let f = pair_force::<FRICTION>(mat, f_el, m_r, g, vc, dxi, hist);
    (
        Vec3::new(f.x, f.y, cross(li, f)),
        Vec3::new(f.x, f.y, cross(lj, f)),
    )
}
