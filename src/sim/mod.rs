//! The time loop. One step reads like the method:
//! predict (viscosity + gravity), migrate / refresh ghosts, neighbour search, collision,
//! number density, pressure solve, correct, statistics, output.

use rayon::prelude::*;

use crate::comm::{Comm, Reduce};
use crate::config::{axis_names, Case, Face, WallPairDensity, WallSurface};
use crate::decomp::{Slabs, DUMMY_LOAD};
use crate::error::SimError;
use crate::halo::{migrate, Halo};
use crate::multiphase::{harmonic_density, nearest_density, smoothed_density};
use crate::neighbor::{build_list, CellGrid};
use crate::particles::{Kind, NO_PARTNER};
use crate::pressure::gradient::PressureGradient;
use crate::pressure::ppe::{PerPhase, PpeInputs, NO_CLASS};
use crate::pressure::{self, PpeParams, Preconditioner};
use crate::shifting::{ShiftVelocity, Shifting};
use crate::timers::{Phase, Timers};
use crate::timestep::DtLimits;
use crate::viscosity::ViscosityModel;
use crate::Vector;

mod diagnostics;
mod domain;
mod models;
mod report;
mod restart;
mod run;
mod setup;
mod state;
mod stats;
mod summary;

use crate::pressure::step::PressureStep;
use diagnostics::Diagnostics;
use domain::Domain;
use models::Models;
use state::State;

pub use report::{CaseReport, TensionReport};
pub use run::RunOptions;
pub use summary::{fmt_secs, RankFigures, Summary};

/// Particles are re-sorted by cell every this many steps, for memory locality.
const REORDER_INTERVAL: u64 = 25;
/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

/// One simulation on one rank: the case, and the parts a step works on. Each phase of the
/// step (`advance`) is a function of the part that owns its data.
pub struct Simulation<const D: usize> {
    case: Case,
    clock: Clock,
    domain: Domain<D>,
    state: State<D>,
    models: Models<D>,
    pressure: PressureStep,
    diag: Diagnostics,
}

/// Simulated time and step count.
pub(crate) struct Clock {
    pub(crate) time: f64,
    pub(crate) step: u64,
    pub(crate) last_dt: f64,
    /// Set by `restore`: where the run loop's output schedule resumes.
    pub(crate) resume: Option<Resume>,
}

/// The output schedule of a restarted run (checkpoint.rs).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Resume {
    next_output: f64,
    next_checkpoint: f64,
    snapshots: usize,
}

impl<const D: usize> Simulation<D> {
    /// Builds the ghost layer over the owned particles and sizes every per-particle array
    /// for owned + ghost particles. Collective.
    fn layout(&mut self, comm: &Comm) -> Result<(), SimError> {
        let (dw, d) = (self.domain.depth_wall, self.domain.depth);
        self.domain.halo.build(
            &mut self.state.p,
            &self.domain.slabs,
            &self.domain.periodic,
            comm,
            |k| {
                if k == Kind::Wall {
                    dw
                } else {
                    d
                }
            },
        );
        let n = self.state.p.len();
        self.domain.ghost_sum += self.domain.halo.ghosts() as u64;
        let ph = &self.state.phases;
        self.state.rho.clear();
        self.state.rho.extend(
            self.state
                .p
                .fluid
                .iter()
                .map(|&f| ph.density[f.max(0) as usize]),
        );
        if ph.wall_smoothing {
            self.state.rho0.clear();
            self.state.rho0.extend_from_slice(&self.state.rho);
        }
        self.state.mu.clear();
        self.state.mu.extend(
            self.state
                .p
                .fluid
                .iter()
                .map(|&f| ph.dynamic_viscosity[f.max(0) as usize]),
        );
        self.state.nd.resize(n, 0.0);
        self.state.div.resize(n, 0.0);
        self.state.surface.resize(n, false);
        self.state.scratch.resize(n, Vector::<D>::zeros());
        self.state.scratch_dx.resize(n, Vector::<D>::zeros());
        // Each owned dummy's partner, among the local (owned or ghost) walls; of several
        // copies (periodic images share the id), the nearest.
        let mut walls: std::collections::HashMap<u64, Vec<u32>> = Default::default();
        for i in (0..n).filter(|&i| self.state.p.kind[i] == Kind::Wall) {
            walls.entry(self.state.p.id[i]).or_default().push(i as u32);
        }
        self.domain.partner_local.clear();
        for i in 0..self.state.p.n_owned {
            let w = self.state.p.partner[i];
            let x = self.state.p.pos[i];
            let pos = &self.state.p.pos;
            self.domain.partner_local.push(if w == NO_PARTNER {
                u32::MAX
            } else {
                let nearest = walls.get(&w).and_then(|c| {
                    c.iter().copied().min_by(|&a, &b| {
                        let da = (pos[a as usize] - x).norm_squared();
                        let db = (pos[b as usize] - x).norm_squared();
                        da.total_cmp(&db)
                    })
                });
                match nearest {
                    Some(j) => j,
                    None => {
                        return Err(SimError::Internal(format!(
                            "the wall partner (id {w}) of dummy particle id {} is not in the halo of rank {}",
                            self.state.p.id[i],
                            comm.rank()
                        )))
                    }
                }
            });
        }
        Ok(())
    }

