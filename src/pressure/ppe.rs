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
struct RowsChunk {
    counts: Vec<u32>,
    cols: Vec<u32>,
    vals: Vec<f64>,
    diag: Vec<f64>,
    rhs: Vec<f64>,
}

/// Builds rows 0..nrows in parallel chunks of 1024 consecutive rows: `row(r, cols, vals)`
/// appends row r's off-diagonal entries and returns its diagonal and right-hand side.
fn build_rows<F>(nrows: usize, row: F) -> Vec<RowsChunk>
where
    F: Fn(usize, &mut Vec<u32>, &mut Vec<f64>) -> (f64, f64) + Sync,
{
    const CHUNK: usize = 1024;
    (0..nrows.div_ceil(CHUNK))
        .into_par_iter()
        .map(|ch| {
            let lo = ch * CHUNK;
            let hi = (lo + CHUNK).min(nrows);
            let mut c = RowsChunk {
                counts: Vec::with_capacity(hi - lo),
                cols: Vec::with_capacity((hi - lo) * 48),
                vals: Vec::with_capacity((hi - lo) * 48),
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
        })
        .collect()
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
        let re = prm.re;
        let dt2 = prm.dt * prm.dt;
        let row_of = &self.row_of;
        let particle_of = &self.particle_of;
        let parts = build_rows(nrows, |r, cols, vals| {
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
            let mut dn = inp.n[i] / prm.n0 - 1.0;
            if !prm.wall_suction && inp.kind[i] == Kind::Wall {
                dn = dn.max(0.0);
            }
            let s = prm.div_weight * inp.div[i] / prm.dt - prm.pnd_weight / dt2 * dn;
            (d, -s)
        });
        self.gather_rows(parts);
    }

    /// The matrix and right-hand side from the rows of consecutive chunks.
    fn gather_rows(&mut self, parts: Vec<RowsChunk>) {
        let m = &mut self.matrix;
        m.row_ptr.clear();
        m.row_ptr.push(0);
        m.cols.clear();
        m.vals.clear();
        m.diag.clear();
        self.rhs.clear();
        let mut acc = 0usize;
        for c in &parts {
            for &k in &c.counts {
                acc += k as usize;
                m.row_ptr.push(acc);
            }
            m.cols.extend_from_slice(&c.cols);
            m.vals.extend_from_slice(&c.vals);
            m.diag.extend_from_slice(&c.diag);
            self.rhs.extend_from_slice(&c.rhs);
        }
    }
}

/// No density class: a dummy, or a wall without fluid neighbours.
pub const NO_CLASS: u8 = u8::MAX;

/// The most density classes `walls.pair_density = "per_phase"` supports: a wall's extra
/// classes travel as the bits above the low byte of one u64 (`PerPhase::code`).
pub use crate::config::MAX_CLASSES;

/// One pressure unknown per wall particle and per density class of the fluids beside it
/// (`walls.pair_density = "per_phase"`). Fluids of equal density form one class. A wall's
/// primary row (`PpeSystem::row_of`) belongs to the class of its nearest fluid neighbour;
/// each other class among its fluid neighbours gets an extra row, appended after the
/// primary rows. A class-c row couples to the class-c fluid neighbours and to the class-c
/// rows of the neighbouring walls, all with beta = 1 / rho_c, so each phase sees a wall
/// with its own mobility and its own pressure; a wall without fluid neighbours (dry) keeps
/// one row, coupled to the primary rows of its wall neighbours. A class-c row takes the
/// share of the wall's source that its class has of the wall's fluid neighbours by weight,
/// and its right-hand side carries rho_c sum_j coef_j g.(r_j - r_w), so that the hydrostatic
/// pressure of its phase solves it exactly (a wall row's neighbourhood is one-sided: the
/// dummies behind it take no part).
///
/// On several ranks (and with periodic images) a ghost wall has its extra columns too:
/// `classify` decides each owned wall's classes (`code`), the simulation refreshes the
/// codes on the ghosts, and `PpeSystem::assemble_per_phase` gives every ghost wall's extra
/// class a column after the ghost columns (`extra_col`). The CG's refresh carries a
/// particle's primary value and then its extra rows' values (`slots`).
#[derive(Debug, Clone, Default)]
pub struct PerPhase {
    /// Class of each fluid (by index).
    pub class_of_fluid: Vec<u8>,
    /// Density of each class.
    pub rho_class: Vec<f64>,
    /// Gravity, padded to three components.
    pub g: [f64; 3],
    /// Class of each particle's fluid; NO_CLASS for walls and dummies.
    pub class: Vec<u8>,
    /// Each particle's classes, owned and ghost: the class of its primary row in the low
    /// byte (NO_CLASS unless a wall with fluid neighbours), and bit 8 + c set for each
    /// extra row of class c. Made by `classify` on the owner, refreshed on the ghosts.
    pub code: Vec<u64>,
    /// Class of each wall's primary row (of its nearest fluid neighbour); NO_CLASS if dry.
    pub primary: Vec<u8>,
    /// First extra row (index into `extra`) of each particle, u32::MAX if none.
    pub extra_first: Vec<u32>,
    /// The extra rows and columns, (wall particle, class): the owned walls' first (row
    /// `nprimary + k`), then the ghost walls' (`extra_col`).
    pub extra: Vec<(u32, u8)>,
    /// Number of primary rows.
    pub nprimary: usize,
    /// Number of extra rows of owned walls (the first entries of `extra`).
    pub n_extra_owned: usize,
    /// Number of ghost particles at the assembly (their columns precede the ghost extras).
    pub n_ghosts: usize,
    /// The pressure of each wall and dummy particle, owned and ghost, as each class sees
    /// it: `rho_class.len()` values per particle (`Simulation::scatter_class_pressures`).
    pub class_p: Vec<f64>,
    /// Scratch of the assembly, kept between steps: each particle's fluid weight per class,
    /// and each row's class.
    weight: Vec<f64>,
    row_class: Vec<u8>,
}

