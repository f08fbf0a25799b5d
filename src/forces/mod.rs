//! Explicit forces behind one contract. Each model sits in its own file and implements
//! `ExplicitForce` over a read-only `ParticleView`: it owns its per-particle scratch
//! (filled in `prepare`, phase 2 of the step), names the scratch fields the halo refreshes
//! (`halo_fields`), and adds its acceleration of an owned fluid particle (`accumulate`,
//! phase 3). Dispatch is static: `Forces` holds the viscous model and one `Tension`, an enum
//! over the surface-tension models; there is no `dyn` in the particle loop.
//!
//! A new surface-tension model: its file here (a struct implementing `ExplicitForce`), a
//! variant of `config::TensionModel`, and its arm in `Tension` (the variant, `Tension::build`
//! and the `dispatch!` list). docs/architecture.md, "Where a new model goes".

pub mod csf;
pub mod potential;
pub mod viscous;

use rayon::prelude::*;

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

pub use csf::CsfForce;
pub use potential::PotentialForce;
pub use viscous::ViscousForce;

/// What an explicit-force model reads of the particle state (owned particles first, then
/// ghosts; neighbours by index through `list`).
pub struct ParticleView<'a, const D: usize> {
    pub pos: &'a [Vector<D>],
    pub vel: &'a [Vector<D>],
    pub kind: &'a [Kind],
    pub fluid: &'a [i32],
    /// Each particle's density (smoothed where that is on) and dynamic viscosity.
    pub rho: &'a [f64],
    pub mu: &'a [f64],
    /// Each fluid's density.
    pub fluid_density: &'a [f64],
    pub list: &'a NeighborList,
    pub n_owned: usize,
}

