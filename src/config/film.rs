//! `[[film]]`: the drainage of a thin liquid film between a gas body and another liquid
//! (film.rs, docs/method.md "Film drainage").

use serde::{Deserialize, Serialize};

use super::Case;
use crate::error::CaseError;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilmCfg {
    /// The film's liquid (the water a bubble carries into the oil).
    pub fluid: String,
    /// The gas inside the film (a gas of particles; its body sets the film's size).
    pub gas: String,
    /// The liquid outside the film.
    pub outside: String,
    /// The thickness at which the film ruptures [m], below `particles.spacing`.
    pub critical_thickness: f64,
}

fn inv(k: usize, key: &str, msg: String) -> CaseError {
    CaseError::Invalid {
        key: format!("film[{k}].{key}"),
        msg,
    }
}

/// Each `[[film]]` names a liquid, a gas of particles and another liquid, and a critical
/// thickness in (0, particles.spacing).
pub fn validate(case: &Case) -> Result<(), CaseError> {
    let names: Vec<&str> = case.fluids.iter().map(|f| f.name.as_str()).collect();
    for (k, f) in case.films.iter().enumerate() {
        let find = |key: &str, name: &str| {
            case.fluid_index(name).ok_or_else(|| {
                inv(
                    k,
                    key,
                    format!(
                        "unknown fluid \"{name}\"; the case defines {}",
                        names.join(", ")
                    ),
                )
            })
        };
        let (a, g, o) = (
            find("fluid", &f.fluid)?,
            find("gas", &f.gas)?,
            find("outside", &f.outside)?,
        );
        let liquid = |i: usize| !case.fluids[i].is_gas() && !case.fluids[i].is_void();
        if !liquid(a) {
            return Err(inv(
                k,
                "fluid",
                format!("\"{}\" must be a liquid (the film's)", f.fluid),
            ));
        }
        if !case.fluids[g].is_gas() {
            return Err(inv(
                k,
                "gas",
                format!(
                    "\"{}\" must be a gas of particles (gas = true): its body gives the film its size",
                    f.gas
                ),
            ));
        }
        if !liquid(o) || o == a {
            return Err(inv(
                k,
                "outside",
                format!(
                    "\"{}\" must be a liquid other than the film's \"{}\"",
                    f.outside, f.fluid
                ),
            ));
        }
        let dp = case.particles.spacing;
        if !(f.critical_thickness > 0.0 && f.critical_thickness < dp) {
            return Err(inv(
                k,
                "critical_thickness",
                format!(
                    "must lie in (0, particles.spacing = {dp}) m: a film of one layer of \
                     particles stands for any thickness below the spacing, got {}",
                    f.critical_thickness
                ),
            ));
        }
        if case.fluids[a].viscosity <= 0.0 || case.pair_tension(a, g) <= 0.0 {
            return Err(inv(
                k,
                "fluid",
                format!(
                    "\"{}\" needs a viscosity > 0 and a tension against \"{}\" > 0: they set \
                     the film's drainage rate",
                    f.fluid, f.gas
                ),
            ));
        }
        if case.films[..k]
            .iter()
            .any(|e| e.fluid == f.fluid && e.gas == f.gas && e.outside == f.outside)
        {
            return Err(inv(k, "fluid", "the same film is given twice".into()));
        }
    }
    Ok(())
}
