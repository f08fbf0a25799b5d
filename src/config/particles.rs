//! `[particles]`: the initial spacing, the lattice and the support radius.

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

choice! {
    /// `particles.lattice`: the initial lattice; "auto" picks the close-packed lattice of the
    /// dimension (hex in 2D, hcp in 3D).
    #[derive(Default)]
    pub enum LatticeName {
        #[default]
        Auto = "auto",
        /// 2D square.
        Square = "square",
        /// 2D hexagonal (triangular).
        Hex = "hex",
        /// 3D simple cubic.
        Cubic = "cubic",
        /// 3D hexagonal close-packed.
        Hcp = "hcp",
    }
}

/// A resolved lattice: its name and the geometry the case's rules need (the sites and the
/// lattice constants are in `lattice.rs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lattice {
    /// 2D square.
    Square,
    /// 2D hexagonal (triangular), rows along x, row spacing sqrt(3)/2 d_p in y.
    Hex,
    /// 3D simple cubic.
    Cubic,
    /// 3D hexagonal close-packed, ABAB layers along z, layer spacing sqrt(2/3) d_p.
    Hcp,
}

impl Lattice {
    pub fn name(self) -> &'static str {
        match self {
            Lattice::Square => "square",
            Lattice::Hex => "hex",
            Lattice::Cubic => "cubic",
            Lattice::Hcp => "hcp",
        }
    }

    pub fn dim(self) -> usize {
        match self {
            Lattice::Square | Lattice::Hex => 2,
            Lattice::Cubic | Lattice::Hcp => 3,
        }
    }

    /// Volume (area in 2D) per lattice site, in units of d_p^dim.
    pub fn volume_factor(self) -> f64 {
        match self {
            Lattice::Square | Lattice::Cubic => 1.0,
            Lattice::Hex => 3f64.sqrt() / 2.0,
            Lattice::Hcp => 1.0 / 2f64.sqrt(),
        }
    }

    /// Site spacing along each axis, in units of d_p (the index step of `site`).
    pub(crate) fn steps(self) -> [f64; 3] {
        match self {
            Lattice::Square | Lattice::Cubic => [1.0, 1.0, 1.0],
            Lattice::Hex => [1.0, 3f64.sqrt() / 2.0, 1.0],
            Lattice::Hcp => [1.0, 3f64.sqrt() / 2.0, (2.0f64 / 3.0).sqrt()],
        }
    }

    /// Spacing of the lattice's layers along `axis`, in units of d_p.
    pub fn step(self, axis: usize) -> f64 {
        self.steps()[axis]
    }

    /// The lattice repeats itself after this many d_p along `axis` (a periodic domain's
    /// length must be a whole number of periods).
    pub fn period(self, axis: usize) -> f64 {
        let s = self.steps();
        match (self, axis) {
            (Lattice::Square | Lattice::Cubic, _) => 1.0,
            (_, 0) => 1.0,
            // Rows alternate in x (hex, HCP) and layers alternate A/B (HCP).
            (_, k) => 2.0 * s[k],
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesCfg {
    /// Initial particle spacing d_p [m].
    pub spacing: f64,
    /// "square" | "hex" (2D), "cubic" | "hcp" (3D), "auto" (the default).
    #[serde(default)]
    pub lattice: LatticeName,
    /// r_e / d_p.
    #[serde(default = "default_support")]
    pub support: f64,
}

fn default_support() -> f64 {
    2.1
}

impl ParticlesCfg {
    /// The lattice of a `dim`-dimensional case.
    pub fn lattice(&self, dim: usize) -> Result<Lattice, CaseError> {
        let l = match (self.lattice, dim) {
            (LatticeName::Auto, 2) | (LatticeName::Hex, 2) => Lattice::Hex,
            (LatticeName::Auto, 3) | (LatticeName::Hcp, 3) => Lattice::Hcp,
            (LatticeName::Square, 2) => Lattice::Square,
            (LatticeName::Cubic, 3) => Lattice::Cubic,
            (name, _) => {
                let valid = if dim == 2 {
                    "\"square\" or \"hex\""
                } else {
                    "\"cubic\" or \"hcp\""
                };
                return Err(CaseError::Invalid {
                    key: "particles.lattice".into(),
                    msg: format!("\"{name}\" is not a {dim}D lattice; use {valid}"),
                });
            }
        };
        Ok(l)
    }

    /// r_e [m].
    pub fn support_radius(&self) -> f64 {
        self.support * self.spacing
    }

    /// The spacing, the support and the lattice of a `dim`-dimensional case.
    pub fn validate(&self, dim: usize) -> Result<(), CaseError> {
        let inv = |key: &str, msg: String| CaseError::Invalid {
            key: key.to_string(),
            msg,
        };
        let sp = self.spacing;
        if !(sp > 0.0 && sp.is_finite()) {
            return Err(inv(
                "particles.spacing",
                format!("must be a positive length in m, got {sp}"),
            ));
        }
        let s = self.support;
        if !(1.5..=4.0).contains(&s) {
            return Err(inv(
                "particles.support",
                format!("r_e / d_p must lie in [1.5, 4.0] (2.1 is usual), got {s}"),
            ));
        }
        self.lattice(dim)?;
        Ok(())
    }
}
