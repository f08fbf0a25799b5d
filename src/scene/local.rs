//! Each rank's slab of the initial scene, built without the rest: start-up in O(N/P).
//!
//! 1. The lattice's layers are split evenly over the ranks; each counts the fluid, wall and
//!    dummy sites of its share, layer by layer (first the wall layers' reach, a maximum over
//!    the ranks, which the sorting rule needs). One sum gives every rank the whole table.
//! 2. From the table every rank cuts the same slabs, whole layers each, balanced by load.
//! 3. Each rank makes the particles of its own layers. Ids are the one-rank scene's: fluid
//!    sites in lattice order, then the walls, then the dummies, so a site's id is the count of
//!    its kind in the layers below plus its place in its layer (`LayerTable`'s prefix sums).
//!    Each dummy's wall partner is the nearest wall site, looked up among the walls of its
//!    layers and `MARGIN` d_p around them, which hold every wall its search can reach.
//!
//! A run on P ranks therefore holds exactly the particles of the one-rank run, with the
//! same ids and partners, in the same order on each rank.

use std::collections::HashMap;

use super::{Class, Classes, Plan};
use crate::comm::{Comm, Reduce};
use crate::config::Case;
use crate::decomp::{Slabs, DUMMY_LOAD};
use crate::error::SimError;
use crate::lattice::Lattice;
use crate::particles::{Kind, Particles};
use crate::Vector;

/// A rank's share of the initial scene.
pub struct LocalScene<const D: usize> {
    /// This rank's particles (all owned), with global ids and their dummies' partners.
    pub particles: Particles<D>,
    pub lattice: Lattice,
    /// The slabs the particles were cut by (the same on every rank).
    pub slabs: Slabs,
    /// Particles over all ranks.
    pub total: u64,
    /// The largest vertical distance from a dummy to its wall partner, over all ranks.
    pub partner_reach: f64,
    /// The heights of the lowest and the highest layer that hold a particle.
    pub extent: (f64, f64),
}

/// Cells of the partner search: 2 d_p, searched 2 cells each way.
const PARTNER_CELL: f64 = 2.0;

/// How far beyond its own layers a rank looks for its dummies' partners [d_p]: the cells
/// searched around a dummy reach 3 cells (6 d_p) from it.
const MARGIN: f64 = 3.0 * PARTNER_CELL + 1.0;

/// This rank's slab of `case`'s scene (see the module's text). Collective.
pub fn build<const D: usize>(case: &Case, comm: &Comm) -> Result<LocalScene<D>, SimError> {
    let (rank, size) = (comm.rank(), comm.size());
    let mut plan = Plan::<D>::new(case)?;
    let share = share(plan.first, plan.last, rank, size);
    plan.set_reach(comm.max_f64s(&plan.reach(share.clone())));
    let classes = Classes::new(case, &plan.layers)?;
    let mut table = LayerTable::count(&plan, &classes, share);
    table.sites = comm.sum_u64s(&table.sites);
    let table = table.with_prefix();
    let [nf, nw, nd] = table.totals();
    if nf == 0 {
        return Err(SimError::NoParticles);
    }
    let slabs = table.cuts(size);
    let extent = table.extent().unwrap_or((0.0, 0.0));
    // A slab thinner than r_e is refused before anything is made; the partners' reach,
    // known once they are found, may ask for more (`Simulation::new` checks it).
    slabs.check_thickness(extent.0, extent.1, case.support_radius())?;
    let largest = (0..size)
        .map(|r| table.owned(&slabs, r).2)
        .max()
        .unwrap_or(0);
    if largest >= u32::MAX as u64 {
        return Err(SimError::TooManyParticles {
            count: largest as usize,
            limit: u32::MAX as usize - 1,
        });
    }
    let (particles, reach) = table.generate(&plan, &classes, &slabs, rank);
    Ok(LocalScene {
        particles,
        lattice: plan.lattice,
        slabs,
        total: nf + nw + nd,
        partner_reach: comm.max(reach),
        extent,
    })
}

/// Rank `rank`'s share of the layers first..=last when `size` ranks split them evenly.
fn share(first: i64, last: i64, rank: usize, size: usize) -> std::ops::RangeInclusive<i64> {
    let n = (last - first + 1) as i128;
    let at = |r: usize| first + (n * r as i128 / size as i128) as i64;
    at(rank)..=at(rank + 1) - 1
}

/// The fluid, wall and dummy sites of every layer, and where each kind's ids start in it.
pub(crate) struct LayerTable {
    /// The first layer's index.
    first: i64,
    /// The layers' heights.
    height: Vec<f64>,
    /// Sites of layer i: fluid, wall, dummy at 3i, 3i + 1, 3i + 2 (zero outside the counted
    /// layers until summed over the ranks).
    sites: Vec<u64>,
    /// Sites of each kind in the layers below layer i, at 3i..3i + 3 (3(n + 1) entries).
    below: Vec<u64>,
}

