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

/// Rows of one chunk: each row's entry count, the columns and values, the diagonal and the
/// right-hand side.
pub(crate) struct RowsChunk {
    counts: Vec<u32>,
    cols: Vec<u32>,
    vals: Vec<f64>,
    diag: Vec<f64>,
    rhs: Vec<f64>,
}

/// Makes `matrix` and `rhs` of rows 0..nrows in parallel chunks of 1024 consecutive rows:
/// `row(r, cols, vals)` appends row r's off-diagonal entries and returns its diagonal and
/// right-hand side; `bound(r)` is at least their number. The chunks are made a window at a
/// time (an eighth of them, at most 64, at least one per thread) and copied into the matrix,
/// then freed, so that beside the matrix only a window's entries are held. The first fill
/// counts the entries first and places that much storage with a thirty-second of room
/// (`placement`); later fills go in place, and storage that had to grow in one is placed
/// afresh after it.
pub(crate) fn fill_rows<F>(
    matrix: &mut CsrMatrix,
    rhs: &mut Vec<f64>,
    nrows: usize,
    bound: impl Fn(usize) -> usize + Sync,
    row: F,
) where
    F: Fn(usize, &mut Vec<u32>, &mut Vec<f64>) -> (f64, f64) + Sync,
{
    const CHUNK: usize = 1024;
    // The most chunks a window holds (see the doc comment for the eighth and the threads).
    const WINDOW: usize = 64;
    let chunk = |ch: usize| {
        let lo = ch * CHUNK;
        let hi = (lo + CHUNK).min(nrows);
        let entries: usize = (lo..hi).map(&bound).sum();
        let mut c = RowsChunk {
            counts: Vec::with_capacity(hi - lo),
            cols: Vec::with_capacity(entries),
            vals: Vec::with_capacity(entries),
            diag: Vec::with_capacity(hi - lo),
            rhs: Vec::with_capacity(hi - lo),
        };
        for r in lo..hi {
            let before = c.cols.len();
            let (d, b) = row(r, &mut c.cols, &mut c.vals);
            c.counts.push((c.cols.len() - before) as u32);
            c.diag.push(d);
            c.rhs.push(b);
        }
        c
    };
    let m = matrix;
    let first_fill = m.cols.capacity() == 0;
    m.row_ptr.clear();
    m.row_ptr.push(0);
    m.cols.clear();
    m.vals.clear();
    m.diag.clear();
    rhs.clear();
    let chunks = nrows.div_ceil(CHUNK);
    if first_fill && nrows > 0 {
        // The first fill: count the entries (one pass of the rows, values dropped) and place
        // exactly that much storage, rather than growing it and placing a copy.
        let nnz: usize = (0..chunks)
            .into_par_iter()
            .map(|ch| {
                let (lo, hi) = (ch * CHUNK, ((ch + 1) * CHUNK).min(nrows));
                let (mut cols, mut vals) = (Vec::new(), Vec::new());
                (lo..hi)
                    .map(|r| {
                        cols.clear();
                        vals.clear();
                        row(r, &mut cols, &mut vals);
                        cols.len()
                    })
                    .sum::<usize>()
            })
            .sum();
        crate::placement::reserve(&mut m.cols, nnz, 0);
        crate::placement::reserve(&mut m.vals, nnz, 0.0);
        crate::placement::reserve(&mut m.row_ptr, nrows + 1, 0);
        crate::placement::reserve(&mut m.diag, nrows, 0.0);
        crate::placement::reserve(rhs, nrows, 0.0);
    }
    let caps = (
        m.row_ptr.capacity(),
        m.cols.capacity(),
        m.vals.capacity(),
        m.diag.capacity(),
        rhs.capacity(),
    );
    let window = (chunks / 8)
        .max(rayon::current_num_threads())
        .clamp(1, WINDOW);
    let mut acc = 0usize;
    for w in (0..chunks).step_by(window) {
        let parts: Vec<RowsChunk> = (w..(w + window).min(chunks))
            .into_par_iter()
            .map(chunk)
            .collect();
        for c in parts {
            for &k in &c.counts {
                acc += k as usize;
                m.row_ptr.push(acc);
            }
            m.cols.extend_from_slice(&c.cols);
            m.vals.extend_from_slice(&c.vals);
            m.diag.extend_from_slice(&c.diag);
            rhs.extend_from_slice(&c.rhs);
        }
    }
    // Storage that grew in the copy above is placed afresh (first touch by the threads
    // that stream it in the CG); the next steps fill it in place.
    crate::placement::replace_if_grown(&mut m.row_ptr, caps.0, 0);
    crate::placement::replace_if_grown(&mut m.cols, caps.1, 0);
    crate::placement::replace_if_grown(&mut m.vals, caps.2, 0.0);
    crate::placement::replace_if_grown(&mut m.diag, caps.3, 0.0);
    crate::placement::replace_if_grown(rhs, caps.4, 0.0);
}

