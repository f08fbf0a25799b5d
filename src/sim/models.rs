//! The explicit-force models (viscosity, surface tension, wall friction), collision and
//! shifting, with their per-particle fields.

use rayon::prelude::*;

use super::state::{forces_view, par_each, par_fluid};
use super::{Diagnostics, Domain, State, MIN_LEN};
use crate::collision::Collision;
use crate::comm::Comm;
use crate::config::ShiftingCfg;
use crate::forces::{Forces, HaloField};
use crate::particles::Kind;
use crate::shifting::{ShiftVelocity, Shifting};
use crate::timers::{Phase, Timers};
use crate::Vector;

/// The physical models of the case and their per-particle scratch.
pub(crate) struct Models<const D: usize> {
    /// The explicit forces: viscosity with the walls' friction, surface tension (forces/).
    pub(crate) forces: Forces<D>,
    /// Particle shifting after the correction (shifting.rs), if on.
    pub(crate) shifting: Option<Shifting>,
    pub(crate) collision: Option<Collision>,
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

    /// Phase 7, collision of too-close pairs (collision.rs), then the ghosts' positions
    /// and velocities refreshed. Collective. Nothing to do when the model is off.
    pub(crate) fn collide(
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

    /// Phase 11, particle shifting (shifting.rs), at the corrected positions of the ghosts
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
            domain
                .halo
                .forward_vectors(comm, n_owned, &mut state.p.pos, true);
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
