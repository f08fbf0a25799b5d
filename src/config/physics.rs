//! `[physics]`: gravity, density smoothing and the viscous term's choices.

use serde::{Deserialize, Serialize};

use super::check_vec;
use crate::error::CaseError;

choice! {
    /// The mean of two dynamic viscosities taken for a pair of fluid particles
    /// (`physics.viscosity_mean`; the model is `viscosity.rs`).
    #[derive(Default)]
    pub enum ViscosityMean {
        /// 2 mu_i mu_j / (mu_i + mu_j): the viscosity of two layers in series (stress
        /// continuous across the interface); a pair with an inviscid side exchanges nothing.
        #[default]
        Harmonic = "harmonic",
        /// (mu_i + mu_j) / 2: the linear interpolation of a colour function's viscosity, as
        /// in level-set and volume-of-fluid codes.
        Arithmetic = "arithmetic",
    }
}

choice! {
    /// Which viscous stress the explicit term carries (`physics.viscous_stress`).
    #[derive(Default)]
    pub enum ViscousStress {
        /// div(mu grad u): the Laplacian with the pair viscosities.
        #[default]
        Laplacian = "laplacian",
        /// div(mu (grad u + grad u^T)): the Laplacian plus (grad u)^T grad(mu).
        Full = "full",
    }
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Gravity vector [m/s^2]; defaults to zero.
    #[serde(default)]
    pub gravity: Vec<f64>,
    /// Smoothed density (seed eq. 2, Shepard form) where fluids of different density meet.
    /// Has no effect (and no cost) when all fluids share one density. Off by default: on,
    /// cases/bubble_2d.toml blows up (docs/method.md).
    #[serde(default)]
    pub density_smoothing: bool,
    /// Pair viscosity between fluid particles of different fluids: "harmonic" (default)
    /// or "arithmetic" mean of the dynamic viscosities (src/viscosity.rs).
    #[serde(default)]
    pub viscosity_mean: ViscosityMean,
    /// The viscous stress where the viscosity varies: "laplacian" (default), div(mu grad u)
    /// alone; "full", div(mu (grad u + grad u^T)), which adds (grad u)^T grad(mu) at the
    /// interfaces between fluids of different dynamic viscosity (src/viscosity.rs).
    #[serde(default)]
    pub viscous_stress: ViscousStress,
}

impl Physics {
    /// The gravity vector of a `dim`-dimensional case (zero if not given).
    pub fn gravity(&self, dim: usize) -> Vec<f64> {
        if self.gravity.is_empty() {
            vec![0.0; dim]
        } else {
            self.gravity.clone()
        }
    }

    pub fn validate(&self, dim: usize) -> Result<(), CaseError> {
        check_vec("physics.gravity", &self.gravity(dim), dim)
    }
}
