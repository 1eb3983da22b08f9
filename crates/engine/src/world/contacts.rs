//! Contact stages of the step (steps 3–4 of the thesis's algorithm): the geometry of
//! every listed pair and its force, in the pair kernel monomorphised over the scene's
//! [`Features`](super::Features) and shape family.

use super::{Bodies, World};
use crate::boundary::Periodic;
use crate::contact::law::{pair_force, reduced_mass};
use crate::contact::tangential::geometric_increment;
use crate::contact::{ContactHistory, Material, NormalModel};
use crate::geometry::clip::{chain_line_and_moment, ClipBuffer};
use crate::geometry::contact_disc_disc::disc_disc;
use crate::geometry::contact_polygon_polygon::{polygon_polygon_hinted, regularised_contact};
use crate::geometry::ContactGeometry;
use crate::isa::multiversion;
use crate::math::vec_bytes;
use crate::math::{cross, cross_scalar, perp, Real, Vec2, Vec3};
use crate::neighbor::Pair;
use crate::shape::ShapeFamily;

use crate::bodies::transform_vertices_on;
use crate::team::Team;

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
    /// body order ([`transform_vertices`](crate::bodies::transform_vertices); empty for discs).
    pub(crate) fn pair_geometry(
        &self,
        p: &Pair,
        vertices: &[Vec2],
        buf: &mut ClipBuffer,
    ) -> Option<(ContactGeometry, Real)> {
        let b = &self.bodies;
        let (i, j) = (p.i as usize, p.j as usize);
        let ri = b.position(i);
        let shift = p.shift(&self.periodic);
        let rj = b.position(j) + shift;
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
                    shift,
                    reference,
                    &mut hint,
                    &mut crossings,
                    buf,
                )?;
                let lc = b.char_radius[i] + b.char_radius[j];
                Some(match self.normal_model {
                    NormalModel::Thesis => (g, g.overlap / lc),
                    NormalModel::Potential => potential_contact(g, buf, 1.0, lc),
                    NormalModel::Regularised => (
                        regularised_contact(
                            b.pose(i, vertices),
                            b.pose(j, vertices),
                            shift,
                            reference,
                            lc,
                            g,
                        ),
                        g.overlap / lc,
                    ),
                })
            }
            ShapeFamily::Disc => {
                disc_disc(ri, b.radius[i], rj, b.radius[j]).map(|g| (g, g.overlap))
            }
        }
    }

    /// The δ of a pair's stored elastic energy ½ k_n δ² (Sec. 2.8), from its
    /// [`World::pair_geometry`]: the force measure itself under the thesis's law (A/l_c) and for
    /// discs, A/l_c again under [`NormalModel::Potential`], whose force k_n A|S|/l_c² derives
    /// from exactly that energy.
    pub(crate) fn energy_measure(&self, p: &Pair, g: &ContactGeometry, delta: Real) -> Real {
        match (self.family, self.normal_model) {
            (ShapeFamily::Polygon, NormalModel::Potential) => {
                let b = &self.bodies;
                g.overlap / (b.char_radius[p.i as usize] + b.char_radius[p.j as usize])
            }
            _ => delta,
        }
    }

    /// Contact stage: zero the force accumulators, then geometry and law for every listed pair,
    /// through the pair kernel specialised for this scene's features.
    pub(super) fn contact_forces(&mut self) {
        // Every body's slot is overwritten by its block's sum.
        let n = self.bodies.len();
        self.scratch.force.resize(n, Vec3::zeros());
        // The geometric spring's turns were computed with the prediction.
        let f = self.features();
        macro_rules! dispatch {
            ($poly:literal, $thesis:literal) => {
                match (f.periodic, f.rotation, f.friction, f.geometric) {
                    (false, false, false, _) => {
                        self.pair_kernel::<false, false, false, false, $poly, $thesis>()
                    }
                    (false, false, true, false) => {
                        self.pair_kernel::<false, false, true, false, $poly, $thesis>()
                    }
                    (false, false, true, true) => {
                        self.pair_kernel::<false, false, true, true, $poly, $thesis>()
                    }
                    (false, true, false, _) => {
                        self.pair_kernel::<false, true, false, false, $poly, $thesis>()
                    }
                    (false, true, true, false) => {
                        self.pair_kernel::<false, true, true, false, $poly, $thesis>()
                    }
                    (false, true, true, true) => {
                        self.pair_kernel::<false, true, true, true, $poly, $thesis>()
                    }
                    (true, false, false, _) => {
                        self.pair_kernel::<true, false, false, false, $poly, $thesis>()
                    }
                    (true, false, true, false) => {
                        self.pair_kernel::<true, false, true, false, $poly, $thesis>()
                    }
                    (true, false, true, true) => {
                        self.pair_kernel::<true, false, true, true, $poly, $thesis>()
                    }
                    (true, true, false, _) => {
                        self.pair_kernel::<true, true, false, false, $poly, $thesis>()
                    }
                    (true, true, true, false) => {
                        self.pair_kernel::<true, true, true, false, $poly, $thesis>()
                    }
                    (true, true, true, true) => {
                        self.pair_kernel::<true, true, true, true, $poly, $thesis>()
                    }
                }
            };
        }
        match self.family {
            // The world-frame vertices were computed with the prediction.
            ShapeFamily::Polygon if self.normal_model == NormalModel::Thesis => {
                dispatch!(true, true)
            }
            ShapeFamily::Polygon => dispatch!(true, false),
            ShapeFamily::Disc => dispatch!(false, true),
        }
    }

    /// The contact loop over the Verlet list, monomorphised over the scene's features, shape
    /// family (`POLY`) and normal model (`THESIS`): geometry, then the law, then accumulation
    /// into `scratch.force`.
    fn pair_kernel<
        const PERIODIC: bool,
        const ROT: bool,
        const FRICTION: bool,
        const GEOM: bool,
        const POLY: bool,
        const THESIS: bool,
    >(
        &mut self,
    ) {
        let b = &self.bodies;
        let ctx = PairContext {
            all: b,
            bodies: BodyView::new(b),
            world_vertices: &self.scratch.world_vertices,
            material: self.material,
            dt: self.dt,
            turn: &self.scratch.turn,
            normal: self.normal_model,
            periodic: self.periodic,
        };
        let kernel = Kernel::<PERIODIC, ROT, FRICTION, GEOM, POLY, THESIS>(ctx);
        let force = &mut self.scratch.force;
        let pairs = &mut self.neighbors.pairs;
        let sums = &mut self.scratch.block_sums;
        let team = self.scratch.team.as_deref();
        sums.refresh(pairs, force.len(), self.neighbors.builds, team.is_some());
        let isa = self.scratch.isa;
        match team {
            None => {
                let (acc, clip) = (&mut self.scratch.block_acc, &mut self.scratch.clip);
                serial_blocks(isa, pairs, sums, force, acc, &kernel, clip);
            }
            Some(team) => {
                // Each block owns its pairs, its bodies' force slots and its cross terms, so
                // the blocks run in any order on any thread.
                let block = |clip: &mut ClipBuffer, item: BlockItem<'_>| {
                    team_block(isa, item, &kernel, clip);
                };
                team.for_each(sums.items(pairs, force), ClipBuffer::default, block);
                sums.add_cross(force, team);
            }
        }
    }
}