/// The source of particle i's row (seed eq. 9; Tanaka & Masunaga 2010): the divergence
/// of u* and the number-density deviation, weighted by the source scheme. A wall's
/// deficit enters only with `wall_suction`.
#[inline(always)]
pub(crate) fn source<const D: usize>(
    inp: &PpeInputs<'_, D>,
    prm: &PpeParams,
    i: usize,
    is_wall: bool,
) -> f64 {
    let dt2 = prm.dt * prm.dt;
    let mut dn = inp.n[i] / prm.n0 - 1.0;
    if !prm.wall_suction && is_wall {
        dn = dn.max(0.0);
    }
    prm.div_weight * inp.div[i] / prm.dt - prm.pnd_weight / dt2 * dn
}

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
        self.number_rows(inp, n_owned);
        let nrows = self.particle_of.len();
        self.number_ghost_columns(inp, n_owned);
        let re = prm.re;
        let dt2 = prm.dt * prm.dt;
        let row_of = &self.row_of;
        let particle_of = &self.particle_of;
        let bound = |r: usize| list.of(particle_of[r] as usize).len();
        fill_rows(
            &mut self.matrix,
            &mut self.rhs,
            nrows,
            bound,
            |r, cols, vals| {
                let i = particle_of[r] as usize;
                let rho_i = inp.rho[i];
                let mut d = prm.alpha / dt2;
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
                (d, -source(inp, prm, i, inp.kind[i] == Kind::Wall))
            },
        );
    }

    /// Numbers the rows: each owned particle with an unknown, in particle order
    /// (`particle_of`, `row_of`); every other entry of `row_of` none.
    pub(crate) fn number_rows<const D: usize>(&mut self, inp: &PpeInputs<'_, D>, n_owned: usize) {
        let n_all = inp.pos.len();
        self.row_of.clear();
        crate::placement::resize(&mut self.row_of, n_all, u32::MAX);
        self.particle_of.clear();
        for i in 0..n_owned {
            if is_unknown(inp.kind[i], inp.surface[i]) {
                self.row_of[i] = self.particle_of.len() as u32;
                self.particle_of.push(i as u32);
            }
        }
    }

    /// The columns of the ghost unknowns, after the rows numbered so far: ghost g's is
    /// `nrows + (g - n_owned)`.
    pub(crate) fn number_ghost_columns<const D: usize>(
        &mut self,
        inp: &PpeInputs<'_, D>,
        n_owned: usize,
    ) {
        let nrows = self.particle_of.len();
        for g in n_owned..inp.pos.len() {
            if is_unknown(inp.kind[g], inp.surface[g]) {
                self.row_of[g] = (nrows + g - n_owned) as u32;
            }
        }
    }
}

