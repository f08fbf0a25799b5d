//! Pressure-gradient schemes of the correction step.
//!
//! Both use the pairwise coefficient beta_ij = 2 / (rho_i + rho_j) of the Poisson equation:
//! a_i = -(d / n0) sum_j beta_ij (p_j - phat_i) r_ij w_ij / |r_ij|^2, with
//! - `Pmin`: phat_i = min(p_i, p_j over neighbours) (Koshizuka & Oka 1996): always repulsive,
//!   stabilising, not exact for a linear field;
//! - `Consistent`: phat_i = p_i: zero for a constant pressure, exact for a linear one on a
//!   symmetric lattice.
//!
//! With `pressure.gradient_correction`, the part linear in p, sum beta_ij (p_j - p_i) ...,
//! is multiplied by the correction matrix of Khayyer & Gotoh (2011) instead of d I on
//! particles away from the free surface (see `Simulation::advance`).

use crate::error::CaseError;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GradientScheme {
    Pmin,
    Consistent,
}

impl GradientScheme {
    pub fn from_name(name: &str) -> Result<GradientScheme, CaseError> {
        match name {
            "pmin" => Ok(GradientScheme::Pmin),
            "consistent" => Ok(GradientScheme::Consistent),
            other => Err(CaseError::Invalid {
                key: "pressure.gradient".into(),
                msg: format!(
                    "unknown pressure gradient \"{other}\"; available: \"pmin\", \"consistent\""
                ),
            }),
        }
    }
}
