//! The time loop. One step reads like the method:
//! predict (viscosity + gravity), migrate / refresh ghosts, neighbour search, collision,
//! number density, pressure solve, correct, statistics, output.

use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;

use crate::collision::Collision;
use crate::comm::{Comm, Reduce};
use crate::config::{axis_names, Case, Face};
use crate::error::SimError;
use crate::lattice::{Lattice, LatticeConstants};
use crate::neighbor::{build_list, CellGrid, NeighborList};
use crate::output::{prepare_dir, Output, SnapshotData};
use crate::particles::{Kind, Particles};
use crate::pressure::cg::CgWork;
use crate::pressure::gradient::PressureGradient;
use crate::pressure::ppe::{PpeInputs, PpeSystem};
use crate::pressure::{self, GradientScheme, PpeParams, Preconditioner, SourceScheme};
use crate::scene::{Scene, SceneCounts};
use crate::timers::{Phase, Timers, PHASES};
use crate::timestep::DtLimits;
use crate::viscosity::ViscosityModel;
use crate::Vector;

/// Particles are re-sorted by cell every this many steps, for memory locality.
const REORDER_INTERVAL: u64 = 25;
/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub force: bool,
    /// No progress lines (the summary is still printed).
    pub quiet: bool,
}

/// What `mpsflow check` reports, and the start-up banner of a run.
#[derive(Debug, Clone)]
pub struct CaseReport {
    pub counts: SceneCounts,
    pub lattice: Lattice,
    pub consts: LatticeConstants,
    pub limits: DtLimits,
    pub memory_bytes: usize,
    pub fluid_names: Vec<String>,
    pub particle_volume: f64,
}

impl CaseReport {
    pub fn print(&self, case: &Case) {
        let dp = case.particles.spacing;
        println!(
            "case \"{}\": {}D, lattice {}, d_p = {dp} m, r_e = {} d_p",
            case.name,
            case.dim,
            self.lattice.name(),
            case.particles.support
        );
        println!(
            "lattice constants (interior particle): n0 = {:.4}, N0 = {}, lambda = {:.4} d_p^2",
            self.consts.n0,
            self.consts.count0,
            self.consts.lambda / (dp * dp)
        );
        println!("particles:");
        for (name, n) in self.fluid_names.iter().zip(&self.counts.per_fluid) {
            println!("  fluid {name:<16} {n:>12}");
        }
        println!("  wall                   {:>12}", self.counts.wall);
        println!("  dummy                  {:>12}", self.counts.dummy);
        println!("  total                  {:>12}", self.total());
        println!(
            "volume per particle: {:.4e} m^{}",
            self.particle_volume, case.dim
        );
        println!(
            "memory estimate: {:.1} MiB ({:.0} bytes per particle)",
            self.memory_bytes as f64 / (1 << 20) as f64,
            self.memory_bytes as f64 / self.total().max(1) as f64
        );
        let l = &self.limits;
        let show = |x: f64| {
            if x.is_finite() {
                format!("{x:.3e} s")
            } else {
                "none".to_string()
            }
        };
        println!("time-step limits:");
        println!("  CFL (at rest: none)    {}", show(l.cfl));
        println!("  viscous                {}", show(l.viscous));
        println!("  body force             {}", show(l.body_force));
        println!("  dt_max                 {}", show(l.dt_max));
        println!(
            "  derived dt             {} (set by {})",
            show(l.dt()),
            l.binding()
        );
    }

    pub fn total(&self) -> usize {
        self.counts.per_fluid.iter().sum::<usize>() + self.counts.wall + self.counts.dummy
    }
}

/// End-of-run figures.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Summary {
    pub wall_seconds: f64,
    pub steps: u64,
    pub time: f64,
    pub particles: usize,
    pub fluid_particles: usize,
    pub ranks: usize,
    pub threads: usize,
    pub cg_mean_iterations: f64,
    pub cg_max_iterations: usize,
    pub cg_matvec_gbytes_per_s: f64,
    pub neighbours_per_particle: f64,
    /// Microseconds per particle-step, by phase key, plus "total" and "non_pressure".
    pub us_per_particle_step: std::collections::BTreeMap<String, f64>,
    pub snapshots: usize,
    pub output_bytes: u64,
}