impl PerPhase {
    /// The classes of a case's fluids: fluids of equal density share one (at most
    /// `MAX_CLASSES`, checked with the case).
    pub fn new(density: &[f64], g: &[f64]) -> PerPhase {
        let mut pp = PerPhase::default();
        for &d in density {
            let c = match pp.rho_class.iter().position(|&x| x == d) {
                Some(c) => c,
                None => {
                    pp.rho_class.push(d);
                    pp.rho_class.len() - 1
                }
            };
            pp.class_of_fluid.push(c as u8);
        }
        for (k, &gk) in g.iter().enumerate().take(3) {
            pp.g[k] = gk;
        }
        pp
    }

    /// Number of classes.
    #[inline(always)]
    pub fn classes(&self) -> usize {
        self.rho_class.len()
    }

    /// Decides the classes of the owned walls (`code`, `primary`), from the classes of
    /// their fluid neighbours (`class` must hold them); the ghosts' entries are left as no
    /// class, for the caller to refresh `code` from their owners. Parallel.
    pub fn classify<const D: usize>(
        &mut self,
        inp: &PpeInputs<'_, D>,
        n_owned: usize,
        list: &NeighborList,
        re: f64,
    ) {
        let n_all = inp.pos.len();
        let nc = self.classes();
        self.weight.clear();
        self.weight.resize(n_all * nc, 0.0);
        self.code.clear();
        self.code.resize(n_all, NO_CLASS as u64);
        let class = &self.class;
        self.weight[..n_owned * nc]
            .par_chunks_mut(nc.max(1))
            .zip(self.code[..n_owned].par_iter_mut())
            .enumerate()
            .with_min_len(256)
            .for_each(|(i, (wt, code))| {
                if inp.kind[i] != Kind::Wall {
                    return;
                }
                let mut best = f64::INFINITY;
                let mut primary = NO_CLASS;
                list.for_each_within(i, inp.pos, re, |j, _, r2, w| {
                    if inp.kind[j] == Kind::Fluid {
                        let c = class[j];
                        wt[c as usize] += w;
                        if r2 < best || (r2 == best && c < primary) {
                            best = r2;
                            primary = c;
                        }
                    }
                });
                let mut mask = 0u64;
                if is_unknown(inp.kind[i], inp.surface[i]) {
                    for (c, &x) in wt.iter().enumerate() {
                        if x > 0.0 && c as u8 != primary {
                            mask |= 1 << (8 + c);
                        }
                    }
                }
                *code = primary as u64 | mask;
            });
    }

    /// Number of values particle j carries in the refresh of a CG vector: its primary
    /// value and one per extra row (from `code`, the same on the owner and the ghosts).
    #[inline(always)]
    pub fn slots(&self, j: usize) -> usize {
        1 + (self.code[j] >> 8).count_ones() as usize
    }

