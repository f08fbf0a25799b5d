//! Cell-linked-list neighbour search (rayon-parallel) producing a compressed row list of
//! neighbour indices for every owned particle. Neighbours may be owned or ghost particles.

use rayon::prelude::*;

use crate::Vector;

/// Rows of the list per chunk of owned particles (`NeighborList::chunks`).
const ROWS: usize = 1024;

/// Neighbours of owned particle i are `of(i)`, cell by cell in a fixed order and by
/// increasing global id within each cell (see `CellGrid::build`). The rows of owned
/// particles [c ROWS, (c + 1) ROWS) lie in `chunks[c]`, each chunk built by one task; the
/// chunks keep their memory from one search to the next (no fresh pages to fault in, no
/// serial copy into one array).
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    chunks: Vec<Vec<u32>>,
    /// Where row i lies in its chunk: `chunks[i / ROWS][bounds[i][0]..bounds[i][1]]`.
    bounds: Vec<[u32; 2]>,
    /// Neighbours in all rows.
    pairs: usize,
    /// Search radius the list was built with [m].
    pub radius: f64,
}

impl NeighborList {
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        let [s, e] = self.bounds[i];
        &self.chunks[i / ROWS][s as usize..e as usize]
    }

    /// The list with the given rows (tests and small problems).
    pub fn from_rows(rows: &[Vec<u32>], radius: f64) -> NeighborList {
        let mut list = NeighborList {
            radius,
            ..NeighborList::default()
        };
        for (c, block) in rows.chunks(ROWS).enumerate() {
            list.chunks.push(Vec::new());
            for row in block {
                let s = list.chunks[c].len() as u32;
                list.chunks[c].extend_from_slice(row);
                list.bounds.push([s, list.chunks[c].len() as u32]);
                list.pairs += row.len();
            }
        }
        list
    }

    /// Neighbours in all rows (each pair counted in both rows where both have one).
    pub fn pairs(&self) -> usize {
        self.pairs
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

/// `x.ceil() as usize` for x >= 0 without libm's ceil (a call on the baseline target).
#[inline(always)]
fn ceil_usize(x: f64) -> usize {
    let t = x as usize;
    t + usize::from((t as f64) < x)
}

/// Cells per search radius along the first axis, and along the others. A search visits, row
/// by row of cells (one index on every axis but the first), the cells that reach within the
/// radius of the particle itself (not of its cell): one contiguous run of cells per row,
/// however fine the cells along the first axis. Finer cells there cost nothing but cells;
/// finer cells across cost rows (at 8 and 2 the seed case's search takes 1.3x as long as at
/// 8 and 1). Against cubic cells of the whole radius (27 cells of r^3 for a sphere of
/// 4.19 r^3: 6.4 candidates per neighbour kept in 3D) the run along the first axis is cut
/// to the particle's own reach.
const SUB: [f64; 2] = [8.0, 1.0];

/// A uniform grid of cells of edge radius / SUB over the bounding box of the particles.
#[derive(Debug, Clone)]
pub struct CellGrid<const D: usize> {
    /// Global index of the first cell on each axis.
    origin: [i64; D],
    /// Cell edge along each axis [m].
    cell: [f64; D],
    inv_cell: [f64; D],
    /// The search radius the grid was built for [m].
    radius: f64,
    dims: [usize; D],
    /// Particles of cell c are `sorted[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    sorted: Vec<u32>,
    /// `pos[sorted[k]][a]` in `sorted_at[a]`: the coordinates in cell order, one array per
    /// axis, so that a search streams through the candidates of a cell range instead of
    /// gathering them by index.
    sorted_at: [Vec<f64>; D],
    /// Where particle j sits in `sorted`: `sorted[slot[j]] == j`, so that a search skips
    /// the particle itself by its place instead of testing every candidate against it.
    slot: Vec<u32>,
    cell_of: Vec<u32>,
    /// Scratch of the counting sort.
    fill: Vec<u32>,
}

impl<const D: usize> CellGrid<D> {
    /// Bins all particles in `pos` (owned and ghost) into cells of edges `radius / SUB`,
    /// for searches of that radius. Cells sit on one global grid (cell k spans
    /// [k h, (k + 1) h) on every axis, whatever the rank), and the particles of a cell are ordered by global
    /// id, so a neighbour list visits the same neighbours in the same order on any number of
    /// ranks and the sums over neighbours are bit-identical.
    pub fn build(pos: &[Vector<D>], ids: &[u64], radius: f64) -> CellGrid<D> {
        let mut grid = CellGrid::empty();
        grid.rebuild(pos, ids, radius);
        grid
    }

    /// A grid of no particles, to be `rebuild`.
    pub fn empty() -> CellGrid<D> {
        CellGrid {
            origin: [0; D],
            cell: [1.0; D],
            inv_cell: [1.0; D],
            radius: 0.0,
            dims: [1; D],
            start: vec![0, 0],
            sorted: Vec::new(),
            sorted_at: std::array::from_fn(|_| Vec::new()),
            slot: Vec::new(),
            cell_of: Vec::new(),
            fill: Vec::new(),
        }
    }

    /// `build` again over new positions, in the memory of the last one.
    pub fn rebuild(&mut self, pos: &[Vector<D>], ids: &[u64], radius: f64) {
        let cell: [f64; D] = std::array::from_fn(|k| radius / SUB[usize::from(k > 0)]);
        let inv_cell = cell.map(|h| 1.0 / h);
        let mut lo = [i64::MAX; D];
        let mut hi = [i64::MIN; D];
        for p in pos {
            for k in 0..D {
                let c = floor_i64(p[k] * inv_cell[k]);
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
        self.origin = lo;
        self.cell = cell;
        self.inv_cell = inv_cell;
        self.radius = radius;
        self.dims = dims;
        let mut cell_of = std::mem::take(&mut self.cell_of);
        cell_of.clear();
        cell_of.par_extend(pos.par_iter().map(|p| self.cell_index(p)));
        self.cell_of = cell_of;
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        for &c in &self.cell_of {
            self.start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.start);
        crate::placement::resize(&mut self.sorted, pos.len(), 0);
        for (i, &c) in self.cell_of.iter().enumerate() {
            self.sorted[self.fill[c as usize] as usize] = i as u32;
            self.fill[c as usize] += 1;
        }
        for c in 0..ncell {
            let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
            if b - a > 1 {
                self.sorted[a..b].sort_by_key(|&j| ids[j as usize]);
            }
        }
        crate::placement::resize(&mut self.slot, pos.len(), 0);
        for (k, &j) in self.sorted.iter().enumerate() {
            self.slot[j as usize] = k as u32;
        }
        for (a, at) in self.sorted_at.iter_mut().enumerate() {
            at.clear();
            at.par_extend(self.sorted.par_iter().map(|&j| pos[j as usize][a]));
        }
    }

    #[inline(always)]
    fn coords(&self, p: &Vector<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            let x = floor_i64(p[k] * self.inv_cell[k]) - self.origin[k];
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

    /// Writes the candidates `sorted[s..e]` to `out` from `end` on and returns the end past
    /// those closer to `p` than sqrt(r2), but for the one at `sorted[me]` (the searching
    /// particle's own slot, which is skipped where it falls in the range).
    #[inline(always)]
    fn scan(
        &self,
        (s, e): (usize, usize),
        p: &Vector<D>,
        r2: f64,
        me: usize,
        out: &mut [u32],
        end: usize,
    ) -> usize {
        if (s..e).contains(&me) {
            let end = self.scan_all((s, me), p, r2, out, end);
            self.scan_all((me + 1, e), p, r2, out, end)
        } else {
            self.scan_all((s, e), p, r2, out, end)
        }
    }

    /// Writes the candidates `sorted[s..e]` to `out` from `end` on and returns the end past
    /// those closer to `p` than sqrt(r2): branch-free, every candidate is written and only
    /// the kept ones are passed. `out` has room for all of them.
    #[inline(always)]
    fn scan_all(
        &self,
        (s, e): (usize, usize),
        p: &Vector<D>,
        r2: f64,
        out: &mut [u32],
        end: usize,
    ) -> usize {
        let n = e - s;
        let cols: [&[f64]; D] = std::array::from_fn(|a| &self.sorted_at[a][s..e]);
        let out = &mut out[end..end + n];
        let mut m = 0usize;
        for (k, &j) in self.sorted[s..e].iter().enumerate() {
            let mut d = 0.0;
            for a in 0..D {
                let t = cols[a][k] - p[a];
                d += t * t;
            }
            out[m] = j;
            m += usize::from(d < r2);
        }
        end + m
    }

    /// Calls `f(s, e)` for each contiguous range `sorted[s..e]` of the cells that reach
    /// within `radius` of point `p` (`for_each_run`).
    #[inline(always)]
    fn for_each_range_within(&self, p: &Vector<D>, radius: f64, mut f: impl FnMut(usize, usize)) {
        self.for_each_run(p, radius, |a, b| {
            f(self.start[a] as usize, self.start[b + 1] as usize);
        });
    }

    /// Calls `f(a, b)` for each run of cells a..=b along the first axis that holds every
    /// cell of its row within `radius` of point `p`, the slowest axis outermost: the first
    /// axis is contiguous in cell order, so each run is one contiguous range of `sorted`.
    /// A row (the cells of one index on every other axis) whose distance from `p` across
    /// those axes is `g` gets the cells that meet [p_0 - s, p_0 + s], s = sqrt(r^2 - g^2);
    /// rows at `g >= r` get none. The distances are taken a hair short (1e-9 of a cell) so
    /// that no rounding drops a cell that holds a particle within the radius.
    #[inline(always)]
    fn for_each_run(&self, p: &Vector<D>, radius: f64, mut f: impl FnMut(usize, usize)) {
        const SPAN: usize = 16;
        let c = self.coords(p);
        let r2 = radius * radius;
        let mut lo = [0usize; D];
        let mut hi = [0usize; D];
        for k in 0..D {
            let reach = ceil_usize(radius * self.inv_cell[k]);
            lo[k] = c[k].saturating_sub(reach);
            hi[k] = (c[k] + reach).min(self.dims[k] - 1);
        }
        // The squared distance from p to the cells of index x along axis k, taken a hair
        // short; kept per axis for the usual reach (SPAN cells), found afresh beyond.
        let gap2 = |k: usize, x: usize| -> f64 {
            let h = self.cell[k];
            let a = (self.origin[k] + x as i64) as f64 * h;
            let d = ((a - p[k]).max(p[k] - a - h).max(0.0) - 1e-9 * h).max(0.0);
            d * d
        };
        let mut g2 = [[0.0f64; SPAN]; D];
        for k in 1..D {
            for x in lo[k]..=hi[k].min(lo[k] + SPAN - 1) {
                g2[k][x - lo[k]] = gap2(k, x);
            }
        }
        let (h0, inv0, o0) = (self.cell[0], self.inv_cell[0], self.origin[0] as f64);
        // The cell of x along the first axis, clamped to the reach. The truncation is the
        // floor wherever it is not clamped (at or above 0), and the one rounding of the
        // difference is far inside the hair that widens the run.
        let first = |x: f64| -> usize {
            let k = (x * inv0 - o0) as i64;
            k.clamp(lo[0] as i64, hi[0] as i64) as usize
        };
        let mut idx = lo;
        loop {
            let mut g = 0.0;
            let mut base = 0usize;
            for k in (1..D).rev() {
                let x = idx[k] - lo[k];
                g += if x < SPAN { g2[k][x] } else { gap2(k, idx[k]) };
                base = base * self.dims[k] + idx[k];
            }
            if g < r2 {
                base *= self.dims[0];
                let s = (r2 - g).sqrt() + 1e-9 * h0;
                f(base + first(p[0] - s), base + first(p[0] + s));
            }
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

    /// Whether any cell that reaches within the grid's radius of point `p` is flagged in
    /// `flags` (from `cells_with`). None flagged means no flagged particle within the radius
    /// of `p`.
    pub fn near_flagged(&self, p: &Vector<D>, flags: &[bool]) -> bool {
        let mut any = false;
        self.for_each_run(p, self.radius, |a, b| {
            any |= flags[a..=b].iter().any(|&f| f)
        });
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
    let r2 = radius * radius;
    let nchunk = n_owned.div_ceil(ROWS);
    list.chunks.resize_with(nchunk, Vec::new);
    crate::placement::resize(&mut list.bounds, n_owned, [0, 0]);
    let pairs: usize = list
        .chunks
        .par_iter_mut()
        .zip(list.bounds.par_chunks_mut(ROWS))
        .enumerate()
        .map(|(c, (buf, bounds))| {
            let lo = c * ROWS;
            // The buffer only grows: entries past the last row are stale and never read.
            let mut end = 0usize;
            for (b, i) in bounds.iter_mut().zip(lo..) {
                let before = end;
                if !needs_row(i) {
                    *b = [before as u32; 2];
                    continue;
                }
                let pi = pos[i];
                // The ranges are found once (one per row of cells: 9 in 3D, at most 16 kept
                // here, more are found again), then scanned.
                let mut ranges = [(0usize, 0usize); 16];
                let (mut nrange, mut ncand) = (0, 0);
                grid.for_each_range_within(&pi, radius, |s, e| {
                    if nrange < ranges.len() {
                        ranges[nrange] = (s, e);
                    }
                    nrange += 1;
                    ncand += e - s;
                });
                if buf.len() < before + ncand {
                    // Only as long as this row needs: the capacity grows by doubling, the
                    // zeroed (resident) length does not run ahead of the entries.
                    buf.resize(before + ncand, 0);
                }
                let me = grid.slot[i] as usize;
                if nrange <= ranges.len() {
                    for &(s, e) in &ranges[..nrange] {
                        end = grid.scan((s, e), &pi, r2, me, buf, end);
                    }
                } else {
                    grid.for_each_range_within(&pi, radius, |s, e| {
                        end = grid.scan((s, e), &pi, r2, me, buf, end);
                    });
                }
                *b = [before as u32, end as u32];
            }
            end
        })
        .sum();
    list.pairs = pairs;
    list.radius = radius;
}

/// The list of every particle of `pos` (all owned, ids their indices) at radius `re`: the
/// neighbour set of the unit tests of the kernels.
#[cfg(test)]
pub(crate) fn list_of_all<const D: usize>(pos: &[Vector<D>], re: f64) -> NeighborList {
    let ids: Vec<u64> = (0..pos.len() as u64).collect();
    let grid = CellGrid::build(pos, &ids, re);
    let mut list = NeighborList::default();
    build_list(pos, pos.len(), re, &grid, &mut list, |_| true);
    list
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
        for x in [
            0.0,
            0.5,
            1.0,
            1.0 + 1e-15,
            2.999,
            3.0,
            8.0 * 1.05,
            1e15 + 0.5,
        ] {
            assert_eq!(ceil_usize(x), x.ceil() as usize, "x = {x}");
        }
    }

    /// A reproducible uniform generator on [0, 1) (a 64-bit LCG).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Random points in 2D, with the list's radius at the grid's and above it: the same
    /// set as a brute-force search.
    #[test]
    fn matches_brute_force_2d() {
        let mut rnd = uniform(987);
        let pos: Vec<Vector<2>> = (0..800)
            .map(|_| Vector::<2>::new(3.0 * rnd() - 1.0, rnd()))
            .collect();
        let ids: Vec<u64> = (0..pos.len() as u64).map(|i| (i * 7919) % 800).collect();
        let grid = CellGrid::build(&pos, &ids, 0.1);
        for r in [0.1, 0.137] {
            let mut list = NeighborList::default();
            build_list(&pos, pos.len(), r, &grid, &mut list, |_| true);
            for i in 0..pos.len() {
                let mut got: Vec<u32> = list.of(i).to_vec();
                got.sort();
                let want: Vec<u32> = (0..pos.len() as u32)
                    .filter(|&j| j as usize != i && (pos[j as usize] - pos[i]).norm() < r)
                    .collect();
                assert_eq!(got, want, "particle {i}, radius {r}");
            }
        }
    }

    #[test]
    fn matches_brute_force() {
        let mut pos = Vec::new();
        let mut rnd = uniform(12345);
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