multiversion! {
    /// One block on a team thread, in the instruction set `isa`: its own sums L into its bodies'
    /// slots, its cross terms in list order into its share of the cross buffer, zeros included
    /// ([`BlockSums`]), with `kernel` giving each listed pair's contributions.
    fn team_block<K: PairLaw>(item: BlockItem<'_>, kernel: &K, clip: &mut ClipBuffer) {
        let (k0, ps, fs, xs) = item;
        fs.fill(Vec3::zeros());
        let end = k0 + fs.len();
        let mut x = xs.iter_mut();
        each_pair(kernel, ps, clip, |i, j, c| {
            let (on_i, on_j) = c.unwrap_or_default();
            fs[i - k0] += on_i;
            if j < end {
                fs[j - k0] -= on_j;
            } else if let Some(t) = x.next() {
                *t = -on_j;
            }
        });
    }
}

multiversion! {
    /// The blocks in order on the calling thread, in the instruction set `isa`: when block b
    /// starts, the earlier blocks have added all of its bodies' cross terms, in list order, into
    /// their zeroed slots of `force`; its own sums go to `acc`, then onto them. `kernel` gives
    /// each listed pair's contributions.
    fn serial_blocks<K: PairLaw>(
        pairs: &mut [Pair],
        blocks: &BlockSums,
        force: &mut [Vec3],
        acc: &mut Vec<Vec3>,
        kernel: &K,
        clip: &mut ClipBuffer,
    ) {
        force.fill(Vec3::zeros());
        let len = blocks.len;
        for (b, w) in blocks.pair_start.windows(2).enumerate() {
            let k0 = b * len;
            let end = (k0 + len).min(force.len());
            acc.clear();
            acc.resize(end - k0, Vec3::zeros());
            let a = acc.as_mut_slice();
            each_pair(kernel, &mut pairs[w[0]..w[1]], clip, |i, j, c| {
                if let Some((on_i, on_j)) = c {
                    a[i - k0] += on_i;
                    if j < end {
                        a[j - k0] -= on_j;
                    } else {
                        force[j] -= on_j;
                    }
                }
            });
            for (f, x) in force[k0..end].iter_mut().zip(a.iter()) {
                *f += *x;
            }
        }
    }
}

