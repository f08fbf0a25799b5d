//! The initial particles of a case: fluid sites from the regions (a later region overrides
//! an earlier one), and wall plus dummy layers behind every walled face, all on one lattice
//! anchored at the domain's low corner. `count` counts them without storing any;
//! `local::build` makes each rank's slab of them alone (start-up in O(N/P)).

pub mod local;
pub mod poles;
mod rows;

use crate::config::{Case, Face, Shape};
use crate::error::{CaseError, SimError};
use crate::lattice::Lattice;
use crate::particles::{Kind, Particles};
use crate::Vector;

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

/// The counts of `case`'s scene without storing a site, a row of the lattice at a time
/// (`rows`; `local::build` sorts the same sites by the same rule), in parallel over the
/// lattice's layers. Equal to the built scene's counts summed over the ranks.
pub fn count<const D: usize>(case: &Case) -> Result<SceneCounts, SimError> {
    use rayon::prelude::*;
    let mut plan = Plan::<D>::new(case)?;
    let reach = plan.reach(plan.first..=plan.last);
    plan.set_reach(reach);
    let classes = Classes::new(case, &plan.layers)?;
    let nf = case.fluids.len();
    let tally = (plan.first..=plan.last)
        .into_par_iter()
        .map(|l| {
            let mut t = vec![0u64; nf + 2];
            plan.rows(l, &mut |row| classes.count_row(row, &mut t));
            t
        })
        .reduce(
            || vec![0u64; nf + 2],
            |a, b| a.iter().zip(&b).map(|(x, y)| x + y).collect(),
        );
    let counts = SceneCounts {
        per_fluid: tally[..nf].iter().map(|&n| n as usize).collect(),
        wall: tally[nf] as usize,
        dummy: tally[nf + 1] as usize,
    };
    if counts.per_fluid.iter().all(|&n| n == 0) {
        return Err(SimError::NoParticles);
    }
    Ok(counts)
}

/// The lattice sites a case's scene is made of, layer by layer (a layer: the sites of one
/// index along the last axis, all at one height), in the domain grown behind its walled
/// faces; with the wall layers' reach once `set_reach` has it.
pub(crate) struct Plan<'a, const D: usize> {
    pub(crate) lattice: Lattice,
    pub(crate) dp: f64,
    pub(crate) layers: Layers<'a>,
    ext_lo: Vec<f64>,
    ext_hi: Vec<f64>,
    /// The layers that may hold a site: first..=last.
    pub(crate) first: i64,
    pub(crate) last: i64,
}

