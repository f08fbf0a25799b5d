//! Fluids and their pairs: densities, viscosities, gas flags and pair tensions of every
//! fluid of the case, and the smoothed density of seed eq. 2 where fluids of different
//! density meet.
//!
//! Smoothed density (Shepard form of seed eq. 2): rho_i = sum_j rho0_j w_ij / sum_j w_ij
//! over the fluid neighbours j of i (i excluded), so that a particle whose neighbours are
//! all of its own fluid keeps its fluid's density exactly (the plain form of eq. 2,
//! sum m_j w_ij / integral w dV, gives 0.80 rho on HCP and 0.74 rho on cubic; see
//! ../shared/notes/method.md section 4). Fluid particles take it with
//! `physics.density_smoothing`. Wall particles always take it when the fluids' densities
//! differ: the pairwise PPE coefficient 2 / (rho_i + rho_j) between a gas particle and a
//! wall of the first fluid's density would be 1000x too small, the wall would not hold the
//! gas back, and gas particles pass through walls (seen on bubble_water). A particle
//! without fluid neighbours keeps rho0. With `walls.pair_density = "harmonic"` a wall
//! particle takes the harmonic mean instead (`harmonic_density`), and it is then the
//! wall's density in the pair coefficient too.

use crate::config::Case;
use crate::forces::ParticleView;
use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

/// The fluids of a case and their pairs.
#[derive(Debug, Clone)]
pub struct Phases {
    pub names: Vec<String>,
    pub density: Vec<f64>,
    /// Dynamic viscosity rho nu [Pa s].
    pub dynamic_viscosity: Vec<f64>,
    /// A gas of particles.
    pub gas: Vec<bool>,
    /// A void (`gas = "void"`): no particles, left out of the pairs and the statistics.
    pub void: Vec<bool>,
    /// tension[a * n + b]: tension of the a/b interface [N/m] (0 on the diagonal).
    pub tension: Vec<f64>,
    /// Whether fluid particles take the smoothed density (several fluids of different
    /// density, and `physics.density_smoothing`).
    pub smoothing: bool,
    /// Whether wall particles take it (several fluids of different density).
    pub wall_smoothing: bool,
}

impl Phases {
    pub fn from_case(case: &Case) -> Phases {
        let n = case.fluids.len();
        let mut tension = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                tension[a * n + b] = case.pair_tension(a, b);
            }
        }
        let density: Vec<f64> = case.fluids.iter().map(|f| f.density).collect();
        // Only fluids with particles count (a void's density is never used).
        let real: Vec<f64> = case
            .fluids
            .iter()
            .filter(|f| !f.is_void())
            .map(|f| f.density)
            .collect();
        let varies = real.iter().any(|&r| r != real[0]);
        Phases {
            names: case.fluids.iter().map(|f| f.name.clone()).collect(),
            dynamic_viscosity: case
                .fluids
                .iter()
                .map(|f| f.density * f.viscosity)
                .collect(),
            gas: case.fluids.iter().map(|f| f.is_gas()).collect(),
            void: case.fluids.iter().map(|f| f.is_void()).collect(),
            density,
            tension,
            smoothing: varies && case.physics.density_smoothing,
            wall_smoothing: varies,
        }
    }

    pub fn len(&self) -> usize {
        self.names.len()
    }

    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }

    /// Tension of the a/b interface [N/m].
    pub fn pair_tension(&self, a: usize, b: usize) -> f64 {
        self.tension[a * self.len() + b]
    }

    /// The unordered pairs (a < b) of distinct fluids.
    /// The pairs of fluids with particles (voids left out), a < b.
    pub fn pairs(&self) -> Vec<(usize, usize)> {
        let n = self.len();
        let void = &self.void;
        (0..n)
            .filter(|&a| !void[a])
            .flat_map(|a| (a + 1..n).filter(|&b| !void[b]).map(move |b| (a, b)))
            .collect()
    }

    /// The number of fluids with particles.
    pub fn with_particles(&self) -> usize {
        self.void.iter().filter(|&&v| !v).count()
    }
}

