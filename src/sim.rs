//! The time loop. One step reads like the method:
//! predict (viscosity + gravity), migrate / refresh ghosts, neighbour search, collision,
//! number density, pressure solve, correct, statistics, output.

use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;

use crate::checkpoint::Checkpoint;
use crate::collision::Collision;
use crate::comm::{Comm, Reduce};
use crate::config::{
    axis_names, Case, Face, FreeSurface, ShiftingModel, TensionModel, WallPairDensity, WallSurface,
};
use crate::csf::{surface_energies, Csf};
use crate::decomp::{Slabs, DUMMY_LOAD};
use crate::error::SimError;
use crate::halo::{migrate, Halo, Periodic};
use crate::lattice::{Lattice, LatticeConstants};
use crate::multiphase::{
    harmonic_density, interface_counts, nearest_density, smoothed_density, Phases,
};
use crate::neighbor::{build_list, CellGrid, NeighborList};
use crate::output::{prepare_dir, CheckpointExtra, Output, SnapshotData};
use crate::particles::{Kind, Particles, NO_PARTNER};
use crate::pressure::cg::CgWork;
use crate::pressure::gradient::PressureGradient;
use crate::pressure::ppe::{PerPhase, PpeInputs, PpeSystem, NO_CLASS};
use crate::pressure::{
    self, GradientScheme, LaplacianScheme, PpeParams, Preconditioner, SourceScheme,
};
use crate::scene::{Scene, SceneCounts};
use crate::shifting::{ShiftVelocity, Shifting};
use crate::surface_tension::{PotentialTension, TensionInputs};
use crate::timers::{Phase, Timers, PHASES};
use crate::timestep::DtLimits;
use crate::viscosity::{ViscosityMean, ViscosityModel, ViscousStress};
use crate::walls::WallFriction;
use crate::Vector;

/// Particles are re-sorted by cell every this many steps, for memory locality.
const REORDER_INTERVAL: u64 = 25;
/// Minimum number of particles a rayon task handles.
const MIN_LEN: usize = 256;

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

/// What `mpsflow check` reports, and the start-up banner of a run.
#[derive(Debug, Clone)]
pub struct CaseReport {
    pub counts: SceneCounts,
    pub lattice: Lattice,
    pub consts: LatticeConstants,
    pub limits: DtLimits,
    pub memory_bytes: usize,
    pub fluid_names: Vec<String>,
    pub particle_volume: f64,
    /// The surface-tension calibration: S (the plane sum of phi) and the pair tensions.
    pub tension: Option<TensionReport>,
    /// The PPE Laplacian and its constant C [1/m^2].
    pub laplacian: (LaplacianScheme, f64),
    /// A wall particle's number-density deficit pulls (`Simulation::wall_suction`).
    pub wall_suction: bool,
}

#[derive(Debug, Clone)]
pub struct TensionReport {
    /// "potential" or "csf".
    pub model: &'static str,
    /// CSF: (fluid, surface energy sigma' [N/m]).
    pub energies: Vec<(String, f64)>,
    /// Bulk threshold and outer-layer number density of the band.
    pub n_b: f64,
    pub n_1: f64,
    /// Band sum S [m in 3D, m^2 in 2D].
    pub band_sum: f64,
    /// (fluid a, fluid b, sigma_ab [N/m], share carried by a [N/m]); a == b: against void.
    pub pairs: Vec<(String, String, f64, f64)>,
}

impl CaseReport {
    pub fn print(&self, case: &Case) {
        let dp = case.particles.spacing;
        println!(
            "case \"{}\": {}D, lattice {}, d_p = {dp} m, r_e = {} d_p",
            case.name,
            case.dim,
            self.lattice.name(),
            case.particles.support
        );
        println!(
            "lattice constants (interior particle): n0 = {:.4}, N0 = {}, lambda = {:.4} d_p^2",
            self.consts.n0,
            self.consts.count0,
            self.consts.lambda / (dp * dp)
        );
        if let Some(name) = &case.preset {
            let set: Vec<String> = crate::preset::effective(case)
                .into_iter()
                .map(|(k, v, from_preset)| {
                    let by = if from_preset { "" } else { " (the case's own)" };
                    format!("{k} = {v}{by}")
                })
                .collect();
            println!("preset: {name}: {}", set.join(", "));
        }
        let (lap, c) = self.laplacian;
        println!(
            "PPE Laplacian: {} (C = {:.4} / d_p^2)",
            lap.name(),
            c * dp * dp
        );
        let pr = &case.pressure;
        match pr.gamma_dt {
            Some(t) => println!(
                "PPE source: {}, gamma = {} at dt = {t:e} s, scaled by (dt / {t:e} s)^2 (at most 1)",
                pr.source, pr.gamma
            ),
            None => println!("PPE source: {}, gamma = {} at every step", pr.source, pr.gamma),
        }
        let bits = match (pr.reproducible, pr.preconditioner) {
            (true, Preconditioner::Jacobi | Preconditioner::TwoLevelAdditive) => {
                "results bit-identical on any number of ranks and threads"
            }
            (true, _) => "results depend on the number of ranks, not of threads",
            (false, _) => "f64 sums: results bit-identical for a given number of ranks",
        };
        println!(
            "CG: preconditioner {}, tolerance {:e}; {bits}",
            pr.preconditioner, pr.tolerance
        );
        let mus: Vec<f64> = case
            .fluids
            .iter()
            .filter(|f| !f.is_void())
            .map(|f| f.density * f.viscosity)
            .collect();
        if mus.iter().any(|&m| m != mus[0]) {
            let mean = case.physics.viscosity_mean;
            println!(
                "viscosity between fluids: {} mean of the dynamic viscosities; the viscous \
                 limit takes nu = {:.4e} m^2/s (half a neighbourhood across the stiffest pair)",
                mean.name(),
                crate::timestep::viscous_nu(&case.fluids, mean)
            );
            println!(
                "stress of the viscous term: {}",
                if case.physics.viscous_stress == ViscousStress::Full {
                    "div(mu (grad u + grad u^T)), the transpose term at the interfaces \
                     (physics.viscous_stress = \"full\")"
                } else {
                    "div(mu grad u), the Laplacian alone (physics.viscous_stress = \"laplacian\")"
                }
            );
        }
        if !case.walls.faces.is_empty() {
            println!(
                "walls: {}",
                if case.walls.suction {
                    "a wall's number-density deficit pulls, as seed eq. 9 has it (walls.suction \
                     = true)"
                } else if self.wall_suction {
                    "a wall's number-density deficit pulls, as seed eq. 9 has it (no free-surface \
                     judgement: particles fill the domain)"
                } else {
                    "a wall's number-density term keeps its compression part only (free \
                     surface judged, walls.suction = false)"
                }
            );
            if case.fluids.len() > 1 {
                println!(
                    "walls: density in the pair coefficient: {}",
                    match case.walls.pair_density {
                        WallPairDensity::Fluid => {
                            "each fluid neighbour's own (walls.pair_density = \"fluid\")"
                        }
                        WallPairDensity::Harmonic => {
                            "the harmonic mean of the wall's fluid neighbours' \
                             (walls.pair_density = \"harmonic\")"
                        }
                        WallPairDensity::Nearest => {
                            "the wall's nearest fluid neighbour's \
                             (walls.pair_density = \"nearest\")"
                        }
                        WallPairDensity::PerPhase => {
                            "each phase's own, with one wall pressure per phase \
                             (walls.pair_density = \"per_phase\")"
                        }
                    }
                );
            }
        }
        let on = |b: bool| if b { "on" } else { "off" };
        println!(
            "pressure gradient: {}, correction {} (on free-surface particles: {}); free surface \
             beta = {}{}",
            pr.gradient,
            on(pr.gradient_correction),
            on(pr.gradient_correction && case.surface_correction()),
            pr.surface_beta,
            if pr.surface_density > 0.0 {
                format!(", or n < {} n0", pr.surface_density)
            } else {
                String::new()
            }
        );
        let sh = &case.shifting;
        if sh.model != ShiftingModel::Off {
            match sh.dt {
                Some(t) => println!(
                    "shifting: {}, A = {} at dt = {t:e} s, scaled by dt / {t:e} s (at most 1)",
                    sh.model, sh.coefficient
                ),
                None => println!(
                    "shifting: {}, A = {} at every step",
                    sh.model, sh.coefficient
                ),
            }
            println!(
                "shifting: velocity {}",
                if sh.velocity == ShiftVelocity::Taylor {
                    "corrected to the new position, du = grad(u) dr (shifting.velocity = \"taylor\")"
                } else {
                    "carried unchanged (shifting.velocity = \"carry\")"
                }
            );
        }
        let col = &case.collision;
        if col.enabled {
            println!(
                "collision: distance {} d_p, restitution {}, overlap push {}",
                col.distance,
                col.restitution,
                if col.overlap > 0.0 {
                    format!("to {} d_p", col.overlap)
                } else {
                    "off".to_string()
                }
            );
        } else {
            println!("collision: off");
        }
        println!("particles:");
        for (name, n) in self.fluid_names.iter().zip(&self.counts.per_fluid) {
            println!("  fluid {name:<16} {n:>12}");
        }
        println!("  wall                   {:>12}", self.counts.wall);
        println!("  dummy                  {:>12}", self.counts.dummy);
        println!("  total                  {:>12}", self.total());
        println!(
            "volume per particle: {:.4e} m^{}",
            self.particle_volume, case.dim
        );
        println!(
            "memory estimate: {:.1} MiB ({:.0} bytes per particle)",
            self.memory_bytes as f64 / (1 << 20) as f64,
            self.memory_bytes as f64 / self.total().max(1) as f64
        );
        let l = &self.limits;
        let show = |x: f64| {
            if x.is_finite() {
                format!("{x:.3e} s")
            } else {
                "none".to_string()
            }
        };
        if let Some(t) = self.tension.as_ref().filter(|t| t.model == "csf") {
            println!("surface tension (CSF, Brackbill et al. 1992): surface energies sigma' (sigma_ab = sigma'_a + sigma'_b)");
            for (a, e) in &t.energies {
                println!("  {a:<33} sigma' {e:.4e} N/m");
            }
            for (a, b, sigma, _) in t.pairs.iter().filter(|p| p.0 != p.1) {
                println!("  {:<33} sigma {sigma:.4e} N/m", format!("{a} / {b}"));
            }
        }
        if let Some(t) = self.tension.as_ref().filter(|t| t.model == "potential") {
            let unit = if case.dim == 3 { "m" } else { "m^2" };
            println!(
                "surface tension (potential model): band below n = {:.4} (outer layer {:.4}), band sum S = {:.4e} {unit} = {:.4} d_p^{}, C = sigma / S = {:.4e} sigma",
                t.n_b,
                t.n_1,
                t.band_sum,
                t.band_sum / dp.powi(4 - case.dim as i32),
                4 - case.dim,
                1.0 / t.band_sum
            );
            for (a, b, sigma, share) in &t.pairs {
                if a == b {
                    println!("  {a:<33} sigma {sigma:.4e} N/m against void");
                } else {
                    println!(
                        "  {:<33} sigma {sigma:.4e} N/m, carried {share:.4e} by {a}, {:.4e} by {b}",
                        format!("{a} / {b}"),
                        sigma - share
                    );
                }
            }
        }
        println!("time-step limits:");
        println!("  CFL (at rest: none)    {}", show(l.cfl));
        println!("  viscous                {}", show(l.viscous));
        println!("  body force             {}", show(l.body_force));
        println!("  capillary              {}", show(l.capillary));
        println!("  dt_max                 {}", show(l.dt_max));
        println!(
            "  derived dt             {} (set by {})",
            show(l.dt()),
            l.binding()
        );
    }

    pub fn total(&self) -> usize {
        self.counts.per_fluid.iter().sum::<usize>() + self.counts.wall + self.counts.dummy
    }
}