pub use super::per_phase::{PerPhase, MAX_CLASSES, NO_CLASS};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{Lattice, LatticeConstants};
    use crate::neighbor::{build_list, CellGrid};

    /// The PPE constants of the test patches: C = 1, the standard Laplacian, the mixed
    /// source with gamma = 0.01, no compressibility.
    fn test_params(
        n0: f64,
        dt: f64,
        re: f64,
        wall_suction: bool,
        wall_fluid_density: bool,
    ) -> PpeParams {
        PpeParams {
            c_lap: 1.0,
            laplacian: super::super::LaplacianScheme::Standard,
            n0,
            div_weight: 0.99,
            pnd_weight: 0.01,
            dt,
            alpha: 0.0,
            re,
            wall_suction,
            wall_fluid_density,
        }
    }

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
        let prm = test_params(n0, dt, re, wall_suction, true);
        let mut sys = PpeSystem::default();
        sys.assemble(&inp, n, &list, &prm);
        sys.rhs[sys.row_of[i] as usize]
    }

    /// A 2D patch of oil (y < 0) under air beside a column of walls at x < 0 (walls two
    /// layers deep, every one with fluid neighbours), assembled with per-phase walls at
    /// rest (n = n0, no divergence): the matrix, its right-hand side and the layout.
    fn per_phase_patch() -> (PpeSystem, PerPhase, Vec<Vector<2>>, Vec<Kind>, Vec<f64>) {
        let (dp, re, dt) = (0.002, 0.0042, 1e-4);
        let mut pos =
            Lattice::Hex.sites_in_box::<2>(dp, &[0.0; 2], &[0.0, -0.012], &[0.012, 0.012]);
        let nf = pos.len();
        for k in -6..6 {
            for x in [-0.001, -0.003] {
                pos.push(Vector::<2>::new(x, k as f64 * dp + 0.0005));
            }
        }
        let n = pos.len();
        let kind: Vec<Kind> = (0..n)
            .map(|i| if i < nf { Kind::Fluid } else { Kind::Wall })
            .collect();
        let rho: Vec<f64> = (0..n)
            .map(|i| match (i < nf, pos[i].y < 0.0) {
                (false, _) => 935.0,
                (true, true) => 935.0,
                (true, false) => 1.18,
            })
            .collect();
        let ids: Vec<u64> = (0..n as u64).collect();
        let grid = CellGrid::build(&pos, &ids, re);
        let mut list = NeighborList::default();
        build_list(&pos, n, re, &grid, &mut list, |_| true);
        let n0 = LatticeConstants::compute::<2>(Lattice::Hex, dp, re).n0;
        let (surface, div, nd) = (vec![false; n], vec![0.0; n], vec![n0; n]);
        let inp = PpeInputs {
            pos: &pos,
            kind: &kind,
            rho: &rho,
            surface: &surface,
            n: &nd,
            div: &div,
        };
        let prm = test_params(n0, dt, re, true, false);
        let mut pp = PerPhase::new(&[935.0, 1.18], &[0.0, -9.81]);
        pp.class = (0..n)
            .map(|i| match (i < nf, pos[i].y < 0.0) {
                (false, _) => NO_CLASS,
                (true, true) => 0,
                (true, false) => 1,
            })
            .collect();
        pp.classify(&inp, n, &list, re);
        let mut sys = PpeSystem::default();
        sys.assemble_per_phase(&inp, n, &list, &prm, &mut pp);
        (sys, pp, pos, kind, rho)
    }

    #[test]
    fn per_phase_walls_give_a_symmetric_system_exact_for_each_phase_hydrostatics() {
        let (sys, pp, pos, kind, _) = per_phase_patch();
        let m = &sys.matrix;
        let nrows = m.nrows();
        assert!(
            !pp.extra.is_empty(),
            "walls at the interface have a second row"
        );
        assert_eq!(nrows, pp.nprimary + pp.extra.len());
        // Symmetric: every entry (r, c) has its mirror (c, r) with the same value.
        let entry = |r: usize, c: u32| -> Option<f64> {
            (m.row_ptr[r]..m.row_ptr[r + 1])
                .find(|&k| m.cols[k] == c)
                .map(|k| m.vals[k])
        };
        for r in 0..nrows {
            for k in m.row_ptr[r]..m.row_ptr[r + 1] {
                let c = m.cols[k] as usize;
                assert_eq!(entry(c, r as u32), Some(m.vals[k]), "entry ({r}, {c})");
            }
        }
        // The hydrostatic pressure of each phase, p_c = rho_c g (0 - y) (continuous at the
        // interface y = 0): a wall row of class c holds it exactly at rest.
        let g = 9.81;
        let class_of_row = |r: usize| -> (usize, u8) {
            if r < pp.nprimary {
                let i = sys.particle_of[r] as usize;
                (
                    i,
                    if kind[i] == Kind::Wall {
                        pp.primary[i]
                    } else {
                        pp.class[i]
                    },
                )
            } else {
                let (i, c) = pp.extra[r - pp.nprimary];
                (i as usize, c)
            }
        };
        let x: Vec<f64> = (0..nrows)
            .map(|r| {
                let (i, c) = class_of_row(r);
                let c = if c == NO_CLASS { 0 } else { c };
                -pp.rho_class[c as usize] * g * pos[i].y
            })
            .collect();
        let mut checked = 0;
        for r in 0..nrows {
            let (i, c) = class_of_row(r);
            if kind[i] != Kind::Wall || c == NO_CLASS {
                continue;
            }
            let ax = m.row_times(r, &x);
            let tol = 1e-9 * pp.rho_class[c as usize] * g * 0.012 * m.diag[r];
            assert!(
                (ax - sys.rhs[r]).abs() <= tol,
                "wall row {r} (class {c}, y = {}): A p = {ax}, rhs = {}",
                pos[i].y,
                sys.rhs[r]
            );
            checked += 1;
        }
        assert!(checked > 20, "{checked} wall rows");
    }

    #[test]
    fn per_phase_walls_show_each_phase_its_own_wall_pressure() {
        let (sys, pp, pos, kind, _) = per_phase_patch();
        let n = pos.len();
        assert_eq!(pp.n_ghosts, 0);
        assert_eq!(pp.n_extra_owned, pp.extra.len());
        // The solution: primary rows r, extra rows -1 - k.
        let x: Vec<f64> = (0..sys.matrix.nrows())
            .map(|r| {
                if r < pp.nprimary {
                    r as f64
                } else {
                    -1.0 - (r - pp.nprimary) as f64
                }
            })
            .collect();
        let mut pres = vec![0.0; n];
        for r in 0..pp.nprimary {
            pres[sys.particle_of[r] as usize] = r as f64;
        }
        for (k, &(w, c)) in pp.extra.iter().enumerate() {
            let w = w as usize;
            assert_eq!(kind[w], Kind::Wall);
            assert_ne!(c, pp.primary[w]);
            assert_eq!(pp.extra_col(k) as usize, pp.nprimary + k);
            assert_eq!(pp.wall_pressure(&x, pres[w], w, c, false), -1.0 - k as f64);
            assert_eq!(pp.wall_pressure(&x, pres[w], w, c, true), 0.0);
            assert_eq!(
                pp.wall_pressure(&x, pres[w], w, pp.primary[w], false),
                pres[w]
            );
            assert_eq!(pp.slots(w), 1 + pp.extras_of(w).count());
        }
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
