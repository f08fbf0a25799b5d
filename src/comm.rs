//! The one module that talks to MPI. The rest of the code asks it for the rank, the job
//! size, global reductions, the exchange with the slab neighbours (rank - 1 below, rank + 1
//! above), an all-to-all for output, and agreement on errors. A process started without
//! mpirun is an ordinary one-rank job.

use mpi::collective::SystemOperation;
use mpi::datatype::{Partition, PartitionMut};
use mpi::point_to_point as p2p;
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::*;
use mpi::Count;

/// Global reductions used by the solver (CG dot products, statistics).
/// Displacements of consecutive blocks of `counts` items (the exclusive prefix sums).
fn displs(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |acc, &x| {
            let d = *acc;
            *acc += x;
            Some(d)
        })
        .collect()
}

pub trait Reduce {
    /// Sum over ranks. Each rank passes its local partial, summed in a fixed order.
    fn sum(&self, v: f64) -> f64;
    fn sum_n<const N: usize>(&self, v: [f64; N]) -> [f64; N];
    fn max(&self, v: f64) -> f64;
    fn max_n<const N: usize>(&self, v: [f64; N]) -> [f64; N];
    fn sum_u64(&self, v: u64) -> u64;
    /// Element-wise sums over ranks of vectors of one length on every rank.
    fn sum_f64_vec(&self, v: &[f64]) -> Vec<f64>;
    /// Exact integer sums over ranks (order-free).
    fn sum_i64_vec(&self, v: &[i64]) -> Vec<i64>;
    /// Every rank's vector (of any length), concatenated in rank order, on every rank.
    fn all_gather_i64_vec(&self, v: &[i64]) -> Vec<i64>;
}

pub struct Comm {
    _universe: Option<mpi::environment::Universe>,
    world: Option<SimpleCommunicator>,
    rank: usize,
    size: usize,
    /// Counters of this rank's traffic.
    pub counters: std::cell::Cell<CommCounters>,
}

/// Traffic of this rank since start.
#[derive(Debug, Clone, Copy, Default)]
pub struct CommCounters {
    /// Bytes sent to the slab neighbours (halo, refreshes, migration).
    pub neighbour_bytes: u64,
    pub neighbour_messages: u64,
    /// Global reductions called.
    pub reductions: u64,
    /// Seconds spent in global reductions (waiting included).
    pub reduction_seconds: f64,
}

impl Comm {
    /// Initialises MPI (once per process) and installs a panic hook that aborts the whole
    /// job, so a panic on one rank never leaves the others waiting in a collective.
    pub fn init() -> Comm {
        // Funneled: the process has rayon threads, but only this thread calls MPI.
        match mpi::initialize_with_threading(mpi::Threading::Funneled) {
            Some((universe, _)) => {
                let world = universe.world();
                let rank = world.rank() as usize;
                let size = world.size() as usize;
                if size > 1 {
                    let default = std::panic::take_hook();
                    std::panic::set_hook(Box::new(move |info| {
                        default(info);
                        // The world communicator lives for the whole program.
                        let w = SimpleCommunicator::world();
                        w.abort(101);
                    }));
                }
                Comm {
                    _universe: Some(universe),
                    world: Some(world),
                    rank,
                    size,
                    counters: Default::default(),
                }
            }
            None => Comm::serial(),
        }
    }

    /// A one-rank communicator that never touches MPI (unit tests, tools).
    pub fn serial() -> Comm {
        Comm {
            _universe: None,
            world: None,
            rank: 0,
            size: 1,
            counters: Default::default(),
        }
    }

    pub fn rank(&self) -> usize {
        self.rank
    }

    pub fn size(&self) -> usize {
        self.size
    }

    pub fn is_root(&self) -> bool {
        self.rank == 0
    }

    /// The world communicator when more than one rank runs.
    fn multi(&self) -> Option<&SimpleCommunicator> {
        match &self.world {
            Some(w) if self.size > 1 => Some(w),
            _ => None,
        }
    }

    /// The raw MPI communicator for the HDF5 and hypre seams, when MPI is initialised.
    pub fn raw(&self) -> Option<mpi::ffi::MPI_Comm> {
        self.world.as_ref().map(|w| w.as_raw())
    }

    fn count_reduction(&self, t0: std::time::Instant) {
        let mut c = self.counters.get();
        c.reductions += 1;
        c.reduction_seconds += t0.elapsed().as_secs_f64();
        self.counters.set(c);
    }

    fn reduce_f64s(&self, v: &[f64], op: SystemOperation) -> Vec<f64> {
        match self.multi() {
            Some(w) => {
                let t0 = std::time::Instant::now();
                let mut out = vec![0.0; v.len()];
                w.all_reduce_into(v, &mut out[..], op);
                self.count_reduction(t0);
                out
            }
            None => v.to_vec(),
        }
    }

    /// Element-wise sum over ranks of a vector of any length.
    pub fn sum_f64s(&self, v: &[f64]) -> Vec<f64> {
        self.reduce_f64s(v, SystemOperation::sum())
    }

