//! Link cells: a counting sort of particles into a grid of cells at least one interaction range
//! wide, wrapped along periodic axes.

use crate::boundary::Periodic;
use crate::math::{Real, Vec2};

/// One axis of the cell grid.
#[derive(Debug, Clone, Copy)]
struct Axis {
    origin: Real,
    size: Real,
    count: usize,
    periodic: bool,
}

impl Axis {
    /// `max_count` caps the cells of an open axis so that one particle flying far away cannot
    /// blow the grid up; cells then grow beyond `range`, which stays correct.
    fn new(period: Option<Real>, lo: Real, hi: Real, range: Real, max_count: usize) -> Self {
        match period {
            Some(l) => {
                let count = ((l / range).floor() as usize).max(1);
                Self {
                    origin: 0.0,
                    size: l / count as Real,
                    count,
                    periodic: true,
                }
            }
            None => {
                let extent = hi - lo;
                let count = ((extent / range).floor() as usize + 1).clamp(1, max_count);
                Self {
                    origin: lo,
                    size: range.max(extent / count as Real * (1.0 + 1e-12)),
                    count,
                    periodic: false,
                }
            }
        }
    }

    #[inline]
    fn index(&self, x: Real) -> usize {
        // Truncation is floor from 0 up, and below 0 both clamp to the first cell.
        let k = ((x - self.origin) / self.size).max(0.0);
        (k as usize).min(self.count - 1)
    }

    /// Neighbour cell `k + dk`, wrapped or `None` outside an open axis.
    #[inline]
    fn offset(&self, k: usize, dk: isize) -> Option<usize> {
        let m = k as isize + dk;
        if self.periodic {
            Some(m.rem_euclid(self.count as isize) as usize)
        } else if m >= 0 && (m as usize) < self.count {
            Some(m as usize)
        } else {
            None
        }
    }
}

/// Particles sorted by cell; reused between builds (no allocation once warm).
#[derive(Debug, Clone, Default)]
pub struct CellGrid {
    axes: Option<[Axis; 2]>,
    /// `start[c]..start[c+1]` indexes `order` for the particles in cell c.
    start: Vec<u32>,
    order: Vec<u32>,
    cell_of: Vec<u32>,
    fill: Vec<u32>,
}

impl CellGrid {
    /// Heap bytes the grid holds (its buffers' capacities).
    pub(crate) fn heap_bytes(&self) -> usize {
        [&self.start, &self.order, &self.cell_of, &self.fill]
            .iter()
            .map(|v| crate::math::vec_bytes(v))
            .sum()
    }

    /// Whether the grid can enumerate each unordered cell pair once: a periodic axis needs at
    /// least three cells. Otherwise (a period below three interaction ranges: small test boxes)
    /// the caller falls back to the O(N²) search at each rebuild.
    pub fn fits(periodic: &Periodic, range: Real) -> bool {
        let ok = |l: Option<Real>| l.is_none_or(|l| l / range >= 3.0);
        ok(periodic.lx) && ok(periodic.ly)
    }

    /// Sort `pos` into cells of side ≥ `range`.
    pub fn build(&mut self, pos: &[Vec2], periodic: &Periodic, range: Real) {
        let (mut lo, mut hi) = (
            Vec2::repeat(Real::INFINITY),
            Vec2::repeat(Real::NEG_INFINITY),
        );
        for p in pos {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        let cap = 2 * (pos.len() as Real).sqrt() as usize + 2;
        let ax = [
            Axis::new(periodic.lx, lo.x, hi.x, range, cap),
            Axis::new(periodic.ly, lo.y, hi.y, range, cap),
        ];
        let ncell = ax[0].count * ax[1].count;
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        self.cell_of.clear();
        self.cell_of.reserve_exact(pos.len());
        for p in pos {
            let w = periodic.wrap(*p);
            let c = ax[0].index(w.x) + ax[0].count * ax[1].index(w.y);
            self.cell_of.push(c as u32);
            self.start[c + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        self.order.clear();
        self.order.resize(pos.len(), 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.start[..ncell]);
        for (k, &c) in self.cell_of.iter().enumerate() {
            self.order[self.fill[c as usize] as usize] = k as u32;
            self.fill[c as usize] += 1;
        }
        self.axes = Some(ax);
    }

    /// Calls `f(a, b)` once for every unordered pair of particles in the same or adjacent cells
    /// (half stencil: self, east, north-west, north, north-east).
    pub fn for_each_candidate(&self, mut f: impl FnMut(u32, u32)) {
        let Some(ax) = self.axes else { return };
        const STENCIL: [(isize, isize); 4] = [(1, 0), (-1, 1), (0, 1), (1, 1)];
        for cy in 0..ax[1].count {
            for cx in 0..ax[0].count {
                let c = cx + ax[0].count * cy;
                let own = &self.order[self.start[c] as usize..self.start[c + 1] as usize];
                for (k, &a) in own.iter().enumerate() {
                    for &b in &own[k + 1..] {
                        f(a, b);
                    }
                }
                for (dx, dy) in STENCIL {
                    let (Some(nx), Some(ny)) = (ax[0].offset(cx, dx), ax[1].offset(cy, dy)) else {
                        continue;
                    };
                    let n = nx + ax[0].count * ny;
                    let other = &self.order[self.start[n] as usize..self.start[n + 1] as usize];
                    for &a in own {
                        for &b in other {
                            f(a, b);
                        }
                    }
                }
            }
        }
    }
}
