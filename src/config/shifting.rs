//! `[shifting]`: particle shifting after the correction (shifting.rs).

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

choice! {
    /// `shifting.model`.
    #[derive(Default)]
    pub enum ShiftingModel {
        /// No shifting.
        #[default]
        Off = "off",
        /// Fickian shifting down the number-density gradient, tangential only at interfaces
        /// between fluids.
        Lind = "lind",
    }
}

choice! {
    /// How a shifted particle's velocity follows its shift (`shifting.velocity`).
    #[derive(Default)]
    pub enum ShiftVelocity {
        /// The particle keeps its velocity: the velocity field moves with the shift.
        #[default]
        Carry = "carry",
        /// First-order Taylor correction to the new position (`Shifting::velocity_change`).
        Taylor = "taylor",
    }
}

/// Particle shifting after the correction (shifting.rs).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftingCfg {
    /// "off" (the default) | "lind" (Fickian shifting down the number-density gradient,
    /// tangential only at interfaces between fluids).
    #[serde(default)]
    pub model: ShiftingModel,
    /// Dimensionless strength A: dr_i = -A d_p^2 grad(n)_i / n0 per step.
    #[serde(default = "default_coefficient")]
    pub coefficient: f64,
    /// The time step [s] at which `coefficient` holds: at step dt the strength is
    /// A min(dt / shifting.dt, 1), so that the shift per unit of simulated time does not grow
    /// as the step shrinks. Unset: A at every step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// How a shifted particle's velocity follows its shift: "carry" (the default), kept as it
    /// was (the velocity field moves with the shift); "taylor", corrected to its new position
    /// by the velocity gradient, du = grad(u) dr.
    #[serde(default)]
    pub velocity: ShiftVelocity,
}

fn default_coefficient() -> f64 {
    0.05
}

impl Default for ShiftingCfg {
    fn default() -> Self {
        ShiftingCfg {
            model: ShiftingModel::default(),
            coefficient: default_coefficient(),
            dt: None,
            velocity: ShiftVelocity::default(),
        }
    }
}

impl ShiftingCfg {
    /// The strength at time step dt (`dt`).
    pub fn coefficient_at(&self, dt: f64) -> f64 {
        match self.dt {
            Some(t) => self.coefficient * (dt / t).min(1.0),
            None => self.coefficient,
        }
    }

    pub fn validate(&self) -> Result<(), CaseError> {
        if !(self.coefficient >= 0.0 && self.coefficient <= 1.0) {
            return Err(CaseError::Invalid {
                key: "shifting.coefficient".into(),
                msg: format!("must lie in [0, 1], got {}", self.coefficient),
            });
        }
        if let Some(v) = self.dt {
            if !(v > 0.0 && v.is_finite()) {
                return Err(CaseError::Invalid {
                    key: "shifting.dt".into(),
                    msg: format!("must be a time step > 0 in s, got {v}"),
                });
            }
        }
        Ok(())
    }
}