impl LayerTable {
    /// The table of `plan`'s layers with the sites of `layers` counted (a row at a time),
    /// in parallel.
    fn count<const D: usize>(
        plan: &Plan<D>,
        classes: &Classes,
        layers: std::ops::RangeInclusive<i64>,
    ) -> LayerTable {
        use rayon::prelude::*;
        let n = (plan.last - plan.first + 1) as usize;
        let nf = classes.fluids();
        let mut sites = vec![0u64; 3 * n];
        let counted: Vec<(i64, [u64; 3])> = layers
            .into_par_iter()
            .map(|l| {
                let mut t = vec![0u64; nf + 2];
                plan.rows(l, &mut |row| classes.count_row(row, &mut t));
                (l, [t[..nf].iter().sum(), t[nf], t[nf + 1]])
            })
            .collect();
        for (l, c) in counted {
            let i = (l - plan.first) as usize;
            sites[3 * i..3 * i + 3].copy_from_slice(&c);
        }
        LayerTable {
            first: plan.first,
            height: (plan.first..=plan.last).map(|l| plan.height(l)).collect(),
            sites,
            below: Vec::new(),
        }
    }

    /// The table with its prefix sums.
    fn with_prefix(mut self) -> LayerTable {
        let n = self.height.len();
        self.below = vec![0u64; 3 * (n + 1)];
        for i in 0..n {
            for k in 0..3 {
                self.below[3 * (i + 1) + k] = self.below[3 * i + k] + self.sites[3 * i + k];
            }
        }
        self
    }

    fn layers(&self) -> usize {
        self.height.len()
    }

    /// Sites of each kind over all layers.
    fn totals(&self) -> [u64; 3] {
        let n = self.layers();
        [0, 1, 2].map(|k| self.below[3 * n + k])
    }

    fn load(&self, i: usize) -> u64 {
        let s = &self.sites[3 * i..3 * i + 3];
        // Fixed-point units of 1/1000 particle, as `Slabs::balanced`.
        1000 * (s[0] + s[1]) + (DUMMY_LOAD * 1000.0).round() as u64 * s[2]
    }

    /// The heights of the lowest and highest layers with a site.
    fn extent(&self) -> Option<(f64, f64)> {
        let full = |i: &usize| self.sites[3 * i..3 * i + 3].iter().any(|&c| c > 0);
        let lo = (0..self.layers()).find(full)?;
        let hi = (0..self.layers()).rev().find(full)?;
        Some((self.height[lo], self.height[hi]))
    }

    /// A height between layers i - 1 and i (below the first, above the last at the ends).
    fn between(&self, i: usize) -> f64 {
        let n = self.layers();
        match i {
            0 => self.height[0] - 1.0,
            i if i >= n => self.height[n - 1] + 1.0,
            i => 0.5 * (self.height[i - 1] + self.height[i]),
        }
    }

    /// Balanced cuts for `ranks` slabs of whole layers: each cut goes on whichever side of
    /// the layer that crosses its share is closer to the share.
    pub(crate) fn cuts(&self, ranks: usize) -> Slabs {
        if ranks == 1 {
            return Slabs::single();
        }
        let total: u64 = (0..self.layers()).map(|i| self.load(i)).sum();
        let mut cuts = vec![f64::NEG_INFINITY];
        let (mut acc, mut next) = (0u64, 1);
        for i in 0..self.layers() {
            let before = acc;
            acc += self.load(i);
            while next < ranks && acc as f64 >= total as f64 * next as f64 / ranks as f64 {
                let target = total as f64 * next as f64 / ranks as f64;
                let below = (target - before as f64).abs() < (acc as f64 - target).abs();
                cuts.push(self.between(if below && i > 0 { i } else { i + 1 }));
                next += 1;
            }
        }
        while cuts.len() < ranks {
            cuts.push(self.between(self.layers()));
        }
        cuts.push(f64::INFINITY);
        Slabs { cuts }
    }

    /// The layers `rank` owns under `slabs` (a range of indices, empty where it owns none)
    /// and its particles.
    fn owned(&self, slabs: &Slabs, rank: usize) -> (usize, usize, u64) {
        let mine: Vec<usize> = (0..self.layers())
            .filter(|&i| slabs.owner(self.height[i]) == rank)
            .collect();
        match (mine.first(), mine.last()) {
            (Some(&a), Some(&b)) => {
                let count = (0..3).map(|k| self.below[3 * (b + 1) + k] - self.below[3 * a + k]);
                (a, b + 1, count.sum())
            }
            _ => (0, 0, 0),
        }
    }

