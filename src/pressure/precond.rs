//! Preconditioners of the pressure CG, chosen by name (`pressure.preconditioner`):
//! - `jacobi`: z = D^-1 r (the default; fused into the CG loops, and the iterates are
//!   bit-identical on any number of ranks);
//! - `ssor`: block symmetric Gauss-Seidel (SSOR with omega = 1) over blocks of
//!   `SSOR_BLOCK` consecutive rows of a rank (couplings across blocks and ranks dropped, so
//!   the blocks run in parallel and M stays symmetric positive definite):
//!   M = (D + L) D^-1 (D + U) per block. The blocks follow the rank's row order, so results
//!   depend on the number of ranks (not on the number of threads);
//! - `two_level`: damped Jacobi smoothing around an exact coarse solve on aggregates of
//!   the rank's rows (`TwoLevel`): the coarse space removes the smooth error that Jacobi
//!   leaves, so the iterations grow far less with the size of the system. Couplings to
//!   other ranks are dropped in it, so results depend on the number of ranks;
//! - `two_level_additive`: a coarse solve added to Jacobi instead of wrapped in
//!   smoothing, z = D^-1 r + P A_c^-1 P^T r: more iterations than `two_level`, but each
//!   costs one matrix-vector product instead of three (`cg::solve` fuses its loops as it
//!   does Jacobi's). Its coarse space is global (`coarse::GlobalCoarse`: boxes of one
//!   grid, A_c summed exactly over all ranks), so with `pressure.reproducible` results are
//!   bit-identical on any number of ranks, as Jacobi's are.

use std::collections::VecDeque;

use nalgebra::{Cholesky, DMatrix, DVector, Dyn};
use rayon::prelude::*;

use super::ppe::CsrMatrix;

/// Rows per SSOR block.
pub const SSOR_BLOCK: usize = 4096;

pub use crate::config::Preconditioner;

impl Preconditioner {
    /// Prepares the preconditioner for matrix `a` (SSOR: the in-block lower and upper
    /// triangles, split once per solve so that each sweep reads only its half).
    /// `n_ext`: the length of a vector with the matrix's ghost columns.
    pub fn setup(self, a: &CsrMatrix, n_ext: usize) -> Factors {
        match self {
            // The additive form's coarse space needs the rows' boxes and the ranks
            // (`coarse::GlobalCoarse::new`); `cg::solve` builds it and fuses the loops.
            // BoomerAMG's hierarchy is `boomeramg::BoomerAmg`'s, and pressure::step gives it
            // its own CG (`cg::solve_with`): `cg::solve` never sees it, nor `auto`, which
            // Simulation::new resolves (and `cg::solve` would take as two_level_additive).
            Preconditioner::Jacobi
            | Preconditioner::TwoLevelAdditive
            | Preconditioner::Boomeramg
            | Preconditioner::Auto => Factors::default(),
            Preconditioner::Ssor => Factors {
                blocks: (0..a.nrows().div_ceil(SSOR_BLOCK))
                    .into_par_iter()
                    .map(|b| SsorBlock::new(a, b * SSOR_BLOCK))
                    .collect(),
                ..Default::default()
            },
            Preconditioner::TwoLevel => Factors {
                two_level: Some(TwoLevel::new(a, n_ext)),
                ..Default::default()
            },
        }
    }

    /// z = M^-1 r over the rows of `a` (ghost columns are not read), with `f` from `setup`.
    /// For `TwoLevelAdditive` this is its Jacobi part only: the coarse part is
    /// `coarse::GlobalCoarse::apply`, and `cg::solve` fuses both into its loops.
    pub fn apply(self, a: &CsrMatrix, f: &mut Factors, r: &[f64], z: &mut [f64]) {
        match self {
            Preconditioner::Jacobi
            | Preconditioner::TwoLevelAdditive
            | Preconditioner::Boomeramg
            | Preconditioner::Auto => {
                z.par_iter_mut()
                    .zip(r.par_iter())
                    .zip(a.diag.par_iter())
                    .for_each(|((z, r), d)| *z = r / d);
            }
            Preconditioner::Ssor => {
                z.par_chunks_mut(SSOR_BLOCK)
                    .zip(f.blocks.par_iter())
                    .for_each(|(zb, blk)| blk.apply(&a.diag, r, zb));
            }
            Preconditioner::TwoLevel => {
                if let Some(t) = f.two_level.as_mut() {
                    t.apply(a, r, z);
                }
            }
        }
    }
}

