//! Building a simulation from a case: the scene, the slabs, the models, the first layout.

use super::{agree, Clock, Diagnostics, Domain, Models, Simulation, State};
use crate::pressure::step::PressureStep;

use crate::collision::Collision;
use crate::comm::Comm;
use crate::config::{Case, Face, WallPairDensity};
use crate::csf::{surface_energies, Csf};
use crate::decomp::{Slabs, DUMMY_LOAD};
use crate::error::SimError;
use crate::halo::{migrate, Halo, Periodic};
use crate::lattice::LatticeConstants;
use crate::multiphase::Phases;
use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::pressure::cg::CgWork;
use crate::pressure::ppe::{PerPhase, PpeSystem};
use crate::pressure::{self, GradientScheme, LaplacianScheme, Preconditioner, SourceScheme};
use crate::scene::Scene;
use crate::shifting::{ShiftVelocity, Shifting};
use crate::surface_tension::{PotentialTension, TensionInputs};
use crate::timers::Timers;
use crate::viscosity::{ViscosityMean, ViscousStress};
use crate::walls::WallFriction;
use crate::Vector;

/// Load weight of one particle for the slab balance.
fn load_of(k: Kind) -> f64 {
    if k == Kind::Dummy {
        DUMMY_LOAD
    } else {
        1.0
    }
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
        let viscosity_mean = ViscosityMean::from_name(&case.physics.viscosity_mean)?;
        let viscous_stress = ViscousStress::from_name(&case.physics.viscous_stress)?;
        let nu_max = crate::timestep::viscous_nu(&case, viscosity_mean);
        let phases = Phases::from_case(&case);
        let csf = if case.surface_tension.model == "csf" {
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
                curvature: crate::csf::Curvature::from_name(&case.surface_tension.curvature),
            })
        } else {
            None
        };
        let tension = if case.surface_tension.model == "potential" {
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
        let grad = GradientScheme::from_name(&case.pressure.gradient)?;
        let source = SourceScheme::from_name(&case.pressure.source)?;
        let laplacian = LaplacianScheme::from_name(&case.pressure.laplacian)?;
        let c_ppe = laplacian.constant::<D>(lattice, &consts, dp, re);
        let precond = Preconditioner::from_name(&case.pressure.preconditioner)?;
        let collision = case.collision.enabled.then_some(Collision {
            distance: case.collision.distance * dp,
            restitution: case.collision.restitution,
            overlap: case.collision.overlap * dp,
        });
        let mut sim = Simulation {
            clock: Clock {
                time: 0.0,
                step: 0,
                last_dt: 0.0,
                resume: None,
            },
            domain: Domain {
                partner_local: Vec::new(),
                slabs,
                halo: Halo::default(),
                periodic,
                total,
                depth_wall,
                depth,
                rebalances: 0,
                ghost_sum: 0,
                closed_domain: false,
                list: NeighborList::default(),
                faces,
                keep_search: false,
                search_copy: Vec::new(),
            },
            state: State {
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
                g,
            },
            models: Models {
                tension,
                csf,
                friction: WallFriction::new(&case)?,
                shifting: (case.shifting.model == "lind").then_some(Shifting {
                    coefficient: case.shifting.coefficient,
                    dp,
                    re,
                    n0: consts.n0,
                    velocity: ShiftVelocity::from_name(&case.shifting.velocity),
                }),
                normals: Vec::new(),
                band: Vec::new(),
                sigma: Vec::new(),
                nu_max,
                viscosity_mean,
                viscous_stress,
                collision,
            },
            pressure: PressureStep {
                per_phase: None,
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
                ppe: PpeSystem::default(),
                cg_ws: CgWork::default(),
                x: Vec::new(),
                grad,
                source,
                laplacian,
                c_ppe,
                precond,
            },
            diag: Diagnostics {
                collided: 0,
                pushed: 0,
                pending: None,
                area0: Vec::new(),
                timers: Timers::default(),
                cg_iter_sum: 0,
                cg_iter_max: 0,
                cg_matvec_s: 0.0,
                cg_matvec_bytes: 0.0,
                cg_coarse_s: 0.0,
                last_cg: (0, 0.0),
            },
            case,
        };
        sim.domain.closed_domain = (0..D).all(|k| {
            sim.domain.periodic.axes[k]
                || (sim.domain.faces.contains(&Face {
                    axis: k,
                    high: false,
                }) && sim.domain.faces.contains(&Face {
                    axis: k,
                    high: true,
                }))
        });
        sim.pressure.free_surface = match sim.case.pressure.free_surface.as_str() {
            "on" => true,
            "off" => false,
            _ => !(sim.domain.closed_domain && sim.state.phases.gas.iter().any(|&g| g)),
        };
        if sim.case.walls.pair_density == WallPairDensity::PerPhase {
            sim.pressure.per_phase = Some(PerPhase::new(
                &sim.state.phases.density,
                sim.state.g.as_slice(),
            ));
        }
        sim.reorder();
        let r = sim.layout(comm);
        agree(comm, r)?;
        sim.search();
        sim.smooth_density(comm);
        // The first cut weighed particles by kind; now that every particle has its
        // neighbours, cut again by work (whatever the imbalance: it costs one search).
        if comm.size() > 1 && sim.rebalance(comm, true)? {
            let ring = sim.domain.periodic.ring(comm.size());
            migrate(
                &mut sim.state.p,
                &sim.domain.slabs,
                comm,
                sim.domain.total,
                ring,
            )?;
            sim.reorder();
            let r = sim.layout(comm);
            agree(comm, r)?;
            sim.search();
            sim.smooth_density(comm);
        }
        sim.domain.ghost_sum = sim.domain.halo.ghosts() as u64;
        sim.diag.area0 = sim.interface_totals(comm);
        Ok(sim)
    }
}
