//! `[parallel]`: the load balance between MPI ranks (decomp.rs).

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParallelCfg {
    /// Slabs are re-cut when the load imbalance max/mean over ranks exceeds this.
    #[serde(default = "default_rebalance_threshold")]
    pub rebalance_threshold: f64,
    /// Steps between checks of the load imbalance.
    #[serde(default = "default_rebalance_interval")]
    pub rebalance_interval: u64,
}

fn default_rebalance_threshold() -> f64 {
    1.10
}
fn default_rebalance_interval() -> u64 {
    20
}

impl Default for ParallelCfg {
    fn default() -> Self {
        ParallelCfg {
            rebalance_threshold: default_rebalance_threshold(),
            rebalance_interval: default_rebalance_interval(),
        }
    }
}

impl ParallelCfg {
    pub fn validate(&self) -> Result<(), CaseError> {
        let t = self.rebalance_threshold;
        if !(t >= 1.0 && t.is_finite()) {
            return Err(CaseError::Invalid {
                key: "parallel.rebalance_threshold".into(),
                msg: format!("must be a finite ratio max/mean >= 1, got {t}"),
            });
        }
        if self.rebalance_interval == 0 {
            return Err(CaseError::Invalid {
                key: "parallel.rebalance_interval".into(),
                msg: "must be at least 1 step".to_string(),
            });
        }
        Ok(())
    }
}