    /// The column of extra entry k (an owned wall's row, or a ghost wall's column after
    /// the ghost columns).
    #[inline(always)]
    pub fn extra_col(&self, k: usize) -> u32 {
        if k < self.n_extra_owned {
            (self.nprimary + k) as u32
        } else {
            (self.nprimary + self.n_ghosts + k) as u32
        }
    }

    /// The extra entries (indices into `extra`) of particle j, in class order.
    #[inline(always)]
    pub fn extras_of(&self, j: usize) -> impl Iterator<Item = usize> + '_ {
        let f = self.extra_first[j];
        let k0 = if f == u32::MAX {
            self.extra.len()
        } else {
            f as usize
        };
        (k0..self.extra.len()).take_while(move |&k| self.extra[k].0 as usize == j)
    }

    /// The index into `extra` of wall j's row of class c, if it has one.
    #[inline(always)]
    pub fn extra_of(&self, j: usize, c: u8) -> Option<usize> {
        self.extras_of(j).find(|&k| self.extra[k].1 == c)
    }

    /// The row (or ghost column) of particle j as seen from a row of class c: a fluid's own,
    /// a wall's row of class c (its primary row when that is of class c or the wall is
    /// dry), or none.
    #[inline(always)]
    fn row_for(&self, row_of: &[u32], kind: &[Kind], j: usize, c: u8) -> Option<u32> {
        let r = row_of[j];
        if r == u32::MAX {
            return None;
        }
        if kind[j] != Kind::Wall {
            return Some(r);
        }
        let pc = self.primary[j];
        if pc == NO_CLASS || pc == c {
            return Some(r);
        }
        self.extra_of(j, c).map(|k| self.extra_col(k))
    }

    /// The pressure of wall j as seen by a fluid particle of class c, from the solution x
    /// (rows, then ghost columns, refreshed) and the wall's own pressure `p_j` (its primary
    /// row's, or zero without a row); `clamp` sets negative pressures to zero.
    #[inline(always)]
    pub fn wall_pressure(&self, x: &[f64], p_j: f64, j: usize, c: u8, clamp: bool) -> f64 {
        let pc = self.primary[j];
        if pc == NO_CLASS || pc == c {
            return p_j;
        }
        match self.extra_of(j, c) {
            Some(k) => {
                let p = x[self.extra_col(k) as usize];
                if clamp {
                    p.max(0.0)
                } else {
                    p
                }
            }
            None => p_j,
        }
    }

    /// The pressure of wall or dummy j as a fluid of class c sees it (`class_p`).
    #[inline(always)]
    pub fn seen(&self, j: usize, c: u8) -> f64 {
        self.class_p[j * self.classes() + c as usize]
    }
}