/// What `Preconditioner::setup` prepares.
#[derive(Debug, Clone, Default)]
pub struct Factors {
    blocks: Vec<SsorBlock>,
    two_level: Option<TwoLevel>,
}

/// Most aggregates of the coarse level: its dense Cholesky factorisation costs
/// COARSE_MAX^3 / 3 flops per solve (14 ms here at 512), its two triangular solves
/// 2 COARSE_MAX^2 per iteration.
pub const COARSE_MAX: usize = 512;
/// Fewest rows of an aggregate: below about 16 000 rows the coarse level shrinks with the
/// system, so that its solves cost little against the matrix-vector products.
const AGGREGATE_MIN: usize = 32;
/// Damping of the Jacobi smoother: the MPS matrix is diagonally dominant, so the
/// eigenvalues of D^-1 A lie in [0, 2] and omega lambda stays below 2.
const OMEGA: f64 = 2.0 / 3.0;

/// The two-level preconditioner of one rank's rows:
///   z1 = S r, z2 = z1 + C (r - A z1), z = z2 + S (r - A z2),
/// with the smoother S = omega D^-1 and the coarse correction C = P A_c^-1 P^T, where P is
/// the piecewise-constant prolongation from aggregates of rows (grown breadth-first over the
/// matrix graph, so they are compact clusters of particles) and A_c = P^T A P. With a
/// symmetric S the preconditioner is symmetric positive definite (error propagation
/// (I - SA)(I - CA)(I - SA), a contraction in the A-norm). A is taken without its ghost
/// columns (the couplings to other ranks), a principal submatrix and so positive definite
/// too. Where the matrix is singular (a pure-Neumann PPE on one rank, whose row sums vanish)
/// the last aggregate is left out of the coarse space, which makes A_c regular.
#[derive(Debug, Clone)]
pub struct TwoLevel {
    coarse: Coarse,
    /// Work: a vector with the ghost columns (kept zero), the residual, the coarse vector.
    x: Vec<f64>,
    t: Vec<f64>,
    c: DVector<f64>,
}

/// The piecewise-constant prolongation P of a coarse space: each row's aggregate. Shared by
/// the coarse spaces of `two_level` (`Coarse`) and `two_level_additive`
/// (`coarse::GlobalCoarse`), which reach it through `Deref`.
#[derive(Debug, Clone, Default)]
pub struct Aggregates {
    /// Aggregate of each row; `u32::MAX`: none (left out of the coarse space).
    agg: Vec<u32>,
    /// Number of aggregates in the coarse space.
    m: usize,
}

impl Aggregates {
    /// `agg[i]` < `m`, or `u32::MAX` for a row without an aggregate.
    pub fn new(agg: Vec<u32>, m: usize) -> Aggregates {
        Aggregates { agg, m }
    }

    /// No coarse space over `n` rows.
    pub fn none(n: usize) -> Aggregates {
        Aggregates {
            agg: vec![u32::MAX; n],
            m: 0,
        }
    }

    /// Number of aggregates (coarse unknowns).
    pub fn len(&self) -> usize {
        self.m
    }

    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    /// Aggregate of row i, if it has one.
    #[inline(always)]
    pub fn aggregate_of(&self, i: usize) -> Option<usize> {
        let g = self.agg[i];
        (g != u32::MAX).then_some(g as usize)
    }

    /// (P c)_i: the coarse value of row i's aggregate (0 for a row without one).
    #[inline(always)]
    pub fn value(&self, c: &DVector<f64>, i: usize) -> f64 {
        self.aggregate_of(i).map_or(0.0, |g| c[g])
    }
}

