//! Counters and timers of a run, for stats.csv and the summary.

use super::StepPhase;
use crate::error::SimError;
use crate::pressure::CgStats;
use crate::timers::Timers;

/// Per-phase timers, CG figures, collision counts and the first interface counts.
#[derive(Default)]
pub(crate) struct Diagnostics {
    /// Particle-steps changed by the collision model: velocity exchanges, overlap pushes.
    pub(crate) collided: u64,
    pub(crate) pushed: u64,
    /// An error of rank 0's output, raised at the next agreement point.
    pub(crate) pending: Option<SimError>,
    /// Interface particles of each fluid pair at the start (seed eq. 16's A0).
    pub(crate) area0: Vec<u64>,
    pub(crate) timers: Timers,
    pub(crate) cg_iter_sum: u64,
    pub(crate) cg_iter_max: usize,
    pub(crate) cg_matvec_s: f64,
    pub(crate) cg_matvec_bytes: f64,
    /// Seconds building the additive preconditioner's coarse space (within the CG phase).
    pub(crate) cg_coarse_s: f64,
    /// How `pressure.preconditioner = "auto"` was resolved, for the report.
    pub(crate) precond_choice: Option<String>,
    /// Preconditioner hierarchies built (BoomerAMG).
    pub(crate) cg_setups: u64,
    pub(crate) last_cg: (usize, f64),
    /// `Simulation::new`'s wall seconds, and this process's peak resident memory at its end
    /// [bytes] (0 where the system does not say).
    pub(crate) startup_seconds: f64,
    pub(crate) startup_peak_bytes: f64,
    /// Steps of this run and their simulated seconds, by the limit that set their length
    /// (`DtLimits::binding`, or "end" for a step cut to reach time.end).
    pub(crate) step_limits: std::collections::BTreeMap<&'static str, (u64, f64)>,
    /// The phases each step ran, in order, when traced (tests).
    pub(crate) trace: Option<Vec<StepPhase>>,
}

impl Diagnostics {
    /// Adds one solve's figures.
    pub(crate) fn record_cg(&mut self, st: &CgStats) {
        self.cg_iter_sum += st.iterations as u64;
        self.cg_iter_max = self.cg_iter_max.max(st.iterations);
        self.cg_matvec_s += st.matvec_seconds;
        self.cg_matvec_bytes += st.matvec_bytes;
        self.cg_coarse_s += st.coarse_seconds;
        self.cg_setups += u64::from(st.setups);
        self.last_cg = (st.iterations, st.residual);
    }
}

/// This process's peak resident memory so far [bytes]: VmHWM of /proc/self/status (Linux);
/// None elsewhere.
pub(crate) fn peak_resident_bytes() -> Option<f64> {
    Some(crate::sizing::proc_kib("/proc/self/status", "VmHWM:")? * 1024.0)
}