    /// Element-wise maximum over ranks of a vector of any length.
    pub fn max_f64s(&self, v: &[f64]) -> Vec<f64> {
        self.reduce_f64s(v, SystemOperation::max())
    }

    /// Element-wise sum over ranks of a vector of counts (histograms).
    pub fn sum_u64s(&self, v: &[u64]) -> Vec<u64> {
        match self.multi() {
            Some(w) => {
                let t0 = std::time::Instant::now();
                let mut out = vec![0u64; v.len()];
                w.all_reduce_into(v, &mut out[..], SystemOperation::sum());
                self.count_reduction(t0);
                out
            }
            None => v.to_vec(),
        }
    }

    /// Every rank's value, in rank order, on every rank.
    pub fn all_gather_f64(&self, v: f64) -> Vec<f64> {
        match self.multi() {
            Some(w) => {
                let mut out = vec![0.0; self.size];
                w.all_gather_into(&v, &mut out[..]);
                out
            }
            None => vec![v],
        }
    }

    /// Every rank's value, in rank order, on every rank.
    pub fn all_gather_u64(&self, v: u64) -> Vec<u64> {
        match self.multi() {
            Some(w) => {
                let mut out = vec![0u64; self.size];
                w.all_gather_into(&v, &mut out[..]);
                out
            }
            None => vec![v],
        }
    }

    pub fn barrier(&self) {
        if let Some(w) = self.multi() {
            w.barrier();
        }
    }

    /// Agreement on failure: every rank passes its own error message, if any; all ranks get
    /// the lowest failing rank and its message (None when no rank failed). Collective.
    pub fn first_failure(&self, local: Option<String>) -> Option<(usize, String)> {
        let Some(w) = self.multi() else {
            return local.map(|m| (0, m));
        };
        let mine = if local.is_some() {
            self.rank as u64
        } else {
            u64::MAX
        };
        let mut first = 0u64;
        w.all_reduce_into(&mine, &mut first, SystemOperation::min());
        if first == u64::MAX {
            return None;
        }
        // The failing rank's message, length first.
        let root = w.process_at_rank(first as i32);
        let mut bytes = if first as usize == self.rank {
            local.unwrap_or_default().into_bytes()
        } else {
            Vec::new()
        };
        let mut len = bytes.len() as u64;
        root.broadcast_into(&mut len);
        bytes.resize(len as usize, 0);
        root.broadcast_into(&mut bytes[..]);
        Some((first as usize, String::from_utf8_lossy(&bytes).into_owned()))
    }

    /// Sends `to_lo` to rank - 1 and `to_hi` to rank + 1 and returns (what rank - 1 sent
    /// up, what rank + 1 sent down). Past the ends nothing travels, unless `ring` (a
    /// periodic vertical axis): then rank 0 and the last rank are neighbours. With `counts`
    /// the receive sizes are known (a refresh over cached send lists) and only data travels.
    pub fn exchange_neighbours<T>(
        &self,
        to_lo: &[T],
        to_hi: &[T],
        counts: Option<(usize, usize)>,
        ring: bool,
    ) -> (Vec<T>, Vec<T>)
    where
        T: Equivalence + Copy + Default,
    {
        let Some(w) = self.multi() else {
            return (Vec::new(), Vec::new());
        };
        let (n_lo, n_hi) = match counts {
            Some(c) => c,
            None => {
                let lo = self.shift(w, &[to_hi.len() as u64], 1, true, ring);
                let hi = self.shift(w, &[to_lo.len() as u64], 1, false, ring);
                (
                    lo.first().copied().unwrap_or(0) as usize,
                    hi.first().copied().unwrap_or(0) as usize,
                )
            }
        };
        let from_lo = self.shift(w, to_hi, n_lo, true, ring);
        let from_hi = self.shift(w, to_lo, n_hi, false, ring);
        let (has_lo, has_hi) = self.neighbours(ring);
        let mut c = self.counters.get();
        if has_lo {
            c.neighbour_bytes += std::mem::size_of_val(to_lo) as u64;
            c.neighbour_messages += 1;
        }
        if has_hi {
            c.neighbour_bytes += std::mem::size_of_val(to_hi) as u64;
            c.neighbour_messages += 1;
        }
        self.counters.set(c);
        (from_lo, from_hi)
    }

    /// Whether this rank has a neighbour below and above.
    fn neighbours(&self, ring: bool) -> (bool, bool) {
        (self.rank > 0 || ring, self.rank + 1 < self.size || ring)
    }

