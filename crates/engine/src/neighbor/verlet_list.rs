//! The Verlet list: every pair whose halos come within the skin, with its contact history.

use super::cells::CellGrid;
use crate::boundary::Periodic;
use crate::contact::ContactHistory;
use crate::math::{Real, Vec2};
use serde::{Deserialize, Serialize};

/// A candidate pair i < j. j interacts through its image at r_j + [`Pair::shift`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pair {
    /// Lower particle index.
    pub i: u32,
    /// Higher particle index.
    pub j: u32,
    /// Periodic image of j, in whole periods per axis ([`Periodic::image`]; zero without
    /// periodicity).
    pub image: [f32; 2],
    /// The pair's tangential spring.
    pub hist: ContactHistory,
}

impl Pair {
    /// The image shift added to j's position in the domain's `periodic` lengths.
    #[inline(always)]
    pub fn shift(&self, periodic: &Periodic) -> Vec2 {
        periodic.shift(self.image)
    }
}

/// A pair found by a rebuild before it is sorted into the list: its bodies and image shift,
/// without the history (under half a [`Pair`]'s bytes, in the rebuild's one extra buffer),
/// and where its history stands in the previous list.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    i: u32,
    j: u32,
    image: [f32; 2],
    /// Index of the same (i, j) in the previous list, or [`Candidate::NEW`].
    src: u32,
}

impl Candidate {
    /// A pair that was not in the previous list: its spring starts at rest.
    const NEW: u32 = u32::MAX;

    /// Whether the merge writes this pair on its ascending pass: its history comes from the
    /// previous list at or after its own place, which the pass has not yet overwritten.
    fn ascending(&self, at: usize) -> bool {
        self.src != Self::NEW && self.src as usize >= at
    }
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
    /// The candidates, then sorted in place, and the sort's bucket bounds and cursors: the
    /// rebuild's buffers. The new list is merged into the old one in place, so no copy of the
    /// old list is kept.
    #[serde(skip)]
    found: Vec<Candidate>,
    #[serde(skip)]
    fill: Vec<u32>,
    #[serde(skip)]
    cursor: Vec<u32>,
}

impl NeighborList {
    /// Heap bytes of the list itself (the pairs with their springs) and of its rebuild's
    /// buffers (the candidates, the sort's cursors, the cells).
    pub(crate) fn heap_bytes(&self) -> (usize, usize) {
        use crate::math::vec_bytes;
        (
            vec_bytes(&self.pairs),
            vec_bytes(&self.reference)
                + vec_bytes(&self.found)
                + vec_bytes(&self.fill)
                + vec_bytes(&self.cursor)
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
            found: Vec::new(),
            fill: Vec::new(),
            cursor: Vec::new(),
        }
    }

    /// Sort the candidates by (i, j) in place: bucket by i with each candidate moved straight
    /// to its bucket (an American flag sort), then each i's few candidates by j.
    fn sort_found(&mut self, bodies: usize) {
        let (found, fill, cursor) = (&mut self.found, &mut self.fill, &mut self.cursor);
        fill.clear();
        fill.resize(bodies + 1, 0);
        for c in found.iter() {
            fill[c.i as usize + 1] += 1;
        }
        for k in 0..bodies {
            fill[k + 1] += fill[k];
        }
        cursor.clear();
        cursor.extend_from_slice(&fill[..bodies]);
        for b in 0..bodies {
            let end = fill[b + 1];
            while cursor[b] < end {
                let at = cursor[b] as usize;
                let home = found[at].i as usize;
                if home == b {
                    cursor[b] += 1;
                } else {
                    found.swap(at, cursor[home] as usize);
                    cursor[home] += 1;
                }
            }
        }
        for w in fill.windows(2) {
            let run = &mut found[w[0] as usize..w[1] as usize];
            if run.len() > 1 {
                run.sort_unstable_by_key(|c| c.j);
            }
        }
    }

