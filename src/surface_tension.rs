//! Surface tension by an interparticle potential (seed eqs. 11-14) acting in the
//! interface band.
//!
//! Force shape (seed eq. 12, Kondo et al. 2007): the pair force on i from j is
//! F_ij = -C_ij (r - l0)(r - r_e) r_ij / r for r < r_e: repulsive below l0, attractive from
//! l0 to r_e; antisymmetric, so momentum is conserved. The acceleration is F / (rho0_i V_p)
//! with the particle's true mass.
//!
//! Which pairs: only pairs of the same fluid, weighted by how far each particle is into
//! the interface band: s_i = clamp((n_b - n_i) / (n_b - n_1), 0, 1), where n_i is the
//! number density of i's own phase (walls and dummies count as its own phase, so a wall is
//! no interface), n_b = `band` n0 and n_1 the own-phase density of the outermost layer of
//! a flat surface of the lattice. The pair acts with s_i s_j. Applying the potential to
//! every pair instead puts the whole liquid under the cohesive tension of the lattice (the
//! second and third neighbours attract, the first sit at the force's zero), which the
//! incompressible solver turns into a pressure jump of order sigma / l0 at every
//! gas/liquid interface: 240 Pa for water at l0 = 1 mm, against a Laplace pressure of
//! 7.2 Pa for R = 10 mm (measured, docs/method.md). A binary band (the judgement of seed
//! eq. 11, used for the interface area) makes particles on the threshold flicker in and
//! out and the force jump; the weight is continuous in the positions.
//!
//! Tension of a band particle (seed eqs. 13-14 generalised to any fluids): sigma_i is the
//! mean over its neighbours of other fluids b of the share s_ab of the a/b tension its side
//! carries: all of sigma_ab against a gas (gas is inert, its share is 0), half of it
//! against another liquid (both bands pull); sigma_a against void (no other-fluid
//! neighbour). A pair acts with C_ij = k s_i s_j (sigma_i + sigma_j) / 2.
//!
//! Calibration (computed at start-up for the lattice in use, printed by `check`): the
//! tension of a flat band is, by the Kirkwood-Buff sum over its pairs,
//! T = sigma k S, S = (1/A) sum_pairs s_i s_j (-(r - l0)(r - r_e)) (x^2 - z^2) / r over a
//! half lattice (x along the surface, z normal to it). So k = 1 / S.

use crate::forces::ParticleView;
use crate::kernel::weight;
use crate::lattice::Lattice;
use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

/// -(r - l0)(r - r_e): the attraction of the force shape (negative: repulsion).
#[inline(always)]
fn attraction(r: f64, l0: f64, re: f64) -> f64 {
    -(r - l0) * (r - re)
}

/// The band weight: 0 in the bulk (n >= n_b), 1 from the outermost layer outwards.
#[inline(always)]
fn band_weight(n: f64, n_b: f64, n_1: f64) -> f64 {
    ((n_b - n) / (n_b - n_1)).clamp(0.0, 1.0)
}

/// The flat band of a lattice: its surface is normal to the vertical axis, with lattice
/// sites below it.
#[derive(Debug, Clone, Copy)]
pub struct Band {
    /// Number density of a bulk site.
    pub n0: f64,
    /// Number density of a site of the outermost layer.
    pub n_1: f64,
    /// S: the Kirkwood-Buff sum of the weighted pairs per unit area [m in 3D, m^2 in 2D].
    pub sum: f64,
}