impl PpeSystem {
    /// The system of `walls.pair_density = "per_phase"` (see `PerPhase`): the fluid and
    /// primary wall rows in particle order, then the extra wall rows; the ghost columns,
    /// then the ghost walls' extra columns. `pp.class` must hold the particles' classes
    /// and `pp.code` the walls' (`PerPhase::classify`, refreshed on the ghosts). Parallel.
    pub fn assemble_per_phase<const D: usize>(
        &mut self,
        inp: &PpeInputs<'_, D>,
        n_owned: usize,
        list: &NeighborList,
        prm: &PpeParams,
        pp: &mut PerPhase,
    ) {
        let n_all = inp.pos.len();
        let re = prm.re;
        let dt2 = prm.dt * prm.dt;
        let nc = pp.classes();
        self.row_of.clear();
        self.row_of.resize(n_all, u32::MAX);
        self.particle_of.clear();
        pp.primary.clear();
        pp.primary.extend(pp.code.iter().map(|&c| (c & 0xff) as u8));
        pp.extra_first.clear();
        pp.extra_first.resize(n_all, u32::MAX);
        pp.extra.clear();
        for i in 0..n_owned {
            if is_unknown(inp.kind[i], inp.surface[i]) {
                self.row_of[i] = self.particle_of.len() as u32;
                self.particle_of.push(i as u32);
            }
        }
        pp.nprimary = self.particle_of.len();
        let mut row_class = std::mem::take(&mut pp.row_class);
        row_class.clear();
        row_class.extend(self.particle_of.iter().map(|&i| {
            let i = i as usize;
            if inp.kind[i] == Kind::Wall {
                pp.primary[i]
            } else {
                pp.class[i]
            }
        }));
        // The extra rows of the owned walls, then the extra columns of the ghost walls.
        for i in 0..n_all {
            if i == n_owned {
                pp.n_extra_owned = pp.extra.len();
            }
            let mask = pp.code[i] >> 8;
            if mask == 0 {
                continue;
            }
            pp.extra_first[i] = pp.extra.len() as u32;
            for c in (0..nc).filter(|&c| mask & (1 << c) != 0) {
                pp.extra.push((i as u32, c as u8));
                if i < n_owned {
                    self.particle_of.push(i as u32);
                    row_class.push(c as u8);
                }
            }
        }
        if n_all == n_owned {
            pp.n_extra_owned = pp.extra.len();
        }
        pp.n_ghosts = n_all - n_owned;
        let nrows = self.particle_of.len();
        for g in n_owned..n_all {
            if is_unknown(inp.kind[g], inp.surface[g]) {
                self.row_of[g] = (nrows + g - n_owned) as u32;
            }
        }
        let row_of = &self.row_of;
        let particle_of = &self.particle_of;
        let ppr: &PerPhase = pp;
        let weight = &ppr.weight;
        let rc = &row_class;
        let rho_of = |c: u8, j: usize| {
            if c == NO_CLASS {
                inp.rho[j]
            } else {
                ppr.rho_class[c as usize]
            }
        };
        let parts = build_rows(nrows, |r, cols, vals| {
            let i = particle_of[r] as usize;
            let c = rc[r];
            let is_wall = inp.kind[i] == Kind::Wall;
            // A fluid row's own density (smoothed where that is on); its class's
            // density toward walls, as a wall row's.
            let rho_i = if is_wall { rho_of(c, i) } else { inp.rho[i] };
            let rho_c = rho_of(c, i);
            let mut d = prm.alpha / dt2;
            let mut hydro = 0.0;
            list.for_each_within(i, inp.pos, re, |j, _, _, w| {
                let (col, b) = match (inp.kind[j], is_wall) {
                    (Kind::Dummy, _) => return,
                    (Kind::Fluid, false) => (row_of[j], 2.0 / (rho_i + inp.rho[j])),
                    (Kind::Fluid, true) => {
                        if c == NO_CLASS || ppr.class[j] != c {
                            return; // another phase's fluid is not this row's
                        }
                        (row_of[j], 2.0 / (rho_i + rho_i))
                    }
                    // A fluid of class c sees wall j's class-c row, with its own
                    // density.
                    (Kind::Wall, false) => (
                        ppr.row_for(row_of, inp.kind, j, c).unwrap_or(u32::MAX),
                        2.0 / (rho_c + rho_c),
                    ),
                    // Wall to wall: rows of one class, or a dry wall and the
                    // other's primary row.
                    (Kind::Wall, true) => {
                        let pj = ppr.primary[j];
                        let link = if c == NO_CLASS {
                            Some((row_of[j], pj))
                        } else if pj == NO_CLASS {
                            (c == ppr.primary[i]).then_some((row_of[j], NO_CLASS))
                        } else {
                            ppr.row_for(row_of, inp.kind, j, c).map(|col| (col, c))
                        };
                        let Some((col, cj)) = link else {
                            return;
                        };
                        if col == u32::MAX {
                            return;
                        }
                        (col, 2.0 / (rho_i + rho_of(cj, j)))
                    }
                };
                let coef = prm.c_lap * b * prm.laplacian.pair(w);
                d += coef;
                if col != u32::MAX {
                    cols.push(col);
                    vals.push(-coef);
                    if is_wall && c != NO_CLASS {
                        let mut gd = 0.0;
                        for k in 0..D {
                            gd += ppr.g[k] * (inp.pos[j][k] - inp.pos[i][k]);
                        }
                        hydro += coef * gd;
                    }
                }
            });
            let mut dn = inp.n[i] / prm.n0 - 1.0;
            if !prm.wall_suction && is_wall {
                dn = dn.max(0.0);
            }
            let mut s = prm.div_weight * inp.div[i] / prm.dt - prm.pnd_weight / dt2 * dn;
            if is_wall && c != NO_CLASS {
                let wsum: f64 = weight[i * nc..(i + 1) * nc].iter().sum();
                if wsum > 0.0 {
                    s *= weight[i * nc + c as usize] / wsum;
                }
            }
            (d, -s - rho_i * hydro)
        });
        self.gather_rows(parts);
        pp.row_class = row_class;
    }
}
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
