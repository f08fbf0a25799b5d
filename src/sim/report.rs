//! What `mpsflow check` prints and the start-up banner of a run: the case report.

use super::Simulation;

use crate::comm::{Comm, Reduce};
use crate::config::{Case, ShiftVelocity, ShiftingModel, ViscousStress, WallPairDensity};
use crate::lattice::{Lattice, LatticeConstants};
use crate::particles::Particles;
use crate::pressure::{LaplacianScheme, Preconditioner};
use crate::scene::SceneCounts;
use crate::timestep::DtLimits;

/// What `mpsflow check` reports, and the start-up banner of a run.
#[derive(Debug, Clone)]
pub struct CaseReport {
    pub counts: SceneCounts,
    pub lattice: Lattice,
    pub consts: LatticeConstants,
    pub limits: DtLimits,
    /// `time.acceleration`, where the case sets it (no figure at rest).
    pub acceleration: Option<f64>,
    pub memory_bytes: usize,
    pub fluid_names: Vec<String>,
    pub particle_volume: f64,
    /// The surface-tension calibration: S (the plane sum of phi) and the pair tensions.
    pub tension: Option<TensionReport>,
    /// The PPE Laplacian and its constant C [1/m^2].
    pub laplacian: (LaplacianScheme, f64),
    /// A wall particle's number-density deficit pulls (`Simulation::wall_suction`).
    pub wall_suction: bool,
    /// The gas of particles meets open faces (`SurfaceRule::vent`): its top is a free
    /// surface and what passes an open face leaves the run.
    pub gas_open: bool,
    /// The regions that reach beyond the domain (filled only inside it), as notes.
    pub clipped: Vec<String>,
    /// The spheres and ellipsoids whose top or bottom layer of sites is thin
    /// (`scene::poles::pole_notes`), as notes.
    pub poles: Vec<String>,
    /// The CG's preconditioner as run, and how `auto` chose it.
    pub preconditioner: (Preconditioner, Option<String>),
    /// One line per `[[film]]`: its size, drainage and lifetime (film.rs).
    pub films: Vec<String>,
}

/// What `check` says of a film: its body, pressure and lifetime.
pub fn film_line(f: &crate::film::Film) -> String {
    format!(
        "film: {} held to Reynolds' drainage (film radius = the gas body's equivalent radius \
         {:.2} mm, capillary pressure {:.3} Pa): from {:.3} mm when it forms to {:.3} mm, its \
         rupture, in {:.3} s",
        f.name,
        f.radius * 1e3,
        f.pressure,
        f.h0 * 1e3,
        f.critical * 1e3,
        f.lifetime()
    )
}

