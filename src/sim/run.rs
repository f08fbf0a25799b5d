//! The run loop: time-step choice, statistics, snapshots, checkpoints and progress.

use super::{agree, fmt_secs, Simulation, Summary};
use std::path::PathBuf;
use std::time::Instant;

use crate::comm::{Comm, Reduce};
use crate::error::SimError;
use crate::output::{prepare_dir, Output};
use crate::timers::{Phase, Timers};
use crate::timestep::DtLimits;

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub out_dir: PathBuf,
    pub force: bool,
    /// No progress lines (the summary is still printed).
    pub quiet: bool,
    /// `--resume`: the run restored from a checkpoint of `out_dir` goes on writing there
    /// (`Output::continue_in_place`) instead of into a new directory.
    pub in_place: bool,
}

impl<const D: usize> Simulation<D> {
    /// Runs the case to its end time, writing output under `opts.out_dir`. Collective.
    pub fn run(&mut self, comm: &Comm, opts: &RunOptions) -> Result<Summary, SimError> {
        let wall0 = Instant::now();
        let start = (self.clock.step, self.clock.time);
        let mut timers = std::mem::take(&mut self.diag.timers);
        let result = self.run_timed(comm, opts, wall0, &mut timers);
        self.diag.timers = timers;
        let (out, result) = result?;
        result?;
        let summary = self.summary(wall0.elapsed().as_secs_f64(), start, &out, comm);
        let text = toml::to_string(&summary).unwrap_or_default();
        let mut out = out;
        let r = out
            .write_text("summary.toml", &text)
            .map_err(SimError::from);
        agree(comm, r)?;
        Ok(summary)
    }

    /// Writes a snapshot of the current state. Collective.
    pub(super) fn write_snapshot(&self, out: &mut Output, comm: &Comm) -> Result<(), SimError> {
        let idx = out.snapshot_count();
        let data = self.snapshot(comm);
        let r = out
            .write_snapshot(comm, idx, self.clock.step, self.clock.time, &data)
            .and_then(|_| out.flush())
            .map_err(SimError::from);
        agree(comm, r)
    }

    /// The run loop: each step's dt from the limits, the step, its stats row, the
    /// snapshots and checkpoints that fall due, and the progress line. On failure the
    /// stats and a last snapshot are kept. Returns the output and the loop's outcome.
    /// Collective.
    #[allow(clippy::type_complexity)]
    pub(super) fn run_timed(
        &mut self,
        comm: &Comm,
        opts: &RunOptions,
        wall0: Instant,
        timers: &mut Timers,
    ) -> Result<(Output, Result<(), SimError>), SimError> {
        let (mut out, header) = self.open_output(comm, opts)?;
        let mut sched = self.schedule(comm, &mut out, &header, timers)?;
        let result: Result<(), SimError> = (|| {
            while self.clock.time < sched.end * (1.0 - 1e-12) && self.clock.step < sched.max_steps {
                let limits = self.limits(comm);
                let dt = self.next_dt(comm, &limits, &sched)?;
                let set_by = if dt < limits.dt() {
                    "end"
                } else {
                    limits.binding()
                };
                let tally = self.diag.step_limits.entry(set_by).or_default();
                *tally = (tally.0 + 1, tally.1 + dt);
                // A checkpoint follows this step when its time is due or the run ends.
                self.domain.keep_search = sched.ckpt_interval > 0.0
                    && (self.clock.time + dt >= sched.next_ckpt - 1e-9 * dt
                        || self.clock.time + dt >= sched.end * (1.0 - 1e-12)
                        || self.clock.step + 1 >= sched.max_steps);
                self.advance_timed(dt, comm, timers)?;
                self.after_step(comm, &mut out, &header, &mut sched, dt, timers)?;
                if !opts.quiet && comm.is_root() {
                    self.progress(&mut sched, wall0, dt, &limits);
                }
            }
            let r = self.diag.pending.take().map_or(Ok(()), Err);
            agree(comm, r)
        })();
        // On failure, keep what was computed: a final diagnostic snapshot and the stats.
        // Every rank has the error (errors are agreed), so the collective write is safe.
        if result.is_err() && self.clock.step != sched.last_snap_step {
            let _ = self.write_snapshot(&mut out, comm);
        }
        let r = out.flush().map_err(SimError::from);
        agree(comm, r)?;
        Ok((out, result))
    }