/// The coarse space of the `two_level` preconditioner: aggregates of one rank's rows and
/// the Cholesky factorisation of A_c = P^T A P.
#[derive(Debug, Clone)]
pub struct Coarse {
    aggs: Aggregates,
    /// Cholesky factorisation of A_c; None: no coarse space.
    chol: Option<Cholesky<f64, Dyn>>,
}

impl std::ops::Deref for Coarse {
    type Target = Aggregates;
    fn deref(&self) -> &Aggregates {
        &self.aggs
    }
}

impl Coarse {
    pub fn new(a: &CsrMatrix) -> Coarse {
        let n = a.nrows();
        let target = n.div_ceil(COARSE_MAX).max(AGGREGATE_MIN);
        let (agg, nc) = aggregate(a, target);
        // A_c = P^T A P over the local columns.
        let mut ac = DMatrix::<f64>::zeros(nc, nc);
        let mut singular = true;
        for i in 0..n {
            let ai = agg[i] as usize;
            ac[(ai, ai)] += a.diag[i];
            let mut sum = a.diag[i];
            for e in a.row_ptr[i]..a.row_ptr[i + 1] {
                let c = a.cols[e] as usize;
                sum += a.vals[e];
                if c < n {
                    ac[(ai, agg[c] as usize)] += a.vals[e];
                } else {
                    singular = false;
                }
            }
            if sum.abs() > 1e-9 * a.diag[i] {
                singular = false;
            }
        }
        let mut agg = agg;
        let mut m = nc;
        if singular && nc > 0 {
            m = nc - 1;
            for g in agg.iter_mut().filter(|g| **g as usize == m) {
                *g = u32::MAX;
            }
        }
        let ac = ac.view((0, 0), (m, m)).into_owned();
        // A_c is symmetric positive definite in exact arithmetic; should rounding make the
        // factorisation fail, the coarse space is dropped (plain Jacobi remains).
        let chol = ac.cholesky();
        if chol.is_none() {
            agg.iter_mut().for_each(|g| *g = u32::MAX);
            m = 0;
        }
        Coarse {
            aggs: Aggregates::new(agg, m),
            chol,
        }
    }

    /// Adds row i's value v to its aggregate's entry of `s` (P^T applied row by row).
    #[inline(always)]
    pub fn add_restricted(&self, s: &mut [f64], i: usize, v: f64) {
        if let Some(g) = self.aggregate_of(i) {
            s[g] += v;
        }
    }

    /// s = P^T r, summed in row order (`s` has `len()` entries).
    pub fn restrict_into(&self, r: &[f64], s: &mut DVector<f64>) {
        s.fill(0.0);
        for (i, ri) in r.iter().enumerate() {
            self.add_restricted(s.as_mut_slice(), i, *ri);
        }
    }

    /// s <- A_c^-1 s.
    pub fn solve(&self, s: &mut DVector<f64>) {
        if let Some(ch) = self.chol.as_ref() {
            ch.solve_mut(s);
        }
    }
}

impl TwoLevel {
    pub fn new(a: &CsrMatrix, n_ext: usize) -> TwoLevel {
        let coarse = Coarse::new(a);
        TwoLevel {
            c: DVector::zeros(coarse.len()),
            coarse,
            x: vec![0.0; n_ext],
            t: vec![0.0; a.nrows()],
        }
    }

    fn apply(&mut self, a: &CsrMatrix, r: &[f64], z: &mut [f64]) {
        let n = a.nrows();
        let TwoLevel { coarse, x, t, c } = self;
        // The iterate lives in x, whose ghost entries stay zero: the products read only the
        // rank's own columns. z1 = S r.
        x[..n]
            .par_iter_mut()
            .zip(r.par_iter())
            .zip(a.diag.par_iter())
            .for_each(|((x, r), d)| *x = OMEGA * r / d);
        // z2 = z1 + C (r - A z1)
        {
            let xs: &[f64] = x;
            t.par_iter_mut()
                .enumerate()
                .for_each(|(i, ti)| *ti = r[i] - a.row_times(i, xs));
        }
        coarse.restrict_into(t, c);
        coarse.solve(c);
        let (cs, coarse) = (&*c, &*coarse);
        x[..n]
            .par_iter_mut()
            .enumerate()
            .for_each(|(i, x)| *x += coarse.value(cs, i));
        // z = z2 + S (r - A z2), in one pass.
        let xs: &[f64] = x;
        z.par_iter_mut().enumerate().for_each(|(i, zi)| {
            *zi = xs[i] + OMEGA * (r[i] - a.row_times(i, xs)) / a.diag[i];
        });
    }
}