/// A note for each region whose bounding box reaches beyond a face of the domain: only its
/// part inside the domain is filled (a half-space, unbounded, is never noted).
pub fn clipped_regions(case: &Case) -> Vec<String> {
    let (lo, hi) = (&case.domain.lo, &case.domain.hi);
    let d = lo.len();
    let axes = crate::config::axis_names(d);
    let mut notes = Vec::new();
    for (i, r) in case.regions.iter().enumerate() {
        let Ok(shape) = case.shape(i) else {
            continue;
        };
        if matches!(shape, crate::config::Shape::HalfSpace { .. }) {
            continue;
        }
        let (inf, ninf) = (vec![f64::INFINITY; d], vec![f64::NEG_INFINITY; d]);
        let (rlo, rhi) = shape.bounds(&ninf, &inf);
        let tol = 1e-9 * case.particles.spacing;
        let mut beyond = Vec::new();
        for k in 0..d {
            if lo[k] - rlo[k] > tol {
                beyond.push(format!("{:.4} m past -{}", lo[k] - rlo[k], axes[k]));
            }
            if rhi[k] - hi[k] > tol {
                beyond.push(format!("{:.4} m past +{}", rhi[k] - hi[k], axes[k]));
            }
        }
        if !beyond.is_empty() {
            notes.push(format!(
                "region[{i}] ({}, fluid \"{}\") reaches beyond the domain ({}): only its \
                 part inside the domain is filled",
                r.shape,
                r.fluid,
                beyond.join(", ")
            ));
        }
    }
    notes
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
        self.print_lattice(case);
        self.print_pressure(case);
        self.print_viscosity(case);
        self.print_walls(case);
        self.print_schemes(case);
        self.print_particles(case);
        self.print_tension(case);
        self.print_limits();
    }

    /// The case, its lattice and constants, and the preset in effect.
    fn print_lattice(&self, case: &Case) {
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
    }

    /// The PPE's Laplacian and source, and the CG.
    fn print_pressure(&self, case: &Case) {
        let dp = case.particles.spacing;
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
        let (pc, choice) = &self.preconditioner;
        let bits = match (pr.reproducible, *pc) {
            (true, Preconditioner::Jacobi | Preconditioner::TwoLevelAdditive) => {
                "results bit-identical on any number of ranks and threads"
            }
            (true, _) => "results depend on the number of ranks, not of threads",
            (false, _) => "f64 sums: results bit-identical for a given number of ranks",
        };
        let choice = choice
            .as_ref()
            .map(|c| format!(" ({c})"))
            .unwrap_or_default();
        println!(
            "CG: preconditioner {pc}{choice}, tolerance {:e}; {bits}",
            pr.tolerance
        );
    }

    /// The viscosity between fluids and the viscous stress, where the fluids' differ.
    fn print_viscosity(&self, case: &Case) {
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
    }

    /// What a wall's number-density deficit does and the walls' pair density.
    fn print_walls(&self, case: &Case) {
        if self.gas_open {
            println!(
                "open faces: the gas of particles is open there (an open tank); its particles \
                 short of neighbours (pressure.surface_beta N0) with them to one side are its \
                 free surface (p = 0), the liquids beside the gas are not judged, and gas that \
                 passes an open face leaves the run (the summary counts it)"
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
    }

    /// The pressure gradient, the free surface, shifting and collision.
    fn print_schemes(&self, case: &Case) {
        let pr = &case.pressure;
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
        let gs = &case.gas_smoothing;
        if gs.on() {
            let share = match gs.dt {
                Some(t) => format!(
                    "{} min(dt / {t:e} s, 1) per step (the rate {:.0} per second)",
                    gs.coefficient,
                    gs.coefficient / t
                ),
                None => format!("{} per step", gs.coefficient),
            };
            println!(
                "gas smoothing: {}, each gas particle's velocity moves toward its fluid \
                 neighbours' weighted mean by the share {share}",
                gs.model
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
        for line in &self.films {
            println!("{line}");
        }
    }

    /// The particle counts, the volume per particle and the memory estimate.
    fn print_particles(&self, case: &Case) {
        for note in self.clipped.iter().chain(&self.poles) {
            println!("note: {note}");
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
    }

    /// The surface tension's calibration.
    fn print_tension(&self, case: &Case) {
        let dp = case.particles.spacing;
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
    }

    /// The time-step limits at rest and the derived dt.
    fn print_limits(&self) {
        let l = &self.limits;
        let show = |x: f64| {
            if x.is_finite() {
                format!("{x:.3e} s")
            } else {
                "none".to_string()
            }
        };
        println!("time-step limits:");
        println!("  CFL (at rest: none)    {}", show(l.cfl));
        println!("  viscous                {}", show(l.viscous));
        println!("  body force             {}", show(l.body_force));
        println!("  capillary              {}", show(l.capillary));
        if let Some(a) = self.acceleration {
            println!("  acceleration {a} sqrt(d_p / a_max), from the pressure correction (at rest: none)");
        }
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

/// Estimated bytes per particle a rank holds at its peak, given the neighbours per
/// particle, whether BoomerAMG is the preconditioner (`amg`) and the CSF's phases with
/// colour normals (`csf_phases`, `csf_phases(case)`): the solver's arrays, the search's
/// cells, the explicit forces' accelerations and the CSF's normals, the neighbour list (its
/// buffers hold a row's candidates past its entries: 1.5x), the PPE matrix, the CG vectors
/// and the pressure step's other scratch, a snapshot's transient (the received records and
/// the block unpacked from them) and BoomerAMG's own copy of the matrix and its hierarchy
/// (`AMG_BYTES_PER_NEIGHBOUR`, measured). Checked against measured peaks by
/// scripts/perf/memory_per_particle.py (docs/scaling.md, "Memory per particle").
pub fn bytes_per_particle<const D: usize>(neighbours: f64, amg: bool, csf_phases: usize) -> f64 {
    // The per-particle arrays of every run: partner_local, rho, mu, nd, div, surface,
    // scratch, scratch_dx and the search positions kept for checkpoints.
    let arrays = Particles::<D>::BYTES_PER_PARTICLE + 4 + 8 + 8 + 8 + 8 + 1 + 3 * 8 * D;
    let list = 8.0 + 1.5 * 4.0 * neighbours;
    // The search's cells: the coordinates in cell order, the order, each particle's cell,
    // and the cells' starts and fill counts (about one cell of r_e / 8 along x per
    // particle); and the explicit forces' accelerations.
    let grid = 8 * D + 4 + 4 + 8;
    let forces = 8 * D;
    let matrix = 8.0 + 12.0 * neighbours + 8.0 + 8.0 + 8.0 + 4.0;
    let cg = 5.0 * 8.0;
    // The pressure step's other scratch: the PPE's row of each particle, the two-level
    // preconditioner's aggregate, its vector and its assembly's two weights.
    let solver = 4 + 4 + 8 + 2 * 8;
    // The CSF's colour normals of every phase with a surface energy, in the walk's buffer
    // and in one field per phase (forces/csf.rs).
    let csf = 2 * csf_phases * 8 * D;
    let output = 8 * Particles::<D>::RECORD + Particles::<D>::BYTES_PER_PARTICLE;
    let hypre = if amg {
        AMG_BYTES_PER_NEIGHBOUR[usize::from(D == 3)] * neighbours
    } else {
        0.0
    };
    (arrays + grid + forces + output + solver + csf) as f64 + list + matrix + cg + hypre
}

/// BoomerAMG's memory per neighbour of a particle in 2D and in 3D: the filtered matrix
/// handed to hypre and the hierarchy built on it, the largest measured of each dimension
/// (`python3 scripts/perf/memory_per_particle.py`, the peak's slope over two_level_additive's:
/// 30 bytes per neighbour in dam_break_2d; 16.3 in the seed case, 4.9 in dam_break_3d).
const AMG_BYTES_PER_NEIGHBOUR: [f64; 2] = [32.0, 17.0];

impl<const D: usize> Simulation<D> {
    /// Counts over all ranks. Collective.
    pub fn report(&self, comm: &Comm) -> CaseReport {
        let mut scene_counts = SceneCounts::of(&self.state.p, self.case.fluids.len());
        for c in scene_counts.per_fluid.iter_mut() {
            *c = comm.sum_u64(*c as u64) as usize;
        }
        scene_counts.wall = comm.sum_u64(scene_counts.wall as u64) as usize;
        scene_counts.dummy = comm.sum_u64(scene_counts.dummy as u64) as usize;
        let owned = comm.sum_u64(self.state.p.n_owned as u64);
        let nb = comm.sum_u64(self.domain.list.pairs() as u64) as f64 / owned.max(1) as f64;
        let n = owned as usize;
        CaseReport {
            counts: scene_counts,
            lattice: self.state.lattice,
            consts: self.state.consts,
            limits: self.limits_at(0.0),
            acceleration: self.case.time.acceleration,
            memory_bytes: (bytes_per_particle::<D>(nb, self.amg(), self.csf_phases()) * n as f64)
                as usize,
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
            particle_volume: self.state.volume,
            laplacian: (self.pressure.params.laplacian, self.pressure.params.c_lap),
            preconditioner: (self.pressure.precond, self.diag.precond_choice.clone()),
            tension: self
                .models
                .forces
                .tension
                .csf()
                .map(|c| {
                    let ph = &self.state.phases;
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
                    self.models.forces.tension.potential().map(|t| {
                        let ph = &self.state.phases;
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
            gas_open: self.state.surface_rule.vent,
            clipped: clipped_regions(&self.case),
            poles: crate::scene::poles::pole_notes(&self.case),
            films: self.models.films.iter().map(film_line).collect(),
        }
    }
}