/// End-of-run figures.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Summary {
    pub wall_seconds: f64,
    pub steps: u64,
    pub time: f64,
    pub particles: usize,
    pub fluid_particles: usize,
    pub ranks: usize,
    pub threads: usize,
    pub cg_mean_iterations: f64,
    pub cg_max_iterations: usize,
    pub cg_matvec_gbytes_per_s: f64,
    pub neighbours_per_particle: f64,
    /// Microseconds per particle-step, by phase key, plus "total" and "non_pressure".
    pub us_per_particle_step: std::collections::BTreeMap<String, f64>,
    pub snapshots: usize,
    pub output_bytes: u64,
    /// Times the slabs were re-cut.
    pub rebalances: u64,
    /// Particle-steps whose velocity the collision model changed.
    pub collisions: u64,
    /// Particle-steps the collision model moved apart from an overlapping neighbour.
    pub overlap_pushes: u64,
    pub per_rank: Vec<RankFigures>,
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
}

pub struct Simulation<const D: usize> {
    case: Case,
    p: Particles<D>,
    /// Per-phase wall rows (`walls.pair_density = "per_phase"`).
    per_phase: Option<PerPhase>,
    /// Local index (owned or ghost) of each owned dummy's wall partner, else u32::MAX.
    partner_local: Vec<u32>,
    slabs: Slabs,
    halo: Halo,
    periodic: Periodic,
    /// Global particle count (fixed).
    total: u64,
    /// Halo depth of wall particles (deep enough for every dummy to see its partner) and
    /// of all others (r_e).
    depth_wall: f64,
    depth: f64,
    rebalances: u64,
    /// Particle-steps changed by the collision model: velocity exchanges, overlap pushes.
    collided: u64,
    pushed: u64,
    ghost_sum: u64,
    /// An error of rank 0's output, raised at the next agreement point.
    pending: Option<SimError>,
    /// Density of each particle: its fluid's, or smoothed where fluids meet.
    rho: Vec<f64>,
    /// The fluid density of each particle (walls: the first fluid's), when smoothing.
    rho0: Vec<f64>,
    mu: Vec<f64>,
    phases: Phases,
    tension: Option<PotentialTension>,
    csf: Option<Csf>,
    /// Which walls are free-slip (walls.rs).
    friction: WallFriction<D>,
    /// Particle shifting after the correction (shifting.rs), if on.
    shifting: Option<Shifting>,
    /// Colour normals of each of the CSF's fluids, on owned and ghost particles.
    normals: Vec<Vec<Vector<D>>>,
    /// Each particle's band weight and tension (`PotentialTension::particle_band`).
    band: Vec<f64>,
    sigma: Vec<f64>,
    /// Interface particles of each fluid pair at the start (seed eq. 16's A0).
    area0: Vec<u64>,
    /// Every face is walled or periodic: without void inside, the PPE has no Dirichlet row
    /// and fixes the pressure only up to a constant.
    closed_domain: bool,
    /// This step's PPE had no Dirichlet row (see `project_rhs`): its global row count.
    ppe_pure_neumann: Option<u64>,
    /// The free-surface judgement is on (`pressure.free_surface`).
    free_surface: bool,
    nd: Vec<f64>,
    div: Vec<f64>,
    surface: Vec<bool>,
    scratch: Vec<Vector<D>>,
    /// Collision displacements.
    scratch_dx: Vec<Vector<D>>,
    list: NeighborList,
    ppe: PpeSystem,
    cg_ws: CgWork,
    x: Vec<f64>,
    consts: LatticeConstants,
    lattice: Lattice,
    re: f64,
    volume: f64,
    g: Vector<D>,
    faces: Vec<Face>,
    nu_max: f64,
    grad: GradientScheme,
    source: SourceScheme,
    /// The PPE's Laplacian and its constant C [1/m^2].
    laplacian: LaplacianScheme,
    /// Pair viscosity between fluids (`physics.viscosity_mean`).
    viscosity_mean: ViscosityMean,
    /// `physics.viscous_stress`.
    viscous_stress: ViscousStress,
    c_ppe: f64,
    precond: Preconditioner,
    /// The unknowns' boxes of the global coarse space (`two_level_additive` only) and the
    /// side of the finest boxes [m].
    boxes: pressure::Boxes,
    box_side: f64,
    collision: Option<Collision>,
    pub time: f64,
    pub step: u64,
    pub timers: Timers,
    cg_iter_sum: u64,
    cg_iter_max: usize,
    cg_matvec_s: f64,
    cg_matvec_bytes: f64,
    /// Seconds building the additive preconditioner's coarse space (within the CG phase).
    cg_coarse_s: f64,
    last_cg: (usize, f64),
    last_dt: f64,
    /// Copy the owned positions at this step's neighbour search (a checkpoint follows).
    keep_search: bool,
    search_copy: Vec<Vector<D>>,
    /// Set by `restore`: where the run loop's output schedule resumes.
    resume: Option<Resume>,
}

/// This rank's share of a checkpoint's rows (rows lo.. hold ids lo..; `chunk` rows a rank).
struct RowShare {
    lo: usize,
    chunk: usize,
    rows: crate::checkpoint::Rows,
}

/// The output schedule of a restarted run (checkpoint.rs).
#[derive(Debug, Clone, Copy)]
struct Resume {
    next_output: f64,
    next_checkpoint: f64,
    snapshots: usize,
}

/// Estimated bytes per particle of all solver arrays, given the neighbours per particle.
fn bytes_per_particle<const D: usize>(neighbours: f64) -> f64 {
    // The per-particle arrays of every run: partner_local, rho, mu, nd, div, surface, scratch.
    let arrays = Particles::<D>::BYTES_PER_PARTICLE + 4 + 8 + 8 + 8 + 8 + 1 + 8 * D;
    let list = 8.0 + 4.0 * neighbours;
    let matrix = 8.0 + 12.0 * neighbours + 8.0 + 8.0 + 8.0 + 4.0;
    let cg = 5.0 * 8.0;
    arrays as f64 + list + matrix + cg
}

impl<const D: usize> Simulation<D> {
    /// Builds the case's particles and distributes them over the ranks of `comm` in
    /// balanced z-slabs. Collective.
    pub fn new(case: Case, comm: &Comm) -> Result<Simulation<D>, SimError> {
        let scene = Scene::<D>::build(&case)?;
        let lattice = scene.lattice;
        let dp = case.particles.spacing;
        let re = case.support_radius();
        let consts = LatticeConstants::compute::<D>(lattice, dp, re);
        let volume = lattice.volume_factor() * dp.powi(D as i32);
        let mut particles = scene.particles;
        // Partners by global id (ids are the scene's indices); the vertical reach of a
        // dummy to its partner sets the halo depth of walls.
        let mut reach: f64 = 0.0;
        for (i, &w) in scene.partner.iter().enumerate() {
            if w != u32::MAX {
                let w = w as usize;
                particles.partner[i] = particles.id[w];
                reach = reach.max((particles.pos[i][D - 1] - particles.pos[w][D - 1]).abs());
            }
        }
        let total = particles.len() as u64;
        let depth = re * (1.0 + 1e-9);
        let depth_wall = re.max(reach) * (1.0 + 1e-9);
        // Every rank builds the same scene; each contributes every size-th particle to the
        // histogram the cuts come from, then keeps its own slab.
        let (rank, size) = (comm.rank(), comm.size());
        let picked: Vec<usize> = (rank..particles.len()).step_by(size).collect();
        let zs: Vec<f64> = picked.iter().map(|&i| particles.pos[i][D - 1]).collect();
        let kinds: Vec<Kind> = picked.iter().map(|&i| particles.kind[i]).collect();
        let slabs = Slabs::balanced(comm, &zs, |k| load_of(kinds[k]), depth_wall)?;
        let keep: Vec<bool> = particles
            .pos
            .iter()
            .map(|x| slabs.owner(x[D - 1]) == rank)
            .collect();
        particles.retain_owned(&keep);
        let n = particles.len();
        let axes = case.periodic_axes();
        let periodic = Periodic {
            axes,
            lo: case.domain.lo.clone(),
            hi: case.domain.hi.clone(),
        };
        let gv = case.gravity();
        let mut g = Vector::<D>::zeros();
        for k in 0..D {
            g[k] = gv[k];
        }
        let viscosity_mean = case.physics.viscosity_mean;
        let viscous_stress = case.physics.viscous_stress;
        let nu_max = crate::timestep::viscous_nu(&case.fluids, viscosity_mean);
        let phases = Phases::from_case(&case);
        let csf = if case.surface_tension.model == TensionModel::Csf {
            // Phases: each liquid, and all gases together.
            let n = case.fluids.len();
            let mut phase = vec![0usize; n];
            let mut rep: Vec<usize> = Vec::new();
            let mut gas_phase = None;
            for (f, ph) in phase.iter_mut().enumerate() {
                // A void (no particles) joins the gas phase only to have a place; it has no
                // particles, and config refuses a tension that would face it under CSF.
                *ph = if phases.gas[f] || phases.void[f] {
                    *gas_phase.get_or_insert_with(|| {
                        rep.push(f);
                        rep.len() - 1
                    })
                } else {
                    rep.push(f);
                    rep.len() - 1
                };
            }
            let np = rep.len();
            let pair = |a: usize, b: usize| {
                if a == b {
                    case.fluids[rep[a]].surface_tension
                } else {
                    case.pair_tension(rep[a], rep[b])
                }
            };
            let e = if np == 2 {
                let t = pair(0, 1);
                let g = |f: usize| phases.gas[f] || phases.void[f];
                match (g(rep[0]), g(rep[1])) {
                    (true, false) => vec![0.0, t],
                    (false, true) => vec![t, 0.0],
                    _ => vec![0.5 * t, 0.5 * t],
                }
            } else {
                surface_energies(np, &pair)
            };
            let energies: Vec<(usize, f64)> = e
                .into_iter()
                .enumerate()
                .filter(|(_, s)| *s != 0.0)
                .collect();
            (!energies.is_empty()).then_some(Csf {
                phase_density: rep.iter().map(|&f| phases.density[f]).collect(),
                phase,
                energies,
                l0: dp,
                re,
                n0: consts.n0,
                curvature: case.surface_tension.curvature,
            })
        } else {
            None
        };
        let tension = if case.surface_tension.model == TensionModel::Potential {
            let own: Vec<f64> = case.fluids.iter().map(|f| f.surface_tension).collect();
            let pair = |a: usize, b: usize| case.pair_tension(a, b);
            PotentialTension::new::<D>(
                lattice,
                dp,
                re,
                volume,
                case.surface_tension.band,
                &TensionInputs {
                    gas: &phases.gas,
                    own: &own,
                    density: &phases.density,
                    tension: &pair,
                },
            )
        } else {
            None
        };
        let faces = case.faces()?;
        let grad = case.pressure.gradient;
        let source = case.pressure.source;
        let laplacian = case.pressure.laplacian;
        let c_ppe = laplacian.constant::<D>(lattice, &consts, dp, re);
        let precond = case.pressure.preconditioner;
        let collision = case.collision.enabled.then_some(Collision {
            distance: case.collision.distance * dp,
            restitution: case.collision.restitution,
            overlap: case.collision.overlap * dp,
        });
        let mut sim = Simulation {
            p: particles,
            partner_local: Vec::new(),
            per_phase: None,
            slabs,
            halo: Halo::default(),
            periodic,
            total,
            depth_wall,
            depth,
            rebalances: 0,
            collided: 0,
            pushed: 0,
            ghost_sum: 0,
            pending: None,
            rho: Vec::new(),
            rho0: Vec::new(),
            mu: Vec::new(),
            phases,
            tension,
            csf,
            friction: WallFriction::new(&case.walls, &case.domain, case.particles.spacing)?,
            shifting: (case.shifting.model == ShiftingModel::Lind).then_some(Shifting {
                coefficient: case.shifting.coefficient,
                dp,
                re,
                n0: consts.n0,
                velocity: case.shifting.velocity,
            }),
            normals: Vec::new(),
            band: Vec::new(),
            sigma: Vec::new(),
            area0: Vec::new(),
            closed_domain: false,
            boxes: pressure::Boxes {
                dim: D,
                keys: Vec::new(),
            },
            box_side: pressure::coarse::Boxes::side(
                case.particles.spacing,
                &case.domain.lo,
                &case.domain.hi,
            ),
            ppe_pure_neumann: None,
            free_surface: true,
            nd: vec![0.0; n],
            div: vec![0.0; n],
            surface: vec![false; n],
            scratch: vec![Vector::<D>::zeros(); n],
            scratch_dx: vec![Vector::<D>::zeros(); n],
            list: NeighborList::default(),
            ppe: PpeSystem::default(),
            cg_ws: CgWork::default(),
            x: Vec::new(),
            consts,
            lattice,
            re,
            volume,
            g,
            faces,
            nu_max,
            grad,
            source,
            laplacian,
            viscosity_mean,
            viscous_stress,
            c_ppe,
            precond,
            collision,
            time: 0.0,
            step: 0,
            timers: Timers::default(),
            cg_iter_sum: 0,
            cg_iter_max: 0,
            cg_matvec_s: 0.0,
            cg_matvec_bytes: 0.0,
            cg_coarse_s: 0.0,
            last_cg: (0, 0.0),
            last_dt: 0.0,
            keep_search: false,
            search_copy: Vec::new(),
            resume: None,
            case,
        };
        sim.closed_domain = (0..D).all(|k| {
            sim.periodic.axes[k]
                || (sim.faces.contains(&Face {
                    axis: k,
                    high: false,
                }) && sim.faces.contains(&Face {
                    axis: k,
                    high: true,
                }))
        });
        sim.free_surface = match sim.case.pressure.free_surface {
            FreeSurface::On => true,
            FreeSurface::Off => false,
            FreeSurface::Auto => !(sim.closed_domain && sim.phases.gas.iter().any(|&g| g)),
        };
        if sim.case.walls.pair_density == WallPairDensity::PerPhase {
            sim.per_phase = Some(PerPhase::new(&sim.phases.density, sim.g.as_slice()));
        }
        sim.reorder();
        let r = sim.layout(comm);
        agree(comm, r)?;
        sim.search();
        sim.smooth_density(comm);
        // The first cut weighed particles by kind; now that every particle has its
        // neighbours, cut again by work (whatever the imbalance: it costs one search).
        if comm.size() > 1 && sim.rebalance(comm, true)? {
            let ring = sim.periodic.ring(comm.size());
            migrate(&mut sim.p, &sim.slabs, comm, sim.total, ring)?;
            sim.reorder();
            let r = sim.layout(comm);
            agree(comm, r)?;
            sim.search();
            sim.smooth_density(comm);
        }
        sim.ghost_sum = sim.halo.ghosts() as u64;
        sim.area0 = sim.interface_totals(comm);
        Ok(sim)
    }

