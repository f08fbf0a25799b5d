//! Assembly of the pressure Poisson equation (seed eq. 9, Tanaka & Masunaga 2010 mixed
//! source) with the pairwise coefficient beta_ij = 2 / (rho_i + rho_j):
//!
//!   C sum_j beta_ij (p_j - p_i) K_ij - alpha p_i / dt^2
//!       = (1 - gamma) div(u*)_i / dt - (gamma / dt^2) (n*_i / n0 - 1)
//!
//! (C and K the Laplacian of laplacian.rs: 2d / (lambda n0) and w_ij for the standard one),
//! negated so that the matrix is symmetric positive definite. Rows exist for fluid and wall
//! particles that are not on the free surface; free-surface particles are Dirichlet p = 0
//! and dummy particles take no part. Unless `wall_suction` is set (see `PpeParams`), a
//! wall row keeps only the compression part of its number-density term, max(n*_i / n0 - 1,
//! 0): a wall then never pulls fluid toward it.

use rayon::prelude::*;

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

/// Sparse matrix in compressed rows, off-diagonal entries only; the diagonal apart.
#[derive(Debug, Clone, Default)]
pub struct CsrMatrix {
    pub row_ptr: Vec<usize>,
    pub cols: Vec<u32>,
    pub vals: Vec<f64>,
    pub diag: Vec<f64>,
}

impl CsrMatrix {
    pub fn nrows(&self) -> usize {
        self.diag.len()
    }

    /// Bytes one matrix-vector product streams at least once: values, column indices,
    /// row pointers, the diagonal, x (once) and y.
    pub fn matvec_bytes(&self) -> usize {
        self.vals.len() * (8 + 4) + self.diag.len() * (8 + 8 + 8 + 8)
    }

    /// Row i of y = A x. Four partial sums (entries k mod 4) break the chain of dependent
    /// additions that would otherwise bound the product by the adder's latency; the entries
    /// are in the canonical neighbour order, so the result is the same on any number of ranks.
    #[inline(always)]
    pub fn row_times(&self, i: usize, x: &[f64]) -> f64 {
        let (a, b) = (self.row_ptr[i], self.row_ptr[i + 1]);
        let (vals, cols) = (&self.vals[a..b], &self.cols[a..b]);
        let mut s = [0.0f64; 4];
        let mut vc = vals.chunks_exact(4).zip(cols.chunks_exact(4));
        for (v, c) in &mut vc {
            for k in 0..4 {
                s[k] += v[k] * x[c[k] as usize];
            }
        }
        let tail = vals.len() - vals.len() % 4;
        for (k, (v, &c)) in vals[tail..].iter().zip(&cols[tail..]).enumerate() {
            s[k] += v * x[c as usize];
        }
        self.diag[i] * x[i] + ((s[0] + s[1]) + (s[2] + s[3]))
    }
}

/// Constants of the discretised equation for one step.
#[derive(Debug, Clone, Copy)]
pub struct PpeParams {
    /// The Laplacian's constant C [1/m^2] (laplacian.rs; 2d / (lambda n0) for the standard).
    pub c_lap: f64,
    /// The Laplacian's pair weight K.
    pub laplacian: super::LaplacianScheme,
    pub n0: f64,
    /// Weight of the divergence term: 1 - gamma (mixed source) or 0 (PND source).
    pub div_weight: f64,
    /// Weight gamma of the number-density term.
    pub pnd_weight: f64,
    pub dt: f64,
    /// Quasi-compressibility [1/Pa].
    pub alpha: f64,
    pub re: f64,
    /// A wall particle's number-density deficit enters its source; if not, only its excess
    /// does. Set by the simulation from `walls.suction` and the free-surface judgement.
    pub wall_suction: bool,
    /// A wall takes its fluid neighbour's density in beta (`walls.pair_density = "fluid"`);
    /// if not, its own (`"harmonic"`).
    pub wall_fluid_density: bool,
}