impl<'a, const D: usize> Plan<'a, D> {
    pub(crate) fn new(case: &'a Case) -> Result<Plan<'a, D>, SimError> {
        let lattice = case.lattice()?;
        let dp = case.particles.spacing;
        let layers = Layers::new::<D>(case, lattice)?;
        let (ext_lo, ext_hi) = layers.extended_box();
        let (first, last) = lattice.layers_of_box::<D>(dp, layers.lo, &ext_lo, &ext_hi);
        Ok(Plan {
            lattice,
            dp,
            layers,
            ext_lo,
            ext_hi,
            first,
            last,
        })
    }

    /// Calls `f` for each site of `layer`, first axis fastest.
    pub(crate) fn each(&self, layer: i64, f: &mut dyn FnMut(Vector<D>)) {
        let (lo, hi) = (&self.ext_lo, &self.ext_hi);
        self.lattice
            .for_each_site_in_layer::<D>(self.dp, self.layers.lo, lo, hi, layer, f)
    }

    /// Calls `f` for each row of `layer` (`Lattice::for_each_row_in_layer`).
    pub(crate) fn rows(&self, layer: i64, f: &mut dyn FnMut(&crate::lattice::Row<D>)) {
        let (lo, hi) = (&self.ext_lo, &self.ext_hi);
        self.lattice
            .for_each_row_in_layer::<D>(self.dp, self.layers.lo, lo, hi, layer, f)
    }

    /// The height of `layer`'s sites.
    pub(crate) fn height(&self, layer: i64) -> f64 {
        self.lattice
            .layer_height::<D>(self.dp, self.layers.lo, layer)
    }

    /// The wall layers' reach behind each face (low faces, then high) over the sites of
    /// `layers`, in parallel; the reach of all layers is the maximum over any split of them.
    pub(crate) fn reach(&self, layers: std::ops::RangeInclusive<i64>) -> Vec<f64> {
        use rayon::prelude::*;
        layers
            .into_par_iter()
            .map(|l| {
                let mut r = self.layers.no_reach(D);
                self.rows(l, &mut |row| self.layers.grow_reach_row(&mut r, row));
                [r.0, r.1].concat()
            })
            .reduce(
                || {
                    let r = self.layers.no_reach(D);
                    [r.0, r.1].concat()
                },
                |a, b| a.iter().zip(&b).map(|(x, y)| x.max(*y)).collect(),
            )
    }

    /// Sets the wall layers' reach (`reach`'s order) that sorts the sites.
    pub(crate) fn set_reach(&mut self, reach: Vec<f64>) {
        self.layers.reach_lo = reach[..D].to_vec();
        self.layers.reach_hi = reach[D..].to_vec();
    }
}

/// Where the wall and dummy layers of a case lie: wall sites are the first lattice layer
/// behind a walled face (less than one layer step behind it, whether or not the domain's
/// length is a whole number of steps); dummies out to r_e behind that.
pub(crate) struct Layers<'a> {
    lo: &'a [f64],
    hi: &'a [f64],
    faces: Vec<Face>,
    periodic: Vec<bool>,
    /// The lattice's layer step along each axis.
    step: Vec<f64>,
    re: f64,
    dp: f64,
    tol: f64,
    /// How far behind the low and high faces the deepest wall layer lies (`set_reach`).
    reach_lo: Vec<f64>,
    reach_hi: Vec<f64>,
}