/// A model's scratch field that the halo refreshes on the ghosts after `prepare`.
pub enum HaloField<'a, const D: usize> {
    Scalar(&'a mut Vec<f64>),
    /// A vector field (never shifted by the period, as a position would be).
    Vector(&'a mut Vec<Vector<D>>),
}

/// One explicit-force model.
pub trait ExplicitForce<const D: usize>: Sync {
    /// Fills the model's per-particle scratch on the owned particles, sized for owned +
    /// ghosts (`v.pos.len()`). Nothing by default.
    fn prepare(&mut self, _v: &ParticleView<'_, D>) {}

    /// Hands each scratch field the ghosts need to `refresh`, after `prepare`. None by
    /// default.
    fn halo_fields(&mut self, _refresh: &mut dyn FnMut(HaloField<'_, D>)) {}

    /// Adds the model's acceleration of owned fluid particle i to `a` [m/s^2] (term by
    /// term, in a fixed order, so that a run is bit-identical whatever the models around).
    fn accumulate(&self, i: usize, v: &ParticleView<'_, D>, a: &mut Vector<D>);
}

/// The surface-tension model of a case.
pub enum Tension<const D: usize> {
    None,
    /// The continuum surface force (csf.rs), the default.
    Csf(CsfForce<D>),
    /// The interparticle potential of seed eqs. 12-14 (surface_tension.rs).
    Potential(PotentialForce<D>),
}

/// Calls `$body` with `$m` bound to the model of each variant of `Tension` ($none for None).
macro_rules! dispatch {
    ($t:expr, $m:ident => $body:expr, $none:expr) => {
        match $t {
            Tension::None => $none,
            Tension::Csf($m) => $body,
            Tension::Potential($m) => $body,
        }
    };
}

impl<const D: usize> ExplicitForce<D> for Tension<D> {
    fn prepare(&mut self, v: &ParticleView<'_, D>) {
        dispatch!(self, m => m.prepare(v), ())
    }

    fn halo_fields(&mut self, refresh: &mut dyn FnMut(HaloField<'_, D>)) {
        dispatch!(self, m => m.halo_fields(refresh), ())
    }

    #[inline(always)]
    fn accumulate(&self, i: usize, v: &ParticleView<'_, D>, a: &mut Vector<D>) {
        dispatch!(self, m => m.accumulate(i, v, a), ())
    }
}

impl<const D: usize> Tension<D> {
    /// The CSF model, if it is the case's.
    pub fn csf(&self) -> Option<&crate::csf::Csf> {
        match self {
            Tension::Csf(f) => Some(&f.model),
            _ => None,
        }
    }

    /// The potential model, if it is the case's.
    pub fn potential(&self) -> Option<&crate::surface_tension::PotentialTension> {
        match self {
            Tension::Potential(f) => Some(&f.model),
            _ => None,
        }
    }
}

/// The explicit forces of a case: the viscous term (with the walls' friction) and the
/// surface tension, summed in that order.
pub struct Forces<const D: usize> {
    pub viscous: ViscousForce<D>,
    pub tension: Tension<D>,
}

impl<const D: usize> Forces<D> {
    /// Phase 2's work: every model's scratch on the owned particles. With the CSF, one
    /// walk of each fluid particle's neighbours takes the viscous sum and every phase's
    /// colour normal together (`fused_prepare`); otherwise each model walks them itself.
    pub fn prepare(&mut self, v: &ParticleView<'_, D>) {
        match &mut self.tension {
            Tension::Csf(csf)
                if csf.model.re == self.viscous.re && !csf.model.energies.is_empty() =>
            {
                fused_prepare(&mut self.viscous, csf, v)
            }
            tension => {
                self.viscous.prepare(v);
                tension.prepare(v);
            }
        }
    }

    /// Every model's fields the halo refreshes.
    pub fn halo_fields(&mut self, refresh: &mut dyn FnMut(HaloField<'_, D>)) {
        self.viscous.halo_fields(refresh);
        self.tension.halo_fields(refresh);
    }

    /// The explicit acceleration of owned fluid particle i (gravity apart).
    #[inline(always)]
    pub fn acceleration(&self, i: usize, v: &ParticleView<'_, D>) -> Vector<D> {
        // -0.0 is the exact identity of addition: the first term comes through bit for bit.
        let mut a = Vector::<D>::from_element(-0.0);
        self.viscous.accumulate(i, v, &mut a);
        self.tension.accumulate(i, v, &mut a);
        a
    }
}

/// The viscous acceleration and the CSF normals of every owned fluid particle in one walk
/// of its neighbours: each pair's distance and weight found once for both. Each sum gets
/// the terms it gets in a walk of its own, in the same order, so the results are those of
/// `ViscousForce::prepare` and `CsfForce::prepare` bit for bit.
fn fused_prepare<const D: usize>(
    viscous: &mut ViscousForce<D>,
    csf: &mut CsfForce<D>,
    v: &ParticleView<'_, D>,
) {
    const MIN_LEN: usize = 256;
    let n = v.n_owned;
    let k = csf.model.energies.len().max(1);
    csf.fused_for(n);
    let (model, normals) = csf.parts();
    let ViscousForce {
        model: visc,
        friction,
        c_lap,
        re,
        acc,
    } = viscous;
    let (visc, friction, c_lap, re) = (*visc, &*friction, *c_lap, *re);
    acc.clear();
    crate::placement::resize(acc, n, Vector::<D>::zeros());
    acc.par_iter_mut()
        .zip(normals.par_chunks_mut(k))
        .enumerate()
        .with_min_len(MIN_LEN)
        .for_each(|(i, (a, out))| {
            if v.kind[i] != Kind::Fluid {
                return;
            }
            let mut s = visc.begin(i, v);
            let pi = model.normals_begin(i, v.fluid, out);
            v.list.for_each_within(i, v.pos, re, |j, rij, r2, w| {
                if let Some(s) = s.as_mut() {
                    visc.pair(s, j, w, v, friction);
                }
                model.normals_pair(pi, j, rij, r2, w, v.kind, v.fluid, out);
            });
            *a = visc.finish(i, s, v, c_lap, re);
            model.normals_finish(out);
        });
    csf.scatter(v.pos.len(), n);
}
