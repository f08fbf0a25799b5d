//! Checkpoints: reading one back for `mpsflow run CASE --restart FILE`.
//!
//! A checkpoint (written by `Output::write_checkpoint`) is a snapshot, in particle-id order
//! and independent of the number of ranks that wrote it, plus what the next step needs to
//! continue exactly as the uninterrupted run would:
//! - `search_position`: the positions at which the neighbour list and ghost layer in use were
//!   built (the predicted positions of the last step; the next predictor reads neighbours
//!   through that list);
//! - attributes `time`, `step`, `next_output` (time of the next snapshot), `next_checkpoint`,
//!   `snapshots` (snapshots written so far, the next one's index), `acceleration_max` (the
//!   last correction's largest acceleration, for the `time.acceleration` limit of the next
//!   step; 0 where a checkpoint of an older build lacks it), `film_formed_<k>` (when film k
//!   of the case formed, NaN before; film.rs);
//! - `area0` (seed eq. 16's A0 per fluid pair) and `case_toml` (the case as run).
//!
//! Each rank reads one contiguous share of the rows (`share_of`: 1/size of the file) and
//! answers the other ranks' requests for the ids in its share (`Simulation::restore`): the
//! file is read once in all, and no rank holds more than its share.

use std::path::{Path, PathBuf};

use crate::error::SimError;

/// The header of a checkpoint file.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub path: PathBuf,
    pub dim: usize,
    pub total: usize,
    pub time: f64,
    pub step: u64,
    pub next_output: f64,
    pub next_checkpoint: f64,
    pub acceleration_max: f64,
    /// The part of `acceleration_max` over gas particles (absent from older checkpoints).
    pub acceleration_max_gas: Option<f64>,
    /// When each film of the case formed (NaN: not yet).
    pub film_formed: Vec<f64>,
    pub snapshots: u64,
    pub area0: Vec<u64>,
    pub case_toml: String,
}

/// A range of rows: ids and, per row, position, velocity, pressure, search position.
pub struct Rows {
    pub id: Vec<u64>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub pressure: Vec<f64>,
    pub search_position: Vec<f64>,
    pub fluid: Vec<i32>,
    pub kind: Vec<u8>,
}

fn err(path: &Path, msg: impl std::fmt::Display) -> SimError {
    SimError::Restart {
        path: path.display().to_string(),
        msg: msg.to_string(),
    }
}

/// The newest complete checkpoint of the run in `dir` (`mpsflow run --resume DIR`): the
/// `checkpoints/ckpt_<step>.h5` with the highest step (a `.tmp` left by an interrupted write
/// is not one).
pub fn newest_in(dir: &Path) -> Result<PathBuf, SimError> {
    if !dir.is_dir() {
        return Err(err(dir, "no such directory"));
    }
    let cdir = dir.join("checkpoints");
    let none = || {
        err(
            dir,
            "it has no complete checkpoint (checkpoints/ckpt_*.h5): only a run with output.checkpoint_interval > 0 can be resumed",
        )
    };
    let entries = std::fs::read_dir(&cdir).map_err(|_| none())?;
    let mut best: Option<(u64, PathBuf)> = None;
    for e in entries.flatten() {
        let path = e.path();
        let step = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("ckpt_"))
            .and_then(|n| n.strip_suffix(".h5"))
            .and_then(|n| n.parse::<u64>().ok());
        if let Some(step) = step {
            if best.as_ref().is_none_or(|(b, _)| step > *b) {
                best = Some((step, path));
            }
        }
    }
    best.map(|(_, p)| p).ok_or_else(none)
}

impl Checkpoint {
    /// A restart error about this checkpoint.
    pub fn error(&self, msg: impl std::fmt::Display) -> SimError {
        err(&self.path, msg)
    }

