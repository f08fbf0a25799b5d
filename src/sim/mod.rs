//! The time loop. One step reads like the method:
//! predict (viscosity + gravity), migrate / refresh ghosts, neighbour search, collision,
//! number density, pressure solve, correct, statistics, output.

use crate::comm::{Comm, Reduce};
use crate::config::Case;
use crate::error::SimError;
use crate::pressure::step::Hydrostatic;
use crate::timers::{Phase, Timers};
use crate::timestep::DtLimits;

mod diagnostics;
mod domain;
mod models;
mod report;
mod restart;
mod run;
mod setup;
mod state;
mod stats;
mod summary;
#[cfg(test)]
mod tests;

use crate::pressure::step::PressureStep;
use diagnostics::Diagnostics;
use domain::Domain;
use models::Models;
use state::State;

pub use report::{bytes_per_particle, CaseReport, TensionReport};
pub use run::RunOptions;
pub use setup::csf_phases;
pub use summary::{fmt_secs, RankFigures, StepLimitShare, Summary};

/// Particles are re-sorted by cell every this many steps, for memory locality.
const REORDER_INTERVAL: u64 = 25;
/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

/// One simulation on one rank: the case, and the parts a step works on. Each phase of the
/// step (`advance`) is a function of the part that owns its data.
pub struct Simulation<const D: usize> {
    case: Case,
    clock: Clock,
    domain: Domain<D>,
    state: State<D>,
    models: Models<D>,
    pressure: PressureStep,
    diag: Diagnostics,
}

/// Simulated time and step count.
pub(crate) struct Clock {
    pub(crate) time: f64,
    pub(crate) step: u64,
    pub(crate) last_dt: f64,
    /// Set by `restore`: where the run loop's output schedule resumes.
    pub(crate) resume: Option<Resume>,
}

/// The output schedule of a restarted run (checkpoint.rs).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Resume {
    next_output: f64,
    next_checkpoint: f64,
    snapshots: usize,
}

/// The phases of one time step, in the order `Simulation::advance` runs them
/// (docs/method.md, "The time step").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepPhase {
    Refresh,
    ForcePreparation,
    Predict,
    Migrate,
    GhostsAndNeighbours,
    WallDensity,
    Collision,
    FreeSurface,
    PressureSolve,
    Correct,
    GasSmoothing,
    Shift,
}

/// One time step.
pub const STEP: [StepPhase; 12] = [
    StepPhase::Refresh,
    StepPhase::ForcePreparation,
    StepPhase::Predict,
    StepPhase::Migrate,
    StepPhase::GhostsAndNeighbours,
    StepPhase::WallDensity,
    StepPhase::Collision,
    StepPhase::FreeSurface,
    StepPhase::PressureSolve,
    StepPhase::Correct,
    StepPhase::GasSmoothing,
    StepPhase::Shift,
];

impl StepPhase {
    /// The phase's name in docs/method.md.
    pub fn name(self) -> &'static str {
        match self {
            StepPhase::Refresh => "refresh",
            StepPhase::ForcePreparation => "force preparation",
            StepPhase::Predict => "predict",
            StepPhase::Migrate => "migrate",
            StepPhase::GhostsAndNeighbours => "ghosts and neighbours",
            StepPhase::WallDensity => "wall density",
            StepPhase::Collision => "collision",
            StepPhase::FreeSurface => "free-surface judgement",
            StepPhase::PressureSolve => "pressure solve",
            StepPhase::Correct => "correct",
            StepPhase::GasSmoothing => "gas smoothing",
            StepPhase::Shift => "shift",
        }
    }
}

impl<const D: usize> Simulation<D> {
    /// The CSF's phases with colour normals (0 without the CSF; they enter the estimates).
    pub(crate) fn csf_phases(&self) -> usize {
        self.models
            .forces
            .tension
            .csf()
            .map_or(0, |c| c.energies.len())
    }

    /// BoomerAMG is the preconditioner (its memory enters the estimates).
    pub(crate) fn amg(&self) -> bool {
        self.case.pressure.preconditioner == crate::pressure::Preconditioner::Boomeramg
    }

    /// Advances one step of length dt: the phases of `STEP` in turn. Collective.
    pub fn advance(&mut self, dt: f64, comm: &Comm) -> Result<(), SimError> {
        let mut timers = std::mem::take(&mut self.diag.timers);
        let r = self.advance_timed(dt, comm, &mut timers);
        self.diag.timers = timers;
        r
    }

    fn advance_timed(&mut self, dt: f64, comm: &Comm, timers: &mut Timers) -> Result<(), SimError> {
        for phase in STEP {
            self.phase(phase, dt, comm, timers)?;
            if let Some(trace) = self.diag.trace.as_mut() {
                trace.push(phase);
            }
        }
        self.clock.tick(dt);
        Ok(())
    }