    /// The output directory made (or continued in place by `--resume`) and case.toml
    /// written; returns it with the stats header. Collective.
    fn open_output(
        &self,
        comm: &Comm,
        opts: &RunOptions,
    ) -> Result<(Output, Vec<String>), SimError> {
        let dir = opts.out_dir.clone();
        let in_place = self.clock.resume.filter(|_| opts.in_place);
        let r = if comm.is_root() && in_place.is_none() {
            prepare_dir(&dir, opts.force).map_err(SimError::from)
        } else {
            Ok(())
        };
        agree(comm, r)?;
        let mut out = Output::new(&dir, D, comm.is_root());
        let header = self.stats_header();
        if let Some(r) = in_place {
            // Before case.toml is rewritten: a refusal leaves the directory as it was.
            let res = out
                .continue_in_place(&header, self.clock.step, r.snapshots)
                .map_err(SimError::from);
            agree(comm, res)?;
        }
        let r = self
            .case
            .to_toml()
            .map_err(SimError::from)
            .and_then(|t| out.write_text("case.toml", &t).map_err(SimError::from));
        agree(comm, r)?;
        Ok((out, header))
    }

    /// The output schedule: a new run writes its first stats row and snapshot; a restart
    /// continues the schedule of its checkpoint (whose own row and snapshot are in the
    /// first run's output). Collective.
    fn schedule(
        &self,
        comm: &Comm,
        out: &mut Output,
        header: &[String],
        timers: &mut Timers,
    ) -> Result<Schedule, SimError> {
        let t = &self.case.time;
        let interval = self.case.output.interval;
        let ckpt_interval = self.case.output.checkpoint_interval;
        let mut sched = Schedule {
            end: t.end,
            max_steps: t.max_steps.unwrap_or(u64::MAX),
            dt_min: t.dt_min(self.limits_at(0.0).dt()),
            interval,
            next_out: interval,
            ckpt_interval,
            next_ckpt: ckpt_interval,
            last_snap_step: self.clock.step,
            t0: self.clock.time,
            last_progress: Instant::now(),
        };
        match self.clock.resume {
            Some(r) => {
                sched.next_out = r.next_output;
                sched.next_ckpt = r.next_checkpoint;
                out.set_first_index(r.snapshots);
                if ckpt_interval > 0.0 && sched.next_ckpt <= self.clock.time {
                    while sched.next_ckpt <= self.clock.time {
                        sched.next_ckpt += ckpt_interval;
                    }
                }
            }
            None => {
                let row = agree(comm, self.stats_row(comm))?;
                let r = out.stats_row(header, &row).map_err(SimError::from);
                agree(comm, r)?;
                timers.time(Phase::Output, || self.write_snapshot(out, comm))?;
            }
        }
        Ok(sched)
    }

    /// The next step's length: the limits' dt, cut to reach time.end in one step or two
    /// equal ones; an error below dt_min (the flow is blowing up).
    fn next_dt(&self, comm: &Comm, limits: &DtLimits, sched: &Schedule) -> Result<f64, SimError> {
        let mut dt = limits.dt();
        let left = sched.end - self.clock.time;
        if dt >= left {
            dt = left;
        } else if dt < sched.dt_min {
            return Err(SimError::DtTooSmall {
                dt,
                dt_min: sched.dt_min,
                step: self.clock.step,
                time: self.clock.time,
                max_speed: comm.max(self.state.fluid_max_speed()),
                remedy: if self.case.time.acceleration.is_some() {
                    "Reduce time.cfl or time.acceleration"
                } else {
                    // The limit that held the seed cases and the Rayleigh-Plateau thread
                    // where single interface particles were kicked
                    // (docs/validation/seed-cases.md, rayleigh-plateau.md).
                    "Reduce time.cfl, or set time.acceleration = 0.15 (a step limit from the \
                     largest acceleration, which holds flows where single interface particles \
                     are kicked)"
                },
                gas: if self.state.phases.gas.iter().any(|&g| g) && self.models.shifting.is_none() {
                    // Hysing's 1:1000 bubble, whose skirt sheds gas particles
                    // (docs/validation/stability.md).
                    SKIRT_REMEDY
                } else {
                    ""
                },
                // An open tank's bubble nearing the surface (docs/validation/seed-cases.md).
                open: if self.state.surface_rule.vent {
                    OPEN_REMEDY
                } else {
                    ""
                },
            });
        } else if 2.0 * dt > left {
            // Two equal steps to time.end, never a full one and a sliver: the PPE's
            // number-density source scales as 1/dt^2, so a sliver of a step would
            // undo the whole density error in it and kick the particles (49 m/s
            // after a step of 2e-6 s that followed steps of 1e-4 s).
            dt = 0.5 * left;
        }
        Ok(dt)
    }

