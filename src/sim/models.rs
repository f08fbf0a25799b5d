//! The explicit-force models (viscosity, surface tension, wall friction), collision and
//! shifting, with their per-particle fields.

use rayon::prelude::*;

use super::state::{forces_view, par_each, par_fluid};
use super::{Diagnostics, Domain, State, MIN_LEN};
use crate::collision::Collision;
use crate::comm::{Comm, Reduce};
use crate::config::{GasSmoothingCfg, ShiftingCfg};
use crate::film::Film;
use crate::forces::{Forces, HaloField};
use crate::gas_smoothing::GasSmoothing;
use crate::particles::Kind;
use crate::shifting::{ShiftVelocity, Shifting};
use crate::timers::{Phase, Timers};
use crate::Vector;

/// The physical models of the case and their per-particle scratch.
pub(crate) struct Models<const D: usize> {
    /// The explicit forces: viscosity with the walls' friction, surface tension (forces/).
    pub(crate) forces: Forces<D>,
    /// The gas's velocity smoothing after the correction (gas_smoothing.rs), if on.
    pub(crate) gas_smoothing: Option<GasSmoothing>,
    /// Particle shifting after the correction (shifting.rs), if on.
    pub(crate) shifting: Option<Shifting>,
    pub(crate) collision: Option<Collision>,
    /// Thin films held to their drainage (film.rs).
    pub(crate) films: Vec<Film>,
    /// The largest kinematic viscosity the viscous step limit takes.
    pub(crate) nu_max: f64,
    /// Gravity [m/s^2].
    pub(crate) g: Vector<D>,
}

impl<const D: usize> Models<D> {
    /// Phase 2, force preparation: the per-particle fields the forces read on neighbours
    /// (each model's scratch: the potential tension's band weight and sigma, the CSF's
    /// colour normals), on the owned particles, then refreshed on the ghosts. Collective.
    pub(crate) fn prepare(
        &mut self,
        comm: &Comm,
        domain: &Domain<D>,
        state: &State<D>,
        timers: &mut Timers,
    ) {
        let view = state.view(&domain.list);
        timers.time(Phase::Explicit, || self.forces.prepare(&view));
        let (halo, n_owned) = (&domain.halo, state.p.n_owned);
        timers.time(Phase::Halo, || {
            self.forces.halo_fields(&mut |f| match f {
                HaloField::Scalar(v) => halo.forward(comm, n_owned, v),
                HaloField::Vector(v) => halo.forward_vectors(comm, n_owned, v, false),
            })
        });
    }

