//! The pressure step: the Poisson equation's matrix (`ppe`) and its Laplacian
//! (`laplacian`), its solver (`cg`), the
//! preconditioner (`precond`, and the global coarse space of `two_level_additive` in
//! `coarse`) and the pressure gradient that corrects the velocity
//! (`gradient`). Each sits behind a small enum selected from the case file.

#[cfg(hypre)]
pub mod boomeramg;
pub mod cg;
pub mod coarse;
pub mod fixed;
pub mod gradient;
pub mod laplacian;
pub mod per_phase;
pub mod ppe;
pub mod precond;
pub mod skyline;
pub mod step;

pub use cg::{solve, CgStats, System};
pub use coarse::Boxes;
pub use fixed::exact_sums;
pub use gradient::GradientScheme;
pub use laplacian::LaplacianScheme;
pub use ppe::{CsrMatrix, PpeParams};
pub use precond::Preconditioner;

use rayon::prelude::*;

pub use crate::config::SourceScheme;

impl SourceScheme {
    /// (divergence weight, number-density weight) for the given gamma.
    pub fn weights(self, gamma: f64) -> (f64, f64) {
        match self {
            SourceScheme::Mixed => (1.0 - gamma, gamma),
            SourceScheme::Pnd => (0.0, gamma),
        }
    }
}

/// The pairwise coefficient beta_ij = 2 / (rho_i + rho_j) of the PPE and the pressure
/// gradient (the harmonic mean of 1 / rho). With `walls.pair_density = "fluid"` (the
/// default) the callers flag the walls, and between a fluid particle and a wall the wall
/// takes the fluid's density, beta = 1 / rho_fluid: a wall holds back the gas beside it as
/// firmly as the liquid, but at a contact line it is tied 800x more firmly to the air than
/// to the oil. With `"harmonic"` or `"nearest"` the callers pass no wall flags: a wall then
/// has one density of its own (`multiphase::harmonic_density`, `nearest_density`).
/// Symmetric in i and j.
#[inline(always)]
pub fn beta(rho_i: f64, rho_j: f64, wall_i: bool, wall_j: bool) -> f64 {
    match (wall_i, wall_j) {
        (false, true) => 2.0 / (rho_i + rho_i),
        (true, false) => 2.0 / (rho_j + rho_j),
        _ => 2.0 / (rho_i + rho_j),
    }
}

/// Fixed-size chunks for deterministic parallel sums: the partial sums are combined in chunk
/// order, so the result does not depend on the number of threads.
pub const SUM_CHUNK: usize = 4096;

/// Deterministic parallel sum of f(i) over 0..n.
pub fn det_sum(n: usize, f: impl Fn(usize) -> f64 + Sync) -> f64 {
    let nchunk = n.div_ceil(SUM_CHUNK);
    if nchunk <= 1 {
        return (0..n).map(f).sum();
    }
    let parts: Vec<f64> = (0..nchunk)
        .into_par_iter()
        .map(|c| {
            let lo = c * SUM_CHUNK;
            let hi = (lo + SUM_CHUNK).min(n);
            (lo..hi).map(&f).sum::<f64>()
        })
        .collect();
    parts.iter().sum()
}
