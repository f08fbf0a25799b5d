//! Builds the initial particles of a case: fluid sites from the regions (a later region
//! overrides an earlier one), and wall plus dummy layers behind every walled face, all on
//! one lattice anchored at the domain's low corner.

use std::collections::HashMap;

use crate::config::{Case, Face};
use crate::error::{CaseError, SimError};
use crate::lattice::Lattice;
use crate::particles::{Kind, Particles};
use crate::Vector;

/// The generated scene.
pub struct Scene<const D: usize> {
    pub particles: Particles<D>,
    /// For each particle: for a dummy, the index of its nearest wall particle (pressure
    /// extrapolation); u32::MAX otherwise.
    pub partner: Vec<u32>,
    pub lattice: Lattice,
}

/// Counts of what a case generates, per fluid and per kind.
#[derive(Debug, Clone, Default)]
pub struct SceneCounts {
    pub per_fluid: Vec<usize>,
    pub wall: usize,
    pub dummy: usize,
}

impl SceneCounts {
    /// Counts the owned particles of `p` by fluid and kind.
    pub fn of<const D: usize>(p: &Particles<D>, nfluid: usize) -> SceneCounts {
        let mut per_fluid = vec![0; nfluid];
        for i in 0..p.n_owned {
            if p.kind[i] == Kind::Fluid {
                per_fluid[p.fluid[i] as usize] += 1;
            }
        }
        SceneCounts {
            per_fluid,
            wall: p.count(Kind::Wall),
            dummy: p.count(Kind::Dummy),
        }
    }
}

impl<const D: usize> Scene<D> {
    pub fn build(case: &Case) -> Result<Scene<D>, SimError> {
        let lattice = case.lattice()?;
        let dp = case.particles.spacing;
        let re = case.support_radius();
        let faces = case.faces()?;
        let lo = &case.domain.lo;
        let hi = &case.domain.hi;
        let tol = 1e-9 * dp;
        // Wall sites: up to half a spacing behind the face; dummies out to r_e behind that.
        let wall_depth = 0.5 * dp + tol;
        let thickness = 0.5 * dp + re + tol;
        let walled = |axis: usize, high: bool| faces.contains(&Face { axis, high });
        let mut ext_lo = lo.clone();
        let mut ext_hi = hi.clone();
        for f in &faces {
            if f.high {
                ext_hi[f.axis] += thickness;
            } else {
                ext_lo[f.axis] -= thickness;
            }
        }
        let sites = lattice.sites_in_box::<D>(dp, lo, &ext_lo, &ext_hi);
        let shapes: Vec<_> = (0..case.regions.len())
            .map(|i| case.shape(i))
            .collect::<Result<_, CaseError>>()?;
        let fluid_of_region: Vec<i32> = case
            .regions
            .iter()
            .map(|r| case.fluid_index(&r.fluid).map(|f| f as i32).unwrap_or(-1))
            .collect();

        let mut fluid_sites = Vec::new();
        let mut wall_sites = Vec::new();
        let mut dummy_sites = Vec::new();
        for s in sites {
            // Distance behind each face; a site on a walled face counts as behind it.
            let mut depth = 0.0f64;
            let mut behind = false;
            let mut dropped = false;
            for k in 0..D {
                let below = lo[k] - s[k];
                let above = s[k] - hi[k];
                let (out, high) = if below > above {
                    (below, false)
                } else {
                    (above, true)
                };
                if walled(k, high) && out >= -tol {
                    behind = true;
                    depth = depth.max(out.max(0.0));
                } else if out > tol {
                    dropped = true;
                }
            }
            if dropped {
                continue;
            }
            if behind {
                if depth <= wall_depth {
                    wall_sites.push(s);
                } else {
                    dummy_sites.push(s);
                }
                continue;
            }
            let x: Vec<f64> = (0..D).map(|k| s[k]).collect();
            let mut fluid = -1;
            for (shape, &f) in shapes.iter().zip(&fluid_of_region) {
                if shape.contains(&x) {
                    fluid = f;
                }
            }
            if fluid >= 0 {
                fluid_sites.push((s, fluid));
            }
        }
        if fluid_sites.is_empty() {
            return Err(SimError::NoParticles);
        }
        let total = fluid_sites.len() + wall_sites.len() + dummy_sites.len();
        if total >= u32::MAX as usize {
            return Err(SimError::TooManyParticles {
                count: total,
                limit: u32::MAX as usize - 1,
            });
        }
        let mut p = Particles::<D>::default();
        let mut id = 0u64;
        for (s, f) in fluid_sites {
            p.push(s, Kind::Fluid, f, id);
            id += 1;
        }
        let first_wall = p.len();
        for s in &wall_sites {
            p.push(*s, Kind::Wall, -1, id);
            id += 1;
        }
        let first_dummy = p.len();
        for s in &dummy_sites {
            p.push(*s, Kind::Dummy, -1, id);
            id += 1;
        }
        let mut partner = vec![u32::MAX; p.len()];
        // Nearest wall particle of each dummy, through a hash grid of the wall sites.
        let cell = 2.0 * dp;
        let key = |x: &Vector<D>| -> [i64; D] {
            let mut k = [0i64; D];
            for a in 0..D {
                k[a] = (x[a] / cell).floor() as i64;
            }
            k
        };
        let mut grid: HashMap<[i64; D], Vec<usize>> = HashMap::new();
        for (w, s) in wall_sites.iter().enumerate() {
            grid.entry(key(s)).or_default().push(first_wall + w);
        }
        for (d, s) in dummy_sites.iter().enumerate() {
            let c = key(s);
            let mut best = (f64::INFINITY, u32::MAX);
            let mut off = [-2i64; D];
            loop {
                let mut k = c;
                for a in 0..D {
                    k[a] += off[a];
                }
                if let Some(ws) = grid.get(&k) {
                    for &w in ws {
                        let r = (p.pos[w] - s).norm_squared();
                        if r < best.0 {
                            best = (r, w as u32);
                        }
                    }
                }
                let mut a = 0;
                loop {
                    off[a] += 1;
                    if off[a] <= 2 {
                        break;
                    }
                    off[a] = -2;
                    a += 1;
                    if a == D {
                        break;
                    }
                }
                if a == D {
                    break;
                }
            }
            partner[first_dummy + d] = best.1;
        }
        Ok(Scene {
            particles: p,
            partner,
            lattice,
        })
    }
}