    /// Builds the ghost layer over the owned particles and sizes every per-particle array
    /// for owned + ghost particles. Collective.
    fn layout(&mut self, comm: &Comm) -> Result<(), SimError> {
        let (dw, d) = (self.depth_wall, self.depth);
        self.halo
            .build(&mut self.p, &self.slabs, &self.periodic, comm, |k| {
                if k == Kind::Wall {
                    dw
                } else {
                    d
                }
            });
        let n = self.p.len();
        self.ghost_sum += self.halo.ghosts() as u64;
        let ph = &self.phases;
        self.rho.clear();
        self.rho
            .extend(self.p.fluid.iter().map(|&f| ph.density[f.max(0) as usize]));
        if ph.wall_smoothing {
            self.rho0.clear();
            self.rho0.extend_from_slice(&self.rho);
        }
        self.mu.clear();
        self.mu.extend(
            self.p
                .fluid
                .iter()
                .map(|&f| ph.dynamic_viscosity[f.max(0) as usize]),
        );
        self.nd.resize(n, 0.0);
        self.div.resize(n, 0.0);
        self.surface.resize(n, false);
        self.scratch.resize(n, Vector::<D>::zeros());
        self.scratch_dx.resize(n, Vector::<D>::zeros());
        // Each owned dummy's partner, among the local (owned or ghost) walls; of several
        // copies (periodic images share the id), the nearest.
        let mut walls: std::collections::HashMap<u64, Vec<u32>> = Default::default();
        for i in (0..n).filter(|&i| self.p.kind[i] == Kind::Wall) {
            walls.entry(self.p.id[i]).or_default().push(i as u32);
        }
        self.partner_local.clear();
        for i in 0..self.p.n_owned {
            let w = self.p.partner[i];
            let x = self.p.pos[i];
            let pos = &self.p.pos;
            self.partner_local.push(if w == NO_PARTNER {
                u32::MAX
            } else {
                let nearest = walls.get(&w).and_then(|c| {
                    c.iter().copied().min_by(|&a, &b| {
                        let da = (pos[a as usize] - x).norm_squared();
                        let db = (pos[b as usize] - x).norm_squared();
                        da.total_cmp(&db)
                    })
                });
                match nearest {
                    Some(j) => j,
                    None => {
                        return Err(SimError::Internal(format!(
                            "the wall partner (id {w}) of dummy particle id {} is not in the halo of rank {}",
                            self.p.id[i],
                            comm.rank()
                        )))
                    }
                }
            });
        }
        Ok(())
    }

    /// The smoothed density (multiphase.rs) of the owned fluid and wall particles, then of
    /// the ghosts. Needs the neighbour list. Nothing to do with one density. Collective.
    fn smooth_density(&mut self, comm: &Comm) {
        if !self.phases.wall_smoothing {
            return;
        }
        let fluids_too = self.phases.smoothing;
        let rule = self.case.walls.pair_density;
        let n_owned = self.p.n_owned;
        let (pos, kind, rho0, list, re) =
            (&self.p.pos, &self.p.kind, &self.rho0, &self.list, self.re);
        self.rho[..n_owned]
            .par_iter_mut()
            .enumerate()
            .with_min_len(MIN_LEN)
            .for_each(|(i, r)| {
                if kind[i] == Kind::Wall && rule == WallPairDensity::Harmonic {
                    *r = harmonic_density(i, pos, kind, rho0, list, re);
                } else if kind[i] == Kind::Wall && rule == WallPairDensity::Nearest {
                    *r = nearest_density(i, pos, kind, rho0, list, re);
                } else if kind[i] == Kind::Wall || (fluids_too && kind[i] == Kind::Fluid) {
                    *r = smoothed_density(i, pos, kind, rho0, list, re);
                }
            });
        self.halo.forward(comm, n_owned, &mut self.rho);
    }

    /// Interface particles of every fluid pair (Phases::pairs order), over all ranks
    /// (seed eqs. 11 and 16). Needs the neighbour list. Collective when there are pairs.
    fn interface_totals(&self, comm: &Comm) -> Vec<u64> {
        let pairs = self.phases.pairs();
        if pairs.is_empty() {
            return Vec::new();
        }
        let nf = self.phases.len();
        let beta = self.case.surface_tension.beta * self.consts.count0 as f64;
        let (pos, kind, fluid, list, re) = (
            &self.p.pos,
            &self.p.kind,
            &self.p.fluid,
            &self.list,
            self.re,
        );
        // counts[a * nf + b]: particles of a on its interface with b.
        let counts = (0..self.p.n_owned)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| kind[i] == Kind::Fluid)
            .fold(
                || (vec![0u64; nf * nf], vec![false; nf]),
                |(mut c, mut seen), i| {
                    let a = fluid[i] as usize;
                    interface_counts(
                        i,
                        pos,
                        kind,
                        fluid,
                        list,
                        re,
                        beta,
                        &mut seen,
                        &mut c[a * nf..(a + 1) * nf],
                    );
                    (c, seen)
                },
            )
            .map(|(c, _)| c)
            .reduce(
                || vec![0u64; nf * nf],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        let local: Vec<u64> = pairs
            .iter()
            .map(|&(a, b)| counts[a * nf + b] + counts[b * nf + a])
            .collect();
        comm.sum_u64s(&local)
    }

    /// The work of owned particle i for the balance: its neighbour count (the search, the
    /// number density, its PPE row and its gradient all walk that list) plus DUMMY_LOAD, so
    /// that a dummy (no list of its own) counts little. Needs the list of the owned set.
    fn work(&self, i: usize) -> f64 {
        DUMMY_LOAD + self.list.of(i).len() as f64
    }

    /// This rank's load for balancing.
    fn load(&self) -> f64 {
        (0..self.p.n_owned).map(|i| self.work(i)).sum()
    }

    /// Whether a wall particle's number-density deficit enters its PPE source (seed eq. 9
    /// as written): with `walls.suction`, or where no free surface is judged (a domain
    /// filled with particles: a deficit there is a density error). Where one is, only a
    /// wall's excess enters: next to void its deficit is geometry, and a wall above the
    /// water line or at a container's edge would pull fluid toward it.
    pub fn wall_suction(&self) -> bool {
        self.case.walls.suction || !self.free_surface
    }

    /// Counts over all ranks. Collective.
    pub fn report(&self, comm: &Comm) -> CaseReport {
        let mut scene_counts = SceneCounts::of(&self.p, self.case.fluids.len());
        for c in scene_counts.per_fluid.iter_mut() {
            *c = comm.sum_u64(*c as u64) as usize;
        }
        scene_counts.wall = comm.sum_u64(scene_counts.wall as u64) as usize;
        scene_counts.dummy = comm.sum_u64(scene_counts.dummy as u64) as usize;
        let owned = comm.sum_u64(self.p.n_owned as u64);
        let nb = comm.sum_u64(self.list.indices.len() as u64) as f64 / owned.max(1) as f64;
        let n = owned as usize;
        CaseReport {
            counts: scene_counts,
            lattice: self.lattice,
            consts: self.consts,
            limits: DtLimits::new(
                &self.case.time,
                self.case.particles.spacing,
                crate::timestep::capillary_time(&self.case),
                0.0,
                self.nu_max,
                self.g.norm(),
            ),
            memory_bytes: (bytes_per_particle::<D>(nb) * n as f64) as usize,
            fluid_names: self
                .case
                .fluids
                .iter()
                .map(|f| {
                    if f.is_void() {
                        format!("{} (void)", f.name)
                    } else {
                        f.name.clone()
                    }
                })
                .collect(),
            particle_volume: self.volume,
            laplacian: (self.laplacian, self.c_ppe),
            tension: self
                .csf
                .as_ref()
                .map(|c| {
                    let ph = &self.phases;
                    let mut pairs = Vec::new();
                    for (a, b) in ph.pairs() {
                        {
                            pairs.push((
                                ph.names[a].clone(),
                                ph.names[b].clone(),
                                ph.pair_tension(a, b),
                                0.0,
                            ));
                        }
                    }
                    TensionReport {
                        model: "csf",
                        energies: c
                            .energies
                            .iter()
                            .map(|&(a, e)| {
                                let names: Vec<&str> = (0..ph.len())
                                    .filter(|&f| c.phase[f] == a)
                                    .map(|f| ph.names[f].as_str())
                                    .collect();
                                (names.join(" + "), e)
                            })
                            .collect(),
                        n_b: 0.0,
                        n_1: 0.0,
                        band_sum: 0.0,
                        pairs,
                    }
                })
                .or_else(|| {
                    self.tension.as_ref().map(|t| {
                        let ph = &self.phases;
                        let mut pairs = Vec::new();
                        for a in (0..ph.len()).filter(|&a| !ph.void[a]) {
                            for b in (a..ph.len()).filter(|&b| !ph.void[b]) {
                                let sigma = if a == b {
                                    if ph.gas[a] {
                                        0.0
                                    } else {
                                        self.case.fluids[a].surface_tension
                                    }
                                } else {
                                    ph.pair_tension(a, b)
                                };
                                let share = if a == b { sigma } else { t.share(a, b) };
                                pairs.push((
                                    ph.names[a].clone(),
                                    ph.names[b].clone(),
                                    sigma,
                                    share,
                                ));
                            }
                        }
                        TensionReport {
                            model: "potential",
                            energies: Vec::new(),
                            n_b: t.n_b,
                            n_1: t.band.n_1,
                            band_sum: t.band.sum,
                            pairs,
                        }
                    })
                }),
            wall_suction: self.wall_suction(),
        }
    }

