//! The particle state and the per-particle fields every phase reads: density, viscosity,
//! number density, divergence, the free-surface flags.

use rayon::prelude::*;

use super::{Domain, MIN_LEN};
use crate::comm::Comm;
use crate::config::WallPairDensity;
use crate::forces::ParticleView;
use crate::lattice::{Lattice, LatticeConstants};
use crate::multiphase::Phases;
use crate::multiphase::{harmonic_density, nearest_density, smoothed_density};
use crate::neighbor::{CellGrid, NeighborList};
use crate::particles::Kind;
use crate::particles::Particles;
use crate::pressure::step::{CorrectState, StepInputs};
use crate::timers::{Phase, Timers};
use crate::Vector;

/// The particles, their material fields and the lattice they were laid on.
pub(crate) struct State<const D: usize> {
    pub(crate) p: Particles<D>,
    /// Density of each particle: its fluid's, or smoothed where fluids meet.
    pub(crate) rho: Vec<f64>,
    /// The fluid density of each particle (walls: the first fluid's), when smoothing.
    pub(crate) rho0: Vec<f64>,
    pub(crate) mu: Vec<f64>,
    pub(crate) phases: Phases,
    pub(crate) nd: Vec<f64>,
    pub(crate) div: Vec<f64>,
    pub(crate) surface: Vec<bool>,
    pub(crate) scratch: Vec<Vector<D>>,
    /// Collision displacements.
    pub(crate) scratch_dx: Vec<Vector<D>>,
    pub(crate) consts: LatticeConstants,
    pub(crate) lattice: Lattice,
    pub(crate) re: f64,
    pub(crate) volume: f64,
    /// How the free surface is judged (phase 8).
    pub(crate) surface_rule: SurfaceRule,
    /// How a wall particle takes its density from the fluids (`walls.pair_density`).
    pub(crate) wall_rule: WallPairDensity,
}

/// A particle short of neighbours is open to the void when the weighted mean direction of
/// its neighbours is longer than this (`State::judge_free_surface`): measured at 4 mm in the
/// seed's water case, at most 0.13 for the gas inside a rising bubble, at least 0.34 for the
/// liquid's flat free surface.
const OPEN_SIDE: f64 = 0.25;

/// How phase 8 judges the free surface (`pressure.free_surface`, `pressure.surface_beta`,
/// `pressure.surface_density`, `walls.surface`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SurfaceRule {
    /// The judgement is on.
    pub(crate) judge: bool,
    /// A particle with fewer than `beta` N0 neighbours, or a number density below
    /// `density` n0, is on the free surface.
    pub(crate) beta: f64,
    pub(crate) density: f64,
    /// Walls are judged by the fluid side of their neighbourhood.
    pub(crate) fluid_side: bool,
    /// A gas of particles meets an open face: gas short of neighbours with them to one
    /// side is on the free surface (p = 0), and gas beyond the face leaves the run at the
    /// next migration (`Domain::migrate`).
    pub(crate) vent: bool,
}

/// Sets `out[i] = f(i)` for each i of `out`, in parallel (the owned particles' loop).
pub(crate) fn par_each<T: Send>(out: &mut [T], f: impl Fn(usize) -> T + Sync + Send) {
    out.par_iter_mut()
        .enumerate()
        .with_min_len(MIN_LEN)
        .for_each(|(i, o)| *o = f(i));
}

/// `par_each` over the fluid particles: `f(i)` for a fluid particle, `other` for the rest.
pub(crate) fn par_fluid<T: Send + Copy + Sync>(
    out: &mut [T],
    kind: &[Kind],
    other: T,
    f: impl Fn(usize) -> T + Sync + Send,
) {
    par_each(out, |i| if kind[i] == Kind::Fluid { f(i) } else { other });
}

/// The explicit forces' view of the particles and their fields (`State::view`, or from
/// the fields apart where another field is written meanwhile).
pub(crate) fn forces_view<'a, const D: usize>(
    p: &'a Particles<D>,
    rho: &'a [f64],
    mu: &'a [f64],
    phases: &'a Phases,
    list: &'a NeighborList,
) -> ParticleView<'a, D> {
    ParticleView {
        pos: &p.pos,
        vel: &p.vel,
        kind: &p.kind,
        fluid: &p.fluid,
        rho,
        mu,
        fluid_density: &phases.density,
        list,
        n_owned: p.n_owned,
    }
}

