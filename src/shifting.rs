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

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

#[derive(Debug, Clone, Copy)]
pub struct Shifting {
    pub coefficient: f64,
    pub dp: f64,
    pub re: f64,
    pub n0: f64,
}

impl Shifting {
    /// The shift of owned fluid particle i.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::{Lattice, LatticeConstants};
    use crate::neighbor::{build_list, CellGrid};

    fn list_of(pos: &[Vector<2>], re: f64) -> NeighborList {
        let ids: Vec<u64> = (0..pos.len() as u64).collect();
        let grid = CellGrid::build(pos, &ids, re);
        let mut list = NeighborList::default();
        build_list(pos, pos.len(), re, &grid, &mut list, |_| true);
        list
    }

    #[test]
    fn shifting_leaves_a_lattice_alone_spreads_a_cluster_and_keeps_interfaces() {
        let dp = 0.001;
        let re = 2.1 * dp;
        let n0 = LatticeConstants::compute::<2>(Lattice::Hex, dp, re).n0;
        let sh = Shifting {
            coefficient: 0.2,
            dp,
            re,
            n0,
        };
        let mut pos =
            Lattice::Hex.sites_in_box::<2>(dp, &[0.0, 0.0], &[-0.01, -0.01], &[0.01, 0.01]);
        let n = pos.len();
        let kind = vec![Kind::Fluid; n];
        let surface = vec![false; n];
        let inner = |x: &Vector<2>| x.norm() < 0.005;
        // A perfect lattice of one fluid: no shift.
        let one = vec![0i32; n];
        let list = list_of(&pos, re);
        for i in (0..n).filter(|&i| inner(&pos[i])) {
            let dr = sh.shift(i, &pos, &kind, &one, &surface, &list);
            assert!(dr.norm() < 1e-12 * dp, "shift {dr:?} on the lattice");
        }
        // A particle pushed 0.3 d_p towards its right neighbour moves back, away from it.
        let c = (0..n)
            .min_by(|&a, &b| pos[a].norm().total_cmp(&pos[b].norm()))
            .unwrap();
        pos[c][0] += 0.3 * dp;
        let list = list_of(&pos, re);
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
}
