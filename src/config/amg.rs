//! `[pressure.amg]`: the settings of hypre's BoomerAMG, the preconditioner
//! `pressure.preconditioner = "boomeramg"` (pressure/boomeramg.rs). Read by no other
//! preconditioner.

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

choice! {
    /// BoomerAMG's coarsening (`pressure.amg.coarsening`).
    #[derive(Default)]
    pub enum AmgCoarsening {
        /// HMIS (hypre's coarsen type 10): one pass of Ruge-Stueben, then PMIS.
        #[default]
        Hmis = "hmis",
        /// PMIS (coarsen type 8): parallel maximal independent sets.
        Pmis = "pmis",
    }
}

choice! {
    /// BoomerAMG's smoother on every level but the coarsest (`pressure.amg.smoother`).
    /// Each makes a symmetric V-cycle, as CG needs of its preconditioner.
    #[derive(Default)]
    pub enum AmgSmoother {
        /// l1-scaled hybrid Gauss-Seidel, forward on the way down and backward on the way
        /// up (hypre's relax types 13 and 14): one pass over the matrix per sweep.
        #[default]
        L1GaussSeidel = "l1_gauss_seidel",
        /// l1-scaled hybrid symmetric Gauss-Seidel both ways (relax type 8): a forward and
        /// a backward pass per sweep.
        SymmetricGaussSeidel = "symmetric_gauss_seidel",
        /// l1-scaled Jacobi (relax type 18): its result does not depend on the threads.
        L1Jacobi = "l1_jacobi",
        /// Chebyshev polynomial (relax type 16).
        Chebyshev = "chebyshev",
    }
}

choice! {
    /// The Krylov method around BoomerAMG (`pressure.amg.krylov`).
    #[derive(Default)]
    pub enum AmgKrylov {
        /// mpsflow's CG (its stopping rule, its dot products, reproducible or not), one
        /// V-cycle per iteration; the hierarchy may be built on the filtered matrix.
        #[default]
        Mpsflow = "mpsflow",
        /// hypre's PCG (ParCSR, two-norm relative residual) on hypre's copy of the matrix:
        /// that copy is the solver's operator, so it needs `filter = 0`.
        Hypre = "hypre",
    }
}

impl AmgSmoother {
    /// hypre's relax types on the way down and on the way up.
    pub fn hypre_relax_types(self) -> (i32, i32) {
        match self {
            AmgSmoother::L1GaussSeidel => (13, 14),
            AmgSmoother::SymmetricGaussSeidel => (8, 8),
            AmgSmoother::L1Jacobi => (18, 18),
            AmgSmoother::Chebyshev => (16, 16),
        }
    }
}

