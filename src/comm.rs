//! The one module that talks to MPI. The rest of the code asks it for the rank, the job
//! size and global reductions; a process started without mpirun is an ordinary one-rank job.

use mpi::collective::SystemOperation;
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::*;

/// Global reductions used by the solver (CG dot products, statistics).
pub trait Reduce {
    /// Sum over ranks. Each rank passes its local partial, summed in a fixed order.
    fn sum(&self, v: f64) -> f64;
    fn sum_n<const N: usize>(&self, v: [f64; N]) -> [f64; N];
    fn max(&self, v: f64) -> f64;
    fn min(&self, v: f64) -> f64;
    fn sum_u64(&self, v: u64) -> u64;
}

pub struct Comm {
    _universe: Option<mpi::environment::Universe>,
    world: Option<SimpleCommunicator>,
    rank: usize,
    size: usize,
}

impl Comm {
    /// Initialises MPI (once per process) and installs a panic hook that aborts the whole
    /// job, so a panic on one rank never leaves the others waiting in a collective.
    pub fn init() -> Comm {
        match mpi::initialize() {
            Some(universe) => {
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

    fn reduce_f64s(&self, v: &[f64], op: SystemOperation) -> Vec<f64> {
        match &self.world {
            Some(w) if self.size > 1 => {
                let mut out = vec![0.0; v.len()];
                w.all_reduce_into(v, &mut out[..], op);
                out
            }
            _ => v.to_vec(),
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

    fn min(&self, v: f64) -> f64 {
        self.reduce_f64s(&[v], SystemOperation::min())[0]
    }

    fn sum_u64(&self, v: u64) -> u64 {
        match &self.world {
            Some(w) if self.size > 1 => {
                let mut out = 0u64;
                w.all_reduce_into(&v, &mut out, SystemOperation::sum());
                out
            }
            _ => v,
        }
    }
}