    /// `rank`'s particles under `slabs`: its fluid, wall and dummy sites in that order, with
    /// their global ids and each dummy's partner; and the largest vertical distance from one
    /// of its dummies to its partner.
    fn generate<const D: usize>(
        &self,
        plan: &Plan<D>,
        classes: &Classes,
        slabs: &Slabs,
        rank: usize,
    ) -> (Particles<D>, f64) {
        use rayon::prelude::*;
        let mut p = Particles::<D>::default();
        let (a, b, _) = self.owned(slabs, rank);
        if a == b {
            return (p, 0.0);
        }
        let m = (MARGIN / plan.lattice.step(D - 1)).ceil() as usize + 1;
        let (lo, hi) = (a.saturating_sub(m), (b + m).min(self.layers()));
        // Each layer's kept sites: all of this rank's layers, the walls of the margin's.
        let sites: Vec<Vec<(Vector<D>, Class)>> = (lo..hi)
            .into_par_iter()
            .map(|i| {
                let mut v = Vec::new();
                let own = (a..b).contains(&i);
                plan.each(self.first + i as i64, &mut |x| {
                    let c = classes.of(&x);
                    if c != Class::Dropped && (own || c == Class::Wall) {
                        v.push((x, c));
                    }
                });
                v
            })
            .collect();
        let [nf, nw, _] = self.totals();
        let start = [0, nf, nf + nw];
        for (k, kind) in [Kind::Fluid, Kind::Wall, Kind::Dummy]
            .into_iter()
            .enumerate()
        {
            for i in a..b {
                let mut id = start[k] + self.below[3 * i + k];
                for &(x, c) in &sites[i - lo] {
                    let fluid = match (c, kind) {
                        (Class::Fluid(f), Kind::Fluid) => f,
                        (Class::Wall, Kind::Wall) | (Class::Dummy, Kind::Dummy) => -1,
                        _ => continue,
                    };
                    p.push(x, kind, fluid, id);
                    id += 1;
                }
            }
        }
        let mut grid = WallGrid::<D>::new(PARTNER_CELL * plan.dp);
        for i in lo..hi {
            let mut id = nf + self.below[3 * i + 1];
            for &(x, c) in &sites[i - lo] {
                if c == Class::Wall {
                    grid.insert(x, id);
                    id += 1;
                }
            }
        }
        drop(sites);
        let mut reach: f64 = 0.0;
        for i in 0..p.len() {
            if p.kind[i] == Kind::Dummy {
                if let Some((id, z)) = grid.nearest(&p.pos[i]) {
                    p.partner[i] = id;
                    reach = reach.max((p.pos[i][D - 1] - z).abs());
                }
            }
        }
        (p, reach)
    }
}

/// Wall sites in a hash grid of cubic cells, for the nearest one of each dummy.
struct WallGrid<const D: usize> {
    cell: f64,
    grid: HashMap<[i64; D], Vec<(Vector<D>, u64)>>,
}

impl<const D: usize> WallGrid<D> {
    fn new(cell: f64) -> WallGrid<D> {
        WallGrid {
            cell,
            grid: HashMap::new(),
        }
    }

    fn key(&self, x: &Vector<D>) -> [i64; D] {
        let mut k = [0i64; D];
        for a in 0..D {
            k[a] = (x[a] / self.cell).floor() as i64;
        }
        k
    }

    /// Adds wall site `x` with id `id` (in increasing id order).
    fn insert(&mut self, x: Vector<D>, id: u64) {
        let k = self.key(&x);
        self.grid.entry(k).or_default().push((x, id));
    }

    /// The id and height of the wall site nearest to `s` among the 5^D cells around `s`'s
    /// (on a tie the first found: cells in `next_offset`'s order, each in id order), None
    /// where there is none.
    fn nearest(&self, s: &Vector<D>) -> Option<(u64, f64)> {
        let c = self.key(s);
        let mut best: Option<(f64, u64, f64)> = None;
        let mut off = [-2i64; D];
        loop {
            let mut k = c;
            for a in 0..D {
                k[a] += off[a];
            }
            for (w, id) in self.grid.get(&k).into_iter().flatten() {
                let r = (w - s).norm_squared();
                if best.is_none_or(|(rb, _, _)| r < rb) {
                    best = Some((r, *id, w[D - 1]));
                }
            }
            if !next_offset(&mut off) {
                return best.map(|(_, id, z)| (id, z));
            }
        }
    }
}

