//! Particle storage: structure of arrays, owned particles first and ghosts after, each
//! with a global u64 id. Kernels loop over owned particles and read neighbours by one index.

use crate::Vector;

/// `Particles::partner` of a particle without a partner.
pub const NO_PARTNER: u64 = u64::MAX;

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
    /// Global id of a dummy particle's wall partner (its pressure source); `NO_PARTNER`
    /// for every other particle.
    pub partner: Vec<u64>,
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
        self.partner.push(NO_PARTNER);
        self.n_owned = self.pos.len();
    }

    pub fn count(&self, kind: Kind) -> usize {
        self.kind[..self.n_owned]
            .iter()
            .filter(|k| **k == kind)
            .count()
    }

    /// Reorders the owned particles (no ghosts may be held): new index i holds old
    /// particle perm[i]. The arrays get fresh storage with room for `cap` particles,
    /// first written by the rayon threads (`placement`).
    pub fn permute(&mut self, perm: &[usize], cap: usize) {
        use crate::placement::gather;
        debug_assert_eq!(
            perm.len(),
            self.len(),
            "permute: the ghosts must be dropped first"
        );
        self.pos = gather(&self.pos, perm, cap);
        self.vel = gather(&self.vel, perm, cap);
        self.pressure = gather(&self.pressure, perm, cap);
        self.fluid = gather(&self.fluid, perm, cap);
        self.kind = gather(&self.kind, perm, cap);
        self.id = gather(&self.id, perm, cap);
        self.partner = gather(&self.partner, perm, cap);
    }

    /// Drops the ghosts, keeping the owned particles.
    pub fn truncate_to_owned(&mut self) {
        let n = self.n_owned;
        self.pos.truncate(n);
        self.vel.truncate(n);
        self.pressure.truncate(n);
        self.fluid.truncate(n);
        self.kind.truncate(n);
        self.id.truncate(n);
        self.partner.truncate(n);
    }

    /// Words of one packed particle record (see `pack`).
    pub const RECORD: usize = 2 * D + 5;

    /// Appends particle i's fields to `out` as `RECORD` 64-bit words (floats by their bits,
    /// so a record travels bit-exactly).
    pub fn pack(&self, i: usize, out: &mut Vec<u64>) {
        out.extend(self.pos[i].iter().map(|x| x.to_bits()));
        out.extend(self.vel[i].iter().map(|x| x.to_bits()));
        out.push(self.pressure[i].to_bits());
        out.push(self.fluid[i] as i64 as u64);
        out.push(self.kind[i] as u64);
        out.push(self.id[i]);
        out.push(self.partner[i]);
    }

    /// Appends the particles of packed records at the end (as ghosts, or as owned particles
    /// when the caller then moves `n_owned`).
    pub fn unpack_all(&mut self, words: &[u64]) {
        for r in words.chunks_exact(Self::RECORD) {
            let mut x = Vector::<D>::zeros();
            let mut v = Vector::<D>::zeros();
            for k in 0..D {
                x[k] = f64::from_bits(r[k]);
                v[k] = f64::from_bits(r[D + k]);
            }
            self.pos.push(x);
            self.vel.push(v);
            self.pressure.push(f64::from_bits(r[2 * D]));
            self.fluid.push(r[2 * D + 1] as i64 as i32);
            self.kind.push(match r[2 * D + 2] {
                0 => Kind::Fluid,
                1 => Kind::Wall,
                _ => Kind::Dummy,
            });
            self.id.push(r[2 * D + 3]);
            self.partner.push(r[2 * D + 4]);
        }
    }

    /// Appends a copy of particle i (a periodic image; the caller shifts its position).
    pub fn push_copy(&mut self, i: usize) {
        self.pos.push(self.pos[i]);
        self.vel.push(self.vel[i]);
        self.pressure.push(self.pressure[i]);
        self.fluid.push(self.fluid[i]);
        self.kind.push(self.kind[i]);
        self.id.push(self.id[i]);
        self.partner.push(self.partner[i]);
    }

    /// Keeps the owned particles where `keep(i)`, in order; ghosts must be dropped first.
    pub fn retain_owned(&mut self, keep: &[bool]) {
        fn apply<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut w = 0;
            for i in 0..keep.len() {
                if keep[i] {
                    v[w] = v[i];
                    w += 1;
                }
            }
            v.truncate(w);
        }
        apply(&mut self.pos, keep);
        apply(&mut self.vel, keep);
        apply(&mut self.pressure, keep);
        apply(&mut self.fluid, keep);
        apply(&mut self.kind, keep);
        apply(&mut self.id, keep);
        apply(&mut self.partner, keep);
        self.n_owned = self.pos.len();
    }

    /// Bytes held per particle by these arrays.
    pub const BYTES_PER_PARTICLE: usize = 2 * D * 8 + 8 + 4 + 1 + 8 + 8;
}
