//! The continuum surface force (csf.rs, Brackbill et al. 1992, density-scaled) as an
//! explicit force: its scratch is the colour normal of each phase with a surface energy,
//! on owned and ghost particles.

use rayon::prelude::*;

use super::{ExplicitForce, HaloField, ParticleView};
use crate::csf::Csf;
use crate::particles::Kind;
use crate::Vector;

/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

pub struct CsfForce<const D: usize> {
    pub model: Csf,
    /// The colour normals of each phase of `model.energies`, owned and ghost particles.
    normals: Vec<Vec<Vector<D>>>,
}

impl<const D: usize> CsfForce<D> {
    pub fn new(model: Csf) -> CsfForce<D> {
        CsfForce {
            model,
            normals: Vec::new(),
        }
    }
}

impl<const D: usize> ExplicitForce<D> for CsfForce<D> {
    fn prepare(&mut self, v: &ParticleView<'_, D>) {
        let csf = &self.model;
        let (pos, kind, fluid, list) = (v.pos, v.kind, v.fluid, v.list);
        self.normals.resize(csf.energies.len(), Vec::new());
        for (k, &(a, _)) in csf.energies.iter().enumerate() {
            let nv = &mut self.normals[k];
            nv.resize(pos.len(), Vector::<D>::zeros());
            nv[..v.n_owned]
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
        }
    }

    fn halo_fields(&mut self, refresh: &mut dyn FnMut(HaloField<'_, D>)) {
        for nv in &mut self.normals {
            refresh(HaloField::Vector(nv));
        }
    }

    #[inline(always)]
    fn accumulate(&self, i: usize, v: &ParticleView<'_, D>, a: &mut Vector<D>) {
        let c = &self.model;
        for (k, &(fa, e)) in c.energies.iter().enumerate() {
            *a += c.acceleration(fa, e, i, v, &self.normals[k]);
        }
    }
}
