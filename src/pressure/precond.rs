//! Preconditioners of the pressure CG. Jacobi (diagonal) for now; a stronger one (block
//! incomplete Cholesky per rank, SSOR) stands beside it later, chosen by name.

use crate::error::CaseError;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preconditioner {
    /// z = D^-1 r.
    Jacobi,
}

impl Preconditioner {
    pub fn from_name(name: &str) -> Result<Preconditioner, CaseError> {
        match name {
            "jacobi" => Ok(Preconditioner::Jacobi),
            other => Err(CaseError::Invalid {
                key: "pressure.preconditioner".into(),
                msg: format!("unknown preconditioner \"{other}\"; available: \"jacobi\""),
            }),
        }
    }
}
