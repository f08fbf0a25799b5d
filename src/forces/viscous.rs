//! The viscous term as an explicit force: the viscosity model (viscosity.rs: the MPS
//! Laplacian with the pair mean, and the transpose term under the full stress) with the
//! walls' friction (walls.rs: no-slip or free-slip per face). The friction is the wall part
//! of the same neighbour sum, so it sits inside this model rather than beside it: as a
//! separate force it would change the order of the sum, and so the results' last bits.

use super::{ExplicitForce, ParticleView};
use crate::viscosity::ViscosityModel;
use crate::walls::WallFriction;
use crate::Vector;

pub struct ViscousForce<const D: usize> {
    pub model: ViscosityModel,
    pub friction: WallFriction<D>,
    /// The Laplacian's constant 2 D / (lambda n0) and the support radius.
    pub c_lap: f64,
    pub re: f64,
}

impl<const D: usize> ExplicitForce<D> for ViscousForce<D> {
    #[inline(always)]
    fn accumulate(&self, i: usize, v: &ParticleView<'_, D>, a: &mut Vector<D>) {
        *a += self
            .model
            .acceleration(i, v, self.c_lap, self.re, &self.friction);
    }
}
