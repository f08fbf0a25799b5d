//! `[collision]`: the collision of approaching particle pairs (collision.rs).

use serde::{Deserialize, Serialize};

use super::default_true;
use crate::error::CaseError;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionCfg {
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// Pairs closer than distance * d_p that approach each other collide.
    #[serde(default = "default_distance")]
    pub distance: f64,
    /// Coefficient of restitution of the normal relative velocity.
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    /// Pairs closer than overlap * d_p, approaching or not, are moved apart to that
    /// distance (0: off).
    #[serde(default = "default_overlap")]
    pub overlap: f64,
}

fn default_distance() -> f64 {
    0.8
}
fn default_overlap() -> f64 {
    0.5
}
fn default_restitution() -> f64 {
    0.2
}

impl Default for CollisionCfg {
    fn default() -> Self {
        CollisionCfg {
            enabled: default_true(),
            distance: default_distance(),
            restitution: default_restitution(),
            overlap: default_overlap(),
        }
    }
}

impl CollisionCfg {
    pub fn validate(&self) -> Result<(), CaseError> {
        if !(self.distance > 0.0 && self.distance < 1.0) {
            return Err(CaseError::Invalid {
                key: "collision.distance".into(),
                msg: format!(
                    "must lie in (0, 1) (fraction of the spacing), got {}",
                    self.distance
                ),
            });
        }
        if !(self.overlap >= 0.0 && self.overlap <= self.distance) {
            return Err(CaseError::Invalid {
                key: "collision.overlap".into(),
                msg: format!(
                    "must lie in [0, collision.distance = {}] (fraction of the spacing; 0 turns \
                     the push off), got {}",
                    self.distance, self.overlap
                ),
            });
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(CaseError::Invalid {
                key: "collision.restitution".into(),
                msg: format!("must lie in [0, 1], got {}", self.restitution),
            });
        }
        Ok(())
    }
}