    /// One direction of the neighbour exchange: `up` sends `send` to rank + 1 and receives
    /// `n` items from rank - 1; otherwise down (to rank - 1, from rank + 1).
    fn shift<T: Equivalence + Copy + Default>(
        &self,
        w: &SimpleCommunicator,
        send: &[T],
        n: usize,
        up: bool,
        ring: bool,
    ) -> Vec<T> {
        let (has_lo, has_hi) = self.neighbours(ring);
        let size = self.size as i32;
        let lo = (self.rank as i32 + size - 1) % size;
        let hi = (self.rank as i32 + 1) % size;
        let (has_dest, dest, has_src, src) = if up {
            (has_hi, hi, has_lo, lo)
        } else {
            (has_lo, lo, has_hi, hi)
        };
        let mut buf = vec![T::default(); if has_src { n } else { 0 }];
        match (has_dest, has_src) {
            (true, true) => {
                let d = w.process_at_rank(dest);
                let s = w.process_at_rank(src);
                p2p::send_receive_into(send, &d, &mut buf[..], &s);
            }
            (true, false) => w.process_at_rank(dest).send(send),
            (false, true) => {
                w.process_at_rank(src).receive_into(&mut buf[..]);
            }
            (false, false) => {}
        }
        buf
    }

    /// All-to-all with variable counts: `send` holds the items for rank 0, then rank 1, ...
    /// (`counts[r]` of them); returns what every rank sent here, in rank order.
    pub fn all_to_all_v<T>(&self, send: &[T], counts: &[usize]) -> Vec<T>
    where
        T: Equivalence + Copy + Default,
    {
        self.all_to_all_v_counted(send, counts).0
    }

    /// `all_to_all_v`, and how many items came from each rank.
    pub fn all_to_all_v_counted<T>(&self, send: &[T], counts: &[usize]) -> (Vec<T>, Vec<usize>)
    where
        T: Equivalence + Copy + Default,
    {
        let Some(w) = self.multi() else {
            return (send.to_vec(), counts.to_vec());
        };
        let sc: Vec<Count> = counts.iter().map(|&c| c as Count).collect();
        let mut rc: Vec<Count> = vec![0; self.size];
        w.all_to_all_into(&sc[..], &mut rc[..]);
        let sd = displs(&sc);
        let rd = displs(&rc);
        let total: usize = rc.iter().map(|&c| c as usize).sum();
        let mut out = vec![T::default(); total];
        {
            let sp = Partition::new(send, &sc[..], &sd[..]);
            let mut rp = PartitionMut::new(&mut out[..], &rc[..], &rd[..]);
            w.all_to_all_varcount_into(&sp, &mut rp);
        }
        (out, rc.iter().map(|&c| c as usize).collect())
    }

    /// Sum over ranks of an exclusive prefix: the sum of `v` over the ranks below this one.
    pub fn exclusive_prefix_u64(&self, v: u64) -> u64 {
        match self.multi() {
            Some(w) => {
                let mut all = vec![0u64; self.size];
                w.all_gather_into(&v, &mut all[..]);
                all[..self.rank].iter().sum()
            }
            None => 0,
        }
    }
}

impl Reduce for Comm {
    fn sum(&self, v: f64) -> f64 {
        self.reduce_f64s(&[v], SystemOperation::sum())[0]
    }

    fn sum_n<const N: usize>(&self, v: [f64; N]) -> [f64; N] {
        let r = self.reduce_f64s(&v, SystemOperation::sum());
        let mut out = [0.0; N];
        out.copy_from_slice(&r);
        out
    }

    fn max(&self, v: f64) -> f64 {
        self.reduce_f64s(&[v], SystemOperation::max())[0]
    }

    fn max_n<const N: usize>(&self, v: [f64; N]) -> [f64; N] {
        let r = self.reduce_f64s(&v, SystemOperation::max());
        let mut out = [0.0; N];
        out.copy_from_slice(&r);
        out
    }

    fn sum_u64(&self, v: u64) -> u64 {
        self.sum_u64s(&[v])[0]
    }

    fn sum_f64_vec(&self, v: &[f64]) -> Vec<f64> {
        self.sum_f64s(v)
    }

    fn sum_i64_vec(&self, v: &[i64]) -> Vec<i64> {
        match self.multi() {
            Some(w) => {
                let t0 = std::time::Instant::now();
                let mut out = vec![0i64; v.len()];
                w.all_reduce_into(v, &mut out[..], SystemOperation::sum());
                self.count_reduction(t0);
                out
            }
            None => v.to_vec(),
        }
    }

    fn all_gather_i64_vec(&self, v: &[i64]) -> Vec<i64> {
        match self.multi() {
            Some(w) => {
                let t0 = std::time::Instant::now();
                let mut counts: Vec<Count> = vec![0; self.size];
                w.all_gather_into(&(v.len() as Count), &mut counts[..]);
                let displs = displs(&counts);
                let total: usize = counts.iter().map(|&c| c as usize).sum();
                let mut out = vec![0i64; total];
                {
                    let mut part = PartitionMut::new(&mut out[..], &counts[..], &displs[..]);
                    w.all_gather_varcount_into(v, &mut part);
                }
                self.count_reduction(t0);
                out
            }
            None => v.to_vec(),
        }
    }
}
