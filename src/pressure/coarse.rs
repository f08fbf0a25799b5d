//! The coarse space of the `two_level_additive` preconditioner, the same on any number of
//! ranks: aggregates are boxes of one global grid (not clusters grown over a rank's rows),
//! and A_c = P^T A P is summed exactly (fixed point, `fixed`) over the rows of every rank,
//! gathered on every rank and factorised there, so each rank holds the same A_c to the bit
//! and solves the same coarse system. With `pressure.reproducible` the restrictions P^T r
//! are exact sums too, and CG with this preconditioner gives the same bits on any number of
//! ranks and threads, as Jacobi's does.
//!
//! Boxes: the finest grid has cubes of side d_p (times a power of two on very long axes),
//! keyed by their integer coordinates, AXIS_BITS bits per axis. A solve merges them, one
//! axis at a time (x first, the vertical last), into aggregates of about BOX_ROWS rows,
//! and further while A_c has more than COARSE_MAX rows or its factorisation would cost
//! more than FACTOR_BUDGET flops per row of the system. A_c is factorised in skyline
//! storage (`skyline`), numbered with the axis of the most boxes slowest, so that its
//! profile is about one layer of boxes across the shortest extents wide.

use nalgebra::DVector;

use super::fixed::{self, Acc};
use super::ppe::CsrMatrix;
use super::precond::Aggregates;
use super::skyline::Skyline;
use crate::comm::Reduce;

/// Rows of an aggregate aimed at: the finest boxes (about one row each) merged
/// log2(BOX_ROWS) times. Smaller aggregates take fewer CG iterations and a larger coarse
/// system; at 16 rows the iterations hardly depend on the size of the system (33-40 a step
/// from 2,000 to 62,000 particles in `scripts/perf/precond`, docs/performance.md).
pub const BOX_ROWS: usize = 16;
/// Most aggregates of the coarse level.
pub const COARSE_MAX: usize = 8192;
/// Most flops of the coarse factorisation per row of the system (the factorisation is
/// replicated on every rank): beyond it the boxes are merged further.
pub const FACTOR_BUDGET: f64 = 100.0;

/// Bits of one axis's box coordinate in a key: three axes in 51 bits, so that a key is an
/// exact f64 and travels through the f64 refresh of the ghost columns.
pub const AXIS_BITS: u32 = 17;
const AXIS_MASK: u64 = (1 << AXIS_BITS) - 1;

/// The box of each unknown (matrix row) on the finest global grid.
#[derive(Debug, Clone, Default)]
pub struct Boxes {
    /// Number of axes (2 or 3).
    pub dim: usize,
    /// Key of each row's box.
    pub keys: Vec<u64>,
}

impl Boxes {
    /// Side of the finest boxes: d_p, doubled until every axis of the domain holds at most
    /// 2^AXIS_BITS boxes.
    pub fn side(dp: f64, lo: &[f64], hi: &[f64]) -> f64 {
        let mut h = dp;
        while lo
            .iter()
            .zip(hi)
            .any(|(l, u)| ((u - l) / h).ceil() > AXIS_MASK as f64)
        {
            h *= 2.0;
        }
        h
    }

    /// The key of the box of position `x`: periodic axes wrapped into the domain, the
    /// others clamped to it (walls and dummies beyond a face join the boxes at the face).
    pub fn key(x: &[f64], lo: &[f64], hi: &[f64], periodic: &[bool], side: f64) -> u64 {
        let mut key = 0;
        for k in 0..x.len() {
            let mut rel = x[k] - lo[k];
            if periodic.get(k).copied().unwrap_or(false) {
                rel = rel.rem_euclid(hi[k] - lo[k]);
            }
            let c = crate::neighbor::floor_i64(rel / side).clamp(0, AXIS_MASK as i64) as u64;
            key |= c << (AXIS_BITS * k as u32);
        }
        key
    }
}

/// The halvings of each axis after `level` merges: axis k is halved
/// (level + dim - 1 - k) / dim times (merge L -> L + 1 halves axis L mod dim).
fn shifts(level: u32, dim: usize) -> [u32; 3] {
    let mut s = [0; 3];
    for (k, sk) in s.iter_mut().enumerate().take(dim) {
        *sk = ((level + (dim - 1 - k) as u32) / dim as u32).min(63);
    }
    s
}