/// Bodies per block of the force sums in a world of `n` bodies: some sixteen blocks, so that
/// a team has several per thread to balance, and few pairs cross from one block to the next.
/// A function of the world alone, never of the thread count, since it fixes the order of the
/// additions.
fn block_len(n: usize) -> usize {
    (n / 16).next_power_of_two().clamp(16, 512)
}

/// One block's work: its first body, its pairs, its bodies' force slots and its cross terms.
type BlockItem<'a> = (usize, &'a mut [Pair], &'a mut [Vec3], &'a mut [Vec3]);

/// The order in which the listed pairs' forces are summed, which every partition of the
/// contact stage over threads reproduces. Bodies are cut into blocks of [`block_len`]
/// consecutive indices. The list is sorted by (i, j) with i < j, so the pairs with i in block b
/// are a contiguous run of it, and their j lie in b or in a later block. Body k's contact force
/// is L_k + X_k: L_k sums, from +0 in list order, the contributions of the pairs of k's own
/// block (+F on i, −F on j), and X_k sums, from +0 in list order, the −F on k of the pairs of
/// earlier blocks, the cross terms.
///
/// On one thread the blocks run in order, L in a block-sized buffer and X straight into the
/// force slots, which hold the complete X of a block's bodies when the block starts. On a team
/// each block computes L for its bodies alone, in a few kilobytes of cache, and writes its
/// cross terms contiguously; a pass over the bodies that have cross terms then adds their X.
/// The team adds the contributions of a pair that does not touch too, as zeros, which leaves
/// every bit as the loop that skips them has it: +0 to L, which started at +0 and so is never
/// −0, and −0 to X, which x + (−0) = x for every x. That saves a branch on whether a listed
/// pair touches, which is close to a coin flip.
#[derive(Debug, Default)]
pub(super) struct BlockSums {
    /// Bodies per block.
    len: usize,
    /// Block b's pairs are `pairs[pair_start[b]..pair_start[b + 1]]`.
    pair_start: Vec<usize>,
    /// Block b's cross terms are `cross[cross_start[b]..cross_start[b + 1]]`, in list order.
    cross_start: Vec<usize>,
    /// The bodies that have cross terms, ascending; body `row_body[r]` sums the terms
    /// `row_terms[row_start[r]..row_start[r + 1]]`, in list order.
    row_body: Vec<u32>,
    row_start: Vec<u32>,
    row_terms: Vec<u32>,
    /// The cross terms (F_x, F_y, τ) as added to their body.
    cross: Vec<Vec3>,
    /// The body of each cross term, and a counting sort's cursors: buffers of the rebuild.
    cross_body: Vec<u32>,
    row_fill: Vec<u32>,
    /// The list these blocks were cut for: its build count, pair count and body count, and
    /// whether the cross terms' rows were built (only the team needs them).
    built_for: Option<(u64, usize, usize, bool)>,
}

