//! The pressure step: the PPE system, its solution, the CG's work, the preconditioner, the
//! coarse boxes, the per-phase wall classes and the handling of a pure-Neumann system.
//! Phase 9 (`solve`) assembles and solves the PPE; phase 10 (`correct`) sets every
//! particle's pressure from the solution and corrects the velocities and positions.

use rayon::prelude::*;

use crate::comm::{Comm, Reduce};
use crate::config::PressureCfg;
use crate::error::SimError;
use crate::forces::ParticleView;
use crate::halo::{Halo, Periodic};
use crate::neighbor::NeighborList;
use crate::particles::{Kind, Particles};
use crate::pressure::cg::{CgStats, CgWork};
use crate::pressure::gradient::PressureGradient;
use crate::pressure::ppe::{PerPhase, PpeInputs, PpeSystem, NO_CLASS};
use crate::pressure::{self, PpeParams, Preconditioner, SourceScheme};
use crate::timers::{Phase, Timers};
use crate::Vector;

/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

/// Everything the pressure solve keeps between steps.
pub(crate) struct PressureStep {
    /// Per-phase wall rows (`walls.pair_density = "per_phase"`).
    pub(crate) per_phase: Option<PerPhase>,
    /// This step's PPE had no Dirichlet row (see `project_rhs`): its global row count.
    pub(crate) ppe_pure_neumann: Option<u64>,
    pub(crate) ppe: PpeSystem,
    pub(crate) cg_ws: CgWork,
    /// The solution: one value per row, then per ghost unknown and ghost extra column.
    pub(crate) x: Vec<f64>,
    /// The pressure-gradient model of the correction.
    pub(crate) gradient: PressureGradient,
    pub(crate) source: SourceScheme,
    /// The PPE's constants; `div_weight`, `pnd_weight` and `dt` are set each step.
    pub(crate) params: PpeParams,
    pub(crate) precond: Preconditioner,
    /// BoomerAMG's hierarchy, kept between steps (`pressure.preconditioner = "boomeramg"`).
    #[cfg(hypre)]
    pub(crate) amg: Option<pressure::boomeramg::BoomerAmg>,
    /// The unknowns' boxes of the global coarse space (`two_level_additive` only) and the
    /// side of the finest boxes [m].
    pub(crate) boxes: pressure::Boxes,
    pub(crate) box_side: f64,
    /// The domain has no void face (every face walled or periodic).
    pub(crate) closed_domain: bool,
    /// Negative pressures are set to zero (`pressure.clamp_negative`).
    pub(crate) clamp_negative: bool,
    /// The largest velocity change of an owned fluid particle in the last correction, over
    /// its step [m/s^2] (this rank's; the acceleration limit of the step), over the
    /// liquids' particles and over the gas's.
    pub(crate) accel_max: [f64; 2],
}

/// What the pressure step reads of the particle state.
pub(crate) struct StepInputs<'a, const D: usize> {
    pub(crate) p: &'a Particles<D>,
    pub(crate) rho: &'a [f64],
    pub(crate) surface: &'a [bool],
    pub(crate) nd: &'a [f64],
    pub(crate) div: &'a [f64],
}

/// The halo the pressure step refreshes over, and the neighbour list.
pub(crate) struct StepDomain<'a> {
    pub(crate) halo: &'a Halo,
    pub(crate) list: &'a NeighborList,
    pub(crate) periodic: &'a Periodic,
    /// At least the global particle count: the bound of the reproducible sums (the scene's
    /// count, fixed through a run even where gas leaves through an open face).
    pub(crate) total: u64,
}