    /// The smoothed density (multiphase.rs) of the owned fluid and wall particles, then of
    /// the ghosts. Needs the neighbour list. Nothing to do with one density. Collective.
    fn smooth_density(&mut self, comm: &Comm) {
        if !self.state.phases.wall_smoothing {
            return;
        }
        let fluids_too = self.state.phases.smoothing;
        let rule = self.case.walls.pair_density;
        let n_owned = self.state.p.n_owned;
        let (pos, kind, rho0, list, re) = (
            &self.state.p.pos,
            &self.state.p.kind,
            &self.state.rho0,
            &self.domain.list,
            self.state.re,
        );
        self.state.rho[..n_owned]
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, r)| {
                if kind[i] == Kind::Wall && rule == WallPairDensity::Harmonic {
                    *r = harmonic_density(i, pos, kind, rho0, list, re);
                } else if kind[i] == Kind::Wall && rule == WallPairDensity::Nearest {
                    *r = nearest_density(i, pos, kind, rho0, list, re);
                } else if kind[i] == Kind::Wall || (fluids_too && kind[i] == Kind::Fluid) {
                    *r = smoothed_density(i, pos, kind, rho0, list, re);
                }
            });
        self.domain.halo.forward(comm, n_owned, &mut self.state.rho);
    }

    /// The work of owned particle i for the balance: its neighbour count (the search, the
    /// number density, its PPE row and its gradient all walk that list) plus DUMMY_LOAD, so
    /// that a dummy (no list of its own) counts little. Needs the list of the owned set.
    fn work(&self, i: usize) -> f64 {
        DUMMY_LOAD + self.domain.list.of(i).len() as f64
    }

    /// This rank's load for balancing.
    fn load(&self) -> f64 {
        (0..self.state.p.n_owned).map(|i| self.work(i)).sum()
    }

    /// Whether a wall particle's number-density deficit enters its PPE source (seed eq. 9
    /// as written): with `walls.suction`, or where no free surface is judged (a domain
    /// filled with particles: a deficit there is a density error). Where one is, only a
    /// wall's excess enters: next to void its deficit is geometry, and a wall above the
    /// water line or at a container's edge would pull fluid toward it.
    pub fn wall_suction(&self) -> bool {
        self.case.walls.suction || !self.pressure.free_surface
    }

    /// Sorts the owned particles by cell for memory locality (ghosts must be dropped first;
    /// `layout` rebuilds the derived arrays).
    fn reorder(&mut self) {
        self.state.p.truncate_to_owned();
        let grid = CellGrid::build(&self.state.p.pos, &self.state.p.id, self.state.re);
        let perm = grid.cell_order(self.state.p.n_owned);
        self.state.p.permute(&perm);
    }

    fn search(&mut self) {
        let grid = CellGrid::build(&self.state.p.pos, &self.state.p.id, self.state.re);
        // Dummy particles need no neighbours of their own: they only serve as neighbours.
        // Nor does a dry wall particle where the free surface is judged by the walls' fluid
        // side: with no fluid particle in its neighbour cells (none within r_e) it is
        // free-surface (p = 0): its fluid count, zero, is below `surface_beta` (> 0, checked
        // by the case) times the part of N0 that its walls and dummies leave, which is not
        // empty next to the dry inside of the domain. No kernel reads anything else from
        // its row: its number density enters no PPE row, its divergence is zero and its
        // smoothed density is its own. So it gets an empty row, the same run bit for bit
        // (checked on the dam breaks and tanks), and the dry walls of a dam break cost no
        // search.
        let (pos, kind) = (&self.state.p.pos, &self.state.p.kind);
        let wet = (self.pressure.free_surface && self.case.walls.surface == WallSurface::FluidSide)
            .then(|| grid.cells_with(|j| kind[j] == Kind::Fluid));
        build_list(
            pos,
            self.state.p.n_owned,
            self.state.re,
            &grid,
            &mut self.domain.list,
            |i| match (kind[i], &wet) {
                (Kind::Dummy, _) => false,
                (Kind::Wall, Some(wet)) => grid.near_flagged(&pos[i], wet),
                _ => true,
            },
        );
    }

    fn c_lap(&self) -> f64 {
        2.0 * D as f64 / (self.state.consts.lambda * self.state.consts.n0)
    }

    fn fluid_max_speed(&self) -> f64 {
        let (vel, kind) = (&self.state.p.vel, &self.state.p.kind);
        (0..self.state.p.n_owned)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| kind[i] == Kind::Fluid)
            .map(|i| vel[i].norm())
            .reduce(|| 0.0, f64::max)
    }

    /// The time step for the next step, and its limits.
    pub fn limits(&self, comm: &Comm) -> DtLimits {
        let u_max = comm.max(self.fluid_max_speed());
        DtLimits::new(&self.case, u_max, self.models.nu_max, self.state.g.norm())
    }

    /// Advances one step of length dt.
    pub fn advance(&mut self, dt: f64, comm: &Comm) -> Result<(), SimError> {
        let mut timers = std::mem::take(&mut self.diag.timers);
        let r = self.advance_timed(dt, comm, &mut timers);
        self.diag.timers = timers;
        r
    }

    fn advance_timed(&mut self, dt: f64, comm: &Comm, timers: &mut Timers) -> Result<(), SimError> {
        let n_owned = self.state.p.n_owned;
        let re = self.state.re;
        let c_lap = self.c_lap();
        let c_grad = D as f64 / self.state.consts.n0;

        // 0. The ghosts take the positions and velocities of the last correction.
        timers.time(Phase::Halo, || {
            self.domain
                .halo
                .forward_vectors(comm, n_owned, &mut self.state.p.pos, true);
            self.domain
                .halo
                .forward_vectors(comm, n_owned, &mut self.state.p.vel, false);
        });

        // 1. Predict: u* = u + dt (nu lap u + g + F_s / m), r* = r + dt u*.
        if let Some(t) = &self.models.tension {
            timers.time(Phase::Explicit, || {
                let (pos, kind, fluid, list) = (
                    &self.state.p.pos,
                    &self.state.p.kind,
                    &self.state.p.fluid,
                    &self.domain.list,
                );
                self.models.band.resize(pos.len(), 0.0);
                self.models.sigma.resize(pos.len(), 0.0);
                self.models.band[..n_owned]
                    .par_iter_mut()
                    .zip(self.models.sigma[..n_owned].par_iter_mut())
                    .enumerate()
                    .with_min_len(MIN_LEN)
                    .for_each(|(i, (b, s))| {
                        (*b, *s) = if kind[i] == Kind::Fluid {
                            t.particle_band(i, pos, kind, fluid, list)
                        } else {
                            (0.0, 0.0)
                        };
                    });
            });
            timers.time(Phase::Halo, || {
                self.domain
                    .halo
                    .forward(comm, n_owned, &mut self.models.band);
                self.domain
                    .halo
                    .forward(comm, n_owned, &mut self.models.sigma);
            });
        }
        if let Some(csf) = &self.models.csf {
            let n_all = self.state.p.len();
            self.models.normals.resize(csf.energies.len(), Vec::new());
            for (k, &(a, _)) in csf.energies.iter().enumerate() {
                timers.time(Phase::Explicit, || {
                    let (pos, kind, fluid, list) = (
                        &self.state.p.pos,
                        &self.state.p.kind,
                        &self.state.p.fluid,
                        &self.domain.list,
                    );
                    let nv = &mut self.models.normals[k];
                    nv.resize(n_all, Vector::<D>::zeros());
                    nv[..n_owned]
                        .par_iter_mut()
                        .enumerate()
                        .with_min_len(MIN_LEN)
                        .for_each(|(i, n)| {
                            *n = if kind[i] == Kind::Fluid {
                                csf.normal(a, i, pos, kind, fluid, list)
                            } else {
                                Vector::<D>::zeros()
                            };
                        });
                });
                timers.time(Phase::Halo, || {
                    self.domain.halo.forward_vectors(
                        comm,
                        n_owned,
                        &mut self.models.normals[k],
                        false,
                    )
                });
            }
        }
        timers.time(Phase::Explicit, || {
            let (pos, vel, kind, fluid) = (
                &self.state.p.pos,
                &self.state.p.vel,
                &self.state.p.kind,
                &self.state.p.fluid,
            );
            let (csf, normals, density) = (
                self.models.csf.as_ref(),
                &self.models.normals,
                &self.state.phases.density,
            );
            let (mu, rho, list, g) = (
                &self.state.mu,
                &self.state.rho,
                &self.domain.list,
                self.state.g,
            );
            let tension = self.models.tension.as_ref();
            let friction = &self.models.friction;
            let (band, sigma) = (&self.models.band, &self.models.sigma);
            let visc = ViscosityModel::Laplacian(
                self.models.viscosity_mean,
                self.models.viscous_stress,
                self.state.consts.n0,
            );
            self.state.scratch[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, us)| {
                    *us = if kind[i] == Kind::Fluid {
                        let mut a = visc
                            .acceleration(i, pos, vel, kind, mu, rho, list, c_lap, re, friction);
                        if let Some(t) = tension {
                            a += t.acceleration(i, pos, kind, fluid, band, sigma, list);
                        }
                        if let Some(c) = csf {
                            for (k, &(fa, e)) in c.energies.iter().enumerate() {
                                a += c.acceleration(
                                    fa,
                                    e,
                                    i,
                                    pos,
                                    kind,
                                    fluid,
                                    &normals[k],
                                    density,
                                    list,
                                );
                            }
                        }
                        vel[i] + (a + g) * dt
                    } else {
                        vel[i]
                    };
                });
            self.state.p.vel[..n_owned].copy_from_slice(&self.state.scratch[..n_owned]);
            let (vel, kind) = (&self.state.p.vel, &self.state.p.kind);
            self.state.p.pos[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, x)| {
                    if kind[i] == Kind::Fluid {
                        *x += vel[i] * dt;
                    }
                });
        });

        // 2. Domain check, then migration of the particles that left this rank's slab
        //    (after re-cutting the slabs when the load is out of balance).
        timers.time(Phase::Migration, || -> Result<(), SimError> {
            for x in &mut self.state.p.pos[..n_owned] {
                self.domain.periodic.wrap(x);
            }
            let r = self.check_domain();
            agree(comm, r)?;
            if comm.size() > 1
                && (self.clock.step + 1).is_multiple_of(self.case.parallel.rebalance_interval)
            {
                self.rebalance(comm, false)?;
            }
            let ring = self.domain.periodic.ring(comm.size());
            migrate(
                &mut self.state.p,
                &self.domain.slabs,
                comm,
                self.domain.total,
                ring,
            )?;
            Ok(())
        })?;
        if self.clock.step.is_multiple_of(REORDER_INTERVAL) {
            timers.time(Phase::Search, || self.reorder());
        }

        // 3. New ghost layer, then the neighbour search at the predicted positions.
        timers.time(Phase::Halo, || -> Result<(), SimError> {
            let r = self.layout(comm);
            agree(comm, r)
        })?;
        let n_owned = self.state.p.n_owned;
        timers.time(Phase::Search, || self.search());
        if self.domain.keep_search {
            self.domain.search_copy.clear();
            self.domain
                .search_copy
                .extend_from_slice(&self.state.p.pos[..n_owned]);
        }
        timers.time(Phase::Density, || self.smooth_density(comm));

        // 4. Collision of too-close pairs.
        if let Some(col) = self.models.collision {
            timers.time(Phase::Collision, || {
                let (pos, vel, kind, rho, list) = (
                    &self.state.p.pos,
                    &self.state.p.vel,
                    &self.state.p.kind,
                    &self.state.rho,
                    &self.domain.list,
                );
                let (fluid, gas) = (&self.state.p.fluid, &self.state.phases.gas);
                self.state.scratch[..n_owned]
                    .par_iter_mut()
                    .zip(self.state.scratch_dx[..n_owned].par_iter_mut())
                    .enumerate()
                    .with_min_len(MIN_LEN)
                    .for_each(|(i, (dv, dx))| {
                        (*dv, *dx) = if kind[i] == Kind::Fluid {
                            col.delta_v(i, pos, vel, kind, rho, fluid, gas, list)
                        } else {
                            (Vector::<D>::zeros(), Vector::<D>::zeros())
                        };
                    });
                for i in 0..n_owned {
                    let (dv, dx) = (self.state.scratch[i], self.state.scratch_dx[i]);
                    self.diag.collided += u64::from(dv != Vector::<D>::zeros());
                    self.diag.pushed += u64::from(dx != Vector::<D>::zeros());
                    self.state.p.vel[i] += dv;
                    self.state.p.pos[i] += dv * dt + dx;
                }
            });
            timers.time(Phase::Halo, || {
                self.domain
                    .halo
                    .forward_vectors(comm, n_owned, &mut self.state.p.pos, true);
                self.domain
                    .halo
                    .forward_vectors(comm, n_owned, &mut self.state.p.vel, false);
            });
        }

        // 5. Number density n*, neighbour count, free surface, divergence of u*.
        timers.time(Phase::Density, || {
            let (pos, vel, kind, list) = (
                &self.state.p.pos,
                &self.state.p.vel,
                &self.state.p.kind,
                &self.domain.list,
            );
            // Neither a gas particle nor a particle with a gas neighbour is a free-surface
            // (Dirichlet) particle: gas particles cluster and thin out inside a bubble, and
            // a Dirichlet p = 0 in or next to the gas collapses the bubble's pressure. The
            // free surface is that of a liquid (or wall) facing void.
            let (gas, fluid) = (&self.state.phases.gas, &self.state.p.fluid);
            let any_gas = gas.iter().any(|&g| g);
            let judge = self.pressure.free_surface;
            let beta_n0 = self.case.pressure.surface_beta * self.state.consts.count0 as f64;
            let beta_nd = self.case.pressure.surface_density * self.state.consts.n0;
            let fluid_side = self.case.walls.surface == WallSurface::FluidSide;
            let (beta, count0) = (
                self.case.pressure.surface_beta,
                self.state.consts.count0 as f64,
            );
            self.state.nd[..n_owned]
                .par_iter_mut()
                .zip(self.state.div[..n_owned].par_iter_mut())
                .zip(self.state.surface[..n_owned].par_iter_mut())
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, ((n, dv), s))| {
                    let ui = vel[i];
                    let mut nn = 0.0;
                    let mut cc = 0u32;
                    let mut d = 0.0;
                    let mut near_gas = false;
                    let mut solid = 0u32;
                    list.for_each_within(i, pos, re, |j, rij, r2, w| {
                        nn += w;
                        cc += 1;
                        solid += u32::from(kind[j] != Kind::Fluid);
                        d += (vel[j] - ui).dot(&rij) * w / r2;
                        if any_gas && kind[j] == Kind::Fluid {
                            near_gas |= gas[fluid[j] as usize];
                        }
                    });
                    *n = nn;
                    *dv = d * c_grad;
                    let is_gas = kind[i] == Kind::Fluid && gas[fluid[i] as usize];
                    *s = judge
                        && kind[i] != Kind::Dummy
                        && !is_gas
                        && !near_gas
                        && if fluid_side && kind[i] == Kind::Wall {
                            // The fluid side of the neighbourhood against its share of N0.
                            ((cc - solid) as f64) < beta * (count0 - solid as f64)
                        } else {
                            (cc as f64) < beta_n0 || nn < beta_nd
                        };
                });
        });
        timers.time(Phase::Halo, || {
            self.domain
                .halo
                .forward_bool(comm, n_owned, &mut self.state.surface)
        });

        // 6. Pressure Poisson equation: assemble and solve.
        let (div_weight, pnd_weight) = self
            .pressure
            .source
            .weights(self.case.pressure.gamma_at(dt));
        let prm = PpeParams {
            c_lap: self.pressure.c_ppe,
            laplacian: self.pressure.laplacian,
            n0: self.state.consts.n0,
            div_weight,
            pnd_weight,
            dt,
            alpha: self.case.pressure.compressibility,
            re,
            wall_suction: self.wall_suction(),
            wall_fluid_density: self.case.walls.pair_density == WallPairDensity::Fluid,
        };
        let inp = PpeInputs {
            pos: &self.state.p.pos,
            kind: &self.state.p.kind,
            rho: &self.state.rho,
            surface: &self.state.surface,
            n: &self.state.nd,
            div: &self.state.div,
        };
        if let Some(pp) = self.pressure.per_phase.as_mut() {
            // Per-phase walls: each owned wall's classes, then the ghosts' from their owners.
            timers.time(Phase::Assembly, || {
                let (kind, fluid) = (&self.state.p.kind, &self.state.p.fluid);
                pp.class.clear();
                pp.class.extend((0..kind.len()).map(|i| {
                    if kind[i] == Kind::Fluid {
                        pp.class_of_fluid[fluid[i] as usize]
                    } else {
                        NO_CLASS
                    }
                }));
                pp.classify(&inp, n_owned, &self.domain.list, re);
            });
            timers.time(Phase::Halo, || {
                self.domain.halo.forward(comm, n_owned, &mut pp.code)
            });
        }
        timers.time(Phase::Assembly, || {
            if let Some(pp) = self.pressure.per_phase.as_mut() {
                self.pressure
                    .ppe
                    .assemble_per_phase(&inp, n_owned, &self.domain.list, &prm, pp);
            } else {
                self.pressure
                    .ppe
                    .assemble(&inp, n_owned, &self.domain.list, &prm);
            }
        });
        timers.time(Phase::Assembly, || {
            self.pressure.ppe_pure_neumann = if self.domain.closed_domain && prm.alpha == 0.0 {
                self.project_rhs(comm)
            } else {
                None
            };
            // Warm start: last pressures of the unknowns, then of the ghost unknowns.
            let (pres, po, row_of) = (
                &self.state.p.pressure,
                &self.pressure.ppe.particle_of,
                &self.pressure.ppe.row_of,
            );
            self.pressure.x.clear();
            self.pressure.x.extend(po.iter().map(|&i| pres[i as usize]));
            self.pressure.x.extend((n_owned..pres.len()).map(|g| {
                if row_of[g] != u32::MAX {
                    pres[g]
                } else {
                    0.0
                }
            }));
            // The ghost walls' extra columns (per-phase walls).
            if let Some(pp) = &self.pressure.per_phase {
                let ghost_extras = &pp.extra[pp.n_extra_owned..];
                self.pressure
                    .x
                    .extend(ghost_extras.iter().map(|&(g, _)| pres[g as usize]));
            }
        });
        if self.pressure.precond == Preconditioner::TwoLevelAdditive {
            timers.time(Phase::Assembly, || {
                let per = &self.domain.periodic;
                let (pos, side) = (&self.state.p.pos, self.pressure.box_side);
                self.pressure.boxes.keys.clear();
                self.pressure
                    .boxes
                    .keys
                    .extend(self.pressure.ppe.particle_of.iter().map(|&i| {
                        pressure::Boxes::key(
                            pos[i as usize].as_slice(),
                            &per.lo,
                            &per.hi,
                            &per.axes,
                            side,
                        )
                    }));
            });
        }
        let st = timers.time(Phase::Cg, || {
            let (halo, row_of) = (&self.domain.halo, &self.pressure.ppe.row_of);
            let nrows = self.pressure.ppe.matrix.nrows();
            let per_phase = self.pressure.per_phase.as_ref();
            pressure::solve(
                &self.pressure.ppe.matrix,
                &self.pressure.ppe.rhs,
                &mut self.pressure.x,
                self.case.pressure.tolerance,
                self.case.pressure.max_iterations,
                self.pressure.precond,
                comm,
                &mut self.pressure.cg_ws,
                self.domain.total,
                self.case.pressure.reproducible,
                &self.pressure.boxes,
                |v: &mut [f64]| {
                    if let Some(pp) = per_phase {
                        refresh_per_phase(halo, comm, n_owned, row_of, nrows, pp, v);
                        return;
                    }
                    let (rows, ghosts) = v.split_at_mut(nrows);
                    let rows: &[f64] = rows;
                    halo.forward_by(
                        comm,
                        n_owned,
                        |i| {
                            let r = row_of[i];
                            if r == u32::MAX {
                                0.0
                            } else {
                                rows[r as usize]
                            }
                        },
                        |g, val| ghosts[g - n_owned] = val,
                    );
                    // Periodic images: the value of their source (a row or a ghost).
                    for (g, src) in halo.image_pairs(n_owned) {
                        let val = if src >= n_owned {
                            ghosts[src - n_owned]
                        } else {
                            let r = row_of[src];
                            if r == u32::MAX {
                                0.0
                            } else {
                                rows[r as usize]
                            }
                        };
                        ghosts[g - n_owned] = val;
                    }
                },
            )
        });
        if let Some(total_rows) = self.pressure.ppe_pure_neumann {
            timers.time(Phase::Cg, || self.zero_mean_solution(comm, total_rows));
        }
        timers.transfer(Phase::Cg, Phase::Halo, st.refresh_seconds);
        self.diag.cg_iter_sum += st.iterations as u64;
        self.diag.cg_iter_max = self.diag.cg_iter_max.max(st.iterations);
        self.diag.cg_matvec_s += st.matvec_seconds;
        self.diag.cg_matvec_bytes += st.matvec_bytes;
        self.diag.cg_coarse_s += st.coarse_seconds;
        self.diag.last_cg = (st.iterations, st.residual);
        if !st.converged {
            return Err(SimError::CgNotConverged {
                step: self.clock.step + 1,
                time: self.clock.time + dt,
                iterations: st.iterations,
                residual: st.residual,
                tolerance: self.case.pressure.tolerance,
            });
        }

        // 7. Correct: u = u* - dt grad(p) / rho, r = r* + dt (u - u*).
        timers.time(Phase::Correct, || {
            self.scatter_pressure(comm);
            let (pos, pres, kind, rho, list) = (
                &self.state.p.pos,
                &self.state.p.pressure,
                &self.state.p.kind,
                &self.state.rho,
                &self.domain.list,
            );
            let fluid = &self.state.p.fluid;
            let grad = PressureGradient {
                scheme: self.pressure.grad,
                correction: self.case.pressure.gradient_correction,
                surface_correction: self.case.surface_correction(),
                skip_surface_walls: self.case.walls.surface == WallSurface::FluidSide,
                wall_fluid_density: self.case.walls.pair_density == WallPairDensity::Fluid,
                n0: self.state.consts.n0,
                re,
            };
            let surface = &self.state.surface;
            let view = self.pressure.per_phase.as_ref();
            self.state.scratch[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, du)| {
                    *du = if kind[i] == Kind::Fluid {
                        grad.velocity_change(
                            dt, i, pos, pres, rho, kind, fluid, surface, list, view,
                        )
                    } else {
                        Vector::<D>::zeros()
                    };
                });
            for i in 0..n_owned {
                let du = self.state.scratch[i];
                self.state.p.vel[i] += du;
                self.state.p.pos[i] += du * dt;
            }
        });
        // 8. Particle shifting (shifting.rs), at the corrected positions of the ghosts too.
        if let Some(sh) = self.models.shifting {
            let sh = Shifting {
                coefficient: self.case.shifting.coefficient_at(dt),
                ..sh
            };
            let taylor = sh.velocity == ShiftVelocity::Taylor;
            timers.time(Phase::Halo, || {
                self.domain
                    .halo
                    .forward_vectors(comm, n_owned, &mut self.state.p.pos, true);
                if taylor {
                    self.domain
                        .halo
                        .forward_vectors(comm, n_owned, &mut self.state.p.vel, false);
                }
            });
            timers.time(Phase::Correct, || {
                let (pos, kind, fluid, surface, list) = (
                    &self.state.p.pos,
                    &self.state.p.kind,
                    &self.state.p.fluid,
                    &self.state.surface,
                    &self.domain.list,
                );
                self.state.scratch[..n_owned]
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(MIN_LEN)
                    .for_each(|(i, dr)| {
                        *dr = if kind[i] == Kind::Fluid {
                            sh.shift(i, pos, kind, fluid, surface, list)
                        } else {
                            Vector::<D>::zeros()
                        };
                    });
                if taylor {
                    let (vel, shift) = (&self.state.p.vel, &self.state.scratch);
                    self.state.scratch_dx[..n_owned]
                        .par_iter_mut()
                        .enumerate()
                        .with_min_len(MIN_LEN)
                        .for_each(|(i, du)| {
                            *du = if kind[i] == Kind::Fluid {
                                sh.velocity_change(i, &shift[i], pos, vel, kind, list)
                            } else {
                                Vector::<D>::zeros()
                            };
                        });
                    for i in 0..n_owned {
                        self.state.p.vel[i] += self.state.scratch_dx[i];
                    }
                }
                for i in 0..n_owned {
                    let dr = self.state.scratch[i];
                    self.state.p.pos[i] += dr;
                }
            });
        }
        self.clock.time += dt;
        self.clock.step += 1;
        self.clock.last_dt = dt;
        Ok(())
    }

    /// Pressure of every particle from the solution: unknowns from x, free-surface particles
    /// zero, dummies hydrostatically extrapolated from their wall particle (which may be a
    /// ghost, hence the refresh in between). Ghost pressures are refreshed. Collective.
    fn scatter_pressure(&mut self, comm: &Comm) {
        let n_owned = self.state.p.n_owned;
        for i in 0..n_owned {
            let r = self.pressure.ppe.row_of[i];
            if r != u32::MAX {
                let p = self.pressure.x[r as usize];
                self.state.p.pressure[i] = if self.case.pressure.clamp_negative {
                    p.max(0.0)
                } else {
                    p
                };
            } else if self.state.p.kind[i] != Kind::Dummy {
                self.state.p.pressure[i] = 0.0;
            }
        }
        self.domain
            .halo
            .forward(comm, n_owned, &mut self.state.p.pressure);
        for i in 0..n_owned {
            if self.state.p.kind[i] == Kind::Dummy {
                let w = self.domain.partner_local[i];
                self.state.p.pressure[i] = if w == u32::MAX {
                    0.0
                } else {
                    let w = w as usize;
                    self.state.p.pressure[w]
                        + self.state.rho[w]
                            * self
                                .state
                                .g
                                .dot(&(self.state.p.pos[i] - self.state.p.pos[w]))
                };
            }
        }
        self.domain
            .halo
            .forward(comm, n_owned, &mut self.state.p.pressure);
        if self.pressure.per_phase.is_some() {
            self.scatter_class_pressures(comm);
        }
    }

    /// With per-phase walls, the pressure of every wall and dummy as each class sees it
    /// (`PerPhase::class_p`): the ghost part of the solution refreshed (extra columns
    /// included), each wall's class pressures from it, each owned dummy's extrapolated
    /// hydrostatically from its wall partner with the class's density, and the dummies'
    /// refreshed on the ghosts. Collective.
    fn scatter_class_pressures(&mut self, comm: &Comm) {
        let Some(pp) = self.pressure.per_phase.as_mut() else {
            return;
        };
        let n_owned = self.state.p.n_owned;
        let nrows = self.pressure.ppe.matrix.nrows();
        let (halo, row_of) = (&self.domain.halo, &self.pressure.ppe.row_of);
        refresh_per_phase(halo, comm, n_owned, row_of, nrows, pp, &mut self.pressure.x);
        let (kind, pres, pos) = (
            &self.state.p.kind,
            &self.state.p.pressure,
            &self.state.p.pos,
        );
        let clamp = self.case.pressure.clamp_negative;
        let nc = pp.classes();
        let n_all = pos.len();
        let mut cp = std::mem::take(&mut pp.class_p);
        cp.clear();
        cp.resize(n_all * nc, 0.0);
        for j in (0..n_all).filter(|&j| kind[j] == Kind::Wall) {
            for c in 0..nc {
                cp[j * nc + c] = pp.wall_pressure(&self.pressure.x, pres[j], j, c as u8, clamp);
            }
        }
        for i in (0..n_owned).filter(|&i| kind[i] == Kind::Dummy) {
            let w = self.domain.partner_local[i];
            if w == u32::MAX {
                continue;
            }
            let w = w as usize;
            for c in 0..nc {
                cp[i * nc + c] =
                    cp[w * nc + c] + pp.rho_class[c] * self.state.g.dot(&(pos[i] - pos[w]));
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
    fn project_rhs(&mut self, comm: &Comm) -> Option<u64> {
        let n_owned = self.state.p.n_owned;
        let (kind, surface) = (&self.state.p.kind, &self.state.surface);
        let dirichlet = (0..n_owned)
            .filter(|&i| kind[i] != Kind::Dummy && surface[i])
            .count() as u64;
        let rows = self.pressure.ppe.matrix.nrows();
        let [dirichlet, total_rows] = comm.sum_u64s(&[dirichlet, rows as u64])[..] else {
            return None;
        };
        if dirichlet > 0 || total_rows == 0 {
            return None;
        }
        let rhs = &mut self.pressure.ppe.rhs;
        let m = comm.max(rhs.iter().fold(0.0f64, |a, &b| a.max(b.abs())));
        let [sum] = pressure::fixed::exact_sums(rows, self.domain.total, [m], comm, |i| [rhs[i]]);
        let mean = sum / total_rows as f64;
        rhs.iter_mut().for_each(|b| *b -= mean);
        Some(total_rows)
    }

    /// Shifts the solution of a pure-Neumann PPE to zero mean over the unknowns (the
    /// constant is arbitrary; this keeps it from drifting). Collective.
    fn zero_mean_solution(&mut self, comm: &Comm, total_rows: u64) {
        let rows = self.pressure.ppe.matrix.nrows();
        let x = &mut self.pressure.x;
        let m = comm.max(x[..rows].iter().fold(0.0f64, |a, &b| a.max(b.abs())));
        let [sum] = pressure::fixed::exact_sums(rows, self.domain.total, [m], comm, |i| [x[i]]);
        let mean = sum / total_rows.max(1) as f64;
        x.iter_mut().for_each(|v| *v -= mean);
    }

    /// Re-cuts the slabs when the load imbalance max/mean exceeds the threshold; the next
    /// migration moves the particles. Collective.
    /// With `always`, re-cuts whatever the imbalance. Returns whether the cuts moved.
    fn rebalance(&mut self, comm: &Comm, always: bool) -> Result<bool, SimError> {
        let load = self.load();
        let [max] = comm.max_n([load]);
        let mean = comm.sum(load) / comm.size() as f64;
        if mean <= 0.0 || (!always && max / mean <= self.case.parallel.rebalance_threshold) {
            return Ok(false);
        }
        let n = self.state.p.n_owned;
        let zs: Vec<f64> = self.state.p.pos[..n].iter().map(|x| x[D - 1]).collect();
        // Cuts that would make a slab thinner than the halo (the load piled into a few
        // slabs) are not taken: the old ones stay, and the imbalance with them. The outcome
        // is the same on every rank (it comes from the global histogram).
        match Slabs::balanced(comm, &zs, |i| self.work(i), self.domain.depth_wall) {
            Ok(slabs) => {
                self.domain.slabs = slabs;
                self.domain.rebalances += 1;
                Ok(true)
            }
            Err(SimError::SlabTooThin { .. }) => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// Fluid particles may not leave through an open face nor pass behind the wall layers.
    fn check_domain(&self) -> Result<(), SimError> {
        let lo = &self.case.domain.lo;
        let hi = &self.case.domain.hi;
        let depth = self.state.re;
        let names = axis_names(D);
        for i in 0..self.state.p.n_owned {
            if self.state.p.kind[i] != Kind::Fluid {
                continue;
            }
            let x = self.state.p.pos[i];
            if !x.iter().all(|v| v.is_finite()) {
                return Err(SimError::NonFinite {
                    field: "position",
                    step: self.clock.step + 1,
                    time: self.clock.time,
                    id: self.state.p.id[i],
                });
            }
            for k in (0..D).filter(|&k| !self.domain.periodic.axes[k]) {
                for high in [false, true] {
                    let out = if high { x[k] - hi[k] } else { lo[k] - x[k] };
                    let walled = self.domain.faces.contains(&Face { axis: k, high });
                    let limit = if walled { depth } else { 0.0 };
                    if out > limit {
                        let face = format!("{}{}", if high { "+" } else { "-" }, names[k]);
                        return Err(SimError::LeftDomain {
                            id: self.state.p.id[i],
                            face: if walled {
                                format!("the wall on face {face}")
                            } else {
                                format!("the open face {face}")
                            },
                            hint: if walled {
                                "A particle passing a wall means the step is too large or the \
                                 collision model is off: reduce time.cfl or time.dt_max, or set \
                                 collision.enabled = true"
                            } else {
                                "Enlarge the domain or put a wall on that face (walls.faces)"
                            },
                            step: self.clock.step + 1,
                            time: self.clock.time,
                            position: (0..D).map(|a| x[a]).collect(),
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

/// Makes a per-rank result collective: if any rank failed, every rank returns an error
/// (its own, or the lowest failing rank's message), so no rank is left waiting in a
/// collective. Collective.
pub fn agree<T>(comm: &Comm, r: Result<T, SimError>) -> Result<T, SimError> {
    if comm.size() == 1 {
        return r;
    }
    let msg = r.as_ref().err().map(|e| e.to_string());
    match comm.first_failure(msg) {
        None => r,
        Some((rank, msg)) => match r {
            Err(e) if rank == comm.rank() => Err(e),
            _ => Err(SimError::OnRank { rank, msg }),
        },
    }
}

/// Refreshes the ghost part of a CG vector under per-phase walls: each received ghost's
/// column and its extra columns from its owner's rows (`PerPhase::slots` values each, one
/// message each way), then the periodic images from their sources. Collective.
fn refresh_per_phase(
    halo: &Halo,
    comm: &Comm,
    n_owned: usize,
    row_of: &[u32],
    nrows: usize,
    pp: &PerPhase,
    v: &mut [f64],
) {
    {
        let (rows, ghosts) = v.split_at_mut(nrows);
        let rows: &[f64] = rows;
        halo.forward_var(
            comm,
            n_owned,
            |j| pp.slots(j),
            |i, buf| {
                let r = row_of[i];
                buf.push(if r == u32::MAX { 0.0 } else { rows[r as usize] });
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