impl Clone for BlockSums {
    /// The blocks are cut again and the terms rewritten at the next step, so a clone starts
    /// empty.
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl BlockSums {
    /// Heap bytes of the blocks' tables and cross terms.
    pub(super) fn heap_bytes(&self) -> usize {
        vec_bytes(&self.pair_start)
            + vec_bytes(&self.cross_start)
            + vec_bytes(&self.row_body)
            + vec_bytes(&self.row_start)
            + vec_bytes(&self.row_terms)
            + vec_bytes(&self.cross)
            + vec_bytes(&self.cross_body)
            + vec_bytes(&self.row_fill)
    }

    /// Cut the blocks again if the list changed since they were cut (`builds` counts its
    /// builds).
    fn refresh(&mut self, pairs: &[Pair], bodies: usize, builds: u64, rows: bool) {
        let key = (builds, pairs.len(), bodies, rows);
        if self.built_for == Some(key) {
            return;
        }
        // The blocks are runs of the list only if it is sorted by i, which the list keeps.
        assert!(
            pairs.windows(2).all(|w| w[0].i <= w[1].i),
            "the Verlet list is not sorted by i"
        );
        let len = block_len(bodies);
        let blocks = bodies.div_ceil(len);
        self.len = len;
        self.pair_start.clear();
        self.pair_start
            .extend((0..=blocks).map(|b| pairs.partition_point(|p| (p.i as usize) < b * len)));
        self.built_for = Some(key);
        if !rows {
            return;
        }
        self.cross_start.clear();
        self.cross_start.push(0);
        let owner = &mut self.cross_body;
        owner.clear();
        for w in self.pair_start.windows(2) {
            for p in &pairs[w[0]..w[1]] {
                if p.j as usize / len != p.i as usize / len {
                    owner.push(p.j);
                }
            }
            self.cross_start.push(owner.len());
        }
        // A stable counting sort of the terms by body keeps each row in list order.
        let count = &mut self.row_fill;
        count.clear();
        count.resize(bodies + 1, 0);
        for &k in owner.iter() {
            count[k as usize + 1] += 1;
        }
        self.row_body.clear();
        self.row_start.clear();
        self.row_start.push(0);
        for k in 0..bodies {
            if count[k + 1] > 0 {
                self.row_body.push(k as u32);
                self.row_start
                    .push(self.row_start.last().copied().unwrap_or(0) + count[k + 1]);
            }
            count[k + 1] += count[k];
        }
        self.row_terms.clear();
        self.row_terms.resize(owner.len(), 0);
        for (t, &k) in owner.iter().enumerate() {
            let at = &mut count[k as usize];
            self.row_terms[*at as usize] = t as u32;
            *at += 1;
        }
        self.cross.resize(owner.len(), Vec3::zeros());
    }

    /// The blocks' work items over `pairs` and `force` (one slot per body).
    fn items<'a>(&'a mut self, pairs: &'a mut [Pair], force: &'a mut [Vec3]) -> Vec<BlockItem<'a>> {
        let mut items = Vec::with_capacity(self.pair_start.len().saturating_sub(1));
        let (mut ps, mut xs) = (pairs, self.cross.as_mut_slice());
        let ranges = self.pair_start.windows(2).zip(self.cross_start.windows(2));
        for (b, (fs, (p, x))) in force.chunks_mut(self.len.max(1)).zip(ranges).enumerate() {
            let (mine, rest) = std::mem::take(&mut ps).split_at_mut(p[1] - p[0]);
            ps = rest;
            let (mine_x, rest_x) = std::mem::take(&mut xs).split_at_mut(x[1] - x[0]);
            xs = rest_x;
            items.push((b * self.len, mine, fs, mine_x));
        }
        items
    }

    /// Add each body's cross terms, summed in list order from +0, to its block sum in `force`;
    /// on `team` when there are many.
    fn add_cross(&self, force: &mut [Vec3], team: &Team) {
        let sum = |r: usize| -> Vec3 {
            let terms = &self.row_terms[self.row_start[r] as usize..self.row_start[r + 1] as usize];
            terms
                .iter()
                .fold(Vec3::zeros(), |x, &t| x + self.cross[t as usize])
        };
        if self.cross.len() < PAR_MIN_CROSS {
            for (r, &k) in self.row_body.iter().enumerate() {
                force[k as usize] += sum(r);
            }
            return;
        }
        let chunk = self.row_body.len().div_ceil(4 * team.threads());
        let mut items = Vec::with_capacity(4 * team.threads());
        let (mut rest, mut taken) = (force, 0);
        for (c, bodies) in self.row_body.chunks(chunk).enumerate() {
            let last = bodies.last().map_or(taken, |&k| k as usize + 1);
            let (mine, tail) = std::mem::take(&mut rest).split_at_mut(last - taken);
            items.push((c * chunk, taken, bodies, mine));
            (rest, taken) = (tail, last);
        }
        team.for_each(
            items,
            || (),
            |_, (r0, k0, bodies, fs)| {
                for (r, &k) in (r0..).zip(bodies) {
                    fs[k as usize - k0] += sum(r);
                }
            },
        );
    }
}

