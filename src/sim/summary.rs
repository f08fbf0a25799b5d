//! The end-of-run summary (summary.toml and the printed table).

use super::Simulation;

use crate::comm::{Comm, Reduce};
use crate::output::Output;
use crate::particles::Kind;
use crate::timers::{Phase, PHASES};

/// End-of-run figures.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Summary {
    pub wall_seconds: f64,
    /// Steps of this run (after the checkpoint where it restarted).
    pub steps: u64,
    pub time: f64,
    /// Where this run started: 0, or the checkpoint's time and step.
    pub start_time: f64,
    pub start_step: u64,
    /// Wall seconds per simulated second over this run.
    pub wall_per_simulated_second: f64,
    /// The memory estimate of `check` per particle, at the end's neighbour count [bytes].
    pub bytes_per_particle: f64,
    pub particles: usize,
    pub fluid_particles: usize,
    /// Gas particles that have left through an open face since the start (t = 0, not this
    /// run's restart): the scene made `particles` + this many.
    pub vented_particles: u64,
    pub ranks: usize,
    pub threads: usize,
    pub cg_mean_iterations: f64,
    pub cg_max_iterations: usize,
    pub cg_matvec_gbytes_per_s: f64,
    /// The preconditioner's set-up (`two_level_additive`'s coarse space, BoomerAMG's
    /// matrix hand-over and hierarchy) over the CG phase, on the rank where it took longest.
    pub cg_setup_share: f64,
    /// BoomerAMG hierarchies built over the run (0 for the other preconditioners).
    pub cg_setups: u64,
    pub neighbours_per_particle: f64,
    /// The share of the neighbour pairs in the rows of wall particles (dummies have none):
    /// about the walls' share of the search and of the neighbour loops.
    pub wall_pair_share: f64,
    /// In the rows of fluid particles, the share of the neighbours that are wall or dummy
    /// particles: the walls' share of the loops over fluid rows only (explicit forces,
    /// collision, correction). Of a loop over every row (search, number density, PPE
    /// assembly) the walls take wall_pair_share + (1 - wall_pair_share) x this.
    pub fluid_wall_pair_share: f64,
    /// Wall and dummy particles per fluid particle.
    pub boundary_per_fluid: f64,
    /// Microseconds per particle-step, by phase key, plus "total" and "non_pressure".
    pub us_per_particle_step: std::collections::BTreeMap<String, f64>,
    /// This run's steps by the limit that set their length: how many, and the simulated
    /// seconds they made.
    pub step_limits: std::collections::BTreeMap<String, StepLimitShare>,
    pub snapshots: usize,
    pub output_bytes: u64,
    /// Times the slabs were re-cut.
    pub rebalances: u64,
    /// Particle-steps whose velocity the collision model changed.
    pub collisions: u64,
    /// Particle-steps the collision model moved apart from an overlapping neighbour.
    pub overlap_pushes: u64,
    /// Seconds to build the simulation (scene, slabs, first layout), on the slowest rank.
    pub startup_seconds: f64,
    /// The largest peak resident memory of a rank at the end of start-up [bytes] (0 where
    /// the system does not say).
    pub startup_peak_bytes: f64,
    pub per_rank: Vec<RankFigures>,
}

/// The steps that one time-step limit set (`Summary::step_limits`).
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct StepLimitShare {
    pub steps: u64,
    pub simulated_seconds: f64,
}

/// Figures of one rank, for the end-of-run summary.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct RankFigures {
    pub rank: usize,
    pub owned: usize,
    pub ghosts: usize,
    /// Mean over steps.
    pub ghosts_mean: f64,
    pub bytes_sent_per_step: f64,
    pub halo_seconds: f64,
    pub migration_seconds: f64,
    pub reduction_seconds: f64,
    pub reductions_per_step: f64,
    /// Seconds building the coarse space of `two_level_additive` (part of the CG phase).
    pub coarse_seconds: f64,
    /// This rank's load (the sum of `Simulation::work`) over the mean.
    pub load_ratio: f64,
    /// This rank's peak resident memory at the end of start-up [bytes].
    pub startup_peak_bytes: f64,
}

