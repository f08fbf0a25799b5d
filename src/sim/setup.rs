//! Building a simulation from a case: the scene, the slabs, the models, the first layout.

use super::state::SurfaceRule;
use super::{Clock, Diagnostics, Domain, Models, Simulation, State};
use crate::pressure::step::PressureStep;

use crate::collision::Collision;
use crate::comm::{Comm, Reduce};
use crate::config::{
    Case, Face, Fluid, FreeSurface, ShiftingModel, SurfaceTensionCfg, TensionModel,
    WallPairDensity, WallSurface,
};
use crate::csf::{surface_energies, Csf};
use crate::error::SimError;
use crate::film::Film;
use crate::forces::{CsfForce, Forces, PotentialForce, Tension, ViscousForce};
use crate::gas_smoothing::GasSmoothing;
use crate::halo::{Halo, Periodic};
use crate::lattice::{Lattice, LatticeConstants};
use crate::multiphase::Phases;
use crate::neighbor::NeighborList;
use crate::particles::{Kind, Particles};
use crate::pressure::cg::CgWork;
use crate::pressure::gradient::PressureGradient;
use crate::pressure::ppe::{PerPhase, PpeSystem};
use crate::pressure::PpeParams;
use crate::pressure::{self};
use crate::scene::local::LocalScene;
use crate::shifting::Shifting;
use crate::surface_tension::{PotentialTension, TensionInputs};
use crate::viscosity::ViscosityModel;
use crate::walls::WallFriction;
use crate::Vector;

impl<const D: usize> Simulation<D> {
    /// Builds the case's particles and distributes them over the ranks of `comm` in
    /// balanced z-slabs. Collective.
    pub fn new(case: Case, comm: &Comm) -> Result<Simulation<D>, SimError> {
        let t0 = std::time::Instant::now();
        rest_step_above_dt_min(&case)?;
        let scene = crate::scene::local::build::<D>(&case, comm)?;
        // `auto` by the whole scene's count.
        let mut case = case;
        let precond_choice = case.pressure.resolve_preconditioner(scene.total as f64);
        let lattice = scene.lattice;
        let dp = case.particles.spacing;
        let re = case.support_radius();
        let consts = LatticeConstants::compute::<D>(lattice, dp, re);
        let volume = lattice.volume_factor() * dp.powi(D as i32);
        let phases = Phases::from_case(&case);
        let (particles, domain) = distribute(&case, scene)?;
        let n = particles.len();
        // Liquids (and walls) are judged unless a gas of particles fills a closed domain
        // (never beside gas, `State::judge_free_surface`); a gas of particles that meets
        // an open face has its own free surface there (`vent`: the top of an open tank's
        // air, which leaves through that face).
        let any_gas = phases.gas.iter().any(|&g| g);
        let judge = match case.pressure.free_surface {
            FreeSurface::On => true,
            FreeSurface::Off => false,
            FreeSurface::Auto => !(domain.closed_domain && any_gas),
        };
        let vent =
            case.pressure.free_surface != FreeSurface::Off && any_gas && !domain.closed_domain;
        let domain = Domain {
            skip_dry_walls: judge && case.walls.surface == WallSurface::FluidSide,
            ..domain
        };
        let mut models = build_models(&case, &phases, lattice, &consts, volume)?;
        models.films = build_films(&case, &particles, volume, comm)?;
        let pressure = build_pressure::<D>(
            &case,
            &phases,
            &models,
            lattice,
            &consts,
            judge,
            domain.closed_domain,
        )?;
        let state = State {
            p: particles,
            rho: Vec::new(),
            rho0: Vec::new(),
            mu: Vec::new(),
            phases,
            nd: vec![0.0; n],
            div: vec![0.0; n],
            surface: vec![false; n],
            scratch: vec![Vector::<D>::zeros(); n],
            scratch_dx: vec![Vector::<D>::zeros(); n],
            consts,
            lattice,
            re,
            volume,
            surface_rule: SurfaceRule {
                judge,
                beta: case.pressure.surface_beta,
                density: case.pressure.surface_density,
                fluid_side: case.walls.surface == WallSurface::FluidSide,
                vent,
            },
            wall_rule: case.walls.pair_density,
        };
        let mut sim = Simulation {
            clock: Clock {
                time: 0.0,
                step: 0,
                last_dt: 0.0,
                resume: None,
            },
            domain,
            state,
            models,
            pressure,
            diag: Diagnostics {
                precond_choice,
                ..Diagnostics::default()
            },
            case,
        };
        sim.first_layout(comm)?;
        sim.diag.startup_seconds = t0.elapsed().as_secs_f64();
        sim.diag.startup_peak_bytes = super::diagnostics::peak_resident_bytes().unwrap_or(0.0);
        Ok(sim)
    }

