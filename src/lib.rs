//! mpsflow: a multiphase Moving Particle Semi-implicit (MPS) fluid solver.
//!
//! See `docs/architecture.md` for the map of the modules and of one time step.

pub mod checkpoint;
pub mod collision;
pub mod comm;
pub mod config;
pub mod csf;
pub mod decomp;
pub mod error;
pub mod film;
pub mod forces;
pub mod gas_smoothing;
pub mod halo;
pub mod kernel;
pub mod lattice;
pub mod multiphase;
pub mod neighbor;
pub mod output;
pub mod particles;
pub mod placement;
pub use config::preset;
pub mod pressure;
pub mod scene;
pub mod shifting;
pub mod sim;
pub mod sizing;
pub mod surface_tension;
pub mod timers;
pub mod timestep;
pub mod viscosity;
pub mod walls;

/// A position, velocity or force in D dimensions (the last axis vertical).
pub type Vector<const D: usize> = nalgebra::SVector<f64, D>;