impl Summary {
    pub fn print(&self) {
        println!("---- mpsflow summary ----");
        println!(
            "wall time {} ({:.2} s), {} steps to t = {:.6} s, ranks: {}, threads per rank: {}",
            fmt_secs(self.wall_seconds),
            self.wall_seconds,
            self.steps,
            self.time,
            self.ranks,
            self.threads
        );
        println!(
            "particles {} ({} fluid), {:.1} neighbours per particle",
            self.particles, self.fluid_particles, self.neighbours_per_particle
        );
        if self.vented_particles > 0 {
            println!(
                "gas particles that left through the open faces since t = 0: {}",
                self.vented_particles
            );
        }
        println!(
            "CG iterations: mean {:.1}, max {}; matrix-vector product {:.2} GB/s",
            self.cg_mean_iterations, self.cg_max_iterations, self.cg_matvec_gbytes_per_s
        );
        if let Some(r0) = self.per_rank.first().filter(|r| r.coarse_seconds > 0.0) {
            let setups = if self.cg_setups > 0 {
                format!(", {} hierarchies built", self.cg_setups)
            } else {
                String::new()
            };
            println!(
                "CG preconditioner set-up (within the CG phase): {:.3} us per particle-step on \
                 rank 0, {:.1}% of the CG phase{setups}",
                r0.coarse_seconds * 1e6 / (self.particles.max(1) as f64 * self.steps.max(1) as f64),
                100.0 * self.cg_setup_share
            );
        }
        if !self.step_limits.is_empty() {
            let parts: Vec<String> = self
                .step_limits
                .iter()
                .map(|(k, v)| format!("{k} {} ({:.3} s)", v.steps, v.simulated_seconds))
                .collect();
            println!("steps by the limit that set them: {}", parts.join(", "));
        }
        println!("time per particle-step by phase [us]:");
        for ph in PHASES {
            let v = self
                .us_per_particle_step
                .get(ph.key())
                .copied()
                .unwrap_or(0.0);
            println!("  {:<18} {v:>9.3}", ph.name());
        }
        println!(
            "  {:<18} {:>9.3}",
            "outside pressure",
            self.us_per_particle_step
                .get("non_pressure")
                .copied()
                .unwrap_or(0.0)
        );
        println!(
            "  {:<18} {:>9.3}",
            "total",
            self.us_per_particle_step
                .get("total")
                .copied()
                .unwrap_or(0.0)
        );
        println!(
            "collision model: {} velocity exchanges, {} overlap pushes (particle-steps)",
            self.collisions, self.overlap_pushes
        );
        println!(
            "start-up: {:.2} s, peak resident memory {:.1} MiB on the largest rank",
            self.startup_seconds,
            self.startup_peak_bytes / (1 << 20) as f64
        );
        println!(
            "output: {} snapshots, {:.1} MiB",
            self.snapshots,
            self.output_bytes as f64 / (1 << 20) as f64
        );
        if self.ranks > 1 {
            println!("per rank ({} rebalances):", self.rebalances);
            println!(
                "  {:>4} {:>10} {:>9} {:>11} {:>12} {:>8} {:>10} {:>10} {:>9} {:>8} {:>6} {:>9}",
                "rank",
                "owned",
                "ghosts",
                "ghosts mean",
                "bytes/step",
                "halo s",
                "migrate s",
                "reduce s",
                "reduce/st",
                "coarse s",
                "load",
                "start MiB"
            );
            for r in &self.per_rank {
                println!(
                    "  {:>4} {:>10} {:>9} {:>11.0} {:>12.0} {:>8.3} {:>10.3} {:>10.3} {:>9.1} {:>8.3} {:>6.3} {:>9.1}",
                    r.rank,
                    r.owned,
                    r.ghosts,
                    r.ghosts_mean,
                    r.bytes_sent_per_step,
                    r.halo_seconds,
                    r.migration_seconds,
                    r.reduction_seconds,
                    r.reductions_per_step,
                    r.coarse_seconds,
                    r.load_ratio,
                    r.startup_peak_bytes / (1 << 20) as f64
                );
            }
        }
    }
}

