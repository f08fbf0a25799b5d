//! The poles of curved regions on the lattice. A sphere's (or an axis-aligned ellipsoid's)
//! top and bottom layers of sites are discs whose radius depends on where the pole falls
//! between two lattice layers: just above a layer, the top layer is a disc of a few sites
//! standing one layer above the next, a bump one layer high and a couple of spacings wide.
//! At the top of a gas bubble that bump is a perturbation of the interface at the scale
//! that the bubble's acceleration makes Rayleigh-Taylor unstable, and it grows into a spike
//! on the axis: at d_p = 2 mm the seed's bubble in 10 cs oil rose 5 mm higher in 0.08 s from
//! a top layer of 3 sites than from one of 23 (docs/validation/seed-cases.md, "The bubble's
//! pole"). `check` and `run` note such poles and name a centre that avoids them.

use crate::config::{Case, Shape};

/// A pole disc (in 2D a row's half-width) below this radius [d_p] is noted: the seed's
/// bubble at 2 mm has 0.76 (3 sites), its 2D cut 1.07 (3 sites), and both grew a spike; at
/// 4 mm, 1.85, it did not.
const THIN: f64 = 1.25;
/// The suggested centre makes both pole discs at least this wide [d_p].
const WIDE: f64 = 1.5;

/// The heights of the lattice's layers along the last axis: site `l` of that axis lies at
/// `lo + (l + 0.5) step` (`Lattice::layer_height`).
struct LayerHeights {
    lo: f64,
    step: f64,
}

impl LayerHeights {
    fn height(&self, l: f64) -> f64 {
        self.lo + (l + 0.5) * self.step
    }

    /// The highest and lowest layers within [bottom, top], if any.
    fn span(&self, bottom: f64, top: f64) -> Option<(f64, f64)> {
        let hi = ((top - self.lo) / self.step - 0.5 + 1e-9).floor();
        let lo = ((bottom - self.lo) / self.step - 0.5 - 1e-9).ceil();
        (hi >= lo).then_some((self.height(hi), self.height(lo)))
    }
}

/// A curved region's vertical extent and the radius of its horizontal section at a height
/// (the smallest semi-axis for an ellipsoid).
struct Curved {
    centre: f64,
    half_height: f64,
    /// The section's radius at the equator.
    equator: f64,
    /// Whether the region ends at its equator below (a hemisphere's flat face): its bottom
    /// layer is then a wide disc, never noted.
    flat_base: bool,
}

impl Curved {
    fn of(shape: &Shape) -> Option<Curved> {
        match shape {
            Shape::Sphere { center, radius } => Some(Curved {
                centre: *center.last()?,
                half_height: *radius,
                equator: *radius,
                flat_base: false,
            }),
            Shape::Hemisphere { center, radius } => Some(Curved {
                centre: *center.last()?,
                half_height: *radius,
                equator: *radius,
                flat_base: true,
            }),
            Shape::Ellipsoid { center, radii } => {
                let d = radii.len();
                Some(Curved {
                    centre: *center.last()?,
                    half_height: radii[d - 1],
                    equator: radii[..d - 1].iter().copied().fold(f64::INFINITY, f64::min),
                    flat_base: false,
                })
            }
            _ => None,
        }
    }

    /// The section's radius at height `z`, with the region's centre at `centre`.
    fn section(&self, centre: f64, z: f64) -> f64 {
        let u = (z - centre) / self.half_height;
        self.equator * (1.0 - u * u).max(0.0).sqrt()
    }

    /// The top and bottom layers' heights and their sections' radii, the centre at
    /// `centre`; None where no layer crosses the region.
    fn poles(&self, layers: &LayerHeights, centre: f64) -> Option<[(f64, f64); 2]> {
        let below = if self.flat_base {
            0.0
        } else {
            self.half_height
        };
        let (top, bottom) = layers.span(centre - below, centre + self.half_height)?;
        Some([
            (top, self.section(centre, top)),
            (bottom, self.section(centre, bottom)),
        ])
    }
}

