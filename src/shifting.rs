//! Particle shifting (`[shifting] model = "lind"`): after the correction, each fluid particle
//! moves down the gradient of the particle number density, which evens out the clustering
//! and voids that a Lagrangian particle arrangement develops (Lind et al. 2012, J. Comput.
//! Phys. 231:1499, in MPS form):
//!
//!   dr_i = -A d_p^2 grad(n)_i / n0,  grad(n)_i = sum_j w'(r_ij) (r_i - r_j) / r_ij,
//!
//! with w' = -r_e / r^2 the derivative of the MPS weight, over all neighbours (fluid, wall,
//! dummy), and A = `shifting.coefficient`. Phase-aware (Mokos et al. 2017): a particle with a
//! neighbour of another fluid keeps only the shift tangential to the interface (the normal
//! taken from the colour of its own fluid), so phases do not mix. Particles on or next to a
//! free surface against void are not shifted (their number density is deficient by the void,
//! not by disorder). A shift of more than 0.2 d_p is capped at 0.2 d_p.
//!
//! A shifted particle keeps its velocity by default (`shifting.velocity = "carry"`), so that
//! the velocity field itself is displaced by the shift. `"taylor"` corrects it to its new
//! position by the velocity gradient, du = grad(u)_i dr (Lind et al. correct the carried
//! fields so), with the gradient corrected by the moment matrix of the fluid neighbours so
//! that a linear field moves exactly.

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

type Matrix<const D: usize> = nalgebra::SMatrix<f64, D, D>;

#[derive(Debug, Clone, Copy)]
pub struct Shifting {
    pub coefficient: f64,
    pub dp: f64,
    pub re: f64,
    pub n0: f64,
    pub velocity: ShiftVelocity,
}

impl Shifting {
    /// The shift of owned fluid particle i.
    #[inline(always)]
    pub fn shift<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        kind: &[Kind],
        fluid: &[i32],
        surface: &[bool],
        list: &NeighborList,
    ) -> Vector<D> {
        if surface[i] {
            return Vector::<D>::zeros();
        }
        let re = self.re;
        let mut grad = Vector::<D>::zeros();
        let mut colour = Vector::<D>::zeros();
        let mut near_surface = false;
        list.for_each_within(i, pos, re, |j, rij, r2, w| {
            // rij = r_j - r_i; w' (r_i - r_j) / r = (re / r^2) r_ij / r.
            let r = r2.sqrt();
            grad += rij * (re / (r2 * r));
            if kind[j] == Kind::Fluid {
                near_surface |= surface[j];
                if fluid[j] != fluid[i] {
                    colour += rij * (w / r2);
                }
            }
        });
        if near_surface {
            return Vector::<D>::zeros();
        }
        let mut dr = grad * (-self.coefficient * self.dp * self.dp / self.n0);
        let c2 = colour.norm_squared();
        if c2 > 0.0 {
            dr -= colour * (dr.dot(&colour) / c2);
        }
        let cap = 0.2 * self.dp;
        let len = dr.norm();
        if len > cap {
            dr *= cap / len;
        }
        dr
    }

    /// The velocity change of owned fluid particle i shifted by dr (`shifting.velocity =
    /// "taylor"`): the first-order Taylor expansion of the velocity field to the particle's new
    /// position, du = grad(u)_i dr (Lind et al. 2012 correct the carried fields so), with the
    /// gradient over the fluid neighbours, corrected by their moment matrix
    /// M = sum r_ij (x) r_ij w / r^2 so that it is exact for a linear field on any neighbour
    /// set (a wall's neighbourhood, an interface): grad(u)_i = [sum (u_j - u_i) (x) r_ij w / r^2]
    /// M^-1. Where M is singular or its inverse is out of bounds (a diagonal of (M / n0)^-1
    /// outside (0, 4 d), twice a half neighbourhood's), the MPS gradient
    /// (d / n0) sum (u_j - u_i) (x) r_ij w / r^2 is taken.
    #[inline(always)]
    pub fn velocity_change<const D: usize>(
        &self,
        i: usize,
        dr: &Vector<D>,
        pos: &[Vector<D>],
        vel: &[Vector<D>],
        kind: &[Kind],
        list: &NeighborList,
    ) -> Vector<D> {
        if dr.norm_squared() == 0.0 {
            return Vector::<D>::zeros();
        }
        let mut g = Matrix::<D>::zeros();
        let mut m = Matrix::<D>::zeros();
        let ui = vel[i];
        list.for_each_within(i, pos, self.re, |j, rij, r2, w| {
            if kind[j] == Kind::Fluid {
                g += (vel[j] - ui) * rij.transpose() * (w / r2);
                m += rij * rij.transpose() * (w / r2);
            }
        });
        let d = D as f64;
        let inv = (m / self.n0)
            .try_inverse()
            .filter(|c| (0..D).all(|k| c[(k, k)] > 0.0 && c[(k, k)] < 4.0 * d))
            .unwrap_or_else(|| Matrix::<D>::identity() * d);
        g * (inv * dr) / self.n0
    }
}