pub struct Simulation<const D: usize> {
    case: Case,
    p: Particles<D>,
    partner: Vec<u32>,
    rho: Vec<f64>,
    mu: Vec<f64>,
    nd: Vec<f64>,
    count: Vec<u32>,
    div: Vec<f64>,
    surface: Vec<bool>,
    phat: Vec<f64>,
    scratch: Vec<Vector<D>>,
    list: NeighborList,
    ppe: PpeSystem,
    cg_ws: CgWork,
    x: Vec<f64>,
    consts: LatticeConstants,
    lattice: Lattice,
    re: f64,
    volume: f64,
    g: Vector<D>,
    faces: Vec<Face>,
    nu_max: f64,
    grad: GradientScheme,
    source: SourceScheme,
    precond: Preconditioner,
    collision: Option<Collision>,
    pub time: f64,
    pub step: u64,
    pub timers: Timers,
    cg_iter_sum: u64,
    cg_iter_max: usize,
    cg_matvec_s: f64,
    cg_matvec_bytes: f64,
    last_cg: (usize, f64),
    last_dt: f64,
}

/// Estimated bytes per particle of all solver arrays, given the neighbours per particle.
fn bytes_per_particle<const D: usize>(neighbours: f64) -> f64 {
    let arrays = Particles::<D>::BYTES_PER_PARTICLE + 4 + 8 + 8 + 8 + 4 + 8 + 1 + 8 * D;
    let list = 8.0 + 4.0 * neighbours;
    let matrix = 8.0 + 12.0 * neighbours + 8.0 + 8.0 + 8.0 + 4.0;
    let cg = 5.0 * 8.0;
    arrays as f64 + list + matrix + cg
}

impl<const D: usize> Simulation<D> {
    pub fn new(case: Case) -> Result<Simulation<D>, SimError> {
        let scene = Scene::<D>::build(&case)?;
        let lattice = scene.lattice;
        let dp = case.particles.spacing;
        let re = case.support_radius();
        let consts = LatticeConstants::compute::<D>(lattice, dp, re);
        let volume = lattice.volume_factor() * dp.powi(D as i32);
        let n = scene.particles.len();
        let fl = &case.fluids;
        let rho: Vec<f64> = scene
            .particles
            .fluid
            .iter()
            .map(|&f| fl[f.max(0) as usize].density)
            .collect();
        let mu: Vec<f64> = scene
            .particles
            .fluid
            .iter()
            .map(|&f| {
                let f = &fl[f.max(0) as usize];
                f.density * f.viscosity
            })
            .collect();
        let gv = case.gravity();
        let mut g = Vector::<D>::zeros();
        for k in 0..D {
            g[k] = gv[k];
        }
        let nu_max = fl.iter().map(|f| f.viscosity).fold(0.0, f64::max);
        let faces = case.faces()?;
        let grad = GradientScheme::from_name(&case.pressure.gradient)?;
        let source = SourceScheme::from_name(&case.pressure.source)?;
        let precond = Preconditioner::from_name(&case.pressure.preconditioner)?;
        let collision = case.collision.enabled.then_some(Collision {
            distance: case.collision.distance * dp,
            restitution: case.collision.restitution,
        });
        let mut sim = Simulation {
            p: scene.particles,
            partner: scene.partner,
            rho,
            mu,
            nd: vec![0.0; n],
            count: vec![0; n],
            div: vec![0.0; n],
            surface: vec![false; n],
            phat: vec![0.0; n],
            scratch: vec![Vector::<D>::zeros(); n],
            list: NeighborList::default(),
            ppe: PpeSystem::default(),
            cg_ws: CgWork::default(),
            x: Vec::new(),
            consts,
            lattice,
            re,
            volume,
            g,
            faces,
            nu_max,
            grad,
            source,
            precond,
            collision,
            time: 0.0,
            step: 0,
            timers: Timers::default(),
            cg_iter_sum: 0,
            cg_iter_max: 0,
            cg_matvec_s: 0.0,
            cg_matvec_bytes: 0.0,
            last_cg: (0, 0.0),
            last_dt: 0.0,
            case,
        };
        sim.reorder();
        sim.search();
        Ok(sim)
    }

