//! Surface tension as a continuum surface force (Brackbill, Kothe & Zemach 1992, J. Comput.
//! Phys. 100:335), with MPS operators: `surface_tension.model = "csf"`.
//!
//! The colours are phases: each liquid is one, and all gas fluids together are one (gases
//! mix; a bubble and the air above the liquid are two fluids only for the statistics).
//! For each phase a with a surface energy sigma'_a != 0, its colour c^a (1 on particles of
//! a, 0 elsewhere, walls and dummies taking the colour of the particle that looks at them)
//! gives
//! - the normal n^a_i = (d / n0) sum_j (c^a_j - c^a_i) r_ij w_ij / r^2 (MPS gradient),
//! - the curvature kappa^a_i = -(d / sum_j' w_ij) sum_j' (m_j - m_i) . r_ij w_ij / r^2 over the
//!   neighbours j' with a reliable normal (|n| > 0.1 / l0), m = n / |n| (Morris 2000),
//! - the acceleration a_i = sigma'_a kappa^a_i n^a_i / rho_m, with rho_m the mean of the two
//!   densities across the interface: (rho_a + rho_i) / 2 for a particle i of another fluid,
//!   (rho_a + rho_o) / 2 for a particle of a, rho_o the mean density of its neighbours of
//!   other fluids (weighted by w). This is the density-scaled form of Brackbill et al.:
//!   both sides of a gas/liquid interface get the same acceleration, so the light side is
//!   not flung off. (A particle with a nonzero normal always has a neighbour of the other
//!   colour.)
//!
//! Pairs of phases: sigma_ab = sigma'_a + sigma'_b for every pair, solved for sigma' (with
//! two phases sigma'_liquid = sigma, sigma'_gas = 0; with three, e.g. water/oil/gas with
//! Antonoff's rule, sigma'_w = (sigma_wg + sigma_wo - sigma_og) / 2 and so on; with more
//! than three phases the pair tensions are fitted in the least-squares sense).

use crate::forces::ParticleView;
use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

/// The CSF model of a case.
#[derive(Debug, Clone)]
pub struct Csf {
    /// Phase of each fluid.
    pub phase: Vec<usize>,
    /// Density of each phase (of its first fluid).
    pub phase_density: Vec<f64>,
    /// (phase, sigma'_a) of the phases with a surface energy.
    pub energies: Vec<(usize, f64)>,
    pub l0: f64,
    pub re: f64,
    pub n0: f64,
    /// The curvature estimate (`surface_tension.curvature`).
    pub curvature: Curvature,
}

