//! The explicit-force models (viscosity, surface tension, wall friction), collision and
//! shifting, with their per-particle fields.

use rayon::prelude::*;

use super::state::{par_each, par_fluid};
use super::{Diagnostics, Domain, State, MIN_LEN};
use crate::collision::Collision;
use crate::comm::Comm;
use crate::config::ShiftingCfg;
use crate::csf::Csf;
use crate::particles::Kind;
use crate::shifting::{ShiftVelocity, Shifting};
use crate::surface_tension::PotentialTension;
use crate::timers::{Phase, Timers};
use crate::viscosity::{ViscosityMean, ViscosityModel, ViscousStress};
use crate::walls::WallFriction;
use crate::Vector;

/// The physical models of the case and their per-particle scratch.
pub(crate) struct Models<const D: usize> {
    pub(crate) tension: Option<PotentialTension>,
    pub(crate) csf: Option<Csf>,
    /// Which walls are free-slip (walls.rs).
    pub(crate) friction: WallFriction<D>,
    /// Particle shifting after the correction (shifting.rs), if on.
    pub(crate) shifting: Option<Shifting>,
    /// Colour normals of each of the CSF's fluids, on owned and ghost particles.
    pub(crate) normals: Vec<Vec<Vector<D>>>,
    /// Each particle's band weight and tension (`PotentialTension::particle_band`).
    pub(crate) band: Vec<f64>,
    pub(crate) sigma: Vec<f64>,
    pub(crate) nu_max: f64,
    /// Pair viscosity between fluids (`physics.viscosity_mean`).
    pub(crate) viscosity_mean: ViscosityMean,
    /// `physics.viscous_stress`.
    pub(crate) viscous_stress: ViscousStress,
    pub(crate) collision: Option<Collision>,
    /// Gravity [m/s^2].
    pub(crate) g: Vector<D>,
}

impl<const D: usize> Models<D> {
    /// Phase 2, force preparation: the per-particle fields the forces read on neighbours
    /// (the potential tension's band weight and sigma, the CSF's colour normals), on the
    /// owned particles, then refreshed on the ghosts. Collective.
    pub(crate) fn prepare(
        &mut self,
        comm: &Comm,
        domain: &Domain<D>,
        state: &State<D>,
        timers: &mut Timers,
    ) {
        let p = &state.p;
        let (n_owned, n_all) = (p.n_owned, p.len());
        let (pos, kind, fluid, list) = (&p.pos, &p.kind, &p.fluid, &domain.list);
        if let Some(t) = &self.tension {
            timers.time(Phase::Explicit, || {
                self.band.resize(n_all, 0.0);
                self.sigma.resize(n_all, 0.0);
                self.band[..n_owned]
                    .par_iter_mut()
                    .zip(self.sigma[..n_owned].par_iter_mut())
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
                domain.halo.forward(comm, n_owned, &mut self.band);
                domain.halo.forward(comm, n_owned, &mut self.sigma);
            });
        }
        if let Some(csf) = &self.csf {
            self.normals.resize(csf.energies.len(), Vec::new());
            for (k, &(a, _)) in csf.energies.iter().enumerate() {
                let nv = &mut self.normals[k];
                timers.time(Phase::Explicit, || {
                    nv.resize(n_all, Vector::<D>::zeros());
                    par_fluid(&mut nv[..n_owned], kind, Vector::<D>::zeros(), |i| {
                        csf.normal(a, i, pos, kind, fluid, list)
                    });
                });
                timers.time(Phase::Halo, || {
                    domain.halo.forward_vectors(comm, n_owned, nv, false)
                });
            }
        }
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
        let c_lap = state.c_lap();
        timers.time(Phase::Explicit, || {
            let State {
                p,
                scratch,
                mu,
                rho,
                phases,
                consts,
                re,
                ..
            } = state;
            let n_owned = p.n_owned;
            let (pos, vel, kind, fluid) = (&p.pos, &p.vel, &p.kind, &p.fluid);
            let (csf, normals, density) = (self.csf.as_ref(), &self.normals, &phases.density);
            let (list, g, re) = (&domain.list, self.g, *re);
            let tension = self.tension.as_ref();
            let friction = &self.friction;
            let (band, sigma) = (&self.band, &self.sigma);
            let visc =
                ViscosityModel::Laplacian(self.viscosity_mean, self.viscous_stress, consts.n0);
            par_each(&mut scratch[..n_owned], |i| {
                if kind[i] != Kind::Fluid {
                    return vel[i];
                }
                let mut a =
                    visc.acceleration(i, pos, vel, kind, mu, rho, list, c_lap, re, friction);
                if let Some(t) = tension {
                    a += t.acceleration(i, pos, kind, fluid, band, sigma, list);
                }
                if let Some(c) = csf {
                    for (k, &(fa, e)) in c.energies.iter().enumerate() {
                        a += c.acceleration(fa, e, i, pos, kind, fluid, &normals[k], density, list);
                    }
                }
                vel[i] + (a + g) * dt
            });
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
                phases,
                ..
            } = state;
            let (pos, vel, kind, fluid, list) = (&p.pos, &p.vel, &p.kind, &p.fluid, &domain.list);
            let gas = &phases.gas;
            scratch[..n_owned]
                .par_iter_mut()
                .zip(scratch_dx[..n_owned].par_iter_mut())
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
