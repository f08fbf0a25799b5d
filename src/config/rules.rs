//! The rules that span sections of a case: fluids named by regions and interfaces, the
//! tension model against the fluids, the wall densities against the fluids, the spacing and
//! the regions against the domain, and the periodic axes against the walls and the lattice.
//! Each section checks its own keys (`validate` in its file).

use super::{axis_names, Case, TensionModel, WallPairDensity, MAX_CLASSES};
use crate::error::CaseError;

fn inv(key: impl Into<String>, msg: String) -> CaseError {
    CaseError::Invalid {
        key: key.into(),
        msg,
    }
}

/// The names of the case's fluids, for a message.
fn fluid_names(case: &Case) -> String {
    let names: Vec<&str> = case.fluids.iter().map(|f| f.name.as_str()).collect();
    names.join(", ")
}

/// The spacing fits twice into the smallest extent of the domain.
pub fn spacing_fits_domain(case: &Case) -> Result<(), CaseError> {
    let (dom, sp) = (&case.domain, case.particles.spacing);
    let ext_min = (0..case.dim)
        .map(|k| dom.hi[k] - dom.lo[k])
        .fold(f64::INFINITY, f64::min);
    if ext_min < 2.0 * sp {
        return Err(inv(
            "particles.spacing",
            format!("spacing {sp} m is larger than half the smallest domain extent {ext_min} m"),
        ));
    }
    Ok(())
}

/// At least one fluid, each valid by itself and named once.
pub fn fluids(case: &Case) -> Result<(), CaseError> {
    if case.fluids.is_empty() {
        return Err(inv(
            "fluid",
            "the case needs at least one [[fluid]] table".into(),
        ));
    }
    for (i, f) in case.fluids.iter().enumerate() {
        if !f.name.is_empty() && case.fluids[..i].iter().any(|o| o.name == f.name) {
            return Err(inv(
                format!("fluid[{i}].name"),
                format!("fluid \"{}\" is defined twice", f.name),
            ));
        }
        f.validate(i)?;
    }
    for (i, f) in case.fluids.iter().enumerate() {
        f.validate_tension(i)?;
    }
    Ok(())
}

/// CSF needs particles on both sides of every surface with a tension.
pub fn tension_model(case: &Case) -> Result<(), CaseError> {
    if case.surface_tension.model != TensionModel::Csf
        || !case.fluids.iter().any(|f| f.surface_tension > 0.0)
    {
        return Ok(());
    }
    let with_particles = case.fluids.iter().filter(|f| !f.is_void()).count();
    let void = case.fluids.iter().find(|f| f.is_void());
    if let (true, Some(void)) = (with_particles >= 2, void) {
        let void = &void.name;
        return Err(inv(
            "surface_tension.model",
            format!(
                "\"csf\" puts no force on a liquid's surface against the void \"{void}\" (it \
                 needs particles on both sides), so a surface_tension there would be lost: \
                 make \"{void}\" a gas of particles (gas = true), use \"potential\", or set \
                 the tensions of the liquids that face it to 0"
            ),
        ));
    }
    if with_particles < 2 {
        return Err(inv(
            "surface_tension.model",
            "\"csf\" needs the fluid on the other side of the surface as particles (add a \
             gas fluid around the liquid), or use \"potential\" for a liquid facing void"
                .into(),
        ));
    }
    Ok(())
}

/// `walls.pair_density = "per_phase"` supports at most `MAX_CLASSES` fluid densities.
pub fn wall_pair_density(case: &Case) -> Result<(), CaseError> {
    if case.walls.pair_density != WallPairDensity::PerPhase {
        return Ok(());
    }
    let mut densities: Vec<f64> = case.fluids.iter().map(|f| f.density).collect();
    densities.sort_by(f64::total_cmp);
    densities.dedup();
    if densities.len() > MAX_CLASSES {
        return Err(inv(
            "walls.pair_density",
            format!(
                "\"per_phase\" supports at most {MAX_CLASSES} distinct fluid densities, the \
                 case has {}: give fluids of nearly equal density one density, or choose \
                 \"fluid\"",
                densities.len()
            ),
        ));
    }
    Ok(())
}