    /// Sorts the owned particles by cell for memory locality (ghosts must be dropped first;
    /// `layout` rebuilds the derived arrays).
    fn reorder(&mut self) {
        self.p.truncate_to_owned();
        let grid = CellGrid::build(&self.p.pos, &self.p.id, self.re);
        let perm = grid.cell_order(self.p.n_owned);
        self.p.permute(&perm);
    }

    fn search(&mut self) {
        let grid = CellGrid::build(&self.p.pos, &self.p.id, self.re);
        // Dummy particles need no neighbours of their own: they only serve as neighbours.
        // Nor does a dry wall particle where the free surface is judged by the walls' fluid
        // side: with no fluid particle in its neighbour cells (none within r_e) it is
        // free-surface (p = 0): its fluid count, zero, is below `surface_beta` (> 0, checked
        // by the case) times the part of N0 that its walls and dummies leave, which is not
        // empty next to the dry inside of the domain. No kernel reads anything else from
        // its row: its number density enters no PPE row, its divergence is zero and its
        // smoothed density is its own. So it gets an empty row, the same run bit for bit
        // (checked on the dam breaks and tanks), and the dry walls of a dam break cost no
        // search.
        let (pos, kind) = (&self.p.pos, &self.p.kind);
        let wet = (self.free_surface && self.case.walls.surface == WallSurface::FluidSide)
            .then(|| grid.cells_with(|j| kind[j] == Kind::Fluid));
        build_list(
            pos,
            self.p.n_owned,
            self.re,
            &grid,
            &mut self.list,
            |i| match (kind[i], &wet) {
                (Kind::Dummy, _) => false,
                (Kind::Wall, Some(wet)) => grid.near_flagged(&pos[i], wet),
                _ => true,
            },
        );
    }

    fn c_lap(&self) -> f64 {
        2.0 * D as f64 / (self.consts.lambda * self.consts.n0)
    }

