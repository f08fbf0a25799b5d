//! Gas smoothing (`[gas_smoothing] model = "xsph"`): after the correction, each gas particle's
//! velocity moves toward the weighted mean velocity of its fluid neighbours (gas and liquid)
//! by the share eps of the difference,
//!
//!   u_i <- u_i + eps sum_j w_ij (u_j - u_i) / sum_j w_ij,
//!
//! with w the MPS weight over the fluid neighbours within r_e (walls and dummies left out),
//! and eps = `gas_smoothing.coefficient`, or with `gas_smoothing.dt` set eps min(dt /
//! gas_smoothing.dt, 1) at step dt: the gas then relaxes at the rate eps / gas_smoothing.dt per
//! unit of time whatever the step (with it the seed case's rise stays near the same at 4, 3
//! and 2 mm, and with a share per step it does not: docs/notes/2026-12-25-gas-smoothing-rate.md).
//! The XSPH correction of Monaghan (1989) moves a particle with such a mean; here the gas's
//! velocity itself is relaxed, the liquids are untouched. At a 1:1000 density ratio the
//! pressure gradient accelerates single gas particles on a bubble's rim to several times the
//! bubble's speed (docs/notes/2026-12-25-gas-and-the-step.md); the smoothing damps that
//! scatter, which sets the time step's acceleration limit, at the cost of a dissipation in the
//! gas: with the MPS Laplacian, sum_j w_ij (u_j - u_i) / sum_j w_ij = (lambda / 2d) lap(u)_i,
//! so the smoothing is a kinematic viscosity eps lambda / (2 d dt) of the gas (d the
//! dimension; about 1.3e-3 m^2/s in the seed case at 4 mm, 90 times air's). It vanishes as
//! d_p^2 / dt with the spacing. It does not conserve the gas's momentum (a thousandth of the
//! liquid's in the seed cases). A uniform velocity field is left as it is.

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

#[derive(Debug, Clone, Copy)]
pub struct GasSmoothing {
    /// eps: the share of the difference taken per step, in (0, 1] (`GasSmoothingCfg::
    /// coefficient_at` of the step's dt).
    pub coefficient: f64,
    pub re: f64,
}

impl GasSmoothing {
    /// The velocity change of owned gas particle i: eps (mean_j u_j - u_i) over its fluid
    /// neighbours, zero without one.
    #[inline(always)]
    pub fn change<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        vel: &[Vector<D>],
        kind: &[Kind],
        list: &NeighborList,
    ) -> Vector<D> {
        let ui = vel[i];
        let mut sum = Vector::<D>::zeros();
        let mut weight = 0.0;
        list.for_each_within(i, pos, self.re, |j, _, _, w| {
            if kind[j] == Kind::Fluid {
                sum += (vel[j] - ui) * w;
                weight += w;
            }
        });
        if weight > 0.0 {
            sum * (self.coefficient / weight)
        } else {
            Vector::<D>::zeros()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::{build_list, CellGrid};

    /// A 2D square patch of particles 1 apart, all fluid, with velocity `u(x)`; the change
    /// of each.
    fn changes(eps: f64, u: impl Fn(&Vector<2>) -> Vector<2>) -> (Vec<Vector<2>>, Vec<Vector<2>>) {
        let mut pos = Vec::new();
        for a in 0..7 {
            for b in 0..7 {
                pos.push(Vector::<2>::new(a as f64, b as f64));
            }
        }
        let vel: Vec<Vector<2>> = pos.iter().map(&u).collect();
        let kind = vec![Kind::Fluid; pos.len()];
        let re = 2.1;
        let ids: Vec<u64> = (0..pos.len() as u64).collect();
        let grid = CellGrid::build(&pos, &ids, re);
        let mut list = NeighborList::default();
        build_list(&pos, pos.len(), re, &grid, &mut list, |_| true);
        let s = GasSmoothing {
            coefficient: eps,
            re,
        };
        let du = (0..pos.len())
            .map(|i| s.change(i, &pos, &vel, &kind, &list))
            .collect();
        (vel, du)
    }

    #[test]
    fn a_uniform_flow_is_left_as_it_is() {
        let (_, du) = changes(0.3, |_| Vector::<2>::new(0.7, -1.2));
        assert!(du.iter().all(|d| d.norm() < 1e-14), "{du:?}");
    }

    #[test]
    fn a_lone_fast_particle_moves_eps_of_the_way_to_its_neighbours() {
        // The centre particle (3, 3) at (2, 0), the rest at rest: its change is -eps u_i, and
        // a neighbour's is eps times its weighted share of the centre's velocity.
        let centre = Vector::<2>::new(3.0, 3.0);
        let fast = Vector::<2>::new(2.0, 0.0);
        let (_, du) = changes(0.1, |x| {
            if *x == centre {
                fast
            } else {
                Vector::<2>::zeros()
            }
        });
        let c = 3 * 7 + 3;
        assert!((du[c] - fast * -0.1).norm() < 1e-14, "{:?}", du[c]);
        let right = 4 * 7 + 3;
        assert!(
            du[right][0] > 0.0 && du[right][0] < 0.1 * 2.0,
            "{:?}",
            du[right]
        );
        assert!(du[right][1].abs() < 1e-14);
        // Beyond r_e of the centre nothing moves.
        assert_eq!(du[0], Vector::<2>::zeros());
    }
}