/// How the CSF curvature is estimated (`surface_tension.curvature`).
pub use crate::config::Curvature;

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
    /// The colour gradient n^a_i of owned particle i for phase a.
    #[inline(always)]
    pub fn normal<const D: usize>(
        &self,
        a: usize,
        i: usize,
        pos: &[Vector<D>],
        kind: &[Kind],
        fluid: &[i32],
        list: &NeighborList,
    ) -> Vector<D> {
        let ph = &self.phase;
        let ci = (ph[fluid[i] as usize] == a) as i32 as f64;
        let mut g = Vector::<D>::zeros();
        list.for_each_within(i, pos, self.re, |j, rij, r2, w| {
            let cj = if kind[j] == Kind::Fluid {
                (ph[fluid[j] as usize] == a) as i32 as f64
            } else {
                ci
            };
            if cj != ci {
                g += rij * ((cj - ci) * w / r2);
            }
        });
        g * (D as f64 / self.n0)
    }

    /// The colour gradients of owned particle i for every phase of `energies`, in one
    /// walk of its neighbours: `out[k]` is `normal(energies[k].0, i, ..)` bit for bit (each
    /// gradient gets the same terms in the same order). `normals_begin`, `normals_pair` for
    /// each neighbour within r_e in the list's order, `normals_finish`: forces/ walks the
    /// neighbours once for these and the viscous sum together.
    #[inline(always)]
    pub fn normals_into<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        kind: &[Kind],
        fluid: &[i32],
        list: &NeighborList,
        out: &mut [Vector<D>],
    ) {
        let pi = self.normals_begin(i, fluid, out);
        list.for_each_within(i, pos, self.re, |j, rij, r2, w| {
            self.normals_pair(pi, j, rij, r2, w, kind, fluid, out)
        });
        self.normals_finish(out);
    }

    /// Zeroes the gradients of owned particle i; returns its phase.
    #[inline(always)]
    pub fn normals_begin<const D: usize>(
        &self,
        i: usize,
        fluid: &[i32],
        out: &mut [Vector<D>],
    ) -> usize {
        out.fill(Vector::<D>::zeros());
        self.phase[fluid[i] as usize]
    }

    /// Adds neighbour j of a particle of phase `pi` to the gradients. A neighbour of the
    /// same phase, or a wall or dummy (which takes the colour of the particle that looks at
    /// it), adds to none of them.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn normals_pair<const D: usize>(
        &self,
        pi: usize,
        j: usize,
        rij: Vector<D>,
        r2: f64,
        w: f64,
        kind: &[Kind],
        fluid: &[i32],
        out: &mut [Vector<D>],
    ) {
        if kind[j] != Kind::Fluid {
            return;
        }
        let pj = self.phase[fluid[j] as usize];
        if pj == pi {
            return;
        }
        for (g, &(a, _)) in out.iter_mut().zip(&self.energies) {
            let ci = (pi == a) as i32 as f64;
            let cj = (pj == a) as i32 as f64;
            if cj != ci {
                *g += rij * ((cj - ci) * w / r2);
            }
        }
    }

    /// Scales the finished sums to the gradients.
    #[inline(always)]
    pub fn normals_finish<const D: usize>(&self, out: &mut [Vector<D>]) {
        for g in out.iter_mut() {
            *g *= D as f64 / self.n0;
        }
    }

    /// Whether a normal is reliable enough to take part in the curvature.
    #[inline(always)]
    fn reliable<const D: usize>(&self, n: &Vector<D>) -> bool {
        n.norm_squared() * self.l0 * self.l0 > 0.01
    }

    /// The acceleration of owned fluid particle i by the surface energy `e` of phase a,
    /// given the normals of phase a on all particles and the fluids' densities.
    #[inline(always)]
    pub fn acceleration<const D: usize>(
        &self,
        a: usize,
        e: f64,
        i: usize,
        v: &ParticleView<'_, D>,
        normals: &[Vector<D>],
    ) -> Vector<D> {
        let (pos, kind, fluid, list, density) = (v.pos, v.kind, v.fluid, v.list, v.fluid_density);
        let ni = normals[i];
        if !self.reliable(&ni) {
            return Vector::<D>::zeros();
        }
        let mi = ni / ni.norm();
        let ph = &self.phase;
        let own = ph[fluid[i] as usize] == a;
        let mut div = 0.0;
        let mut wsum = 0.0;
        let (mut rho_o, mut w_o) = (0.0, 0.0);
        let corrected = self.curvature == Curvature::Corrected;
        let mut grad = nalgebra::SMatrix::<f64, D, D>::zeros();
        let mut moment = nalgebra::SMatrix::<f64, D, D>::zeros();
        list.for_each_within(i, pos, self.re, |j, rij, r2, w| {
            if kind[j] != Kind::Fluid {
                return;
            }
            if own && ph[fluid[j] as usize] != a {
                rho_o += density[fluid[j] as usize] * w;
                w_o += w;
            }
            let nj = normals[j];
            if !self.reliable(&nj) {
                return;
            }
            let mj = nj / nj.norm();
            let dm = mj - mi;
            let s = w / r2;
            div += dm.dot(&rij) * s;
            wsum += w;
            if corrected {
                grad += dm * rij.transpose() * s;
                moment += rij * rij.transpose() * s;
            }
        });
        if wsum == 0.0 {
            return Vector::<D>::zeros();
        }
        let morris = -(D as f64) * div / wsum;
        let kappa = if corrected {
            corrected_curvature(&grad, &moment).unwrap_or(morris)
        } else {
            morris
        };
        let rho_m = if own {
            if w_o == 0.0 {
                return Vector::<D>::zeros();
            }
            0.5 * (self.phase_density[a] + rho_o / w_o)
        } else {
            0.5 * (self.phase_density[a] + density[fluid[i] as usize])
        };
        ni * (e * kappa / rho_m)
    }
}

