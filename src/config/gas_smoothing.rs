//! `[gas_smoothing]`: the gas particles' velocities relaxed toward their neighbourhood after
//! the correction (gas_smoothing.rs, docs/method.md "Gas smoothing").

use serde::{Deserialize, Serialize};

use super::Case;
use crate::error::CaseError;

choice! {
    /// `gas_smoothing.model`.
    #[derive(Default)]
    pub enum GasSmoothingModel {
        /// No smoothing: the gas keeps the velocity of the correction.
        #[default]
        Off = "off",
        /// Each gas particle's velocity moves toward the weighted mean velocity of its
        /// fluid neighbours by `coefficient` of the difference (XSPH-like).
        Xsph = "xsph",
    }
}

/// The gas particles' velocity smoothing (gas_smoothing.rs).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GasSmoothingCfg {
    /// "off" (the default) | "xsph".
    #[serde(default)]
    pub model: GasSmoothingModel,
    /// The share eps of the difference to the neighbourhood's mean velocity taken per step,
    /// in (0, 1].
    #[serde(default = "default_coefficient")]
    pub coefficient: f64,
    /// The time step [s] at which `coefficient` holds: at step dt the share is
    /// eps min(dt / gas_smoothing.dt, 1), a relaxation at the rate eps / gas_smoothing.dt per
    /// unit of simulated time whatever the step. Unset: eps at every step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
}

fn default_coefficient() -> f64 {
    0.1
}

impl Default for GasSmoothingCfg {
    fn default() -> Self {
        GasSmoothingCfg {
            model: GasSmoothingModel::Off,
            coefficient: default_coefficient(),
            dt: None,
        }
    }
}

impl GasSmoothingCfg {
    /// True when the model is on.
    pub fn on(&self) -> bool {
        self.model != GasSmoothingModel::Off
    }

    /// The share taken at time step dt (`dt`).
    pub fn coefficient_at(&self, dt: f64) -> f64 {
        match self.dt {
            Some(t) => self.coefficient * (dt / t).min(1.0),
            None => self.coefficient,
        }
    }
}

/// The coefficient lies in (0, 1], its step `dt` is positive; the model needs a gas of
/// particles to smooth.
pub fn validate(case: &Case) -> Result<(), CaseError> {
    let cfg = &case.gas_smoothing;
    let inv = |key: &str, msg: String| CaseError::Invalid {
        key: format!("gas_smoothing.{key}"),
        msg,
    };
    let eps = cfg.coefficient;
    if !(eps > 0.0 && eps <= 1.0) {
        return Err(inv(
            "coefficient",
            format!(
                "must lie in (0, 1] (the share of the difference to the neighbourhood's mean \
                 velocity taken per step; 0.1 is the measured choice), got {eps}"
            ),
        ));
    }
    if let Some(t) = cfg.dt {
        if !(t > 0.0 && t.is_finite()) {
            return Err(inv(
                "dt",
                format!("must be a time step > 0 in s (where `coefficient` holds), got {t}"),
            ));
        }
    }
    if cfg.on() && !case.fluids.iter().any(|f| f.is_gas()) {
        return Err(inv(
            "model",
            format!(
                "\"{}\" smooths the velocities of a gas of particles, and the case has none \
                 (no [[fluid]] with gas = true): leave gas_smoothing out",
                cfg.model
            ),
        ));
    }
    Ok(())
}