/// How a shifted particle's velocity follows its shift (`shifting.velocity`).
pub use crate::config::ShiftVelocity;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{Lattice, LatticeConstants};
    use crate::neighbor::list_of_all as list_of;

    /// d_p = 1 mm, the shifting (A = 0.2) of the hex lattice at r_e = 2.1 d_p, and a hex
    /// patch [-0.01, 0.01]^2 of it.
    fn hex_patch() -> (f64, Shifting, Vec<Vector<2>>) {
        let dp = 0.001;
        let re = 2.1 * dp;
        let n0 = LatticeConstants::compute::<2>(Lattice::Hex, dp, re).n0;
        let sh = Shifting {
            coefficient: 0.2,
            dp,
            re,
            n0,
            velocity: ShiftVelocity::Taylor,
        };
        let pos = Lattice::Hex.sites_in_box::<2>(dp, &[0.0, 0.0], &[-0.01, -0.01], &[0.01, 0.01]);
        (dp, sh, pos)
    }

    #[test]
    fn shifting_leaves_a_lattice_alone_spreads_a_cluster_and_keeps_interfaces() {
        let (dp, sh, mut pos) = hex_patch();
        let n = pos.len();
        let kind = vec![Kind::Fluid; n];
        let surface = vec![false; n];
        let inner = |x: &Vector<2>| x.norm() < 0.005;
        // A perfect lattice of one fluid: no shift.
        let one = vec![0i32; n];
        let list = list_of(&pos, sh.re);
        for i in (0..n).filter(|&i| inner(&pos[i])) {
            let dr = sh.shift(i, &pos, &kind, &one, &surface, &list);
            assert!(dr.norm() < 1e-12 * dp, "shift {dr:?} on the lattice");
        }
        // A particle pushed 0.3 d_p towards its right neighbour moves back, away from it.
        let c = (0..n)
            .min_by(|&a, &b| pos[a].norm().total_cmp(&pos[b].norm()))
            .unwrap();
        pos[c][0] += 0.3 * dp;
        let list = list_of(&pos, sh.re);
        let dr = sh.shift(c, &pos, &kind, &one, &surface, &list);
        assert!(dr[0] < -0.01 * dp, "shift {dr:?} of the displaced particle");
        // Two fluids meeting above the displaced particle's row: it moves along the interface
        // (normal to it only by the tilt of its displaced colour normal).
        let two: Vec<i32> = pos.iter().map(|x| (x[1] > 0.5 * dp) as i32).collect();
        let dr = sh.shift(c, &pos, &kind, &two, &surface, &list);
        assert!(
            dr[1].abs() < 0.05 * dr[0].abs() && dr[0] < 0.0,
            "shift {dr:?} at the interface"
        );
        // A free-surface particle is not shifted.
        let mut surf = surface.clone();
        surf[c] = true;
        let dr = sh.shift(c, &pos, &kind, &one, &surf, &list);
        assert_eq!(dr, Vector::<2>::zeros());
    }

    #[test]
    fn the_taylor_velocity_follows_a_linear_field_exactly_inside_and_at_a_wall() {
        let (dp, sh, mut pos) = hex_patch();
        // Stir the lattice so that no symmetry helps.
        for (k, x) in pos.iter_mut().enumerate() {
            let a = k as f64 * 2.399;
            *x += Vector::<2>::new(a.cos(), a.sin()) * (0.1 * dp);
        }
        let n = pos.len();
        // The particles below y = -0.004 are walls: the fluid neighbourhood is cut there.
        let kind: Vec<Kind> = pos
            .iter()
            .map(|x| {
                if x[1] < -0.004 {
                    Kind::Wall
                } else {
                    Kind::Fluid
                }
            })
            .collect();
        let g = Matrix::<2>::new(3.0, -1.5, 0.5, 2.0);
        let u0 = Vector::<2>::new(0.2, -0.1);
        let vel: Vec<Vector<2>> = pos.iter().map(|x| u0 + g * x).collect();
        let list = list_of(&pos, sh.re);
        let dr = Vector::<2>::new(0.03 * dp, -0.02 * dp);
        let mut checked = 0;
        for i in (0..n).filter(|&i| kind[i] == Kind::Fluid && pos[i].norm() < 0.006) {
            let du = sh.velocity_change(i, &dr, &pos, &vel, &kind, &list);
            let exact = g * dr;
            assert!(
                (du - exact).norm() < 1e-9 * exact.norm(),
                "du {du:?} against {exact:?} at {:?}",
                pos[i]
            );
            checked += 1;
        }
        assert!(checked > 50, "{checked} particles checked");
        // No shift, no change; and the carried rule is the caller's (no change either).
        let du = sh.velocity_change(0, &Vector::<2>::zeros(), &pos, &vel, &kind, &list);
        assert_eq!(du, Vector::<2>::zeros());
    }
}
