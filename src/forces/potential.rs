//! The interparticle-potential tension of seed eqs. 12-14 (surface_tension.rs) as an
//! explicit force: its scratch is each particle's band weight and tension.

use rayon::prelude::*;

use super::{ExplicitForce, HaloField, ParticleView};
use crate::particles::Kind;
use crate::surface_tension::PotentialTension;
use crate::Vector;

/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

pub struct PotentialForce<const D: usize> {
    pub model: PotentialTension,
    /// Each particle's band weight and tension (`PotentialTension::particle_band`).
    band: Vec<f64>,
    sigma: Vec<f64>,
    _dim: std::marker::PhantomData<[(); D]>,
}

impl<const D: usize> PotentialForce<D> {
    pub fn new(model: PotentialTension) -> PotentialForce<D> {
        PotentialForce {
            model,
            band: Vec::new(),
            sigma: Vec::new(),
            _dim: std::marker::PhantomData,
        }
    }
}

impl<const D: usize> ExplicitForce<D> for PotentialForce<D> {
    fn prepare(&mut self, v: &ParticleView<'_, D>) {
        let t = &self.model;
        let (pos, kind, fluid, list) = (v.pos, v.kind, v.fluid, v.list);
        crate::placement::resize(&mut self.band, pos.len(), 0.0);
        crate::placement::resize(&mut self.sigma, pos.len(), 0.0);
        self.band[..v.n_owned]
            .par_iter_mut()
            .zip(self.sigma[..v.n_owned].par_iter_mut())
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, (b, s))| {
                (*b, *s) = if kind[i] == Kind::Fluid {
                    t.particle_band(i, pos, kind, fluid, list)
                } else {
                    (0.0, 0.0)
                };
            });
    }

    fn halo_fields(&mut self, refresh: &mut dyn FnMut(HaloField<'_, D>)) {
        refresh(HaloField::Scalar(&mut self.band));
        refresh(HaloField::Scalar(&mut self.sigma));
    }

    #[inline(always)]
    fn accumulate(&self, i: usize, v: &ParticleView<'_, D>, a: &mut Vector<D>) {
        *a += self.model.acceleration(i, v, &self.band, &self.sigma);
    }
}
