//! The run loop: time-step choice, statistics, snapshots, checkpoints and progress.

use super::{agree, fmt_secs, Simulation, Summary};
use std::path::PathBuf;
use std::time::Instant;

use crate::comm::{Comm, Reduce};
use crate::error::SimError;
use crate::output::{prepare_dir, Output};
use crate::timers::{Phase, Timers};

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
        let mut timers = std::mem::take(&mut self.diag.timers);
        let result = self.run_timed(comm, opts, wall0, &mut timers);
        self.diag.timers = timers;
        let (out, result) = result?;
        result?;
        let summary = self.summary(wall0.elapsed().as_secs_f64(), &out, comm);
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

    #[allow(clippy::type_complexity)]
    pub(super) fn run_timed(
        &mut self,
        comm: &Comm,
        opts: &RunOptions,
        wall0: Instant,
        timers: &mut Timers,
    ) -> Result<(Output, Result<(), SimError>), SimError> {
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
        let end = self.case.time.end;
        let interval = self.case.output.interval;
        let dt_min = self
            .case
            .time
            .dt_min
            .unwrap_or(self.case.time.dt_max * 1e-4);
        let mut next_out = interval;
        let ckpt_interval = self.case.output.checkpoint_interval;
        let mut next_ckpt = ckpt_interval;
        match self.clock.resume {
            // A restart continues the output schedule; its first stats row and snapshot are
            // those of the first new step (the checkpoint's own are in the first run's output).
            Some(r) => {
                next_out = r.next_output;
                next_ckpt = r.next_checkpoint;
                out.set_first_index(r.snapshots);
                if ckpt_interval > 0.0 && next_ckpt <= self.clock.time {
                    while next_ckpt <= self.clock.time {
                        next_ckpt += ckpt_interval;
                    }
                }
            }
            None => {
                let row = agree(comm, self.stats_row(comm))?;
                let r = out.stats_row(&header, &row).map_err(SimError::from);
                agree(comm, r)?;
                timers.time(Phase::Output, || self.write_snapshot(&mut out, comm))?;
            }
        }
        let mut last_snap_step = self.clock.step;
        let t0 = self.clock.time;
        let mut last_progress = Instant::now();
        let max_steps = self.case.time.max_steps.unwrap_or(u64::MAX);
        let result: Result<(), SimError> = (|| {
            while self.clock.time < end * (1.0 - 1e-12) && self.clock.step < max_steps {
                let limits = self.limits(comm);
                let mut dt = limits.dt();
                let left = end - self.clock.time;
                if dt >= left {
                    dt = left;
                } else if dt < dt_min {
                    return Err(SimError::DtTooSmall {
                        dt,
                        dt_min,
                        step: self.clock.step,
                        time: self.clock.time,
                        max_speed: comm.max(self.state.fluid_max_speed()),
                    });
                } else if 2.0 * dt > left {
                    // Two equal steps to time.end, never a full one and a sliver: the PPE's
                    // number-density source scales as 1/dt^2, so a sliver of a step would
                    // undo the whole density error in it and kick the particles (49 m/s
                    // after a step of 2e-6 s that followed steps of 1e-4 s).
                    dt = 0.5 * left;
                }
                // A checkpoint follows this step when its time is due or the run ends.
                self.domain.keep_search = ckpt_interval > 0.0
                    && (self.clock.time + dt >= next_ckpt - 1e-9 * dt
                        || self.clock.time + dt >= end * (1.0 - 1e-12)
                        || self.clock.step + 1 >= max_steps);
                self.advance_timed(dt, comm, timers)?;
                // A failed stats write on rank 0 (pending) stops every rank here, a step later.
                let row = timers.time(Phase::Stats, || {
                    let r = self.stats_row(comm);
                    let r = match self.diag.pending.take() {
                        Some(e) => Err(e),
                        None => r,
                    };
                    agree(comm, r)
                })?;
                if let Err(e) = timers.time(Phase::Output, || out.stats_row(&header, &row)) {
                    self.diag.pending = Some(e.into());
                }
                let due = interval > 0.0 && self.clock.time >= next_out - 1e-9 * dt;
                let last = self.clock.time >= end * (1.0 - 1e-12) || self.clock.step >= max_steps;
                if due || last {
                    while interval > 0.0 && next_out <= self.clock.time + 1e-9 * dt {
                        next_out += interval;
                    }
                    timers.time(Phase::Output, || self.write_snapshot(&mut out, comm))?;
                    last_snap_step = self.clock.step;
                }
                if self.domain.keep_search {
                    while next_ckpt <= self.clock.time + 1e-9 * dt {
                        next_ckpt += ckpt_interval;
                    }
                    timers.time(Phase::Output, || {
                        self.write_checkpoint(&mut out, comm, next_out, next_ckpt)
                    })?;
                    self.domain.keep_search = false;
                    self.domain.search_copy = Vec::new();
                }
                if !opts.quiet
                    && comm.is_root()
                    && last_progress.elapsed().as_secs_f64() >= self.case.output.progress_interval
                {
                    last_progress = Instant::now();
                    let el = wall0.elapsed().as_secs_f64();
                    let frac = self.clock.time / end;
                    // From this run's own pace: a restarted run began at t0.
                    let done = self.clock.time - t0;
                    let eta = if done > 0.0 {
                        el * (end - self.clock.time) / done
                    } else {
                        0.0
                    };
                    eprintln!(
                        "t = {:.5} / {end} s ({:5.1}%)  step {}  dt {:.2e} ({})  CG {} it  res {:.1e}  elapsed {}  ETA {}",
                        self.clock.time,
                        100.0 * frac,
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
            let r = self.diag.pending.take().map_or(Ok(()), Err);
            agree(comm, r)
        })();
        // On failure, keep what was computed: a final diagnostic snapshot and the stats.
        // Every rank has the error (errors are agreed), so the collective write is safe.
        if result.is_err() && self.clock.step != last_snap_step {
            let _ = self.write_snapshot(&mut out, comm);
        }
        let r = out.flush().map_err(SimError::from);
        agree(comm, r)?;
        Ok((out, result))
    }
}