/// Aggregates of about `target` rows, grown breadth-first over the matrix graph (local
/// columns) from the lowest unassigned row; an aggregate left with fewer than target / 4
/// rows joins the aggregate of one of its rows' neighbours. Returns each row's aggregate
/// and their number.
fn aggregate(a: &CsrMatrix, target: usize) -> (Vec<u32>, usize) {
    let n = a.nrows();
    let mut agg = vec![u32::MAX; n];
    let mut size: Vec<usize> = Vec::new();
    let mut queue = VecDeque::new();
    for seed in 0..n {
        if agg[seed] != u32::MAX {
            continue;
        }
        let id = size.len() as u32;
        let mut count = 0;
        queue.clear();
        queue.push_back(seed);
        agg[seed] = id;
        count += 1;
        'grow: while let Some(i) = queue.pop_front() {
            for e in a.row_ptr[i]..a.row_ptr[i + 1] {
                let c = a.cols[e] as usize;
                if c < n && agg[c] == u32::MAX {
                    if count >= target {
                        break 'grow;
                    }
                    agg[c] = id;
                    count += 1;
                    queue.push_back(c);
                }
            }
        }
        size.push(count);
    }
    // Small aggregates (the leftovers between grown ones) join a neighbour.
    let small = |g: u32, size: &[usize]| size[g as usize] < target.div_ceil(4);
    let mut merged = agg.clone();
    for i in 0..n {
        if !small(agg[i], &size) {
            continue;
        }
        let big = (a.row_ptr[i]..a.row_ptr[i + 1])
            .map(|e| a.cols[e] as usize)
            .find(|&c| c < n && !small(agg[c], &size));
        if let Some(c) = big {
            merged[i] = agg[c];
        }
    }
    // Renumber the aggregates in use.
    let mut id = vec![u32::MAX; size.len()];
    let mut nc = 0u32;
    for g in merged.iter_mut() {
        let k = *g as usize;
        if id[k] == u32::MAX {
            id[k] = nc;
            nc += 1;
        }
        *g = id[k];
    }
    (merged, nc as usize)
}

/// One SSOR block: its strictly lower and upper in-block entries, columns relative to `lo`.
#[derive(Debug, Clone, Default)]
struct SsorBlock {
    lo: usize,
    l_ptr: Vec<u32>,
    l_cols: Vec<u32>,
    l_vals: Vec<f64>,
    u_ptr: Vec<u32>,
    u_cols: Vec<u32>,
    u_vals: Vec<f64>,
}

impl SsorBlock {
    fn new(a: &CsrMatrix, lo: usize) -> SsorBlock {
        let hi = (lo + SSOR_BLOCK).min(a.nrows());
        let mut b = SsorBlock {
            lo,
            ..Default::default()
        };
        b.l_ptr.push(0);
        b.u_ptr.push(0);
        for i in lo..hi {
            for e in a.row_ptr[i]..a.row_ptr[i + 1] {
                let c = a.cols[e] as usize;
                if c >= lo && c < i {
                    b.l_cols.push((c - lo) as u32);
                    b.l_vals.push(a.vals[e]);
                } else if c > i && c < hi {
                    b.u_cols.push((c - lo) as u32);
                    b.u_vals.push(a.vals[e]);
                }
            }
            b.l_ptr.push(b.l_cols.len() as u32);
            b.u_ptr.push(b.u_cols.len() as u32);
        }
        b
    }