impl<const D: usize> State<D> {
    /// What the explicit forces read of the state.
    pub(crate) fn view<'a>(&'a self, list: &'a NeighborList) -> ParticleView<'a, D> {
        forces_view(&self.p, &self.rho, &self.mu, &self.phases, list)
    }

    /// What the pressure solve reads of the state.
    pub(crate) fn step_inputs(&self) -> StepInputs<'_, D> {
        StepInputs {
            p: &self.p,
            rho: &self.rho,
            surface: &self.surface,
            nd: &self.nd,
            div: &self.div,
        }
    }

    /// What the correction changes and reads of the state.
    pub(crate) fn correct_state(&mut self) -> CorrectState<'_, D> {
        CorrectState {
            p: &mut self.p,
            rho: &self.rho,
            surface: &self.surface,
            scratch: &mut self.scratch,
            gas: &self.phases.gas,
        }
    }

    /// Removes the owned gas particles flagged in `gone` (those beyond an open face, or
    /// absent from a checkpoint) and drops the ghosts; returns which owned particles were
    /// kept (in the order before). Before a migration only: the ghosts and the neighbour
    /// list are rebuilt after it.
    pub(crate) fn remove_gas(&mut self, gone: &[bool]) -> Vec<bool> {
        let gas = &self.phases.gas;
        let (kind, fluid) = (&self.p.kind, &self.p.fluid);
        let keep: Vec<bool> = (0..self.p.n_owned)
            .map(|i| !(gone[i] && kind[i] == Kind::Fluid && gas[fluid[i] as usize]))
            .collect();
        if keep.iter().any(|&k| !k) {
            self.p.truncate_to_owned();
            self.p.retain_owned(&keep);
            // No flag may outlive the particles it was judged on.
            self.surface.clear();
            self.surface.resize(self.p.len(), false);
        }
        keep
    }

    /// Sizes the per-particle fields for owned + ghost particles after a new ghost layer:
    /// density and viscosity from each particle's fluid, the rest kept or zeroed.
    pub(crate) fn fit_fields(&mut self) {
        use crate::placement::{reserve, resize};
        let n = self.p.len();
        let ph = &self.phases;
        let fluid = &self.p.fluid;
        self.rho.clear();
        reserve(&mut self.rho, n, 0.0);
        self.rho
            .par_extend(fluid.par_iter().map(|&f| ph.density[f.max(0) as usize]));
        if ph.wall_smoothing {
            self.rho0.clear();
            reserve(&mut self.rho0, n, 0.0);
            self.rho0.par_extend(self.rho.par_iter().copied());
        }
        self.mu.clear();
        reserve(&mut self.mu, n, 0.0);
        self.mu.par_extend(
            fluid
                .par_iter()
                .map(|&f| ph.dynamic_viscosity[f.max(0) as usize]),
        );
        resize(&mut self.nd, n, 0.0);
        resize(&mut self.div, n, 0.0);
        resize(&mut self.surface, n, false);
        resize(&mut self.scratch, n, Vector::<D>::zeros());
        resize(&mut self.scratch_dx, n, Vector::<D>::zeros());
    }

    /// Sorts the owned particles by cell for memory locality (ghosts are dropped first;
    /// `Domain::layout` rebuilds them and the fields).
    /// The arrays get fresh storage placed by first touch, with room for as many
    /// particles as were held with the ghosts.
    pub(crate) fn reorder(&mut self) {
        let held = self.p.len();
        self.p.truncate_to_owned();
        let grid = CellGrid::build(&self.p.pos, &self.p.id, self.re);
        let perm = grid.cell_order(self.p.n_owned);
        self.p.permute(&perm, held);
    }

    /// Phase 6, wall density: the smoothed density (multiphase.rs) of the owned wall
    /// particles, and of the fluid ones where smoothing is on, then of the ghosts. Needs
    /// the neighbour list. Nothing to do with one density. Collective.
    pub(crate) fn wall_density(&mut self, comm: &Comm, domain: &Domain<D>) {
        if !self.phases.wall_smoothing {
            return;
        }
        let fluids_too = self.phases.smoothing;
        let rule = self.wall_rule;
        let n_owned = self.p.n_owned;
        let (pos, kind, rho0, list, re) =
            (&self.p.pos, &self.p.kind, &self.rho0, &domain.list, self.re);
        self.rho[..n_owned]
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
        domain.halo.forward(comm, n_owned, &mut self.rho);
    }

    /// Phase 8, free-surface judgement: the number density n*, the divergence of u* and
    /// the free-surface flags of the owned particles, then the flags of the ghosts.
    /// Collective.
    pub(crate) fn judge_free_surface(
        &mut self,
        comm: &Comm,
        domain: &Domain<D>,
        timers: &mut Timers,
    ) {
        let n_owned = self.p.n_owned;
        let re = self.re;
        let c_grad = D as f64 / self.consts.n0;
        timers.time(Phase::Density, || {
            let (pos, vel, kind, list) = (&self.p.pos, &self.p.vel, &self.p.kind, &domain.list);
            // Neither a gas particle nor a particle with a gas neighbour is a free-surface
            // (Dirichlet) particle: gas particles cluster and thin out inside a bubble, and
            // a Dirichlet p = 0 in or next to the gas collapses the bubble's pressure. The
            // free surface is that of a liquid (or wall) facing void. The exception is the
            // top of a gas of particles open to the void (an open tank's air, `vent`): short
            // of neighbours (beta N0) with them all to one side. It is at p = 0, and the gas
            // that passes the open face leaves the run at the next migration.
            let (gas, fluid) = (&self.phases.gas, &self.p.fluid);
            let any_gas = gas.iter().any(|&g| g);
            let rule = self.surface_rule;
            let beta_n0 = rule.beta * self.consts.count0 as f64;
            let beta_nd = rule.density * self.consts.n0;
            let (beta, count0) = (rule.beta, self.consts.count0 as f64);
            self.nd[..n_owned]
                .par_iter_mut()
                .zip(self.div[..n_owned].par_iter_mut())
                .zip(self.surface[..n_owned].par_iter_mut())
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, ((n, dv), s))| {
                    let ui = vel[i];
                    let mut nn = 0.0;
                    let mut cc = 0u32;
                    let mut d = 0.0;
                    let mut near_gas = false;
                    let mut solid = 0u32;
                    // The weighted mean direction of the neighbours: near 0 inside a
                    // fluid, even a bubble's thinned gas; about 0.35 at a flat free surface.
                    let mut toward = Vector::<D>::zeros();
                    let is_gas = kind[i] == Kind::Fluid && gas[fluid[i] as usize];
                    let open = rule.vent && is_gas;
                    list.for_each_within(i, pos, re, |j, rij, r2, w| {
                        nn += w;
                        cc += 1;
                        solid += u32::from(kind[j] != Kind::Fluid);
                        d += (vel[j] - ui).dot(&rij) * w / r2;
                        if any_gas && kind[j] == Kind::Fluid {
                            near_gas |= gas[fluid[j] as usize];
                        }
                        if open {
                            toward += rij * (w / r2.sqrt());
                        }
                    });
                    *n = nn;
                    *dv = d * c_grad;
                    if is_gas {
                        // Gas open to the void: short of neighbours and all of them to
                        // one side (the top of an open tank's air).
                        *s = open
                            && (cc as f64) < beta_n0
                            && (cc < 2 || toward.norm() > OPEN_SIDE * nn);
                        return;
                    }
                    *s = rule.judge
                        && kind[i] != Kind::Dummy
                        && !near_gas
                        && if rule.fluid_side && kind[i] == Kind::Wall {
                            // The fluid side of the neighbourhood against its share of N0.
                            ((cc - solid) as f64) < beta * (count0 - solid as f64)
                        } else {
                            (cc as f64) < beta_n0 || nn < beta_nd
                        };
                });
        });
        timers.time(Phase::Halo, || {
            domain.halo.forward_bool(comm, n_owned, &mut self.surface)
        });
    }

    /// The largest speed of an owned fluid particle.
    pub(crate) fn fluid_max_speed(&self) -> f64 {
        let [liquid, gas] = self.max_speeds();
        liquid.max(gas)
    }

    /// The largest speed of an owned liquid particle and of an owned gas particle.
    pub(crate) fn max_speeds(&self) -> [f64; 2] {
        let (vel, kind, fluid, gas) = (&self.p.vel, &self.p.kind, &self.p.fluid, &self.phases.gas);
        (0..self.p.n_owned)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| kind[i] == Kind::Fluid)
            .map(|i| {
                let mut u = [0.0; 2];
                u[usize::from(gas[fluid[i] as usize])] = vel[i].norm();
                u
            })
            .reduce(|| [0.0; 2], |a, b| [a[0].max(b[0]), a[1].max(b[1])])
    }
}
