//! Ghost halos and migration between z-slabs (after LAMMPS's comm_brick: "borders" builds
//! the ghosts and caches the send lists, "forward" refreshes one field over those lists,
//! "exchange" migrates the particles that left a slab).
//!
//! Ghosts are stored after the owned particles: first those from the rank below, then those
//! from the rank above, then the periodic images made on this rank (along x and y, and along
//! the vertical axis when one rank holds it all), axis by axis, each axis imaging everything
//! before it so that edges and corners are covered. A periodic vertical axis on several
//! ranks joins the first and last rank in a ring, with the positions shifted by the period.
//! Slabs are at least the halo depth thick, so ghosts only ever come from the two
//! neighbouring ranks.

use mpi::traits::Equivalence;

use crate::comm::{Comm, Reduce};
use crate::decomp::Slabs;
use crate::error::SimError;
use crate::particles::{Kind, Particles};
use crate::Vector;

/// The periodic axes of the domain.
#[derive(Debug, Clone, Default)]
pub struct Periodic {
    /// Per axis: periodic or not.
    pub axes: Vec<bool>,
    /// Domain bounds.
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
}

impl Periodic {
    pub fn none(dim: usize) -> Periodic {
        Periodic {
            axes: vec![false; dim],
            lo: vec![0.0; dim],
            hi: vec![0.0; dim],
        }
    }

    pub fn len(&self, k: usize) -> f64 {
        self.hi[k] - self.lo[k]
    }

    /// Puts a position back into [lo, hi) along the periodic axes (particles move less than
    /// a period per step).
    #[inline]
    pub fn wrap<const D: usize>(&self, x: &mut Vector<D>) {
        for k in 0..D {
            if self.axes[k] {
                if x[k] >= self.hi[k] {
                    x[k] -= self.len(k);
                } else if x[k] < self.lo[k] {
                    x[k] += self.len(k);
                }
            }
        }
    }

    /// A vertical ring over ranks: periodic vertical axis and more than one rank.
    pub fn ring(&self, ranks: usize) -> bool {
        ranks > 1 && self.axes.last().copied().unwrap_or(false)
    }
}

/// A ghost made on this rank as the periodic image of local particle `src`.
#[derive(Debug, Clone, Copy)]
pub struct Image {
    pub src: u32,
    pub axis: u8,
    pub shift: f64,
}

/// The cached send lists of the current ghost layer.
#[derive(Debug, Clone, Default)]
pub struct Halo {
    /// Owned particles sent to rank - 1 and rank + 1.
    pub send_lo: Vec<u32>,
    pub send_hi: Vec<u32>,
    /// Ghosts received from rank - 1 (stored first) and rank + 1.
    pub n_lo: usize,
    pub n_hi: usize,
    /// Vertical shift of the positions received from below and from above (non-zero
    /// across the ring of a periodic vertical axis).
    shift_lo: f64,
    shift_hi: f64,
    ring: bool,
    /// Local periodic images, stored after the received ghosts.
    pub images: Vec<Image>,
}

impl Halo {
    pub fn ghosts(&self) -> usize {
        self.n_lo + self.n_hi + self.images.len()
    }

    /// Index of the first image.
    fn first_image(&self, n_owned: usize) -> usize {
        n_owned + self.n_lo + self.n_hi
    }