impl<'a> Layers<'a> {
    fn new<const D: usize>(case: &'a Case, lattice: Lattice) -> Result<Layers<'a>, SimError> {
        let dp = case.particles.spacing;
        Ok(Layers {
            lo: &case.domain.lo,
            hi: &case.domain.hi,
            faces: case.faces()?,
            periodic: case.periodic_axes(),
            step: (0..D).map(|k| lattice.step(k) * dp).collect(),
            re: case.support_radius(),
            dp,
            tol: 1e-9 * dp,
            reach_lo: Vec::new(),
            reach_hi: Vec::new(),
        })
    }

    fn walled(&self, axis: usize, high: bool) -> bool {
        self.faces.contains(&Face { axis, high })
    }

    /// The domain grown behind each walled face by one layer step and r_e: the box the
    /// sites are generated in.
    fn extended_box(&self) -> (Vec<f64>, Vec<f64>) {
        let mut ext_lo = self.lo.to_vec();
        let mut ext_hi = self.hi.to_vec();
        for f in &self.faces {
            let thickness = self.step[f.axis] + self.re + self.tol;
            if f.high {
                ext_hi[f.axis] += thickness;
            } else {
                ext_lo[f.axis] -= thickness;
            }
        }
        (ext_lo, ext_hi)
    }

    /// The reach before any site: d_p / 2 behind every face.
    fn no_reach(&self, d: usize) -> (Vec<f64>, Vec<f64>) {
        (vec![0.5 * self.dp; d], vec![0.5 * self.dp; d])
    }

    /// The reach grown by site x: its depth behind a face where it lies in the first layer
    /// step behind it.
    fn grow_reach<const D: usize>(&self, (lo_r, hi_r): &mut (Vec<f64>, Vec<f64>), x: &Vector<D>) {
        let (lo, hi, step, tol) = (self.lo, self.hi, &self.step, self.tol);
        for k in 0..D {
            let below = lo[k] - x[k];
            let above = x[k] - hi[k];
            if below >= -tol && below < step[k] - tol {
                lo_r[k] = lo_r[k].max(below);
            }
            if above >= -tol && above < step[k] - tol {
                hi_r[k] = hi_r[k].max(above);
            }
        }
    }

    /// Where site `s` goes: dropped (outside the domain, past the dummies, or the image of a
    /// periodic site), a wall or dummy site (behind a walled face; a site on it counts as
    /// behind it), or inside the domain.
    pub(crate) fn place<const D: usize>(&self, s: &Vector<D>) -> Place {
        let (lo, hi, tol) = (self.lo, self.hi, self.tol);
        // Distance behind each face; a site on a walled face counts as behind it.
        let mut behind = false;
        // Behind the first wall layer of some face.
        let mut deep = false;
        let mut dropped = false;
        for k in 0..D {
            let below = lo[k] - s[k];
            let above = s[k] - hi[k];
            let (out, high) = if below > above {
                (below, false)
            } else {
                (above, true)
            };
            if self.periodic[k] {
                // Half-open [lo, hi): a site on the high face is the image of one on
                // the low face.
                if below > tol || s[k] >= hi[k] - tol {
                    dropped = true;
                }
            } else if self.walled(k, high) && out >= -tol {
                behind = true;
                deep |= out >= self.step[k] - tol;
                let reach = if high {
                    self.reach_hi[k]
                } else {
                    self.reach_lo[k]
                };
                if out > reach + self.re + tol {
                    dropped = true;
                }
            } else if out > tol {
                dropped = true;
            }
        }
        match (dropped, behind, deep) {
            (true, _, _) => Place::Dropped,
            (false, true, true) => Place::Dummy,
            (false, true, false) => Place::Wall,
            (false, false, _) => Place::Inside,
        }
    }
}

/// What a site becomes (`Classes::of`).
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Class {
    Dropped,
    Wall,
    Dummy,
    Fluid(i32),
}

/// The rule that sorts a case's sites: `Layers::place`, then inside the domain the fluid of
/// the last region that contains the site (none, or a void fluid: no particle).
pub(crate) struct Classes<'a> {
    case: &'a Case,
    layers: &'a Layers<'a>,
    shapes: Vec<Shape>,
    fluid_of_region: Vec<i32>,
}

impl<'a> Classes<'a> {
    pub(crate) fn new(case: &'a Case, layers: &'a Layers<'a>) -> Result<Classes<'a>, SimError> {
        let shapes: Vec<Shape> = (0..case.regions.len())
            .map(|i| case.shape(i))
            .collect::<Result<_, CaseError>>()?;
        let fluid_of_region: Vec<i32> = case
            .regions
            .iter()
            .map(|r| case.fluid_index(&r.fluid).map(|f| f as i32).unwrap_or(-1))
            .collect();
        Ok(Classes {
            case,
            layers,
            shapes,
            fluid_of_region,
        })
    }

    /// The case's fluids.
    pub(crate) fn fluids(&self) -> usize {
        self.case.fluids.len()
    }

    pub(crate) fn of<const D: usize>(&self, s: &Vector<D>) -> Class {
        match self.layers.place(s) {
            Place::Dropped => Class::Dropped,
            Place::Wall => Class::Wall,
            Place::Dummy => Class::Dummy,
            Place::Inside => {
                let mut fluid = -1;
                for (shape, &f) in self.shapes.iter().zip(&self.fluid_of_region) {
                    if shape.contains(s.as_slice()) {
                        fluid = f;
                    }
                }
                // A void fluid's region stays empty (and empties earlier regions there).
                if fluid >= 0 && !self.case.fluids[fluid as usize].is_void() {
                    Class::Fluid(fluid)
                } else {
                    Class::Dropped
                }
            }
        }
    }
}

/// Where a site goes (`Layers::place`).
pub(crate) enum Place {
    Dropped,
    Wall,
    Dummy,
    Inside,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case_with(region: &str, dim: usize) -> Case {
        let (lo, hi, g, lattice) = if dim == 2 {
            ("[0.0, 0.0]", "[1.0, 1.0]", "[0.0, -9.81]", "hex")
        } else {
            (
                "[0.0, 0.0, 0.0]",
                "[1.0, 1.0, 1.0]",
                "[0.0, 0.0, -9.81]",
                "hcp",
            )
        };
        let text = format!(
            "version = 1\nname = \"t\"\ndim = {dim}\n[domain]\nlo = {lo}\nhi = {hi}\n\
             [particles]\nspacing = 0.02\nlattice = \"{lattice}\"\n[physics]\ngravity = {g}\n\
             [[fluid]]\nname = \"w\"\ndensity = 1000.0\nviscosity = 1e-6\n\
             [[region]]\nfluid = \"w\"\n{region}\n[walls]\nfaces = [\"-y\"]\n\
             [time]\nend = 1.0\ndt_max = 1e-3\n"
        );
        Case::from_str_with(&text, &[]).unwrap()
    }

