//! `[[fluid]]` and `[[interface]]`: the fluids' properties and the explicit tensions of
//! fluid pairs.

use serde::{Deserialize, Serialize};

use super::Case;
use crate::error::CaseError;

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

    /// Fluid `i`'s name, density and viscosity.
    pub fn validate(&self, i: usize) -> Result<(), CaseError> {
        let inv = |key: &str, msg: String| CaseError::Invalid {
            key: format!("fluid[{i}].{key}"),
            msg,
        };
        if self.name.is_empty() {
            return Err(inv("name", "must not be empty".into()));
        }
        if !(self.density > 0.0 && self.density.is_finite()) {
            return Err(inv(
                "density",
                format!(
                    "must be a positive density in kg/m^3, got {} (fluid \"{}\")",
                    self.density, self.name
                ),
            ));
        }
        if !(self.viscosity >= 0.0 && self.viscosity.is_finite()) {
            return Err(inv(
                "viscosity",
                format!(
                    "must be a kinematic viscosity >= 0 in m^2/s, got {} (fluid \"{}\")",
                    self.viscosity, self.name
                ),
            ));
        }
        Ok(())
    }

    /// Fluid `i`'s surface tension: >= 0, and none on a gas or a void.
    pub fn validate_tension(&self, i: usize) -> Result<(), CaseError> {
        let key = format!("fluid[{i}].surface_tension");
        let s = self.surface_tension;
        if !(s >= 0.0 && s.is_finite()) {
            return Err(CaseError::Invalid {
                key,
                msg: format!(
                    "must be a tension >= 0 in N/m, got {s} (fluid \"{}\")",
                    self.name
                ),
            });
        }
        if self.gas != GasKind::Liquid && s > 0.0 {
            let what = if self.is_void() { "a void" } else { "a gas" };
            return Err(CaseError::Invalid {
                key,
                msg: format!(
                    "fluid \"{}\" is {what}: a tension is given on the liquid side (the \
                     liquid's surface_tension, against gas), so remove it here",
                    self.name
                ),
            });
        }
        Ok(())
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

impl Case {
    pub fn fluid_index(&self, name: &str) -> Option<usize> {
        self.fluids.iter().position(|f| f.name == name)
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
}
