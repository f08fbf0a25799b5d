//! The z-slab decomposition: rank r owns the particles whose vertical coordinate lies in
//! [cuts[r], cuts[r + 1]). The first and last slabs are open below and above. Cuts are
//! placed from a global histogram of the particles' vertical coordinate so that every rank
//! holds the same load, and moved again when the imbalance grows past a threshold.

use crate::comm::{Comm, Reduce};
use crate::error::SimError;

/// Load of a dummy particle relative to a fluid or wall particle: dummies have no
/// neighbour row, no matrix row and no forces; they only travel and are read as neighbours.
pub const DUMMY_LOAD: f64 = 0.2;

/// Bins of the histogram the cuts are chosen from.
const BINS: usize = 8192;

#[derive(Debug, Clone, PartialEq)]
pub struct Slabs {
    /// Rank r owns [cuts[r], cuts[r + 1]); cuts[0] = -inf and cuts[ranks] = +inf.
    pub cuts: Vec<f64>,
}

impl Slabs {
    /// One slab holding everything.
    pub fn single() -> Slabs {
        Slabs {
            cuts: vec![f64::NEG_INFINITY, f64::INFINITY],
        }
    }

    pub fn ranks(&self) -> usize {
        self.cuts.len() - 1
    }

    /// The rank owning vertical coordinate z.
    #[inline]
    pub fn owner(&self, z: f64) -> usize {
        // Number of interior cuts <= z.
        let interior = &self.cuts[1..self.cuts.len() - 1];
        interior.partition_point(|&c| c <= z)
    }

    /// [lo, hi) of rank r.
    pub fn bounds(&self, r: usize) -> (f64, f64) {
        (self.cuts[r], self.cuts[r + 1])
    }

    /// Balanced cuts for `ranks` slabs, from every rank's (z, load) pairs. Collective.
    /// `min_thickness` is the least slab thickness the halo allows (r_e); thinner slabs are
    /// an error naming the largest rank count this domain supports.
    pub fn balanced(
        comm: &Comm,
        z: &[f64],
        load: impl Fn(usize) -> f64,
        min_thickness: f64,
    ) -> Result<Slabs, SimError> {
        let ranks = comm.size();
        if ranks == 1 {
            return Ok(Slabs::single());
        }
        let zmin = -comm.max(-z.iter().copied().fold(f64::INFINITY, f64::min));
        let zmax = comm.max(z.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let span = (zmax - zmin).max(f64::MIN_POSITIVE);
        let width = span / BINS as f64;
        // Loads in fixed-point units of 1/1000 particle, so the histogram sums exactly.
        let mut hist = vec![0u64; BINS];
        for (i, &zi) in z.iter().enumerate() {
            let b = (((zi - zmin) / width) as usize).min(BINS - 1);
            hist[b] += (load(i) * 1000.0).round() as u64;
        }
        let hist = comm.sum_u64s(&hist);
        let total: u64 = hist.iter().sum();
        let mut cuts = vec![f64::NEG_INFINITY];
        let mut acc = 0u64;
        let mut next = 1;
        for (b, &h) in hist.iter().enumerate() {
            let before = acc;
            acc += h;
            while next < ranks && acc as f64 >= total as f64 * next as f64 / ranks as f64 {
                // The cut goes on whichever side of this bin (a lattice layer, often) is
                // closer to the target share.
                let target = total as f64 * next as f64 / ranks as f64;
                let below = (target - before as f64).abs() < (acc as f64 - target).abs();
                let edge = if below && b > 0 { b } else { b + 1 };
                cuts.push(zmin + edge as f64 * width);
                next += 1;
            }
        }
        while cuts.len() < ranks {
            cuts.push(zmax);
        }
        cuts.push(f64::INFINITY);
        let slabs = Slabs { cuts };
        slabs.check_thickness(zmin, zmax, min_thickness)?;
        Ok(slabs)
    }

    /// Every slab must be at least `min_thickness` thick (the first and last measured from
    /// the particles' extent), or the halo would need particles from beyond the neighbours.
    pub fn check_thickness(
        &self,
        zmin: f64,
        zmax: f64,
        min_thickness: f64,
    ) -> Result<(), SimError> {
        let n = self.ranks();
        if n == 1 {
            return Ok(());
        }
        for r in 0..n {
            let (lo, hi) = self.bounds(r);
            let lo = if r == 0 { zmin } else { lo };
            let hi = if r + 1 == n { zmax } else { hi };
            let t = hi - lo;
            if t < min_thickness {
                let max_ranks = ((zmax - zmin) / min_thickness).floor().max(1.0) as usize;
                return Err(SimError::SlabTooThin {
                    rank: r,
                    ranks: n,
                    thickness: t,
                    min_thickness,
                    max_ranks,
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owner_follows_cuts() {
        let s = Slabs {
            cuts: vec![f64::NEG_INFINITY, 0.0, 1.0, f64::INFINITY],
        };
        assert_eq!(s.owner(-5.0), 0);
        assert_eq!(s.owner(-1e-12), 0);
        assert_eq!(s.owner(0.0), 1);
        assert_eq!(s.owner(0.999), 1);
        assert_eq!(s.owner(1.0), 2);
        assert_eq!(s.owner(1e9), 2);
        assert_eq!(Slabs::single().owner(3.0), 0);
    }

    #[test]
    fn thin_slab_is_an_error() {
        let s = Slabs {
            cuts: vec![f64::NEG_INFINITY, 0.5, 0.55, f64::INFINITY],
        };
        let e = s.check_thickness(0.0, 1.0, 0.1).unwrap_err().to_string();
        assert!(e.contains("rank 1"), "{e}");
        assert!(s.check_thickness(0.0, 1.0, 0.04).is_ok());
    }
}