/// Box `key` of the finest grid after the halvings `s` (from `shifts`).
#[inline(always)]
fn merged(key: u64, s: &[u32; 3], dim: usize) -> u64 {
    let mut out = 0;
    for (k, sk) in s.iter().enumerate().take(dim) {
        let c = (key >> (AXIS_BITS * k as u32)) & AXIS_MASK;
        out |= (c >> sk) << (AXIS_BITS * k as u32);
    }
    out
}

/// A key with axis `axis` halved once more.
fn halve(key: u64, axis: usize) -> u64 {
    let sh = AXIS_BITS * axis as u32;
    let c = (key >> sh) & AXIS_MASK;
    (key & !(AXIS_MASK << sh)) | ((c >> 1) << sh)
}

/// Sorts entries (I, J, value) and sums those of one (I, J) exactly.
fn sum_duplicates(ent: &mut Vec<(u64, u64, i128)>) {
    ent.sort_unstable_by_key(|e| (e.0, e.1));
    let mut out: Vec<(u64, u64, i128)> = Vec::with_capacity(ent.len());
    for e in ent.drain(..) {
        match out.last_mut() {
            Some(l) if l.0 == e.0 && l.1 == e.1 => l.2 += e.2,
            _ => out.push(e),
        }
    }
    *ent = out;
}

/// The numbering of the aggregates `list` (sorted keys) for the factorisation: by their
/// coordinates with the axis of the fewest boxes fastest and that of the most slowest, so
/// that the profile is one layer across the shortest extents. Returns each aggregate's
/// number.
fn profile_order(list: &[u64], dim: usize) -> Vec<usize> {
    let coord = |k: u64, ax: usize| (k >> (AXIS_BITS * ax as u32)) & AXIS_MASK;
    let mut axes: Vec<(u64, usize)> = (0..dim)
        .map(|ax| {
            let (lo, hi) = list.iter().fold((u64::MAX, 0), |(lo, hi), &k| {
                (lo.min(coord(k, ax)), hi.max(coord(k, ax)))
            });
            (hi.saturating_sub(lo), ax)
        })
        .collect();
    axes.sort_unstable();
    let permuted = |k: u64| {
        axes.iter().enumerate().fold(0u64, |p, (slot, &(_, ax))| {
            p | (coord(k, ax) << (AXIS_BITS * slot as u32))
        })
    };
    let mut by: Vec<(u64, usize)> = list
        .iter()
        .enumerate()
        .map(|(g, &k)| (permuted(k), g))
        .collect();
    by.sort_unstable();
    let mut pos = vec![0; list.len()];
    for (p, &(_, g)) in by.iter().enumerate() {
        pos[g] = p;
    }
    pos
}

/// Flops of the skyline factorisation of the matrix with entries `ent` over the
/// aggregates `list`, numbered `pos`: the sum of half the squared lengths of its
/// profile's rows.
fn factor_flops(ent: &[(u64, u64, i128)], list: &[u64], pos: &[usize]) -> f64 {
    let mut first: Vec<usize> = (0..list.len()).collect();
    for e in ent {
        if let (Ok(g), Ok(h)) = (list.binary_search(&e.0), list.binary_search(&e.1)) {
            let (g, h) = (pos[g], pos[h]);
            if h < g {
                first[g] = first[g].min(h);
            }
        }
    }
    first
        .iter()
        .enumerate()
        .map(|(g, f)| {
            let w = (g - f + 1) as f64;
            0.5 * w * w
        })
        .sum()
}

/// Distinct row keys of sorted entries.
fn distinct_rows(ent: &[(u64, u64, i128)]) -> Vec<u64> {
    let mut v: Vec<u64> = ent.iter().map(|e| e.0).collect();
    v.dedup();
    v
}

/// This rank's entries of A_c at `level`, as words (I, J, high and low halves of the
/// fixed-point value at `scale`): for each row, its entries summed per column box in f64
/// in a fixed order (the same on any number of ranks), then each such partial added in
/// fixed point to its (row box, column box) entry. The column boxes
/// next to the row's (offsets of -1, 0, 1 per axis: 3^dim slots) are summed without a
/// search; others (boxes smaller than r_e, periodic images) through a short list.
fn local_entries(a: &CsrMatrix, key0: &[u64], level: u32, dim: usize, scale: f64) -> Vec<i64> {
    match dim {
        1 => local_entries_of::<1>(a, key0, level, scale),
        2 => local_entries_of::<2>(a, key0, level, scale),
        _ => local_entries_of::<3>(a, key0, level, scale),
    }
}