/// Per-particle inputs of the assembly.
pub struct PpeInputs<'a, const D: usize> {
    pub pos: &'a [Vector<D>],
    pub kind: &'a [Kind],
    pub rho: &'a [f64],
    pub surface: &'a [bool],
    /// Number density at the predicted positions.
    pub n: &'a [f64],
    /// Divergence of the predicted velocity.
    pub div: &'a [f64],
}

/// The assembled system: row r is owned particle `particle_of[r]`; `row_of[i]` is the row
/// of owned particle i, the column `nrows + (g - n_owned)` of a ghost unknown g (owned by a
/// neighbouring rank), or `u32::MAX`.
#[derive(Debug, Clone, Default)]
pub struct PpeSystem {
    pub matrix: CsrMatrix,
    pub rhs: Vec<f64>,
    pub row_of: Vec<u32>,
    pub particle_of: Vec<u32>,
}

/// Rows of one chunk: counts, columns, values, diagonal, right-hand side.
type RowsChunk = (Vec<u32>, Vec<u32>, Vec<f64>, Vec<f64>, Vec<f64>);

/// True where particle i carries a pressure unknown.
#[inline(always)]
pub fn is_unknown(kind: Kind, surface: bool) -> bool {
    kind != Kind::Dummy && !surface
}

impl PpeSystem {
    pub fn assemble<const D: usize>(
        &mut self,
        inp: &PpeInputs<'_, D>,
        n_owned: usize,
        list: &NeighborList,
        prm: &PpeParams,
    ) {
        let n_all = inp.pos.len();
        self.row_of.clear();
        self.row_of.resize(n_all, u32::MAX);
        self.particle_of.clear();
        for i in 0..n_owned {
            if is_unknown(inp.kind[i], inp.surface[i]) {
                self.row_of[i] = self.particle_of.len() as u32;
                self.particle_of.push(i as u32);
            }
        }
        let nrows = self.particle_of.len();
        for g in n_owned..n_all {
            if is_unknown(inp.kind[g], inp.surface[g]) {
                self.row_of[g] = (nrows + g - n_owned) as u32;
            }
        }
        const CHUNK: usize = 1024;
        let nchunk = nrows.div_ceil(CHUNK);
        let re = prm.re;
        let dt2 = prm.dt * prm.dt;
        let row_of = &self.row_of;
        let particle_of = &self.particle_of;
        let parts: Vec<RowsChunk> = (0..nchunk)
            .into_par_iter()
            .map(|c| {
                let lo = c * CHUNK;
                let hi = (lo + CHUNK).min(nrows);
                let mut counts = Vec::with_capacity(hi - lo);
                let mut cols = Vec::with_capacity((hi - lo) * 48);
                let mut vals = Vec::with_capacity((hi - lo) * 48);
                let mut diag = Vec::with_capacity(hi - lo);
                let mut rhs = Vec::with_capacity(hi - lo);
                for &pr in &particle_of[lo..hi] {
                    let i = pr as usize;
                    let rho_i = inp.rho[i];
                    let mut d = prm.alpha / dt2;
                    let before = cols.len();
                    list.for_each_within(i, inp.pos, re, |j, _, _, w| {
                        if inp.kind[j] == Kind::Dummy {
                            return;
                        }
                        let b = super::beta(
                            rho_i,
                            inp.rho[j],
                            prm.wall_fluid_density && inp.kind[i] == Kind::Wall,
                            prm.wall_fluid_density && inp.kind[j] == Kind::Wall,
                        );
                        let coef = prm.c_lap * b * prm.laplacian.pair(w);
                        d += coef;
                        let cj = row_of[j];
                        if cj != u32::MAX {
                            cols.push(cj);
                            vals.push(-coef);
                        }
                    });
                    counts.push((cols.len() - before) as u32);
                    diag.push(d);
                    let mut dn = inp.n[i] / prm.n0 - 1.0;
                    if !prm.wall_suction && inp.kind[i] == Kind::Wall {
                        dn = dn.max(0.0);
                    }
                    let s = prm.div_weight * inp.div[i] / prm.dt - prm.pnd_weight / dt2 * dn;
                    rhs.push(-s);
                }
                (counts, cols, vals, diag, rhs)
            })
            .collect();
        let m = &mut self.matrix;
        m.row_ptr.clear();
        m.row_ptr.push(0);
        m.cols.clear();
        m.vals.clear();
        m.diag.clear();
        self.rhs.clear();
        let mut acc = 0usize;
        for (counts, cols, vals, diag, rhs) in &parts {
            for &c in counts {
                acc += c as usize;
                m.row_ptr.push(acc);
            }
            m.cols.extend_from_slice(cols);
            m.vals.extend_from_slice(vals);
            m.diag.extend_from_slice(diag);
            self.rhs.extend_from_slice(rhs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{Lattice, LatticeConstants};
    use crate::neighbor::{build_list, CellGrid};

    /// Right-hand side of the row of particle `i` in a patch of hex lattice, where particle
    /// i is of kind `kind_i` and the rest fluid, all PPE unknowns with number density
    /// `n_ratio` n0 and no divergence.
    fn rhs_of(kind_i: Kind, n_ratio: f64, wall_suction: bool) -> f64 {
        let (dp, re, dt) = (0.01, 0.021, 1e-3);
        let pos = Lattice::Hex.sites_in_box::<2>(
            dp,
            &[0.0; 2],
            &[-4.0 * dp, -4.0 * dp],
            &[4.0 * dp, 4.0 * dp],
        );
        let n = pos.len();
        let i = (0..n)
            .min_by(|&a, &b| pos[a].norm().total_cmp(&pos[b].norm()))
            .unwrap_or(0);
        let ids: Vec<u64> = (0..n as u64).collect();
        let grid = CellGrid::build(&pos, &ids, re);
        let mut list = NeighborList::default();
        build_list(&pos, n, re, &grid, &mut list, |_| true);
        let n0 = LatticeConstants::compute::<2>(Lattice::Hex, dp, re).n0;
        let mut kind = vec![Kind::Fluid; n];
        kind[i] = kind_i;
        let (rho, surface, div) = (vec![1000.0; n], vec![false; n], vec![0.0; n]);
        let nd = vec![n_ratio * n0; n];
        let inp = PpeInputs {
            pos: &pos,
            kind: &kind,
            rho: &rho,
            surface: &surface,
            n: &nd,
            div: &div,
        };
        let prm = PpeParams {
            c_lap: 1.0,
            laplacian: super::super::LaplacianScheme::Standard,
            n0,
            div_weight: 0.99,
            pnd_weight: 0.01,
            dt,
            alpha: 0.0,
            re,
            wall_suction,
            wall_fluid_density: true,
        };
        let mut sys = PpeSystem::default();
        sys.assemble(&inp, n, &list, &prm);
        sys.rhs[sys.row_of[i] as usize]
    }

    #[test]
    fn a_wall_number_density_deficit_pulls_only_with_wall_suction() {
        let fluid = rhs_of(Kind::Fluid, 0.9, false);
        // A fluid particle short of neighbours pulls: -(gamma / dt^2)(0.9 - 1) negated.
        assert!(
            (fluid + 0.01 / 1e-6 * 0.1).abs() < 1e-9 * fluid.abs(),
            "{fluid}"
        );
        assert_eq!(rhs_of(Kind::Fluid, 0.9, true), fluid);
        assert_eq!(rhs_of(Kind::Wall, 0.9, false), 0.0);
        assert_eq!(rhs_of(Kind::Wall, 0.9, true), fluid);
        // A crowded wall pushes either way, as a fluid particle does.
        let crowded = rhs_of(Kind::Fluid, 1.1, false);
        assert!(crowded > 0.0);
        assert_eq!(rhs_of(Kind::Wall, 1.1, false), crowded);
        assert_eq!(rhs_of(Kind::Wall, 1.1, true), crowded);
    }
}