/// Fewest cross terms for which their pass runs on the team: below it the pass takes a few
/// microseconds, less than handing it over.
const PAR_MIN_CROSS: usize = 4096;

/// Pairs per item of the geometry pass on `team`: some eight items per thread, so that a
/// thread slowed by the machine leaves its share to the others.
fn pair_chunk(pairs: usize, team: &Team) -> usize {
    (pairs / (8 * team.threads())).clamp(16, 1024)
}

/// The contact of one listed pair at the current positions, in two parts: its geometry, then
/// its law. Both are always inlined, so that every compiled copy of the loops
/// ([`InstructionSet`](crate::isa::InstructionSet)) has them in its own instruction set.
trait PairLaw: Sync {
    /// Whether the loops run the geometries of a short run of pairs ([`STAGE`]) before their
    /// laws, instead of each pair's law right after its geometry. Each pair's arithmetic is the
    /// same either way; staged, the square root and division of one pair's geometry no longer
    /// stand in line before its law, and consecutive pairs overlap in the CPU.
    const STAGED: bool;

    /// Whether the pair touches, and how.
    fn geometry(&self, p: &mut Pair, clip: &mut ClipBuffer) -> Option<Touch>;

    /// The law for the pair's geometry `touch`: (force and torque on i, those to subtract
    /// from j), or `None`, with the history reset, when the pair does not touch.
    fn law(&self, p: &mut Pair, touch: Option<Touch>) -> Option<(Vec3, Vec3)>;
}

/// Pairs per run of a staged kernel ([`PairLaw::STAGED`]): their geometries (some 3 kB) stay in
/// the first-level cache until their laws read them.
const STAGE: usize = 32;

/// A touching pair's geometry as the law reads it: the contact, the elastic normal force and
/// the branch vector from j's centre to the contact point.
#[derive(Debug, Clone, Copy)]
struct Touch {
    g: ContactGeometry,
    f_el: Real,
    lj: Vec2,
}