/// `local_entries` in `D` dimensions.
fn local_entries_of<const D: usize>(
    a: &CsrMatrix,
    key0: &[u64],
    level: u32,
    scale: f64,
) -> Vec<i64> {
    let dim = D;
    let n = a.nrows();
    let sh = shifts(level, dim);
    let keys: Vec<u64> = key0.iter().map(|&k| merged(k, &sh, dim)).collect();
    // The distinct row boxes (runs of one box removed first: rows come in cell order).
    let mut list = keys[..n].to_vec();
    list.dedup();
    list.sort_unstable();
    list.dedup();
    let slots = 3usize.pow(dim as u32);
    let centre = (slots - 1) / 2;
    // Slot of column box kj next to row box ki, if it is next to it.
    let slot = |ki: u64, kj: u64| -> Option<usize> {
        let (mut s, mut w, mut top) = (0, 1, 0);
        for k in 0..D {
            let sh = AXIS_BITS * k as u32;
            let d = (((kj >> sh) & AXIS_MASK) + 1).wrapping_sub((ki >> sh) & AXIS_MASK);
            top = top.max(d);
            s += d as usize * w;
            w *= 3;
        }
        (top <= 2).then_some(s)
    };
    // The key of slot s next to box ki.
    let key_of = |ki: u64, s: usize| -> u64 {
        let mut k = ki;
        let mut r = s;
        for ax in 0..dim {
            let sh = AXIS_BITS * ax as u32;
            let c = (((ki >> sh) & AXIS_MASK) + (r % 3) as u64).wrapping_sub(1) & AXIS_MASK;
            k = (k & !(AXIS_MASK << sh)) | (c << sh);
            r /= 3;
        }
        k
    };
    // Per local row box: the sums of its slots and which it has, and the other entries.
    let mut near = vec![0i128; list.len() * slots];
    let mut seen = vec![0u32; list.len()];
    let mut far: Vec<Vec<(u64, i128)>> = vec![Vec::new(); list.len()];
    // Four partial sums per slot (a row's entries k mod 4), so that runs of entries into one slot
    // do not wait on each other's additions.
    let mut acc = [[0.0f64; 27]; 4];
    let mut row: Vec<(u64, f64)> = Vec::with_capacity(16);
    let mut li = 0;
    for i in 0..n {
        let ki = keys[i];
        // Rows come in cell order, so a row's box is mostly its predecessor's.
        if list[li] != ki {
            li = list.binary_search(&ki).unwrap_or(0);
        }
        acc[0][centre] = a.diag[i];
        let mut mask = 1u32 << centre;
        row.clear();
        let e0 = a.row_ptr[i];
        for e in e0..a.row_ptr[i + 1] {
            let kj = keys.get(a.cols[e] as usize).copied().unwrap_or(ki);
            match slot(ki, kj) {
                Some(s) => {
                    // By the entry's place in its row, which is the same on any rank.
                    acc[(e - e0) & 3][s] += a.vals[e];
                    mask |= 1 << s;
                }
                None => match row.iter_mut().find(|t| t.0 == kj) {
                    Some(t) => t.1 += a.vals[e],
                    None => row.push((kj, a.vals[e])),
                },
            }
        }
        seen[li] |= mask;
        let nb = &mut near[li * slots..(li + 1) * slots];
        while mask != 0 {
            let s = mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let t = (acc[0][s] + acc[1][s]) + (acc[2][s] + acc[3][s]);
            acc.iter_mut().for_each(|a| a[s] = 0.0);
            nb[s] += fixed::to_fixed(t * scale);
        }
        for &(kj, t) in &row {
            let v = fixed::to_fixed(t * scale);
            match far[li].iter_mut().find(|e| e.0 == kj) {
                Some(e) => e.1 += v,
                None => far[li].push((kj, v)),
            }
        }
    }
    let mut out = Vec::new();
    let mut push = |ki: u64, kj: u64, v: i128| {
        out.extend([ki as i64, kj as i64, (v >> 64) as i64, v as u64 as i64]);
    };
    for (g, &ki) in list.iter().enumerate() {
        for s in 0..slots {
            if seen[g] & (1 << s) != 0 {
                push(ki, key_of(ki, s), near[g * slots + s]);
            }
        }
        for &(kj, v) in &far[g] {
            push(ki, kj, v);
        }
    }
    out
}

/// The coarse space: each row's aggregate and the Cholesky factorisation of A_c, the same
/// on every rank.
#[derive(Debug, Clone, Default)]
pub struct GlobalCoarse {
    aggs: Aggregates,
    /// Cholesky factorisation of A_c (aggregates numbered by `profile_order`); None: no
    /// coarse space.
    chol: Option<Skyline>,
}