    /// Replace the list by the sorted candidates, each pair that stays keeping its history,
    /// in place. Candidate k takes the history at `src` ≥ k on an ascending pass, which writes
    /// only places no later candidate reads (`src` grows with k); every other candidate is
    /// written on a descending pass, which reads only places below its own, that no write has
    /// reached: the ascending pass wrote place q only for a candidate whose `src` ≥ q, and a
    /// `src` below k of a later candidate is never such a place.
    fn merge_found(&mut self) {
        let (found, pairs) = (&mut self.found, &mut self.pairs);
        let mut m = 0;
        for c in found.iter_mut() {
            while m < pairs.len() && (pairs[m].i, pairs[m].j) < (c.i, c.j) {
                m += 1;
            }
            c.src = if m < pairs.len() && (pairs[m].i, pairs[m].j) == (c.i, c.j) {
                m as u32
            } else {
                Candidate::NEW
            };
        }
        let pair = |c: &Candidate, hist: ContactHistory| Pair {
            i: c.i,
            j: c.j,
            image: c.image,
            hist,
        };
        if let Some(first) = found.first() {
            reserve_near(pairs, found.len());
            pairs.resize(
                pairs.len().max(found.len()),
                pair(first, ContactHistory::default()),
            );
        }
        for (k, c) in found.iter().enumerate() {
            if c.ascending(k) {
                pairs[k] = pair(c, pairs[c.src as usize].hist);
            }
        }
        for (k, c) in found.iter().enumerate().rev() {
            if !c.ascending(k) {
                let hist = if c.src == Candidate::NEW {
                    ContactHistory::default()
                } else {
                    pairs[c.src as usize].hist
                };
                pairs[k] = pair(c, hist);
            }
        }
        pairs.truncate(found.len());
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
        self.found.clear();
        reserve_near(&mut self.found, self.pairs.len());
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
            let image = periodic.image(d);
            let cut = radius[i as usize] + radius[j as usize] + skin;
            if (d + periodic.shift(image)).norm_squared() < cut * cut {
                pairs.push(Candidate {
                    i,
                    j,
                    image,
                    src: Candidate::NEW,
                });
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
        if self.found.capacity() > self.found.len() + self.found.len() / 8 {
            let len = self.found.len();
            self.found.shrink_to(len + len / 16);
        }
        self.sort_found(pos.len());
        self.merge_found();
        self.reference.clear();
        self.reference.extend_from_slice(pos);
        self.builds += 1;
    }
}

/// Make room in `v` for `len` elements and a sixteenth more, exactly: a list that grows by a
/// few pairs at a rebuild would otherwise double its capacity, and the pair list is the
/// largest array of a world.
fn reserve_near<T>(v: &mut Vec<T>, len: usize) {
    if v.capacity() < len {
        v.reserve_exact(len + len / 16 - v.len());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A history that names the pair it belongs to, so that a misplaced one is seen.
    fn marked(i: u32, j: u32) -> ContactHistory {
        ContactHistory {
            xi: f64::from(i) * 1e3 + f64::from(j),
            touching: true,
            ..ContactHistory::default()
        }
    }

    /// The in-place sort and merge against a map from (i, j) to history: the new list is the
    /// candidates sorted by (i, j), each with its old history if it had one, at rest if not,
    /// for lists that grow, shrink, shift and keep nothing or everything.
    #[test]
    fn the_in_place_rebuild_keeps_exactly_the_histories_of_the_pairs_that_stay() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for trial in 0..400 {
            let bodies = rng.random_range(2..40u32);
            let all: Vec<(u32, u32)> = (0..bodies)
                .flat_map(|i| (i + 1..bodies).map(move |j| (i, j)))
                .collect();
            let (p_old, p_new) = (rng.random::<f64>(), rng.random::<f64>());
            let old: Vec<(u32, u32)> = all
                .iter()
                .copied()
                .filter(|_| rng.random::<f64>() < p_old)
                .collect();
            let mut new: Vec<(u32, u32)> = all
                .iter()
                .copied()
                .filter(|_| rng.random::<f64>() < p_new)
                .collect();
            let mut list = NeighborList::new(0.1);
            list.pairs = old
                .iter()
                .map(|&(i, j)| Pair {
                    i,
                    j,
                    image: [0.0, 0.0],
                    hist: marked(i, j),
                })
                .collect();
            // The cells give candidates in no particular order.
            for k in (1..new.len()).rev() {
                new.swap(k, rng.random_range(0..=k));
            }
            list.found = new
                .iter()
                .map(|&(i, j)| Candidate {
                    i,
                    j,
                    image: [j as f32, -(i as f32)],
                    src: Candidate::NEW,
                })
                .collect();
            list.sort_found(bodies as usize);
            list.merge_found();
            new.sort_unstable();
            let kept: std::collections::BTreeSet<_> = old.iter().copied().collect();
            assert_eq!(list.pairs.len(), new.len(), "trial {trial}");
            for (p, &(i, j)) in list.pairs.iter().zip(&new) {
                assert_eq!((p.i, p.j), (i, j), "trial {trial}");
                assert_eq!(p.image, [j as f32, -(i as f32)], "trial {trial}");
                let expected = if kept.contains(&(i, j)) {
                    marked(i, j)
                } else {
                    ContactHistory::default()
                };
                assert_eq!(p.hist, expected, "trial {trial}: ({i}, {j})");
            }
        }
    }
}
