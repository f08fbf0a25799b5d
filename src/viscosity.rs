//! Viscosity models. `Laplacian`: the explicit MPS Laplacian of the velocity
//! (Koshizuka & Oka 1996), a_i = (2d / (lambda n0 rho_i)) sum_j mu_ij (u_j - u_i) w_ij,
//! with mu_ij the pair's mean of the dynamic viscosities between fluid particles
//! (`physics.viscosity_mean`: harmonic 2 mu_i mu_j / (mu_i + mu_j) by default, or
//! arithmetic (mu_i + mu_j) / 2) and mu_ij = mu_i against walls (no slip, or free slip on
//! the faces of `walls.slip`: walls.rs). Within one fluid both means are mu_i.
//!
//! The Laplacian is div(mu grad u), the whole viscous stress of an incompressible fluid where
//! mu is uniform. Where it varies, the stress div(mu (grad u + grad u^T)) has one more term,
//! (grad u)^T grad(mu) (div u = 0): at an interface it carries the jump of the normal viscous
//! stress, 2 [mu] du_n/dn, that resists the interface's stretching. `physics.viscous_stress =
//! "full"` adds it (`ViscosityModel::transpose_term`); `"laplacian"` (the default) leaves it
//! out. It is computed only on particles that have a fluid neighbour of another dynamic
//! viscosity, so a case of one viscosity runs bit for bit as without it.

use crate::forces::ParticleView;
use crate::particles::Kind;
use crate::walls::WallFriction;
use crate::Vector;

pub use crate::config::{ViscosityMean, ViscousStress};

impl ViscosityMean {
    /// The pair's viscosity; mu_i when both are equal, whichever the mean.
    #[inline(always)]
    pub fn of(self, mu_i: f64, mu_j: f64) -> f64 {
        let s = mu_i + mu_j;
        match self {
            ViscosityMean::Harmonic => {
                if s > 0.0 {
                    2.0 * mu_i * mu_j / s
                } else {
                    0.0
                }
            }
            ViscosityMean::Arithmetic => 0.5 * s,
        }
    }
}

type Matrix<const D: usize> = nalgebra::SMatrix<f64, D, D>;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ViscosityModel {
    /// The MPS Laplacian with the pair mean; with `ViscousStress::Full` plus the transpose
    /// term where the viscosity varies (n0 of the lattice for its gradients).
    Laplacian(ViscosityMean, ViscousStress, f64),
}

/// The Laplacian's sum over the neighbours of one owned particle, term by term: `begin`,
/// `pair` for each neighbour within r_e in the list's order, `finish`. `acceleration` walks
/// the neighbours for it alone; forces/ walks them once for it and the CSF normals together
/// (the same terms in the same order: the same bits).
#[derive(Debug, Clone, Copy)]
pub struct LaplacianSum<const D: usize> {
    a: Vector<D>,
    varies: bool,
    mu_i: f64,
    ui: Vector<D>,
}

impl ViscosityModel {
    /// The sum of owned particle i, started; None where its acceleration is zero without
    /// one (no viscosity of its own under the harmonic mean and the Laplacian stress).
    #[inline(always)]
    pub fn begin<const D: usize>(
        self,
        i: usize,
        v: &ParticleView<'_, D>,
    ) -> Option<LaplacianSum<D>> {
        let ViscosityModel::Laplacian(mean, stress, _) = self;
        let mu_i = v.mu[i];
        if mu_i == 0.0 && mean == ViscosityMean::Harmonic && stress != ViscousStress::Full {
            return None;
        }
        Some(LaplacianSum {
            a: Vector::<D>::zeros(),
            varies: false,
            mu_i,
            ui: v.vel[i],
        })
    }

    /// Adds neighbour j (within r_e, weight w) to the sum.
    #[inline(always)]
    pub fn pair<const D: usize>(
        self,
        s: &mut LaplacianSum<D>,
        j: usize,
        w: f64,
        v: &ParticleView<'_, D>,
        walls: &WallFriction<D>,
    ) {
        let ViscosityModel::Laplacian(mean, stress, _) = self;
        if v.kind[j] == Kind::Fluid {
            s.a += (v.vel[j] - s.ui) * (mean.of(s.mu_i, v.mu[j]) * w);
            s.varies |= stress == ViscousStress::Full && v.mu[j] != s.mu_i;
        } else {
            s.a += walls.difference(&v.pos[j], v.vel[j], s.ui) * (s.mu_i * w);
        }
    }

