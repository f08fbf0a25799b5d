//! Per-phase wall-clock timers and counters, printed at the end of every run.

use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Viscosity, gravity and the predictor move.
    Explicit,
    /// Particles leaving the domain / rank (migration; a domain check on one rank).
    Migration,
    /// Ghost refresh between ranks.
    Halo,
    Search,
    Collision,
    /// Number density, neighbour count, free-surface judgement, divergence.
    Density,
    Assembly,
    Cg,
    /// Pressure gradient and the corrector move.
    Correct,
    Stats,
    Output,
}

pub const PHASES: [Phase; 11] = [
    Phase::Explicit,
    Phase::Migration,
    Phase::Halo,
    Phase::Search,
    Phase::Collision,
    Phase::Density,
    Phase::Assembly,
    Phase::Cg,
    Phase::Correct,
    Phase::Stats,
    Phase::Output,
];

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Explicit => "explicit forces",
            Phase::Migration => "migration",
            Phase::Halo => "halo",
            Phase::Search => "neighbour search",
            Phase::Collision => "collision",
            Phase::Density => "number density",
            Phase::Assembly => "PPE assembly",
            Phase::Cg => "CG solve",
            Phase::Correct => "correction",
            Phase::Stats => "statistics",
            Phase::Output => "output",
        }
    }

    pub fn key(self) -> &'static str {
        match self {
            Phase::Explicit => "explicit",
            Phase::Migration => "migration",
            Phase::Halo => "halo",
            Phase::Search => "search",
            Phase::Collision => "collision",
            Phase::Density => "density",
            Phase::Assembly => "assembly",
            Phase::Cg => "cg",
            Phase::Correct => "correct",
            Phase::Stats => "stats",
            Phase::Output => "output",
        }
    }

    fn index(self) -> usize {
        PHASES.iter().position(|p| *p == self).unwrap_or(0)
    }
}

#[derive(Debug, Clone, Default)]
pub struct Timers {
    seconds: [f64; 11],
}

impl Timers {
    /// Runs `f`, adding its wall time to `phase`.
    #[inline]
    pub fn time<T>(&mut self, phase: Phase, f: impl FnOnce() -> T) -> T {
        let t0 = Instant::now();
        let out = f();
        self.seconds[phase.index()] += t0.elapsed().as_secs_f64();
        out
    }

    /// Moves `s` seconds from one phase to another (time measured inside another phase).
    pub fn transfer(&mut self, from: Phase, to: Phase, s: f64) {
        self.seconds[from.index()] -= s;
        self.seconds[to.index()] += s;
    }

    pub fn seconds(&self, phase: Phase) -> f64 {
        self.seconds[phase.index()]
    }

    pub fn total(&self) -> f64 {
        self.seconds.iter().sum()
    }
}
