//! hypre's PCG around the BoomerAMG hierarchy (`pressure.amg.krylov = "hypre"`): the
//! alternative to mpsflow's CG that the choice of the Krylov layer was measured against
//! (docs/performance.md, "BoomerAMG: whose CG"). Its operator is hypre's copy of the
//! matrix, so it runs unfiltered (config refuses a filter with it).

use std::ptr;

use hypre_sys as h;

use super::{check, Hierarchy};
use crate::comm::Reduce;
use crate::error::SimError;
use crate::pressure::cg::{CgStats, System};

/// The preconditioner's setup as PCG calls it: nothing, the hierarchy is built already.
unsafe extern "C" fn no_setup(
    _s: h::HYPRE_Solver,
    _a: h::HYPRE_ParCSRMatrix,
    _b: h::HYPRE_ParVector,
    _x: h::HYPRE_ParVector,
) -> h::HYPRE_Int {
    0
}

/// A PCG solver object, destroyed on drop.
struct Pcg(h::HYPRE_Solver);

impl Drop for Pcg {
    fn drop(&mut self) {
        // SAFETY: a solver made by HYPRE_ParCSRPCGCreate, destroyed once.
        unsafe {
            h::HYPRE_ParCSRPCGDestroy(self.0);
        }
    }
}

/// Solves `sys` with hypre's PCG on `par_a` (hypre's unfiltered copy of `sys.a`), one
/// V-cycle of `hier` per iteration, from the guess `x`; the same relative two-norm
/// tolerance and iteration limit as mpsflow's CG. Collective.
pub(super) fn solve<R: Reduce>(
    raw: h::MPI_Comm,
    hier: &mut Hierarchy,
    par_a: h::HYPRE_ParCSRMatrix,
    sys: &System<'_, R>,
    x: &mut [f64],
    rows: &[i64],
    refresh: &mut impl FnMut(&mut [f64]),
) -> Result<CgStats, SimError> {
    let n = sys.a.nrows();
    hier.b.set(rows, &sys.b[..n])?;
    hier.x.set(rows, &x[..n])?;
    let (bp, xp) = (hier.b.par()?, hier.x.par()?);
    let mut s: h::HYPRE_Solver = ptr::null_mut();
    // SAFETY: s receives a new solver on this communicator.
    check("HYPRE_ParCSRPCGCreate", unsafe {
        h::HYPRE_ParCSRPCGCreate(raw, &mut s)
    })?;
    let pcg = Pcg(s);
    // SAFETY: parameters of a live solver; the preconditioner is a set-up BoomerAMG
    // solver that outlives this PCG; the matrix and vectors share its row partition.
    unsafe {
        check(
            "HYPRE_ParCSRPCGSetTol",
            h::HYPRE_ParCSRPCGSetTol(pcg.0, sys.tol),
        )?;
        check(
            "HYPRE_ParCSRPCGSetMaxIter",
            h::HYPRE_ParCSRPCGSetMaxIter(pcg.0, sys.max_iter as h::HYPRE_Int),
        )?;
        check(
            "HYPRE_ParCSRPCGSetTwoNorm",
            h::HYPRE_ParCSRPCGSetTwoNorm(pcg.0, 1),
        )?;
        check(
            "HYPRE_ParCSRPCGSetPrecond",
            h::HYPRE_ParCSRPCGSetPrecond(
                pcg.0,
                Some(h::HYPRE_BoomerAMGSolve),
                Some(no_setup),
                hier.solver.0,
            ),
        )?;
        check(
            "HYPRE_ParCSRPCGSetup",
            h::HYPRE_ParCSRPCGSetup(pcg.0, par_a, bp, xp),
        )?;
        // Stopping at the iteration limit is no error here (`check` masks it): the caller
        // judges the residual as for mpsflow's CG.
        check(
            "HYPRE_ParCSRPCGSolve",
            h::HYPRE_ParCSRPCGSolve(pcg.0, par_a, bp, xp),
        )?;
        h::HYPRE_ClearAllErrors();
    }
    let mut it: h::HYPRE_Int = 0;
    let mut res: h::HYPRE_Real = 0.0;
    // SAFETY: a solved PCG; the outputs are plain numbers.
    unsafe {
        check(
            "HYPRE_ParCSRPCGGetNumIterations",
            h::HYPRE_ParCSRPCGGetNumIterations(pcg.0, &mut it),
        )?;
        check(
            "HYPRE_ParCSRPCGGetFinalRelativeResidualNorm",
            h::HYPRE_ParCSRPCGGetFinalRelativeResidualNorm(pcg.0, &mut res),
        )?;
    }
    hier.x.get(rows, &mut x[..n])?;
    refresh(x);
    Ok(CgStats {
        iterations: it as usize,
        residual: res,
        converged: res < sys.tol,
        ..CgStats::default()
    })
}