impl PressureStep {
    /// Phase 9, pressure solve: the per-phase wall classes (if any), the PPE assembled
    /// with this step's source weights, made consistent where it is pure Neumann, warm
    /// started from the last pressures and solved by CG. Collective. Returns the CG's
    /// figures; an error if it did not converge.
    pub(crate) fn solve<const D: usize>(
        &mut self,
        dt: f64,
        cfg: &PressureCfg,
        comm: &Comm,
        dom: &StepDomain,
        st: &StepInputs<D>,
        timers: &mut Timers,
    ) -> Result<CgStats, SimError> {
        let n_owned = st.p.n_owned;
        let (div_weight, pnd_weight) = self.source.weights(cfg.gamma_at(dt));
        let prm = PpeParams {
            div_weight,
            pnd_weight,
            dt,
            ..self.params
        };
        let inp = PpeInputs {
            pos: &st.p.pos,
            kind: &st.p.kind,
            rho: st.rho,
            surface: st.surface,
            n: st.nd,
            div: st.div,
        };
        if let Some(pp) = self.per_phase.as_mut() {
            // Per-phase walls: each owned wall's classes, then the ghosts' from their owners.
            timers.time(Phase::Assembly, || {
                let (kind, fluid) = (&st.p.kind, &st.p.fluid);
                pp.class.clear();
                pp.class.extend((0..kind.len()).map(|i| {
                    if kind[i] == Kind::Fluid {
                        pp.class_of_fluid[fluid[i] as usize]
                    } else {
                        NO_CLASS
                    }
                }));
                pp.classify(&inp, n_owned, dom.list, prm.re);
            });
            timers.time(Phase::Halo, || {
                dom.halo.forward(comm, n_owned, &mut pp.code)
            });
        }
        timers.time(Phase::Assembly, || match self.per_phase.as_mut() {
            Some(pp) => self
                .ppe
                .assemble_per_phase(&inp, n_owned, dom.list, &prm, pp),
            None => self.ppe.assemble(&inp, n_owned, dom.list, &prm),
        });
        timers.time(Phase::Assembly, || {
            self.ppe_pure_neumann = if self.closed_domain && prm.alpha == 0.0 {
                self.project_rhs(comm, st, dom.total)
            } else {
                None
            };
            self.warm_start(&st.p.pressure, n_owned);
        });
        if self.precond == Preconditioner::TwoLevelAdditive {
            timers.time(Phase::Assembly, || self.box_keys(&st.p.pos, dom.periodic));
        }
        let stats = timers.time(Phase::Cg, || self.run_cg(cfg, comm, dom, st))?;
        if let Some(total_rows) = self.ppe_pure_neumann {
            timers.time(Phase::Cg, || {
                self.zero_mean_solution(comm, total_rows, dom.total)
            });
        }
        timers.transfer(Phase::Cg, Phase::Halo, stats.refresh_seconds);
        Ok(stats)
    }

    /// CG on the assembled system with this step's preconditioner: mpsflow's own
    /// (`pressure::solve`), or BoomerAMG's V-cycle in mpsflow's CG. Collective.
    fn run_cg<const D: usize>(
        &mut self,
        cfg: &PressureCfg,
        comm: &Comm,
        dom: &StepDomain,
        st: &StepInputs<D>,
    ) -> Result<CgStats, SimError> {
        let n_owned = st.p.n_owned;
        let (halo, row_of) = (dom.halo, &self.ppe.row_of);
        let nrows = self.ppe.matrix.nrows();
        let per_phase = self.per_phase.as_ref();
        let sys = pressure::System {
            a: &self.ppe.matrix,
            b: &self.ppe.rhs,
            tol: cfg.tolerance,
            max_iter: cfg.max_iterations,
            comm,
            n_bound: dom.total,
            reproducible: cfg.reproducible,
        };
        let refresh =
            |v: &mut [f64]| refresh_ghosts(halo, comm, n_owned, row_of, nrows, per_phase, v);
        #[cfg(hypre)]
        if self.precond == Preconditioner::Boomeramg {
            let Some(amg) = self.amg.as_mut() else {
                return Err(SimError::HypreNeedsMpi);
            };
            let Some(raw) = comm.raw() else {
                return Err(SimError::HypreNeedsMpi);
            };
            let ids: Vec<u64> = self
                .ppe
                .particle_of
                .iter()
                .map(|&i| st.p.id[i as usize])
                .collect();
            let inp = pressure::boomeramg::AmgInputs {
                raw,
                rank: comm.rank(),
                ids: &ids,
                singular: self.ppe_pure_neumann.is_some(),
            };
            let r = amg.solve(&sys, &mut self.x, &mut self.cg_ws, &inp, refresh);
            return crate::sim::agree(comm, r);
        }
        Ok(pressure::solve(
            &sys,
            &mut self.x,
            self.precond,
            &mut self.cg_ws,
            &self.boxes,
            refresh,
        ))
    }