    pub fn report(&self) -> CaseReport {
        let scene_counts = SceneCounts::of(&self.p, self.case.fluids.len());
        let nb = self.list.indices.len() as f64 / self.p.n_owned.max(1) as f64;
        let n = self.p.len();
        CaseReport {
            counts: scene_counts,
            lattice: self.lattice,
            consts: self.consts,
            limits: DtLimits::new(&self.case, 0.0, self.nu_max, self.g.norm()),
            memory_bytes: (bytes_per_particle::<D>(nb) * n as f64) as usize,
            fluid_names: self.case.fluids.iter().map(|f| f.name.clone()).collect(),
            particle_volume: self.volume,
        }
    }

    /// Sorts owned particles by cell for memory locality, carrying every per-particle array.
    fn reorder(&mut self) {
        let grid = CellGrid::build(&self.p.pos, self.re);
        let perm = grid.cell_order(self.p.n_owned);
        let mut new_of_old = vec![u32::MAX; self.p.len()];
        for (new, &old) in perm.iter().enumerate() {
            new_of_old[old] = new as u32;
        }
        self.p.permute(&perm);
        let remap = |v: &[f64]| -> Vec<f64> { perm.iter().map(|&o| v[o]).collect() };
        self.rho = remap(&self.rho);
        self.mu = remap(&self.mu);
        self.partner = perm
            .iter()
            .map(|&o| {
                let w = self.partner[o];
                if w == u32::MAX {
                    w
                } else {
                    new_of_old[w as usize]
                }
            })
            .collect();
    }

    fn search(&mut self) {
        let grid = CellGrid::build(&self.p.pos, self.re);
        // Dummy particles need no neighbours of their own: they only serve as neighbours.
        let kind = &self.p.kind;
        build_list(
            &self.p.pos,
            self.p.n_owned,
            self.re,
            &grid,
            &mut self.list,
            |i| kind[i] != Kind::Dummy,
        );
    }

    fn c_lap(&self) -> f64 {
        2.0 * D as f64 / (self.consts.lambda * self.consts.n0)
    }

