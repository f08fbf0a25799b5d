//! `[time]`: the end of the run and the limits of the adaptive time step (timestep.rs).

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeCfg {
    /// End time [s].
    pub end: f64,
    /// Upper bound of the time step [s]; none: the limits below alone choose the step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_max: Option<f64>,
    /// Courant number: u_max dt / d_p <= cfl.
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Viscous diffusion number: nu dt / d_p^2 <= viscous.
    #[serde(default = "default_viscous")]
    pub viscous: f64,
    /// Body-force number: dt <= body_force * sqrt(d_p / |g|).
    #[serde(default = "default_body_force")]
    pub body_force: f64,
    /// Capillary number: dt <= capillary * sqrt(rho_light d_p^3 / (2 pi sigma)) over every
    /// pair of fluids with a tension (rho_light the lighter one's density; timestep.rs).
    #[serde(default = "default_capillary")]
    pub capillary: f64,
    /// Acceleration number: dt <= acceleration * sqrt(d_p / a_max), a_max the largest
    /// velocity change per unit time of the last pressure correction; default none (off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<f64>,
    /// A time step below this stops the run as unstable [s]; default 1e-4 times dt_max, or
    /// without dt_max 1e-4 times the step the limits give at rest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_min: Option<f64>,
    /// Stop after this many steps even before `end` (benchmarks, equivalence tests).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// A fluid particle faster than this stops the run as blown up [m/s]; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_speed: Option<f64>,
}

fn default_cfl() -> f64 {
    0.2
}
fn default_viscous() -> f64 {
    0.2
}
fn default_body_force() -> f64 {
    0.25
}
fn default_capillary() -> f64 {
    1.5
}

impl TimeCfg {
    /// The upper bound of the time step [s] (infinite where `dt_max` is unset).
    pub fn dt_max(&self) -> f64 {
        self.dt_max.unwrap_or(f64::INFINITY)
    }

    /// The time step below which the run stops as unstable [s] (`dt_min`, default 1e-4
    /// times dt_max, or without dt_max 1e-4 times `rest_dt`, the step the limits give at
    /// rest).
    pub fn dt_min(&self, rest_dt: f64) -> f64 {
        self.dt_min.unwrap_or(1e-4 * self.dt_max.unwrap_or(rest_dt))
    }

    pub fn validate(&self) -> Result<(), CaseError> {
        let inv = |key: &str, msg: String| CaseError::Invalid {
            key: format!("time.{key}"),
            msg,
        };
        let pos = |key: &str, x: f64| -> Result<(), CaseError> {
            if x > 0.0 && x.is_finite() {
                Ok(())
            } else {
                Err(inv(key, format!("must be positive, got {x}")))
            }
        };
        pos("end", self.end)?;
        if let Some(m) = self.dt_max {
            pos("dt_max", m)?;
        }
        pos("cfl", self.cfl)?;
        pos("viscous", self.viscous)?;
        pos("body_force", self.body_force)?;
        pos("capillary", self.capillary)?;
        if let Some(a) = self.acceleration {
            pos("acceleration", a)?;
        }
        if self.cfl > 1.0 {
            return Err(inv(
                "cfl",
                format!("must be <= 1 (0.1-0.2 is usual), got {}", self.cfl),
            ));
        }
        if let Some(m) = self.dt_min {
            pos("dt_min", m)?;
            if m > self.dt_max() {
                return Err(inv(
                    "dt_min",
                    format!("{m} is larger than time.dt_max {}", self.dt_max()),
                ));
            }
        }
        if let Some(v) = self.max_speed {
            pos("max_speed", v)?;
        }
        Ok(())
    }
}