    /// Warm start: the last pressures of the unknowns, then of the ghost unknowns and the
    /// ghost walls' extra columns (per-phase walls).
    fn warm_start(&mut self, pres: &[f64], n_owned: usize) {
        let (po, row_of) = (&self.ppe.particle_of, &self.ppe.row_of);
        self.x.clear();
        self.x.extend(po.iter().map(|&i| pres[i as usize]));
        self.x.extend((n_owned..pres.len()).map(
            |g| {
                if row_of[g] != u32::MAX {
                    pres[g]
                } else {
                    0.0
                }
            },
        ));
        if let Some(pp) = &self.per_phase {
            let ghost_extras = &pp.extra[pp.n_extra_owned..];
            self.x
                .extend(ghost_extras.iter().map(|&(g, _)| pres[g as usize]));
        }
    }

    /// The coarse-space box of every unknown (`two_level_additive`).
    fn box_keys<const D: usize>(&mut self, pos: &[Vector<D>], per: &Periodic) {
        let side = self.box_side;
        self.boxes.keys.clear();
        self.boxes
            .keys
            .extend(self.ppe.particle_of.iter().map(|&i| {
                pressure::Boxes::key(
                    pos[i as usize].as_slice(),
                    &per.lo,
                    &per.hi,
                    &per.axes,
                    side,
                )
            }));
    }

