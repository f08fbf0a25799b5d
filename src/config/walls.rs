//! `[walls]`: the container walls on the domain's faces and how they meet the fluid.

use serde::{Deserialize, Serialize};

use super::axis_names;
use crate::error::CaseError;

/// The most density classes `walls.pair_density = "per_phase"` supports: a wall's extra
/// classes travel as the bits above the low byte of one u64 (`pressure::ppe::PerPhase::code`).
pub const MAX_CLASSES: usize = 56;

/// A domain face named in `walls.faces` or `walls.slip`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FaceName {
    #[serde(rename = "-x")]
    LoX,
    #[serde(rename = "+x")]
    HiX,
    #[serde(rename = "-y")]
    LoY,
    #[serde(rename = "+y")]
    HiY,
    #[serde(rename = "-z")]
    LoZ,
    #[serde(rename = "+z")]
    HiZ,
}

impl FaceName {
    /// The face's axis index and side.
    pub fn face(self) -> Face {
        let (axis, high) = match self {
            FaceName::LoX => (0, false),
            FaceName::HiX => (0, true),
            FaceName::LoY => (1, false),
            FaceName::HiY => (1, true),
            FaceName::LoZ => (2, false),
            FaceName::HiZ => (2, true),
        };
        Face { axis, high }
    }

    pub fn name(self) -> &'static str {
        match self {
            FaceName::LoX => "-x",
            FaceName::HiX => "+x",
            FaceName::LoY => "-y",
            FaceName::HiY => "+y",
            FaceName::LoZ => "-z",
            FaceName::HiZ => "+z",
        }
    }
}

impl std::fmt::Display for FaceName {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A wall face: axis index and side (false = low, true = high).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    pub axis: usize,
    pub high: bool,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Walls {
    /// Domain faces that carry a container wall: "-x", "+x", "-y", "+y", "-z", "+z".
    #[serde(default)]
    pub faces: Vec<FaceName>,
    /// Walled faces with a free-slip (no tangential friction) condition instead of no slip;
    /// each must also be listed in `faces` (walls.rs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slip: Vec<FaceName>,
    /// Whether a wall particle's number-density deficit (n* < n0) enters its PPE source, so
    /// that the wall pulls fluid toward it (seed eq. 9 as written), in a run where the free
    /// surface is judged. Off by default: there a wall's number-density term keeps only its
    /// compression part (ppe.rs, `Simulation::wall_suction`), since next to void (above the
    /// water line, at a corner) a wall lacks neighbours by geometry, not because fluid was
    /// pulled away from it. Without a free surface walls pull either way.
    #[serde(default)]
    pub suction: bool,
    /// How a wall particle is judged free-surface (Dirichlet), and what that means for the
    /// fluid's pressure gradient (docs/case-format.md).
    #[serde(default)]
    pub surface: WallSurface,
    /// The density a wall particle takes in the pair coefficient beta = 2 / (rho_i + rho_w)
    /// of the PPE and the pressure gradient with a fluid neighbour (docs/case-format.md).
    #[serde(default)]
    pub pair_density: WallPairDensity,
}

/// The density of a wall particle in its pair coefficient (`walls.pair_density`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallPairDensity {
    /// The fluid neighbour's own: beta = 1 / rho_fluid with every fluid.
    #[default]
    Fluid,
    /// One density per wall particle, the harmonic mean of its fluid neighbours' densities
    /// weighted by w_ij (the mean of the mobility 1 / rho), recomputed every step.
    Harmonic,
    /// The density of the wall's nearest fluid neighbour, recomputed every step: the phase
    /// at the wall's place.
    Nearest,
    /// One pressure unknown per wall particle and per density class of the fluids beside
    /// it: each phase sees a wall with its own density and its own pressure, and each wall
    /// row is exact for its phase's hydrostatic pressure (`pressure::ppe::PerPhase`).
    PerPhase,
}

/// The free-surface judgement of wall particles (`walls.surface`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallSurface {
    /// Seed eq. 11 on all of a wall particle's neighbours, as for fluid particles.
    Count,
    /// A wall particle is free-surface when its fluid neighbours are fewer than beta times
    /// the part of N0 that its wall and dummy neighbours leave; such a wall (in the void
    /// above the liquid, or level with its surface) is left out of the fluid's pressure
    /// gradient and correction matrix (its dummies are not). The default.
    #[default]
    FluidSide,
}

impl Walls {
    /// The walled faces of a `dim`-dimensional case (`faces`).
    pub fn faces(&self, dim: usize) -> Result<Vec<Face>, CaseError> {
        resolve(&self.faces, "walls.faces", dim)
    }

    /// The walled faces with free slip (`slip`, a subset of `faces`).
    pub fn slip_faces(&self, dim: usize) -> Result<Vec<Face>, CaseError> {
        let slip = resolve(&self.slip, "walls.slip", dim)?;
        let faces = self.faces(dim)?;
        for (f, name) in slip.iter().zip(&self.slip) {
            if !faces.contains(f) {
                return Err(CaseError::Invalid {
                    key: "walls.slip".into(),
                    msg: format!(
                        "face \"{name}\" has no wall; add it to walls.faces or remove it from walls.slip"
                    ),
                });
            }
        }
        Ok(slip)
    }

    pub fn validate(&self, dim: usize) -> Result<(), CaseError> {
        self.faces(dim)?;
        self.slip_faces(dim)?;
        Ok(())
    }
}

/// The faces of `list` (`key`), each on an axis of the case and listed once.
fn resolve(list: &[FaceName], key: &str, dim: usize) -> Result<Vec<Face>, CaseError> {
    let mut out: Vec<Face> = Vec::new();
    for f in list {
        let face = f.face();
        if face.axis >= dim {
            let valid: Vec<String> = axis_names(dim)
                .iter()
                .flat_map(|n| [format!("\"-{n}\""), format!("\"+{n}\"")])
                .collect();
            return Err(CaseError::Invalid {
                key: key.into(),
                msg: format!(
                    "unknown face \"{f}\" for a {dim}D case; valid faces are {}",
                    valid.join(", ")
                ),
            });
        }
        if out.contains(&face) {
            return Err(CaseError::Invalid {
                key: key.into(),
                msg: format!("face \"{f}\" is listed twice"),
            });
        }
        out.push(face);
    }
    Ok(out)
}