    /// The first ghost layer, neighbour list and wall density; on several ranks the slabs
    /// are cut again by work (the first cut weighed particles by kind; now that every
    /// particle has its neighbours, whatever the imbalance: it costs one search). Then the
    /// interface counts A0. Collective.
    fn first_layout(&mut self, comm: &Comm) -> Result<(), SimError> {
        self.relayout(comm)?;
        self.state.wall_density(comm, &self.domain);
        if comm.size() > 1 && self.rebalance_now(comm)? {
            self.domain.exchange(comm, &mut self.state.p)?;
            self.relayout(comm)?;
            self.state.wall_density(comm, &self.domain);
        }
        self.domain.ghost_sum = self.domain.halo.ghosts() as u64;
        self.diag.area0 = self.interface_totals(comm);
        Ok(())
    }
}

/// This rank's particles of the scene (`scene::local::build` cut the slabs and made only
/// its own) and the domain (no ghosts yet): the halo depth of walls is deep enough for every
/// dummy to see its partner, and no slab is thinner than it.
fn distribute<const D: usize>(
    case: &Case,
    scene: LocalScene<D>,
) -> Result<(Particles<D>, Domain<D>), SimError> {
    let re = case.support_radius();
    let depth = re * (1.0 + 1e-9);
    let depth_wall = re.max(scene.partner_reach) * (1.0 + 1e-9);
    let (particles, slabs, total) = (scene.particles, scene.slabs, scene.total);
    slabs.check_thickness(scene.extent.0, scene.extent.1, depth_wall)?;
    let periodic = Periodic {
        axes: case.periodic_axes(),
        lo: case.domain.lo.clone(),
        hi: case.domain.hi.clone(),
    };
    let faces = case.faces()?;
    let closed_domain = (0..D).all(|k| {
        periodic.axes[k]
            || (faces.contains(&Face {
                axis: k,
                high: false,
            }) && faces.contains(&Face {
                axis: k,
                high: true,
            }))
    });
    let domain = Domain {
        partner_local: Vec::new(),
        slabs,
        halo: Halo::default(),
        periodic,
        total,
        id_bound: total,
        depth_wall,
        depth,
        rebalances: 0,
        ghost_sum: 0,
        closed_domain,
        list: NeighborList::default(),
        grid: crate::neighbor::CellGrid::empty(),
        faces,
        keep_search: false,
        skip_dry_walls: false,
        search_copy: Vec::new(),
    };
    Ok((particles, domain))
}

