//! The pressure step: the PPE system, its solution, the CG's work, the preconditioner, the
//! coarse boxes, the per-phase wall classes and the handling of a pure-Neumann system.

use crate::pressure::cg::CgWork;
use crate::pressure::ppe::{PerPhase, PpeSystem};
use crate::pressure::{self, GradientScheme, LaplacianScheme, Preconditioner, SourceScheme};

/// Everything the pressure solve keeps between steps.
pub(crate) struct PressureStep {
    /// Per-phase wall rows (`walls.pair_density = "per_phase"`).
    pub(crate) per_phase: Option<PerPhase>,
    /// This step's PPE had no Dirichlet row (see `project_rhs`): its global row count.
    pub(crate) ppe_pure_neumann: Option<u64>,
    /// The free-surface judgement is on (`pressure.free_surface`).
    pub(crate) free_surface: bool,
    pub(crate) ppe: PpeSystem,
    pub(crate) cg_ws: CgWork,
    pub(crate) x: Vec<f64>,
    pub(crate) grad: GradientScheme,
    pub(crate) source: SourceScheme,
    /// The PPE's Laplacian and its constant C [1/m^2].
    pub(crate) laplacian: LaplacianScheme,
    pub(crate) c_ppe: f64,
    pub(crate) precond: Preconditioner,
    /// The unknowns' boxes of the global coarse space (`two_level_additive` only) and the
    /// side of the finest boxes [m].
    pub(crate) boxes: pressure::Boxes,
    pub(crate) box_side: f64,
}