    /// Runs one phase of the step: each is a function of the part that owns its data.
    fn phase(
        &mut self,
        phase: StepPhase,
        dt: f64,
        comm: &Comm,
        t: &mut Timers,
    ) -> Result<(), SimError> {
        let Simulation {
            case,
            clock,
            domain,
            state,
            models,
            pressure,
            diag,
        } = self;
        match phase {
            StepPhase::Refresh => domain.refresh(comm, &mut state.p, t),
            StepPhase::ForcePreparation => models.prepare(comm, domain, state, t),
            StepPhase::Predict => models.predict(dt, domain, state, t),
            StepPhase::Migrate => domain.migrate(comm, &case.parallel, clock, state, t)?,
            StepPhase::GhostsAndNeighbours => {
                domain.ghosts_and_neighbours(comm, clock, state, t)?
            }
            StepPhase::WallDensity => t.time(Phase::Density, || state.wall_density(comm, domain)),
            StepPhase::Collision => {
                models.collide(dt, clock.time + dt, comm, domain, state, diag, t)
            }
            StepPhase::FreeSurface => state.judge_free_surface(comm, domain, t),
            StepPhase::PressureSolve => {
                let st = pressure.solve(
                    dt,
                    &case.pressure,
                    comm,
                    &domain.step_view(),
                    &state.step_inputs(),
                    t,
                )?;
                diag.record_cg(&st);
                if !st.converged {
                    return Err(SimError::CgNotConverged {
                        step: clock.step + 1,
                        time: clock.time + dt,
                        iterations: st.iterations,
                        residual: st.residual,
                        tolerance: case.pressure.tolerance,
                    });
                }
            }
            StepPhase::Correct => {
                let walls = Hydrostatic {
                    partner_local: &domain.partner_local,
                    g: &models.g,
                };
                let view = domain.step_view();
                pressure.correct(dt, comm, &view, &walls, state.correct_state(), t)
            }
            StepPhase::GasSmoothing => {
                models.smooth_gas(dt, &case.gas_smoothing, comm, domain, state, t)
            }
            StepPhase::Shift => models.shift(dt, &case.shifting, comm, domain, state, t),
        }
        Ok(())
    }

    /// Whether a wall particle's number-density deficit enters its PPE source (seed eq. 9
    /// as written): with `walls.suction`, or where no free surface is judged (a domain
    /// filled with particles: a deficit there is a density error). Where one is, only a
    /// wall's excess enters: next to void its deficit is geometry, and a wall above the
    /// water line or at a container's edge would pull fluid toward it.
    pub fn wall_suction(&self) -> bool {
        self.pressure.params.wall_suction
    }

    /// The time step for the next step, and its limits.
    pub fn limits(&self, comm: &Comm) -> DtLimits {
        let [ul, ug, al, ag] = {
            let [ul, ug] = self.state.max_speeds();
            let [al, ag] = self.pressure.accel_max;
            comm.max_n([ul, ug, al, ag])
        };
        let mut limits = self.limits_at(ul.max(ug));
        limits.gas_fastest = ug > ul;
        limits.gas_accelerated = ag > al;
        if self.case.time.acceleration.is_none() {
            return limits;
        }
        limits.with_acceleration(&self.case.time, self.case.particles.spacing, al.max(ag))
    }

    /// The limits with the fastest fluid particle at `u_max` (0: at rest, no CFL limit).
    pub fn limits_at(&self, u_max: f64) -> DtLimits {
        DtLimits::new(
            &self.case.time,
            self.case.particles.spacing,
            crate::timestep::capillary_time(&self.case),
            u_max,
            self.models.nu_max,
            self.models.g.norm(),
        )
    }

    /// Sorts the owned particles, builds the ghost layer and searches the neighbours (the
    /// start of a run and of a restart). Collective.
    fn relayout(&mut self, comm: &Comm) -> Result<(), SimError> {
        self.state.reorder();
        let r = self.domain.layout(comm, &mut self.state);
        agree(comm, r)?;
        self.domain.search(&self.state.p, self.state.re);
        Ok(())
    }

    /// Re-cuts the slabs by work whatever the imbalance (`Domain::rebalance`); returns
    /// whether they moved. Collective.
    fn rebalance_now(&mut self, comm: &Comm) -> Result<bool, SimError> {
        let threshold = self.case.parallel.rebalance_threshold;
        self.domain
            .rebalance(comm, &self.state.p, threshold, true, None)
    }
}

impl Clock {
    /// The step of length dt is done.
    fn tick(&mut self, dt: f64) {
        self.time += dt;
        self.step += 1;
        self.last_dt = dt;
    }
}

/// Makes a per-rank result collective: if any rank failed, every rank returns an error
/// (its own, or the lowest failing rank's message), so no rank is left waiting in a
/// collective. Collective.
pub fn agree<T>(comm: &Comm, r: Result<T, SimError>) -> Result<T, SimError> {
    if comm.size() == 1 {
        return r;
    }
    let msg = r.as_ref().err().map(|e| e.to_string());
    match comm.first_failure(msg) {
        None => r,
        Some((rank, msg)) => match r {
            Err(e) if rank == comm.rank() => Err(e),
            _ => Err(SimError::OnRank { rank, msg }),
        },
    }
}
