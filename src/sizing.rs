//! The size of a case before anything is built: its particles per fluid, wall and dummy,
//! counted without storing a site (`scene::count`, a row at a time), or above COUNT_PER_THREAD
//! particles per thread an upper estimate from volumes (the regions' boxes within the
//! domain, the wall and dummy layers); the memory one rank needs to build its slab of the
//! scene (`scene::local`: each rank makes only its own) and to run; and the memory a rank
//! may use. `check` prints it; `check` and `run` refuse a case that does not fit, before the
//! scene is made.

use crate::config::Case;
use crate::error::SimError;
use crate::particles::Particles;
use crate::scene::SceneCounts;

/// Cases estimated at up to this many particles per thread are counted exactly before
/// building (`scene::count`, a row of the lattice at a time: 3.6 s for 9.6e9 particles on
/// the 2 threads here).
pub const COUNT_PER_THREAD: f64 = 1e10;

/// Bytes per site of its slab while a rank builds it: the sites of its layers with their
/// class (position and fluid), then the particle arrays.
const STARTUP_BYTES_PER_SITE: usize = 3 * 8 + 8 + Particles::<3>::BYTES_PER_PARTICLE;

/// What a case needs, from its geometry alone.
#[derive(Debug, Clone)]
pub struct Sizing {
    /// The particles (fluid, wall and dummy): the exact total where counted, else an upper
    /// estimate, the sites of the regions' boxes in the domain and of the wall and dummy
    /// layers.
    pub particles: f64,
    /// Neighbours per particle in the bulk (the lattice's count within r_e).
    pub neighbours: f64,
    /// The exact counts per fluid, wall and dummy (`scene::count`), where taken; the
    /// particles are then their total.
    pub counts: Option<(SceneCounts, Vec<String>)>,
    pub ranks: usize,
    /// Bytes one rank holds at start-up and while running.
    pub startup_bytes: f64,
    pub run_bytes: f64,
    /// The memory a rank may use [bytes] and where that figure comes from.
    pub limit: Option<(f64, String)>,
}

impl Sizing {
    /// The size of `case` on `ranks` ranks. `bytes_per_particle(neighbours, amg)` is the
    /// solver's estimate of its peak per particle (with BoomerAMG or not).
    pub fn of(
        case: &Case,
        ranks: usize,
        bytes_per_particle: impl Fn(f64, bool) -> f64,
    ) -> Result<Sizing, SimError> {
        let d = case.dim;
        let lattice = case.lattice()?;
        let dp = case.particles.spacing;
        let re = case.support_radius();
        let faces = case.faces()?;
        let (lo, hi) = (&case.domain.lo, &case.domain.hi);
        let (mut domain, mut extended) = (1.0, 1.0);
        for k in 0..d {
            let walled = faces.iter().filter(|f| f.axis == k).count() as f64;
            domain *= hi[k] - lo[k];
            extended *= hi[k] - lo[k] + walled * (lattice.step(k) * dp + re);
        }
        // The fluid fills at most the regions' bounding boxes within the domain (a void
        // fluid's regions none), the walls and dummies at most the layers' volume.
        let mut filled = 0.0;
        for (i, r) in case.regions.iter().enumerate() {
            if case
                .fluid_index(&r.fluid)
                .is_some_and(|f| case.fluids[f].is_void())
            {
                continue;
            }
            let (blo, bhi) = case.shape(i)?.bounds(lo, hi);
            filled += (0..d).map(|k| (bhi[k] - blo[k]).max(0.0)).product::<f64>();
        }
        let volume = filled.min(domain) + (extended - domain);
        let particles = volume / (lattice.volume_factor() * dp.powi(d as i32));
        let neighbours = match d {
            2 => std::f64::consts::PI * re * re,
            _ => 4.0 / 3.0 * std::f64::consts::PI * re.powi(3),
        } / (lattice.volume_factor() * dp.powi(d as i32));
        let ranks = ranks.max(1);
        Ok(Sizing {
            particles,
            neighbours,
            counts: None,
            ranks,
            startup_bytes: particles / ranks as f64 * STARTUP_BYTES_PER_SITE as f64,
            run_bytes: particles / ranks as f64
                * bytes_per_particle(neighbours, amg(case, particles)),
            limit: memory_limit(case, ranks),
        })
    }

    /// The sizing with the exact counts (fluid names in the case's order) in place of the
    /// estimate; `bytes_per_particle` as for `of`.
    pub fn with_counts(
        mut self,
        counts: SceneCounts,
        names: Vec<String>,
        bytes_per_particle: impl Fn(f64, bool) -> f64,
        case: &Case,
    ) -> Sizing {
        let n = (counts.per_fluid.iter().sum::<usize>() + counts.wall + counts.dummy) as f64;
        self.startup_bytes *= n / self.particles;
        self.run_bytes = n / self.ranks as f64 * bytes_per_particle(self.neighbours, amg(case, n));
        self.particles = n;
        self.counts = Some((counts, names));
        self
    }

    /// "N particles" where counted, "up to N particles" where estimated.
    fn particles_text(&self) -> String {
        match self.counts {
            Some(_) => format!("{:.0} particles", self.particles),
            None => format!("up to {:.3e} particles", self.particles),
        }
    }

