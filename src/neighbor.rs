//! Cell-linked-list neighbour search (rayon-parallel) producing a compressed row list of
//! neighbour indices for every owned particle. Neighbours may be owned or ghost particles.

use rayon::prelude::*;

use crate::Vector;

/// Neighbours of owned particle i are `indices[offsets[i]..offsets[i + 1]]`, cell by cell
/// in a fixed order and by increasing global id within each cell (see `CellGrid::build`).
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    pub offsets: Vec<usize>,
    pub indices: Vec<u32>,
    /// Search radius the list was built with [m].
    pub radius: f64,
}

impl NeighborList {
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.indices[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Calls `f(j, r_ij, |r_ij|^2, w_ij)` for every neighbour j of i closer than `re`, with
    /// r_ij = r_j - r_i and the MPS weight w_ij = re / |r_ij| - 1.
    #[inline(always)]
    pub fn for_each_within<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        re: f64,
        mut f: impl FnMut(usize, Vector<D>, f64, f64),
    ) {
        let pi = pos[i];
        for &j in self.of(i) {
            let j = j as usize;
            let rij = pos[j] - pi;
            let r2 = rij.norm_squared();
            let r = r2.sqrt();
            if r >= re {
                continue;
            }
            f(j, rij, r2, re / r - 1.0);
        }
    }
}

/// `x.floor() as i64` (saturating, NaN to 0) without the call to libm's floor that the
/// baseline x86-64 target makes of it: the truncation, one lower where it rounded up.
#[inline(always)]
pub fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    t.saturating_sub(i64::from(t as f64 > x))
}

/// A uniform grid of cubic cells of edge `cell` over the bounding box of the particles.
#[derive(Debug, Clone)]
pub struct CellGrid<const D: usize> {
    /// Global index of the first cell on each axis.
    origin: [i64; D],
    inv_cell: f64,
    dims: [usize; D],
    /// Particles of cell c are `sorted[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    sorted: Vec<u32>,
    /// `pos[sorted[k]]`: the positions in cell order, so that a search streams through
    /// the candidates of a cell range instead of gathering them by index.
    sorted_pos: Vec<Vector<D>>,
    cell_of: Vec<u32>,
}

