//! `[pressure]`: the pressure Poisson equation, its solver and the free-surface judgement
//! (`pressure/`).

use serde::{Deserialize, Serialize};

use super::default_true;
use super::AmgCfg;
use crate::error::CaseError;

choice! {
    /// The preconditioner of the pressure CG (`pressure.preconditioner`, pressure/precond.rs).
    #[derive(Default)]
    pub enum Preconditioner {
        /// `boomeramg` from `AUTO_BOOMERAMG_PARTICLES` particles where the build has hypre,
        /// else `two_level_additive` (`PressureCfg::resolve_preconditioner`).
        #[default]
        Auto = "auto",
        /// z = D^-1 r.
        Jacobi = "jacobi",
        /// Block symmetric Gauss-Seidel.
        Ssor = "ssor",
        /// Jacobi smoothing around a coarse solve on aggregates.
        TwoLevel = "two_level",
        /// Jacobi plus the coarse solve on aggregates.
        TwoLevelAdditive = "two_level_additive",
        /// hypre's BoomerAMG, one V-cycle per iteration (`[pressure.amg]`).
        Boomeramg = "boomeramg",
    }
}

choice! {
    /// The pressure gradient (`pressure.gradient`, pressure/gradient.rs).
    #[derive(Default)]
    pub enum GradientScheme {
        /// Koshizuka & Oka, stabilising.
        #[default]
        Pmin = "pmin",
        /// p_i subtracted.
        Consistent = "consistent",
    }
}

choice! {
    /// Source term of the pressure Poisson equation (`pressure.source`).
    #[derive(Default)]
    pub enum SourceScheme {
        /// Tanaka & Masunaga (2010): (1 - gamma) div(u*) / dt - gamma / dt^2 (n* / n0 - 1).
        #[default]
        Mixed = "mixed",
        /// Koshizuka & Oka (1996) number density only, relaxed: -gamma / dt^2 (n* / n0 - 1).
        Pnd = "pnd",
    }
}

choice! {
    /// The PPE Laplacian (`pressure.laplacian`, pressure/laplacian.rs).
    #[derive(Default)]
    pub enum LaplacianScheme {
        /// Koshizuka & Oka.
        #[default]
        Standard = "standard",
        /// Khayyer & Gotoh 2010.
        HigherOrder = "higher_order",
    }
}