/// -trace(G M^-1), None where the moment matrix M is too close to singular (the trace of
/// M^-1, at least 1 / lambda_min, above 1e3 / the mean eigenvalue of M).
#[inline(always)]
fn corrected_curvature<const D: usize>(
    grad: &nalgebra::SMatrix<f64, D, D>,
    moment: &nalgebra::SMatrix<f64, D, D>,
) -> Option<f64> {
    let scale = moment.trace() / D as f64;
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    let inv = moment.try_inverse()?;
    let t = inv.trace();
    if !(t > 0.0 && t * scale < 1e3) {
        return None;
    }
    Some(-(grad * inv).trace())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::Lattice;
    use crate::neighbor::list_of_all;

    /// Mean kappa R over the particles with a reliable normal, weighted by |n| (as the force
    /// is), for a water disk of R = 10 d_p on the hex lattice in air.
    fn disk_curvature(curvature: Curvature, side: i32, centre: Vector<2>) -> f64 {
        let dp = 0.001;
        let re = 2.1 * dp;
        let r_disk = 0.01;
        let pos = Lattice::Hex.sites_in_box::<2>(dp, &[0.0, 0.0], &[-0.02, -0.02], &[0.02, 0.02]);
        let kind = vec![Kind::Fluid; pos.len()];
        let fluid: Vec<i32> = pos
            .iter()
            .map(|x| ((x - centre).norm() < r_disk) as i32)
            .collect();
        let list = list_of_all(&pos, re);
        let csf = Csf {
            phase: vec![0, 1],
            phase_density: vec![1.18, 997.0],
            energies: vec![(1, 0.072)],
            l0: dp,
            re,
            n0: crate::lattice::LatticeConstants::compute::<2>(Lattice::Hex, dp, re).n0,
            curvature,
        };
        let normals: Vec<Vector<2>> = (0..pos.len())
            .map(|i| csf.normal(1, i, &pos, &kind, &fluid, &list))
            .collect();
        let density = [1.18, 997.0];
        // The radius of the discrete disk, from its area.
        let inside = fluid.iter().filter(|&&f| f == 1).count() as f64;
        let r_disk = (inside * dp * dp * 3f64.sqrt() / 2.0 / std::f64::consts::PI).sqrt();
        let (mut sum, mut wsum) = (0.0, 0.0);
        for i in 0..pos.len() {
            if !csf.reliable(&normals[i]) || (side >= 0 && fluid[i] != side) {
                continue;
            }
            let view = ParticleView {
                pos: &pos,
                vel: &[],
                kind: &kind,
                fluid: &fluid,
                rho: &[],
                mu: &[],
                fluid_density: &density,
                list: &list,
                n_owned: pos.len(),
            };
            let a = csf.acceleration(1, 1.0, i, &view, &normals);
            // a = kappa n / rho_m: recover kappa along n.
            let rho_m = 0.5 * (997.0 + 1.18);
            let n = normals[i];
            let kappa = a.dot(&n) * rho_m / n.norm_squared();
            sum += kappa * r_disk * n.norm();
            wsum += n.norm();
        }
        sum / wsum
    }

    /// The fused walk of every phase's normal (`normals_into`) gives each phase's normal of
    /// `normal` bit for bit: three fluids in bands across a hex lattice, walls along its
    /// bottom, two phases with a surface energy.
    #[test]
    fn fused_normals_are_the_normals_of_each_phase() {
        let dp = 0.001;
        let re = 2.1 * dp;
        let pos = Lattice::Hex.sites_in_box::<2>(dp, &[0.0, 0.0], &[0.0, 0.0], &[0.02, 0.02]);
        let kind: Vec<Kind> = pos
            .iter()
            .map(|x| {
                if x[1] < 0.002 {
                    Kind::Wall
                } else {
                    Kind::Fluid
                }
            })
            .collect();
        let fluid: Vec<i32> = pos
            .iter()
            .zip(&kind)
            .map(|(x, &k)| match k {
                Kind::Fluid => ((x[1] + 0.3 * x[0]) / 0.006) as i32 % 3,
                _ => -1,
            })
            .collect();
        let list = list_of_all(&pos, re);
        let csf = Csf {
            phase: vec![0, 1, 2],
            phase_density: vec![997.0, 935.0, 1.18],
            energies: vec![(0, 0.052), (2, 0.02)],
            l0: dp,
            re,
            n0: crate::lattice::LatticeConstants::compute::<2>(Lattice::Hex, dp, re).n0,
            curvature: Curvature::Corrected,
        };
        let mut out = [Vector::<2>::zeros(); 2];
        let mut nonzero = 0;
        for i in (0..pos.len()).filter(|&i| kind[i] == Kind::Fluid) {
            csf.normals_into(i, &pos, &kind, &fluid, &list, &mut out);
            for (k, &(a, _)) in csf.energies.iter().enumerate() {
                let n = csf.normal(a, i, &pos, &kind, &fluid, &list);
                assert_eq!(
                    out[k].map(f64::to_bits),
                    n.map(f64::to_bits),
                    "particle {i}"
                );
                nonzero += usize::from(n != Vector::<2>::zeros());
            }
        }
        assert!(nonzero > 100, "{nonzero} nonzero normals");
    }

    #[test]
    fn corrected_curvature_of_a_disk_is_one_over_r() {
        // Averaged over four placements of the disk on the lattice.
        let centres = [(0.0, 0.0), (0.3, 0.2), (0.5, 0.43), (0.1, 0.6)];
        let mean = |c: Curvature, side: i32| {
            centres
                .iter()
                .map(|&(x, y)| disk_curvature(c, side, Vector::<2>::new(x, y) * 0.001))
                .sum::<f64>()
                / centres.len() as f64
        };
        let corrected = mean(Curvature::Corrected, -1);
        let morris = mean(Curvature::Morris, -1);
        eprintln!(
            "kappa R of a disk of 10 d_p: corrected {corrected:.4} (air side {:.4}, water side \
             {:.4}), Morris {morris:.4}",
            mean(Curvature::Corrected, 0),
            mean(Curvature::Corrected, 1)
        );
        // The density-scaled force sits on the water side: there the estimate is within 3%;
        // over both sides within 6% (the outer band's normals see few water particles).
        let water = mean(Curvature::Corrected, 1);
        assert!(
            (water - 1.0).abs() < 0.03,
            "corrected kappa R, water side = {water}"
        );
        assert!(
            (corrected - 1.0).abs() < 0.06,
            "corrected kappa R = {corrected}"
        );
        // The weight-sum normalisation over a strip of band neighbours overshoots.
        assert!(morris > 1.2, "Morris kappa R = {morris}");
    }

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
