//! The explicit-force models (viscosity, surface tension, wall friction), collision and
//! shifting, with their per-particle fields.

use crate::collision::Collision;
use crate::csf::Csf;
use crate::shifting::Shifting;
use crate::surface_tension::PotentialTension;
use crate::viscosity::{ViscosityMean, ViscousStress};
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
}