    /// Fluid volume of a region: particle count times the volume per particle.
    fn filled_volume<const D: usize>(case: &Case) -> f64 {
        let s = local::build::<D>(case, &crate::comm::Comm::serial()).unwrap();
        let n = s.particles.count(Kind::Fluid) as f64;
        n * s.lattice.volume_factor() * case.particles.spacing.powi(D as i32)
    }

    /// The counts site by site (`Classes::of` on every site of the plan), against which the
    /// row-wise `count` is checked.
    fn count_sites<const D: usize>(case: &Case) -> (Vec<u64>, Vec<f64>) {
        let mut plan = Plan::<D>::new(case).unwrap();
        let mut r = plan.layers.no_reach(D);
        for l in plan.first..=plan.last {
            plan.each(l, &mut |x| plan.layers.grow_reach(&mut r, &x));
        }
        let reach = [r.0, r.1].concat();
        plan.set_reach(reach.clone());
        let classes = Classes::new(case, &plan.layers).unwrap();
        let nf = case.fluids.len();
        let mut t = vec![0u64; nf + 2];
        for l in plan.first..=plan.last {
            plan.each(l, &mut |x| match classes.of(&x) {
                Class::Dropped => {}
                Class::Fluid(f) => t[f as usize] += 1,
                Class::Wall => t[nf] += 1,
                Class::Dummy => t[nf + 1] += 1,
            });
        }
        (t, reach)
    }

