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
    /// The memory one rank may use [GiB]; unset, the node's available memory over its
    /// ranks. A case whose estimate exceeds it is refused before anything is built.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub memory_per_rank: Option<f64>,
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
            memory_per_rank: None,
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
        if let Some(g) = self.memory_per_rank {
            if !(g > 0.0 && g.is_finite()) {
                return Err(CaseError::Invalid {
                    key: "parallel.memory_per_rank".into(),
                    msg: format!("must be a memory > 0 in GiB, got {g}"),
                });
            }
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