    fn fluid_max_speed(&self) -> f64 {
        let (vel, kind) = (&self.p.vel, &self.p.kind);
        (0..self.p.n_owned)
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&i| kind[i] == Kind::Fluid)
            .map(|i| vel[i].norm())
            .reduce(|| 0.0, f64::max)
    }

    /// The time step for the next step, and its limits.
    pub fn limits(&self, comm: &Comm) -> DtLimits {
        let u_max = comm.max(self.fluid_max_speed());
        DtLimits::new(
            &self.case.time,
            self.case.particles.spacing,
            crate::timestep::capillary_time(&self.case),
            u_max,
            self.nu_max,
            self.g.norm(),
        )
    }

    /// Advances one step of length dt.
    pub fn advance(&mut self, dt: f64, comm: &Comm) -> Result<(), SimError> {
        let mut timers = std::mem::take(&mut self.timers);
        let r = self.advance_timed(dt, comm, &mut timers);
        self.timers = timers;
        r
    }

    fn advance_timed(&mut self, dt: f64, comm: &Comm, timers: &mut Timers) -> Result<(), SimError> {
        let n_owned = self.p.n_owned;
        let re = self.re;
        let c_lap = self.c_lap();
        let c_grad = D as f64 / self.consts.n0;

        // 0. The ghosts take the positions and velocities of the last correction.
        timers.time(Phase::Halo, || {
            self.halo
                .forward_vectors(comm, n_owned, &mut self.p.pos, true);
            self.halo
                .forward_vectors(comm, n_owned, &mut self.p.vel, false);
        });

        // 1. Predict: u* = u + dt (nu lap u + g + F_s / m), r* = r + dt u*.
        if let Some(t) = &self.tension {
            timers.time(Phase::Explicit, || {
                let (pos, kind, fluid, list) =
                    (&self.p.pos, &self.p.kind, &self.p.fluid, &self.list);
                self.band.resize(pos.len(), 0.0);
                self.sigma.resize(pos.len(), 0.0);
                self.band[..n_owned]
                    .par_iter_mut()
                    .zip(self.sigma[..n_owned].par_iter_mut())
                    .enumerate()
                    .with_min_len(MIN_LEN)
                    .for_each(|(i, (b, s))| {
                        (*b, *s) = if kind[i] == Kind::Fluid {
                            t.particle_band(i, pos, kind, fluid, list)
                        } else {
                            (0.0, 0.0)
                        };
                    });
            });
            timers.time(Phase::Halo, || {
                self.halo.forward(comm, n_owned, &mut self.band);
                self.halo.forward(comm, n_owned, &mut self.sigma);
            });
        }
        if let Some(csf) = &self.csf {
            let n_all = self.p.len();
            self.normals.resize(csf.energies.len(), Vec::new());
            for (k, &(a, _)) in csf.energies.iter().enumerate() {
                timers.time(Phase::Explicit, || {
                    let (pos, kind, fluid, list) =
                        (&self.p.pos, &self.p.kind, &self.p.fluid, &self.list);
                    let nv = &mut self.normals[k];
                    nv.resize(n_all, Vector::<D>::zeros());
                    nv[..n_owned]
                        .par_iter_mut()
                        .enumerate()
                        .with_min_len(MIN_LEN)
                        .for_each(|(i, n)| {
                            *n = if kind[i] == Kind::Fluid {
                                csf.normal(a, i, pos, kind, fluid, list)
                            } else {
                                Vector::<D>::zeros()
                            };
                        });
                });
                timers.time(Phase::Halo, || {
                    self.halo
                        .forward_vectors(comm, n_owned, &mut self.normals[k], false)
                });
            }
        }
        timers.time(Phase::Explicit, || {
            let (pos, vel, kind, fluid) = (&self.p.pos, &self.p.vel, &self.p.kind, &self.p.fluid);
            let (csf, normals, density) = (self.csf.as_ref(), &self.normals, &self.phases.density);
            let (mu, rho, list, g) = (&self.mu, &self.rho, &self.list, self.g);
            let tension = self.tension.as_ref();
            let friction = &self.friction;
            let (band, sigma) = (&self.band, &self.sigma);
            let visc =
                ViscosityModel::Laplacian(self.viscosity_mean, self.viscous_stress, self.consts.n0);
            self.scratch[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, us)| {
                    *us = if kind[i] == Kind::Fluid {
                        let mut a = visc
                            .acceleration(i, pos, vel, kind, mu, rho, list, c_lap, re, friction);
                        if let Some(t) = tension {
                            a += t.acceleration(i, pos, kind, fluid, band, sigma, list);
                        }
                        if let Some(c) = csf {
                            for (k, &(fa, e)) in c.energies.iter().enumerate() {
                                a += c.acceleration(
                                    fa,
                                    e,
                                    i,
                                    pos,
                                    kind,
                                    fluid,
                                    &normals[k],
                                    density,
                                    list,
                                );
                            }
                        }
                        vel[i] + (a + g) * dt
                    } else {
                        vel[i]
                    };
                });
            self.p.vel[..n_owned].copy_from_slice(&self.scratch[..n_owned]);
            let (vel, kind) = (&self.p.vel, &self.p.kind);
            self.p.pos[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, x)| {
                    if kind[i] == Kind::Fluid {
                        *x += vel[i] * dt;
                    }
                });
        });

        // 2. Domain check, then migration of the particles that left this rank's slab
        //    (after re-cutting the slabs when the load is out of balance).
        timers.time(Phase::Migration, || -> Result<(), SimError> {
            for x in &mut self.p.pos[..n_owned] {
                self.periodic.wrap(x);
            }
            let r = self.check_domain();
            agree(comm, r)?;
            if comm.size() > 1
                && (self.step + 1).is_multiple_of(self.case.parallel.rebalance_interval)
            {
                self.rebalance(comm, false)?;
            }
            let ring = self.periodic.ring(comm.size());
            migrate(&mut self.p, &self.slabs, comm, self.total, ring)?;
            Ok(())
        })?;
        if self.step.is_multiple_of(REORDER_INTERVAL) {
            timers.time(Phase::Search, || self.reorder());
        }

        // 3. New ghost layer, then the neighbour search at the predicted positions.
        timers.time(Phase::Halo, || -> Result<(), SimError> {
            let r = self.layout(comm);
            agree(comm, r)
        })?;
        let n_owned = self.p.n_owned;
        timers.time(Phase::Search, || self.search());
        if self.keep_search {
            self.search_copy.clear();
            self.search_copy.extend_from_slice(&self.p.pos[..n_owned]);
        }
        timers.time(Phase::Density, || self.smooth_density(comm));

        // 4. Collision of too-close pairs.
        if let Some(col) = self.collision {
            timers.time(Phase::Collision, || {
                let (pos, vel, kind, rho, list) = (
                    &self.p.pos,
                    &self.p.vel,
                    &self.p.kind,
                    &self.rho,
                    &self.list,
                );
                let (fluid, gas) = (&self.p.fluid, &self.phases.gas);
                self.scratch[..n_owned]
                    .par_iter_mut()
                    .zip(self.scratch_dx[..n_owned].par_iter_mut())
                    .enumerate()
                    .with_min_len(MIN_LEN)
                    .for_each(|(i, (dv, dx))| {
                        (*dv, *dx) = if kind[i] == Kind::Fluid {
                            col.delta_v(i, pos, vel, kind, rho, fluid, gas, list)
                        } else {
                            (Vector::<D>::zeros(), Vector::<D>::zeros())
                        };
                    });
                for i in 0..n_owned {
                    let (dv, dx) = (self.scratch[i], self.scratch_dx[i]);
                    self.collided += u64::from(dv != Vector::<D>::zeros());
                    self.pushed += u64::from(dx != Vector::<D>::zeros());
                    self.p.vel[i] += dv;
                    self.p.pos[i] += dv * dt + dx;
                }
            });
            timers.time(Phase::Halo, || {
                self.halo
                    .forward_vectors(comm, n_owned, &mut self.p.pos, true);
                self.halo
                    .forward_vectors(comm, n_owned, &mut self.p.vel, false);
            });
        }

        // 5. Number density n*, neighbour count, free surface, divergence of u*.
        timers.time(Phase::Density, || {
            let (pos, vel, kind, list) = (&self.p.pos, &self.p.vel, &self.p.kind, &self.list);
            // Neither a gas particle nor a particle with a gas neighbour is a free-surface
            // (Dirichlet) particle: gas particles cluster and thin out inside a bubble, and
            // a Dirichlet p = 0 in or next to the gas collapses the bubble's pressure. The
            // free surface is that of a liquid (or wall) facing void.
            let (gas, fluid) = (&self.phases.gas, &self.p.fluid);
            let any_gas = gas.iter().any(|&g| g);
            let judge = self.free_surface;
            let beta_n0 = self.case.pressure.surface_beta * self.consts.count0 as f64;
            let beta_nd = self.case.pressure.surface_density * self.consts.n0;
            let fluid_side = self.case.walls.surface == WallSurface::FluidSide;
            let (beta, count0) = (self.case.pressure.surface_beta, self.consts.count0 as f64);
            self.nd[..n_owned]
                .par_iter_mut()
                .zip(self.div[..n_owned].par_iter_mut())
                .zip(self.surface[..n_owned].par_iter_mut())
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, ((n, dv), s))| {
                    let ui = vel[i];
                    let mut nn = 0.0;
                    let mut cc = 0u32;
                    let mut d = 0.0;
                    let mut near_gas = false;
                    let mut solid = 0u32;
                    list.for_each_within(i, pos, re, |j, rij, r2, w| {
                        nn += w;
                        cc += 1;
                        solid += u32::from(kind[j] != Kind::Fluid);
                        d += (vel[j] - ui).dot(&rij) * w / r2;
                        if any_gas && kind[j] == Kind::Fluid {
                            near_gas |= gas[fluid[j] as usize];
                        }
                    });
                    *n = nn;
                    *dv = d * c_grad;
                    let is_gas = kind[i] == Kind::Fluid && gas[fluid[i] as usize];
                    *s = judge
                        && kind[i] != Kind::Dummy
                        && !is_gas
                        && !near_gas
                        && if fluid_side && kind[i] == Kind::Wall {
                            // The fluid side of the neighbourhood against its share of N0.
                            ((cc - solid) as f64) < beta * (count0 - solid as f64)
                        } else {
                            (cc as f64) < beta_n0 || nn < beta_nd
                        };
                });
        });
        timers.time(Phase::Halo, || {
            self.halo.forward_bool(comm, n_owned, &mut self.surface)
        });

        // 6. Pressure Poisson equation: assemble and solve.
        let (div_weight, pnd_weight) = self.source.weights(self.case.pressure.gamma_at(dt));
        let prm = PpeParams {
            c_lap: self.c_ppe,
            laplacian: self.laplacian,
            n0: self.consts.n0,
            div_weight,
            pnd_weight,
            dt,
            alpha: self.case.pressure.compressibility,
            re,
            wall_suction: self.wall_suction(),
            wall_fluid_density: self.case.walls.pair_density == WallPairDensity::Fluid,
        };
        let inp = PpeInputs {
            pos: &self.p.pos,
            kind: &self.p.kind,
            rho: &self.rho,
            surface: &self.surface,
            n: &self.nd,
            div: &self.div,
        };
        if let Some(pp) = self.per_phase.as_mut() {
            // Per-phase walls: each owned wall's classes, then the ghosts' from their owners.
            timers.time(Phase::Assembly, || {
                let (kind, fluid) = (&self.p.kind, &self.p.fluid);
                pp.class.clear();
                pp.class.extend((0..kind.len()).map(|i| {
                    if kind[i] == Kind::Fluid {
                        pp.class_of_fluid[fluid[i] as usize]
                    } else {
                        NO_CLASS
                    }
                }));
                pp.classify(&inp, n_owned, &self.list, re);
            });
            timers.time(Phase::Halo, || {
                self.halo.forward(comm, n_owned, &mut pp.code)
            });
        }
        timers.time(Phase::Assembly, || {
            if let Some(pp) = self.per_phase.as_mut() {
                self.ppe
                    .assemble_per_phase(&inp, n_owned, &self.list, &prm, pp);
            } else {
                self.ppe.assemble(&inp, n_owned, &self.list, &prm);
            }
        });
        timers.time(Phase::Assembly, || {
            self.ppe_pure_neumann = if self.closed_domain && prm.alpha == 0.0 {
                self.project_rhs(comm)
            } else {
                None
            };
            // Warm start: last pressures of the unknowns, then of the ghost unknowns.
            let (pres, po, row_of) = (&self.p.pressure, &self.ppe.particle_of, &self.ppe.row_of);
            self.x.clear();
            self.x.extend(po.iter().map(|&i| pres[i as usize]));
            self.x.extend((n_owned..pres.len()).map(|g| {
                if row_of[g] != u32::MAX {
                    pres[g]
                } else {
                    0.0
                }
            }));
            // The ghost walls' extra columns (per-phase walls).
            if let Some(pp) = &self.per_phase {
                let ghost_extras = &pp.extra[pp.n_extra_owned..];
                self.x
                    .extend(ghost_extras.iter().map(|&(g, _)| pres[g as usize]));
            }
        });
        if self.precond == Preconditioner::TwoLevelAdditive {
            timers.time(Phase::Assembly, || {
                let per = &self.periodic;
                let (pos, side) = (&self.p.pos, self.box_side);
                self.boxes.keys.clear();
                self.boxes
                    .keys
                    .extend(self.ppe.particle_of.iter().map(|&i| {
                        pressure::Boxes::key(
                            pos[i as usize].as_slice(),
                            &per.lo,
                            &per.hi,
                            &per.axes,
                            side,
                        )
                    }));
            });
        }
        let st = timers.time(Phase::Cg, || {
            let (halo, row_of) = (&self.halo, &self.ppe.row_of);
            let nrows = self.ppe.matrix.nrows();
            let per_phase = self.per_phase.as_ref();
            pressure::solve(
                &self.ppe.matrix,
                &self.ppe.rhs,
                &mut self.x,
                self.case.pressure.tolerance,
                self.case.pressure.max_iterations,
                self.precond,
                comm,
                &mut self.cg_ws,
                self.total,
                self.case.pressure.reproducible,
                &self.boxes,
                |v: &mut [f64]| {
                    if let Some(pp) = per_phase {
                        refresh_per_phase(halo, comm, n_owned, row_of, nrows, pp, v);
                        return;
                    }
                    let (rows, ghosts) = v.split_at_mut(nrows);
                    let rows: &[f64] = rows;
                    halo.forward_by(
                        comm,
                        n_owned,
                        |i| {
                            let r = row_of[i];
                            if r == u32::MAX {
                                0.0
                            } else {
                                rows[r as usize]
                            }
                        },
                        |g, val| ghosts[g - n_owned] = val,
                    );
                    // Periodic images: the value of their source (a row or a ghost).
                    for (g, src) in halo.image_pairs(n_owned) {
                        let val = if src >= n_owned {
                            ghosts[src - n_owned]
                        } else {
                            let r = row_of[src];
                            if r == u32::MAX {
                                0.0
                            } else {
                                rows[r as usize]
                            }
                        };
                        ghosts[g - n_owned] = val;
                    }
                },
            )
        });
        if let Some(total_rows) = self.ppe_pure_neumann {
            timers.time(Phase::Cg, || self.zero_mean_solution(comm, total_rows));
        }
        timers.transfer(Phase::Cg, Phase::Halo, st.refresh_seconds);
        self.cg_iter_sum += st.iterations as u64;
        self.cg_iter_max = self.cg_iter_max.max(st.iterations);
        self.cg_matvec_s += st.matvec_seconds;
        self.cg_matvec_bytes += st.matvec_bytes;
        self.cg_coarse_s += st.coarse_seconds;
        self.last_cg = (st.iterations, st.residual);
        if !st.converged {
            return Err(SimError::CgNotConverged {
                step: self.step + 1,
                time: self.time + dt,
                iterations: st.iterations,
                residual: st.residual,
                tolerance: self.case.pressure.tolerance,
            });
        }

        // 7. Correct: u = u* - dt grad(p) / rho, r = r* + dt (u - u*).
        timers.time(Phase::Correct, || {
            self.scatter_pressure(comm);
            let (pos, pres, kind, rho, list) = (
                &self.p.pos,
                &self.p.pressure,
                &self.p.kind,
                &self.rho,
                &self.list,
            );
            let fluid = &self.p.fluid;
            let grad = PressureGradient {
                scheme: self.grad,
                correction: self.case.pressure.gradient_correction,
                surface_correction: self.case.surface_correction(),
                skip_surface_walls: self.case.walls.surface == WallSurface::FluidSide,
                wall_fluid_density: self.case.walls.pair_density == WallPairDensity::Fluid,
                n0: self.consts.n0,
                re,
            };
            let surface = &self.surface;
            let view = self.per_phase.as_ref();
            self.scratch[..n_owned]
                .par_iter_mut()
                .enumerate()
                .with_min_len(MIN_LEN)
                .for_each(|(i, du)| {
                    *du = if kind[i] == Kind::Fluid {
                        grad.velocity_change(
                            dt, i, pos, pres, rho, kind, fluid, surface, list, view,
                        )
                    } else {
                        Vector::<D>::zeros()
                    };
                });
            for i in 0..n_owned {
                let du = self.scratch[i];
                self.p.vel[i] += du;
                self.p.pos[i] += du * dt;
            }
        });
        // 8. Particle shifting (shifting.rs), at the corrected positions of the ghosts too.
        if let Some(sh) = self.shifting {
            let sh = Shifting {
                coefficient: self.case.shifting.coefficient_at(dt),
                ..sh
            };
            let taylor = sh.velocity == ShiftVelocity::Taylor;
            timers.time(Phase::Halo, || {
                self.halo
                    .forward_vectors(comm, n_owned, &mut self.p.pos, true);
                if taylor {
                    self.halo
                        .forward_vectors(comm, n_owned, &mut self.p.vel, false);
                }
            });
            timers.time(Phase::Correct, || {
                let (pos, kind, fluid, surface, list) = (
                    &self.p.pos,
                    &self.p.kind,
                    &self.p.fluid,
                    &self.surface,
                    &self.list,
                );
                self.scratch[..n_owned]
                    .par_iter_mut()
                    .enumerate()
                    .with_min_len(MIN_LEN)
                    .for_each(|(i, dr)| {
                        *dr = if kind[i] == Kind::Fluid {
                            sh.shift(i, pos, kind, fluid, surface, list)
                        } else {
                            Vector::<D>::zeros()
                        };
                    });
                if taylor {
                    let (vel, shift) = (&self.p.vel, &self.scratch);
                    self.scratch_dx[..n_owned]
                        .par_iter_mut()
                        .enumerate()
                        .with_min_len(MIN_LEN)
                        .for_each(|(i, du)| {
                            *du = if kind[i] == Kind::Fluid {
                                sh.velocity_change(i, &shift[i], pos, vel, kind, list)
                            } else {
                                Vector::<D>::zeros()
                            };
                        });
                    for i in 0..n_owned {
                        self.p.vel[i] += self.scratch_dx[i];
                    }
                }
                for i in 0..n_owned {
                    let dr = self.scratch[i];
                    self.p.pos[i] += dr;
                }
            });
        }
        self.time += dt;
        self.step += 1;
        self.last_dt = dt;
        Ok(())
    }

    /// Pressure of every particle from the solution: unknowns from x, free-surface particles
    /// zero, dummies hydrostatically extrapolated from their wall particle (which may be a
    /// ghost, hence the refresh in between). Ghost pressures are refreshed. Collective.
    fn scatter_pressure(&mut self, comm: &Comm) {
        let n_owned = self.p.n_owned;
        for i in 0..n_owned {
            let r = self.ppe.row_of[i];
            if r != u32::MAX {
                let p = self.x[r as usize];
                self.p.pressure[i] = if self.case.pressure.clamp_negative {
                    p.max(0.0)
                } else {
                    p
                };
            } else if self.p.kind[i] != Kind::Dummy {
                self.p.pressure[i] = 0.0;
            }
        }
        self.halo.forward(comm, n_owned, &mut self.p.pressure);
        for i in 0..n_owned {
            if self.p.kind[i] == Kind::Dummy {
                let w = self.partner_local[i];
                self.p.pressure[i] = if w == u32::MAX {
                    0.0
                } else {
                    let w = w as usize;
                    self.p.pressure[w] + self.rho[w] * self.g.dot(&(self.p.pos[i] - self.p.pos[w]))
                };
            }
        }
        self.halo.forward(comm, n_owned, &mut self.p.pressure);
        if self.per_phase.is_some() {
            self.scatter_class_pressures(comm);
        }
    }

    /// With per-phase walls, the pressure of every wall and dummy as each class sees it
    /// (`PerPhase::class_p`): the ghost part of the solution refreshed (extra columns
    /// included), each wall's class pressures from it, each owned dummy's extrapolated
    /// hydrostatically from its wall partner with the class's density, and the dummies'
    /// refreshed on the ghosts. Collective.
    fn scatter_class_pressures(&mut self, comm: &Comm) {
        let Some(pp) = self.per_phase.as_mut() else {
            return;
        };
        let n_owned = self.p.n_owned;
        let nrows = self.ppe.matrix.nrows();
        let (halo, row_of) = (&self.halo, &self.ppe.row_of);
        refresh_per_phase(halo, comm, n_owned, row_of, nrows, pp, &mut self.x);
        let (kind, pres, pos) = (&self.p.kind, &self.p.pressure, &self.p.pos);
        let clamp = self.case.pressure.clamp_negative;
        let nc = pp.classes();
        let n_all = pos.len();
        let mut cp = std::mem::take(&mut pp.class_p);
        cp.clear();
        cp.resize(n_all * nc, 0.0);
        for j in (0..n_all).filter(|&j| kind[j] == Kind::Wall) {
            for c in 0..nc {
                cp[j * nc + c] = pp.wall_pressure(&self.x, pres[j], j, c as u8, clamp);
            }
        }
        for i in (0..n_owned).filter(|&i| kind[i] == Kind::Dummy) {
            let w = self.partner_local[i];
            if w == u32::MAX {
                continue;
            }
            let w = w as usize;
            for c in 0..nc {
                cp[i * nc + c] = cp[w * nc + c] + pp.rho_class[c] * self.g.dot(&(pos[i] - pos[w]));
            }
        }
        {
            let (owned, ghosts) = cp.split_at_mut(n_owned * nc);
            let owned: &[f64] = owned;
            let dummy_slots = |j: usize| if kind[j] == Kind::Dummy { nc } else { 0 };
            halo.forward_var(
                comm,
                n_owned,
                dummy_slots,
                |i, buf| {
                    if kind[i] == Kind::Dummy {
                        buf.extend_from_slice(&owned[i * nc..(i + 1) * nc]);
                    }
                },
                |g, vals| {
                    let o = (g - n_owned) * nc;
                    ghosts[o..o + vals.len()].copy_from_slice(vals);
                },
            );
        }
        for (g, src) in halo.image_pairs(n_owned) {
            if kind[g] == Kind::Dummy {
                cp.copy_within(src * nc..(src + 1) * nc, g * nc);
            }
        }
        pp.class_p = cp;
    }

    /// In a closed domain without void, no PPE row is Dirichlet and the matrix is singular
    /// (constants are its null space): the system is made consistent by removing the mean
    /// of the right-hand side, so CG converges to a solution fixed up to a constant.
    /// Returns the global row count where that was needed. Collective (reproducible sums).
    fn project_rhs(&mut self, comm: &Comm) -> Option<u64> {
        let n_owned = self.p.n_owned;
        let (kind, surface) = (&self.p.kind, &self.surface);
        let dirichlet = (0..n_owned)
            .filter(|&i| kind[i] != Kind::Dummy && surface[i])
            .count() as u64;
        let rows = self.ppe.matrix.nrows();
        let [dirichlet, total_rows] = comm.sum_u64s(&[dirichlet, rows as u64])[..] else {
            return None;
        };
        if dirichlet > 0 || total_rows == 0 {
            return None;
        }
        let rhs = &mut self.ppe.rhs;
        let m = comm.max(rhs.iter().fold(0.0f64, |a, &b| a.max(b.abs())));
        let [sum] = pressure::fixed::exact_sums(rows, self.total, [m], comm, |i| [rhs[i]]);
        let mean = sum / total_rows as f64;
        rhs.iter_mut().for_each(|b| *b -= mean);
        Some(total_rows)
    }

    /// Shifts the solution of a pure-Neumann PPE to zero mean over the unknowns (the
    /// constant is arbitrary; this keeps it from drifting). Collective.
    fn zero_mean_solution(&mut self, comm: &Comm, total_rows: u64) {
        let rows = self.ppe.matrix.nrows();
        let x = &mut self.x;
        let m = comm.max(x[..rows].iter().fold(0.0f64, |a, &b| a.max(b.abs())));
        let [sum] = pressure::fixed::exact_sums(rows, self.total, [m], comm, |i| [x[i]]);
        let mean = sum / total_rows.max(1) as f64;
        x.iter_mut().for_each(|v| *v -= mean);
    }

    /// Re-cuts the slabs when the load imbalance max/mean exceeds the threshold; the next
    /// migration moves the particles. Collective.
    /// With `always`, re-cuts whatever the imbalance. Returns whether the cuts moved.
    fn rebalance(&mut self, comm: &Comm, always: bool) -> Result<bool, SimError> {
        let load = self.load();
        let [max] = comm.max_n([load]);
        let mean = comm.sum(load) / comm.size() as f64;
        if mean <= 0.0 || (!always && max / mean <= self.case.parallel.rebalance_threshold) {
            return Ok(false);
        }
        let n = self.p.n_owned;
        let zs: Vec<f64> = self.p.pos[..n].iter().map(|x| x[D - 1]).collect();
        // Cuts that would make a slab thinner than the halo (the load piled into a few
        // slabs) are not taken: the old ones stay, and the imbalance with them. The outcome
        // is the same on every rank (it comes from the global histogram).
        match Slabs::balanced(comm, &zs, |i| self.work(i), self.depth_wall) {
            Ok(slabs) => {
                self.slabs = slabs;
                self.rebalances += 1;
                Ok(true)
            }
            Err(SimError::SlabTooThin { .. }) => Ok(false),
            Err(e) => Err(e),
        }
    }

    /// Fluid particles may not leave through an open face nor pass behind the wall layers.
    fn check_domain(&self) -> Result<(), SimError> {
        let lo = &self.case.domain.lo;
        let hi = &self.case.domain.hi;
        let depth = self.re;
        let names = axis_names(D);
        for i in 0..self.p.n_owned {
            if self.p.kind[i] != Kind::Fluid {
                continue;
            }
            let x = self.p.pos[i];
            if !x.iter().all(|v| v.is_finite()) {
                return Err(SimError::NonFinite {
                    field: "position",
                    step: self.step + 1,
                    time: self.time,
                    id: self.p.id[i],
                });
            }
            for k in (0..D).filter(|&k| !self.periodic.axes[k]) {
                for high in [false, true] {
                    let out = if high { x[k] - hi[k] } else { lo[k] - x[k] };
                    let walled = self.faces.contains(&Face { axis: k, high });
                    let limit = if walled { depth } else { 0.0 };
                    if out > limit {
                        let face = format!("{}{}", if high { "+" } else { "-" }, names[k]);
                        return Err(SimError::LeftDomain {
                            id: self.p.id[i],
                            face: if walled {
                                format!("the wall on face {face}")
                            } else {
                                format!("the open face {face}")
                            },
                            hint: if walled {
                                "A particle passing a wall means the step is too large or the \
                                 collision model is off: reduce time.cfl or time.dt_max, or set \
                                 collision.enabled = true"
                            } else {
                                "Enlarge the domain or put a wall on that face (walls.faces)"
                            },
                            step: self.step + 1,
                            time: self.time,
                            position: (0..D).map(|a| x[a]).collect(),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// Column names of stats.csv.
    pub fn stats_header(&self) -> Vec<String> {
        let mut h: Vec<String> = [
            "step",
            "time",
            "dt",
            "cg_iterations",
            "cg_residual",
            "max_speed",
            "kinetic_energy",
            "particles",
            "surface_particles",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        for a in axis_names(D) {
            h.push(format!("fluid_min_{a}"));
        }
        for a in axis_names(D) {
            h.push(format!("fluid_max_{a}"));
        }
        let ph = &self.phases;
        if ph.with_particles() > 1 {
            for (a, b) in ph.pairs() {
                let (a, b) = (&ph.names[a], &ph.names[b]);
                h.push(format!("interface_{a}_{b}"));
                h.push(format!("area_ratio_{a}_{b}"));
            }
            for g in (0..ph.len()).filter(|&g| ph.gas[g]) {
                let g = &ph.names[g];
                for a in axis_names(D) {
                    h.push(format!("{g}_centroid_{a}"));
                }
                h.push(format!("{g}_top"));
                h.push(format!("{g}_width"));
                h.push(format!("{g}_height"));
                h.push(format!("{g}_rise_velocity"));
            }
            for l in (0..ph.len()).filter(|&l| !ph.gas[l] && !ph.void[l]) {
                h.push(format!("max_height_{}", ph.names[l]));
            }
        }
        h
    }

    /// The multiphase columns of stats.csv (see `stats_header`). Collective (three
    /// reductions) when the case has several fluids.
    fn phase_stats(&self, comm: &Comm, row: &mut Vec<String>) {
        let ph = &self.phases;
        let nf = ph.len();
        if ph.with_particles() < 2 {
            return;
        }
        let area = self.interface_totals(comm);
        for (k, &n) in area.iter().enumerate() {
            row.push(n.to_string());
            let a0 = self.area0.get(k).copied().unwrap_or(0);
            row.push(if a0 > 0 {
                format!("{:.6e}", n as f64 / a0 as f64)
            } else {
                "nan".to_string()
            });
        }
        // Per fluid: sums (count, position D, vertical velocity) and maxima (max z, -min z,
        // max x, -min x).
        let p = &self.p;
        let (ns, nm) = (D + 2, 4);
        let mut sums = vec![0.0; nf * ns];
        let mut maxs = vec![f64::NEG_INFINITY; nf * nm];
        for i in (0..p.n_owned).filter(|&i| p.kind[i] == Kind::Fluid) {
            let f = p.fluid[i] as usize;
            let (x, z) = (p.pos[i][0], p.pos[i][D - 1]);
            let s = &mut sums[f * ns..(f + 1) * ns];
            s[0] += 1.0;
            for k in 0..D {
                s[1 + k] += p.pos[i][k];
            }
            s[1 + D] += p.vel[i][D - 1];
            let m = &mut maxs[f * nm..(f + 1) * nm];
            m[0] = m[0].max(z);
            m[1] = m[1].max(-z);
            m[2] = m[2].max(x);
            m[3] = m[3].max(-x);
        }
        let sums = comm.sum_f64s(&sums);
        let maxs = comm.max_f64s(&maxs);
        let dp = self.case.particles.spacing;
        let num = |x: f64| {
            if x.is_finite() {
                format!("{x:.6e}")
            } else {
                "nan".to_string()
            }
        };
        for g in (0..nf).filter(|&g| ph.gas[g]) {
            let s = &sums[g * ns..(g + 1) * ns];
            let m = &maxs[g * nm..(g + 1) * nm];
            let n = s[0];
            for k in 0..D {
                row.push(num(s[1 + k] / n));
            }
            row.push(num(m[0]));
            // Extents of the particle centres plus one spacing (each particle fills d_p).
            row.push(num(m[2] + m[3] + dp));
            row.push(num(m[0] + m[1] + dp));
            row.push(num(s[1 + D] / n));
        }
        for l in (0..nf).filter(|&l| !ph.gas[l] && !ph.void[l]) {
            row.push(num(maxs[l * nm]));
        }
    }

    /// One row of stats.csv; fails on non-finite velocity or pressure.
    /// Collective: every rank makes the same reductions, the error comes after them.
    pub fn stats_row(&self, comm: &Comm) -> Result<Vec<String>, SimError> {
        let p = &self.p;
        let mut bad: Option<SimError> = None;
        let mut umax: f64 = 0.0;
        let mut ke = 0.0;
        let mut nf = 0u64;
        let mut ns = 0u64;
        let mut lo = [f64::INFINITY; D];
        let mut hi = [f64::NEG_INFINITY; D];
        for i in 0..p.n_owned {
            if p.kind[i] != Kind::Fluid {
                continue;
            }
            let u = p.vel[i];
            let field = if !u.iter().all(|x| x.is_finite()) {
                Some("velocity")
            } else if !p.pressure[i].is_finite() {
                Some("pressure")
            } else {
                None
            };
            if let Some(field) = field {
                bad.get_or_insert(SimError::NonFinite {
                    field,
                    step: self.step,
                    time: self.time,
                    id: p.id[i],
                });
                continue;
            }
            let u2 = u.norm_squared();
            if let Some(limit) = self.case.time.max_speed {
                if u2 > limit * limit {
                    bad.get_or_insert(SimError::SpeedLimit {
                        id: p.id[i],
                        speed: u2.sqrt(),
                        limit,
                        step: self.step,
                        time: self.time,
                    });
                }
            }
            umax = umax.max(u2);
            ke += 0.5 * self.phases.density[p.fluid[i] as usize] * self.volume * u2;
            nf += 1;
            if self.surface[i] {
                ns += 1;
            }
            for k in 0..D {
                lo[k] = lo[k].min(p.pos[i][k]);
                hi[k] = hi[k].max(p.pos[i][k]);
            }
        }
        // Two reductions: sums, and maxima (minima as negated maxima).
        let [ke, nf, ns] = comm.sum_n([ke, nf as f64, ns as f64]);
        let (nf, ns) = (nf as u64, ns as u64);
        let mut mx = [0.0; 7];
        mx[0] = umax;
        for k in 0..D {
            mx[1 + k] = -lo[k];
            mx[1 + D + k] = hi[k];
        }
        let mx = comm.max_n(mx);
        let umax = mx[0].sqrt();
        for k in 0..D {
            lo[k] = -mx[1 + k];
            hi[k] = mx[1 + D + k];
        }
        let mut row = vec![
            self.step.to_string(),
            format!("{:.9e}", self.time),
            format!("{:.6e}", self.last_dt),
            self.last_cg.0.to_string(),
            format!("{:.3e}", self.last_cg.1),
            format!("{umax:.6e}"),
            format!("{ke:.9e}"),
            nf.to_string(),
            ns.to_string(),
        ];
        for l in lo {
            row.push(format!("{l:.9e}"));
        }
        for h in hi {
            row.push(format!("{h:.9e}"));
        }
        self.phase_stats(comm, &mut row);
        match bad {
            Some(e) => Err(e),
            None => Ok(row),
        }
    }

    /// This rank's block of the snapshot: particles are sent to rank floor(id ranks / N), so
    /// rank r holds the contiguous ids [ceil(r N / ranks), ceil((r + 1) N / ranks)), ordered
    /// by id. Collective.
    pub fn snapshot(&self, comm: &Comm) -> SnapshotData {
        self.gather(comm, None).0
    }

    /// This rank's block of the id-ordered global arrays (see `snapshot`), with the rows of
    /// `extra` (one vector per owned particle) routed alongside. Collective.
    fn gather(&self, comm: &Comm, extra: Option<&[Vector<D>]>) -> (SnapshotData, Vec<f64>) {
        let p = &self.p;
        let size = comm.size() as u64;
        let n_total = self.total;
        let dest = |id: u64| ((id as u128 * size as u128) / n_total.max(1) as u128) as usize;
        let mut order: Vec<usize> = (0..p.n_owned).collect();
        order.sort_unstable_by_key(|&i| p.id[i]);
        let rec = Particles::<D>::RECORD;
        let w = rec + if extra.is_some() { D } else { 0 };
        let mut counts = vec![0usize; comm.size()];
        let mut send = Vec::with_capacity(order.len() * w);
        // Ids sorted ascending means destinations ascending: records already grouped.
        for &i in &order {
            counts[dest(p.id[i])] += w;
            p.pack(i, &mut send);
            if let Some(e) = extra {
                send.extend(e[i].iter().map(|x| x.to_bits()));
            }
        }
        let recv = comm.all_to_all_v(&send, &counts);
        let mut block = Particles::<D>::default();
        let mut block_extra: Vec<f64> = Vec::new();
        for r in recv.chunks_exact(w) {
            block.unpack_all(&r[..rec]);
            block_extra.extend(r[rec..].iter().map(|&b| f64::from_bits(b)));
        }
        let mut order: Vec<usize> = (0..block.len()).collect();
        order.sort_unstable_by_key(|&i| block.id[i]);
        // Rank r's block starts after the particles of the ranks below: ceil(r N / ranks)
        // when every id is present once, and still a consistent layout if not (a
        // diagnostic snapshot after a failed count check).
        let offset = comm.exclusive_prefix_u64(block.len() as u64) as usize;
        let total = comm.sum_u64(block.len() as u64) as usize;
        let mut s = SnapshotData {
            dim: D,
            total,
            offset,
            position: Vec::with_capacity(order.len() * D),
            velocity: Vec::with_capacity(order.len() * D),
            pressure: Vec::with_capacity(order.len()),
            fluid: Vec::with_capacity(order.len()),
            kind: Vec::with_capacity(order.len()),
            id: Vec::with_capacity(order.len()),
        };
        let mut ex = Vec::with_capacity(if extra.is_some() { order.len() * D } else { 0 });
        for &i in &order {
            s.position.extend(block.pos[i].iter());
            s.velocity.extend(block.vel[i].iter());
            s.pressure.push(block.pressure[i]);
            s.fluid.push(block.fluid[i]);
            s.kind.push(block.kind[i] as u8);
            s.id.push(block.id[i]);
            if extra.is_some() {
                ex.extend_from_slice(&block_extra[i * D..(i + 1) * D]);
            }
        }
        (s, ex)
    }

    /// Writes a checkpoint of the state after this step (the search positions were kept
    /// by `keep_search`). Collective.
    fn write_checkpoint(
        &self,
        out: &mut Output,
        comm: &Comm,
        next_output: f64,
        next_checkpoint: f64,
    ) -> Result<(), SimError> {
        if self.search_copy.len() != self.p.n_owned {
            return Err(SimError::Internal(
                "a checkpoint without the search positions of its step".into(),
            ));
        }
        // The statistics up to this step are on disk before the checkpoint is: a run
        // resumed in place from it (`--resume`) finds every row it keeps.
        let r = out.flush().map_err(SimError::from);
        agree(comm, r)?;
        let (data, search) = self.gather(comm, Some(&self.search_copy));
        let case = if comm.is_root() {
            self.case.to_toml()?.into_bytes()
        } else {
            Vec::new()
        };
        let case_len = comm.max(case.len() as f64) as usize;
        let area0: &[u64] = if comm.is_root() { &self.area0 } else { &[] };
        let extra = CheckpointExtra {
            search_position: &search,
            attrs_f64: vec![
                ("next_output", next_output),
                ("next_checkpoint", next_checkpoint),
            ],
            attrs_u64: vec![("snapshots", out.snapshot_count() as u64)],
            area0,
            case_toml: &case,
            area0_len: self.area0.len(),
            case_len,
        };
        let r = out
            .write_checkpoint(comm, self.step, self.time, &data, &extra)
            .map(|_| ())
            .map_err(SimError::from);
        agree(comm, r)
    }

    /// Replaces the state of a freshly built simulation by that of a checkpoint: positions,
    /// velocities and pressures by particle id, the neighbour list and ghosts rebuilt at
    /// the positions of the checkpoint's last search (so that the next step is the one the
    /// uninterrupted run takes), time, step, A0 and the output schedule. Any number of
    /// ranks. Collective.
    pub fn restore(&mut self, ck: &Checkpoint, comm: &Comm) -> Result<(), SimError> {
        let fail = |msg: String| ck.error(msg);
        if ck.dim != D || ck.total as u64 != self.total {
            return Err(fail(format!(
                "it holds {} particles in {}D, this case makes {} in {D}D: restart with the case the checkpoint was written from",
                ck.total, ck.dim, self.total
            )));
        }
        if ck.area0.len() != self.area0.len() {
            return Err(fail(format!(
                "it has {} fluid pairs, this case {}: restart with the case the checkpoint was written from",
                ck.area0.len(),
                self.area0.len()
            )));
        }
        if ck.time.is_nan() || ck.time >= self.case.time.end {
            return Err(fail(format!(
                "it is at t = {} s, not before time.end = {} s: raise time.end (--set time.end=...)",
                ck.time, self.case.time.end
            )));
        }
        if let Some(max) = self.case.time.max_steps.filter(|&m| ck.step >= m) {
            return Err(fail(format!(
                "it is at step {}, not before time.max_steps = {max}: raise time.max_steps (--set time.max_steps=...)",
                ck.step
            )));
        }
        // This rank's share of the rows, read once; the passes fetch rows from the shares.
        let (lo, hi, chunk) = crate::checkpoint::share_of(comm.rank(), comm.size(), ck.total);
        let rows = agree(comm, ck.read_rows(lo, hi))?;
        let share = RowShare { lo, chunk, rows };
        // Pass 1: the state at the last search.
        let r = self.restore_pass(ck, &share, comm, true);
        agree(comm, r)?;
        let ring = self.periodic.ring(comm.size());
        migrate(&mut self.p, &self.slabs, comm, self.total, ring)?;
        self.reorder();
        let r = self.layout(comm);
        agree(comm, r)?;
        self.search();
        if comm.size() > 1 && self.rebalance(comm, true)? {
            migrate(&mut self.p, &self.slabs, comm, self.total, ring)?;
            self.reorder();
            let r = self.layout(comm);
            agree(comm, r)?;
            self.search();
        }
        self.smooth_density(comm);
        // Pass 2: the positions after the last correction; the ghosts follow.
        let r = self.restore_pass(ck, &share, comm, false);
        agree(comm, r)?;
        let n_owned = self.p.n_owned;
        self.halo
            .forward_vectors(comm, n_owned, &mut self.p.pos, true);
        self.halo
            .forward_vectors(comm, n_owned, &mut self.p.vel, false);
        self.time = ck.time;
        self.step = ck.step;
        self.area0 = ck.area0.clone();
        self.resume = Some(Resume {
            next_output: ck.next_output,
            next_checkpoint: ck.next_checkpoint,
            snapshots: ck.snapshots as usize,
        });
        Ok(())
    }

    /// Sets the owned particles from the checkpoint rows of their ids: on the first pass
    /// position = search position, velocity and pressure; on the second the position. Each
    /// rank asks the rank whose share holds an id for its row (two all-to-all exchanges).
    /// Collective; the error comes after the exchanges.
    fn restore_pass(
        &mut self,
        ck: &Checkpoint,
        share: &RowShare,
        comm: &Comm,
        first: bool,
    ) -> Result<(), SimError> {
        let n_owned = self.p.n_owned;
        let size = comm.size();
        // Requests, grouped by the rank whose share holds the id.
        let dest = |id: u64| ((id as usize) / share.chunk).min(size - 1);
        let mut order: Vec<usize> = (0..n_owned).collect();
        order.sort_by_key(|&i| dest(self.p.id[i]));
        let mut counts = vec![0usize; size];
        for &i in &order {
            counts[dest(self.p.id[i])] += 1;
        }
        let ids: Vec<u64> = order.iter().map(|&i| self.p.id[i]).collect();
        let (asked, asked_counts) = comm.all_to_all_v_counted(&ids, &counts);
        // Replies: a found flag, then the fields of the pass.
        let width = if first { 2 * D + 4 } else { D + 1 };
        let rows = &share.rows;
        let mut reply = Vec::with_capacity(asked.len() * width);
        for &id in &asked {
            let k = (id as usize).wrapping_sub(share.lo);
            if k >= rows.id.len() || rows.id[k] != id {
                reply.extend(std::iter::repeat_n(0.0, width));
                continue;
            }
            reply.push(1.0);
            if first {
                reply.extend_from_slice(&rows.search_position[k * D..(k + 1) * D]);
                reply.extend_from_slice(&rows.velocity[k * D..(k + 1) * D]);
                reply.push(rows.pressure[k]);
                reply.push(rows.fluid[k] as f64);
                reply.push(rows.kind[k] as f64);
            } else {
                reply.extend_from_slice(&rows.position[k * D..(k + 1) * D]);
            }
        }
        let reply_counts: Vec<usize> = asked_counts.iter().map(|&c| c * width).collect();
        let got = comm.all_to_all_v(&reply, &reply_counts);
        let mut missing = 0usize;
        let mut mismatch: Option<u64> = None;
        let p = &mut self.p;
        for (n, &i) in order.iter().enumerate() {
            let r = &got[n * width..(n + 1) * width];
            if r[0] != 1.0 {
                missing += 1;
                continue;
            }
            if first {
                for a in 0..D {
                    p.pos[i][a] = r[1 + a];
                    p.vel[i][a] = r[1 + D + a];
                }
                p.pressure[i] = r[1 + 2 * D];
                if r[2 + 2 * D] != p.fluid[i] as f64 || r[3 + 2 * D] != p.kind[i] as u8 as f64 {
                    mismatch.get_or_insert(p.id[i]);
                }
            } else {
                for a in 0..D {
                    p.pos[i][a] = r[1 + a];
                }
            }
        }
        let fail = |msg: String| ck.error(msg);
        if let Some(id) = mismatch {
            return Err(fail(format!(
                "particle id {id} has another fluid or kind in this case: restart with the case the checkpoint was written from"
            )));
        }
        if missing > 0 {
            return Err(fail(format!(
                "{missing} of this rank's {n_owned} particles are not in it"
            )));
        }
        Ok(())
    }

    /// Runs the case to its end time, writing output under `opts.out_dir`. Collective.
    pub fn run(&mut self, comm: &Comm, opts: &RunOptions) -> Result<Summary, SimError> {
        let wall0 = Instant::now();
        let mut timers = std::mem::take(&mut self.timers);
        let result = self.run_timed(comm, opts, wall0, &mut timers);
        self.timers = timers;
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
    fn write_snapshot(&self, out: &mut Output, comm: &Comm) -> Result<(), SimError> {
        let idx = out.snapshot_count();
        let data = self.snapshot(comm);
        let r = out
            .write_snapshot(comm, idx, self.step, self.time, &data)
            .and_then(|_| out.flush())
            .map_err(SimError::from);
        agree(comm, r)
    }

    #[allow(clippy::type_complexity)]
    fn run_timed(
        &mut self,
        comm: &Comm,
        opts: &RunOptions,
        wall0: Instant,
        timers: &mut Timers,
    ) -> Result<(Output, Result<(), SimError>), SimError> {
        let dir = opts.out_dir.clone();
        let in_place = self.resume.filter(|_| opts.in_place);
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
                .continue_in_place(&header, self.step, r.snapshots)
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
        let dt_min = self.case.time.dt_min();
        let mut next_out = interval;
        let ckpt_interval = self.case.output.checkpoint_interval;
        let mut next_ckpt = ckpt_interval;
        match self.resume {
            // A restart continues the output schedule; its first stats row and snapshot are
            // those of the first new step (the checkpoint's own are in the first run's output).
            Some(r) => {
                next_out = r.next_output;
                next_ckpt = r.next_checkpoint;
                out.set_first_index(r.snapshots);
                if ckpt_interval > 0.0 && next_ckpt <= self.time {
                    while next_ckpt <= self.time {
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
        let mut last_snap_step = self.step;
        let t0 = self.time;
        let mut last_progress = Instant::now();
        let max_steps = self.case.time.max_steps.unwrap_or(u64::MAX);
        let result: Result<(), SimError> = (|| {
            while self.time < end * (1.0 - 1e-12) && self.step < max_steps {
                let limits = self.limits(comm);
                let mut dt = limits.dt();
                let left = end - self.time;
                if dt >= left {
                    dt = left;
                } else if dt < dt_min {
                    return Err(SimError::DtTooSmall {
                        dt,
                        dt_min,
                        step: self.step,
                        time: self.time,
                        max_speed: comm.max(self.fluid_max_speed()),
                    });
                } else if 2.0 * dt > left {
                    // Two equal steps to time.end, never a full one and a sliver: the PPE's
                    // number-density source scales as 1/dt^2, so a sliver of a step would
                    // undo the whole density error in it and kick the particles (49 m/s
                    // after a step of 2e-6 s that followed steps of 1e-4 s).
                    dt = 0.5 * left;
                }
                // A checkpoint follows this step when its time is due or the run ends.
                self.keep_search = ckpt_interval > 0.0
                    && (self.time + dt >= next_ckpt - 1e-9 * dt
                        || self.time + dt >= end * (1.0 - 1e-12)
                        || self.step + 1 >= max_steps);
                self.advance_timed(dt, comm, timers)?;
                // A failed stats write on rank 0 (pending) stops every rank here, a step later.
                let row = timers.time(Phase::Stats, || {
                    let r = self.stats_row(comm);
                    let r = match self.pending.take() {
                        Some(e) => Err(e),
                        None => r,
                    };
                    agree(comm, r)
                })?;
                if let Err(e) = timers.time(Phase::Output, || out.stats_row(&header, &row)) {
                    self.pending = Some(e.into());
                }
                let due = interval > 0.0 && self.time >= next_out - 1e-9 * dt;
                let last = self.time >= end * (1.0 - 1e-12) || self.step >= max_steps;
                if due || last {
                    while interval > 0.0 && next_out <= self.time + 1e-9 * dt {
                        next_out += interval;
                    }
                    timers.time(Phase::Output, || self.write_snapshot(&mut out, comm))?;
                    last_snap_step = self.step;
                }
                if self.keep_search {
                    while next_ckpt <= self.time + 1e-9 * dt {
                        next_ckpt += ckpt_interval;
                    }
                    timers.time(Phase::Output, || {
                        self.write_checkpoint(&mut out, comm, next_out, next_ckpt)
                    })?;
                    self.keep_search = false;
                    self.search_copy = Vec::new();
                }
                if !opts.quiet
                    && comm.is_root()
                    && last_progress.elapsed().as_secs_f64() >= self.case.output.progress_interval
                {
                    last_progress = Instant::now();
                    let el = wall0.elapsed().as_secs_f64();
                    let frac = self.time / end;
                    // From this run's own pace: a restarted run began at t0.
                    let done = self.time - t0;
                    let eta = if done > 0.0 {
                        el * (end - self.time) / done
                    } else {
                        0.0
                    };
                    eprintln!(
                        "t = {:.5} / {end} s ({:5.1}%)  step {}  dt {:.2e} ({})  CG {} it  res {:.1e}  elapsed {}  ETA {}",
                        self.time,
                        100.0 * frac,
                        self.step,
                        dt,
                        limits.binding(),
                        self.last_cg.0,
                        self.last_cg.1,
                        fmt_secs(el),
                        fmt_secs(eta)
                    );
                }
            }
            let r = self.pending.take().map_or(Ok(()), Err);
            agree(comm, r)
        })();
        // On failure, keep what was computed: a final diagnostic snapshot and the stats.
        // Every rank has the error (errors are agreed), so the collective write is safe.
        if result.is_err() && self.step != last_snap_step {
            let _ = self.write_snapshot(&mut out, comm);
        }
        let r = out.flush().map_err(SimError::from);
        agree(comm, r)?;
        Ok((out, result))
    }

    fn summary(&self, wall: f64, out: &Output, comm: &Comm) -> Summary {
        let n = comm.sum_u64(self.p.n_owned as u64) as usize;
        let nf = comm.sum_u64(self.p.count(Kind::Fluid) as u64) as usize;
        let ps = (n as f64 * self.step.max(1) as f64).max(1.0);
        let mut us = std::collections::BTreeMap::new();
        let mut total = 0.0;
        for ph in PHASES {
            let s = comm.max(self.timers.seconds(ph));
            total += s;
            us.insert(ph.key().to_string(), s / ps * 1e6);
        }
        let pressure = comm.max(self.timers.seconds(Phase::Assembly))
            + comm.max(self.timers.seconds(Phase::Cg));
        us.insert("total".into(), total / ps * 1e6);
        us.insert(
            "non_pressure".into(),
            (total - pressure - comm.max(self.timers.seconds(Phase::Output))) / ps * 1e6,
        );
        let steps = self.step.max(1) as f64;
        let c = comm.counters.get();
        let load = self.load();
        let loads = comm.all_gather_f64(load);
        let mean_load = loads.iter().sum::<f64>() / loads.len() as f64;
        let mine = [
            self.p.n_owned as f64,
            self.halo.ghosts() as f64,
            self.ghost_sum as f64 / (self.step + 1) as f64,
            c.neighbour_bytes as f64 / steps,
            self.timers.seconds(Phase::Halo),
            self.timers.seconds(Phase::Migration),
            c.reduction_seconds,
            c.reductions as f64 / steps,
            self.cg_coarse_s,
        ];
        let gathered: Vec<Vec<f64>> = mine.iter().map(|&v| comm.all_gather_f64(v)).collect();
        let per_rank = (0..comm.size())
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
                load_ratio: if mean_load > 0.0 {
                    loads[r] / mean_load
                } else {
                    1.0
                },
            })
            .collect();
        Summary {
            wall_seconds: wall,
            steps: self.step,
            time: self.time,
            particles: n,
            fluid_particles: nf,
            ranks: comm.size(),
            threads: rayon::current_num_threads(),
            cg_mean_iterations: self.cg_iter_sum as f64 / self.step.max(1) as f64,
            cg_max_iterations: self.cg_iter_max,
            cg_matvec_gbytes_per_s: if self.cg_matvec_s > 0.0 {
                self.cg_matvec_bytes / self.cg_matvec_s / 1e9
            } else {
                0.0
            },
            neighbours_per_particle: comm.sum_u64(self.list.indices.len() as u64) as f64
                / n.max(1) as f64,
            us_per_particle_step: us,
            snapshots: out.snapshots_written(),
            output_bytes: out.bytes_written,
            rebalances: self.rebalances,
            collisions: comm.sum_u64(self.collided),
            overlap_pushes: comm.sum_u64(self.pushed),
            per_rank,
        }
    }
}

/// Load weight of one particle for the slab balance.
fn load_of(k: Kind) -> f64 {
    if k == Kind::Dummy {
        DUMMY_LOAD
    } else {
        1.0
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
        println!(
            "CG iterations: mean {:.1}, max {}; matrix-vector product {:.2} GB/s",
            self.cg_mean_iterations, self.cg_max_iterations, self.cg_matvec_gbytes_per_s
        );
        if let Some(r0) = self.per_rank.first().filter(|r| r.coarse_seconds > 0.0) {
            println!(
                "CG coarse set-up (two_level_additive, within the CG phase): {:.3} us per \
                 particle-step on rank 0",
                r0.coarse_seconds * 1e6 / (self.particles.max(1) as f64 * self.steps.max(1) as f64)
            );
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
            "output: {} snapshots, {:.1} MiB",
            self.snapshots,
            self.output_bytes as f64 / (1 << 20) as f64
        );
        if self.ranks > 1 {
            println!("per rank ({} rebalances):", self.rebalances);
            println!(
                "  {:>4} {:>10} {:>9} {:>11} {:>12} {:>8} {:>10} {:>10} {:>9} {:>8} {:>6}",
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
                "load"
            );
            for r in &self.per_rank {
                println!(
                    "  {:>4} {:>10} {:>9} {:>11.0} {:>12.0} {:>8.3} {:>10.3} {:>10.3} {:>9.1} {:>8.3} {:>6.3}",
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
                    r.load_ratio
                );
            }
        }
    }
}

/// Refreshes the ghost part of a CG vector under per-phase walls: each received ghost's
/// column and its extra columns from its owner's rows (`PerPhase::slots` values each, one
/// message each way), then the periodic images from their sources. Collective.
fn refresh_per_phase(
    halo: &Halo,
    comm: &Comm,
    n_owned: usize,
    row_of: &[u32],
    nrows: usize,
    pp: &PerPhase,
    v: &mut [f64],
) {
    {
        let (rows, ghosts) = v.split_at_mut(nrows);
        let rows: &[f64] = rows;
        halo.forward_var(
            comm,
            n_owned,
            |j| pp.slots(j),
            |i, buf| {
                let r = row_of[i];
                buf.push(if r == u32::MAX { 0.0 } else { rows[r as usize] });
                buf.extend(pp.extras_of(i).map(|k| rows[pp.extra_col(k) as usize]));
            },
            |g, vals| {
                let r = row_of[g];
                if r != u32::MAX {
                    ghosts[r as usize - nrows] = vals[0];
                }
                for (m, k) in pp.extras_of(g).enumerate() {
                    ghosts[pp.extra_col(k) as usize - nrows] = vals[1 + m];
                }
            },
        );
    }
    for (g, src) in halo.image_pairs(n_owned) {
        let (rg, rs) = (row_of[g], row_of[src]);
        if rg != u32::MAX {
            v[rg as usize] = if rs == u32::MAX { 0.0 } else { v[rs as usize] };
        }
        for (kg, ks) in pp.extras_of(g).zip(pp.extras_of(src)) {
            v[pp.extra_col(kg) as usize] = v[pp.extra_col(ks) as usize];
        }
    }
}