impl Band {
    /// The band of `lattice` with the bulk threshold n_b = band n0.
    pub fn compute<const D: usize>(lattice: Lattice, dp: f64, re: f64, band: f64) -> Band {
        let period: Vec<f64> = (0..D - 1).map(|k| lattice.period(k) * dp).collect();
        let pmax = period.iter().fold(0.0f64, |a, &b| a.max(b));
        let reach = 3.0 * re + pmax + 2.0 * dp;
        let depth = 3.0 * re + 2.0 * dp;
        let origin = vec![0.0; D];
        let mut lo = vec![-reach; D];
        let mut hi = vec![reach; D];
        lo[D - 1] = -depth;
        hi[D - 1] = 0.0;
        let sites = lattice.sites_in_box::<D>(dp, &origin, &lo, &hi);
        let eps = 1e-9 * dp;
        let density = |x: &Vector<D>| -> f64 {
            sites
                .iter()
                .map(|y| {
                    let r = (x - y).norm();
                    if r > eps {
                        weight(r, re)
                    } else {
                        0.0
                    }
                })
                .sum()
        };
        let top = sites.iter().fold(f64::NEG_INFINITY, |a, x| a.max(x[D - 1]));
        // Reference sites near the lateral centre: the outermost layer and the bulk.
        let centre = |z: f64| {
            sites
                .iter()
                .filter(|x| (x[D - 1] - z).abs() < eps)
                .min_by(|a, b| {
                    let da: f64 = (0..D - 1).map(|k| a[k] * a[k]).sum();
                    let db: f64 = (0..D - 1).map(|k| b[k] * b[k]).sum();
                    da.total_cmp(&db)
                })
                .copied()
        };
        let n_1 = centre(top).map(|x| density(&x)).unwrap_or(0.0);
        let n0 = crate::lattice::LatticeConstants::compute::<D>(lattice, dp, re).n0;
        let n_b = band * n0;
        // Weights of the sites that can pair with the window's.
        let inner = |x: &Vector<D>| {
            (0..D - 1).all(|k| x[k] > -2.0 * re && x[k] < period[k] + 2.0 * re)
                && x[D - 1] > -2.0 * re
        };
        let s: Vec<f64> = sites
            .iter()
            .map(|x| {
                if inner(x) {
                    band_weight(density(x), n_b, n_1)
                } else {
                    0.0
                }
            })
            .collect();
        let window = |x: &Vector<D>| (0..D - 1).all(|k| x[k] >= -eps && x[k] < period[k] - eps);
        let mut sum = 0.0;
        for (i, xi) in sites.iter().enumerate() {
            if !window(xi) || s[i] == 0.0 {
                continue;
            }
            for (j, xj) in sites.iter().enumerate() {
                let d = xj - xi;
                let r = d.norm();
                if r <= eps || r >= re || s[j] == 0.0 {
                    continue;
                }
                // Each pair once: half of each end's share.
                sum +=
                    0.5 * s[i] * s[j] * attraction(r, dp, re) * (d[0] * d[0] - d[D - 1] * d[D - 1])
                        / r;
            }
        }
        Band {
            n0,
            n_1,
            sum: sum / period.iter().product::<f64>(),
        }
    }
}

/// The potential model of a case.
#[derive(Debug, Clone)]
pub struct PotentialTension {
    n: usize,
    /// side[a * n + b]: share of the a/b tension carried by a particle of a [N/m].
    side: Vec<f64>,
    /// Tension of each fluid against void [N/m].
    own: Vec<f64>,
    /// 1 / (rho0_a V_p) of each fluid.
    inv_mass: Vec<f64>,
    /// C = k s_i s_j sigma.
    pub k: f64,
    pub l0: f64,
    pub re: f64,
    /// Bulk threshold n_b.
    pub n_b: f64,
    pub band: Band,
}

/// Inputs of a model: per fluid, whether it is a gas, its tension against void (0 for a
/// gas) and its density; the pair tensions.
pub struct TensionInputs<'a> {
    pub gas: &'a [bool],
    pub own: &'a [f64],
    pub density: &'a [f64],
    pub tension: &'a dyn Fn(usize, usize) -> f64,
}

impl PotentialTension {
    /// The model, or None where no fluid carries a tension (the step then skips it).
    pub fn new<const D: usize>(
        lattice: Lattice,
        dp: f64,
        re: f64,
        volume: f64,
        band: f64,
        inp: &TensionInputs<'_>,
    ) -> Option<PotentialTension> {
        let n = inp.gas.len();
        let mut side = vec![0.0; n * n];
        for a in 0..n {
            for b in (0..n).filter(|&b| b != a) {
                side[a * n + b] = match (inp.gas[a], inp.gas[b]) {
                    (true, _) => 0.0,
                    (false, true) => (inp.tension)(a, b),
                    (false, false) => 0.5 * (inp.tension)(a, b),
                };
            }
        }
        let own: Vec<f64> = (0..n)
            .map(|a| if inp.gas[a] { 0.0 } else { inp.own[a] })
            .collect();
        if side.iter().chain(&own).all(|&s| s == 0.0) {
            return None;
        }
        let b = Band::compute::<D>(lattice, dp, re, band);
        Some(PotentialTension {
            n,
            side,
            own,
            inv_mass: inp.density.iter().map(|&r| 1.0 / (r * volume)).collect(),
            k: 1.0 / b.sum,
            l0: dp,
            re,
            n_b: band * b.n0,
            band: b,
        })
    }

    /// Share of the a/b tension on a's side [N/m].
    pub fn share(&self, a: usize, b: usize) -> f64 {
        self.side[a * self.n + b]
    }