    /// Phase 10, correct: every particle's pressure from the solution (`scatter_pressure`),
    /// then u = u* - dt grad(p) / rho and r = r* + dt (u - u*) on the owned fluid
    /// particles. Collective.
    pub(crate) fn correct<const D: usize>(
        &mut self,
        dt: f64,
        comm: &Comm,
        dom: &StepDomain,
        walls: &Hydrostatic<D>,
        state: CorrectState<D>,
        timers: &mut Timers,
    ) {
        let CorrectState {
            p,
            rho,
            surface,
            scratch,
            gas,
        } = state;
        timers.time(Phase::Correct, || {
            self.scatter_pressure(self.clamp_negative, comm, dom.halo, walls, p, rho);
            let n_owned = p.n_owned;
            let v = ParticleView {
                pos: &p.pos,
                vel: &p.vel,
                kind: &p.kind,
                fluid: &p.fluid,
                rho,
                mu: &[],
                fluid_density: &[],
                list: dom.list,
                n_owned,
            };
            let (pres, kind) = (&p.pressure, &p.kind);
            let grad = self.gradient;
            let per_phase = self.per_phase.as_ref();
            scratch[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, du)| {
                    *du = if kind[i] == Kind::Fluid {
                        grad.velocity_change(dt, i, &v, pres, surface, per_phase)
                    } else {
                        Vector::<D>::zeros()
                    };
                });
            let (vel, pos) = (&mut p.vel[..n_owned], &mut p.pos[..n_owned]);
            let fluid = &p.fluid[..n_owned];
            let mut du2 = [0.0f64; 2];
            for (((v, x), du), (&k, &f)) in vel
                .iter_mut()
                .zip(pos.iter_mut())
                .zip(&scratch[..n_owned])
                .zip(kind.iter().zip(fluid))
            {
                *v += du;
                *x += du * dt;
                let g = usize::from(k == Kind::Fluid && gas[f as usize]);
                du2[g] = du2[g].max(du.norm_squared());
            }
            self.accel_max = du2.map(|d| d.sqrt() / dt);
        });
    }

    /// Pressure of every particle from the solution: unknowns from x, free-surface particles
    /// zero, dummies hydrostatically extrapolated from their wall particle (which may be a
    /// ghost, hence the refresh in between). Ghost pressures are refreshed. Collective.
    fn scatter_pressure<const D: usize>(
        &mut self,
        clamp: bool,
        comm: &Comm,
        halo: &Halo,
        walls: &Hydrostatic<D>,
        p: &mut Particles<D>,
        rho: &[f64],
    ) {
        let n_owned = p.n_owned;
        for i in 0..n_owned {
            let r = self.ppe.row_of[i];
            if r != u32::MAX {
                let v = self.x[r as usize];
                p.pressure[i] = if clamp { v.max(0.0) } else { v };
            } else if p.kind[i] != Kind::Dummy {
                p.pressure[i] = 0.0;
            }
        }
        halo.forward(comm, n_owned, &mut p.pressure);
        for i in (0..n_owned).filter(|&i| p.kind[i] == Kind::Dummy) {
            let w = walls.partner_local[i];
            p.pressure[i] = if w == u32::MAX {
                0.0
            } else {
                let w = w as usize;
                p.pressure[w] + rho[w] * walls.g.dot(&(p.pos[i] - p.pos[w]))
            };
        }
        halo.forward(comm, n_owned, &mut p.pressure);
        if self.per_phase.is_some() {
            self.scatter_class_pressures(clamp, comm, halo, walls, p);
        }
    }

    /// With per-phase walls, the pressure of every wall and dummy as each class sees it
    /// (`PerPhase::class_p`): the ghost part of the solution refreshed (extra columns
    /// included), each wall's class pressures from it, each owned dummy's extrapolated
    /// hydrostatically from its wall partner with the class's density, and the dummies'
    /// refreshed on the ghosts. Collective.
    fn scatter_class_pressures<const D: usize>(
        &mut self,
        clamp: bool,
        comm: &Comm,
        halo: &Halo,
        walls: &Hydrostatic<D>,
        p: &Particles<D>,
    ) {
        let Some(pp) = self.per_phase.as_mut() else {
            return;
        };
        let n_owned = p.n_owned;
        let nrows = self.ppe.matrix.nrows();
        let row_of = &self.ppe.row_of;
        refresh_ghosts(halo, comm, n_owned, row_of, nrows, Some(pp), &mut self.x);
        let (kind, pres, pos) = (&p.kind, &p.pressure, &p.pos);
        let nc = pp.classes();
        let n_all = pos.len();
        let mut cp = std::mem::take(&mut pp.class_p);
        cp.clear();
        crate::placement::resize(&mut cp, n_all * nc, 0.0);
        for j in (0..n_all).filter(|&j| kind[j] == Kind::Wall) {
            for c in 0..nc {
                cp[j * nc + c] = pp.wall_pressure(&self.x, pres[j], j, c as u8, clamp);
            }
        }
        for i in (0..n_owned).filter(|&i| kind[i] == Kind::Dummy) {
            let w = walls.partner_local[i];
            if w == u32::MAX {
                continue;
            }
            let w = w as usize;
            for c in 0..nc {
                cp[i * nc + c] = cp[w * nc + c] + pp.rho_class[c] * walls.g.dot(&(pos[i] - pos[w]));
            }
        }
        {
            let (owned, ghosts) = cp.split_at_mut(n_owned * nc);
            let owned: &[f64] = owned;
            let dummy_slots = |j: usize| if kind[j] == Kind::Dummy { nc } else { 0 };
            halo.forward_var(
                comm,
                n_owned,
                dummy_slots,
                |i, buf| {
                    if kind[i] == Kind::Dummy {
                        buf.extend_from_slice(&owned[i * nc..(i + 1) * nc]);
                    }
                },
                |g, vals| {
                    let o = (g - n_owned) * nc;
                    ghosts[o..o + vals.len()].copy_from_slice(vals);
                },
            );
        }
        for (g, src) in halo.image_pairs(n_owned) {
            if kind[g] == Kind::Dummy {
                cp.copy_within(src * nc..(src + 1) * nc, g * nc);
            }
        }
        pp.class_p = cp;
    }

    /// In a closed domain without void, no PPE row is Dirichlet and the matrix is singular
    /// (constants are its null space): the system is made consistent by removing the mean
    /// of the right-hand side, so CG converges to a solution fixed up to a constant.
    /// Returns the global row count where that was needed. Collective (reproducible sums).
    fn project_rhs<const D: usize>(
        &mut self,
        comm: &Comm,
        st: &StepInputs<D>,
        total: u64,
    ) -> Option<u64> {
        let n_owned = st.p.n_owned;
        let (kind, surface) = (&st.p.kind, st.surface);
        let dirichlet = (0..n_owned)
            .filter(|&i| kind[i] != Kind::Dummy && surface[i])
            .count() as u64;
        let rows = self.ppe.matrix.nrows();
        let [dirichlet, total_rows] = comm.sum_u64s(&[dirichlet, rows as u64])[..] else {
            return None;
        };
        if dirichlet > 0 || total_rows == 0 {
            return None;
        }
        let rhs = &mut self.ppe.rhs;
        let m = comm.max(rhs.iter().fold(0.0f64, |a, &b| a.max(b.abs())));
        let [sum] = pressure::fixed::exact_sums(rows, total, [m], comm, |i| [rhs[i]]);
        let mean = sum / total_rows as f64;
        rhs.iter_mut().for_each(|b| *b -= mean);
        Some(total_rows)
    }

    /// Shifts the solution of a pure-Neumann PPE to zero mean over the unknowns (the
    /// constant is arbitrary; this keeps it from drifting). Collective.
    fn zero_mean_solution(&mut self, comm: &Comm, total_rows: u64, total: u64) {
        let rows = self.ppe.matrix.nrows();
        let x = &mut self.x;
        let m = comm.max(x[..rows].iter().fold(0.0f64, |a, &b| a.max(b.abs())));
        let [sum] = pressure::fixed::exact_sums(rows, total, [m], comm, |i| [x[i]]);
        let mean = sum / total_rows.max(1) as f64;
        x.iter_mut().for_each(|v| *v -= mean);
    }
}

