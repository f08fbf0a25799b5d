//! Preconditioners of the pressure CG, chosen by name (`pressure.preconditioner`):
//! - `jacobi`: z = D^-1 r (the default; fused into the CG loops, and the iterates are
//!   bit-identical on any number of ranks);
//! - `ssor`: block symmetric Gauss-Seidel (SSOR with omega = 1) over blocks of
//!   `SSOR_BLOCK` consecutive rows of a rank (couplings across blocks and ranks dropped, so
//!   the blocks run in parallel and M stays symmetric positive definite):
//!   M = (D + L) D^-1 (D + U) per block. The blocks follow the rank's row order, so results
//!   depend on the number of ranks (not on the number of threads).

use rayon::prelude::*;

use super::ppe::CsrMatrix;
use crate::error::CaseError;

/// Rows per SSOR block.
pub const SSOR_BLOCK: usize = 4096;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preconditioner {
    /// z = D^-1 r.
    Jacobi,
    /// Block symmetric Gauss-Seidel.
    Ssor,
}

impl Preconditioner {
    pub fn from_name(name: &str) -> Result<Preconditioner, CaseError> {
        match name {
            "jacobi" => Ok(Preconditioner::Jacobi),
            "ssor" => Ok(Preconditioner::Ssor),
            other => Err(CaseError::Invalid {
                key: "pressure.preconditioner".into(),
                msg: format!("unknown preconditioner \"{other}\"; available: \"jacobi\", \"ssor\""),
            }),
        }
    }

    /// Prepares the preconditioner for matrix `a` (SSOR: the in-block lower and upper
    /// triangles, split once per solve so that each sweep reads only its half).
    pub fn setup(self, a: &CsrMatrix) -> Factors {
        match self {
            Preconditioner::Jacobi => Factors::default(),
            Preconditioner::Ssor => Factors {
                blocks: (0..a.nrows().div_ceil(SSOR_BLOCK))
                    .into_par_iter()
                    .map(|b| SsorBlock::new(a, b * SSOR_BLOCK))
                    .collect(),
            },
        }
    }

    /// z = M^-1 r over the rows of `a` (ghost columns are not read), with `f` from `setup`.
    pub fn apply(self, a: &CsrMatrix, f: &Factors, r: &[f64], z: &mut [f64]) {
        match self {
            Preconditioner::Jacobi => {
                z.par_iter_mut()
                    .zip(r.par_iter())
                    .zip(a.diag.par_iter())
                    .for_each(|((z, r), d)| *z = r / d);
            }
            Preconditioner::Ssor => {
                z.par_chunks_mut(SSOR_BLOCK)
                    .zip(f.blocks.par_iter())
                    .for_each(|(zb, blk)| blk.apply(&a.diag, r, zb));
            }
        }
    }
}

/// What `Preconditioner::setup` prepares.
#[derive(Debug, Clone, Default)]
pub struct Factors {
    blocks: Vec<SsorBlock>,
}

/// One SSOR block: its strictly lower and upper in-block entries, columns relative to `lo`.
#[derive(Debug, Clone, Default)]
struct SsorBlock {
    lo: usize,
    l_ptr: Vec<u32>,
    l_cols: Vec<u32>,
    l_vals: Vec<f64>,
    u_ptr: Vec<u32>,
    u_cols: Vec<u32>,
    u_vals: Vec<f64>,
}

impl SsorBlock {
    fn new(a: &CsrMatrix, lo: usize) -> SsorBlock {
        let hi = (lo + SSOR_BLOCK).min(a.nrows());
        let mut b = SsorBlock {
            lo,
            ..Default::default()
        };
        b.l_ptr.push(0);
        b.u_ptr.push(0);
        for i in lo..hi {
            for e in a.row_ptr[i]..a.row_ptr[i + 1] {
                let c = a.cols[e] as usize;
                if c >= lo && c < i {
                    b.l_cols.push((c - lo) as u32);
                    b.l_vals.push(a.vals[e]);
                } else if c > i && c < hi {
                    b.u_cols.push((c - lo) as u32);
                    b.u_vals.push(a.vals[e]);
                }
            }
            b.l_ptr.push(b.l_cols.len() as u32);
            b.u_ptr.push(b.u_cols.len() as u32);
        }
        b
    }

    /// z = (D + U)^-1 D (D + L)^-1 r on this block's rows.
    fn apply(&self, diag: &[f64], r: &[f64], z: &mut [f64]) {
        let lo = self.lo;
        for k in 0..z.len() {
            let mut s = r[lo + k];
            for e in self.l_ptr[k] as usize..self.l_ptr[k + 1] as usize {
                s -= self.l_vals[e] * z[self.l_cols[e] as usize];
            }
            z[k] = s / diag[lo + k];
        }
        for k in (0..z.len()).rev() {
            let d = diag[lo + k];
            let mut s = z[k] * d;
            for e in self.u_ptr[k] as usize..self.u_ptr[k + 1] as usize {
                s -= self.u_vals[e] * z[self.u_cols[e] as usize];
            }
            z[k] = s / d;
        }
    }
}