impl std::ops::Deref for GlobalCoarse {
    type Target = Aggregates;
    fn deref(&self) -> &Aggregates {
        &self.aggs
    }
}

impl GlobalCoarse {
    /// Builds the coarse space of matrix `a` (this rank's rows, ghost columns past them)
    /// from the rows' boxes. `refresh` fills the ghost part of a vector of `n_ext` entries
    /// from the owners (the CG's refresh), which gives the ghost columns their boxes.
    /// `n_bound`: at least the global number of rows. Collective. Where the matrix is
    /// singular (no row with a non-zero row sum on any rank: a pure-Neumann PPE) the last
    /// aggregate is left out, which makes A_c regular; should the factorisation still fail,
    /// there is no coarse space (plain Jacobi), on every rank alike.
    pub fn new<R: Reduce>(
        a: &CsrMatrix,
        boxes: &Boxes,
        n_bound: u64,
        comm: &R,
        n_ext: usize,
        refresh: &mut impl FnMut(&mut [f64]),
    ) -> GlobalCoarse {
        let n = a.nrows();
        let dim = boxes.dim.clamp(1, 3);
        let mut kv = vec![0.0; n_ext.max(n)];
        for (v, k) in kv.iter_mut().zip(&boxes.keys) {
            *v = *k as f64;
        }
        refresh(&mut kv);
        let key0: Vec<u64> = kv.iter().map(|&v| v as u64).collect();
        let rows = comm.sum_u64(n as u64);
        let (mut bound, mut regular) = (0.0f64, false);
        for i in 0..n {
            let (mut sum, mut abs) = (a.diag[i], a.diag[i].abs());
            for v in &a.vals[a.row_ptr[i]..a.row_ptr[i + 1]] {
                sum += v;
                abs += v.abs();
            }
            bound = bound.max(abs);
            if sum.abs() > 1e-9 * a.diag[i].abs() {
                regular = true;
            }
        }
        let [bound, regular] = comm.max_n([bound, if regular { 1.0 } else { 0.0 }]);
        let scale = fixed::scale_for(bound, fixed::bits_for(n_bound), 0);
        let mut level = 64 - (BOX_ROWS as u64 - 1).leading_zeros();
        let words = comm.all_gather_i64_vec(&local_entries(a, &key0, level, dim, scale));
        let mut ent: Vec<(u64, u64, i128)> = words
            .chunks_exact(4)
            .map(|w| {
                let v = ((w[2] as i128) << 64) | (w[3] as u64 as i128);
                (w[0] as u64, w[1] as u64, v)
            })
            .collect();
        sum_duplicates(&mut ent);
        // Coarser boxes while A_c is too large or too dear to factorise.
        let mut list = distinct_rows(&ent);
        let mut pos = profile_order(&list, dim);
        while list.len() > 1
            && (list.len() > COARSE_MAX
                || factor_flops(&ent, &list, &pos) > FACTOR_BUDGET * rows as f64)
        {
            let axis = level as usize % dim;
            for e in ent.iter_mut() {
                e.0 = halve(e.0, axis);
                e.1 = halve(e.1, axis);
            }
            level += 1;
            sum_duplicates(&mut ent);
            list = distinct_rows(&ent);
            pos = profile_order(&list, dim);
        }
        let nc = list.len();
        let m = if regular > 0.0 {
            nc
        } else {
            nc.saturating_sub(1)
        };
        let index = |k: u64| {
            list.binary_search(&k)
                .ok()
                .map(|g| pos[g])
                .filter(|&g| g < m)
        };
        let mut lower = Vec::with_capacity(ent.len() / 2 + m);
        if scale > 0.0 {
            for &(ki, kj, v) in &ent {
                if let (Some(g), Some(h)) = (index(ki), index(kj)) {
                    if h <= g {
                        lower.push((g, h, fixed::from_fixed(v, scale)));
                    }
                }
            }
        }
        let chol = if m > 0 && !lower.is_empty() {
            Skyline::factor(m, lower.iter().copied())
        } else {
            None
        };
        let sh = shifts(level, dim);
        let agg = match chol {
            Some(_) => key0[..n]
                .iter()
                .map(|&k| index(merged(k, &sh, dim)).map_or(u32::MAX, |g| g as u32))
                .collect(),
            None => vec![u32::MAX; n],
        };
        let m = if chol.is_some() { m } else { 0 };
        GlobalCoarse {
            aggs: Aggregates::new(agg, m),
            chol,
        }
    }

