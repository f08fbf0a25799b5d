//! Viscosity models. `Laplacian`: the explicit MPS Laplacian of the velocity
//! (Koshizuka & Oka 1996), a_i = (2d / (lambda n0 rho_i)) sum_j mu_ij (u_j - u_i) w_ij,
//! with mu_ij the pair's mean of the dynamic viscosities between fluid particles
//! (`physics.viscosity_mean`: harmonic 2 mu_i mu_j / (mu_i + mu_j) by default, or
//! arithmetic (mu_i + mu_j) / 2) and mu_ij = mu_i against walls (no slip, or free slip on
//! the faces of `walls.slip`: walls.rs). Within one fluid both means are mu_i.

use crate::error::CaseError;
use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::walls::WallFriction;
use crate::Vector;

/// The mean of two dynamic viscosities taken for a pair of fluid particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViscosityMean {
    /// 2 mu_i mu_j / (mu_i + mu_j): the viscosity of two layers in series (stress
    /// continuous across the interface); a pair with an inviscid side exchanges nothing.
    Harmonic,
    /// (mu_i + mu_j) / 2: the linear interpolation of a colour function's viscosity, as
    /// in level-set and volume-of-fluid codes.
    Arithmetic,
}

impl ViscosityMean {
    pub fn from_name(name: &str) -> Result<ViscosityMean, CaseError> {
        match name {
            "harmonic" => Ok(ViscosityMean::Harmonic),
            "arithmetic" => Ok(ViscosityMean::Arithmetic),
            other => Err(CaseError::Invalid {
                key: "physics.viscosity_mean".into(),
                msg: format!(
                    "unknown viscosity mean \"{other}\"; available: \"harmonic\", \"arithmetic\""
                ),
            }),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ViscosityMean::Harmonic => "harmonic",
            ViscosityMean::Arithmetic => "arithmetic",
        }
    }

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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViscosityModel {
    Laplacian(ViscosityMean),
}

impl ViscosityModel {
    /// Viscous acceleration of owned particle i.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn acceleration<const D: usize>(
        self,
        i: usize,
        pos: &[Vector<D>],
        vel: &[Vector<D>],
        kind: &[Kind],
        mu: &[f64],
        rho: &[f64],
        list: &NeighborList,
        c_lap: f64,
        re: f64,
        walls: &WallFriction<D>,
    ) -> Vector<D> {
        match self {
            ViscosityModel::Laplacian(mean) => {
                let mu_i = mu[i];
                if mu_i == 0.0 && mean == ViscosityMean::Harmonic {
                    return Vector::<D>::zeros();
                }
                let ui = vel[i];
                let mut a = Vector::<D>::zeros();
                list.for_each_within(i, pos, re, |j, _, _, w| {
                    if kind[j] == Kind::Fluid {
                        a += (vel[j] - ui) * (mean.of(mu_i, mu[j]) * w);
                    } else {
                        a += walls.difference(&pos[j], vel[j], ui) * (mu_i * w);
                    }
                });
                a * (c_lap / rho[i])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Case;
    use crate::lattice::{Lattice, LatticeConstants};
    use crate::neighbor::{build_list, CellGrid};

    #[test]
    fn the_means_agree_within_a_fluid_and_differ_across_fluids() {
        for mean in [ViscosityMean::Harmonic, ViscosityMean::Arithmetic] {
            assert_eq!(mean.of(2.5, 2.5), 2.5, "{}", mean.name());
            assert_eq!(mean.of(10.0, 1.0), mean.of(1.0, 10.0), "{}", mean.name());
            assert_eq!(ViscosityMean::from_name(mean.name()).ok(), Some(mean));
        }
        assert!((ViscosityMean::Harmonic.of(10.0, 1.0) - 20.0 / 11.0).abs() < 1e-15);
        assert_eq!(ViscosityMean::Arithmetic.of(10.0, 1.0), 5.5);
        // An inviscid side: the harmonic pair exchanges nothing, the arithmetic one half.
        assert_eq!(ViscosityMean::Harmonic.of(0.0, 1.0), 0.0);
        assert_eq!(ViscosityMean::Arithmetic.of(0.0, 1.0), 0.5);
        let e = ViscosityMean::from_name("geometric")
            .unwrap_err()
            .to_string();
        assert!(e.contains("physics.viscosity_mean"), "{e}");
    }

    /// Two fluids of Hysing's bubble (rho 1000 / 100, mu 10 / 1) meet across a flat
    /// interface on a hex patch with a shear flow: the pair forces are equal and opposite
    /// under both means (the sum of m a vanishes), the arithmetic mean exchanges more
    /// momentum across the interface, and within one fluid both give the same.
    #[test]
    fn both_means_conserve_momentum_and_the_arithmetic_couples_the_interface_more() {
        let case = Case::from_str_with(include_str!("../cases/hysing_2d.toml"), &[])
            .expect("the Hysing case parses");
        let walls = WallFriction::<2>::new(&case).expect("walls");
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
        let vel: Vec<Vector<2>> = pos
            .iter()
            .map(|p| Vector::<2>::new(3.0 * (p[1] - 0.4) + (40.0 * p[0]).sin(), 0.0))
            .collect();
        let acc = |mean| -> Vec<Vector<2>> {
            (0..n)
                .map(|i| {
                    ViscosityModel::Laplacian(mean)
                        .acceleration(i, &pos, &vel, &kind, &mu, &rho, &list, c_lap, re, &walls)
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
}
