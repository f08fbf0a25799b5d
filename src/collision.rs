//! Collision model for too-close pairs (Koshizuka's model as in MPS codes): a fluid particle
//! closer than `distance * d_p` to a neighbour that approaches it exchanges the normal
//! relative velocity with restitution e, momentum-conserving between fluid particles
//! (masses rho V_p) and reflecting on fixed wall particles.

use crate::neighbor::NeighborList;
use crate::particles::Kind;
use crate::Vector;

#[derive(Debug, Clone, Copy)]
pub struct Collision {
    /// Collision distance [m].
    pub distance: f64,
    pub restitution: f64,
}

impl Collision {
    /// Velocity change of owned fluid particle i.
    #[inline(always)]
    pub fn delta_v<const D: usize>(
        &self,
        i: usize,
        pos: &[Vector<D>],
        vel: &[Vector<D>],
        kind: &[Kind],
        rho: &[f64],
        list: &NeighborList,
    ) -> Vector<D> {
        let d2 = self.distance * self.distance;
        let pi = pos[i];
        let ui = vel[i];
        let mut dv = Vector::<D>::zeros();
        for &j in list.of(i) {
            let j = j as usize;
            let rij = pos[j] - pi;
            let r2 = rij.norm_squared();
            if r2 >= d2 || r2 == 0.0 {
                continue;
            }
            let nrm = rij / r2.sqrt();
            let rel = (vel[j] - ui).dot(&nrm);
            if rel >= 0.0 {
                continue;
            }
            let share = if kind[j] == Kind::Fluid {
                rho[j] / (rho[i] + rho[j])
            } else {
                1.0
            };
            dv += nrm * ((1.0 + self.restitution) * share * rel);
        }
        dv
    }
}