impl AmgCoarsening {
    /// hypre's coarsen type.
    pub fn hypre_coarsen_type(self) -> i32 {
        match self {
            AmgCoarsening::Hmis => 10,
            AmgCoarsening::Pmis => 8,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmgCfg {
    /// Strength threshold of the coarsening: 0.25 in 2D and 0.5 in 3D where unset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strong_threshold: Option<f64>,
    #[serde(default)]
    pub coarsening: AmgCoarsening,
    /// Levels coarsened aggressively (hypre's AggNumLevels), from the finest.
    #[serde(default = "default_aggressive_levels")]
    pub aggressive_levels: u32,
    /// Most entries per row of the ext+i interpolation (hypre's PMaxElmts).
    #[serde(default = "default_interp_max_elements")]
    pub interp_max_elements: u32,
    #[serde(default)]
    pub smoother: AmgSmoother,
    /// Sweeps of the smoother before and after each coarse correction.
    #[serde(default = "default_sweeps")]
    pub sweeps: u32,
    /// The hierarchy is kept from step to step while the rows stay the same particles, and
    /// rebuilt when the CG iterations exceed this factor times those of the solve that
    /// followed its setup (or when the rows change).
    #[serde(default = "default_rebuild_growth")]
    pub rebuild_growth: f64,
    /// Off-diagonal entries below filter x min(a_ii, a_jj) (but never a row's largest) are
    /// moved onto the diagonal of the matrix BoomerAMG builds its hierarchy on and smooths
    /// with; CG still solves the whole matrix. 0 keeps every entry. In 3D the nearest
    /// neighbours' entries are about 0.05 of the diagonal: at 0.05 and above the hierarchy
    /// falls apart.
    #[serde(default = "default_filter")]
    pub filter: f64,
    #[serde(default)]
    pub krylov: AmgKrylov,
    /// hypre's own report on stdout: 0 none, 1 each setup's levels and complexities.
    #[serde(default)]
    pub print_level: u32,
}

fn default_aggressive_levels() -> u32 {
    1
}
fn default_interp_max_elements() -> u32 {
    // 5, not 4: the tank's iterations grow +14% from 1e5 to 2e6 particles, not +26%, at
    // the same cost (docs/performance.md, "Preconditioners and size").
    5
}
fn default_sweeps() -> u32 {
    1
}
fn default_filter() -> f64 {
    0.02
}
fn default_rebuild_growth() -> f64 {
    1.5
}

impl Default for AmgCfg {
    fn default() -> Self {
        AmgCfg {
            strong_threshold: None,
            coarsening: AmgCoarsening::default(),
            aggressive_levels: default_aggressive_levels(),
            interp_max_elements: default_interp_max_elements(),
            smoother: AmgSmoother::default(),
            sweeps: default_sweeps(),
            rebuild_growth: default_rebuild_growth(),
            print_level: 0,
            filter: default_filter(),
            krylov: AmgKrylov::default(),
        }
    }
}

impl AmgCfg {
    /// The strength threshold in `dim` dimensions.
    pub fn strong_threshold(&self, dim: usize) -> f64 {
        self.strong_threshold
            .unwrap_or(if dim == 2 { 0.25 } else { 0.5 })
    }

    pub fn validate(&self) -> Result<(), CaseError> {
        let inv = |key: &str, msg: String| CaseError::Invalid {
            key: format!("pressure.amg.{key}"),
            msg,
        };
        if let Some(t) = self.strong_threshold {
            if !(t > 0.0 && t < 1.0) {
                return Err(inv(
                    "strong_threshold",
                    format!("must lie in (0, 1), got {t}"),
                ));
            }
        }
        if self.aggressive_levels > 10 {
            return Err(inv(
                "aggressive_levels",
                format!("must be at most 10, got {}", self.aggressive_levels),
            ));
        }
        if !(1..=20).contains(&self.interp_max_elements) {
            return Err(inv(
                "interp_max_elements",
                format!("must lie in 1..=20, got {}", self.interp_max_elements),
            ));
        }
        if !(1..=10).contains(&self.sweeps) {
            return Err(inv(
                "sweeps",
                format!("must lie in 1..=10, got {}", self.sweeps),
            ));
        }
        if !(0.0..0.2).contains(&self.filter) {
            return Err(inv(
                "filter",
                format!(
                    "must lie in [0, 0.2), got {} (the nearest neighbours' entries are about \
                     0.05 of the diagonal in 3D, 0.13 in 2D)",
                    self.filter
                ),
            ));
        }
        if self.krylov == AmgKrylov::Hypre && self.filter != 0.0 {
            return Err(inv(
                "krylov",
                format!(
                    "= \"hypre\" iterates on hypre's copy of the matrix, which the filter ({}) \
                     changes: set pressure.amg.filter = 0 with it",
                    self.filter
                ),
            ));
        }
        if self.print_level > 1 {
            return Err(inv(
                "print_level",
                format!("must be 0 or 1, got {}", self.print_level),
            ));
        }
        if !(self.rebuild_growth >= 1.0 && self.rebuild_growth.is_finite()) {
            return Err(inv(
                "rebuild_growth",
                format!(
                    "must be a factor >= 1 (1: rebuild at every step), got {}",
                    self.rebuild_growth
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// hypre's PCG iterates on hypre's copy of the matrix: refused with a filter, which
    /// changes that copy; accepted without.
    #[test]
    fn hypre_krylov_needs_an_unfiltered_matrix() {
        let mut c = AmgCfg {
            krylov: AmgKrylov::Hypre,
            ..AmgCfg::default()
        };
        let e = c.validate().unwrap_err().to_string();
        assert!(
            e.contains("pressure.amg.krylov") && e.contains("filter = 0"),
            "{e}"
        );
        c.filter = 0.0;
        assert!(c.validate().is_ok());
        assert!(AmgCfg::default().validate().is_ok());
    }
}