choice! {
    /// Whether free-surface (Dirichlet) particles are judged (`pressure.free_surface`).
    #[derive(Default)]
    pub enum FreeSurface {
        /// On, except in a closed domain with a gas fluid, which particles fill: there a few
        /// misjudged particles would pin the otherwise pure-Neumann PPE and blow the pressure
        /// up.
        #[default]
        Auto = "auto",
        On = "on",
        Off = "off",
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureCfg {
    /// Weight of the number-density term in the mixed source (Tanaka & Masunaga 2010).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// The time step [s] at which `gamma` holds: with it set, the weight at step dt is
    /// gamma (dt / gamma_dt)^2 (at most 1), so that the number-density term's pressure,
    /// gamma / dt^2 per unit density error, does not depend on dt; unset, gamma holds at
    /// every step (seed eq. 9 as written).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma_dt: Option<f64>,
    /// Relative residual |r| / |b| at which CG stops.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// CG iterations after which the run stops as not converged.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Quasi-compressibility alpha [1/Pa]: adds alpha p / dt^2 to the PPE diagonal.
    #[serde(default)]
    pub compressibility: f64,
    /// Free-surface judgement (seed eq. 11): fewer than surface_beta * N0 neighbours.
    #[serde(default = "default_surface_beta")]
    pub surface_beta: f64,
    /// ... or whose number density is below surface_density * n0 (0, the default, disables
    /// this test; 0.97 is the classic PND criterion of Koshizuka & Oka).
    #[serde(default)]
    pub surface_density: f64,
    /// "auto" (the default: "boomeramg" from AUTO_BOOMERAMG_PARTICLES particles, where the
    /// build has hypre, else "two_level_additive") | "two_level_additive" (Jacobi plus an
    /// exact global coarse solve; the same bits on any number of ranks) | "jacobi" | "ssor" |
    /// "two_level" (`pressure::precond`) | "boomeramg" (hypre's algebraic multigrid,
    /// `pressure::boomeramg`; in builds with hypre).
    #[serde(default)]
    pub preconditioner: Preconditioner,
    /// BoomerAMG's settings (`preconditioner = "boomeramg"` only).
    #[serde(default)]
    pub amg: AmgCfg,
    /// Pressure gradient: "pmin" (Koshizuka & Oka, stabilising) | "consistent" (p_i subtracted).
    #[serde(default)]
    pub gradient: GradientScheme,
    /// PPE source: "mixed" (Tanaka & Masunaga) | "pnd" (number density only, weight gamma).
    #[serde(default)]
    pub source: SourceScheme,
    /// PPE Laplacian: "standard" (Koshizuka & Oka) | "higher_order" (Khayyer & Gotoh 2010).
    #[serde(default)]
    pub laplacian: LaplacianScheme,
    /// Gradient-correction matrix (Khayyer & Gotoh 2011) on particles off the free surface.
    #[serde(default = "default_true")]
    pub gradient_correction: bool,
    /// With `gradient_correction`, also correct the free-surface (Dirichlet) particles
    /// themselves, whose neighbourhood is one-sided; default true in 2D, false in 3D
    /// (`Case::surface_correction`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_correction: Option<bool>,
    /// Set negative pressures to zero after the solve (single-phase free-surface practice).
    #[serde(default)]
    pub clamp_negative: bool,
    /// CG dot products as exact fixed-point sums: the same bits on any number of ranks.
    #[serde(default = "default_true")]
    pub reproducible: bool,
    /// Free-surface (Dirichlet) judgement: "auto" (on, except in a closed domain with a
    /// gas fluid, which particles fill: there a few misjudged particles would pin the
    /// otherwise pure-Neumann PPE and blow the pressure up) | "on" | "off".
    #[serde(default)]
    pub free_surface: FreeSurface,
}

fn default_gamma() -> f64 {
    0.01
}
fn default_tolerance() -> f64 {
    1e-8
}
fn default_max_iterations() -> usize {
    20_000
}
fn default_surface_beta() -> f64 {
    0.85
}

impl Default for PressureCfg {
    fn default() -> Self {
        PressureCfg {
            gamma: default_gamma(),
            gamma_dt: None,
            tolerance: default_tolerance(),
            max_iterations: default_max_iterations(),
            compressibility: 0.0,
            surface_beta: default_surface_beta(),
            surface_density: 0.0,
            preconditioner: Preconditioner::default(),
            amg: AmgCfg::default(),
            gradient: GradientScheme::default(),
            source: SourceScheme::default(),
            laplacian: LaplacianScheme::default(),
            clamp_negative: false,
            reproducible: default_true(),
            gradient_correction: default_true(),
            surface_correction: None,
            free_surface: FreeSurface::default(),
        }
    }
}

/// The particles from which `pressure.preconditioner = "auto"` takes BoomerAMG: the
/// crossover of its CG time with `two_level_additive`'s (docs/performance.md,
/// "Preconditioners and size": 0.96-1.04x at 1e5 particles, 0.75-0.97x at 5e5).
pub const AUTO_BOOMERAMG_PARTICLES: f64 = 3e5;

impl PressureCfg {
    /// Makes `auto` a preconditioner for a case of `particles` particles (all ranks
    /// together); returns why, for the report. Other choices stay as they are (None).
    pub fn resolve_preconditioner(&mut self, particles: f64) -> Option<String> {
        if self.preconditioner != Preconditioner::Auto {
            return None;
        }
        let (pc, why) = if particles < AUTO_BOOMERAMG_PARTICLES {
            (
                Preconditioner::TwoLevelAdditive,
                format!("below {AUTO_BOOMERAMG_PARTICLES:.0e} particles"),
            )
        } else if cfg!(hypre) {
            (
                Preconditioner::Boomeramg,
                format!("{AUTO_BOOMERAMG_PARTICLES:.0e} particles or more"),
            )
        } else {
            (
                Preconditioner::TwoLevelAdditive,
                format!(
                    "{AUTO_BOOMERAMG_PARTICLES:.0e} particles or more, but this build has no \
                     BoomerAMG (no hypre at build time: run scripts/setup and rebuild)"
                ),
            )
        };
        self.preconditioner = pc;
        Some(format!("auto, {particles:.3e} particles: {why}"))
    }

    /// The number-density weight gamma at time step dt (`gamma_dt`).
    pub fn gamma_at(&self, dt: f64) -> f64 {
        match self.gamma_dt {
            Some(t) => (self.gamma * (dt / t) * (dt / t)).min(1.0),
            None => self.gamma,
        }
    }

    /// Whether the free-surface particles take the gradient correction
    /// (`surface_correction`): as given, else in 2D only. Measured (docs/validation/README.md): in
    /// 2D it holds the top row of a tank at rest where it belongs; in 3D the corrected top
    /// layer of the tank slowly trades places with the second and the dam-break front runs
    /// further ahead.
    pub fn surface_correction(&self, dim: usize) -> bool {
        self.surface_correction.unwrap_or(dim == 2)
    }

    pub fn validate(&self) -> Result<(), CaseError> {
        let inv = |key: &str, msg: String| CaseError::Invalid {
            key: format!("pressure.{key}"),
            msg,
        };
        if !(0.0..=1.0).contains(&self.gamma) {
            return Err(inv(
                "gamma",
                format!("must lie in [0, 1], got {}", self.gamma),
            ));
        }
        if let Some(v) = self.gamma_dt {
            if !(v > 0.0 && v.is_finite()) {
                return Err(inv(
                    "gamma_dt",
                    format!("must be a time step > 0 in s, got {v}"),
                ));
            }
        }
        if !(self.tolerance > 0.0 && self.tolerance < 1.0) {
            return Err(inv(
                "tolerance",
                format!("must lie in (0, 1), got {}", self.tolerance),
            ));
        }
        if self.max_iterations == 0 {
            return Err(inv("max_iterations", "must be at least 1".into()));
        }
        if !(self.compressibility >= 0.0 && self.compressibility.is_finite()) {
            return Err(inv(
                "compressibility",
                format!("must be >= 0 in 1/Pa, got {}", self.compressibility),
            ));
        }
        let beta = self.surface_beta;
        if !(beta > 0.0 && beta < 1.0) {
            return Err(inv(
                "surface_beta",
                format!("must lie in (0, 1), got {beta}"),
            ));
        }
        if !(0.0..1.0).contains(&self.surface_density) {
            return Err(inv(
                "surface_density",
                format!("must lie in [0, 1), got {}", self.surface_density),
            ));
        }
        if self.preconditioner == Preconditioner::Boomeramg && !cfg!(hypre) {
            return Err(inv(
                "preconditioner",
                "is \"boomeramg\", but this build of mpsflow has no BoomerAMG: it was built \
                 without hypre (hypre's headers were not found, or the `boomeramg` feature \
                 was off). Install hypre (scripts/setup installs libhypre64m-dev) and \
                 rebuild with the default features, or choose \"two_level_additive\""
                    .into(),
            ));
        }
        self.amg.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `auto` takes two_level_additive below the crossover and BoomerAMG from it on (where
    /// the build has hypre); an explicit choice is never changed.
    #[test]
    fn auto_picks_the_preconditioner_by_the_particle_count() {
        let mut small = PressureCfg::default();
        let why = small.resolve_preconditioner(AUTO_BOOMERAMG_PARTICLES - 1.0);
        assert_eq!(small.preconditioner, Preconditioner::TwoLevelAdditive);
        assert!(why.is_some_and(|w| w.contains("below 3e5")));
        let mut large = PressureCfg::default();
        let why = large.resolve_preconditioner(2e6).unwrap_or_default();
        if cfg!(hypre) {
            assert_eq!(large.preconditioner, Preconditioner::Boomeramg, "{why}");
        } else {
            assert_eq!(large.preconditioner, Preconditioner::TwoLevelAdditive);
            assert!(why.contains("no BoomerAMG"), "{why}");
        }
        let mut fixed = PressureCfg {
            preconditioner: Preconditioner::Jacobi,
            ..PressureCfg::default()
        };
        assert!(fixed.resolve_preconditioner(2e6).is_none());
        assert_eq!(fixed.preconditioner, Preconditioner::Jacobi);
    }
}