    /// Counting a row at a time gives the counts and the wall reach of sorting every site,
    /// for every case of cases/ at its own spacing and at two others, on the square and the
    /// staggered lattices.
    #[test]
    fn rows_count_as_the_sites_do() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        let mut checked = 0;
        for f in files {
            let base = Case::load(&f, &[]).unwrap();
            let dp = base.particles.spacing;
            for scale in [1.0, 1.37, 2.9] {
                let mut sets = vec![format!("particles.spacing={}", dp * scale)];
                if scale == 1.37 {
                    let l = if base.dim == 2 { "square" } else { "cubic" };
                    sets.push(format!("particles.lattice=\"{l}\""));
                }
                let Ok(case) = Case::load(&f, &sets) else {
                    // A spacing the case refuses (a periodic length off the lattice).
                    continue;
                };
                let (rows, sites) = if case.dim == 2 {
                    let mut p = Plan::<2>::new(&case).unwrap();
                    let r = p.reach(p.first..=p.last);
                    p.set_reach(r.clone());
                    (count::<2>(&case).map(|c| (c, r)), count_sites::<2>(&case))
                } else {
                    let mut p = Plan::<3>::new(&case).unwrap();
                    let r = p.reach(p.first..=p.last);
                    p.set_reach(r.clone());
                    (count::<3>(&case).map(|c| (c, r)), count_sites::<3>(&case))
                };
                let (c, reach) = rows.unwrap();
                let mut got: Vec<u64> = c.per_fluid.iter().map(|&n| n as u64).collect();
                got.extend([c.wall as u64, c.dummy as u64]);
                assert_eq!(got, sites.0, "{} {sets:?}", f.display());
                assert_eq!(reach, sites.1, "{} {sets:?}: reach", f.display());
                checked += 1;
            }
        }
        assert!(checked > 40, "{checked}");
        // Overlapping regions of every shape, a void, a tilted half-space, walls on some faces.
        for (dim, lattice) in [(2, "hex"), (2, "square"), (3, "hcp"), (3, "cubic")] {
            let v = |x: &[f64]| {
                let s: Vec<String> = x[..dim].iter().map(|a| format!("{a:?}")).collect();
                format!("[{}]", s.join(", "))
            };
            let regions = [
                format!("fluid = \"w\"\nshape = \"half_space\"\npoint = {}\nnormal = {}", v(&[0.0, 0.0, 0.61]), v(&[0.31, 0.17, 1.0])),
                format!("fluid = \"o\"\nshape = \"box\"\nlo = {}\nhi = {}", v(&[0.13, 0.21, 0.33]), v(&[0.77, 0.69, 0.81])),
                format!("fluid = \"vac\"\nshape = \"sphere\"\ncenter = {}\nradius = 0.23", v(&[0.41, 0.52, 0.47])),
                format!("fluid = \"w\"\nshape = \"ellipsoid\"\ncenter = {}\nradii = {}", v(&[0.55, 0.45, 0.5]), v(&[0.31, 0.12, 0.2])),
                format!("fluid = \"o\"\nshape = \"cylinder\"\ncenter = {}\nradius = 0.19\nheight = 0.37", v(&[0.83, 0.1, 0.05])),
            ];
            let (g, faces) = if dim == 2 {
                ("[0.0, -9.81]", "[\"-y\", \"+x\"]")
            } else {
                ("[0.0, 0.0, -9.81]", "[\"-z\", \"+x\", \"-y\"]")
            };
            let text = format!(
                "version = 1\nname = \"t\"\ndim = {dim}\n[domain]\nlo = {}\nhi = {}\n\
                 [particles]\nspacing = 0.013\nlattice = \"{lattice}\"\n[physics]\ngravity = {g}\n\
                 [[fluid]]\nname = \"w\"\ndensity = 1000.0\nviscosity = 1e-6\n\
                 [[fluid]]\nname = \"o\"\ndensity = 900.0\nviscosity = 1e-5\n\
                 [[fluid]]\nname = \"vac\"\ndensity = 1.0\nviscosity = 1e-5\ngas = \"void\"\n\
                 {}\n[walls]\nfaces = {faces}\n[time]\nend = 1.0\ndt_max = 1e-3\n",
                v(&[0.0; 3]),
                v(&[1.0, 0.93, 1.07]),
                regions
                    .iter()
                    .map(|r| format!("[[region]]\n{r}\n"))
                    .collect::<String>(),
            );
            let case = Case::from_str_with(&text, &[]).unwrap();
            let (rows, sites) = if dim == 2 {
                (count::<2>(&case).unwrap(), count_sites::<2>(&case).0)
            } else {
                (count::<3>(&case).unwrap(), count_sites::<3>(&case).0)
            };
            let mut got: Vec<u64> = rows.per_fluid.iter().map(|&n| n as u64).collect();
            got.extend([rows.wall as u64, rows.dummy as u64]);
            assert_eq!(got, sites, "{dim}D {lattice}");
            // The void holds none; the rest some.
            assert!(
                got[2] == 0 && [0, 1, 3, 4].iter().all(|&k| got[k] > 0),
                "{got:?}"
            );
        }
    }