pub fn fmt_secs(s: f64) -> String {
    let s = s.max(0.0);
    if s < 60.0 {
        format!("{s:.1}s")
    } else if s < 3600.0 {
        format!("{}m{:02}s", (s / 60.0) as u64, (s % 60.0) as u64)
    } else {
        format!(
            "{}h{:02}m",
            (s / 3600.0) as u64,
            ((s % 3600.0) / 60.0) as u64
        )
    }
}

impl<const D: usize> Simulation<D> {
    /// The figures of a run that began at `(start_step, start_time)` and took `wall` s.
    pub(super) fn summary(
        &self,
        wall: f64,
        (start_step, start_time): (u64, f64),
        out: &Output,
        comm: &Comm,
    ) -> Summary {
        let n = comm.sum_u64(self.state.p.n_owned as u64) as usize;
        let nf = comm.sum_u64(self.state.p.count(Kind::Fluid) as u64) as usize;
        let run_steps = self.clock.step - start_step;
        let ps = (n as f64 * run_steps.max(1) as f64).max(1.0);
        let us = self.phase_figures(comm, ps);
        let steps = run_steps.max(1) as f64;
        let per_rank = self.rank_figures(comm, run_steps);
        let (neighbours, wall_pair_share, fluid_wall_pair_share) = self.pair_shares(comm, n);
        let span = self.clock.time - start_time;
        Summary {
            wall_seconds: wall,
            steps: run_steps,
            time: self.clock.time,
            start_time,
            start_step,
            wall_per_simulated_second: if span > 0.0 { wall / span } else { 0.0 },
            bytes_per_particle: super::report::bytes_per_particle::<D>(
                neighbours,
                self.amg(),
                self.csf_phases(),
            ),
            particles: n,
            fluid_particles: nf,
            vented_particles: self.domain.id_bound - self.domain.total,
            ranks: comm.size(),
            threads: rayon::current_num_threads(),
            cg_mean_iterations: self.diag.cg_iter_sum as f64 / steps,
            cg_max_iterations: self.diag.cg_iter_max,
            cg_matvec_gbytes_per_s: if self.diag.cg_matvec_s > 0.0 {
                self.diag.cg_matvec_bytes / self.diag.cg_matvec_s / 1e9
            } else {
                0.0
            },
            cg_setup_share: {
                let cg = comm.max(self.diag.timers.seconds(Phase::Cg));
                if cg > 0.0 {
                    comm.max(self.diag.cg_coarse_s) / cg
                } else {
                    0.0
                }
            },
            cg_setups: self.diag.cg_setups,
            neighbours_per_particle: neighbours,
            wall_pair_share,
            fluid_wall_pair_share,
            boundary_per_fluid: (n - nf) as f64 / nf.max(1) as f64,
            us_per_particle_step: us,
            step_limits: self
                .diag
                .step_limits
                .iter()
                .map(|(&k, &(steps, t))| {
                    let share = StepLimitShare {
                        steps,
                        simulated_seconds: t,
                    };
                    (k.to_string(), share)
                })
                .collect(),
            snapshots: out.snapshots_written(),
            output_bytes: out.bytes_written,
            rebalances: self.domain.rebalances,
            collisions: comm.sum_u64(self.diag.collided),
            overlap_pushes: comm.sum_u64(self.diag.pushed),
            startup_seconds: comm.max(self.diag.startup_seconds),
            startup_peak_bytes: comm.max(self.diag.startup_peak_bytes),
            per_rank,
        }
    }