impl<const D: usize> CellGrid<D> {
    /// Bins all particles in `pos` (owned and ghost) into cells of edge `cell`. Cells sit
    /// on one global grid (cell k spans [k cell, (k + 1) cell) on every axis, whatever the
    /// rank), and the particles of a cell are ordered by global id, so a neighbour list
    /// visits the same neighbours in the same order on any number of ranks and the sums
    /// over neighbours are bit-identical.
    pub fn build(pos: &[Vector<D>], ids: &[u64], cell: f64) -> CellGrid<D> {
        let inv_cell = 1.0 / cell;
        let mut lo = [i64::MAX; D];
        let mut hi = [i64::MIN; D];
        for p in pos {
            for k in 0..D {
                let c = floor_i64(p[k] * inv_cell);
                lo[k] = lo[k].min(c);
                hi[k] = hi[k].max(c);
            }
        }
        if pos.is_empty() {
            lo = [0; D];
            hi = [0; D];
        }
        let mut dims = [1usize; D];
        for k in 0..D {
            dims[k] = (hi[k] - lo[k]) as usize + 1;
        }
        let ncell: usize = dims.iter().product();
        let mut grid = CellGrid {
            origin: lo,
            inv_cell,
            dims,
            start: vec![0; ncell + 1],
            sorted: vec![0; pos.len()],
            sorted_pos: Vec::new(),
            cell_of: vec![0; pos.len()],
        };
        grid.cell_of = pos.par_iter().map(|p| grid.cell_index(p)).collect();
        for &c in &grid.cell_of {
            grid.start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            grid.start[c + 1] += grid.start[c];
        }
        let mut fill = grid.start.clone();
        for (i, &c) in grid.cell_of.iter().enumerate() {
            grid.sorted[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        for c in 0..ncell {
            let (a, b) = (grid.start[c] as usize, grid.start[c + 1] as usize);
            if b - a > 1 {
                grid.sorted[a..b].sort_by_key(|&j| ids[j as usize]);
            }
        }
        grid.sorted_pos = grid.sorted.par_iter().map(|&j| pos[j as usize]).collect();
        grid
    }

    #[inline(always)]
    fn coords(&self, p: &Vector<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            let x = floor_i64(p[k] * self.inv_cell) - self.origin[k];
            c[k] = (x.max(0) as usize).min(self.dims[k] - 1);
        }
        c
    }

    #[inline(always)]
    fn cell_index(&self, p: &Vector<D>) -> u32 {
        let c = self.coords(p);
        let mut idx = 0usize;
        for k in (0..D).rev() {
            idx = idx * self.dims[k] + c[k];
        }
        idx as u32
    }

    /// Calls `f(j)` for every particle j in the cells adjacent to the cell of point `p`.
    #[inline(always)]
    pub fn for_each_candidate(&self, p: &Vector<D>, mut f: impl FnMut(u32)) {
        self.for_each_range(p, |s, e| {
            for &j in &self.sorted[s..e] {
                f(j);
            }
        });
    }

    /// Calls `f(j, r_j)` for every particle j in the cells adjacent to the cell of point
    /// `p`, in the order of `for_each_candidate`, reading the positions from the grid's
    /// cell-ordered copy.
    #[inline(always)]
    pub fn for_each_candidate_pos(&self, p: &Vector<D>, mut f: impl FnMut(u32, &Vector<D>)) {
        self.for_each_range(p, |s, e| {
            for (&j, q) in self.sorted[s..e].iter().zip(&self.sorted_pos[s..e]) {
                f(j, q);
            }
        });
    }

    /// Calls `f(s, e)` for each contiguous range `sorted[s..e]` of the cells adjacent to
    /// the cell of point `p`.
    #[inline(always)]
    pub fn for_each_range(&self, p: &Vector<D>, mut f: impl FnMut(usize, usize)) {
        self.for_each_run(p, |a, b| {
            f(self.start[a] as usize, self.start[b + 1] as usize);
        });
    }

    /// Calls `f(a, b)` for each run of cells a..=b adjacent to the cell of point `p` along
    /// the first axis, the slowest axis outermost: the first axis is contiguous in cell
    /// order, so each run is one contiguous range of `sorted`.
    #[inline(always)]
    fn for_each_run(&self, p: &Vector<D>, mut f: impl FnMut(usize, usize)) {
        let c = self.coords(p);
        let mut lo = [0usize; D];
        let mut hi = [0usize; D];
        for k in 0..D {
            lo[k] = c[k].saturating_sub(1);
            hi[k] = (c[k] + 1).min(self.dims[k] - 1);
        }
        let mut idx = lo;
        loop {
            let mut base = 0usize;
            for k in (1..D).rev() {
                base = base * self.dims[k] + idx[k];
            }
            base *= self.dims[0];
            f(base + lo[0], base + hi[0]);
            let mut k = 1;
            loop {
                if k == D {
                    return;
                }
                idx[k] += 1;
                if idx[k] <= hi[k] {
                    break;
                }
                idx[k] = lo[k];
                k += 1;
            }
        }
    }

    /// Per cell: whether it holds a particle with `pred(j)` (owned or ghost).
    pub fn cells_with(&self, pred: impl Fn(usize) -> bool + Sync) -> Vec<bool> {
        (0..self.start.len() - 1)
            .into_par_iter()
            .with_min_len(4096)
            .map(|c| {
                let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
                self.sorted[a..b].iter().any(|&j| pred(j as usize))
            })
            .collect()
    }

    /// Whether any cell adjacent to the cell of point `p` is flagged in `flags` (from
    /// `cells_with`). None flagged means no flagged particle within one cell edge of `p`.
    pub fn near_flagged(&self, p: &Vector<D>, flags: &[bool]) -> bool {
        let mut any = false;
        self.for_each_run(p, |a, b| any |= flags[a..=b].iter().any(|&f| f));
        any
    }

    /// A permutation of the first `n` particles that orders them by cell (for locality).
    pub fn cell_order(&self, n: usize) -> Vec<usize> {
        self.sorted
            .iter()
            .map(|&j| j as usize)
            .filter(|&j| j < n)
            .collect()
    }
}

/// Builds the neighbour list of the first `n_owned` particles of `pos` against all of `pos`
/// for the search radius `radius`. Particles with `needs_row(i) == false` get an empty row
/// (they are still found as neighbours of others).
pub fn build_list<const D: usize>(
    pos: &[Vector<D>],
    n_owned: usize,
    radius: f64,
    grid: &CellGrid<D>,
    list: &mut NeighborList,
    needs_row: impl Fn(usize) -> bool + Sync,
) {
    const CHUNK: usize = 1024;
    let r2 = radius * radius;
    let nchunk = n_owned.div_ceil(CHUNK);
    let parts: Vec<(Vec<u32>, Vec<u32>)> = (0..nchunk)
        .into_par_iter()
        .map(|c| {
            let lo = c * CHUNK;
            let hi = (lo + CHUNK).min(n_owned);
            let mut counts = Vec::with_capacity(hi - lo);
            let mut idx = Vec::with_capacity((hi - lo) * 64);
            for (i, &pi) in pos.iter().enumerate().take(hi).skip(lo) {
                let before = idx.len();
                if !needs_row(i) {
                    counts.push(0);
                    continue;
                }
                // Branch-free: every candidate is written, and the end advances past the
                // ones within the radius only (in 3D the sphere of r_e fills 4.19 of the 27 cell
                // volumes, so about one candidate in six is kept).
                let mut ncand = 0;
                grid.for_each_range(&pi, |s, e| ncand += e - s);
                idx.resize(before + ncand, 0);
                let mut end = before;
                grid.for_each_candidate_pos(&pi, |j, q| {
                    idx[end] = j;
                    end += usize::from(j as usize != i && (q - pi).norm_squared() < r2);
                });
                idx.truncate(end);
                counts.push((end - before) as u32);
            }
            (counts, idx)
        })
        .collect();
    list.offsets.clear();
    list.offsets.reserve(n_owned + 1);
    list.offsets.push(0);
    list.indices.clear();
    let total: usize = parts.iter().map(|p| p.1.len()).sum();
    list.indices.reserve(total);
    let mut acc = 0usize;
    for (counts, idx) in &parts {
        for &c in counts {
            acc += c as usize;
            list.offsets.push(acc);
        }
        list.indices.extend_from_slice(idx);
    }
    list.radius = radius;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floor_matches_libm() {
        for x in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999,
            -2.999,
            1e15 + 0.5,
            -1e15 - 0.5,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            4.5e18,
            -9.3e18,
        ] {
            assert_eq!(floor_i64(x), x.floor() as i64, "x = {x}");
        }
    }