    /// Drops the old ghosts and makes new ones: every owned particle closer to a slab face
    /// than `depth(kind)` is sent to the rank across that face, then the periodic images are
    /// made. Collective.
    pub fn build<const D: usize>(
        &mut self,
        p: &mut Particles<D>,
        slabs: &Slabs,
        periodic: &Periodic,
        comm: &Comm,
        depth: impl Fn(Kind) -> f64,
    ) {
        p.truncate_to_owned();
        self.send_lo.clear();
        self.send_hi.clear();
        self.images.clear();
        self.n_lo = 0;
        self.n_hi = 0;
        self.shift_lo = 0.0;
        self.shift_hi = 0.0;
        let size = comm.size();
        let r = comm.rank();
        self.ring = periodic.ring(size);
        let z = D - 1;
        if size > 1 {
            let (mut lo, mut hi) = slabs.bounds(r);
            if self.ring {
                if r == 0 {
                    lo = periodic.lo[z];
                    self.shift_lo = -periodic.len(z);
                }
                if r + 1 == size {
                    hi = periodic.hi[z];
                    self.shift_hi = periodic.len(z);
                }
            }
            let has_lo = r > 0 || self.ring;
            let has_hi = r + 1 < size || self.ring;
            for i in 0..p.n_owned {
                let zi = p.pos[i][z];
                let d = depth(p.kind[i]);
                if has_lo && zi < lo + d {
                    self.send_lo.push(i as u32);
                }
                if has_hi && zi >= hi - d {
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
            let (from_lo, from_hi) = comm.exchange_neighbours(&to_lo, &to_hi, None, self.ring);
            self.n_lo = from_lo.len() / w;
            self.n_hi = from_hi.len() / w;
            let first = p.len();
            p.unpack_all(&from_lo);
            p.unpack_all(&from_hi);
            if self.ring {
                for g in first..first + self.n_lo {
                    p.pos[g][z] += self.shift_lo;
                }
                for g in first + self.n_lo..p.len() {
                    p.pos[g][z] += self.shift_hi;
                }
            }
        }
        // Local images, axis by axis (the vertical one only when this rank holds it all).
        for k in 0..D {
            if !periodic.axes[k] || (k == z && size > 1) {
                continue;
            }
            let (lo, hi, len) = (periodic.lo[k], periodic.hi[k], periodic.len(k));
            let n = p.len();
            for i in 0..n {
                let d = depth(p.kind[i]);
                let x = p.pos[i][k];
                for shift in [len, -len] {
                    let near = if shift > 0.0 { x < lo + d } else { x >= hi - d };
                    if near {
                        p.push_copy(i);
                        let g = p.len() - 1;
                        p.pos[g][k] += shift;
                        self.images.push(Image {
                            src: i as u32,
                            axis: k as u8,
                            shift,
                        });
                    }
                }
            }
        }
    }

    /// Refreshes the received ghosts of a per-particle field from their owners: `get(i)`
    /// reads owned particle i, `put(g, v)` writes received ghost g (an index past the owned
    /// particles). Images are not touched: see `forward` and `images`.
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
        let (a, b) = comm.exchange_neighbours(&lo, &hi, Some((self.n_lo, self.n_hi)), self.ring);
        for (k, v) in a.into_iter().chain(b).enumerate() {
            put(n_owned + k, v);
        }
    }

    /// Refreshes the received ghosts of a field with a variable number of f64 values per
    /// particle: `count(j)` values for particle j, the same on its owner and wherever it is
    /// a ghost (a count made from fields already refreshed). `get(i, buf)` appends owned
    /// particle i's values to buf, `put(g, vals)` takes received ghost g's. One message
    /// each way, as `forward_by`; images are not touched. Collective.
    pub fn forward_var<C, G, P>(&self, comm: &Comm, n_owned: usize, count: C, get: G, mut put: P)
    where
        C: Fn(usize) -> usize,
        G: Fn(usize, &mut Vec<f64>),
        P: FnMut(usize, &[f64]),
    {
        if comm.size() == 1 {
            return;
        }
        let pack = |list: &[u32]| -> Vec<f64> {
            let mut v = Vec::with_capacity(list.len());
            for &i in list {
                let before = v.len();
                get(i as usize, &mut v);
                debug_assert_eq!(v.len() - before, count(i as usize));
            }
            v
        };
        let lo = pack(&self.send_lo);
        let hi = pack(&self.send_hi);
        let mid = n_owned + self.n_lo;
        let end = self.first_image(n_owned);
        let n_lo: usize = (n_owned..mid).map(&count).sum();
        let n_hi: usize = (mid..end).map(&count).sum();
        let (a, b) = comm.exchange_neighbours(&lo, &hi, Some((n_lo, n_hi)), self.ring);
        for (range, buf) in [(n_owned..mid, &a), (mid..end, &b)] {
            let mut off = 0;
            for g in range {
                let k = count(g);
                put(g, &buf[off..off + k]);
                off += k;
            }
        }
    }

    /// (image index, source index) of every local image, in order (a source always comes
    /// before its image).
    pub fn image_pairs(&self, n_owned: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let first = self.first_image(n_owned);
        self.images
            .iter()
            .enumerate()
            .map(move |(m, im)| (first + m, im.src as usize))
    }

    /// Refreshes every ghost entry (received and images) of a scalar field.
    pub fn forward<T: Equivalence + Copy + Default>(
        &self,
        comm: &Comm,
        n_owned: usize,
        field: &mut [T],
    ) {
        if comm.size() > 1 {
            let (owned, ghosts) = field.split_at_mut(n_owned);
            let owned: &[T] = owned;
            self.forward_by(comm, n_owned, |i| owned[i], |g, v| ghosts[g - n_owned] = v);
        }
        for (g, src) in self.image_pairs(n_owned) {
            field[g] = field[src];
        }
    }

    /// Refreshes every ghost entry of a boolean field.
    pub fn forward_bool(&self, comm: &Comm, n_owned: usize, field: &mut [bool]) {
        if comm.size() > 1 {
            let (owned, ghosts) = field.split_at_mut(n_owned);
            let owned: &[bool] = owned;
            self.forward_by(
                comm,
                n_owned,
                |i| owned[i] as u8,
                |g, v: u8| ghosts[g - n_owned] = v != 0,
            );
        }
        for (g, src) in self.image_pairs(n_owned) {
            field[g] = field[src];
        }
    }

    /// Refreshes every ghost entry of a vector field; `positions` applies the periodic
    /// shifts (of the ring and of the images).
    pub fn forward_vectors<const D: usize>(
        &self,
        comm: &Comm,
        n_owned: usize,
        field: &mut [Vector<D>],
        positions: bool,
    ) {
        if comm.size() > 1 {
            let pack = |list: &[u32]| -> Vec<f64> {
                let mut v = Vec::with_capacity(list.len() * D);
                for &i in list {
                    v.extend(field[i as usize].iter());
                }
                v
            };
            let lo = pack(&self.send_lo);
            let hi = pack(&self.send_hi);
            let (a, b) =
                comm.exchange_neighbours(&lo, &hi, Some((self.n_lo * D, self.n_hi * D)), self.ring);
            for (k, c) in a.chunks_exact(D).chain(b.chunks_exact(D)).enumerate() {
                let v = &mut field[n_owned + k];
                for d in 0..D {
                    v[d] = c[d];
                }
                if positions && self.ring {
                    v[D - 1] += if k < self.n_lo {
                        self.shift_lo
                    } else {
                        self.shift_hi
                    };
                }
            }
        }
        for (m, (g, src)) in self.image_pairs(n_owned).enumerate() {
            let mut v = field[src];
            if positions {
                let im = self.images[m];
                v[im.axis as usize] += im.shift;
            }
            field[g] = v;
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
    ring: bool,
) -> Result<Migrated, SimError> {
    p.truncate_to_owned();
    let mut m = Migrated::default();
    if comm.size() == 1 {
        return Ok(m);
    }
    let r = comm.rank();
    let size = comm.size();
    loop {
        let mut keep = vec![true; p.n_owned];
        let mut to_lo = Vec::new();
        let mut to_hi = Vec::new();
        for (i, k) in keep.iter_mut().enumerate() {
            let o = slabs.owner(p.pos[i][D - 1]);
            if o == r {
                continue;
            }
            // On a ring, the shorter way round.
            let up = if ring {
                (o + size - r) % size <= size / 2
            } else {
                o > r
            };
            if up {
                p.pack(i, &mut to_hi);
            } else {
                p.pack(i, &mut to_lo);
            }
            *k = false;
        }
        let sent = keep.iter().filter(|k| !**k).count();
        m.sent += sent;
        p.retain_owned(&keep);
        let (a, b) = comm.exchange_neighbours(&to_lo, &to_hi, None, ring);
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
            return Err(SimError::Internal(format!(
                "{misplaced} particles still outside their slab after {} migration rounds",
                m.rounds
            )));
        }
    }
}

#[cfg(test)]
mod tests;