    /// After a step: its stats row, then the snapshot and checkpoint that fall due. A
    /// failed stats write on rank 0 (pending) stops every rank here, a step later.
    /// Collective.
    fn after_step(
        &mut self,
        comm: &Comm,
        out: &mut Output,
        header: &[String],
        sched: &mut Schedule,
        dt: f64,
        timers: &mut Timers,
    ) -> Result<(), SimError> {
        let row = timers.time(Phase::Stats, || {
            let r = self.stats_row(comm);
            let r = match self.diag.pending.take() {
                Some(e) => Err(e),
                None => r,
            };
            agree(comm, r)
        })?;
        if let Err(e) = timers.time(Phase::Output, || out.stats_row(header, &row)) {
            self.diag.pending = Some(e.into());
        }
        let (time, interval) = (self.clock.time, sched.interval);
        let due = interval > 0.0 && time >= sched.next_out - 1e-9 * dt;
        let last = time >= sched.end * (1.0 - 1e-12) || self.clock.step >= sched.max_steps;
        if due || last {
            while interval > 0.0 && sched.next_out <= time + 1e-9 * dt {
                sched.next_out += interval;
            }
            timers.time(Phase::Output, || self.write_snapshot(out, comm))?;
            sched.last_snap_step = self.clock.step;
        }
        if self.domain.keep_search {
            while sched.next_ckpt <= time + 1e-9 * dt {
                sched.next_ckpt += sched.ckpt_interval;
            }
            let (next_out, next_ckpt) = (sched.next_out, sched.next_ckpt);
            timers.time(Phase::Output, || {
                self.write_checkpoint(out, comm, next_out, next_ckpt)
            })?;
            self.domain.keep_search = false;
            self.domain.search_copy = Vec::new();
        }
        Ok(())
    }

    /// The progress line on standard error, at most every `output.progress_interval` s.
    fn progress(&self, sched: &mut Schedule, wall0: Instant, dt: f64, limits: &DtLimits) {
        if sched.last_progress.elapsed().as_secs_f64() < self.case.output.progress_interval {
            return;
        }
        sched.last_progress = Instant::now();
        let (time, end) = (self.clock.time, sched.end);
        let el = wall0.elapsed().as_secs_f64();
        // From this run's own pace: a restarted run began at t0.
        let done = time - sched.t0;
        let eta = if done > 0.0 {
            el * (end - time) / done
        } else {
            0.0
        };
        eprintln!(
            "t = {:.5} / {end} s ({:5.1}%)  step {}  dt {:.2e} ({})  CG {} it  res {:.1e}  elapsed {}  ETA {}",
            time,
            100.0 * time / end,
            self.clock.step,
            dt,
            limits.binding(),
            self.diag.last_cg.0,
            self.diag.last_cg.1,
            fmt_secs(el),
            fmt_secs(eta)
        );
    }
}

/// Where the run loop's output schedule stands.
struct Schedule {
    end: f64,
    max_steps: u64,
    dt_min: f64,
    /// Snapshot interval and the next snapshot's time [s].
    interval: f64,
    next_out: f64,
    /// Checkpoint interval and the next checkpoint's time [s].
    ckpt_interval: f64,
    next_ckpt: f64,
    /// The step of the last snapshot written.
    last_snap_step: u64,
    /// The time the run (or restart) began at, for the ETA.
    t0: f64,
    last_progress: Instant,
}

/// The blow-up message's remedy where a gas of particles runs without shifting.
const SKIRT_REMEDY: &str = ". Where a gas sheds thin skirts or films at a high density ratio, \
     shifting.model = \"lind\" with physics.viscous_stress = \"full\" and free-slip side \
     walls (walls.slip) keep its particles in order (docs/validation/stability.md)";

/// The blow-up message's remedy in an open tank (gas of particles at an open face).
const OPEN_REMEDY: &str = ". This tank is open (gas meets a face without wall): a bubble \
     nearing or bursting through the liquid's surface blows up there more often than under a \
     lid; with the top face in walls.faces and room for the air, the seed's and the 2D \
     bubble cases run through (docs/validation/seed-cases.md, \"Known gaps\")";