    /// The band weight s_i and tension sigma_i of owned fluid particle i (sigma_i is 0
    /// outside the band).
    #[inline(always)]
    pub fn particle_band<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        kind: &[Kind],
        fluid: &[i32],
        list: &NeighborList,
    ) -> (f64, f64) {
        let a = fluid[i] as usize;
        let row = &self.side[a * self.n..(a + 1) * self.n];
        let mut nd = 0.0;
        let mut other = 0u32;
        let mut s = 0.0;
        list.for_each_within(i, pos, self.re, |j, _, _, w| {
            if kind[j] != Kind::Fluid || fluid[j] as usize == a {
                nd += w;
            } else {
                other += 1;
                s += row[fluid[j] as usize];
            }
        });
        let wgt = band_weight(nd, self.n_b, self.band.n_1);
        if wgt == 0.0 {
            (0.0, 0.0)
        } else if other > 0 {
            (wgt, s / other as f64)
        } else {
            (wgt, self.own[a])
        }
    }

    /// Acceleration of owned fluid particle i, given every particle's band weight and
    /// tension.
    #[inline(always)]
    pub fn acceleration<const D: usize>(
        &self,
        i: usize,
        v: &ParticleView<'_, D>,
        weight: &[f64],
        sigma: &[f64],
    ) -> Vector<D> {
        let (pos, kind, fluid, list) = (v.pos, v.kind, v.fluid, v.list);
        let si = weight[i];
        if si == 0.0 {
            return Vector::<D>::zeros();
        }
        let a = fluid[i];
        let (l0, re) = (self.l0, self.re);
        let mut f = Vector::<D>::zeros();
        list.for_each_within(i, pos, re, |j, rij, r2, _| {
            if kind[j] != Kind::Fluid || fluid[j] != a || weight[j] == 0.0 {
                return;
            }
            let c = si * weight[j] * 0.5 * (sigma[i] + sigma[j]);
            if c != 0.0 {
                let r = r2.sqrt();
                f += rij * (c * attraction(r, l0, re) / r);
            }
        });
        f * (self.k * self.inv_mass[a as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The band of a flat surface is under tension (S > 0) on every lattice, its outermost
    /// layer is less dense than the bulk, and S scales as l0^(4 - d).
    #[test]
    fn bands_are_under_tension_and_scale_with_the_spacing() {
        let cases: [(Lattice, usize); 4] = [
            (Lattice::Square, 2),
            (Lattice::Hex, 2),
            (Lattice::Cubic, 3),
            (Lattice::Hcp, 3),
        ];
        for (l, d) in cases {
            let (b, b2) = if d == 2 {
                (
                    Band::compute::<2>(l, 1.0, 2.1, 0.97),
                    Band::compute::<2>(l, 2.0, 4.2, 0.97),
                )
            } else {
                (
                    Band::compute::<3>(l, 1.0, 2.1, 0.97),
                    Band::compute::<3>(l, 2.0, 4.2, 0.97),
                )
            };
            assert!(b.sum > 0.0, "{l:?}: {b:?}");
            assert!(b.n_1 < 0.8 * b.n0, "{l:?}: {b:?}");
            let scale = 2f64.powi(4 - d as i32);
            assert!(
                (b2.sum / scale - b.sum).abs() < 1e-9 * b.sum,
                "{l:?}: {b:?} {b2:?}"
            );
        }
    }

    #[test]
    fn gas_is_inert_and_liquids_share_their_tension() {
        // water, oil, air with Antonoff's rule.
        let tension = |a: usize, b: usize| match (a.min(b), a.max(b)) {
            (0, 1) => 0.072 - 0.0201,
            (0, 2) => 0.072,
            (1, 2) => 0.0201,
            _ => 0.0,
        };
        let inp = TensionInputs {
            gas: &[false, false, true],
            own: &[0.072, 0.0201, 0.0],
            density: &[997.0, 935.0, 1.18],
            tension: &tension,
        };
        let m = PotentialTension::new::<2>(Lattice::Hex, 1.0, 2.1, 1.0, 0.97, &inp).unwrap();
        assert_eq!(m.share(2, 0), 0.0);
        assert_eq!(m.share(0, 2), 0.072);
        assert_eq!(m.share(1, 2), 0.0201);
        assert!((m.share(0, 1) + m.share(1, 0) - tension(0, 1)).abs() < 1e-15);
        let none = TensionInputs {
            gas: &[false],
            own: &[0.0],
            density: &[1.0],
            tension: &|_, _| 0.0,
        };
        assert!(PotentialTension::new::<2>(Lattice::Hex, 1.0, 2.1, 1.0, 0.97, &none).is_none());
    }
}
