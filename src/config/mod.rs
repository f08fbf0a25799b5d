//! The case file: a TOML document, parsed with serde (unknown keys and unknown choice names
//! rejected), overridable from the command line with `--set dotted.path=value`, then
//! validated into a [`Case`].
//!
//! One file per section of the case (`particles.rs`, `pressure.rs`, ...), each with its keys,
//! their defaults, the choice enums of its keys (which the model code imports from here) and
//! its own `validate`; the rules that span sections are in `rules.rs`.
//!
//! Every key is documented with its unit in `docs/case-format.md`.

use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::error::CaseError;

/// A choice key's enum: its variants' names are the case file's spellings (snake_case), and
/// `name()` / `Display` give them back.
macro_rules! choice {
    (
        $(#[$m:meta])*
        pub enum $name:ident {
            $( $(#[$vm:meta])* $var:ident = $s:literal, )+
        }
    ) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum $name {
            $( $(#[$vm])* $var, )+
        }

        impl $name {
            /// Every choice, in the order of the docs.
            pub const ALL: &'static [$name] = &[$($name::$var),+];

            /// The name in the case file.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$var => $s,)+
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

pub mod amg;
pub mod collision;
pub mod domain;
pub mod film;
pub mod fluid;
pub mod gas_smoothing;
pub mod output;
pub mod parallel;
pub mod particles;
pub mod physics;
pub mod preset;
pub mod pressure;
pub mod region;
pub mod rules;
pub mod shifting;
pub mod surface_tension;
pub mod time;
pub mod walls;

pub use amg::{AmgCfg, AmgCoarsening, AmgKrylov, AmgSmoother};
pub use collision::CollisionCfg;
pub use domain::Domain;
pub use film::FilmCfg;
pub use fluid::{Fluid, GasKind, Interface};
pub use gas_smoothing::{GasSmoothingCfg, GasSmoothingModel};
pub use output::OutputCfg;
pub use parallel::ParallelCfg;
pub use particles::{Lattice, LatticeName, ParticlesCfg};
pub use physics::{Physics, ViscosityMean, ViscousStress};
pub use preset::Preset;
pub use pressure::{
    FreeSurface, GradientScheme, LaplacianScheme, Preconditioner, PressureCfg, SourceScheme,
};
pub use region::{Region, Shape, ShapeKind};
pub use shifting::{ShiftVelocity, ShiftingCfg, ShiftingModel};
pub use surface_tension::{Curvature, SurfaceTensionCfg, TensionModel};
pub use time::TimeCfg;
pub use walls::{Face, FaceName, WallPairDensity, WallSurface, Walls, MAX_CLASSES};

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
    /// (src/config/preset.rs, docs/tradeoff.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<Preset>,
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
    /// Thin liquid films between a gas body and another liquid that drain at the
    /// lubrication rate (film.rs); none unless given.
    #[serde(rename = "film", default, skip_serializing_if = "Vec::is_empty")]
    pub films: Vec<FilmCfg>,
    #[serde(default)]
    pub surface_tension: SurfaceTensionCfg,
    #[serde(default)]
    pub shifting: ShiftingCfg,
    /// The gas particles' velocities relaxed toward their neighbourhood (gas_smoothing.rs);
    /// off unless given.
    #[serde(default)]
    pub gas_smoothing: GasSmoothingCfg,
    #[serde(default)]
    pub output: OutputCfg,
    #[serde(default)]
    pub parallel: ParallelCfg,
}

/// The default of the boolean keys that are on unless turned off.
fn default_true() -> bool {
    true
}

/// Names of the axes, vertical last.
pub fn axis_names(dim: usize) -> &'static [&'static str] {
    if dim == 2 {
        &["x", "y"]
    } else {
        &["x", "y", "z"]
    }
}

/// `v` (the value of `key`) has `dim` finite numbers.
fn check_vec(key: &str, v: &[f64], dim: usize) -> Result<(), CaseError> {
    let inv = |msg: String| CaseError::Invalid {
        key: key.to_string(),
        msg,
    };
    if v.len() != dim {
        return Err(inv(format!(
            "needs {dim} numbers for a {dim}D case, got {}",
            v.len()
        )));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(inv(format!("must be finite, got {v:?}")));
    }
    Ok(())
}

impl Case {
    /// Whether the free-surface particles take the gradient correction
    /// (`PressureCfg::surface_correction`).
    pub fn surface_correction(&self) -> bool {
        self.pressure.surface_correction(self.dim)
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
        preset::apply(&mut root)?;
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
        self.particles.lattice(self.dim)
    }

    pub fn support_radius(&self) -> f64 {
        self.particles.support_radius()
    }

    pub fn gravity(&self) -> Vec<f64> {
        self.physics.gravity(self.dim)
    }

    pub fn faces(&self) -> Result<Vec<Face>, CaseError> {
        self.walls.faces(self.dim)
    }

    /// The walled faces with free slip (`walls.slip`, a subset of `walls.faces`).
    pub fn slip_faces(&self) -> Result<Vec<Face>, CaseError> {
        self.walls.slip_faces(self.dim)
    }

    /// The resolved shape of region `i`.
    pub fn shape(&self, i: usize) -> Result<Shape, CaseError> {
        self.regions[i].shape(i, self.dim)
    }

    /// True for each periodic axis.
    pub fn periodic_axes(&self) -> Vec<bool> {
        self.domain.periodic_axes(self.dim)
    }

    /// Checks every value that can be checked without generating particles: each section by
    /// itself, then the rules across sections (`rules.rs`), in the order of the case file.
    pub fn validate(&self) -> Result<(), CaseError> {
        self.validate_header()?;
        let d = self.dim;
        self.domain.validate(d)?;
        self.particles.validate(d)?;
        rules::spacing_fits_domain(self)?;
        self.physics.validate(d)?;
        rules::fluids(self)?;
        self.shifting.validate()?;
        gas_smoothing::validate(self)?;
        rules::tension_model(self)?;
        self.surface_tension.validate()?;
        rules::wall_pair_density(self)?;
        rules::interfaces(self)?;
        rules::regions(self)?;
        self.walls.validate(d)?;
        self.time.validate()?;
        rules::rest_step_bounded(self)?;
        self.pressure.validate()?;
        self.collision.validate()?;
        film::validate(self)?;
        self.parallel.validate()?;
        self.output.validate()?;
        rules::periodic(self)
    }

    /// `version`, `name` and `dim`.
    fn validate_header(&self) -> Result<(), CaseError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The case file's spelling of each choice is its `name()`, both ways.
    fn spells<T>(all: &[T])
    where
        T: Copy + PartialEq + std::fmt::Debug + std::fmt::Display + Serialize,
        T: for<'de> Deserialize<'de>,
    {
        for &c in all {
            let v = toml::Value::try_from(c).ok();
            assert_eq!(v, Some(toml::Value::String(c.to_string())), "{c:?}");
            let back = v.and_then(|v| T::deserialize(v).ok());
            assert_eq!(back, Some(c), "{c:?}");
        }
    }

    #[test]
    fn every_choice_is_spelled_as_its_name() {
        spells(LatticeName::ALL);
        spells(ViscosityMean::ALL);
        spells(ViscousStress::ALL);
        spells(TensionModel::ALL);
        spells(Curvature::ALL);
        spells(ShapeKind::ALL);
        spells(Preconditioner::ALL);
        spells(GradientScheme::ALL);
        spells(SourceScheme::ALL);
        spells(LaplacianScheme::ALL);
        spells(FreeSurface::ALL);
        spells(ShiftingModel::ALL);
        spells(ShiftVelocity::ALL);
        spells(GasSmoothingModel::ALL);
        spells(Preset::ALL);
        let faces = [
            FaceName::LoX,
            FaceName::HiX,
            FaceName::LoY,
            FaceName::HiY,
            FaceName::LoZ,
            FaceName::HiZ,
        ];
        spells(&faces);
    }

    fn base() -> String {
        std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/hydrostatic_2d.toml"),
        )
        .unwrap_or_default()
    }

    /// A bad name of a choice key fails at parse time, naming the key and the valid names;
    /// none falls back to a default.
    #[test]
    fn a_bad_choice_name_names_the_key_and_the_choices() {
        let cases = [
            (
                "shifting.velocity=\"interpolate\"",
                "unknown variant `interpolate`, expected `carry` or `taylor`\nin `shifting.velocity`",
            ),
            (
                "surface_tension.curvature=\"exact\"",
                "unknown variant `exact`, expected `corrected` or `morris`\nin `surface_tension.curvature`",
            ),
            (
                "pressure.free_surface=\"maybe\"",
                "unknown variant `maybe`, expected one of `auto`, `on`, `off`\nin `pressure.free_surface`",
            ),
            (
                "pressure.laplacian=\"fancy\"",
                "unknown variant `fancy`, expected `standard` or `higher_order`\nin `pressure.laplacian`",
            ),
            (
                "region.0.shape=\"cone\"",
                "unknown variant `cone`, expected one of `box`, `sphere`, `hemisphere`, `ellipsoid`, `cylinder`, `half_space`\nin `region.shape`",
            ),
            (
                "walls.slip=[\"+w\"]",
                "unknown variant `+w`, expected one of `-x`, `+x`, `-y`, `+y`, `-z`, `+z`\nin `walls.slip`",
            ),
            (
                "preset=\"quick\"",
                "`preset` unknown variant `quick`, expected one of `fast`, `balanced`, `accurate`",
            ),
            ("preset=3", "`preset` must be a string"),
            (
                "gas_smoothing.model=\"mean\"",
                "unknown variant `mean`, expected `off` or `xsph`\nin `gas_smoothing.model`",
            ),
            (
                "particles.lattice=\"cubic\"",
                "`particles.lattice` \"cubic\" is not a 2D lattice; use \"square\" or \"hex\"",
            ),
        ];
        for (set, want) in cases {
            let e = Case::from_str_with(&base(), &[set.to_string()])
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(
                e.contains(want),
                "--set {set}: got \"{e}\", want \"{want}\""
            );
        }
    }

    /// Every case file reads back from its `to_toml` (checkpoints and `case.toml` store it)
    /// to the same TOML.
    #[test]
    fn every_case_round_trips_through_to_toml() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
        let mut n = 0;
        for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            let text = std::fs::read_to_string(&p).unwrap_or_default();
            let once = Case::from_str_with(&text, &[]).and_then(|c| c.to_toml());
            let twice = once
                .as_ref()
                .map_err(|e| e.to_string())
                .and_then(|t| Case::from_str_with(t, &[]).map_err(|e| e.to_string()))
                .and_then(|c| c.to_toml().map_err(|e| e.to_string()));
            assert!(once.is_ok(), "{}: {:?}", p.display(), once.err());
            assert_eq!(once.ok(), twice.ok(), "{}", p.display());
            n += 1;
        }
        assert!(n > 10);
    }

    /// Without `time.dt_max` a case reads with no cap, writes none back, and its dt_min
    /// default follows the step at rest.
    #[test]
    fn dt_max_is_optional() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/bubble_water_oil.toml");
        let text = std::fs::read_to_string(path).unwrap_or_default();
        let text: String = text
            .lines()
            .filter(|l| !l.starts_with("dt_max"))
            .map(|l| format!("{l}\n"))
            .collect();
        let case = Case::from_str_with(&text, &[]).expect("the seed case without dt_max");
        assert_eq!(case.time.dt_max, None);
        assert_eq!(case.time.dt_max(), f64::INFINITY);
        assert_eq!(case.time.dt_min(6e-4), 6e-4 * 1e-4);
        let written = case.to_toml().expect("to_toml");
        assert!(!written.contains("dt_max"), "{written}");
        let back = Case::from_str_with(&written, &[]).expect("reads back");
        assert_eq!(back.time.dt_max, None);
    }

    /// `[gas_smoothing]` needs a gas of particles, a coefficient in (0, 1] and a step > 0.
    #[test]
    fn gas_smoothing_needs_a_gas_and_a_share_in_0_1() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR"));
        let read =
            |f: &str| std::fs::read_to_string(root.join("cases").join(f)).unwrap_or_default();
        let err = |text: &str, sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            Case::from_str_with(text, &sets)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        let on = "gas_smoothing.model=\"xsph\"";
        let e = err(&base(), &[on]);
        assert!(
            e.contains("`gas_smoothing.model`") && e.contains("the case has none"),
            "{e}"
        );
        let bubble = read("bubble_2d.toml");
        for bad in ["0", "1.5", "-0.1", "nan"] {
            let set = format!("gas_smoothing.coefficient={bad}");
            let e = err(&bubble, &[on, &set]);
            assert!(
                e.contains("`gas_smoothing.coefficient` must lie in (0, 1]"),
                "{bad}: {e}"
            );
        }
        for bad in ["0", "-1e-4", "inf"] {
            let set = format!("gas_smoothing.dt={bad}");
            let e = err(&bubble, &[on, &set]);
            assert!(
                e.contains("`gas_smoothing.dt` must be a time step > 0"),
                "{bad}: {e}"
            );
        }
        let case = Case::from_str_with(&bubble, &[on.to_string()]).expect("the 2D bubble");
        assert!(case.gas_smoothing.on());
        assert_eq!(case.gas_smoothing.coefficient, 0.1);
        assert_eq!(case.gas_smoothing.coefficient_at(1e-5), 0.1);
        // With its step set, the share follows dt below it and stays eps above.
        let sets = [on.to_string(), "gas_smoothing.dt=4e-4".to_string()];
        let timed = Case::from_str_with(&bubble, &sets).expect("the 2D bubble");
        assert!((timed.gas_smoothing.coefficient_at(1e-4) - 0.025).abs() < 1e-15);
        assert_eq!(timed.gas_smoothing.coefficient_at(8e-4), 0.1);
        let off = Case::from_str_with(&bubble, &[]).expect("the 2D bubble");
        assert!(!off.gas_smoothing.on());
    }
}