    #[test]
    fn region_shapes_fill_their_volume() {
        let pi = std::f64::consts::PI;
        let cases: [(&str, usize, f64); 10] = [
            (
                "shape = \"ellipsoid\"\ncenter = [0.5, 0.5]\nradii = [0.35, 0.2]",
                2,
                pi * 0.35 * 0.2,
            ),
            (
                "shape = \"ellipsoid\"\ncenter = [0.5, 0.5, 0.5]\nradii = [0.3, 0.2, 0.25]",
                3,
                4.0 / 3.0 * pi * 0.3 * 0.2 * 0.25,
            ),
            ("shape = \"box\"\nlo = [0.2, 0.1]\nhi = [0.6, 0.5]", 2, 0.16),
            (
                "shape = \"sphere\"\ncenter = [0.5, 0.5]\nradius = 0.3",
                2,
                pi * 0.09,
            ),
            (
                "shape = \"cylinder\"\ncenter = [0.5, 0.1]\nradius = 0.2\nheight = 0.5",
                2,
                0.2,
            ),
            (
                "shape = \"half_space\"\npoint = [0.0, 0.4]\nnormal = [0.0, 1.0]",
                2,
                0.4,
            ),
            (
                "shape = \"sphere\"\ncenter = [0.5, 0.5, 0.5]\nradius = 0.3",
                3,
                4.0 / 3.0 * pi * 0.027,
            ),
            (
                "shape = \"cylinder\"\ncenter = [0.5, 0.5, 0.1]\nradius = 0.25\nheight = 0.4",
                3,
                pi * 0.0625 * 0.4,
            ),
            (
                "shape = \"hemisphere\"\ncenter = [0.5, 0.3]\nradius = 0.3",
                2,
                pi * 0.09 / 2.0,
            ),
            (
                "shape = \"hemisphere\"\ncenter = [0.5, 0.5, 0.3]\nradius = 0.3",
                3,
                2.0 / 3.0 * pi * 0.027,
            ),
        ];
        for (region, dim, exact) in cases {
            let case = case_with(region, dim);
            let v = if dim == 2 {
                filled_volume::<2>(&case)
            } else {
                filled_volume::<3>(&case)
            };
            let rel = (v - exact).abs() / exact;
            assert!(
                rel < 0.05,
                "{region}: volume {v} vs {exact} ({:.1}%)",
                100.0 * rel
            );
        }
    }

    #[test]
    fn a_hemisphere_is_the_upper_half_with_its_flat_face_down() {
        let case = case_with(
            "shape = \"hemisphere\"\ncenter = [0.5, 0.4, 0.3]\nradius = 0.2",
            3,
        );
        let s = local::build::<3>(&case, &crate::comm::Comm::serial()).unwrap();
        let p = &s.particles;
        let z: Vec<f64> = (0..p.n_owned)
            .filter(|&i| p.kind[i] == Kind::Fluid)
            .map(|i| p.pos[i][2])
            .collect();
        let (lo, hi) = z
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(
            (0.3..0.3 + 0.02).contains(&lo),
            "lowest site {lo}: the flat face at 0.3"
        );
        assert!(
            hi > 0.5 - 0.02 && hi <= 0.5,
            "highest site {hi}: the dome's top at 0.5"
        );
        let below = z.iter().filter(|&&x| x < 0.4).count();
        assert!(
            below > z.len() / 2,
            "a dome holds most of its volume in its lower half"
        );
    }

    #[test]
    fn fluid_inside_walls_and_dummies_behind_the_face() {
        let case = case_with("shape = \"box\"\nlo = [0.0, 0.0]\nhi = [1.0, 0.5]", 2);
        let s = local::build::<2>(&case, &crate::comm::Comm::serial()).unwrap();
        let p = &s.particles;
        let re = case.support_radius();
        for i in 0..p.len() {
            let y = p.pos[i][1];
            match p.kind[i] {
                Kind::Fluid => assert!(y > 0.0 && y <= 0.5 + 1e-9),
                Kind::Wall => assert!((-0.5 * 0.02 - 1e-9..=0.0).contains(&y)),
                Kind::Dummy => assert!(y < -0.5 * 0.02 && y >= -(0.5 * 0.02 + re) - 1e-9),
            }
        }
        // Every dummy has a wall partner within r_e.
        for i in 0..p.len() {
            if p.kind[i] == Kind::Dummy {
                let w = p.partner[i] as usize;
                assert_eq!(p.kind[w], Kind::Wall);
                assert!((p.pos[w] - p.pos[i]).norm() < re);
            }
        }
    }
}