    /// The larger of the start-up and the running memory of one rank.
    pub fn need(&self) -> f64 {
        self.startup_bytes.max(self.run_bytes)
    }

    /// An error where the case cannot run: more particles on one rank than its u32 indices
    /// hold, or more memory than a rank may use.
    pub fn refuse(&self) -> Result<(), SimError> {
        // A rank's particles, owned and ghosts, are indexed by u32: its share must fit them.
        let share = self.particles / self.ranks as f64;
        if share >= u32::MAX as f64 {
            let ranks = (self.particles / (u32::MAX - 1) as f64).ceil();
            return Err(SimError::TooBig {
                msg: format!(
                    "{} on {} rank(s) give each rank {share:.3e}, past the {} its u32 \
                     indices hold",
                    self.particles_text(),
                    self.ranks,
                    u32::MAX - 1
                ),
                hint: format!("Run on at least {ranks:.0} ranks, or coarsen particles.spacing"),
            });
        }
        // Snapshots and checkpoints go to their writers by one all-to-all whose counts are
        // MPI's 32-bit integers: a rank's share of records (particles over ranks, by id) must
        // fit them (one rank sends nothing).
        let words = (Particles::<3>::RECORD + 3) as f64;
        let share = self.particles / self.ranks as f64 * words;
        if self.ranks > 1 && share > i32::MAX as f64 {
            let ranks = (self.particles * words / i32::MAX as f64).ceil();
            return Err(SimError::TooBig {
                msg: format!(
                    "{} on {} rank(s) give each rank {share:.3e} words of snapshot and \
                     checkpoint records, past the {} that MPI's 32-bit counts address",
                    self.particles_text(),
                    self.ranks,
                    i32::MAX
                ),
                hint: format!("Run on at least {ranks:.0} ranks"),
            });
        }
        let Some((limit, source)) = &self.limit else {
            return Ok(());
        };
        if self.need() <= *limit {
            return Ok(());
        }
        let ranks = (self.ranks as f64 * self.need() / limit).ceil();
        let hint = format!("Run on at least {ranks:.0} ranks, or coarsen particles.spacing");
        let gib = |b: f64| b / (1u64 << 30) as f64;
        Err(SimError::TooBig {
            msg: format!(
                "{} need about {:.2} GiB on each of {} rank(s) ({:.2} GiB to build the scene, \
                 {:.2} GiB to run), above the {:.2} GiB a rank may use ({source})",
                self.particles_text(),
                gib(self.need()),
                self.ranks,
                gib(self.startup_bytes),
                gib(self.run_bytes),
                gib(*limit)
            ),
            hint,
        })
    }
}

/// Whether `case` at `particles` particles runs with BoomerAMG (`auto` resolved as
/// `Simulation::new` will).
fn amg(case: &Case, particles: f64) -> bool {
    let mut p = case.pressure.clone();
    p.resolve_preconditioner(particles);
    p.preconditioner == crate::pressure::Preconditioner::Boomeramg
}

/// The figure in kB of the line starting with `key` in the Linux file `path` (/proc/meminfo,
/// /proc/self/status); None elsewhere.
pub(crate) fn proc_kib(path: &str, key: &str) -> Option<f64> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .find(|l| l.starts_with(key))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

/// The memory a rank may use: `parallel.memory_per_rank`, else the node's available memory
/// (MemAvailable of /proc/meminfo) over the ranks on this node (the launcher's local size, or
/// all ranks); None where neither is known.
fn memory_limit(case: &Case, ranks: usize) -> Option<(f64, String)> {
    if let Some(g) = case.parallel.memory_per_rank {
        return Some((g * (1u64 << 30) as f64, "parallel.memory_per_rank".into()));
    }
    let kib = proc_kib("/proc/meminfo", "MemAvailable:")?;
    let local = [
        "OMPI_COMM_WORLD_LOCAL_SIZE",
        "MPI_LOCALNRANKS",
        "MV2_COMM_WORLD_LOCAL_SIZE",
    ]
    .iter()
    .find_map(|v| std::env::var(v).ok()?.parse::<usize>().ok())
    .unwrap_or(ranks)
    .max(1);
    Some((
        kib * 1024.0 / local as f64,
        format!("the node's available memory over its {local} rank(s); set parallel.memory_per_rank to change it"),
    ))
}

impl std::fmt::Display for Sizing {
    /// One line for `check`.
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        let gib = |b: f64| b / (1u64 << 30) as f64;
        write!(f, "size before building: {}", self.particles_text())?;
        if let Some((c, names)) = &self.counts {
            let parts: Vec<String> = names
                .iter()
                .zip(&c.per_fluid)
                .map(|(n, k)| format!("{n} {k}"))
                .chain([format!("wall {}", c.wall), format!("dummy {}", c.dummy)])
                .collect();
            write!(f, " ({})", parts.join(", "))?;
        }
        write!(
            f,
            ", {:.0} neighbours each in the bulk; per rank on {} rank(s) {:.3} GiB to build the \
             scene, {:.3} GiB to run",
            self.neighbours,
            self.ranks,
            gib(self.startup_bytes),
            gib(self.run_bytes)
        )?;
        match &self.limit {
            Some((l, source)) => write!(f, "; a rank may use {:.2} GiB ({source})", gib(*l)),
            None => write!(f, "; the memory a rank may use is not known"),
        }
    }
}
