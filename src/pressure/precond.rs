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

    /// z = M^-1 r over the rows of `a` (ghost columns are not read).
    pub fn apply(self, a: &CsrMatrix, r: &[f64], z: &mut [f64]) {
        match self {
            Preconditioner::Jacobi => {
                z.par_iter_mut()
                    .zip(r.par_iter())
                    .zip(a.diag.par_iter())
                    .for_each(|((z, r), d)| *z = r / d);
            }
            Preconditioner::Ssor => {
                z.par_chunks_mut(SSOR_BLOCK)
                    .enumerate()
                    .for_each(|(b, zb)| ssor_block(a, r, zb, b * SSOR_BLOCK));
            }
        }
    }
}

/// (D + U)^-1 D (D + L)^-1 r on the rows lo..lo + z.len(), in-block couplings only.
fn ssor_block(a: &CsrMatrix, r: &[f64], z: &mut [f64], lo: usize) {
    let hi = lo + z.len();
    for k in 0..z.len() {
        let i = lo + k;
        let mut s = r[i];
        for e in a.row_ptr[i]..a.row_ptr[i + 1] {
            let c = a.cols[e] as usize;
            if c >= lo && c < i {
                s -= a.vals[e] * z[c - lo];
            }
        }
        z[k] = s / a.diag[i];
    }
    for k in (0..z.len()).rev() {
        let i = lo + k;
        let mut s = z[k] * a.diag[i];
        for e in a.row_ptr[i]..a.row_ptr[i + 1] {
            let c = a.cols[e] as usize;
            if c > i && c < hi {
                s -= a.vals[e] * z[c - lo];
            }
        }
        z[k] = s / a.diag[i];
    }
}
