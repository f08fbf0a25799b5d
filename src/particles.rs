//! Particle storage: structure of arrays, owned particles first and ghosts after, each
//! with a global u64 id. Kernels loop over owned particles and read neighbours by one index.

use crate::Vector;

/// What a particle is. Stored as u8 in snapshots (0 fluid, 1 wall, 2 dummy).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Moves with the flow.
    Fluid = 0,
    /// Fixed wall particle whose pressure is solved.
    Wall = 1,
    /// Fixed dummy particle behind the wall: number density only, pressure extrapolated.
    Dummy = 2,
}

#[derive(Debug, Clone, Default)]
pub struct Particles<const D: usize> {
    pub pos: Vec<Vector<D>>,
    pub vel: Vec<Vector<D>>,
    pub pressure: Vec<f64>,
    /// Index into the case's fluid list; -1 for wall and dummy particles.
    pub fluid: Vec<i32>,
    pub kind: Vec<Kind>,
    pub id: Vec<u64>,
    /// Particles [0, n_owned) are owned by this rank; the rest are ghosts.
    pub n_owned: usize,
}

impl<const D: usize> Particles<D> {
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    pub fn push(&mut self, pos: Vector<D>, kind: Kind, fluid: i32, id: u64) {
        self.pos.push(pos);
        self.vel.push(Vector::<D>::zeros());
        self.pressure.push(0.0);
        self.fluid.push(fluid);
        self.kind.push(kind);
        self.id.push(id);
        self.n_owned = self.pos.len();
    }

    pub fn count(&self, kind: Kind) -> usize {
        self.kind[..self.n_owned]
            .iter()
            .filter(|k| **k == kind)
            .count()
    }

    /// Reorders the owned particles: new index i holds old particle perm[i].
    pub fn permute(&mut self, perm: &[usize]) {
        fn apply<T: Copy>(v: &mut [T], perm: &[usize]) {
            let old: Vec<T> = perm.iter().map(|&p| v[p]).collect();
            v[..old.len()].copy_from_slice(&old);
        }
        apply(&mut self.pos, perm);
        apply(&mut self.vel, perm);
        apply(&mut self.pressure, perm);
        apply(&mut self.fluid, perm);
        apply(&mut self.kind, perm);
        apply(&mut self.id, perm);
    }

    /// Bytes held per particle by these arrays.
    pub const BYTES_PER_PARTICLE: usize = 2 * D * 8 + 8 + 4 + 1 + 8;
}
