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
    /// The owned particles' normals of every phase, particle by particle (`prepare`).
    fused: Vec<Vector<D>>,
}

impl<const D: usize> CsfForce<D> {
    pub fn new(model: Csf) -> CsfForce<D> {
        CsfForce {
            model,
            normals: Vec::new(),
            fused: Vec::new(),
        }
    }
}

impl<const D: usize> CsfForce<D> {
    /// The model and the owned particles' normals of every phase, particle by particle
    /// (`energies.len()` each), zeroed: what a walk of the neighbours fills, before
    /// `scatter`.
    pub fn fused_for(&mut self, n_owned: usize) -> &mut [Vector<D>] {
        let k = self.model.energies.len();
        self.fused.clear();
        crate::placement::resize(&mut self.fused, n_owned * k, Vector::<D>::zeros());
        &mut self.fused
    }

    /// The model and the buffer of `fused_for`, apart (for a walk that writes the one and
    /// reads the other).
    pub fn parts(&mut self) -> (&Csf, &mut [Vector<D>]) {
        (&self.model, &mut self.fused)
    }

    /// Copies the fused normals out phase by phase, each field sized for `n` particles
    /// (owned + ghosts; the ghosts' entries are the halo's to refresh).
    pub fn scatter(&mut self, n: usize, n_owned: usize) {
        let k = self.model.energies.len();
        let zero = Vector::<D>::zeros();
        self.normals.resize(k, Vec::new());
        let fused = &self.fused;
        for (a, nv) in self.normals.iter_mut().enumerate() {
            crate::placement::resize(nv, n, zero);
            nv[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(4 * MIN_LEN)
                .for_each(|(i, x)| *x = fused[i * k + a]);
        }
    }
}

impl<const D: usize> ExplicitForce<D> for CsfForce<D> {
    fn prepare(&mut self, v: &ParticleView<'_, D>) {
        let (pos, kind, fluid, list) = (v.pos, v.kind, v.fluid, v.list);
        let k = self.model.energies.len();
        self.fused_for(v.n_owned);
        let (csf, fused) = self.parts();
        fused
            .par_chunks_mut(k.max(1))
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, out)| {
                if kind[i] == Kind::Fluid {
                    csf.normals_into(i, pos, kind, fluid, list, out);
                }
            });
        self.scatter(pos.len(), v.n_owned);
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