    /// Phase 3, predict: u* = u + dt (viscous + tension + g), r* = r + dt u*, on the owned
    /// fluid particles.
    pub(crate) fn predict(
        &self,
        dt: f64,
        domain: &Domain<D>,
        state: &mut State<D>,
        timers: &mut Timers,
    ) {
        timers.time(Phase::Explicit, || {
            let State {
                p,
                scratch,
                rho,
                mu,
                phases,
                ..
            } = state;
            let view = forces_view(p, rho, mu, phases, &domain.list);
            let (vel, kind, g) = (view.vel, view.kind, self.g);
            let forces = &self.forces;
            par_each(&mut scratch[..view.n_owned], |i| {
                if kind[i] == Kind::Fluid {
                    vel[i] + (forces.acceleration(i, &view) + g) * dt
                } else {
                    vel[i]
                }
            });
            let n_owned = p.n_owned;
            p.vel[..n_owned].copy_from_slice(&scratch[..n_owned]);
            let (vel, kind) = (&p.vel, &p.kind);
            p.pos[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, x)| {
                    if kind[i] == Kind::Fluid {
                        *x += vel[i] * dt;
                    }
                });
        });
    }

    /// Phase 7, collision of too-close pairs (collision.rs), then the films held to their
    /// drainage (film.rs), each followed by the ghosts' positions and velocities refreshed.
    /// Collective. `t` is the time at the step's end.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn collide(
        &mut self,
        dt: f64,
        t: f64,
        comm: &Comm,
        domain: &Domain<D>,
        state: &mut State<D>,
        diag: &mut Diagnostics,
        timers: &mut Timers,
    ) {
        self.collide_pairs(dt, comm, domain, state, diag, timers);
        for k in 0..self.films.len() {
            let held = timers.time(Phase::Collision, || {
                drain(&mut self.films[k], t, dt, comm, domain, state)
            });
            if held > 0 {
                domain.refresh(comm, &mut state.p, timers);
            }
        }
    }

    /// Collision of too-close pairs, then the ghosts refreshed. Nothing to do when the
    /// model is off.
    fn collide_pairs(
        &self,
        dt: f64,
        comm: &Comm,
        domain: &Domain<D>,
        state: &mut State<D>,
        diag: &mut Diagnostics,
        timers: &mut Timers,
    ) {
        let Some(col) = self.collision else {
            return;
        };
        let n_owned = state.p.n_owned;
        timers.time(Phase::Collision, || {
            let State {
                p,
                scratch,
                scratch_dx,
                rho,
                mu,
                phases,
                ..
            } = state;
            let view = forces_view(p, rho, mu, phases, &domain.list);
            let (kind, gas) = (view.kind, &phases.gas);
            scratch[..n_owned]
                .par_iter_mut()
                .zip(scratch_dx[..n_owned].par_iter_mut())
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, (dv, dx))| {
                    (*dv, *dx) = if kind[i] == Kind::Fluid {
                        col.delta_v(i, &view, gas)
                    } else {
                        (Vector::<D>::zeros(), Vector::<D>::zeros())
                    };
                });
            for i in 0..n_owned {
                let (dv, dx) = (scratch[i], scratch_dx[i]);
                diag.collided += u64::from(dv != Vector::<D>::zeros());
                diag.pushed += u64::from(dx != Vector::<D>::zeros());
                p.vel[i] += dv;
                p.pos[i] += dv * dt + dx;
            }
        });
        domain.refresh(comm, &mut state.p, timers);
    }

    /// Phase 11, gas smoothing (gas_smoothing.rs) of the owned gas particles' velocities,
    /// with the ghosts' corrected positions and velocities. Collective. Nothing to do when
    /// it is off.
    pub(crate) fn smooth_gas(
        &self,
        dt: f64,
        cfg: &GasSmoothingCfg,
        comm: &Comm,
        domain: &Domain<D>,
        state: &mut State<D>,
        timers: &mut Timers,
    ) {
        let Some(gs) = self.gas_smoothing else {
            return;
        };
        let gs = GasSmoothing {
            coefficient: cfg.coefficient_at(dt),
            ..gs
        };
        let n_owned = state.p.n_owned;
        timers.time(Phase::Halo, || {
            let halo = &domain.halo;
            halo.forward_vectors(comm, n_owned, &mut state.p.pos, true);
            halo.forward_vectors(comm, n_owned, &mut state.p.vel, false);
        });
        timers.time(Phase::Correct, || {
            let State {
                p, scratch, phases, ..
            } = state;
            let (pos, vel, kind, fluid) = (&p.pos, &p.vel, &p.kind, &p.fluid);
            let (gas, list) = (&phases.gas, &domain.list);
            let zero = Vector::<D>::zeros();
            par_fluid(&mut scratch[..n_owned], kind, zero, |i| {
                if gas[fluid[i] as usize] {
                    gs.change(i, pos, vel, kind, list)
                } else {
                    zero
                }
            });
            for (v, du) in p.vel[..n_owned].iter_mut().zip(&scratch[..n_owned]) {
                *v += du;
            }
        });
    }

    /// Phase 12, particle shifting (shifting.rs), at the corrected positions of the ghosts
    /// too. Collective. Nothing to do when shifting is off.
    pub(crate) fn shift(
        &self,
        dt: f64,
        cfg: &ShiftingCfg,
        comm: &Comm,
        domain: &Domain<D>,
        state: &mut State<D>,
        timers: &mut Timers,
    ) {
        let Some(sh) = self.shifting else {
            return;
        };
        let sh = Shifting {
            coefficient: cfg.coefficient_at(dt),
            ..sh
        };
        let taylor = sh.velocity == ShiftVelocity::Taylor;
        let n_owned = state.p.n_owned;
        timers.time(Phase::Halo, || {
            // The gas smoothing (phase 11) moves no particle: after it the ghosts' positions
            // are already the corrected ones.
            if self.gas_smoothing.is_none() {
                domain
                    .halo
                    .forward_vectors(comm, n_owned, &mut state.p.pos, true);
            }
            if taylor {
                domain
                    .halo
                    .forward_vectors(comm, n_owned, &mut state.p.vel, false);
            }
        });
        timers.time(Phase::Correct, || {
            let State {
                p,
                scratch,
                scratch_dx,
                surface,
                ..
            } = state;
            let (pos, kind, fluid, list) = (&p.pos, &p.kind, &p.fluid, &domain.list);
            let zero = Vector::<D>::zeros();
            par_fluid(&mut scratch[..n_owned], kind, zero, |i| {
                sh.shift(i, pos, kind, fluid, surface, list)
            });
            if taylor {
                let (vel, shift) = (&p.vel, &*scratch);
                par_fluid(&mut scratch_dx[..n_owned], kind, zero, |i| {
                    sh.velocity_change(i, &shift[i], pos, vel, kind, list)
                });
                for (v, du) in p.vel[..n_owned].iter_mut().zip(&scratch_dx[..n_owned]) {
                    *v += du;
                }
            }
            for (x, dr) in p.pos[..n_owned].iter_mut().zip(&scratch[..n_owned]) {
                *x += dr;
            }
        });
    }
}