    #[test]
    fn matches_brute_force() {
        let mut pos = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..600 {
            pos.push(Vector::<3>::new(rnd(), 2.0 * rnd(), rnd()));
        }
        let r = 0.21;
        let ids: Vec<u64> = (0..pos.len() as u64).rev().collect();
        let grid = CellGrid::build(&pos, &ids, r);
        let mut list = NeighborList::default();
        build_list(&pos, 500, r, &grid, &mut list, |i| i != 7);
        assert!(list.of(7).is_empty());
        for i in (0..500).filter(|&i| i != 7) {
            let mut got: Vec<u32> = list.of(i).to_vec();
            got.sort();
            let want: Vec<u32> = (0..pos.len() as u32)
                .filter(|&j| j as usize != i && (pos[j as usize] - pos[i]).norm() < r)
                .collect();
            assert_eq!(got, want, "particle {i}");
        }
        let order = grid.cell_order(500);
        let mut o = order.clone();
        o.sort();
        assert_eq!(o, (0..500).collect::<Vec<_>>());
        // Flag one particle in forty: a point with no flagged cell next to its own has no
        // flagged particle within r, and one with a flagged particle within r is near.
        let flagged = |j: usize| j % 40 == 3;
        let flags = grid.cells_with(flagged);
        let (mut near, mut far) = (0, 0);
        for i in 0..pos.len() {
            let close = (0..pos.len()).any(|j| flagged(j) && (pos[j] - pos[i]).norm() < r);
            if grid.near_flagged(&pos[i], &flags) {
                near += 1;
            } else {
                assert!(!close, "particle {i} has a flagged particle within r");
                far += 1;
            }
        }
        assert!(near > 0 && far > 0, "near {near}, far {far}");
    }
}
