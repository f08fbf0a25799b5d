//! Counting a scene's sites a row at a time (`Lattice::for_each_row_in_layer`), with the
//! same result as sorting them one by one (`Classes::of`) at a cost per row, not per site:
//! the sites within `BAND` of the domain's first-axis faces are sorted one by one; between
//! them the first axis puts no site behind a face, so one site's place holds for all, and
//! inside the domain each region's sites along the row are one run of indices (every shape
//! is convex), found by bisection with the shape's own test. This makes the exact counts of
//! 10^10 particles a matter of seconds (`check`'s size, the first slabs).

use super::{Class, Classes, Layers, Place};
use crate::config::Shape;
use crate::lattice::Row;
use crate::Vector;

/// Sites closer than this to a first-axis face of the domain (in d_p) are sorted one by one.
const BAND: f64 = 1.0;

/// A row's sites by class: per fluid, then wall, then dummy.
pub(crate) type Tally = [u64];

impl<const D: usize> Row<D> {
    fn first_axis(&self, i: i64) -> f64 {
        self.site(i)[0]
    }
}

impl Classes<'_> {
    /// Adds the sites of `row` to `tally` (fluids, then wall, then dummy: `nf + 2` entries).
    pub(crate) fn count_row<const D: usize>(&self, row: &Row<D>, tally: &mut Tally) {
        let nf = tally.len() - 2;
        let mut add = |c: Class, n: u64| match c {
            Class::Dropped => {}
            Class::Fluid(f) => tally[f as usize] += n,
            Class::Wall => tally[nf] += n,
            Class::Dummy => tally[nf + 1] += n,
        };
        let (a, b) = self.middle(row, &mut |x| add(self.of(&x), 1));
        if a > b {
            return;
        }
        match self.layers.place(&row.site(a)) {
            Place::Dropped => {}
            Place::Wall => add(Class::Wall, (b - a + 1) as u64),
            Place::Dummy => add(Class::Dummy, (b - a + 1) as u64),
            Place::Inside => {
                for (f, n) in self.fluids_along(row, a, b) {
                    add(f, n);
                }
            }
        }
    }

    /// The row's sites between the bands at its first-axis faces, a..=b (empty if a > b),
    /// after calling `each` on every site within the bands.
    fn middle<const D: usize>(&self, row: &Row<D>, each: &mut dyn FnMut(Vector<D>)) -> (i64, i64) {
        let (lo, hi) = (self.layers.lo[0], self.layers.hi[0]);
        let band = BAND * self.layers.dp;
        let (mut a, mut b) = (row.first, row.last);
        while a <= b && row.first_axis(a) <= lo + band {
            each(row.site(a));
            a += 1;
        }
        while b >= a && row.first_axis(b) >= hi - band {
            each(row.site(b));
            b -= 1;
        }
        (a, b)
    }

    /// The classes of the sites a..=b of a row inside the domain, with their counts: each
    /// takes the fluid of the last region that contains it (none, or a void fluid: dropped).
    fn fluids_along<const D: usize>(&self, row: &Row<D>, a: i64, b: i64) -> Vec<(Class, u64)> {
        let runs: Vec<Option<(i64, i64)>> =
            self.shapes.iter().map(|s| run_of(s, row, a, b)).collect();
        // Elementary pieces between the runs' ends.
        let mut cuts: Vec<i64> = vec![a, b + 1];
        for &(s, e) in runs.iter().flatten() {
            cuts.push(s);
            cuts.push(e + 1);
        }
        cuts.sort_unstable();
        cuts.dedup();
        let mut out = Vec::new();
        for w in cuts.windows(2) {
            let (s, e) = (w[0], w[1]);
            let mut fluid = -1;
            for (r, run) in runs.iter().enumerate() {
                if run.is_some_and(|(rs, re)| rs <= s && s <= re) {
                    fluid = self.fluid_of_region[r];
                }
            }
            if fluid >= 0 && !self.case.fluids[fluid as usize].is_void() {
                out.push((Class::Fluid(fluid), (e - s) as u64));
            }
        }
        out
    }
}

/// The indices within a..=b of the row's sites that `shape` contains: one run, or none.
fn run_of<const D: usize>(shape: &Shape, row: &Row<D>, a: i64, b: i64) -> Option<(i64, i64)> {
    let inside = |i: i64| shape.contains(row.site(i).as_slice());
    // The shapes but the half-space are symmetric about `anchor` along the first axis: a
    // row's run is centred on it.
    let anchor = match shape {
        Shape::Box { lo, hi } => Some(0.5 * (lo[0] + hi[0])),
        Shape::Sphere { center, .. }
        | Shape::Hemisphere { center, .. }
        | Shape::Ellipsoid { center, .. }
        | Shape::Cylinder { center, .. } => Some(center[0]),
        Shape::HalfSpace { .. } => None,
    };
    let (xa, xb) = (row.first_axis(a), row.first_axis(b));
    match anchor {
        Some(c) if c > xa && c < xb => {
            // The site nearest the anchor: if it is outside, a run centred on the anchor
            // that missed it misses every other site too (they are farther).
            let step = (xb - xa) / (b - a) as f64;
            let near = (a + ((c - xa) / step).round() as i64).clamp(a, b);
            let seed = (near - 1..=near + 1)
                .filter(|&i| (a..=b).contains(&i))
                .find(|&i| inside(i))?;
            let first = if inside(a) { a } else { flip(a, seed, &inside) };
            let last = if inside(b) { b } else { flip(b, seed, &inside) };
            Some((first, last))
        }
        // A half-space, or the anchor beyond the sites: in or out changes at most once.
        _ => monotone(a, b, &inside),
    }
}

/// The run of a predicate that changes at most once over a..=b.
fn monotone(a: i64, b: i64, inside: &dyn Fn(i64) -> bool) -> Option<(i64, i64)> {
    match (inside(a), inside(b)) {
        (true, true) => Some((a, b)),
        (false, false) => None,
        (true, false) => Some((a, flip(b, a, inside))),
        (false, true) => Some((flip(a, b, inside), b)),
    }
}

/// The index nearest `out` (a site outside) on the way to `inn` (inside) that is inside, by
/// bisection.
fn flip(mut out: i64, mut inn: i64, inside: &dyn Fn(i64) -> bool) -> i64 {
    while (out - inn).abs() > 1 {
        let mid = out + (inn - out) / 2;
        if inside(mid) {
            inn = mid;
        } else {
            out = mid;
        }
    }
    inn
}

impl Layers<'_> {
    /// The wall layers' reach `r` grown by the sites of `row`: those within a band of the
    /// first axis's faces one by one (where that axis's reach is measured), and one site for
    /// the other axes, which are the same along the row.
    pub(crate) fn grow_reach_row<const D: usize>(
        &self,
        r: &mut (Vec<f64>, Vec<f64>),
        row: &Row<D>,
    ) {
        let (lo, hi) = (self.lo[0], self.hi[0]);
        let band = BAND * self.dp + self.step[0];
        self.grow_reach(r, &row.site(row.first));
        let (mut a, mut b) = (row.first, row.last);
        while a <= b && row.first_axis(a) <= lo + band {
            self.grow_reach(r, &row.site(a));
            a += 1;
        }
        while b >= a && row.first_axis(b) >= hi - band {
            self.grow_reach(r, &row.site(b));
            b -= 1;
        }
    }
}
