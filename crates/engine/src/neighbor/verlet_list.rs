//! The Verlet list: every pair whose halos come within the skin, with its contact history.

use super::cells::CellGrid;
use crate::boundary::Periodic;
use crate::contact::ContactHistory;
use crate::math::{Real, Vec2};
use serde::{Deserialize, Serialize};

/// A candidate pair i < j. j interacts through its image at r_j + `shift`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pair {
    /// Lower particle index.
    pub i: u32,
    /// Higher particle index.
    pub j: u32,
    /// Periodic image shift added to j's position (zero without periodicity).
    pub shift: Vec2,
    /// The pair's tangential spring.
    pub hist: ContactHistory,
}

/// A pair found by a rebuild before it is sorted into the list: its bodies and image shift,
/// without the history (a third of a [`Pair`]'s bytes, in the largest buffer of a rebuild).
#[derive(Debug, Clone, Copy)]
struct Candidate {
    i: u32,
    j: u32,
    shift: Vec2,
}

/// Verlet list with skin, sorted by (i, j) so that forces are always summed in the same order.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NeighborList {
    /// Candidate pairs, sorted by (i, j).
    pub pairs: Vec<Pair>,
    /// Skin added to the halo sum (m).
    pub skin: Real,
    /// Positions at the last build.
    reference: Vec<Vec2>,
    /// Number of builds so far.
    pub builds: u64,
    #[serde(skip)]
    grid: CellGrid,
    #[serde(skip)]
    old: Vec<Pair>,
    /// The candidates in the order the cells give them, and a counting sort's cursors: buffers
    /// of the rebuild.
    #[serde(skip)]
    found: Vec<Candidate>,
    #[serde(skip)]
    fill: Vec<u32>,
}

impl NeighborList {
    /// Heap bytes of the list itself (the pairs with their springs) and of its rebuild's
    /// buffers (the previous list, the candidates, the cells).
    pub(crate) fn heap_bytes(&self) -> (usize, usize) {
        use crate::math::vec_bytes;
        (
            vec_bytes(&self.pairs),
            vec_bytes(&self.reference)
                + vec_bytes(&self.old)
                + vec_bytes(&self.found)
                + vec_bytes(&self.fill)
                + self.grid.heap_bytes(),
        )
    }

    /// An empty list with the given skin; the first [`Self::update`] builds it.
    pub fn new(skin: Real) -> Self {
        Self {
            pairs: Vec::new(),
            skin,
            reference: Vec::new(),
            builds: 0,
            grid: CellGrid::default(),
            old: Vec::new(),
            found: Vec::new(),
            fill: Vec::new(),
        }
    }

    /// The candidates into `pairs`, sorted by (i, j): a counting sort by i, which moves each
    /// pair once, then each i's few pairs by j.
    fn sort_found(&mut self, bodies: usize) {
        let fill = &mut self.fill;
        fill.clear();
        fill.resize(bodies + 1, 0);
        for p in &self.found {
            fill[p.i as usize + 1] += 1;
        }
        for k in 0..bodies {
            fill[k + 1] += fill[k];
        }
        self.pairs.clear();
        let Some(&first) = self.found.first() else {
            return;
        };
        let pair = |c: Candidate| Pair {
            i: c.i,
            j: c.j,
            shift: c.shift,
            hist: ContactHistory::default(),
        };
        self.pairs.resize(self.found.len(), pair(first));
        for &c in &self.found {
            let at = &mut fill[c.i as usize];
            self.pairs[*at as usize] = pair(c);
            *at += 1;
        }
        // Each cursor now stands at the start of the next i's run.
        let mut start = 0;
        for &end in &fill[..bodies] {
            let run = &mut self.pairs[start..end as usize];
            if run.len() > 1 {
                run.sort_unstable_by_key(|p| p.j);
            }
            start = end as usize;
        }
    }

    /// Whether some particle moved more than skin/2 since the last build.
    pub fn needs_rebuild(&self, pos: &[Vec2]) -> bool {
        self.moved_out(pos.iter().copied())
    }

    /// [`Self::needs_rebuild`] on positions read where they are kept, so that the steps without a
    /// rebuild (most of them) copy nothing.
    pub fn moved_out(&self, pos: impl ExactSizeIterator<Item = Vec2>) -> bool {
        if self.reference.len() != pos.len() {
            return true;
        }
        let lim = 0.25 * self.skin * self.skin;
        pos.zip(&self.reference)
            .any(|(p, r)| (p - r).norm_squared() > lim)
    }

    /// Rebuild if needed. `radius` are halo radii; pairs with equal non-zero `group` (members of
    /// one rigid block) are skipped. Histories of pairs that stay in the list are kept.
    pub fn update(&mut self, pos: &[Vec2], radius: &[Real], group: &[u32], periodic: &Periodic) {
        if self.needs_rebuild(pos) {
            self.rebuild(pos, radius, group, periodic);
        }
    }

    /// Rebuild now, as [`Self::update`] does when some particle moved more than skin/2.
    pub fn rebuild(&mut self, pos: &[Vec2], radius: &[Real], group: &[u32], periodic: &Periodic) {
        std::mem::swap(&mut self.pairs, &mut self.old);
        self.found.clear();
        let rmax = radius.iter().copied().fold(0.0, Real::max);
        let range = 2.0 * rmax + self.skin;
        let skin = self.skin;
        let pairs = &mut self.found;
        let mut consider = |a: u32, b: u32| {
            let (i, j) = if a < b { (a, b) } else { (b, a) };
            let (gi, gj) = (group[i as usize], group[j as usize]);
            if gi != 0 && gi == gj {
                return;
            }
            let d = pos[j as usize] - pos[i as usize];
            let shift = periodic.image_shift(d);
            let cut = radius[i as usize] + radius[j as usize] + skin;
            if (d + shift).norm_squared() < cut * cut {
                pairs.push(Candidate { i, j, shift });
            }
        };
        if CellGrid::fits(periodic, range) {
            self.grid.build(pos, periodic, range);
            self.grid.for_each_candidate(&mut consider);
        } else {
            let n = pos.len() as u32;
            for a in 0..n {
                for b in a + 1..n {
                    consider(a, b);
                }
            }
        }
        self.sort_found(pos.len());
        let mut k = 0;
        for p in self.pairs.iter_mut() {
            while k < self.old.len() && (self.old[k].i, self.old[k].j) < (p.i, p.j) {
                k += 1;
            }
            if k < self.old.len() && (self.old[k].i, self.old[k].j) == (p.i, p.j) {
                p.hist = self.old[k].hist;
            }
        }
        self.reference.clear();
        self.reference.extend_from_slice(pos);
        self.builds += 1;
    }
}
