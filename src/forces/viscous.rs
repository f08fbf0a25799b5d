//! The viscous term as an explicit force: the viscosity model (viscosity.rs: the MPS
//! Laplacian with the pair mean, and the transpose term under the full stress) with the
//! walls' friction (walls.rs: no-slip or free-slip per face). The friction is the wall part
//! of the same neighbour sum, so it sits inside this model rather than beside it: as a
//! separate force it would change the order of the sum, and so the results' last bits.
//!
//! The acceleration reads only the state at the start of the step, so it is computed in
//! `prepare` (phase 2) and added in `accumulate`: with the CSF, forces/ takes it in the same
//! walk of the neighbours as the colour normals (`Forces::prepare`).

use rayon::prelude::*;

use super::{ExplicitForce, ParticleView};
use crate::particles::Kind;
use crate::viscosity::ViscosityModel;
use crate::walls::WallFriction;
use crate::Vector;

/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

pub struct ViscousForce<const D: usize> {
    pub model: ViscosityModel,
    pub friction: WallFriction<D>,
    /// The Laplacian's constant 2 D / (lambda n0) and the support radius.
    pub c_lap: f64,
    pub re: f64,
    /// The viscous acceleration of each owned particle (zero on walls and dummies), from
    /// `prepare`.
    pub acc: Vec<Vector<D>>,
}

impl<const D: usize> ViscousForce<D> {
    pub fn new(model: ViscosityModel, friction: WallFriction<D>, c_lap: f64, re: f64) -> Self {
        ViscousForce {
            model,
            friction,
            c_lap,
            re,
            acc: Vec::new(),
        }
    }

    /// The viscous acceleration of owned fluid particle i, walking its neighbours.
    #[inline(always)]
    pub fn of(&self, i: usize, v: &ParticleView<'_, D>) -> Vector<D> {
        self.model
            .acceleration(i, v, self.c_lap, self.re, &self.friction)
    }
}

impl<const D: usize> ExplicitForce<D> for ViscousForce<D> {
    fn prepare(&mut self, v: &ParticleView<'_, D>) {
        let mut acc = std::mem::take(&mut self.acc);
        acc.clear();
        crate::placement::resize(&mut acc, v.n_owned, Vector::<D>::zeros());
        acc.par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, a)| {
                if v.kind[i] == Kind::Fluid {
                    *a = self.of(i, v);
                }
            });
        self.acc = acc;
    }

    #[inline(always)]
    fn accumulate(&self, i: usize, _v: &ParticleView<'_, D>, a: &mut Vector<D>) {
        *a += self.acc[i];
    }
}
