//! Viscosity models. `Laplacian`: the explicit MPS Laplacian of the velocity
//! (Koshizuka & Oka 1996), a_i = (2d / (lambda n0 rho_i)) sum_j mu_ij (u_j - u_i) w_ij,
//! with the harmonic mean mu_ij = 2 mu_i mu_j / (mu_i + mu_j) between fluid particles and
//! mu_ij = mu_i against walls (no slip, or free slip on the faces of `walls.slip`: walls.rs).

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::walls::WallFriction;
use crate::Vector;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViscosityModel {
    Laplacian,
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
            ViscosityModel::Laplacian => {
                let mu_i = mu[i];
                if mu_i == 0.0 {
                    return Vector::<D>::zeros();
                }
                let ui = vel[i];
                let mut a = Vector::<D>::zeros();
                list.for_each_within(i, pos, re, |j, _, _, w| {
                    if kind[j] == Kind::Fluid {
                        let s = mu_i + mu[j];
                        let mu_ij = if s > 0.0 { 2.0 * mu_i * mu[j] / s } else { 0.0 };
                        a += (vel[j] - ui) * (mu_ij * w);
                    } else {
                        a += walls.difference(&pos[j], vel[j], ui) * (mu_i * w);
                    }
                });
                a * (c_lap / rho[i])
            }
        }
    }
}