    /// Opens a checkpoint and reads its header; a file that is not a complete checkpoint
    /// (a snapshot, a truncated or foreign file) is an error that says so.
    pub fn open(path: &Path) -> Result<Checkpoint, SimError> {
        let f = hdf5::File::open(path).map_err(|e| {
            err(
                path,
                format!("not a readable HDF5 file ({e}); a checkpoint whose write was interrupted is left as ckpt_*.h5.tmp, so restart from the newest complete ckpt_*.h5"),
            )
        })?;
        let missing = |what: &str| {
            err(
                path,
                format!("it has no {what}: not a checkpoint (snapshots cannot be restarted from; set output.checkpoint_interval)"),
            )
        };
        let attr_f64 = |name: &str| -> Result<f64, SimError> {
            f.attr(name)
                .and_then(|a| a.read_scalar::<f64>())
                .map_err(|_| missing(&format!("attribute `{name}`")))
        };
        let attr_u64 = |name: &str| -> Result<u64, SimError> {
            f.attr(name)
                .and_then(|a| a.read_scalar::<u64>())
                .map_err(|_| missing(&format!("attribute `{name}`")))
        };
        let time = attr_f64("time")?;
        let step = attr_u64("step")?;
        let next_output = attr_f64("next_output")?;
        let next_checkpoint = attr_f64("next_checkpoint")?;
        let acceleration_max = attr_f64("acceleration_max").unwrap_or(0.0);
        let acceleration_max_gas = attr_f64("acceleration_max_gas").ok();
        let snapshots = attr_u64("snapshots")?;
        let film_formed: Vec<f64> = (0..)
            .map_while(|k| attr_f64(&format!("film_formed_{k}")).ok())
            .collect();
        let pos = f
            .dataset("search_position")
            .map_err(|_| missing("dataset `search_position`"))?;
        let shape = pos.shape();
        if shape.len() != 2 {
            return Err(err(path, "`search_position` is not a 2D dataset"));
        }
        for name in ["position", "velocity", "pressure", "id"] {
            let ds = f
                .dataset(name)
                .map_err(|_| missing(&format!("dataset `{name}`")))?;
            if ds.shape().first() != Some(&shape[0]) {
                return Err(err(
                    path,
                    format!("`{name}` has a different number of rows"),
                ));
            }
        }
        let area0: Vec<u64> = f
            .dataset("area0")
            .and_then(|d| d.read_raw::<u64>())
            .map_err(|_| missing("dataset `area0`"))?;
        let case: Vec<u8> = f
            .dataset("case_toml")
            .and_then(|d| d.read_raw::<u8>())
            .map_err(|_| missing("dataset `case_toml`"))?;
        Ok(Checkpoint {
            path: path.to_path_buf(),
            dim: shape[1],
            total: shape[0],
            time,
            step,
            next_output,
            next_checkpoint,
            acceleration_max,
            acceleration_max_gas,
            film_formed,
            snapshots,
            area0,
            case_toml: String::from_utf8_lossy(&case).into_owned(),
        })
    }

    /// Rows lo..hi (in id order: row k holds particle id k).
    pub fn read_rows(&self, lo: usize, hi: usize) -> Result<Rows, SimError> {
        if lo >= hi {
            return Ok(Rows {
                id: Vec::new(),
                position: Vec::new(),
                velocity: Vec::new(),
                pressure: Vec::new(),
                search_position: Vec::new(),
                fluid: Vec::new(),
                kind: Vec::new(),
            });
        }
        let path = &self.path;
        let file = hdf5::File::open(path).map_err(|e| err(path, e))?;
        let ds = |name: &str| file.dataset(name).map_err(|e| err(path, e));
        let bad = |name: &str, e: hdf5::Error| {
            err(path, format!("reading `{name}` rows {lo}..{hi}: {e}"))
        };
        let read2 = |name: &str| -> Result<Vec<f64>, SimError> {
            let a: ndarray::Array2<f64> = ds(name)?
                .read_slice_2d(ndarray::s![lo..hi, ..])
                .map_err(|e| bad(name, e))?;
            Ok(a.iter().copied().collect())
        };
        Ok(Rows {
            id: ds("id")?
                .read_slice_1d(ndarray::s![lo..hi])
                .map_err(|e| bad("id", e))?
                .to_vec(),
            pressure: ds("pressure")?
                .read_slice_1d(ndarray::s![lo..hi])
                .map_err(|e| bad("pressure", e))?
                .to_vec(),
            fluid: ds("fluid")?
                .read_slice_1d(ndarray::s![lo..hi])
                .map_err(|e| bad("fluid", e))?
                .to_vec(),
            kind: ds("kind")?
                .read_slice_1d(ndarray::s![lo..hi])
                .map_err(|e| bad("kind", e))?
                .to_vec(),
            position: read2("position")?,
            velocity: read2("velocity")?,
            search_position: read2("search_position")?,
        })
    }
}

/// The rows rank `rank` of `size` reads: a contiguous share lo..hi of `total`, ceil(total /
/// size) rows each (the last rank's share is shorter); row k is then read by rank k / that.
pub fn share_of(rank: usize, size: usize, total: usize) -> (usize, usize, usize) {
    let chunk = total.div_ceil(size.max(1)).max(1);
    let lo = (rank * chunk).min(total);
    let hi = (lo + chunk).min(total);
    (lo, hi, chunk)
}
