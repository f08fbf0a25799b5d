//! The case file: a TOML document, parsed with serde (unknown keys rejected), overridable
//! from the command line with `--set dotted.path=value`, then validated into a [`Case`].
//!
//! Every key is documented with its unit in `docs/case-format.md`.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::error::CaseError;
use crate::lattice::Lattice;

/// The case-format version this build reads.
pub const CASE_VERSION: u32 = 1;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Case {
    pub version: u32,
    pub name: String,
    /// 2 or 3; the last axis is vertical.
    pub dim: usize,
    /// "fast" | "balanced" | "accurate": fills the scheme keys the case leaves out
    /// (src/preset.rs, docs/tradeoff.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<String>,
    pub domain: Domain,
    pub particles: ParticlesCfg,
    #[serde(default)]
    pub physics: Physics,
    #[serde(rename = "fluid")]
    pub fluids: Vec<Fluid>,
    /// Explicit tensions of fluid pairs; the others follow from the fluids' own tensions.
    #[serde(rename = "interface", default, skip_serializing_if = "Vec::is_empty")]
    pub interfaces: Vec<Interface>,
    #[serde(rename = "region", default)]
    pub regions: Vec<Region>,
    #[serde(default)]
    pub walls: Walls,
    pub time: TimeCfg,
    #[serde(default)]
    pub pressure: PressureCfg,
    #[serde(default)]
    pub collision: CollisionCfg,
    #[serde(default)]
    pub surface_tension: SurfaceTensionCfg,
    #[serde(default)]
    pub shifting: ShiftingCfg,
    #[serde(default)]
    pub output: OutputCfg,
    #[serde(default)]
    pub parallel: ParallelCfg,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Domain {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    #[serde(default)]
    pub periodic: Vec<bool>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesCfg {
    /// Initial particle spacing d_p [m].
    pub spacing: f64,
    /// "square" | "hex" (2D), "cubic" | "hcp" (3D).
    #[serde(default = "default_lattice")]
    pub lattice: String,
    /// r_e / d_p.
    #[serde(default = "default_support")]
    pub support: f64,
}

fn default_lattice() -> String {
    "auto".into()
}
fn default_support() -> f64 {
    2.1
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Gravity vector [m/s^2]; defaults to zero.
    #[serde(default)]
    pub gravity: Vec<f64>,
    /// Smoothed density (seed eq. 2, Shepard form) where fluids of different density meet.
    /// Has no effect (and no cost) when all fluids share one density. Off by default: on,
    /// cases/bubble_2d.toml blows up (docs/method.md).
    #[serde(default)]
    pub density_smoothing: bool,
    /// Pair viscosity between fluid particles of different fluids: "harmonic" (default)
    /// or "arithmetic" mean of the dynamic viscosities (src/viscosity.rs).
    #[serde(default = "default_viscosity_mean")]
    pub viscosity_mean: String,
    /// The viscous stress where the viscosity varies: "laplacian" (default), div(mu grad u)
    /// alone; "full", div(mu (grad u + grad u^T)), which adds (grad u)^T grad(mu) at the
    /// interfaces between fluids of different dynamic viscosity (src/viscosity.rs).
    #[serde(default = "default_viscous_stress")]
    pub viscous_stress: String,
}

fn default_viscosity_mean() -> String {
    "harmonic".into()
}
fn default_viscous_stress() -> String {
    "laplacian".into()
}

impl Default for Physics {
    fn default() -> Physics {
        Physics {
            gravity: Vec::new(),
            density_smoothing: false,
            viscosity_mean: default_viscosity_mean(),
            viscous_stress: default_viscous_stress(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    pub name: String,
    /// [kg/m^3]
    pub density: f64,
    /// Kinematic viscosity [m^2/s].
    pub viscosity: f64,
    /// Surface tension against gas (or void) [N/m]; 0 for none.
    #[serde(default)]
    pub surface_tension: f64,
    /// `true`: a gas of particles (no surface-tension force of its own, tracked as gas
    /// bodies in the statistics); `"void"`: no particles at all, its regions are left empty
    /// and the liquid beside them has a free surface.
    #[serde(default)]
    pub gas: GasKind,
}

impl Fluid {
    /// A gas of particles.
    pub fn is_gas(&self) -> bool {
        self.gas == GasKind::Particles
    }

    /// A void: no particles.
    pub fn is_void(&self) -> bool {
        self.gas == GasKind::Void
    }
}

/// The `gas` key of a fluid: `false` (a liquid, the default), `true` (a gas of particles)
/// or `"void"` (no particles).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GasKind {
    #[default]
    Liquid,
    Particles,
    Void,
}

impl Serialize for GasKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            GasKind::Liquid => s.serialize_bool(false),
            GasKind::Particles => s.serialize_bool(true),
            GasKind::Void => s.serialize_str("void"),
        }
    }
}

impl<'de> Deserialize<'de> for GasKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<GasKind, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = GasKind;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("true, false or \"void\"")
            }
            fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<GasKind, E> {
                Ok(if v {
                    GasKind::Particles
                } else {
                    GasKind::Liquid
                })
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<GasKind, E> {
                match v {
                    "void" => Ok(GasKind::Void),
                    "true" => Ok(GasKind::Particles),
                    "false" => Ok(GasKind::Liquid),
                    other => Err(E::invalid_value(serde::de::Unexpected::Str(other), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// An explicit tension between two fluids.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interface {
    /// The two fluids' names.
    pub fluids: Vec<String>,
    /// [N/m]
    pub tension: f64,
}

/// Surface-tension model.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceTensionCfg {
    /// "csf" (continuum surface force, Brackbill et al. 1992; the default: it meets the
    /// Laplace pressure) | "potential" (interparticle potential, seed eq. 12) | "none".
    #[serde(default = "default_tension_model")]
    pub model: String,
    /// Interface judgement of the interface area (seed eqs. 11 and 16): a particle with
    /// fewer than beta * N0 neighbours of its own phase (walls count as own phase).
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// The force's band: particles whose own-phase number density is below band * n0.
    #[serde(default = "default_band")]
    pub band: f64,
    /// CSF curvature: "corrected" (divergence of the unit normal with the inverse moment
    /// matrix of the band neighbours; the default) | "morris" (normalised by the weight sum,
    /// Morris 2000). csf.rs.
    #[serde(default = "default_curvature")]
    pub curvature: String,
}

fn default_curvature() -> String {
    "corrected".into()
}

fn default_band() -> f64 {
    0.97
}

fn default_tension_model() -> String {
    "csf".into()
}

impl Default for SurfaceTensionCfg {
    fn default() -> Self {
        SurfaceTensionCfg {
            curvature: default_curvature(),
            model: default_tension_model(),
            beta: default_beta(),
            band: default_band(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub fluid: String,
    /// "box" | "sphere" | "cylinder" | "half_space"
    pub shape: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lo: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hi: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Semi-axes of an ellipsoid [m], one per axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radii: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub point: Option<Vec<f64>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub normal: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Walls {
    /// Domain faces that carry a container wall: "-x", "+x", "-y", "+y", "-z", "+z".
    #[serde(default)]
    pub faces: Vec<String>,
    /// Walled faces with a free-slip (no tangential friction) condition instead of no slip;
    /// each must also be listed in `faces` (walls.rs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slip: Vec<String>,
    /// Whether a wall particle's number-density deficit (n* < n0) enters its PPE source, so
    /// that the wall pulls fluid toward it (seed eq. 9 as written), in a run where the free
    /// surface is judged. Off by default: there a wall's number-density term keeps only its
    /// compression part (ppe.rs, `Simulation::wall_suction`), since next to void (above the
    /// water line, at a corner) a wall lacks neighbours by geometry, not because fluid was
    /// pulled away from it. Without a free surface walls pull either way.
    #[serde(default)]
    pub suction: bool,
    /// How a wall particle is judged free-surface (Dirichlet), and what that means for the
    /// fluid's pressure gradient (docs/case-format.md).
    #[serde(default)]
    pub surface: WallSurface,
    /// The density a wall particle takes in the pair coefficient beta = 2 / (rho_i + rho_w)
    /// of the PPE and the pressure gradient with a fluid neighbour (docs/case-format.md).
    #[serde(default)]
    pub pair_density: WallPairDensity,
}

/// The density of a wall particle in its pair coefficient (`walls.pair_density`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallPairDensity {
    /// The fluid neighbour's own: beta = 1 / rho_fluid with every fluid.
    #[default]
    Fluid,
    /// One density per wall particle, the harmonic mean of its fluid neighbours' densities
    /// weighted by w_ij (the mean of the mobility 1 / rho), recomputed every step.
    Harmonic,
    /// The density of the wall's nearest fluid neighbour, recomputed every step: the phase
    /// at the wall's place.
    Nearest,
    /// One pressure unknown per wall particle and per density class of the fluids beside
    /// it: each phase sees a wall with its own density and its own pressure, and each wall
    /// row is exact for its phase's hydrostatic pressure (`pressure::ppe::PerPhase`).
    PerPhase,
}

/// The free-surface judgement of wall particles (`walls.surface`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallSurface {
    /// Seed eq. 11 on all of a wall particle's neighbours, as for fluid particles.
    Count,
    /// A wall particle is free-surface when its fluid neighbours are fewer than beta times
    /// the part of N0 that its wall and dummy neighbours leave; such a wall (in the void
    /// above the liquid, or level with its surface) is left out of the fluid's pressure
    /// gradient and correction matrix (its dummies are not). The default.
    #[default]
    FluidSide,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeCfg {
    /// End time [s].
    pub end: f64,
    /// Upper bound of the time step [s].
    pub dt_max: f64,
    /// Courant number: u_max dt / d_p <= cfl.
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// Viscous diffusion number: nu dt / d_p^2 <= viscous.
    #[serde(default = "default_viscous")]
    pub viscous: f64,
    /// Body-force number: dt <= body_force * sqrt(d_p / |g|).
    #[serde(default = "default_body_force")]
    pub body_force: f64,
    /// Capillary number: dt <= capillary * sqrt(rho_light d_p^3 / (2 pi sigma)) over every
    /// pair of fluids with a tension (rho_light the lighter one's density; timestep.rs).
    #[serde(default = "default_capillary")]
    pub capillary: f64,
    /// A time step below this stops the run as unstable [s]; default dt_max * 1e-4.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt_min: Option<f64>,
    /// Stop after this many steps even before `end` (benchmarks, equivalence tests).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// A fluid particle faster than this stops the run as blown up [m/s]; default none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_speed: Option<f64>,
}

fn default_cfl() -> f64 {
    0.2
}
fn default_viscous() -> f64 {
    0.2
}
fn default_body_force() -> f64 {
    0.25
}
fn default_capillary() -> f64 {
    1.5
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PressureCfg {
    /// Weight of the number-density term in the mixed source (Tanaka & Masunaga 2010).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// The time step [s] at which `gamma` holds: with it set, the weight at step dt is
    /// gamma (dt / gamma_dt)^2 (at most 1), so that the number-density term's pressure,
    /// gamma / dt^2 per unit density error, does not depend on dt; unset, gamma holds at
    /// every step (seed eq. 9 as written).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gamma_dt: Option<f64>,
    /// Relative residual |r| / |b| at which CG stops.
    #[serde(default = "default_tol")]
    pub tolerance: f64,
    /// CG iterations after which the run stops as not converged.
    #[serde(default = "default_max_iter")]
    pub max_iterations: usize,
    /// Quasi-compressibility alpha [1/Pa]: adds alpha p / dt^2 to the PPE diagonal.
    #[serde(default)]
    pub compressibility: f64,
    /// Free-surface judgement: a particle with fewer than beta * N0 neighbours is on the surface.
    /// Free-surface judgement (seed eq. 11): fewer than surface_beta * N0 neighbours.
    #[serde(default = "default_beta")]
    pub surface_beta: f64,
    /// ... or whose number density is below surface_density * n0 (0, the default, disables
    /// this test; 0.97 is the classic PND criterion of Koshizuka & Oka).
    #[serde(default = "default_beta_density")]
    pub surface_density: f64,
    /// "two_level_additive" (the default: Jacobi plus an exact global coarse solve; the same
    /// bits on any number of ranks) | "jacobi" | "ssor" | "two_level" (`pressure::precond`).
    #[serde(default = "default_precond")]
    pub preconditioner: String,
    /// Pressure gradient: "pmin" (Koshizuka & Oka, stabilising) | "consistent" (p_i subtracted).
    #[serde(default = "default_gradient")]
    pub gradient: String,
    /// PPE source: "mixed" (Tanaka & Masunaga) | "pnd" (number density only, weight gamma).
    #[serde(default = "default_source")]
    pub source: String,
    /// PPE Laplacian: "standard" (Koshizuka & Oka) | "higher_order" (Khayyer & Gotoh 2010).
    #[serde(default = "default_laplacian")]
    pub laplacian: String,
    /// Gradient-correction matrix (Khayyer & Gotoh 2011) on particles off the free surface.
    #[serde(default = "default_true")]
    pub gradient_correction: bool,
    /// With `gradient_correction`, also correct the free-surface (Dirichlet) particles
    /// themselves, whose neighbourhood is one-sided; default true in 2D, false in 3D
    /// (`Case::surface_correction`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_correction: Option<bool>,
    /// Set negative pressures to zero after the solve (single-phase free-surface practice).
    #[serde(default)]
    pub clamp_negative: bool,
    /// CG dot products as exact fixed-point sums: the same bits on any number of ranks.
    #[serde(default = "default_true")]
    pub reproducible: bool,
    /// Free-surface (Dirichlet) judgement: "auto" (on, except in a closed domain with a
    /// gas fluid, which particles fill: there a few misjudged particles would pin the
    /// otherwise pure-Neumann PPE and blow the pressure up) | "on" | "off".
    #[serde(default = "default_free_surface")]
    pub free_surface: String,
}

fn default_free_surface() -> String {
    "auto".into()
}

fn default_gamma() -> f64 {
    0.01
}
fn default_tol() -> f64 {
    1e-8
}
fn default_max_iter() -> usize {
    20_000
}
fn default_beta() -> f64 {
    0.85
}
fn default_beta_density() -> f64 {
    0.0
}
fn default_precond() -> String {
    "two_level_additive".into()
}
fn default_source() -> String {
    "mixed".into()
}
fn default_laplacian() -> String {
    "standard".into()
}
fn default_gradient() -> String {
    "pmin".into()
}

impl PressureCfg {
    /// The number-density weight gamma at time step dt (`gamma_dt`).
    pub fn gamma_at(&self, dt: f64) -> f64 {
        match self.gamma_dt {
            Some(t) => (self.gamma * (dt / t) * (dt / t)).min(1.0),
            None => self.gamma,
        }
    }
}

impl Default for PressureCfg {
    fn default() -> Self {
        PressureCfg {
            gamma: default_gamma(),
            gamma_dt: None,
            tolerance: default_tol(),
            max_iterations: default_max_iter(),
            compressibility: 0.0,
            surface_beta: default_beta(),
            surface_density: default_beta_density(),
            preconditioner: default_precond(),
            gradient: default_gradient(),
            source: default_source(),
            laplacian: default_laplacian(),
            clamp_negative: false,
            reproducible: true,
            gradient_correction: true,
            surface_correction: None,
            free_surface: default_free_surface(),
        }
    }
}

/// Particle shifting after the correction (shifting.rs).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftingCfg {
    /// "off" (the default) | "lind" (Fickian shifting down the number-density gradient,
    /// tangential only at interfaces between fluids).
    #[serde(default = "default_shifting_model")]
    pub model: String,
    /// Dimensionless strength A: dr_i = -A d_p^2 grad(n)_i / n0 per step.
    #[serde(default = "default_shifting_coefficient")]
    pub coefficient: f64,
    /// The time step [s] at which `coefficient` holds: at step dt the strength is
    /// A min(dt / shifting.dt, 1), so that the shift per unit of simulated time does not grow
    /// as the step shrinks. Unset: A at every step.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// How a shifted particle's velocity follows its shift: "carry" (the default), kept as it
    /// was (the velocity field moves with the shift); "taylor", corrected to its new position
    /// by the velocity gradient, du = grad(u) dr.
    #[serde(default = "default_shifting_velocity")]
    pub velocity: String,
}

impl ShiftingCfg {
    /// The strength at time step dt (`dt`).
    pub fn coefficient_at(&self, dt: f64) -> f64 {
        match self.dt {
            Some(t) => self.coefficient * (dt / t).min(1.0),
            None => self.coefficient,
        }
    }
}

fn default_shifting_model() -> String {
    "off".into()
}
fn default_shifting_coefficient() -> f64 {
    0.05
}
fn default_shifting_velocity() -> String {
    "carry".into()
}

impl Default for ShiftingCfg {
    fn default() -> Self {
        ShiftingCfg {
            model: default_shifting_model(),
            coefficient: default_shifting_coefficient(),
            dt: None,
            velocity: default_shifting_velocity(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionCfg {
    #[serde(default = "default_true")]
    pub enabled: bool,
    /// Pairs closer than distance * d_p that approach each other collide.
    #[serde(default = "default_col_dist")]
    pub distance: f64,
    /// Coefficient of restitution of the normal relative velocity.
    #[serde(default = "default_restitution")]
    pub restitution: f64,
    /// Pairs closer than overlap * d_p, approaching or not, are moved apart to that
    /// distance (0: off).
    #[serde(default = "default_overlap")]
    pub overlap: f64,
}

fn default_true() -> bool {
    true
}
fn default_col_dist() -> f64 {
    0.8
}
fn default_overlap() -> f64 {
    0.5
}
fn default_restitution() -> f64 {
    0.2
}

impl Default for CollisionCfg {
    fn default() -> Self {
        CollisionCfg {
            enabled: true,
            distance: default_col_dist(),
            restitution: default_restitution(),
            overlap: default_overlap(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputCfg {
    /// Output directory; `--out` overrides it. Default "out/<name>".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    /// Simulated seconds between snapshots; 0 writes only the first and last.
    #[serde(default = "default_interval")]
    pub interval: f64,
    /// Wall-clock seconds between progress lines.
    #[serde(default = "default_progress")]
    pub progress_interval: f64,
    /// Simulated seconds between checkpoints (`checkpoints/ckpt_<step>.h5`, the newest two
    /// kept, one more at the end of the run); 0: none. `mpsflow run --restart FILE`.
    #[serde(default)]
    pub checkpoint_interval: f64,
}

fn default_interval() -> f64 {
    0.01
}
fn default_progress() -> f64 {
    2.0
}

impl Default for OutputCfg {
    fn default() -> Self {
        OutputCfg {
            dir: None,
            interval: default_interval(),
            progress_interval: default_progress(),
            checkpoint_interval: 0.0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParallelCfg {
    /// Slabs are re-cut when the load imbalance max/mean over ranks exceeds this.
    #[serde(default = "default_imbalance")]
    pub rebalance_threshold: f64,
    /// Steps between checks of the load imbalance.
    #[serde(default = "default_rebalance_interval")]
    pub rebalance_interval: u64,
}

fn default_imbalance() -> f64 {
    1.10
}
fn default_rebalance_interval() -> u64 {
    20
}

impl Default for ParallelCfg {
    fn default() -> Self {
        ParallelCfg {
            rebalance_threshold: default_imbalance(),
            rebalance_interval: default_rebalance_interval(),
        }
    }
}

/// A region's shape, resolved and checked from the flat TOML table.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Box {
        lo: Vec<f64>,
        hi: Vec<f64>,
    },
    Sphere {
        center: Vec<f64>,
        radius: f64,
    },
    /// Axis-aligned semi-axes.
    Ellipsoid {
        center: Vec<f64>,
        radii: Vec<f64>,
    },
    /// Axis along the vertical; `center` is the centre of the base.
    Cylinder {
        center: Vec<f64>,
        radius: f64,
        height: f64,
    },
    /// Points with (x - point) . normal <= 0.
    HalfSpace {
        point: Vec<f64>,
        normal: Vec<f64>,
    },
}

impl Shape {
    pub fn contains(&self, x: &[f64]) -> bool {
        let d = x.len();
        match self {
            Shape::Box { lo, hi } => (0..d).all(|k| x[k] >= lo[k] && x[k] <= hi[k]),
            Shape::Sphere { center, radius } => {
                (0..d).map(|k| (x[k] - center[k]).powi(2)).sum::<f64>() <= radius * radius
            }
            Shape::Ellipsoid { center, radii } => {
                (0..d)
                    .map(|k| ((x[k] - center[k]) / radii[k]).powi(2))
                    .sum::<f64>()
                    <= 1.0
            }
            Shape::Cylinder {
                center,
                radius,
                height,
            } => {
                let v = d - 1;
                let r2: f64 = (0..v).map(|k| (x[k] - center[k]).powi(2)).sum();
                r2 <= radius * radius && x[v] >= center[v] && x[v] <= center[v] + height
            }
            Shape::HalfSpace { point, normal } => {
                (0..d).map(|k| (x[k] - point[k]) * normal[k]).sum::<f64>() <= 0.0
            }
        }
    }

    /// Axis-aligned bounding box, clipped to the domain.
    pub fn bounds(&self, dlo: &[f64], dhi: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d = dlo.len();
        match self {
            Shape::Box { lo, hi } => (
                (0..d).map(|k| lo[k].max(dlo[k])).collect(),
                (0..d).map(|k| hi[k].min(dhi[k])).collect(),
            ),
            Shape::Sphere { center, radius } => (
                (0..d).map(|k| (center[k] - radius).max(dlo[k])).collect(),
                (0..d).map(|k| (center[k] + radius).min(dhi[k])).collect(),
            ),
            Shape::Ellipsoid { center, radii } => (
                (0..d).map(|k| (center[k] - radii[k]).max(dlo[k])).collect(),
                (0..d).map(|k| (center[k] + radii[k]).min(dhi[k])).collect(),
            ),
            Shape::Cylinder {
                center,
                radius,
                height,
            } => {
                let v = d - 1;
                let lo = (0..d)
                    .map(|k| {
                        if k == v {
                            center[k]
                        } else {
                            center[k] - radius
                        }
                        .max(dlo[k])
                    })
                    .collect();
                let hi = (0..d)
                    .map(|k| {
                        if k == v {
                            center[k] + height
                        } else {
                            center[k] + radius
                        }
                        .min(dhi[k])
                    })
                    .collect();
                (lo, hi)
            }
            Shape::HalfSpace { .. } => (dlo.to_vec(), dhi.to_vec()),
        }
    }
}

/// Names of the axes, vertical last.
pub fn axis_names(dim: usize) -> &'static [&'static str] {
    if dim == 2 {
        &["x", "y"]
    } else {
        &["x", "y", "z"]
    }
}

/// A wall face: axis index and side (false = low, true = high).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    pub axis: usize,
    pub high: bool,
}

impl Case {
    /// Whether the free-surface particles take the gradient correction
    /// (`pressure.surface_correction`): as given, else in 2D only. Measured (docs/validation.md):
    /// in 2D it holds the top row of a tank at rest where it belongs; in 3D the corrected top
    /// layer of the tank slowly trades places with the second and the dam-break front runs
    /// further ahead.
    pub fn surface_correction(&self) -> bool {
        self.pressure.surface_correction.unwrap_or(self.dim == 2)
    }

    /// Reads a case file, applies `--set` overrides and validates it.
    pub fn load(path: &Path, sets: &[String]) -> Result<Case, CaseError> {
        let text = std::fs::read_to_string(path).map_err(|e| CaseError::Read {
            path: path.display().to_string(),
            cause: e,
        })?;
        Case::from_str_with(&text, sets)
    }

    /// Parses case text, applies overrides and validates.
    pub fn from_str_with(text: &str, sets: &[String]) -> Result<Case, CaseError> {
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| CaseError::Parse(e.to_string()))?;
        let mut root = toml::Value::Table(table);
        for s in sets {
            apply_set(&mut root, s)?;
        }
        crate::preset::apply(&mut root)?;
        let mut case: Case = Case::deserialize(root)
            .map_err(|e: toml::de::Error| CaseError::Parse(e.to_string()))?;
        case.validate()?;
        // Defaults that depend on other keys are filled in here, so that `case.toml` shows
        // the value in effect.
        let surface_correction = case.surface_correction();
        case.pressure.surface_correction = Some(surface_correction);
        Ok(case)
    }

    /// The case as TOML with every default filled in (written to `case.toml` in the output).
    pub fn to_toml(&self) -> Result<String, CaseError> {
        toml::to_string(self).map_err(|e| CaseError::Serialize(e.to_string()))
    }

    pub fn lattice(&self) -> Result<Lattice, CaseError> {
        Lattice::from_name(&self.particles.lattice, self.dim)
    }

    pub fn support_radius(&self) -> f64 {
        self.particles.support * self.particles.spacing
    }

    pub fn gravity(&self) -> Vec<f64> {
        if self.physics.gravity.is_empty() {
            vec![0.0; self.dim]
        } else {
            self.physics.gravity.clone()
        }
    }

    pub fn fluid_index(&self, name: &str) -> Option<usize> {
        self.fluids.iter().position(|f| f.name == name)
    }

    pub fn faces(&self) -> Result<Vec<Face>, CaseError> {
        self.parse_faces(&self.walls.faces, "walls.faces")
    }

    /// The walled faces with free slip (`walls.slip`, a subset of `walls.faces`).
    pub fn slip_faces(&self) -> Result<Vec<Face>, CaseError> {
        let slip = self.parse_faces(&self.walls.slip, "walls.slip")?;
        let faces = self.faces()?;
        for (f, name) in slip.iter().zip(&self.walls.slip) {
            if !faces.contains(f) {
                return Err(CaseError::Invalid {
                    key: "walls.slip".into(),
                    msg: format!(
                        "face \"{name}\" has no wall; add it to walls.faces or remove it from walls.slip"
                    ),
                });
            }
        }
        Ok(slip)
    }

    fn parse_faces(&self, list: &[String], key: &str) -> Result<Vec<Face>, CaseError> {
        let names = axis_names(self.dim);
        let mut out: Vec<Face> = Vec::new();
        for f in list {
            let (sign, ax) = f.split_at(f.len().min(1));
            let axis = names.iter().position(|n| *n == ax);
            let high = match sign {
                "-" => Some(false),
                "+" => Some(true),
                _ => None,
            };
            match (axis, high) {
                (Some(axis), Some(high)) => {
                    let face = Face { axis, high };
                    if out.contains(&face) {
                        return Err(CaseError::Invalid {
                            key: key.into(),
                            msg: format!("face \"{f}\" is listed twice"),
                        });
                    }
                    out.push(face);
                }
                _ => {
                    let valid: Vec<String> = names
                        .iter()
                        .flat_map(|n| [format!("\"-{n}\""), format!("\"+{n}\"")])
                        .collect();
                    return Err(CaseError::Invalid {
                        key: key.into(),
                        msg: format!(
                            "unknown face \"{f}\" for a {}D case; valid faces are {}",
                            self.dim,
                            valid.join(", ")
                        ),
                    });
                }
            }
        }
        Ok(out)
    }

    /// The resolved shape of region `i`.
    pub fn shape(&self, i: usize) -> Result<Shape, CaseError> {
        let r = &self.regions[i];
        let key = format!("region[{i}]");
        let d = self.dim;
        let vec_of = |v: &Option<Vec<f64>>, name: &str| -> Result<Vec<f64>, CaseError> {
            match v {
                Some(v) if v.len() == d && v.iter().all(|x| x.is_finite()) => Ok(v.clone()),
                Some(v) => Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!("needs {d} finite numbers, got {v:?}"),
                }),
                None => Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!("shape \"{}\" needs `{name}`", r.shape),
                }),
            }
        };
        let pos = |v: Option<f64>, name: &str| -> Result<f64, CaseError> {
            match v {
                Some(x) if x > 0.0 && x.is_finite() => Ok(x),
                Some(x) => Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!("must be a positive length, got {x}"),
                }),
                None => Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!("shape \"{}\" needs `{name}`", r.shape),
                }),
            }
        };
        let allowed: &[&str] = match r.shape.as_str() {
            "box" => &["lo", "hi"],
            "sphere" => &["center", "radius"],
            "ellipsoid" => &["center", "radii"],
            "cylinder" => &["center", "radius", "height"],
            "half_space" => &["point", "normal"],
            other => {
                return Err(CaseError::Invalid {
                    key: format!("{key}.shape"),
                    msg: format!(
                        "unknown shape \"{other}\"; use \"box\", \"sphere\", \"ellipsoid\", \"cylinder\" or \"half_space\""
                    ),
                })
            }
        };
        let present = [
            ("lo", r.lo.is_some()),
            ("hi", r.hi.is_some()),
            ("center", r.center.is_some()),
            ("radius", r.radius.is_some()),
            ("radii", r.radii.is_some()),
            ("height", r.height.is_some()),
            ("point", r.point.is_some()),
            ("normal", r.normal.is_some()),
        ];
        for (name, is) in present {
            if is && !allowed.contains(&name) {
                return Err(CaseError::Invalid {
                    key: format!("{key}.{name}"),
                    msg: format!(
                        "shape \"{}\" does not take `{name}` (it takes {})",
                        r.shape,
                        allowed.join(", ")
                    ),
                });
            }
        }
        let shape = match r.shape.as_str() {
            "box" => {
                let lo = vec_of(&r.lo, "lo")?;
                let hi = vec_of(&r.hi, "hi")?;
                if (0..d).any(|k| lo[k] >= hi[k]) {
                    return Err(CaseError::Invalid {
                        key: key.clone(),
                        msg: format!("box needs lo < hi on every axis, got lo {lo:?}, hi {hi:?}"),
                    });
                }
                Shape::Box { lo, hi }
            }
            "sphere" => Shape::Sphere {
                center: vec_of(&r.center, "center")?,
                radius: pos(r.radius, "radius")?,
            },
            "ellipsoid" => {
                let radii = vec_of(&r.radii, "radii")?;
                if radii.iter().any(|&x| x <= 0.0) {
                    return Err(CaseError::Invalid {
                        key: format!("{key}.radii"),
                        msg: format!("must all be positive lengths in m, got {radii:?}"),
                    });
                }
                Shape::Ellipsoid {
                    center: vec_of(&r.center, "center")?,
                    radii,
                }
            }
            "cylinder" => Shape::Cylinder {
                center: vec_of(&r.center, "center")?,
                radius: pos(r.radius, "radius")?,
                height: pos(r.height, "height")?,
            },
            _ => {
                let normal = vec_of(&r.normal, "normal")?;
                if normal.iter().all(|x| *x == 0.0) {
                    return Err(CaseError::Invalid {
                        key: format!("{key}.normal"),
                        msg: "must not be the zero vector".into(),
                    });
                }
                Shape::HalfSpace {
                    point: vec_of(&r.point, "point")?,
                    normal,
                }
            }
        };
        Ok(shape)
    }

    /// Checks every value that can be checked without generating particles.
    pub fn validate(&self) -> Result<(), CaseError> {
        let inv = |key: &str, msg: String| CaseError::Invalid {
            key: key.to_string(),
            msg,
        };
        if self.version != CASE_VERSION {
            return Err(inv(
                "version",
                format!(
                    "this build reads case format version {CASE_VERSION}, the file says {}",
                    self.version
                ),
            ));
        }
        if self.name.is_empty()
            || !self
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(inv(
                "name",
                format!(
                    "\"{}\" must be non-empty letters, digits, '_' or '-'",
                    self.name
                ),
            ));
        }
        if self.dim != 2 && self.dim != 3 {
            return Err(inv("dim", format!("must be 2 or 3, got {}", self.dim)));
        }
        let d = self.dim;
        let check_vec = |key: &str, v: &[f64]| -> Result<(), CaseError> {
            if v.len() != d {
                return Err(inv(
                    key,
                    format!("needs {d} numbers for a {d}D case, got {}", v.len()),
                ));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(inv(key, format!("must be finite, got {v:?}")));
            }
            Ok(())
        };
        check_vec("domain.lo", &self.domain.lo)?;
        check_vec("domain.hi", &self.domain.hi)?;
        if (0..d).any(|k| self.domain.lo[k] >= self.domain.hi[k]) {
            return Err(inv(
                "domain",
                format!(
                    "needs lo < hi on every axis, got lo {:?}, hi {:?}",
                    self.domain.lo, self.domain.hi
                ),
            ));
        }
        if !self.domain.periodic.is_empty() && self.domain.periodic.len() != d {
            return Err(inv(
                "domain.periodic",
                format!("needs {d} booleans, got {}", self.domain.periodic.len()),
            ));
        }
        let sp = self.particles.spacing;
        if !(sp > 0.0 && sp.is_finite()) {
            return Err(inv(
                "particles.spacing",
                format!("must be a positive length in m, got {sp}"),
            ));
        }
        let s = self.particles.support;
        if !(1.5..=4.0).contains(&s) {
            return Err(inv(
                "particles.support",
                format!("r_e / d_p must lie in [1.5, 4.0] (2.1 is usual), got {s}"),
            ));
        }
        self.lattice()?;
        let ext_min = (0..d)
            .map(|k| self.domain.hi[k] - self.domain.lo[k])
            .fold(f64::INFINITY, f64::min);
        if ext_min < 2.0 * sp {
            return Err(inv(
                "particles.spacing",
                format!(
                    "spacing {sp} m is larger than half the smallest domain extent {ext_min} m"
                ),
            ));
        }
        let g = self.gravity();
        check_vec("physics.gravity", &g)?;
        if self.fluids.is_empty() {
            return Err(inv(
                "fluid",
                "the case needs at least one [[fluid]] table".into(),
            ));
        }
        for (i, f) in self.fluids.iter().enumerate() {
            if f.name.is_empty() {
                return Err(inv(&format!("fluid[{i}].name"), "must not be empty".into()));
            }
            if self.fluids[..i].iter().any(|o| o.name == f.name) {
                return Err(inv(
                    &format!("fluid[{i}].name"),
                    format!("fluid \"{}\" is defined twice", f.name),
                ));
            }
            if !(f.density > 0.0 && f.density.is_finite()) {
                return Err(inv(
                    &format!("fluid[{i}].density"),
                    format!(
                        "must be a positive density in kg/m^3, got {} (fluid \"{}\")",
                        f.density, f.name
                    ),
                ));
            }
            if !(f.viscosity >= 0.0 && f.viscosity.is_finite()) {
                return Err(inv(
                    &format!("fluid[{i}].viscosity"),
                    format!(
                        "must be a kinematic viscosity >= 0 in m^2/s, got {} (fluid \"{}\")",
                        f.viscosity, f.name
                    ),
                ));
            }
        }
        self.validate_interfaces()?;
        if self.regions.is_empty() {
            return Err(inv(
                "region",
                "the case needs at least one [[region]] to fill with fluid".into(),
            ));
        }
        for (i, r) in self.regions.iter().enumerate() {
            if self.fluid_index(&r.fluid).is_none() {
                let names: Vec<&str> = self.fluids.iter().map(|f| f.name.as_str()).collect();
                return Err(inv(
                    &format!("region[{i}].fluid"),
                    format!(
                        "unknown fluid \"{}\"; the case defines {}",
                        r.fluid,
                        names.join(", ")
                    ),
                ));
            }
            let shape = self.shape(i)?;
            let (lo, hi) = shape.bounds(&self.domain.lo, &self.domain.hi);
            if (0..d).any(|k| lo[k] >= hi[k]) {
                return Err(inv(
                    &format!("region[{i}]"),
                    "lies outside the domain: move it inside domain.lo .. domain.hi".into(),
                ));
            }
        }
        self.faces()?;
        self.slip_faces()?;
        let t = &self.time;
        let pos = |key: &str, x: f64| -> Result<(), CaseError> {
            if x > 0.0 && x.is_finite() {
                Ok(())
            } else {
                Err(inv(key, format!("must be positive, got {x}")))
            }
        };
        pos("time.end", t.end)?;
        pos("time.dt_max", t.dt_max)?;
        pos("time.cfl", t.cfl)?;
        pos("time.viscous", t.viscous)?;
        pos("time.body_force", t.body_force)?;
        pos("time.capillary", t.capillary)?;
        if t.cfl > 1.0 {
            return Err(inv(
                "time.cfl",
                format!("must be <= 1 (0.1-0.2 is usual), got {}", t.cfl),
            ));
        }
        if let Some(m) = t.dt_min {
            pos("time.dt_min", m)?;
            if m > t.dt_max {
                return Err(inv(
                    "time.dt_min",
                    format!("{m} is larger than time.dt_max {}", t.dt_max),
                ));
            }
        }
        if let Some(v) = t.max_speed {
            pos("time.max_speed", v)?;
        }
        let p = &self.pressure;
        if !(0.0..=1.0).contains(&p.gamma) {
            return Err(inv(
                "pressure.gamma",
                format!("must lie in [0, 1], got {}", p.gamma),
            ));
        }
        if let Some(v) = p.gamma_dt {
            if !(v > 0.0 && v.is_finite()) {
                return Err(inv(
                    "pressure.gamma_dt",
                    format!("must be a time step > 0 in s, got {v}"),
                ));
            }
        }
        if !(p.tolerance > 0.0 && p.tolerance < 1.0) {
            return Err(inv(
                "pressure.tolerance",
                format!("must lie in (0, 1), got {}", p.tolerance),
            ));
        }
        if p.max_iterations == 0 {
            return Err(inv("pressure.max_iterations", "must be at least 1".into()));
        }
        if !(p.compressibility >= 0.0 && p.compressibility.is_finite()) {
            return Err(inv(
                "pressure.compressibility",
                format!("must be >= 0 in 1/Pa, got {}", p.compressibility),
            ));
        }
        let beta = p.surface_beta;
        if !(beta > 0.0 && beta < 1.0) {
            return Err(inv(
                "pressure.surface_beta",
                format!("must lie in (0, 1), got {beta}"),
            ));
        }
        if !(0.0..1.0).contains(&p.surface_density) {
            return Err(inv(
                "pressure.surface_density",
                format!("must lie in [0, 1), got {}", p.surface_density),
            ));
        }
        if !["auto", "on", "off"].contains(&p.free_surface.as_str()) {
            return Err(inv(
                "pressure.free_surface",
                format!(
                    "must be \"auto\", \"on\" or \"off\", got \"{}\"",
                    p.free_surface
                ),
            ));
        }
        crate::pressure::Preconditioner::from_name(&p.preconditioner)?;
        crate::pressure::GradientScheme::from_name(&p.gradient)?;
        crate::pressure::SourceScheme::from_name(&p.source)?;
        crate::pressure::LaplacianScheme::from_name(&p.laplacian)?;
        crate::viscosity::ViscosityMean::from_name(&self.physics.viscosity_mean)?;
        crate::viscosity::ViscousStress::from_name(&self.physics.viscous_stress)?;
        let c = &self.collision;
        if !(c.distance > 0.0 && c.distance < 1.0) {
            return Err(inv(
                "collision.distance",
                format!(
                    "must lie in (0, 1) (fraction of the spacing), got {}",
                    c.distance
                ),
            ));
        }
        if !(c.overlap >= 0.0 && c.overlap <= c.distance) {
            return Err(inv(
                "collision.overlap",
                format!(
                    "must lie in [0, collision.distance = {}] (fraction of the spacing; 0 turns \
                     the push off), got {}",
                    c.distance, c.overlap
                ),
            ));
        }
        if !(0.0..=1.0).contains(&c.restitution) {
            return Err(inv(
                "collision.restitution",
                format!("must lie in [0, 1], got {}", c.restitution),
            ));
        }
        let par = &self.parallel;
        if !(par.rebalance_threshold >= 1.0 && par.rebalance_threshold.is_finite()) {
            return Err(inv(
                "parallel.rebalance_threshold",
                format!(
                    "must be a finite ratio max/mean >= 1, got {}",
                    par.rebalance_threshold
                ),
            ));
        }
        if par.rebalance_interval == 0 {
            return Err(inv(
                "parallel.rebalance_interval",
                "must be at least 1 step".to_string(),
            ));
        }
        let o = &self.output;
        if !(o.interval >= 0.0 && o.interval.is_finite()) {
            return Err(inv(
                "output.interval",
                format!("must be >= 0 s, got {}", o.interval),
            ));
        }
        if !(o.checkpoint_interval >= 0.0 && o.checkpoint_interval.is_finite()) {
            return Err(inv(
                "output.checkpoint_interval",
                format!(
                    "must be >= 0 s (0: no checkpoints), got {}",
                    o.checkpoint_interval
                ),
            ));
        }
        if !(o.progress_interval >= 0.0 && o.progress_interval.is_finite()) {
            return Err(inv(
                "output.progress_interval",
                format!("must be >= 0 s, got {}", o.progress_interval),
            ));
        }
        self.validate_periodic()
    }

    /// Surface tensions, gas flags and explicit interfaces.
    fn validate_interfaces(&self) -> Result<(), CaseError> {
        let inv = |key: String, msg: String| CaseError::Invalid { key, msg };
        for (i, f) in self.fluids.iter().enumerate() {
            let s = f.surface_tension;
            if !(s >= 0.0 && s.is_finite()) {
                return Err(inv(
                    format!("fluid[{i}].surface_tension"),
                    format!(
                        "must be a tension >= 0 in N/m, got {s} (fluid \"{}\")",
                        f.name
                    ),
                ));
            }
            if f.gas != GasKind::Liquid && s > 0.0 {
                let what = if f.is_void() { "a void" } else { "a gas" };
                return Err(inv(
                    format!("fluid[{i}].surface_tension"),
                    format!(
                        "fluid \"{}\" is {what}: a tension is given on the liquid side (the \
                         liquid's surface_tension, against gas), so remove it here",
                        f.name
                    ),
                ));
            }
        }
        let st = &self.surface_tension;
        if !["potential", "csf", "none"].contains(&st.model.as_str()) {
            return Err(inv(
                "surface_tension.model".into(),
                format!(
                    "unknown model \"{}\"; available: \"potential\", \"csf\", \"none\"",
                    st.model
                ),
            ));
        }
        let sh = &self.shifting;
        if !["off", "lind"].contains(&sh.model.as_str()) {
            return Err(inv(
                "shifting.model".into(),
                format!(
                    "unknown model \"{}\"; available: \"off\", \"lind\"",
                    sh.model
                ),
            ));
        }
        if !["taylor", "carry"].contains(&sh.velocity.as_str()) {
            return Err(inv(
                "shifting.velocity".into(),
                format!(
                    "unknown rule \"{}\"; available: \"taylor\", \"carry\"",
                    sh.velocity
                ),
            ));
        }
        if !(sh.coefficient >= 0.0 && sh.coefficient <= 1.0) {
            return Err(inv(
                "shifting.coefficient".into(),
                format!("must lie in [0, 1], got {}", sh.coefficient),
            ));
        }
        if let Some(v) = sh.dt {
            if !(v > 0.0 && v.is_finite()) {
                return Err(inv(
                    "shifting.dt".into(),
                    format!("must be a time step > 0 in s, got {v}"),
                ));
            }
        }
        if !["corrected", "morris"].contains(&st.curvature.as_str()) {
            return Err(inv(
                "surface_tension.curvature".into(),
                format!(
                    "unknown curvature \"{}\"; available: \"corrected\", \"morris\"",
                    st.curvature
                ),
            ));
        }
        let with_particles = self.fluids.iter().filter(|f| !f.is_void()).count();
        if st.model == "csf"
            && with_particles >= 2
            && self.fluids.iter().any(|f| f.is_void())
            && self.fluids.iter().any(|f| f.surface_tension > 0.0)
        {
            let void = self
                .fluids
                .iter()
                .find(|f| f.is_void())
                .map(|f| f.name.as_str())
                .unwrap_or_default();
            return Err(inv(
                "surface_tension.model".into(),
                format!(
                    "\"csf\" puts no force on a liquid's surface against the void \"{void}\" (it \
                     needs particles on both sides), so a surface_tension there would be lost: \
                     make \"{void}\" a gas of particles (gas = true), use \"potential\", or set \
                     the tensions of the liquids that face it to 0"
                ),
            ));
        }
        if st.model == "csf"
            && with_particles < 2
            && self.fluids.iter().any(|f| f.surface_tension > 0.0)
        {
            return Err(inv(
                "surface_tension.model".into(),
                "\"csf\" needs the fluid on the other side of the surface as particles (add a \
                 gas fluid around the liquid), or use \"potential\" for a liquid facing void"
                    .into(),
            ));
        }
        if !(st.band > 0.5 && st.band < 1.0) {
            return Err(inv(
                "surface_tension.band".into(),
                format!(
                    "must lie in (0.5, 1), got {} (0.97 is the default)",
                    st.band
                ),
            ));
        }
        if !(st.beta > 0.0 && st.beta <= 1.0) {
            return Err(inv(
                "surface_tension.beta".into(),
                format!("must lie in (0, 1], got {}", st.beta),
            ));
        }
        if self.walls.pair_density == WallPairDensity::PerPhase {
            let mut densities: Vec<f64> = self.fluids.iter().map(|f| f.density).collect();
            densities.sort_by(f64::total_cmp);
            densities.dedup();
            let max = crate::pressure::ppe::MAX_CLASSES;
            if densities.len() > max {
                return Err(inv(
                    "walls.pair_density".into(),
                    format!(
                        "\"per_phase\" supports at most {max} distinct fluid densities, the \
                         case has {}: give fluids of nearly equal density one density, or \
                         choose \"fluid\"",
                        densities.len()
                    ),
                ));
            }
        }
        let mut seen: Vec<(usize, usize)> = Vec::new();
        for (k, itf) in self.interfaces.iter().enumerate() {
            let key = format!("interface[{k}].fluids");
            if itf.fluids.len() != 2 {
                return Err(inv(
                    key,
                    format!("needs two fluid names, got {}", itf.fluids.len()),
                ));
            }
            let mut idx = [0usize; 2];
            for (m, name) in itf.fluids.iter().enumerate() {
                idx[m] = self.fluid_index(name).ok_or_else(|| {
                    let names: Vec<&str> = self.fluids.iter().map(|f| f.name.as_str()).collect();
                    inv(
                        key.clone(),
                        format!(
                            "unknown fluid \"{name}\"; the case defines {}",
                            names.join(", ")
                        ),
                    )
                })?;
            }
            if idx[0] == idx[1] {
                return Err(inv(
                    key,
                    format!("names the same fluid \"{}\" twice", itf.fluids[0]),
                ));
            }
            if let Some(&v) = idx.iter().find(|&&i| self.fluids[i].is_void()) {
                return Err(inv(
                    key,
                    format!(
                        "names the void \"{}\": a liquid's tension against void is its own \
                         surface_tension, so give it there",
                        self.fluids[v].name
                    ),
                ));
            }
            let pair = (idx[0].min(idx[1]), idx[0].max(idx[1]));
            if seen.contains(&pair) {
                return Err(inv(
                    key,
                    format!(
                        "the pair {} / {} is given twice",
                        itf.fluids[0], itf.fluids[1]
                    ),
                ));
            }
            seen.push(pair);
            let t = itf.tension;
            if !(t >= 0.0 && t.is_finite()) {
                return Err(inv(
                    format!("interface[{k}].tension"),
                    format!("must be a tension >= 0 in N/m, got {t}"),
                ));
            }
        }
        Ok(())
    }

    /// Tension between fluids a and b [N/m]: an explicit `[[interface]]`, else a gas
    /// against a liquid takes the liquid's surface_tension, two liquids Antonoff's rule
    /// |sigma_a - sigma_b| (seed eq. 15), two gases none.
    pub fn pair_tension(&self, a: usize, b: usize) -> f64 {
        if a == b {
            return 0.0;
        }
        let (fa, fb) = (&self.fluids[a], &self.fluids[b]);
        for itf in &self.interfaces {
            let i = self.fluid_index(&itf.fluids[0]);
            let j = self.fluid_index(&itf.fluids[1]);
            if (i == Some(a) && j == Some(b)) || (i == Some(b) && j == Some(a)) {
                return itf.tension;
            }
        }
        let (ga, gb) = (fa.gas != GasKind::Liquid, fb.gas != GasKind::Liquid);
        match (ga, gb) {
            (true, true) => 0.0,
            (true, false) => fb.surface_tension,
            (false, true) => fa.surface_tension,
            (false, false) => (fa.surface_tension - fb.surface_tension).abs(),
        }
    }

    /// True for each periodic axis.
    pub fn periodic_axes(&self) -> Vec<bool> {
        (0..self.dim)
            .map(|k| self.domain.periodic.get(k).copied().unwrap_or(false))
            .collect()
    }

    /// A periodic axis has no walls, a length that is a whole number of lattice periods
    /// (so the lattice tiles across the boundary), and room for the halo on both sides.
    fn validate_periodic(&self) -> Result<(), CaseError> {
        let periodic = self.periodic_axes();
        if !periodic.iter().any(|p| *p) {
            return Ok(());
        }
        let lattice = self.lattice()?;
        let faces = self.faces()?;
        let dp = self.particles.spacing;
        let names = axis_names(self.dim);
        for k in (0..self.dim).filter(|&k| periodic[k]) {
            let a = names[k];
            if faces.iter().any(|f| f.axis == k) {
                return Err(CaseError::Invalid {
                    key: "domain.periodic".into(),
                    msg: format!(
                        "axis {a} is periodic, but walls.faces puts a wall on its face; remove \
                         \"-{a}\"/\"+{a}\" from walls.faces or make the axis non-periodic"
                    ),
                });
            }
            let (lo, hi) = (self.domain.lo[k], self.domain.hi[k]);
            let len = hi - lo;
            let period = lattice.period(k) * dp;
            let m = (len / period).round().max(1.0);
            if (len - m * period).abs() > 1e-6 * period {
                return Err(CaseError::Invalid {
                    key: format!("domain.hi.{k}"),
                    msg: format!(
                        "the periodic length along {a} ({len} m) must be a whole number of \
                         lattice periods ({period:.6e} m for the {} lattice at this spacing), \
                         e.g. domain.hi.{k} = {:.9}",
                        lattice.name(),
                        lo + m * period
                    ),
                });
            }
            if len < 3.0 * self.support_radius() {
                return Err(CaseError::Invalid {
                    key: "domain.periodic".into(),
                    msg: format!(
                        "the periodic length along {a} ({len} m) must be at least 3 r_e ({} m)",
                        3.0 * self.support_radius()
                    ),
                });
            }
        }
        Ok(())
    }
}

/// Applies one `dotted.path=value` override to the parsed table. Array elements are
/// addressed by index (`fluid.0.density=1000`). The value is read as TOML (number, bool,
/// array, quoted string); anything that is not valid TOML is taken as a bare string.
pub fn apply_set(root: &mut toml::Value, set: &str) -> Result<(), CaseError> {
    let bad = |msg: String| CaseError::Set {
        set: set.to_string(),
        msg,
    };
    let (path, raw) = set
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=VALUE".into()))?;
    let path = path.trim();
    if path.is_empty() {
        return Err(bad("the key is empty".into()));
    }
    let value: toml::Value = match format!("v = {}", raw.trim()).parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .ok_or_else(|| bad("could not read the value".into()))?,
        Err(_) => toml::Value::String(raw.trim().to_string()),
    };
    let parts: Vec<&str> = path.split('.').collect();
    let mut cur: &mut toml::Value = root;
    for (n, part) in parts.iter().enumerate() {
        let last = n + 1 == parts.len();
        match cur {
            toml::Value::Table(t) => {
                if last {
                    t.insert(part.to_string(), value);
                    return Ok(());
                }
                cur = t
                    .entry(part.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            }
            toml::Value::Array(a) => {
                let idx: usize = part.parse().map_err(|_| {
                    bad(format!(
                        "`{}` is a list: address its elements by index, e.g. {}.0",
                        parts[..n].join("."),
                        parts[..n].join(".")
                    ))
                })?;
                let len = a.len();
                let el = a.get_mut(idx).ok_or_else(|| {
                    bad(format!(
                        "index {idx} is past the end of `{}` ({len} elements)",
                        parts[..n].join(".")
                    ))
                })?;
                if last {
                    *el = value;
                    return Ok(());
                }
                cur = el;
            }
            _ => {
                return Err(bad(format!(
                    "`{}` is a value, not a table",
                    parts[..n].join(".")
                )))
            }
        }
    }
    Ok(())
}
