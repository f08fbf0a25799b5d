//! Ghost halos and migration between z-slabs (after LAMMPS's comm_brick: "borders" builds
//! the ghosts and caches the send lists, "forward" refreshes one field over those lists,
//! "exchange" migrates the particles that left a slab).
//!
//! Ghosts from the rank below are stored right after the owned particles, then those from
//! the rank above. Slabs are at least the halo depth thick, so ghosts only ever come from
//! the two neighbouring ranks.

use mpi::traits::Equivalence;

use crate::comm::{Comm, Reduce};
use crate::decomp::Slabs;
use crate::error::SimError;
use crate::particles::{Kind, Particles};
use crate::Vector;

/// The cached send lists of the current ghost layer.
#[derive(Debug, Clone, Default)]
pub struct Halo {
    /// Owned particles sent to rank - 1 and rank + 1.
    pub send_lo: Vec<u32>,
    pub send_hi: Vec<u32>,
    /// Ghosts received from rank - 1 (stored first) and rank + 1.
    pub n_lo: usize,
    pub n_hi: usize,
}

impl Halo {
    pub fn ghosts(&self) -> usize {
        self.n_lo + self.n_hi
    }

    /// Drops the old ghosts and receives new ones: every owned particle closer to a slab
    /// face than `depth(kind)` is sent to the rank across that face. Collective.
    pub fn build<const D: usize>(
        &mut self,
        p: &mut Particles<D>,
        slabs: &Slabs,
        comm: &Comm,
        depth: impl Fn(Kind) -> f64,
    ) {
        p.truncate_to_owned();
        self.send_lo.clear();
        self.send_hi.clear();
        self.n_lo = 0;
        self.n_hi = 0;
        if comm.size() == 1 {
            return;
        }
        let r = comm.rank();
        let (lo, hi) = slabs.bounds(r);
        for i in 0..p.n_owned {
            let z = p.pos[i][D - 1];
            let d = depth(p.kind[i]);
            if r > 0 && z < lo + d {
                self.send_lo.push(i as u32);
            }
            if r + 1 < comm.size() && z >= hi - d {
                self.send_hi.push(i as u32);
            }
        }
        let w = Particles::<D>::RECORD;
        let mut to_lo = Vec::with_capacity(self.send_lo.len() * w);
        for &i in &self.send_lo {
            p.pack(i as usize, &mut to_lo);
        }
        let mut to_hi = Vec::with_capacity(self.send_hi.len() * w);
        for &i in &self.send_hi {
            p.pack(i as usize, &mut to_hi);
        }
        let (from_lo, from_hi) = comm.exchange_neighbours(&to_lo, &to_hi, None);
        self.n_lo = from_lo.len() / w;
        self.n_hi = from_hi.len() / w;
        p.unpack_all(&from_lo);
        p.unpack_all(&from_hi);
    }

    /// Refreshes the ghost entries of a per-particle field from the owners: `get(i)` reads
    /// owned particle i, `put(g, v)` writes ghost g (an index past the owned particles).
    pub fn forward_by<T, G, P>(&self, comm: &Comm, n_owned: usize, get: G, mut put: P)
    where
        T: Equivalence + Copy + Default,
        G: Fn(usize) -> T,
        P: FnMut(usize, T),
    {
        if comm.size() == 1 {
            return;
        }
        let lo: Vec<T> = self.send_lo.iter().map(|&i| get(i as usize)).collect();
        let hi: Vec<T> = self.send_hi.iter().map(|&i| get(i as usize)).collect();
        let (a, b) = comm.exchange_neighbours(&lo, &hi, Some((self.n_lo, self.n_hi)));
        for (k, v) in a.into_iter().chain(b).enumerate() {
            put(n_owned + k, v);
        }
    }

    /// Refreshes the ghost entries of a scalar field.
    pub fn forward<T: Equivalence + Copy + Default>(
        &self,
        comm: &Comm,
        n_owned: usize,
        field: &mut [T],
    ) {
        if comm.size() == 1 {
            return;
        }
        let (owned, ghosts) = field.split_at_mut(n_owned);
        let owned: &[T] = owned;
        self.forward_by(comm, n_owned, |i| owned[i], |g, v| ghosts[g - n_owned] = v);
    }

    /// Refreshes the ghost entries of a vector field.
    pub fn forward_vectors<const D: usize>(
        &self,
        comm: &Comm,
        n_owned: usize,
        field: &mut [Vector<D>],
    ) {
        if comm.size() == 1 {
            return;
        }
        let pack = |list: &[u32]| -> Vec<f64> {
            list.iter()
                .flat_map(|&i| field[i as usize].iter().copied().collect::<Vec<_>>())
                .collect()
        };
        let lo = pack(&self.send_lo);
        let hi = pack(&self.send_hi);
        let (a, b) = comm.exchange_neighbours(&lo, &hi, Some((self.n_lo * D, self.n_hi * D)));
        for (k, c) in a.chunks_exact(D).chain(b.chunks_exact(D)).enumerate() {
            let v = &mut field[n_owned + k];
            for d in 0..D {
                v[d] = c[d];
            }
        }
    }
}

/// What one migration did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Migrated {
    /// Particles this rank sent away.
    pub sent: usize,
    /// Exchange rounds (more than one only when particles cross several slabs, after a
    /// rebalance).
    pub rounds: usize,
}

/// Sends every owned particle outside this rank's slab towards its owner, relaying through
/// the neighbours until all are home, then checks the global particle count. Ghosts are
/// dropped. Collective.
pub fn migrate<const D: usize>(
    p: &mut Particles<D>,
    slabs: &Slabs,
    comm: &Comm,
    expected_total: u64,
) -> Result<Migrated, SimError> {
    p.truncate_to_owned();
    let mut m = Migrated::default();
    if comm.size() == 1 {
        return Ok(m);
    }
    let r = comm.rank();
    loop {
        let mut keep = vec![true; p.n_owned];
        let mut to_lo = Vec::new();
        let mut to_hi = Vec::new();
        for (i, k) in keep.iter_mut().enumerate() {
            let o = slabs.owner(p.pos[i][D - 1]);
            if o < r {
                p.pack(i, &mut to_lo);
                *k = false;
            } else if o > r {
                p.pack(i, &mut to_hi);
                *k = false;
            }
        }
        let sent = keep.iter().filter(|k| !**k).count();
        m.sent += sent;
        p.retain_owned(&keep);
        let (a, b) = comm.exchange_neighbours(&to_lo, &to_hi, None);
        p.unpack_all(&a);
        p.unpack_all(&b);
        p.n_owned = p.pos.len();
        m.rounds += 1;
        let misplaced = (0..p.n_owned)
            .filter(|&i| slabs.owner(p.pos[i][D - 1]) != r)
            .count();
        let [misplaced, total] = comm.sum_n([misplaced as f64, p.n_owned as f64]);
        if total as u64 != expected_total {
            return Err(SimError::ParticleCount {
                expected: expected_total,
                found: total as u64,
            });
        }
        if misplaced == 0.0 {
            return Ok(m);
        }
        if m.rounds > comm.size() {
            return Err(SimError::ParticleCount {
                expected: expected_total,
                found: total as u64,
            });
        }
    }
}