    /// The viscous acceleration of owned particle i from its finished sum.
    #[inline(always)]
    pub fn finish<const D: usize>(
        self,
        i: usize,
        s: Option<LaplacianSum<D>>,
        v: &ParticleView<'_, D>,
        c_lap: f64,
        re: f64,
    ) -> Vector<D> {
        let ViscosityModel::Laplacian(_, stress, n0) = self;
        let Some(s) = s else {
            return Vector::<D>::zeros();
        };
        let a = s.a * (c_lap / v.rho[i]);
        if stress == ViscousStress::Full && s.varies {
            a + Self::transpose_term(i, v, re, n0)
        } else {
            a
        }
    }

    /// Viscous acceleration of owned particle i.
    #[inline(always)]
    pub fn acceleration<const D: usize>(
        self,
        i: usize,
        v: &ParticleView<'_, D>,
        c_lap: f64,
        re: f64,
        walls: &WallFriction<D>,
    ) -> Vector<D> {
        let mut s = self.begin(i, v);
        if let Some(acc) = s.as_mut() {
            v.list
                .for_each_within(i, v.pos, re, |j, _, _, w| self.pair(acc, j, w, v, walls));
        }
        self.finish(i, s, v, c_lap, re)
    }

    /// (grad u)^T grad(mu) / rho_m at particle i, which has a fluid neighbour of another
    /// viscosity: both gradients over the fluid neighbours, corrected by their moment matrix
    /// M = sum r_ij (x) r_ij w / r^2 (exact for linear fields on the one-sided neighbourhood
    /// of an interface; the MPS gradient (d / n0) sum ... where M is singular), and rho_m =
    /// (rho_i + rho_o) / 2 with rho_o the w-weighted density of the neighbours of another
    /// viscosity: the density-scaled form of the CSF (csf.rs), so that the gas side of a
    /// gas/liquid interface gets the liquid side's acceleration, not the liquid's force over
    /// its own density (which flings it off at 1:1000). Summed over a band that straddles the
    /// interface, the force is the same as with rho_i.
    pub fn transpose_term<const D: usize>(
        i: usize,
        v: &ParticleView<'_, D>,
        re: f64,
        n0: f64,
    ) -> Vector<D> {
        let (pos, vel, kind, mu, rho, list) = (v.pos, v.vel, v.kind, v.mu, v.rho, v.list);
        let (mu_i, ui) = (mu[i], vel[i]);
        let mut g = Matrix::<D>::zeros();
        let mut m = Matrix::<D>::zeros();
        let mut gmu = Vector::<D>::zeros();
        let (mut rho_o, mut w_o) = (0.0, 0.0);
        list.for_each_within(i, pos, re, |j, rij, r2, w| {
            if kind[j] == Kind::Fluid {
                let f = w / r2;
                g += (vel[j] - ui) * rij.transpose() * f;
                m += rij * rij.transpose() * f;
                let dmu = mu[j] - mu_i;
                if dmu != 0.0 {
                    gmu += rij * (dmu * f);
                    rho_o += rho[j] * w;
                    w_o += w;
                }
            }
        });
        if w_o == 0.0 {
            return Vector::<D>::zeros();
        }
        let d = D as f64;
        let inv = (m / n0)
            .try_inverse()
            .filter(|c| (0..D).all(|k| c[(k, k)] > 0.0 && c[(k, k)] < 2.0 * d))
            .unwrap_or_else(|| Matrix::<D>::identity() * d);
        // grad(u) = g inv / n0 (row a: the gradient of u_a), grad(mu) = inv gmu / n0.
        let grad_u = g * inv / n0;
        let grad_mu = inv * gmu / n0;
        let rho_m = 0.5 * (rho[i] + rho_o / w_o);
        grad_u.transpose() * grad_mu / rho_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::NeighborList;

    /// The view the viscous kernels read (one fluid: no fluid indices or densities).
    fn view<'a>(
        pos: &'a [Vector<2>],
        vel: &'a [Vector<2>],
        kind: &'a [Kind],
        mu: &'a [f64],
        rho: &'a [f64],
        list: &'a NeighborList,
    ) -> ParticleView<'a, 2> {
        ParticleView {
            pos,
            vel,
            kind,
            fluid: &[],
            rho,
            mu,
            fluid_density: &[],
            list,
            n_owned: pos.len(),
        }
    }
    use crate::config::Case;
    use crate::lattice::{Lattice, LatticeConstants};
    use crate::neighbor::{build_list, CellGrid};

    #[test]
    fn the_means_agree_within_a_fluid_and_differ_across_fluids() {
        for mean in [ViscosityMean::Harmonic, ViscosityMean::Arithmetic] {
            assert_eq!(mean.of(2.5, 2.5), 2.5, "{}", mean.name());
            assert_eq!(mean.of(10.0, 1.0), mean.of(1.0, 10.0), "{}", mean.name());
        }
        assert!((ViscosityMean::Harmonic.of(10.0, 1.0) - 20.0 / 11.0).abs() < 1e-15);
        assert_eq!(ViscosityMean::Arithmetic.of(10.0, 1.0), 5.5);
        // An inviscid side: the harmonic pair exchanges nothing, the arithmetic one half.
        assert_eq!(ViscosityMean::Harmonic.of(0.0, 1.0), 0.0);
        assert_eq!(ViscosityMean::Arithmetic.of(0.0, 1.0), 0.5);
    }

    /// A hex patch [0.3, 0.5]^2 (d_p = 0.01) of Hysing's two fluids meeting across y = 0.4:
    /// rho 1000 / 100 and mu 10 / 1 below / above, with the Hysing case's walls.
    struct Patch {
        walls: WallFriction<2>,
        dp: f64,
        re: f64,
        consts: LatticeConstants,
        c_lap: f64,
        pos: Vec<Vector<2>>,
        n: usize,
        list: NeighborList,
        kind: Vec<Kind>,
        upper: Vec<bool>,
        rho: Vec<f64>,
        mu: Vec<f64>,
    }

    impl Patch {
        fn new() -> Patch {
            let case = Case::from_str_with(include_str!("../cases/hysing_2d.toml"), &[])
                .expect("the Hysing case parses");
            let walls = WallFriction::<2>::new(&case.walls, &case.domain, case.particles.spacing)
                .expect("walls");
            let dp = 0.01;
            let re = 2.1 * dp;
            let consts = LatticeConstants::compute::<2>(Lattice::Hex, dp, re);
            let c_lap = 4.0 / (consts.lambda * consts.n0);
            let pos = Lattice::Hex.sites_in_box::<2>(dp, &[0.0, 0.0], &[0.3, 0.3], &[0.5, 0.5]);
            let n = pos.len();
            let ids: Vec<u64> = (0..n as u64).collect();
            let grid = CellGrid::build(&pos, &ids, re);
            let mut list = NeighborList::default();
            build_list(&pos, n, re, &grid, &mut list, |_| true);
            let kind = vec![Kind::Fluid; n];
            let upper: Vec<bool> = pos.iter().map(|p| p[1] > 0.4).collect();
            let rho: Vec<f64> = upper
                .iter()
                .map(|&u| if u { 100.0 } else { 1000.0 })
                .collect();
            let mu: Vec<f64> = upper.iter().map(|&u| if u { 1.0 } else { 10.0 }).collect();
            Patch {
                walls,
                dp,
                re,
                consts,
                c_lap,
                pos,
                n,
                list,
                kind,
                upper,
                rho,
                mu,
            }
        }
    }

    /// Two fluids of Hysing's bubble (rho 1000 / 100, mu 10 / 1) meet across a flat
    /// interface on a hex patch with a shear flow: the pair forces are equal and opposite
    /// under both means (the sum of m a vanishes), the arithmetic mean exchanges more
    /// momentum across the interface, and within one fluid both give the same.
    #[test]
    fn both_means_conserve_momentum_and_the_arithmetic_couples_the_interface_more() {
        let Patch {
            walls,
            re,
            consts,
            c_lap,
            pos,
            n,
            list,
            kind,
            upper,
            rho,
            mu,
            ..
        } = Patch::new();
        let vel: Vec<Vector<2>> = pos
            .iter()
            .map(|p| Vector::<2>::new(3.0 * (p[1] - 0.4) + (40.0 * p[0]).sin(), 0.0))
            .collect();
        let acc = |mean| -> Vec<Vector<2>> {
            (0..n)
                .map(|i| {
                    ViscosityModel::Laplacian(mean, ViscousStress::Laplacian, consts.n0)
                        .acceleration(
                            i,
                            &view(&pos, &vel, &kind, &mu, &rho, &list),
                            c_lap,
                            re,
                            &walls,
                        )
                })
                .collect()
        };
        let (h, a) = (acc(ViscosityMean::Harmonic), acc(ViscosityMean::Arithmetic));
        let mut scale = 0.0f64;
        let (mut ph, mut pa) = (Vector::<2>::zeros(), Vector::<2>::zeros());
        for i in 0..n {
            ph += h[i] * rho[i];
            pa += a[i] * rho[i];
            scale = scale
                .max((h[i] * rho[i]).norm())
                .max((a[i] * rho[i]).norm());
        }
        assert!(ph.norm() < 1e-12 * scale, "harmonic: sum of rho a = {ph:?}");
        assert!(
            pa.norm() < 1e-12 * scale,
            "arithmetic: sum of rho a = {pa:?}"
        );
        let across = |i: usize| {
            let mut any = false;
            list.for_each_within(i, &pos, re, |j, _, _, _| any |= upper[j] != upper[i]);
            any
        };
        let (mut inside, mut interface) = (0, 0);
        for i in 0..n {
            if across(i) {
                interface += 1;
                assert_ne!(h[i], a[i], "particle {i} at the interface");
            } else {
                inside += 1;
                assert_eq!(h[i], a[i], "particle {i} within one fluid");
            }
        }
        assert!(
            inside > 100 && interface > 20,
            "{inside} inside, {interface} at the interface"
        );
        // The lower fluid's pairs among themselves cancel, so its momentum changes by the
        // flux across the interface alone: the upper fluid, faster, drags it forward, three
        // times as hard with the arithmetic mean (5.5 against 20/11 for each pair across).
        let gain = |acc: &[Vector<2>]| -> f64 {
            (0..n)
                .filter(|&i| !upper[i])
                .map(|i| acc[i][0] * rho[i])
                .sum()
        };
        let (gh, ga) = (gain(&h), gain(&a));
        assert!(gh > 0.0, "harmonic: {gh}");
        assert!((ga / gh - 5.5 * 11.0 / 20.0).abs() < 1e-9, "{ga} / {gh}");
    }

    /// The transpose term on Hysing's two fluids across a flat interface y = 0.4 (mu 10 below,
    /// 1 above): in a pure shear u = (gamma (y - 0.4), 0) it vanishes (grad(mu) is normal to
    /// the interface and u_y does not vary), so the full stress changes nothing there; in a
    /// stretching u = eps (x, -y) it carries the jump of the normal viscous stress, whose
    /// integral across the interface is [mu] (grad u)^T n = (0, 9 eps) per unit length: the
    /// particles' summed force rho V a over a stretch of the interface gives it within 5%.
    /// Away from the interface the full stress is the Laplacian bit for bit.
    #[test]
    fn the_full_stress_carries_the_normal_stress_jump_and_nothing_in_shear() {
        let Patch {
            walls,
            dp,
            re,
            consts,
            c_lap,
            pos,
            n,
            list,
            kind,
            rho,
            mu,
            ..
        } = Patch::new();
        let model = |stress| ViscosityModel::Laplacian(ViscosityMean::Harmonic, stress, consts.n0);
        let acc = |vel: &[Vector<2>], stress, i| {
            let v = view(&pos, vel, &kind, &mu, &rho, &list);
            model(stress).acceleration(i, &v, c_lap, re, &walls)
        };
        // The middle of the patch, clear of its edges.
        let inner = |p: &Vector<2>| p[0] >= 0.35 && p[0] < 0.45 && (p[1] - 0.4).abs() < 0.06;
        let eps = 2.0;
        let gamma = 3.0;
        let stretch: Vec<Vector<2>> = pos
            .iter()
            .map(|p| Vector::<2>::new(eps * p[0], -eps * p[1]))
            .collect();
        let shear: Vec<Vector<2>> = pos
            .iter()
            .map(|p| Vector::<2>::new(gamma * (p[1] - 0.4), 0.0))
            .collect();
        let volume = dp * dp * 3f64.sqrt() / 2.0;
        let mut force = Vector::<2>::zeros();
        let (mut same, mut differ) = (0, 0);
        for i in (0..n).filter(|&i| inner(&pos[i])) {
            let extra =
                acc(&stretch, ViscousStress::Full, i) - acc(&stretch, ViscousStress::Laplacian, i);
            force += extra * (rho[i] * volume);
            let sh = acc(&shear, ViscousStress::Full, i) - acc(&shear, ViscousStress::Laplacian, i);
            assert!(sh.norm() < 1e-9, "shear: {sh:?} at {:?}", pos[i]);
            if extra == Vector::<2>::zeros() {
                same += 1;
            } else {
                differ += 1;
            }
        }
        let expected = 9.0 * eps * 0.1;
        assert!(
            force[0].abs() < 1e-6 * expected,
            "tangential force {force:?}"
        );
        assert!(
            (force[1] / expected - 1.0).abs() < 0.05,
            "normal force {} against {expected}",
            force[1]
        );
        assert!(
            same > 20 && differ > 20,
            "{same} away from the interface, {differ} at it"
        );
    }
}