    fn fluid_max_speed(&self) -> f64 {
        let (vel, kind) = (&self.p.vel, &self.p.kind);
        (0..self.p.n_owned)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| kind[i] == Kind::Fluid)
            .map(|i| vel[i].norm())
            .reduce(|| 0.0, f64::max)
    }

    /// The time step for the next step, and its limits.
    pub fn limits(&self, comm: &Comm) -> DtLimits {
        let u_max = comm.max(self.fluid_max_speed());
        DtLimits::new(&self.case, u_max, self.nu_max, self.g.norm())
    }

    /// Advances one step of length dt.
    pub fn advance(&mut self, dt: f64, comm: &Comm) -> Result<(), SimError> {
        let mut timers = std::mem::take(&mut self.timers);
        let r = self.advance_timed(dt, comm, &mut timers);
        self.timers = timers;
        r
    }

    fn advance_timed(&mut self, dt: f64, comm: &Comm, timers: &mut Timers) -> Result<(), SimError> {
        let n_owned = self.p.n_owned;
        let re = self.re;
        let c_lap = self.c_lap();
        let c_grad = D as f64 / self.consts.n0;

        // 1. Predict: u* = u + dt (nu lap u + g), r* = r + dt u*.
        timers.time(Phase::Explicit, || {
            let (pos, vel, kind) = (&self.p.pos, &self.p.vel, &self.p.kind);
            let (mu, rho, list, g) = (&self.mu, &self.rho, &self.list, self.g);
            let visc = ViscosityModel::Laplacian;
            self.scratch[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, us)| {
                    *us = if kind[i] == Kind::Fluid {
                        let a = visc.acceleration(i, pos, vel, kind, mu, rho, list, c_lap, re);
                        vel[i] + (a + g) * dt
                    } else {
                        vel[i]
                    };
                });
            self.p.vel[..n_owned].copy_from_slice(&self.scratch[..n_owned]);
            let (vel, kind) = (&self.p.vel, &self.p.kind);
            self.p.pos[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, x)| {
                    if kind[i] == Kind::Fluid {
                        *x += vel[i] * dt;
                    }
                });
        });

        // 2. Migration / domain check (one rank: particles may only leave the domain).
        timers.time(Phase::Migration, || self.check_domain())?;

        // 3. Neighbour search at the predicted positions.
        timers.time(Phase::Search, || {
            if self.step.is_multiple_of(REORDER_INTERVAL) {
                self.reorder();
            }
            self.search();
        });

        // 4. Collision of too-close pairs.
        if let Some(col) = self.collision {
            timers.time(Phase::Collision, || {
                let (pos, vel, kind, rho, list) = (
                    &self.p.pos,
                    &self.p.vel,
                    &self.p.kind,
                    &self.rho,
                    &self.list,
                );
                self.scratch[..n_owned]
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(MIN_LEN)
                    .for_each(|(i, dv)| {
                        *dv = if kind[i] == Kind::Fluid {
                            col.delta_v(i, pos, vel, kind, rho, list)
                        } else {
                            Vector::<D>::zeros()
                        };
                    });
                for i in 0..n_owned {
                    let dv = self.scratch[i];
                    self.p.vel[i] += dv;
                    self.p.pos[i] += dv * dt;
                }
            });
        }

        // 5. Number density n*, neighbour count, free surface, divergence of u*.
        timers.time(Phase::Density, || {
            let (pos, vel, kind, list) = (&self.p.pos, &self.p.vel, &self.p.kind, &self.list);
            let beta_n0 = self.case.pressure.surface_beta * self.consts.count0 as f64;
            let beta_nd = self.case.pressure.surface_density * self.consts.n0;
            self.nd[..n_owned]
                .par_iter_mut()
                .zip(self.count[..n_owned].par_iter_mut())
                .zip(self.div[..n_owned].par_iter_mut())
                .zip(self.surface[..n_owned].par_iter_mut())
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, (((n, c), dv), s))| {
                    let ui = vel[i];
                    let mut nn = 0.0;
                    let mut cc = 0u32;
                    let mut d = 0.0;
                    list.for_each_within(i, pos, re, |j, rij, r2, w| {
                        nn += w;
                        cc += 1;
                        d += (vel[j] - ui).dot(&rij) * w / r2;
                    });
                    *n = nn;
                    *c = cc;
                    *dv = d * c_grad;
                    *s = kind[i] != Kind::Dummy && ((cc as f64) < beta_n0 || nn < beta_nd);
                });
        });

        // 6. Pressure Poisson equation: assemble and solve.
        let prm = PpeParams {
            c_lap,
            n0: self.consts.n0,
            div_weight: self.source.weights(self.case.pressure.gamma).0,
            pnd_weight: self.source.weights(self.case.pressure.gamma).1,
            dt,
            alpha: self.case.pressure.compressibility,
            re,
        };
        timers.time(Phase::Assembly, || {
            let inp = PpeInputs {
                pos: &self.p.pos,
                kind: &self.p.kind,
                rho: &self.rho,
                surface: &self.surface,
                n: &self.nd,
                div: &self.div,
            };
            self.ppe.assemble(&inp, n_owned, &self.list, &prm);
            let (pres, po) = (&self.p.pressure, &self.ppe.particle_of);
            self.x.clear();
            self.x.extend(po.iter().map(|&i| pres[i as usize]));
        });
        let st = timers.time(Phase::Cg, || {
            pressure::solve(
                &self.ppe.matrix,
                &self.ppe.rhs,
                &mut self.x,
                self.case.pressure.tolerance,
                self.case.pressure.max_iterations,
                self.precond,
                comm,
                &mut self.cg_ws,
            )
        });
        self.cg_iter_sum += st.iterations as u64;
        self.cg_iter_max = self.cg_iter_max.max(st.iterations);
        self.cg_matvec_s += st.matvec_seconds;
        self.cg_matvec_bytes += st.matvec_bytes;
        self.last_cg = (st.iterations, st.residual);
        if !st.converged {
            return Err(SimError::CgNotConverged {
                step: self.step + 1,
                time: self.time + dt,
                iterations: st.iterations,
                residual: st.residual,
                tolerance: self.case.pressure.tolerance,
            });
        }

        // 7. Correct: u = u* - dt grad(p) / rho, r = r* + dt (u - u*).
        timers.time(Phase::Correct, || {
            self.scatter_pressure();
            let (pos, pres, kind, rho, list) = (
                &self.p.pos,
                &self.p.pressure,
                &self.p.kind,
                &self.rho,
                &self.list,
            );
            let grad = PressureGradient {
                scheme: self.grad,
                correction: self.case.pressure.gradient_correction,
                n0: self.consts.n0,
                re,
            };
            self.phat[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, ph)| *ph = grad.phat(i, pos, pres, list));
            let (phat, surface) = (&self.phat, &self.surface);
            self.scratch[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, du)| {
                    *du = if kind[i] == Kind::Fluid {
                        grad.velocity_change(dt, i, pos, pres, rho, surface, phat, list)
                    } else {
                        Vector::<D>::zeros()
                    };
                });
            for i in 0..n_owned {
                let du = self.scratch[i];
                self.p.vel[i] += du;
                self.p.pos[i] += du * dt;
            }
        });
        self.time += dt;
        self.step += 1;
        self.last_dt = dt;
        Ok(())
    }

    /// Pressure of every particle from the solution: unknowns from x, free-surface particles
    /// zero, dummies hydrostatically extrapolated from their wall particle.
    fn scatter_pressure(&mut self) {
        let n_owned = self.p.n_owned;
        for i in 0..n_owned {
            let r = self.ppe.row_of[i];
            if r != u32::MAX {
                let p = self.x[r as usize];
                self.p.pressure[i] = if self.case.pressure.clamp_negative {
                    p.max(0.0)
                } else {
                    p
                };
            } else if self.p.kind[i] != Kind::Dummy {
                self.p.pressure[i] = 0.0;
            }
        }
        for i in 0..n_owned {
            if self.p.kind[i] == Kind::Dummy {
                let w = self.partner[i];
                self.p.pressure[i] = if w == u32::MAX {
                    0.0
                } else {
                    let w = w as usize;
                    self.p.pressure[w] + self.rho[w] * self.g.dot(&(self.p.pos[i] - self.p.pos[w]))
                };
            }
        }
    }

    /// Fluid particles may not leave through an open face nor pass behind the wall layers.
    fn check_domain(&self) -> Result<(), SimError> {
        let lo = &self.case.domain.lo;
        let hi = &self.case.domain.hi;
        let depth = self.re;
        let names = axis_names(D);
        for i in 0..self.p.n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let x = self.p.pos[i];
            for k in 0..D {
                for high in [false, true] {
                    let out = if high { x[k] - hi[k] } else { lo[k] - x[k] };
                    let walled = self.faces.contains(&Face { axis: k, high });
                    let limit = if walled { depth } else { 0.0 };
                    if out > limit || !x[k].is_finite() {
                        if !x[k].is_finite() {
                            return Err(SimError::NonFinite {
                                field: "position",
                                step: self.step + 1,
                                time: self.time,
                                id: self.p.id[i],
                            });
                        }
                        let face = format!("{}{}", if high { "+" } else { "-" }, names[k]);
                        return Err(SimError::LeftDomain {
                            id: self.p.id[i],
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
                            step: self.step + 1,
                            time: self.time,
                            position: (0..D).map(|a| x[a]).collect(),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Column names of stats.csv.
    pub fn stats_header(&self) -> Vec<String> {
        let mut h: Vec<String> = [
            "step",
            "time",
            "dt",
            "cg_iterations",
            "cg_residual",
            "max_speed",
            "kinetic_energy",
            "particles",
            "surface_particles",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for a in axis_names(D) {
            h.push(format!("fluid_min_{a}"));
        }
        for a in axis_names(D) {
            h.push(format!("fluid_max_{a}"));
        }
        h
    }

    /// One row of stats.csv; fails on non-finite velocity or pressure.
    pub fn stats_row(&self, comm: &Comm) -> Result<Vec<String>, SimError> {
        let p = &self.p;
        let mut umax: f64 = 0.0;
        let mut ke = 0.0;
        let mut nf = 0u64;
        let mut ns = 0u64;
        let mut lo = [f64::INFINITY; D];
        let mut hi = [f64::NEG_INFINITY; D];
        for i in 0..p.n_owned {
            if p.kind[i] != Kind::Fluid {
                continue;
            }
            let u = p.vel[i];
            if !u.iter().all(|x| x.is_finite()) {
                return Err(SimError::NonFinite {
                    field: "velocity",
                    step: self.step,
                    time: self.time,
                    id: p.id[i],
                });
            }
            if !p.pressure[i].is_finite() {
                return Err(SimError::NonFinite {
                    field: "pressure",
                    step: self.step,
                    time: self.time,
                    id: p.id[i],
                });
            }
            let u2 = u.norm_squared();
            umax = umax.max(u2);
            ke += 0.5 * self.rho[i] * self.volume * u2;
            nf += 1;
            if self.surface[i] {
                ns += 1;
            }
            for k in 0..D {
                lo[k] = lo[k].min(p.pos[i][k]);
                hi[k] = hi[k].max(p.pos[i][k]);
            }
        }
        let umax = comm.max(umax).sqrt();
        let ke = comm.sum(ke);
        let nf = comm.sum_u64(nf);
        let ns = comm.sum_u64(ns);
        let mut row = vec![
            self.step.to_string(),
            format!("{:.9e}", self.time),
            format!("{:.6e}", self.last_dt),
            self.last_cg.0.to_string(),
            format!("{:.3e}", self.last_cg.1),
            format!("{umax:.6e}"),
            format!("{ke:.9e}"),
            nf.to_string(),
            ns.to_string(),
        ];
        for l in lo {
            row.push(format!("{:.9e}", comm.min(l)));
        }
        for h in hi {
            row.push(format!("{:.9e}", comm.max(h)));
        }
        Ok(row)
    }

    /// The owned particles' arrays ordered by id.
    pub fn snapshot(&self) -> SnapshotData {
        let p = &self.p;
        let mut order: Vec<usize> = (0..p.n_owned).collect();
        order.sort_unstable_by_key(|&i| p.id[i]);
        let mut s = SnapshotData {
            dim: D,
            position: Vec::with_capacity(order.len() * D),
            velocity: Vec::with_capacity(order.len() * D),
            pressure: Vec::with_capacity(order.len()),
            fluid: Vec::with_capacity(order.len()),
            kind: Vec::with_capacity(order.len()),
            id: Vec::with_capacity(order.len()),
        };
        for &i in &order {
            s.position.extend(p.pos[i].iter());
            s.velocity.extend(p.vel[i].iter());
            s.pressure.push(p.pressure[i]);
            s.fluid.push(p.fluid[i]);
            s.kind.push(p.kind[i] as u8);
            s.id.push(p.id[i]);
        }
        s
    }

    /// Runs the case to its end time, writing output under `opts.out_dir`.
    pub fn run(&mut self, comm: &Comm, opts: &RunOptions) -> Result<Summary, SimError> {
        let wall0 = Instant::now();
        let mut timers = std::mem::take(&mut self.timers);
        let result = self.run_timed(comm, opts, wall0, &mut timers);
        self.timers = timers;
        let (out, result) = result?;
        result?;
        let summary = self.summary(wall0.elapsed().as_secs_f64(), &out, comm);
        let text = toml::to_string(&summary).unwrap_or_default();
        let mut out = out;
        out.write_text("summary.toml", &text)?;
        Ok(summary)
    }

    #[allow(clippy::type_complexity)]
    fn run_timed(
        &mut self,
        comm: &Comm,
        opts: &RunOptions,
        wall0: Instant,
        timers: &mut Timers,
    ) -> Result<(Output, Result<(), SimError>), SimError> {
        let dir = opts.out_dir.clone();
        prepare_dir(&dir, opts.force)?;
        let mut out = Output::new(&dir, D);
        out.write_text("case.toml", &self.case.to_toml()?)?;
        let header = self.stats_header();
        let end = self.case.time.end;
        let interval = self.case.output.interval;
        let dt_min = self
            .case
            .time
            .dt_min
            .unwrap_or(self.case.time.dt_max * 1e-4);
        let mut next_out = interval;
        let row = self.stats_row(comm)?;
        out.stats_row(&header, &row)?;
        timers.time(Phase::Output, || {
            out.write_snapshot(0, self.step, self.time, &self.snapshot())
        })?;
        let mut last_snap_step = self.step;
        let mut last_progress = Instant::now();
        let result: Result<(), SimError> = (|| {
            while self.time < end * (1.0 - 1e-12) {
                let limits = self.limits(comm);
                let mut dt = limits.dt();
                if self.time + dt > end {
                    dt = end - self.time;
                } else if dt < dt_min {
                    return Err(SimError::DtTooSmall {
                        dt,
                        dt_min,
                        step: self.step,
                        time: self.time,
                        max_speed: comm.max(self.fluid_max_speed()),
                    });
                }
                self.advance_timed(dt, comm, timers)?;
                let row = timers.time(Phase::Stats, || self.stats_row(comm))?;
                self.timers
                    .time(Phase::Output, || out.stats_row(&header, &row))?;
                let due = interval > 0.0 && self.time >= next_out - 1e-9 * dt;
                let last = self.time >= end * (1.0 - 1e-12);
                if due || last {
                    while interval > 0.0 && next_out <= self.time + 1e-9 * dt {
                        next_out += interval;
                    }
                    let idx = out.snapshot_count();
                    timers.time(Phase::Output, || -> Result<(), SimError> {
                        out.write_snapshot(idx, self.step, self.time, &self.snapshot())?;
                        out.flush()?;
                        Ok(())
                    })?;
                    last_snap_step = self.step;
                }
                if !opts.quiet
                    && comm.is_root()
                    && last_progress.elapsed().as_secs_f64() >= self.case.output.progress_interval
                {
                    last_progress = Instant::now();
                    let el = wall0.elapsed().as_secs_f64();
                    let frac = self.time / end;
                    let eta = if frac > 0.0 {
                        el * (1.0 - frac) / frac
                    } else {
                        0.0
                    };
                    eprintln!(
                        "t = {:.5} / {end} s ({:5.1}%)  step {}  dt {:.2e} ({})  CG {} it  res {:.1e}  elapsed {}  ETA {}",
                        self.time,
                        100.0 * frac,
                        self.step,
                        dt,
                        limits.binding(),
                        self.last_cg.0,
                        self.last_cg.1,
                        fmt_secs(el),
                        fmt_secs(eta)
                    );
                }
            }
            Ok(())
        })();
        // On failure, keep what was computed: a final diagnostic snapshot and the stats.
        if result.is_err() && self.step != last_snap_step {
            let idx = out.snapshot_count();
            let _ = out.write_snapshot(idx, self.step, self.time, &self.snapshot());
        }
        out.flush()?;
        Ok((out, result))
    }

    fn summary(&self, wall: f64, out: &Output, comm: &Comm) -> Summary {
        let n = comm.sum_u64(self.p.n_owned as u64) as usize;
        let nf = comm.sum_u64(self.p.count(Kind::Fluid) as u64) as usize;
        let ps = (n as f64 * self.step.max(1) as f64).max(1.0);
        let mut us = std::collections::BTreeMap::new();
        let mut total = 0.0;
        for ph in PHASES {
            let s = comm.max(self.timers.seconds(ph));
            total += s;
            us.insert(ph.key().to_string(), s / ps * 1e6);
        }
        let pressure = comm.max(self.timers.seconds(Phase::Assembly))
            + comm.max(self.timers.seconds(Phase::Cg));
        us.insert("total".into(), total / ps * 1e6);
        us.insert(
            "non_pressure".into(),
            (total - pressure - comm.max(self.timers.seconds(Phase::Output))) / ps * 1e6,
        );
        Summary {
            wall_seconds: wall,
            steps: self.step,
            time: self.time,
            particles: n,
            fluid_particles: nf,
            ranks: comm.size(),
            threads: rayon::current_num_threads(),
            cg_mean_iterations: self.cg_iter_sum as f64 / self.step.max(1) as f64,
            cg_max_iterations: self.cg_iter_max,
            cg_matvec_gbytes_per_s: if self.cg_matvec_s > 0.0 {
                self.cg_matvec_bytes / self.cg_matvec_s / 1e9
            } else {
                0.0
            },
            neighbours_per_particle: self.list.indices.len() as f64 / self.p.n_owned.max(1) as f64,
            us_per_particle_step: us,
            snapshots: out.snapshot_count(),
            output_bytes: out.bytes_written,
        }
    }
}

pub fn fmt_secs(s: f64) -> String {
    let s = s.max(0.0);
    if s < 60.0 {
        format!("{s:.1}s")
    } else if s < 3600.0 {
        format!("{}m{:02}s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!(
            "{}h{:02}m",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    }
}

impl Summary {
    pub fn print(&self) {
        println!("---- mpsflow summary ----");
        println!(
            "wall time {} ({:.2} s), {} steps to t = {:.6} s, ranks: {}, threads per rank: {}",
            fmt_secs(self.wall_seconds),
            self.wall_seconds,
            self.steps,
            self.time,
            self.ranks,
            self.threads
        );
        println!(
            "particles {} ({} fluid), {:.1} neighbours per particle",
            self.particles, self.fluid_particles, self.neighbours_per_particle
        );
        println!(
            "CG iterations: mean {:.1}, max {}; matrix-vector product {:.2} GB/s",
            self.cg_mean_iterations, self.cg_max_iterations, self.cg_matvec_gbytes_per_s
        );
        println!("time per particle-step by phase [us]:");
        for ph in PHASES {
            let v = self
                .us_per_particle_step
                .get(ph.key())
                .copied()
                .unwrap_or(0.0);
            println!("  {:<18} {v:>9.3}", ph.name());
        }
        println!(
            "  {:<18} {:>9.3}",
            "outside pressure",
            self.us_per_particle_step
                .get("non_pressure")
                .copied()
                .unwrap_or(0.0)
        );
        println!(
            "  {:<18} {:>9.3}",
            "total",
            self.us_per_particle_step
                .get("total")
                .copied()
                .unwrap_or(0.0)
        );
        println!(
            "output: {} snapshots, {:.1} MiB",
            self.snapshots,
            self.output_bytes as f64 / (1 << 20) as f64
        );
    }
}
