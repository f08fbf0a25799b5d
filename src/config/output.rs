//! `[output]`: where and how often the run writes (output.rs, checkpoint.rs).

use serde::{Deserialize, Serialize};

use crate::error::CaseError;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputCfg {
    /// Output directory; `--out` overrides it. Default "out/<name>".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    /// Simulated seconds between snapshots; 0 writes only the first and last.
    #[serde(default = "default_interval")]
    pub interval: f64,
    /// Wall-clock seconds between progress lines.
    #[serde(default = "default_progress_interval")]
    pub progress_interval: f64,
    /// Simulated seconds between checkpoints (`checkpoints/ckpt_<step>.h5`, the newest two
    /// kept, one more at the end of the run); 0: none. `mpsflow run --restart FILE`.
    #[serde(default)]
    pub checkpoint_interval: f64,
}

fn default_interval() -> f64 {
    0.01
}
fn default_progress_interval() -> f64 {
    2.0
}

impl Default for OutputCfg {
    fn default() -> Self {
        OutputCfg {
            dir: None,
            interval: default_interval(),
            progress_interval: default_progress_interval(),
            checkpoint_interval: 0.0,
        }
    }
}

impl OutputCfg {
    pub fn validate(&self) -> Result<(), CaseError> {
        let check = |key: &str, x: f64, what: &str| {
            if x >= 0.0 && x.is_finite() {
                Ok(())
            } else {
                Err(CaseError::Invalid {
                    key: format!("output.{key}"),
                    msg: format!("must be >= 0 s{what}, got {x}"),
                })
            }
        };
        check("interval", self.interval, "")?;
        check(
            "checkpoint_interval",
            self.checkpoint_interval,
            " (0: no checkpoints)",
        )?;
        check("progress_interval", self.progress_interval, "")
    }
}
