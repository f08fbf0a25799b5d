//! `[surface_tension]`: the model and its band (`csf.rs`, `surface_tension.rs`).

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

choice! {
    /// `surface_tension.model`.
    #[derive(Default)]
    pub enum TensionModel {
        /// Continuum surface force (Brackbill et al. 1992; it meets the Laplace pressure).
        #[default]
        Csf = "csf",
        /// Interparticle potential (seed eq. 12).
        Potential = "potential",
        /// No surface tension.
        None = "none",
    }
}

choice! {
    /// How the CSF curvature -div(m) of the unit normal m is estimated from the band
    /// neighbours j' (those with a reliable normal; `surface_tension.curvature`, csf.rs).
    #[derive(Default)]
    pub enum Curvature {
        /// -trace(G), G = [sum (m_j - m_i) (x) r_ij w / r^2] [sum r_ij (x) r_ij w / r^2]^-1:
        /// the gradient of m exact for a linear field on any neighbour set (the moment matrix
        /// of Khayyer & Gotoh's gradient correction over the band neighbours). Falls back to
        /// Morris where the moment matrix is singular.
        #[default]
        Corrected = "corrected",
        /// -(d / sum w) sum (m_j - m_i) . r_ij w / r^2 (Morris 2000). The normalisation
        /// assumes neighbours in every direction; the band is a strip along the interface, so
        /// this overestimates the curvature of a circle of R = 10 d_p by about 22%.
        Morris = "morris",
    }
}

/// Surface-tension model.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceTensionCfg {
    /// "csf" (continuum surface force, Brackbill et al. 1992; the default: it meets the
    /// Laplace pressure) | "potential" (interparticle potential, seed eq. 12) | "none".
    #[serde(default)]
    pub model: TensionModel,
    /// Interface judgement of the interface area (seed eqs. 11 and 16): a particle with
    /// fewer than beta * N0 neighbours of its own phase (walls count as own phase).
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// The force's band: particles whose own-phase number density is below band * n0.
    #[serde(default = "default_band")]
    pub band: f64,
    /// CSF curvature: "corrected" (divergence of the unit normal with the inverse moment
    /// matrix of the band neighbours; the default) | "morris" (normalised by the weight sum,
    /// Morris 2000). csf.rs.
    #[serde(default)]
    pub curvature: Curvature,
}

fn default_beta() -> f64 {
    0.85
}

fn default_band() -> f64 {
    0.97
}

impl Default for SurfaceTensionCfg {
    fn default() -> Self {
        SurfaceTensionCfg {
            curvature: Curvature::default(),
            model: TensionModel::default(),
            beta: default_beta(),
            band: default_band(),
        }
    }
}

impl SurfaceTensionCfg {
    pub fn validate(&self) -> Result<(), CaseError> {
        if !(self.band > 0.5 && self.band < 1.0) {
            return Err(CaseError::Invalid {
                key: "surface_tension.band".into(),
                msg: format!(
                    "must lie in (0.5, 1), got {} (0.97 is the default)",
                    self.band
                ),
            });
        }
        if !(self.beta > 0.0 && self.beta <= 1.0) {
            return Err(CaseError::Invalid {
                key: "surface_tension.beta".into(),
                msg: format!("must lie in (0, 1], got {}", self.beta),
            });
        }
        Ok(())
    }
}