/// The explicit-force models, collision and shifting of the case.
fn build_models<const D: usize>(
    case: &Case,
    phases: &Phases,
    lattice: Lattice,
    consts: &LatticeConstants,
    volume: f64,
) -> Result<Models<D>, SimError> {
    let (dp, re) = (case.particles.spacing, case.support_radius());
    let gv = case.gravity();
    let mut g = Vector::<D>::zeros();
    for k in 0..D {
        g[k] = gv[k];
    }
    let (viscosity_mean, viscous_stress) =
        (case.physics.viscosity_mean, case.physics.viscous_stress);
    let c_lap = 2.0 * D as f64 / (consts.lambda * consts.n0);
    let viscous = ViscousForce::new(
        ViscosityModel::Laplacian(viscosity_mean, viscous_stress, consts.n0),
        WallFriction::new(&case.walls, &case.domain, case.particles.spacing)?,
        c_lap,
        re,
    );
    let (st, fluids) = (&case.surface_tension, &case.fluids);
    let tension = match (
        build_csf(st, fluids, phases, dp, re, consts.n0),
        build_tension::<D>(st, fluids, phases, lattice, [dp, re, volume]),
    ) {
        (Some(c), _) => Tension::Csf(CsfForce::new(c)),
        (None, Some(t)) => Tension::Potential(PotentialForce::new(t)),
        (None, None) => Tension::None,
    };
    Ok(Models {
        forces: Forces { viscous, tension },
        gas_smoothing: case.gas_smoothing.on().then_some(GasSmoothing {
            coefficient: case.gas_smoothing.coefficient,
            re,
        }),
        shifting: (case.shifting.model == ShiftingModel::Lind).then_some(Shifting {
            coefficient: case.shifting.coefficient,
            dp,
            re,
            n0: consts.n0,
            velocity: case.shifting.velocity,
        }),
        nu_max: crate::timestep::viscous_nu(&case.fluids, viscosity_mean),
        films: Vec::new(),
        collision: case.collision.enabled.then_some(Collision {
            distance: case.collision.distance * dp,
            restitution: case.collision.restitution,
            overlap: case.collision.overlap * dp,
        }),
        g,
    })
}

/// The case's films (film.rs), each sized by its gas body's volume at the start.
/// Collective (one reduction per film).
fn build_films<const D: usize>(
    case: &Case,
    p: &Particles<D>,
    volume: f64,
    comm: &Comm,
) -> Result<Vec<Film>, SimError> {
    let mut films = Vec::with_capacity(case.films.len());
    for (k, f) in case.films.iter().enumerate() {
        let idx = |name: &str| {
            case.fluid_index(name).ok_or_else(|| {
                SimError::Internal(format!("film[{k}] names an unknown fluid \"{name}\""))
            })
        };
        let (a, g, o) = (idx(&f.fluid)?, idx(&f.gas)?, idx(&f.outside)?);
        let mine = (0..p.n_owned)
            .filter(|&i| p.kind[i] == Kind::Fluid && p.fluid[i] == g as i32)
            .count() as u64;
        let n = comm.sum_u64(mine);
        if n == 0 {
            return Err(SimError::Case(crate::error::CaseError::Invalid {
                key: format!("film[{k}].gas"),
                msg: format!(
                    "the gas \"{}\" has no particles: no region fills it, so there is no body for the film to wrap",
                    f.gas
                ),
            }));
        }
        let fl = &case.fluids[a];
        films.push(Film::new(
            format!("{} between {} and {}", f.fluid, f.gas, f.outside),
            [a as i32, g as i32, o as i32],
            f.critical_thickness,
            case.particles.spacing,
            D,
            fl.density * fl.viscosity,
            case.pair_tension(a, g),
            n as f64 * volume,
        ));
    }
    Ok(films)
}

/// The pressure step: the PPE's constants and schemes, the gradient model, the
/// preconditioner and its coarse boxes, per-phase wall classes where asked.
fn build_pressure<const D: usize>(
    case: &Case,
    phases: &Phases,
    models: &Models<D>,
    lattice: Lattice,
    consts: &LatticeConstants,
    judge: bool,
    closed_domain: bool,
) -> Result<PressureStep, SimError> {
    let (dp, re) = (case.particles.spacing, case.support_radius());
    let laplacian = case.pressure.laplacian;
    let wall_fluid_density = case.walls.pair_density == WallPairDensity::Fluid;
    Ok(PressureStep {
        per_phase: (case.walls.pair_density == WallPairDensity::PerPhase)
            .then(|| PerPhase::new(&phases.density, models.g.as_slice())),
        ppe_pure_neumann: None,
        ppe: PpeSystem::default(),
        cg_ws: CgWork::default(),
        x: Vec::new(),
        gradient: PressureGradient {
            scheme: case.pressure.gradient,
            correction: case.pressure.gradient_correction,
            surface_correction: case.surface_correction(),
            skip_surface_walls: case.walls.surface == WallSurface::FluidSide,
            wall_fluid_density,
            n0: consts.n0,
            re,
        },
        source: case.pressure.source,
        params: PpeParams {
            c_lap: laplacian.constant::<D>(lattice, consts, dp, re),
            laplacian,
            n0: consts.n0,
            div_weight: 0.0,
            pnd_weight: 0.0,
            dt: 0.0,
            alpha: case.pressure.compressibility,
            re,
            wall_suction: case.walls.suction || !judge,
            wall_fluid_density,
        },
        precond: case.pressure.preconditioner,
        #[cfg(hypre)]
        amg: (case.pressure.preconditioner == pressure::Preconditioner::Boomeramg)
            .then(|| pressure::boomeramg::BoomerAmg::new(&case.pressure.amg, D)),
        accel_max: [0.0; 2],
        boxes: pressure::Boxes {
            dim: D,
            keys: Vec::new(),
        },
        box_side: pressure::coarse::Boxes::side(dp, &case.domain.lo, &case.domain.hi),
        closed_domain,
        clamp_negative: case.pressure.clamp_negative,
    })
}