    /// z = (D + U)^-1 D (D + L)^-1 r on this block's rows.
    fn apply(&self, diag: &[f64], r: &[f64], z: &mut [f64]) {
        let lo = self.lo;
        for k in 0..z.len() {
            let mut s = r[lo + k];
            for e in self.l_ptr[k] as usize..self.l_ptr[k + 1] as usize {
                s -= self.l_vals[e] * z[self.l_cols[e] as usize];
            }
            z[k] = s / diag[lo + k];
        }
        for k in (0..z.len()).rev() {
            let d = diag[lo + k];
            let mut s = z[k] * d;
            for e in self.u_ptr[k] as usize..self.u_ptr[k + 1] as usize {
                s -= self.u_vals[e] * z[self.u_cols[e] as usize];
            }
            z[k] = s / d;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::coarse::{Boxes, GlobalCoarse};
    use super::*;
    use crate::comm::Comm;

    /// A 2D grid Poisson matrix with a 1:1000 coefficient jump and a Dirichlet top row.
    fn grid_matrix(m: usize) -> CsrMatrix {
        let rho = |i: usize, j: usize| if i < m / 2 && j < m / 2 { 1.0 } else { 1000.0 };
        let mut a = CsrMatrix::default();
        a.row_ptr.push(0);
        for j in 0..m {
            for i in 0..m {
                let mut d = 0.0;
                for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (ii, jj) = (i as i64 + di, j as i64 + dj);
                    if ii >= 0 && jj >= 0 && (ii as usize) < m && (jj as usize) < m {
                        let c = 2.0 / (rho(i, j) + rho(ii as usize, jj as usize));
                        a.cols.push((jj as usize * m + ii as usize) as u32);
                        a.vals.push(-c);
                        d += c;
                    } else if jj as usize == m {
                        d += 1.0 / rho(i, j);
                    }
                }
                a.diag.push(d);
                a.row_ptr.push(a.cols.len());
            }
        }
        a
    }

    /// CG needs M^-1 symmetric positive definite: u.M^-1 v = v.M^-1 u and v.M^-1 v > 0.
    #[test]
    fn preconditioners_are_symmetric_and_positive() {
        let a = grid_matrix(40);
        let n = a.nrows();
        let u: Vec<f64> = (0..n).map(|i| ((i * 7) as f64 * 0.13).sin()).collect();
        let v: Vec<f64> = (0..n).map(|i| ((i * 3) as f64 * 0.29).cos()).collect();
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
        let check = |name: &str, mu: &[f64], mv: &[f64]| {
            let (uv, vu) = (dot(&u, mv), dot(&v, mu));
            assert!(
                (uv - vu).abs() <= 1e-10 * uv.abs().max(vu.abs()),
                "{name}: u.Mv {uv} against v.Mu {vu}"
            );
            assert!(dot(&v, mv) > 0.0 && dot(&u, mu) > 0.0, "{name}");
        };
        for pre in [
            Preconditioner::Jacobi,
            Preconditioner::Ssor,
            Preconditioner::TwoLevel,
        ] {
            let mut f = pre.setup(&a, n);
            let (mut mu, mut mv) = (vec![0.0; n], vec![0.0; n]);
            pre.apply(&a, &mut f, &u, &mut mu);
            pre.apply(&a, &mut f, &v, &mut mv);
            check(&format!("{pre:?}"), &mu, &mv);
        }
        // The additive form: Jacobi plus the global coarse solve on the grid's boxes.
        let comm = Comm::serial();
        let boxes = Boxes {
            dim: 2,
            keys: (0..n as u64)
                .map(|r| (r % 40) | ((r / 40) << super::super::coarse::AXIS_BITS))
                .collect(),
        };
        let c = GlobalCoarse::new(&a, &boxes, n as u64, &comm, n, &mut |_: &mut [f64]| {});
        assert!(c.len() > 1, "{} aggregates", c.len());
        let (mut mu, mut mv) = (vec![0.0; n], vec![0.0; n]);
        c.apply(&a, &u, &mut mu, &comm);
        c.apply(&a, &v, &mut mv, &comm);
        check("two_level_additive", &mu, &mv);
        // It differs from Jacobi.
        let zj: Vec<f64> = (0..n).map(|i| v[i] / a.diag[i]).collect();
        let diff = zj.iter().zip(&mv).map(|(p, q)| (p - q).abs()).sum::<f64>();
        assert!(diff > 1e-6 * zj.iter().map(|x| x.abs()).sum::<f64>());
    }
}