/// What the correction changes and reads of the particle state.
pub(crate) struct CorrectState<'a, const D: usize> {
    pub(crate) p: &'a mut Particles<D>,
    pub(crate) rho: &'a [f64],
    pub(crate) surface: &'a [bool],
    pub(crate) scratch: &'a mut [Vector<D>],
    /// Whether each fluid is a gas (`Phases::gas`).
    pub(crate) gas: &'a [bool],
}

/// The hydrostatic extrapolation of the dummies' pressures: each owned dummy's wall
/// partner (local index, else u32::MAX) and gravity.
pub(crate) struct Hydrostatic<'a, const D: usize> {
    pub(crate) partner_local: &'a [u32],
    pub(crate) g: &'a Vector<D>,
}

/// The one ghost refresh of a CG vector `v` (rows, then the ghost unknowns' columns):
/// each ghost's column from its owner's row, and under per-phase walls its extra columns
/// too (`PerPhase::slots` values each, one message each way); then the periodic images from
/// their sources. Collective.
pub(crate) fn refresh_ghosts(
    halo: &Halo,
    comm: &Comm,
    n_owned: usize,
    row_of: &[u32],
    nrows: usize,
    per_phase: Option<&PerPhase>,
    v: &mut [f64],
) {
    let row = |rows: &[f64], i: usize| {
        let r = row_of[i];
        if r == u32::MAX {
            0.0
        } else {
            rows[r as usize]
        }
    };
    let Some(pp) = per_phase else {
        let (rows, ghosts) = v.split_at_mut(nrows);
        let rows: &[f64] = rows;
        halo.forward_by(
            comm,
            n_owned,
            |i| row(rows, i),
            |g, val| ghosts[g - n_owned] = val,
        );
        // Periodic images: the value of their source (a row or a ghost).
        for (g, src) in halo.image_pairs(n_owned) {
            ghosts[g - n_owned] = if src >= n_owned {
                ghosts[src - n_owned]
            } else {
                row(rows, src)
            };
        }
        return;
    };
    {
        let (rows, ghosts) = v.split_at_mut(nrows);
        let rows: &[f64] = rows;
        halo.forward_var(
            comm,
            n_owned,
            |j| pp.slots(j),
            |i, buf| {
                buf.push(row(rows, i));
                buf.extend(pp.extras_of(i).map(|k| rows[pp.extra_col(k) as usize]));
            },
            |g, vals| {
                let r = row_of[g];
                if r != u32::MAX {
                    ghosts[r as usize - nrows] = vals[0];
                }
                for (m, k) in pp.extras_of(g).enumerate() {
                    ghosts[pp.extra_col(k) as usize - nrows] = vals[1 + m];
                }
            },
        );
    }
    for (g, src) in halo.image_pairs(n_owned) {
        let (rg, rs) = (row_of[g], row_of[src]);
        if rg != u32::MAX {
            v[rg as usize] = if rs == u32::MAX { 0.0 } else { v[rs as usize] };
        }
        for (kg, ks) in pp.extras_of(g).zip(pp.extras_of(src)) {
            v[pp.extra_col(kg) as usize] = v[pp.extra_col(ks) as usize];
        }
    }
}