/// Smoothed density of particle i (fluid or wall) from the fluid densities `rho0` of its
/// neighbours; rho0[i] where it has no fluid neighbour.
#[inline(always)]
pub fn smoothed_density<const D: usize>(
    i: usize,
    pos: &[Vector<D>],
    kind: &[Kind],
    rho0: &[f64],
    list: &NeighborList,
    re: f64,
) -> f64 {
    // rho0_i + sum (rho0_j - rho0_i) w / sum w: the same value, but exactly rho0_i (not
    // to within rounding) where every neighbour is of i's fluid.
    let r = rho0[i];
    let mut num = 0.0;
    let mut den = 0.0;
    list.for_each_within(i, pos, re, |j, _, _, w| {
        if kind[j] == Kind::Fluid {
            num += (rho0[j] - r) * w;
            den += w;
        }
    });
    if den > 0.0 {
        r + num / den
    } else {
        r
    }
}

/// The harmonic mean of the densities `rho0` of the fluid neighbours of wall particle i,
/// weighted by w_ij (`walls.pair_density = "harmonic"`): sum w / sum (w / rho0_j), exactly
/// the fluid's density where every fluid neighbour is of one fluid, rho0[i] where there is
/// none. It averages the mobility 1 / rho that the pair coefficient carries, so a wall at a
/// gas/liquid contact line is near the gas's density (one gas neighbour in ten by weight
/// gives about ten times the gas's) and holds the gas back, where the arithmetic mean would
/// be near the liquid's and let the gas through.
#[inline(always)]
pub fn harmonic_density<const D: usize>(
    i: usize,
    pos: &[Vector<D>],
    kind: &[Kind],
    rho0: &[f64],
    list: &NeighborList,
    re: f64,
) -> f64 {
    let (mut first, mut same) = (f64::NAN, true);
    let (mut num, mut den) = (0.0, 0.0);
    list.for_each_within(i, pos, re, |j, _, _, w| {
        if kind[j] == Kind::Fluid {
            if first.is_nan() {
                first = rho0[j];
            }
            same &= rho0[j] == first;
            num += w;
            den += w / rho0[j];
        }
    });
    if first.is_nan() {
        rho0[i]
    } else if same {
        first
    } else {
        num / den
    }
}

/// The density of the nearest fluid neighbour of wall particle i (`walls.pair_density =
/// "nearest"`): the phase at the wall's own place, rho0[i] where it has no fluid neighbour.
/// Of neighbours at exactly the same distance the denser is taken, so the result does not
/// depend on the order of the list. Beside a stratified column this keeps the wall's
/// pressure that of the fluid level with it: with beta = 2 / (rho_j + rho_w) a wall then
/// joins the hydrostatic pressure of both phases as a fluid particle in its place would,
/// where a mean over its neighbours (`harmonic_density`) ties a wall below the gas/liquid
/// interface to the gas's pressure (docs/validation/layers-at-rest.md).
#[inline(always)]
pub fn nearest_density<const D: usize>(
    i: usize,
    pos: &[Vector<D>],
    kind: &[Kind],
    rho0: &[f64],
    list: &NeighborList,
    re: f64,
) -> f64 {
    let (mut best, mut rho) = (f64::INFINITY, rho0[i]);
    list.for_each_within(i, pos, re, |j, _, r2, _| {
        if kind[j] == Kind::Fluid && (r2 < best || (r2 == best && rho0[j] > rho)) {
            best = r2;
            rho = rho0[j];
        }
    });
    rho
}