/// A note for each sphere, hemisphere or ellipsoid whose top or bottom layer of sites is a
/// disc of less than `THIN` spacings in radius, with the nearest centre height (within half
/// a layer) that makes both of its pole discs at least `WIDE` spacings wide. Poles outside the domain are
/// not noted.
pub fn pole_notes(case: &Case) -> Vec<String> {
    let Ok(lattice) = case.lattice() else {
        return Vec::new();
    };
    let k = case.dim - 1;
    let dp = case.particles.spacing;
    let layers = LayerHeights {
        lo: case.domain.lo[k],
        step: lattice.step(k) * dp,
    };
    let (dlo, dhi) = (case.domain.lo[k], case.domain.hi[k]);
    let axis = crate::config::axis_names(case.dim)[k];
    let section = if case.dim == 2 {
        "a row of half-width"
    } else {
        "a disc of radius"
    };
    let mut notes = Vec::new();
    for (i, r) in case.regions.iter().enumerate() {
        let Some(c) = case.shape(i).ok().as_ref().and_then(Curved::of) else {
            continue;
        };
        let Some(poles) = c.poles(&layers, c.centre) else {
            continue;
        };
        let thin: Vec<String> = poles
            .iter()
            .zip(["top", "bottom"])
            .filter(|((z, s), _)| *s < THIN * dp && *z <= dhi && *z >= dlo)
            .map(|((z, s), name)| {
                format!(
                    "its {name} layer ({axis} = {z:.5} m) is {section} {:.2} d_p",
                    s / dp
                )
            })
            .collect();
        if thin.is_empty() {
            continue;
        }
        // The nearest centre whose poles stay wide for a twentieth of a layer either way
        // (a pole just under a layer is wide, and thin again a hair higher).
        let wide = |n: i32| {
            c.poles(&layers, c.centre + n as f64 / 100.0 * layers.step)
                .is_some_and(|p| p.iter().all(|(_, s)| *s >= WIDE * dp))
        };
        let better = (1..=50)
            .flat_map(|n| [n, -n])
            .find(|&n| (n - 5..=n + 5).all(wide))
            .map(|n| c.centre + n as f64 / 100.0 * layers.step);
        let fix = match better {
            Some(z) => format!(
                "a centre at {axis} = {z:.5} m ({:+.2} mm) makes both pole layers at least \
                 {WIDE} d_p wide",
                (z - c.centre) * 1e3
            ),
            None => "no centre within half a layer makes both pole layers wider".to_string(),
        };
        notes.push(format!(
            "region[{i}] ({}, fluid \"{}\"): {}, a bump of a few sites one layer high; at a \
             gas/liquid interface such a pole grows into a spike (docs/validation/seed-cases.md, \
             \"The bubble's pole\"); {fix}",
            r.shape,
            r.fluid,
            thin.join(" and ")
        ));
    }
    notes
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The seed's 10 cs case with its bubble's centre at `center_z` and spacing `spacing`.
    fn case(center_z: f64, spacing: f64) -> Case {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/bubble_oil_10cs.toml");
        let sets = [
            format!("region.2.center=[0.04, 0.04, {center_z}]"),
            format!("particles.spacing={spacing}"),
        ];
        Case::load(&path, &sets).expect("the seed case loads")
    }

    /// The seed's bubble at 2 mm, its centre 15 mm above the floor: 3 sites in the top
    /// layer (disc radius 0.76 d_p, counted on the built scene in seed-cases.md); 0.2 mm
    /// lower, 2.94 d_p. At 4 mm neither is thin.
    #[test]
    fn the_seed_bubbles_thin_top_is_noted_and_the_centre_that_avoids_it_named() {
        let notes = pole_notes(&case(0.015, 0.002));
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(notes[0].contains("region[2]"), "{}", notes[0]);
        assert!(
            notes[0].contains("top layer (z = 0.02694 m)"),
            "{}",
            notes[0]
        );
        assert!(notes[0].contains("radius 0.76 d_p"), "{}", notes[0]);
        assert!(!notes[0].contains("bottom"), "{}", notes[0]);
        let z: f64 = notes[0]
            .split("a centre at z = ")
            .nth(1)
            .and_then(|s| s.split(' ').next())
            .and_then(|s| s.parse().ok())
            .expect("a centre is named");
        assert!((z - 0.015).abs() <= 0.5 * 0.002 * (2.0f64 / 3.0).sqrt());
        assert!(pole_notes(&case(z, 0.002)).is_empty());
        assert!(pole_notes(&case(0.0148, 0.002)).is_empty());
        assert!(pole_notes(&case(0.015, 0.004)).is_empty());
    }
}