    /// Microseconds per particle-step (`ps` particle-steps) by phase key, the slowest
    /// rank's, plus "total" and "non_pressure". Collective.
    fn phase_figures(&self, comm: &Comm, ps: f64) -> std::collections::BTreeMap<String, f64> {
        let timers = &self.diag.timers;
        let mut us = std::collections::BTreeMap::new();
        let mut total = 0.0;
        for ph in PHASES {
            let s = comm.max(timers.seconds(ph));
            total += s;
            us.insert(ph.key().to_string(), s / ps * 1e6);
        }
        let pressure =
            comm.max(timers.seconds(Phase::Assembly)) + comm.max(timers.seconds(Phase::Cg));
        us.insert("total".into(), total / ps * 1e6);
        let output = comm.max(timers.seconds(Phase::Output));
        us.insert(
            "non_pressure".into(),
            (total - pressure - output) / ps * 1e6,
        );
        us
    }

    /// Every rank's figures over a run of `run_steps` steps. Collective.
    fn rank_figures(&self, comm: &Comm, run_steps: u64) -> Vec<RankFigures> {
        let steps = run_steps.max(1) as f64;
        let c = comm.counters.get();
        let loads = comm.all_gather_f64(self.domain.load(self.state.p.n_owned));
        let mean_load = loads.iter().sum::<f64>() / loads.len() as f64;
        let mine = [
            self.state.p.n_owned as f64,
            self.domain.halo.ghosts() as f64,
            self.domain.ghost_sum as f64 / (run_steps + 1) as f64,
            c.neighbour_bytes as f64 / steps,
            self.diag.timers.seconds(Phase::Halo),
            self.diag.timers.seconds(Phase::Migration),
            c.reduction_seconds,
            c.reductions as f64 / steps,
            self.diag.cg_coarse_s,
            self.diag.startup_peak_bytes,
        ];
        let gathered: Vec<Vec<f64>> = mine.iter().map(|&v| comm.all_gather_f64(v)).collect();
        (0..comm.size())
            .map(|r| RankFigures {
                rank: r,
                owned: gathered[0][r] as usize,
                ghosts: gathered[1][r] as usize,
                ghosts_mean: gathered[2][r],
                bytes_sent_per_step: gathered[3][r],
                halo_seconds: gathered[4][r],
                migration_seconds: gathered[5][r],
                reduction_seconds: gathered[6][r],
                reductions_per_step: gathered[7][r],
                coarse_seconds: gathered[8][r],
                startup_peak_bytes: gathered[9][r],
                load_ratio: if mean_load > 0.0 {
                    loads[r] / mean_load
                } else {
                    1.0
                },
            })
            .collect()
    }

    /// Neighbours per particle (of `n` in all), the walls' share of the pairs and the
    /// boundary neighbours' share in the fluid rows (`Summary`'s fields). Collective.
    fn pair_shares(&self, comm: &Comm, n: usize) -> (f64, f64, f64) {
        let neighbours = comm.sum_u64(self.domain.list.pairs() as u64) as f64 / n.max(1) as f64;
        let list = &self.domain.list;
        let kind = &self.state.p.kind;
        let wall_pairs: u64 = (0..self.state.p.n_owned)
            .filter(|&i| kind[i] == Kind::Wall)
            .map(|i| list.of(i).len() as u64)
            .sum();
        let wall_pairs = comm.sum_u64(wall_pairs) as f64;
        let (fluid_pairs, fluid_wall_pairs) = (0..self.state.p.n_owned)
            .filter(|&i| kind[i] == Kind::Fluid)
            .fold((0u64, 0u64), |(a, b), i| {
                let row = list.of(i);
                let walls = row.iter().filter(|&&j| kind[j as usize] != Kind::Fluid);
                (a + row.len() as u64, b + walls.count() as u64)
            });
        let fluid_pairs = comm.sum_u64(fluid_pairs) as f64;
        let fluid_wall_pairs = comm.sum_u64(fluid_wall_pairs) as f64;
        (
            neighbours,
            wall_pairs / (neighbours * n as f64).max(1.0),
            fluid_wall_pairs / fluid_pairs.max(1.0),
        )
    }
}
