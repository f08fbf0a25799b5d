//! Surface tension as a continuum surface force (Brackbill, Kothe & Zemach 1992, J. Comput.
//! Phys. 100:335), with MPS operators: `surface_tension.model = "csf"`.
//!
//! For each fluid a with a surface energy sigma'_a != 0, its colour c^a (1 on particles of
//! a, 0 elsewhere, walls and dummies taking the colour of the particle that looks at them)
//! gives
//! - the normal n^a_i = (d / n0) sum_j (c^a_j - c^a_i) r_ij w_ij / r^2 (MPS gradient),
//! - the curvature kappa^a_i = -(d / sum_j' w_ij) sum_j' (m_j - m_i) . r_ij w_ij / r^2 over the
//!   neighbours j' with a reliable normal (|n| > 0.1 / l0), m = n / |n| (Morris 2000),
//! - the acceleration a_i = sigma'_a kappa^a_i n^a_i / rho~_i, rho~ the smoothed density
//!   (multiphase.rs), which is the mean of the two densities at a gas/liquid interface: the
//!   density-scaled form of Brackbill et al., so the light side is not flung off.
//!
//! Pairs of fluids: sigma_ab = sigma'_a + sigma'_b for every pair, solved for sigma' (with
//! two fluids sigma'_liquid = sigma, sigma'_gas = 0; with three, e.g. water/oil/air with
//! Antonoff's rule, sigma'_w = (sigma_wg + sigma_wo - sigma_og) / 2 and so on; with more
//! than three fluids the pair tensions are fitted in the least-squares sense).

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

/// The CSF model of a case.
#[derive(Debug, Clone)]
pub struct Csf {
    /// (fluid, sigma'_a) of the fluids with a surface energy.
    pub energies: Vec<(usize, f64)>,
    pub l0: f64,
    pub re: f64,
    pub n0: f64,
}

/// Per-fluid surface energies sigma' with sigma'_a + sigma'_b = sigma_ab for every pair
/// (least squares with more than three fluids). `tension(a, b)` for a != b.
pub fn surface_energies(n: usize, tension: &dyn Fn(usize, usize) -> f64) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![tension(0, 0)],
        2 => {
            // Both split is a convention; the gas (if any) is decided by the caller.
            vec![tension(0, 1), 0.0]
        }
        _ => {
            // Normal equations of sum over pairs (s_a + s_b - sigma_ab)^2:
            // (n - 2) s_a + S = sum_b sigma_ab, with S = sum s.
            // Summing over a: (n - 2) S + n S = 2 T  ->  S = T / (n - 1), T = sum of pairs.
            let mut row = vec![0.0; n];
            let mut t = 0.0;
            for (a, ra) in row.iter_mut().enumerate() {
                for b in (0..n).filter(|&b| b != a) {
                    *ra += tension(a, b);
                    if b > a {
                        t += tension(a, b);
                    }
                }
            }
            let s_total = t / (n as f64 - 1.0);
            row.iter()
                .map(|&r| (r - s_total) / (n as f64 - 2.0))
                .collect()
        }
    }
}

impl Csf {
    /// The colour gradient n^a_i of owned particle i for fluid a.
    #[inline(always)]
    pub fn normal<const D: usize>(
        &self,
        a: i32,
        i: usize,
        pos: &[Vector<D>],
        kind: &[Kind],
        fluid: &[i32],
        list: &NeighborList,
    ) -> Vector<D> {
        let ci = (fluid[i] == a) as i32 as f64;
        let mut g = Vector::<D>::zeros();
        list.for_each_within(i, pos, self.re, |j, rij, r2, w| {
            let cj = if kind[j] == Kind::Fluid {
                (fluid[j] == a) as i32 as f64
            } else {
                ci
            };
            if cj != ci {
                g += rij * ((cj - ci) * w / r2);
            }
        });
        g * (D as f64 / self.n0)
    }

    /// Whether a normal is reliable enough to take part in the curvature.
    #[inline(always)]
    fn reliable<const D: usize>(&self, n: &Vector<D>) -> bool {
        n.norm_squared() * self.l0 * self.l0 > 0.01
    }

    /// kappa^a_i n^a_i of owned particle i, given the normals of fluid a on all particles.
    #[inline(always)]
    pub fn force_direction<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        kind: &[Kind],
        normals: &[Vector<D>],
        list: &NeighborList,
    ) -> Vector<D> {
        let ni = normals[i];
        if !self.reliable(&ni) {
            return Vector::<D>::zeros();
        }
        let mi = ni / ni.norm();
        let mut div = 0.0;
        let mut wsum = 0.0;
        list.for_each_within(i, pos, self.re, |j, rij, r2, w| {
            if kind[j] != Kind::Fluid {
                return;
            }
            let nj = normals[j];
            if !self.reliable(&nj) {
                return;
            }
            let mj = nj / nj.norm();
            div += (mj - mi).dot(&rij) * w / r2;
            wsum += w;
        });
        if wsum == 0.0 {
            return Vector::<D>::zeros();
        }
        let kappa = -(D as f64) * div / wsum;
        ni * kappa
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn surface_energies_add_up_to_the_pair_tensions() {
        let t = |a: usize, b: usize| match (a.min(b), a.max(b)) {
            (0, 1) => 0.0519,
            (0, 2) => 0.072,
            (1, 2) => 0.0201,
            _ => 0.0,
        };
        let s = surface_energies(3, &t);
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            assert!((s[a] + s[b] - t(a, b)).abs() < 1e-12, "{a} {b}: {s:?}");
        }
        // Four fluids whose pair tensions are exactly additive are recovered.
        let e = [0.03, 0.01, 0.02, 0.005];
        let t4 = |a: usize, b: usize| e[a] + e[b];
        let s4 = surface_energies(4, &t4);
        for k in 0..4 {
            assert!((s4[k] - e[k]).abs() < 1e-12, "{s4:?}");
        }
    }
}