/// Each `[[interface]]` names two different fluids with particles, each pair once, and a
/// tension >= 0.
pub fn interfaces(case: &Case) -> Result<(), CaseError> {
    let mut seen: Vec<(usize, usize)> = Vec::new();
    for (k, itf) in case.interfaces.iter().enumerate() {
        let key = format!("interface[{k}].fluids");
        if itf.fluids.len() != 2 {
            return Err(inv(
                key,
                format!("needs two fluid names, got {}", itf.fluids.len()),
            ));
        }
        let mut idx = [0usize; 2];
        for (m, name) in itf.fluids.iter().enumerate() {
            idx[m] = case.fluid_index(name).ok_or_else(|| {
                inv(
                    key.clone(),
                    format!(
                        "unknown fluid \"{name}\"; the case defines {}",
                        fluid_names(case)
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
        if let Some(&v) = idx.iter().find(|&&i| case.fluids[i].is_void()) {
            return Err(inv(
                key,
                format!(
                    "names the void \"{}\": a liquid's tension against void is its own \
                     surface_tension, so give it there",
                    case.fluids[v].name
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

/// At least one region, each of a defined fluid, with a valid shape inside the domain.
pub fn regions(case: &Case) -> Result<(), CaseError> {
    if case.regions.is_empty() {
        return Err(inv(
            "region",
            "the case needs at least one [[region]] to fill with fluid".into(),
        ));
    }
    let d = case.dim;
    for (i, r) in case.regions.iter().enumerate() {
        if case.fluid_index(&r.fluid).is_none() {
            return Err(inv(
                format!("region[{i}].fluid"),
                format!(
                    "unknown fluid \"{}\"; the case defines {}",
                    r.fluid,
                    fluid_names(case)
                ),
            ));
        }
        let shape = r.shape(i, d)?;
        let (lo, hi) = shape.bounds(&case.domain.lo, &case.domain.hi);
        if (0..d).any(|k| lo[k] >= hi[k]) {
            return Err(inv(
                format!("region[{i}]"),
                "lies outside the domain: move it inside domain.lo .. domain.hi".into(),
            ));
        }
    }
    Ok(())
}

/// A periodic axis has no walls, a length that is a whole number of lattice periods (so the
/// lattice tiles across the boundary), and room for the halo on both sides.
pub fn periodic(case: &Case) -> Result<(), CaseError> {
    let periodic = case.periodic_axes();
    if !periodic.iter().any(|p| *p) {
        return Ok(());
    }
    let lattice = case.lattice()?;
    let faces = case.faces()?;
    let dp = case.particles.spacing;
    let names = axis_names(case.dim);
    for k in (0..case.dim).filter(|&k| periodic[k]) {
        let a = names[k];
        if faces.iter().any(|f| f.axis == k) {
            return Err(inv(
                "domain.periodic",
                format!(
                    "axis {a} is periodic, but walls.faces puts a wall on its face; remove \
                     \"-{a}\"/\"+{a}\" from walls.faces or make the axis non-periodic"
                ),
            ));
        }
        let (lo, hi) = (case.domain.lo[k], case.domain.hi[k]);
        let len = hi - lo;
        let period = lattice.period(k) * dp;
        let m = (len / period).round().max(1.0);
        if (len - m * period).abs() > 1e-6 * period {
            return Err(inv(
                format!("domain.hi.{k}"),
                format!(
                    "the periodic length along {a} ({len} m) must be a whole number of \
                     lattice periods ({period:.6e} m for the {} lattice at this spacing), \
                     e.g. domain.hi.{k} = {:.9}",
                    lattice.name(),
                    lo + m * period
                ),
            ));
        }
        if len < 3.0 * case.support_radius() {
            return Err(inv(
                "domain.periodic",
                format!(
                    "the periodic length along {a} ({len} m) must be at least 3 r_e ({} m)",
                    3.0 * case.support_radius()
                ),
            ));
        }
    }
    Ok(())
}

/// Without `time.dt_max`, some limit bounds the step at rest: gravity (the body-force limit),
/// a viscosity (the viscous limit) or a surface tension (the capillary limit). The CFL limit
/// alone leaves the first step unbounded.
pub fn rest_step_bounded(case: &Case) -> Result<(), CaseError> {
    if case.time.dt_max.is_some() {
        return Ok(());
    }
    let f = &case.fluids;
    let gravity = case.physics.gravity.iter().any(|&g| g != 0.0);
    let viscous = f.iter().any(|a| !a.is_void() && a.viscosity > 0.0);
    let tension = case.surface_tension.model != TensionModel::None
        && (0..f.len()).filter(|&a| !f[a].is_void()).any(|a| {
            f[a].surface_tension > 0.0
                || (a + 1..f.len()).any(|b| !f[b].is_void() && case.pair_tension(a, b) > 0.0)
        });
    if gravity || viscous || tension {
        return Ok(());
    }
    Err(inv(
        "time.dt_max",
        "is needed here: without gravity, viscosity or surface tension no limit bounds the \
         step at rest (the CFL limit needs a speed)"
            .to_string(),
    ))
}