/// Each listed pair of `pairs` in list order: `emit(i, j, contributions)` (`None` for a pair
/// that does not touch), staged or not as the kernel says.
#[inline(always)]
fn each_pair<K: PairLaw>(
    kernel: &K,
    pairs: &mut [Pair],
    clip: &mut ClipBuffer,
    mut emit: impl FnMut(usize, usize, Option<(Vec3, Vec3)>),
) {
    if K::STAGED {
        let mut touch = [None; STAGE];
        for run in pairs.chunks_mut(STAGE) {
            for (p, t) in run.iter_mut().zip(touch.iter_mut()) {
                *t = kernel.geometry(p, clip);
            }
            for (p, t) in run.iter_mut().zip(touch.iter()) {
                let (i, j) = (p.i as usize, p.j as usize);
                emit(i, j, kernel.law(p, *t));
            }
        }
    } else {
        for p in pairs.iter_mut() {
            let (i, j) = (p.i as usize, p.j as usize);
            let touch = kernel.geometry(p, clip);
            emit(i, j, kernel.law(p, touch));
        }
    }
}

/// The pair kernel monomorphised over the scene's features, shape family (`POLY`) and normal
/// model (`THESIS`: the thesis's force of Eq. 2.3 for polygon pairs; otherwise the world's
/// [`NormalModel`], out of line). The thesis's kernel is compiled with no branch on the model:
/// one predictable branch in the polygon loop cost it 5–8 % of its speed.
struct Kernel<
    'a,
    const PERIODIC: bool,
    const ROT: bool,
    const FRICTION: bool,
    const GEOM: bool,
    const POLY: bool,
    const THESIS: bool,
>(PairContext<'a>);

impl<
        const PERIODIC: bool,
        const ROT: bool,
        const FRICTION: bool,
        const GEOM: bool,
        const POLY: bool,
        const THESIS: bool,
    > PairLaw for Kernel<'_, PERIODIC, ROT, FRICTION, GEOM, POLY, THESIS>
{
    // A polygon's clip is long and branchy enough that staging gains nothing for it.
    const STAGED: bool = !POLY;

    #[inline(always)]
    fn geometry(&self, p: &mut Pair, clip: &mut ClipBuffer) -> Option<Touch> {
        let ctx = &self.0;
        let (i, j) = (p.i as usize, p.j as usize);
        let shift = if PERIODIC {
            p.shift(&ctx.periodic)
        } else {
            Vec2::zeros()
        };
        let v = &ctx.bodies;
        let ri = v.position(i);
        let rj = v.position(j) + shift;
        let contact = if POLY {
            let rsum = v.radius[i] + v.radius[j];
            if (rj - ri).norm_squared() < rsum * rsum {
                let reference = if p.hist.touching {
                    p.hist.normal
                } else {
                    Vec2::zeros()
                };
                polygon_polygon_hinted(
                    ctx.all.pose(i, ctx.world_vertices),
                    ctx.all.pose(j, ctx.world_vertices),
                    shift,
                    reference,
                    &mut p.hist.separating,
                    &mut p.hist.crossings,
                    clip,
                )
                .map(|g| {
                    let lc = v.char_radius[i] + v.char_radius[j];
                    if THESIS {
                        (g, ctx.material.kn * g.overlap / lc)
                    } else {
                        other_normal(ctx, (i, j, shift, reference), lc, g, clip)
                    }
                })
            } else {
                None
            }
        } else {
            disc_disc(ri, v.radius[i], rj, v.radius[j]).map(|g| (g, ctx.material.kn * g.overlap))
        };
        contact.map(|(g, f_el)| Touch {
            g,
            f_el,
            lj: g.branch_i + ri - rj,
        })
    }

    #[inline(always)]
    fn law(&self, p: &mut Pair, touch: Option<Touch>) -> Option<(Vec3, Vec3)> {
        let Some(t) = touch else {
            p.hist = p.hist.apart();
            return None;
        };
        let (i, j) = (p.i as usize, p.j as usize);
        Some(pair_contribution::<ROT, FRICTION, GEOM>(
            &self.0,
            i,
            j,
            &t,
            &mut p.hist,
        ))
    }
}

/// The per-body arrays the pair kernel reads, each cut to the body count, so that one bounds
/// check of an index serves them all.
struct BodyView<'a> {
    kin: &'a [[Vec3; 3]],
    radius: &'a [Real],
    char_radius: &'a [Real],
    inv_mass: &'a [Real],
    mass: &'a [Real],
    prev_predicted: &'a [Vec3],
}

