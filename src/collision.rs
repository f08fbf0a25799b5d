//! Collision model for too-close pairs (Koshizuka's model as in MPS codes, with an overlap
//! push). It acts on fluid particles after the prediction and before the pressure solve, and
//! is pairwise and momentum-conserving between fluid particles (masses rho V_p); a fixed wall
//! or dummy particle takes no share.
//!
//! - A pair closer than `distance * d_p` that approaches exchanges its normal relative
//!   velocity with restitution e.
//! - A pair closer than `overlap * d_p`, approaching or not, is moved apart to that distance,
//!   shared by mass, without a change of velocity:
//!
//!     dx_i = - sum_j rho_j / (rho_i + rho_j) (d_o - r_ij) e_ij,  e_ij = (r_j - r_i) / r_ij,
//!
//!   (share 1 against a wall or dummy), between liquid particles and walls only: a gas
//!   particle moves fast inside its bubble, and moving it without its velocity disturbs the
//!   liquid's number density next to it (a 2D bubble blew up with gas pushed).
//!
//! The exchange alone leaves a pair that has come too close but no longer approaches as it
//! is: two free-surface particles (both p = 0, so no pressure force between them) creep
//! together and stay overlapped until the number density's 1/r weight kicks them out of the
//! fluid (docs/validation/README.md). The push is the position form of the dynamic stabilisation of
//! Tsuruta, Khayyer & Gotoh (2013, Comput. Fluids 82:158), which separates such pairs by a
//! velocity; as a velocity (to 0.8 d_p in one step) it threw particles out of the
//! hydrostatic tank.

use crate::forces::ParticleView;
use crate::particles::Kind;
use crate::Vector;

#[derive(Debug, Clone, Copy)]
pub struct Collision {
    /// Collision distance [m].
    pub distance: f64,
    pub restitution: f64,
    /// Overlap distance [m]; 0 turns the push off.
    pub overlap: f64,
}

impl Collision {
    /// Velocity change and displacement of owned fluid particle i. `gas[f]` tells whether
    /// fluid f is a gas: gas particles take no part in the push.
    #[inline(always)]
    pub fn delta_v<const D: usize>(
        &self,
        i: usize,
        v: &ParticleView<'_, D>,
        gas: &[bool],
    ) -> (Vector<D>, Vector<D>) {
        let (pos, vel, kind, rho, fluid, list) = (v.pos, v.vel, v.kind, v.rho, v.fluid, v.list);
        let is_gas = |k: usize| kind[k] == Kind::Fluid && gas[fluid[k] as usize];
        let dc = self.distance;
        let d2 = dc * dc;
        let pi = pos[i];
        let ui = vel[i];
        let mut dv = Vector::<D>::zeros();
        let mut dx = Vector::<D>::zeros();
        let overlap = if is_gas(i) { 0.0 } else { self.overlap };
        for &j in list.of(i) {
            let j = j as usize;
            let rij = pos[j] - pi;
            let r2 = rij.norm_squared();
            if r2 >= d2 || r2 == 0.0 {
                continue;
            }
            let r = r2.sqrt();
            let nrm = rij / r;
            let rel = (vel[j] - ui).dot(&nrm);
            let share = if kind[j] == Kind::Fluid {
                rho[j] / (rho[i] + rho[j])
            } else {
                1.0
            };
            if rel < 0.0 {
                dv += nrm * ((1.0 + self.restitution) * share * rel);
            }
            if r < overlap && !is_gas(j) {
                dx -= nrm * (share * (overlap - r));
            }
        }
        (dv, dx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::NeighborList;

    /// Particle 0 at rest at the origin, particle 1 at (gap, 0) moving at (rel, 0); d_p = 1.
    fn pair(overlap: f64, gap: f64, rel: f64, rho1: f64) -> [(Vector<2>, Vector<2>); 2] {
        let pos = vec![Vector::<2>::new(0.0, 0.0), Vector::<2>::new(gap, 0.0)];
        let vel = vec![Vector::<2>::new(0.0, 0.0), Vector::<2>::new(rel, 0.0)];
        let kind = vec![Kind::Fluid, Kind::Fluid];
        let rho = vec![1000.0, rho1];
        let (fluid, gas) = (vec![0, 0], vec![false]);
        let list = NeighborList::from_rows(&[vec![1], vec![0]], 2.0);
        let col = Collision {
            distance: 0.8,
            restitution: 0.2,
            overlap,
        };
        let view = ParticleView {
            pos: &pos,
            vel: &vel,
            kind: &kind,
            fluid: &fluid,
            rho: &rho,
            mu: &[],
            fluid_density: &[],
            list: &list,
            n_owned: 2,
        };
        [0, 1].map(|i| col.delta_v(i, &view, &gas))
    }

    #[test]
    fn an_approaching_pair_exchanges_momentum_with_restitution() {
        let [(v0, x0), (v1, x1)] = pair(0.5, 0.7, -2.0, 3000.0);
        // Relative speed -2 becomes +0.4; momentum 1000 v0 + 3000 (v1 - 2) conserved.
        assert!(((-2.0 + v1.x - v0.x) - 0.4).abs() < 1e-12);
        assert!((1000.0 * v0.x + 3000.0 * v1.x).abs() < 1e-9);
        assert_eq!(
            x0.norm() + x1.norm(),
            0.0,
            "no push above the overlap distance"
        );
        // Separating pairs are left alone.
        let [(s0, _), (s1, _)] = pair(0.5, 0.7, 2.0, 3000.0);
        assert_eq!(s0.norm() + s1.norm(), 0.0);
    }

    #[test]
    fn a_resting_overlapped_pair_is_pushed_apart_by_mass_and_only_with_the_push_on() {
        let [(v0, x0), (v1, x1)] = pair(0.0, 0.3, 0.0, 1000.0);
        assert_eq!(v0.norm() + v1.norm() + x0.norm() + x1.norm(), 0.0);
        let [(v0, x0), (v1, x1)] = pair(0.5, 0.3, 0.0, 3000.0);
        assert_eq!(v0.norm() + v1.norm(), 0.0, "the push changes no velocity");
        // The pair ends at 0.5, the heavier particle moving a quarter of the way.
        assert!(((0.3 + x1.x - x0.x) - 0.5).abs() < 1e-12);
        assert!((1000.0 * x0.x + 3000.0 * x1.x).abs() < 1e-12);
        assert!(x0.x < 0.0 && x1.x > 0.0);
    }
}
