//! Per-phase walls (`walls.pair_density = "per_phase"`): one pressure unknown per wall
//! particle and density class of the fluids beside it, their classification and their
//! rows of the PPE.

use rayon::prelude::*;

use super::ppe::{fill_rows, is_unknown, source, PpeInputs, PpeParams, PpeSystem};
use crate::neighbor::NeighborList;
use crate::particles::Kind;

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
    /// it: `rho_class.len()` values per particle (`PressureStep::scatter_class_pressures`).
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
        crate::placement::resize(&mut self.weight, n_all * nc, 0.0);
        self.code.clear();
        crate::placement::resize(&mut self.code, n_all, NO_CLASS as u64);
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
        let re = prm.re;
        let dt2 = prm.dt * prm.dt;
        let nc = pp.classes();
        let row_class = self.number_per_phase(inp, n_owned, pp);
        let nrows = self.particle_of.len();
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
        let bound = |r: usize| list.of(particle_of[r] as usize).len();
        fill_rows(
            &mut self.matrix,
            &mut self.rhs,
            nrows,
            bound,
            |r, cols, vals| {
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
                let mut s = source(inp, prm, i, is_wall);
                if is_wall && c != NO_CLASS {
                    let wsum: f64 = weight[i * nc..(i + 1) * nc].iter().sum();
                    if wsum > 0.0 {
                        s *= weight[i * nc + c as usize] / wsum;
                    }
                }
                (d, -s - rho_i * hydro)
            },
        );
        pp.row_class = row_class;
    }

    /// Numbers the rows and columns of the per-phase system: the fluid and primary wall
    /// rows in particle order, then the owned walls' extra rows (`pp.extra`, a class each),
    /// then the ghost columns and the ghost walls' extra columns. Returns each row's class.
    fn number_per_phase<const D: usize>(
        &mut self,
        inp: &PpeInputs<'_, D>,
        n_owned: usize,
        pp: &mut PerPhase,
    ) -> Vec<u8> {
        let n_all = inp.pos.len();
        let nc = pp.classes();
        self.number_rows(inp, n_owned);
        pp.primary.clear();
        pp.primary.extend(pp.code.iter().map(|&c| (c & 0xff) as u8));
        pp.extra_first.clear();
        crate::placement::resize(&mut pp.extra_first, n_all, u32::MAX);
        pp.extra.clear();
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
        self.number_ghost_columns(inp, n_owned);
        row_class
    }
}