/// Steps the cell offset `off` through [-2, 2]^D, the first axis fastest; false after the
/// last one.
fn next_offset<const D: usize>(off: &mut [i64; D]) -> bool {
    let mut a = 0;
    loop {
        off[a] += 1;
        if off[a] <= 2 {
            return true;
        }
        off[a] = -2;
        a += 1;
        if a == D {
            return false;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// Every particle of `case` cut into `ranks` slabs made apart (as `build` does on
    /// `ranks` ranks, the table counted in `ranks` shares): (id, kind, fluid, position bits,
    /// partner), in rank order.
    fn made_apart<const D: usize>(
        case: &Case,
        ranks: usize,
    ) -> Vec<(u64, Kind, i32, Vec<u64>, u64)> {
        let mut plan = Plan::<D>::new(case).unwrap();
        let reach = (0..ranks)
            .map(|r| plan.reach(share(plan.first, plan.last, r, ranks)))
            .reduce(|a, b| a.iter().zip(&b).map(|(x, y)| x.max(*y)).collect())
            .unwrap();
        plan.set_reach(reach);
        let classes = Classes::new(case, &plan.layers).unwrap();
        let mut table = LayerTable::count(&plan, &classes, share(plan.first, plan.last, 0, ranks));
        for r in 1..ranks {
            let part = LayerTable::count(&plan, &classes, share(plan.first, plan.last, r, ranks));
            for (s, t) in table.sites.iter_mut().zip(&part.sites) {
                *s += t;
            }
        }
        let table = table.with_prefix();
        let slabs = table.cuts(ranks);
        let mut out = Vec::new();
        for r in 0..ranks {
            let (p, _) = table.generate(&plan, &classes, &slabs, r);
            for i in 0..p.len() {
                let x = (0..D).map(|k| p.pos[i][k].to_bits()).collect();
                out.push((p.id[i], p.kind[i], p.fluid[i], x, p.partner[i]));
            }
        }
        out
    }

    fn check<const D: usize>(file: &str, sets: &[&str]) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("cases")
            .join(file);
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let case = Case::load(&path, &sets).unwrap();
        let one = made_apart::<D>(&case, 1);
        // The one-rank scene numbers its particles 0, 1, 2, ... and every dummy has a partner.
        assert!(
            one.iter().enumerate().all(|(i, q)| q.0 == i as u64),
            "{file}"
        );
        let walls: Vec<&Vec<u64>> = one
            .iter()
            .filter(|q| q.1 == Kind::Wall)
            .map(|q| &q.3)
            .collect();
        assert!(!walls.is_empty());
        for q in one.iter().filter(|q| q.1 == Kind::Dummy) {
            assert_eq!(one[q.4 as usize].1, Kind::Wall, "{file}: dummy {}", q.0);
        }
        for ranks in [2, 3, 5] {
            let mut many = made_apart::<D>(&case, ranks);
            many.sort_by_key(|q| q.0);
            assert_eq!(one.len(), many.len(), "{file} on {ranks} ranks");
            assert!(
                one == many,
                "{file}: {ranks} slabs made apart differ from one"
            );
        }
    }

    #[test]
    fn slabs_made_apart_are_the_one_rank_scene() {
        check::<2>("dam_break_2d.toml", &["particles.spacing=0.02"]);
        check::<2>("channel_2d.toml", &[]);
        check::<3>(
            "dam_break_3d.toml",
            &["particles.spacing=0.04", "particles.lattice=\"hcp\""],
        );
        check::<3>("bubble_water_oil.toml", &["particles.spacing=0.008"]);
    }

    #[test]
    fn cuts_balance_whole_layers() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases/dam_break_3d.toml");
        let case = Case::load(&path, &["particles.spacing=0.04".into()]).unwrap();
        let mut plan = Plan::<3>::new(&case).unwrap();
        plan.set_reach(plan.reach(plan.first..=plan.last));
        let classes = Classes::new(&case, &plan.layers).unwrap();
        let table = LayerTable::count(&plan, &classes, plan.first..=plan.last).with_prefix();
        let slabs = table.cuts(3);
        let total: u64 = (0..table.layers()).map(|i| table.load(i)).sum();
        for r in 0..3 {
            let load: u64 = (0..table.layers())
                .filter(|&i| slabs.owner(table.height[i]) == r)
                .map(|i| table.load(i))
                .sum();
            // Within one layer's load of the share.
            let widest = (0..table.layers()).map(|i| table.load(i)).max().unwrap();
            assert!(
                (load as f64 - total as f64 / 3.0).abs() <= widest as f64,
                "rank {r}"
            );
            // No cut falls on a layer.
            assert!(table.height.iter().all(|h| !slabs.cuts.contains(h)));
        }
    }
}
