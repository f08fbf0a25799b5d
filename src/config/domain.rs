//! `[domain]`: the box the particles live in, and its periodic axes.

use serde::{Deserialize, Serialize};

use super::check_vec;
use crate::error::CaseError;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    #[serde(default)]
    pub periodic: Vec<bool>,
}

impl Domain {
    /// True for each periodic axis of a `dim`-dimensional case.
    pub fn periodic_axes(&self, dim: usize) -> Vec<bool> {
        (0..dim)
            .map(|k| self.periodic.get(k).copied().unwrap_or(false))
            .collect()
    }

    /// The corners and the periodic flags of a `dim`-dimensional case.
    pub fn validate(&self, dim: usize) -> Result<(), CaseError> {
        check_vec("domain.lo", &self.lo, dim)?;
        check_vec("domain.hi", &self.hi, dim)?;
        if (0..dim).any(|k| self.lo[k] >= self.hi[k]) {
            return Err(CaseError::Invalid {
                key: "domain".into(),
                msg: format!(
                    "needs lo < hi on every axis, got lo {:?}, hi {:?}",
                    self.lo, self.hi
                ),
            });
        }
        if !self.periodic.is_empty() && self.periodic.len() != dim {
            return Err(CaseError::Invalid {
                key: "domain.periodic".into(),
                msg: format!("needs {dim} booleans, got {}", self.periodic.len()),
            });
        }
        Ok(())
    }
}
