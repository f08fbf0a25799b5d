//! The particle state and the per-particle fields every phase reads: density, viscosity,
//! number density, divergence, the free-surface flags.

use crate::lattice::{Lattice, LatticeConstants};
use crate::multiphase::Phases;
use crate::particles::Particles;
use crate::Vector;

/// The particles, their material fields and the lattice they were laid on.
pub(crate) struct State<const D: usize> {
    pub(crate) p: Particles<D>,
    /// Density of each particle: its fluid's, or smoothed where fluids meet.
    pub(crate) rho: Vec<f64>,
    /// The fluid density of each particle (walls: the first fluid's), when smoothing.
    pub(crate) rho0: Vec<f64>,
    pub(crate) mu: Vec<f64>,
    pub(crate) phases: Phases,
    pub(crate) nd: Vec<f64>,
    pub(crate) div: Vec<f64>,
    pub(crate) surface: Vec<bool>,
    pub(crate) scratch: Vec<Vector<D>>,
    /// Collision displacements.
    pub(crate) scratch_dx: Vec<Vector<D>>,
    pub(crate) consts: LatticeConstants,
    pub(crate) lattice: Lattice,
    pub(crate) re: f64,
    pub(crate) volume: f64,
    pub(crate) g: Vector<D>,
}