/// Interface judgement of seed eq. 11 for the interface-area statistics (seed eq. 16):
/// fluid particle i is on the interface of its fluid with fluid b when it has fewer than
/// `beta_count` neighbours of its own phase (walls and dummies count as its own phase) and
/// at least one neighbour of fluid b. Adds 1 to `counts[b]` for each such b.
#[inline(always)]
pub fn interface_counts<const D: usize>(
    i: usize,
    v: &ParticleView<'_, D>,
    re: f64,
    beta_count: f64,
    seen: &mut [bool],
    counts: &mut [u64],
) {
    let (pos, kind, fluid, list) = (v.pos, v.kind, v.fluid, v.list);
    let fi = fluid[i];
    seen.iter_mut().for_each(|s| *s = false);
    let mut same = 0u32;
    list.for_each_within(i, pos, re, |j, _, _, _| {
        if kind[j] != Kind::Fluid || fluid[j] == fi {
            same += 1;
        } else {
            seen[fluid[j] as usize] = true;
        }
    });
    if (same as f64) < beta_count {
        for (b, s) in seen.iter().enumerate() {
            if *s {
                counts[b] += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::Lattice;
    use crate::neighbor::{build_list, CellGrid};

    /// A hex patch, water below y = 0 and air above: the smoothed density keeps a bulk
    /// particle's density exactly, and lies between the two next to the interface.
    #[test]
    fn smoothed_density_keeps_the_bulk_exact_and_blends_the_interface() {
        let dp = 0.001;
        let re = 2.1 * dp;
        let pos = Lattice::Hex.sites_in_box::<2>(dp, &[0.0, 0.0], &[-0.01, -0.01], &[0.01, 0.01]);
        let kind = vec![Kind::Fluid; pos.len()];
        let rho0: Vec<f64> = pos
            .iter()
            .map(|x| if x[1] < 0.0 { 997.0 } else { 1.18 })
            .collect();
        let ids: Vec<u64> = (0..pos.len() as u64).collect();
        let grid = CellGrid::build(&pos, &ids, re);
        let mut list = NeighborList::default();
        build_list(&pos, pos.len(), re, &grid, &mut list, |_| true);
        let interior = |x: &Vector<2>| x[0].abs() < 0.006;
        for (i, x) in pos.iter().enumerate().filter(|(_, x)| interior(x)) {
            let r = smoothed_density(i, &pos, &kind, &rho0, &list, re);
            if x[1] < -re - 0.006 || (x[1] > re && x[1] < 0.006) {
                assert_eq!(r, rho0[i], "bulk particle at {x:?}");
            }
            if x[1].abs() < 0.5 * dp {
                assert!(r > 1.18 && r < 997.0, "interface particle at {x:?}: {r}");
            }
        }
    }

    /// A column of wall particles at x = 0 beside a hex patch, water below y = 0 and air
    /// above: a wall takes exactly the one fluid's density where it has one, its own where
    /// it has none, and at the contact line lies between the two, far nearer the gas than
    /// the arithmetic smoothing.
    /// A hex patch of water (y < 0) under air at x > 0, a column of wall particles at
    /// x = -0.5 d_p (d_p = 1 mm) whose heights are offset by `shift`, and one wall far from
    /// any fluid (density 500): positions, kinds, densities, list, fluid count, r_e.
    fn wall_column(
        shift: f64,
    ) -> (
        Vec<Vector<2>>,
        Vec<Kind>,
        Vec<f64>,
        NeighborList,
        usize,
        f64,
    ) {
        let dp = 0.001;
        let re = 2.1 * dp;
        let mut pos =
            Lattice::Hex.sites_in_box::<2>(dp, &[0.0, 0.0], &[0.0005, -0.01], &[0.01, 0.01]);
        let nf = pos.len();
        for k in -9..=9 {
            pos.push(Vector::<2>::new(-0.0005, k as f64 * dp + shift));
        }
        pos.push(Vector::<2>::new(-0.0005, 0.1)); // far from any fluid
        let kind: Vec<Kind> = (0..pos.len())
            .map(|i| if i < nf { Kind::Fluid } else { Kind::Wall })
            .collect();
        let rho0: Vec<f64> = pos
            .iter()
            .enumerate()
            .map(|(i, x)| match (i < nf, x[1] < 0.0) {
                (false, _) => 500.0,
                (true, true) => 997.0,
                (true, false) => 1.18,
            })
            .collect();
        let ids: Vec<u64> = (0..pos.len() as u64).collect();
        let grid = CellGrid::build(&pos, &ids, re);
        let mut list = NeighborList::default();
        build_list(&pos, pos.len(), re, &grid, &mut list, |_| true);
        (pos, kind, rho0, list, nf, re)
    }

    #[test]
    fn harmonic_wall_density_is_exact_in_one_fluid_and_near_the_gas_at_a_contact_line() {
        let dp = 0.001;
        let (pos, kind, rho0, list, nf, re) = wall_column(0.0);
        let mut mixed = 0;
        for i in nf..pos.len() {
            let y = pos[i][1];
            let h = harmonic_density(i, &pos, &kind, &rho0, &list, re);
            let a = smoothed_density(i, &pos, &kind, &rho0, &list, re);
            if y > 0.05 {
                assert_eq!(h, 500.0, "wall without fluid neighbours");
            } else if y < -re {
                assert_eq!(h, 997.0, "wall in the water at y = {y}");
            } else if y > re {
                assert_eq!(h, 1.18, "wall in the air at y = {y}");
            } else if h != 997.0 && h != 1.18 {
                mixed += 1;
                assert!(h > 1.18 && h < 997.0, "contact line y = {y}: {h}");
                assert!(h < a, "contact line y = {y}: harmonic {h}, arithmetic {a}");
                if y.abs() < 0.5 * dp {
                    // About half of each by weight: the arithmetic mean is near half the
                    // water's, the harmonic one about twice the air's.
                    assert!(
                        h < 10.0 * 1.18 && a > 100.0,
                        "y = {y}: harmonic {h}, arithmetic {a}"
                    );
                }
            }
        }
        assert!(mixed >= 2, "{mixed} walls at the contact line");
    }

    #[test]
    fn nearest_wall_density_is_the_phase_at_the_wall() {
        // A column of wall particles beside water (y < 0) under air (y >= 0); each wall's
        // nearest fluid neighbour is level with it, so the wall takes the density of the
        // fluid at its own height, with no blending across the interface.
        let dp = 0.001;
        let (pos, kind, rho0, list, nf, re) = wall_column(0.0001);
        for i in nf..pos.len() {
            let y = pos[i][1];
            // The fluid particle nearest to the wall, found by brute force.
            let near = (0..nf)
                .min_by(|&a, &b| {
                    (pos[a] - pos[i])
                        .norm_squared()
                        .total_cmp(&(pos[b] - pos[i]).norm_squared())
                })
                .unwrap_or(0);
            let rho = nearest_density(i, &pos, &kind, &rho0, &list, re);
            if y > 0.05 {
                assert_eq!(rho, 500.0, "wall without fluid neighbours");
            } else {
                assert_eq!(rho, rho0[near], "wall at y = {y}");
                let level = if y < 0.0 { 997.0 } else { 1.18 };
                if (pos[near][1] < 0.0) == (y < 0.0) {
                    assert_eq!(rho, level, "wall at y = {y}");
                }
            }
        }
        // Neighbours at exactly the same distance: the denser one, whatever the order.
        let pos = vec![
            Vector::<2>::new(0.0, 0.0),
            Vector::<2>::new(dp, 0.0),
            Vector::<2>::new(-dp, 0.0),
        ];
        let kind = vec![Kind::Wall, Kind::Fluid, Kind::Fluid];
        let ids: Vec<u64> = vec![0, 1, 2];
        for rho0 in [vec![500.0, 1.18, 997.0], vec![500.0, 997.0, 1.18]] {
            let grid = CellGrid::build(&pos, &ids, re);
            let mut list = NeighborList::default();
            build_list(&pos, pos.len(), re, &grid, &mut list, |_| true);
            assert_eq!(nearest_density(0, &pos, &kind, &rho0, &list, re), 997.0);
        }
    }
}