/// The phases with a surface energy that the CSF keeps colour normals of (0 without the
/// CSF): what the memory estimate counts, before anything is built.
pub fn csf_phases(case: &Case) -> usize {
    let phases = Phases::from_case(case);
    let (dp, re) = (case.particles.spacing, case.support_radius());
    build_csf(&case.surface_tension, &case.fluids, &phases, dp, re, 1.0)
        .map_or(0, |c| c.energies.len())
}

/// The CSF model (csf.rs), from `[surface_tension]` and the fluids' tensions, if it is the
/// case's model and any tension acts.
fn build_csf(
    st: &SurfaceTensionCfg,
    fluids: &[Fluid],
    phases: &Phases,
    dp: f64,
    re: f64,
    n0: f64,
) -> Option<Csf> {
    if st.model == TensionModel::Csf {
        // Phases: each liquid, and all gases together.
        let n = fluids.len();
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
                fluids[rep[a]].surface_tension
            } else {
                phases.pair_tension(rep[a], rep[b])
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
            n0,
            curvature: st.curvature,
        })
    } else {
        None
    }
}

/// The interparticle-potential tension (surface_tension.rs), from `[surface_tension]` and
/// the fluids' tensions, if it is the case's model.
fn build_tension<const D: usize>(
    st: &SurfaceTensionCfg,
    fluids: &[Fluid],
    phases: &Phases,
    lattice: Lattice,
    [dp, re, volume]: [f64; 3],
) -> Option<PotentialTension> {
    if st.model == TensionModel::Potential {
        let own: Vec<f64> = fluids.iter().map(|f| f.surface_tension).collect();
        let pair = |a: usize, b: usize| phases.pair_tension(a, b);
        PotentialTension::new::<D>(
            lattice,
            dp,
            re,
            volume,
            st.band,
            &TensionInputs {
                gas: &phases.gas,
                own: &own,
                density: &phases.density,
                tension: &pair,
            },
        )
    } else {
        None
    }
}

/// The step the limits give at rest is not below `time.dt_min`: such a case would stop at
/// its first step as a blow-up. Refused before anything is built, naming the limit.
fn rest_step_above_dt_min(case: &Case) -> Result<(), SimError> {
    let t = &case.time;
    let g = case
        .physics
        .gravity
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        .sqrt();
    let nu = crate::timestep::viscous_nu(&case.fluids, case.physics.viscosity_mean);
    let limits = crate::timestep::DtLimits::new(
        t,
        case.particles.spacing,
        crate::timestep::capillary_time(case),
        0.0,
        nu,
        g,
    );
    let (dt, min) = (limits.dt(), t.dt_min(limits.dt()));
    if dt >= min {
        return Ok(());
    }
    Err(crate::error::CaseError::Invalid {
        key: "time.dt_min".into(),
        msg: format!(
            "is {min:.3e} s, above the step at rest, {dt:.3e} s, that the {} limit sets: \
             the run would stop at its first step. Check the case's viscosities, tensions and \
             spacing, or lower time.dt_min",
            limits.binding()
        ),
    }
    .into())
}