/// Holds the film particles of `film` to its drainage speed at time t (film.rs), moving them
/// by the change over dt; returns how many there are on all ranks (after the rupture: 0).
/// The gas body's mean velocity is a reproducible sum, so the run stays the same on any
/// number of ranks. Collective.
fn drain<const D: usize>(
    film: &mut Film,
    t: f64,
    dt: f64,
    comm: &Comm,
    domain: &Domain<D>,
    state: &mut State<D>,
) -> u64 {
    if film.ruptured(t) {
        film.held = 0;
        return 0;
    }
    let State { p, scratch, re, .. } = state;
    let n_owned = p.n_owned;
    let (pos, kind, fluid, list) = (&p.pos, &p.kind, &p.fluid, &domain.list);
    let normals: Vec<Option<Vector<D>>> = (0..n_owned)
        .into_par_iter()
        .with_min_len(MIN_LEN)
        .map(|i| film.normal(i, pos, kind, fluid, list, *re))
        .collect();
    let mine = normals.iter().filter(|n| n.is_some()).count() as u64;
    let held = comm.sum_u64(mine);
    film.held = held;
    if held == 0 {
        return 0;
    }
    if film.formed.is_none() {
        film.formed = Some(t);
    }
    let vel = &p.vel;
    let in_gas = |i: usize| kind[i] == Kind::Fluid && fluid[i] == film.gas;
    let umax = comm.max(
        (0..n_owned)
            .filter(|&i| in_gas(i))
            .map(|i| vel[i].amax())
            .fold(0.0, f64::max),
    );
    let bound = domain.total;
    let sums = crate::pressure::exact_sums(n_owned, bound, [1.0, umax, umax, umax], comm, |i| {
        let mut s = [0.0; 4];
        if in_gas(i) {
            s[0] = 1.0;
            for k in 0..D.min(3) {
                s[1 + k] = vel[i][k];
            }
        }
        s
    });
    let mut body = Vector::<D>::zeros();
    if sums[0] > 0.0 {
        for k in 0..D.min(3) {
            body[k] = sums[1 + k] / sums[0];
        }
    }
    let ud = film.drainage_speed(t);
    for (i, n) in normals.iter().enumerate() {
        scratch[i] = n.map_or(Vector::<D>::zeros(), |n| Film::hold(vel[i], n, body, ud));
    }
    for ((v, x), du) in p
        .vel
        .iter_mut()
        .zip(p.pos.iter_mut())
        .zip(&scratch[..n_owned])
    {
        *v += du;
        *x += du * dt;
    }
    held
}