impl<'a> BodyView<'a> {
    fn new(b: &'a Bodies) -> Self {
        let n = b.len();
        Self {
            kin: &b.kin[..n],
            radius: &b.radius[..n],
            char_radius: &b.char_radius[..n],
            inv_mass: &b.inv_mass[..n],
            mass: &b.mass[..n],
            prev_predicted: b.prev_predicted.get(..n).unwrap_or_default(),
        }
    }

    #[inline(always)]
    fn position(&self, k: usize) -> Vec2 {
        Vec2::new(self.kin[k][0].x, self.kin[k][0].y)
    }
}

/// What the pair kernels read besides the pair itself.
struct PairContext<'a> {
    all: &'a Bodies,
    bodies: BodyView<'a>,
    /// World-frame vertices of all polygons (empty for discs).
    world_vertices: &'a [Vec2],
    material: Material,
    dt: Real,
    /// (cos, sin) of each body's predicted turn since the previous step (geometric spring only).
    turn: &'a [(Real, Real)],
    /// The elastic normal force of polygon pairs.
    normal: NormalModel,
    /// The periodic lengths, which turn a pair's image into its shift.
    periodic: Periodic,
}

/// The contact and elastic force of a polygon pair under a normal model other than the
/// thesis's, out of line so that the thesis's kernel carries none of its code.
#[inline(never)]
fn other_normal(
    ctx: &PairContext,
    (i, j, shift, reference): (usize, usize, Vec2, Vec2),
    lc: Real,
    g: ContactGeometry,
    clip: &ClipBuffer,
) -> (ContactGeometry, Real) {
    let kn = ctx.material.kn;
    match ctx.normal {
        NormalModel::Thesis => (g, kn * g.overlap / lc),
        NormalModel::Potential => potential_contact(g, clip, kn, lc),
        NormalModel::Regularised => (
            regularised_contact(
                ctx.all.pose(i, ctx.world_vertices),
                ctx.all.pose(j, ctx.world_vertices),
                shift,
                reference,
                lc,
                g,
            ),
            kn * g.overlap / lc,
        ),
    }
}

/// The contact of [`NormalModel::Potential`] from the thesis's contact `g` of the overlap
/// polygon in `clip` (relative to i's centroid): the normal and tangent of S itself (no
/// fallback blend: where S vanishes so does the force), the elastic force k_n A |S|/l_c² =
/// |∇_{r_j} U| of U = ½ k_n (A/l_c)², and as contact point the overlap's centroid moved along
/// t̂ onto the line of action, where r × F is the torque −∂U/∂θ_j: c × n̂ = −M/|S| with M the
/// moment of [`chain_line_and_moment`].
#[inline]
pub(crate) fn potential_contact(
    g: ContactGeometry,
    clip: &ClipBuffer,
    kn: Real,
    lc: Real,
) -> (ContactGeometry, Real) {
    let (s, m) = chain_line_and_moment(clip.vertices());
    let len = s.norm();
    if len <= 0.0 || !len.is_finite() {
        return (g, 0.0);
    }
    let tangent = s / len;
    let normal = perp(tangent);
    let along = -m / len - cross(g.branch_i, normal);
    (
        ContactGeometry {
            overlap: g.overlap,
            branch_i: g.branch_i + tangent * along,
            normal,
            tangent,
        },
        kn * g.overlap * len / (lc * lc),
    )
}

/// Relative velocity, spring increment and law for one touching pair of geometry `touch`: the
/// force and torque on i, and those to subtract from j.
#[inline(always)]
fn pair_contribution<const ROT: bool, const FRICTION: bool, const GEOM: bool>(
    ctx: &PairContext,
    i: usize,
    j: usize,
    touch: &Touch,
    hist: &mut ContactHistory,
) -> (Vec3, Vec3) {
    let (b, mat) = (&ctx.bodies, &ctx.material);
    let (g, f_el) = (&touch.g, touch.f_el);
    let (li, lj) = (g.branch_i, touch.lj);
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