    /// No coarse space over `n` rows (Jacobi's CG).
    pub fn none(n: usize) -> GlobalCoarse {
        GlobalCoarse {
            aggs: Aggregates::none(n),
            chol: None,
        }
    }

    /// Fixed-point partial sums per aggregate of the values `rc` of rows i0.. (at most
    /// SUM_CHUNK of them) at `scale`.
    pub fn restrict_chunk_fixed(&self, i0: usize, rc: &[f64], scale: f64) -> Vec<Acc> {
        if self.is_empty() {
            return Vec::new();
        }
        let mut s = vec![Acc::default(); self.len()];
        for (k, v) in rc.iter().enumerate() {
            if let Some(g) = self.aggregate_of(i0 + k) {
                s[g].add(v * scale);
            }
        }
        s
    }

    /// f64 partial sums per aggregate of the values `rc` of rows i0.., in row order.
    pub fn restrict_chunk_f64(&self, i0: usize, rc: &[f64]) -> Vec<f64> {
        if self.is_empty() {
            return Vec::new();
        }
        let mut s = vec![0.0; self.len()];
        for (k, v) in rc.iter().enumerate() {
            if let Some(g) = self.aggregate_of(i0 + k) {
                s[g] += v;
            }
        }
        s
    }

    /// This rank's fixed-point sums per aggregate from chunk partials.
    pub fn combine_fixed<'a>(&self, parts: impl Iterator<Item = &'a Vec<Acc>>) -> Vec<i128> {
        let mut s = vec![0i128; self.len()];
        for p in parts {
            for (sg, acc) in s.iter_mut().zip(p) {
                *sg += acc.value();
            }
        }
        s
    }

    /// This rank's f64 sums per aggregate from chunk partials, in chunk order.
    pub fn combine_f64<'a>(&self, parts: impl Iterator<Item = &'a Vec<f64>>) -> Vec<f64> {
        let mut s = vec![0.0; self.len()];
        for p in parts {
            for (sg, v) in s.iter_mut().zip(p) {
                *sg += v;
            }
        }
        s
    }

    /// v + (P c)_i, or v itself for a row without an aggregate.
    #[inline(always)]
    pub fn plus(&self, c: &DVector<f64>, i: usize, v: f64) -> f64 {
        match self.aggregate_of(i) {
            Some(g) => v + c[g],
            None => v,
        }
    }

    /// The global f64 sums per aggregate of chunk partials (this rank's in chunk order,
    /// then reduced over the ranks; nothing to reduce without a coarse space). Collective.
    pub fn reduce_f64<'a, R: Reduce>(
        &self,
        parts: impl Iterator<Item = &'a Vec<f64>>,
        comm: &R,
    ) -> DVector<f64> {
        if self.is_empty() {
            return DVector::zeros(0);
        }
        DVector::from_vec(comm.sum_f64_vec(&self.combine_f64(parts)))
    }

    /// s <- A_c^-1 s.
    pub fn solve(&self, s: &mut DVector<f64>) {
        if let Some(ch) = self.chol.as_ref() {
            ch.solve(s.as_mut_slice());
        }
    }

    /// z = D^-1 r + P A_c^-1 P^T r over this rank's rows, with P^T r an f64 sum reduced over
    /// the ranks (the unfused form of what `cg::solve` does in its loops). Collective.
    pub fn apply<R: Reduce>(&self, a: &CsrMatrix, r: &[f64], z: &mut [f64], comm: &R) {
        let local = self.restrict_chunk_f64(0, r);
        let mut s = DVector::from_vec(comm.sum_f64_vec(&local));
        self.solve(&mut s);
        for (i, zi) in z.iter_mut().enumerate() {
            *zi = r[i] / a.diag[i] + self.value(&s, i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::comm::Comm;

    /// The 5-point Laplacian on an m x m grid (row j m + i at box (i, j)), with a Dirichlet
    /// bottom row unless `neumann`, and the grid's boxes.
    fn grid(m: usize, neumann: bool) -> (CsrMatrix, Boxes) {
        let mut a = CsrMatrix::default();
        a.row_ptr.push(0);
        for j in 0..m {
            for i in 0..m {
                let mut d = 0.0;
                for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii >= 0 && jj >= 0 && (ii as usize) < m && (jj as usize) < m {
                        a.cols.push((jj as usize * m + ii as usize) as u32);
                        a.vals.push(-1.0);
                        d += 1.0;
                    } else if jj < 0 && !neumann {
                        d += 1.0;
                    }
                }
                a.diag.push(d);
                a.row_ptr.push(a.cols.len());
            }
        }
        let keys = (0..(m * m) as u64)
            .map(|r| (r % m as u64) | ((r / m as u64) << AXIS_BITS))
            .collect();
        (a, Boxes { dim: 2, keys })
    }

    #[test]
    fn aggregates_hold_box_rows_and_a_neumann_matrix_loses_one() {
        let comm = Comm::serial();
        let n_of = |a: &CsrMatrix| a.nrows() as u64;
        for (m, neumann) in [(64, false), (64, true)] {
            let (a, boxes) = grid(m, neumann);
            let c = GlobalCoarse::new(&a, &boxes, n_of(&a), &comm, a.nrows(), &mut |_| {});
            // 16-cell boxes (4 x 4) tile the 64 x 64 grid: 256 aggregates, one fewer
            // without a Dirichlet row, whose rows then have none.
            let want = if neumann { 255 } else { 256 };
            assert_eq!(c.len(), want, "neumann {neumann}");
            let mut size = vec![0; c.len()];
            let mut without = 0;
            for i in 0..a.nrows() {
                match c.aggregate_of(i) {
                    Some(g) => size[g] += 1,
                    None => without += 1,
                }
            }
            assert!(size.iter().all(|&k| k == BOX_ROWS), "{size:?}");
            assert_eq!(without, if neumann { BOX_ROWS } else { 0 });
        }
    }

    #[test]
    fn boxes_are_merged_while_the_factorisation_would_cost_too_much() {
        // A 512 x 512 grid in 16-cell boxes: 16,384 aggregates, above COARSE_MAX and with a
        // profile of 128 boxes, so the boxes are merged until both limits hold.
        let comm = Comm::serial();
        let (a, boxes) = grid(512, false);
        let n = a.nrows();
        let c = GlobalCoarse::new(&a, &boxes, n as u64, &comm, n, &mut |_| {});
        assert!(
            c.len() <= COARSE_MAX && c.len() >= COARSE_MAX / 4,
            "{}",
            c.len()
        );
        // The coarse solve is that of P^T A P: for r = A P e_g, z's coarse part is e_g.
        let g = c.len() / 2;
        let pe: Vec<f64> = (0..n)
            .map(|i| c.value(&DVector::from_fn(c.len(), |k, _| f64::from(k == g)), i))
            .collect();
        let r: Vec<f64> = (0..n).map(|i| a.row_times(i, &pe)).collect();
        let mut s = DVector::from_vec(comm.sum_f64_vec(&c.restrict_chunk_f64(0, &r)));
        c.solve(&mut s);
        for (k, v) in s.iter().enumerate() {
            let want = f64::from(k == g);
            assert!(
                (v - want).abs() < 1e-9,
                "coarse unknown {k}: {v} against {want}"
            );
        }
    }

    #[test]
    fn merging_halves_one_axis_at_a_time() {
        let key = |c: [u64; 3]| c[0] | (c[1] << AXIS_BITS) | (c[2] << (2 * AXIS_BITS));
        let k = key([13, 7, 5]);
        let at = |level: u32, dim: usize| merged(k, &shifts(level, dim), dim);
        assert_eq!(at(0, 3), k);
        assert_eq!(at(1, 3), key([6, 7, 5]));
        assert_eq!(at(3, 3), key([6, 3, 2]));
        assert_eq!(at(4, 3), key([3, 3, 2]));
        // In 2D the axes alternate and a third coordinate is not kept.
        assert_eq!(at(3, 2), key([3, 3, 0]));
        for level in 0..9u32 {
            assert_eq!(halve(at(level, 3), level as usize % 3), at(level + 1, 3));
        }
        let (lo, hi) = ([0.0, 0.0], [1.0, 0.5]);
        assert_eq!(
            Boxes::key(&[0.35, 0.2], &lo, &hi, &[false, false], 0.1),
            key([3, 2, 0])
        );
        // Periodic axes wrap, the others clamp.
        assert_eq!(
            Boxes::key(&[1.05, -0.01], &lo, &hi, &[true, false], 0.1),
            key([0, 0, 0])
        );
        assert_eq!(Boxes::side(1e-6, &lo, &hi), 1e-6 * 8.0);
    }
}
