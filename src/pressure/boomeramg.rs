//! hypre's BoomerAMG as the preconditioner of the pressure CG
//! (`pressure.preconditioner = "boomeramg"`, settings in `[pressure.amg]`): the seam to
//! hypre, and the only module that calls it (all of its `unsafe` is here).
//!
//! Each solve hands this step's matrix to hypre through its IJ interface (rank r owns the
//! contiguous global rows after those of ranks 0..r; a ghost column is numbered by its
//! owner, through the same halo refresh the CG uses), and runs mpsflow's own CG
//! (`cg::solve_with`, with its stopping rule and dot products) with one BoomerAMG V-cycle
//! as z = M^-1 r. The hierarchy is built on the first matrix of a layout (the rows' particle
//! ids on every rank) and kept for the next steps' matrices, whose fine level replaces its
//! own in every V-cycle, until the layout changes or the iterations grow past
//! `rebuild_growth` times those of the solve after the last setup. The V-cycle's smoothers
//! are hybrid (Gauss-Seidel within a rank, Jacobi across), so results depend on the number
//! of ranks; they agree within the CG's tolerance.

use std::ffi::c_void;
use std::ptr;
use std::time::Instant;

use hypre_sys as h;
use rayon::prelude::*;

use super::cg::{solve_with, CgStats, CgWork, System};
use crate::comm::Reduce;
use crate::config::AmgCfg;
use crate::error::SimError;

/// hypre's ext+i interpolation (its interp type 6).
const INTERP_EXT_I: i32 = 6;

/// A failed hypre call: its name and error code (the convergence flag, which one V-cycle
/// always raises, is not an error).
fn check(call: &'static str, code: h::HYPRE_Int) -> Result<(), SimError> {
    let code = code & !(h::HYPRE_ERROR_CONV as h::HYPRE_Int);
    if code == 0 {
        return Ok(());
    }
    // SAFETY: clears hypre's global error flag; no precondition.
    unsafe { h::HYPRE_ClearAllErrors() };
    Err(SimError::Hypre { call, code })
}

/// Initialises hypre once per process (after MPI).
fn init() -> Result<(), SimError> {
    static INIT: std::sync::OnceLock<h::HYPRE_Int> = std::sync::OnceLock::new();
    // SAFETY: HYPRE_Init needs MPI initialised, which the caller's communicator shows.
    let code = *INIT.get_or_init(|| {
        // A hypre built with OpenMP takes as many threads as rayon (no-op otherwise).
        h::set_threads(rayon::current_num_threads());
        unsafe { h::HYPRE_Init() }
    });
    check("HYPRE_Init", code)
}

/// An IJ matrix in ParCSR storage, destroyed on drop.
struct IjMatrix(h::HYPRE_IJMatrix);

impl Drop for IjMatrix {
    fn drop(&mut self) {
        // SAFETY: created by HYPRE_IJMatrixCreate and destroyed only here.
        unsafe { h::HYPRE_IJMatrixDestroy(self.0) };
    }
}

impl IjMatrix {
    fn par(&self) -> Result<h::HYPRE_ParCSRMatrix, SimError> {
        let mut obj: *mut c_void = ptr::null_mut();
        // SAFETY: an assembled ParCSR IJ matrix; obj receives its ParCSR object.
        check("HYPRE_IJMatrixGetObject", unsafe {
            h::HYPRE_IJMatrixGetObject(self.0, &mut obj)
        })?;
        Ok(obj as h::HYPRE_ParCSRMatrix)
    }
}

/// An IJ vector in ParCSR storage over the rows, destroyed on drop.
struct IjVector(h::HYPRE_IJVector);

impl Drop for IjVector {
    fn drop(&mut self) {
        // SAFETY: created by HYPRE_IJVectorCreate and destroyed only here.
        unsafe { h::HYPRE_IJVectorDestroy(self.0) };
    }
}

impl IjVector {
    fn new(comm: h::MPI_Comm, lo: i64, hi: i64) -> Result<IjVector, SimError> {
        let mut v: h::HYPRE_IJVector = ptr::null_mut();
        // SAFETY: a valid communicator and range; v receives the new vector.
        unsafe {
            check(
                "HYPRE_IJVectorCreate",
                h::HYPRE_IJVectorCreate(comm, lo, hi, &mut v),
            )?;
            let v = IjVector(v);
            check(
                "HYPRE_IJVectorSetObjectType",
                h::HYPRE_IJVectorSetObjectType(v.0, h::HYPRE_PARCSR as h::HYPRE_Int),
            )?;
            check("HYPRE_IJVectorInitialize", h::HYPRE_IJVectorInitialize(v.0))?;
            check("HYPRE_IJVectorAssemble", h::HYPRE_IJVectorAssemble(v.0))?;
            Ok(v)
        }
    }

    fn par(&self) -> Result<h::HYPRE_ParVector, SimError> {
        let mut obj: *mut c_void = ptr::null_mut();
        // SAFETY: an assembled ParCSR IJ vector; obj receives its ParVector.
        check("HYPRE_IJVectorGetObject", unsafe {
            h::HYPRE_IJVectorGetObject(self.0, &mut obj)
        })?;
        Ok(obj as h::HYPRE_ParVector)
    }

    /// Sets the rows `rows` (this rank's, global) to `v`.
    fn set(&self, rows: &[i64], v: &[f64]) -> Result<(), SimError> {
        // SAFETY: rows and v have the same length, the number passed.
        check("HYPRE_IJVectorSetValues", unsafe {
            h::HYPRE_IJVectorSetValues(
                self.0,
                rows.len() as h::HYPRE_Int,
                rows.as_ptr(),
                v.as_ptr(),
            )
        })
    }

    /// Reads the rows `rows` into `v`.
    fn get(&self, rows: &[i64], v: &mut [f64]) -> Result<(), SimError> {
        // SAFETY: rows and v have the same length, the number passed.
        check("HYPRE_IJVectorGetValues", unsafe {
            h::HYPRE_IJVectorGetValues(
                self.0,
                rows.len() as h::HYPRE_Int,
                rows.as_ptr(),
                v.as_mut_ptr(),
            )
        })
    }
}

/// A BoomerAMG solver, destroyed on drop.
struct Solver(h::HYPRE_Solver);

impl Drop for Solver {
    fn drop(&mut self) {
        // SAFETY: created by HYPRE_BoomerAMGCreate and destroyed only here.
        unsafe { h::HYPRE_BoomerAMGDestroy(self.0) };
    }
}

/// What the hierarchy was built for: the global row range and the rows' particle ids.
struct Layout {
    lo: i64,
    ids: Vec<u64>,
}

/// The hierarchy and its vectors; the field order is the drop order (the solver before the
/// matrix it was built on).
struct Hierarchy {
    solver: Solver,
    /// The matrix of the setup, kept while the hierarchy refers to it.
    _setup_matrix: IjMatrix,
    b: IjVector,
    x: IjVector,
    layout: Layout,
    /// CG iterations of the first solve after the setup (0: none yet).
    iterations: usize,
}

/// BoomerAMG's state kept between steps (`PressureStep`).
pub struct BoomerAmg {
    cfg: AmgCfg,
    dim: usize,
    hier: Option<Hierarchy>,
    /// The hierarchy is rebuilt at the next solve (its iterations grew).
    stale: bool,
    rows: Vec<i64>,
    /// Setups so far.
    pub setups: u64,
}

impl std::fmt::Debug for BoomerAmg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoomerAmg")
            .field("setups", &self.setups)
            .field("has_hierarchy", &self.hier.is_some())
            .finish()
    }
}

/// One solve's layout: the raw communicator and this rank in it, the rows' particle ids,
/// and whether the system is singular (pure Neumann: then the coarsest level is smoothed,
/// not factorised).
pub struct AmgInputs<'a> {
    pub raw: h::MPI_Comm,
    pub rank: usize,
    pub ids: &'a [u64],
    pub singular: bool,
}

impl BoomerAmg {
    pub fn new(cfg: &AmgCfg, dim: usize) -> BoomerAmg {
        BoomerAmg {
            cfg: cfg.clone(),
            dim,
            hier: None,
            stale: false,
            rows: Vec::new(),
            setups: 0,
        }
    }

    /// Solves `sys` by CG with one V-cycle per iteration; the hierarchy's setup and the
    /// matrix's hand-over to hypre are timed into the stats' `coarse_seconds`.
    /// Collective.
    pub fn solve<R: Reduce>(
        &mut self,
        sys: &System<'_, R>,
        x: &mut [f64],
        ws: &mut CgWork,
        inp: &AmgInputs<'_>,
        mut refresh: impl FnMut(&mut [f64]),
    ) -> Result<CgStats, SimError> {
        let t0 = Instant::now();
        init()?;
        let a = sys.a;
        let n = a.nrows();
        let counts = sys.comm.all_gather_i64_vec(&[n as i64]);
        let lo: i64 = counts[..inp.rank].iter().sum();
        let hi = lo + n as i64 - 1;
        if inp.ids.len() != n {
            return Err(SimError::Hypre {
                call: "row numbering (one particle id per row)",
                code: -1,
            });
        }
        let sorted = number_rows(lo, inp.ids, &mut self.rows);
        let cols = global_columns(&self.rows, x.len(), &mut refresh);
        let filter =
            (self.cfg.filter > 0.0).then(|| Filter::new(a, x.len(), self.cfg.filter, &mut refresh));
        let matrix = assemble(inp.raw, a, lo, hi, &self.rows, &cols, filter.as_ref())?;
        let same = self
            .hier
            .as_ref()
            .is_some_and(|hr| hr.layout.lo == lo && hr.layout.ids == sorted);
        // Rebuild on every rank where any rank must.
        let rebuild = sys.comm.max(if same && !self.stale { 0.0 } else { 1.0 }) > 0.0;
        let setups_before = self.setups;
        let current = if rebuild {
            self.hier = None;
            self.setup(inp, matrix, lo, hi, sorted)?;
            None
        } else {
            Some(matrix)
        };
        self.stale = false;
        let Some(hier) = self.hier.as_mut() else {
            return Err(SimError::Hypre {
                call: "BoomerAMG setup",
                code: -1,
            });
        };
        let par_a = match &current {
            Some(m) => m.par()?,
            None => hier._setup_matrix.par()?,
        };
        let setup_seconds = t0.elapsed().as_secs_f64();
        let (bp, xp) = (hier.b.par()?, hier.x.par()?);
        let solver = hier.solver.0;
        let rows = &self.rows;
        let mut failure: Option<SimError> = None;
        let apply = |r: &[f64], z: &mut [f64]| {
            if failure.is_some() {
                z.fill(0.0);
                return;
            }
            let res = (|| -> Result<(), SimError> {
                hier.b.set(rows, r)?;
                // SAFETY: xp is the solver's own assembled vector.
                check("HYPRE_ParVectorSetConstantValues", unsafe {
                    h::HYPRE_ParVectorSetConstantValues(xp, 0.0)
                })?;
                // SAFETY: the solver was set up on a matrix of this layout; par_a, bp and
                // xp are live objects of the same row partition.
                check("HYPRE_BoomerAMGSolve", unsafe {
                    h::HYPRE_BoomerAMGSolve(solver, par_a, bp, xp)
                })?;
                hier.x.get(rows, z)
            })();
            if let Err(e) = res {
                z.fill(0.0);
                failure = Some(e);
            }
        };
        let mut st = solve_with(sys, x, ws, apply, refresh);
        drop(current);
        st.coarse_seconds = setup_seconds;
        st.setups = (self.setups - setups_before) as u32;
        // hypre's calls fail alike on every rank (they are collective), so the error is
        // the same everywhere; a rank that alone failed stops the job through the caller.
        if let Some(e) = failure {
            return Err(e);
        }
        if let Some(hr) = self.hier.as_mut() {
            if hr.iterations == 0 {
                hr.iterations = st.iterations.max(1);
            }
            // rebuild_growth = 1: a new hierarchy at every step.
            let limit = self.cfg.rebuild_growth * hr.iterations as f64;
            self.stale = self.cfg.rebuild_growth <= 1.0 || st.iterations as f64 > limit;
        }
        Ok(st)
    }

    /// Builds the hierarchy on `matrix` (this step's) and the vectors of its layout.
    fn setup(
        &mut self,
        inp: &AmgInputs<'_>,
        matrix: IjMatrix,
        lo: i64,
        hi: i64,
        sorted_ids: Vec<u64>,
    ) -> Result<(), SimError> {
        let b = IjVector::new(inp.raw, lo, hi)?;
        let x = IjVector::new(inp.raw, lo, hi)?;
        let mut s: h::HYPRE_Solver = ptr::null_mut();
        // SAFETY: s receives a new solver.
        check("HYPRE_BoomerAMGCreate", unsafe {
            h::HYPRE_BoomerAMGCreate(&mut s)
        })?;
        let solver = Solver(s);
        self.configure(&solver, inp.singular)?;
        let par_a = matrix.par()?;
        // SAFETY: a configured solver, an assembled matrix and vectors of its partition.
        check("HYPRE_BoomerAMGSetup", unsafe {
            h::HYPRE_BoomerAMGSetup(solver.0, par_a, b.par()?, x.par()?)
        })?;
        self.setups += 1;
        self.hier = Some(Hierarchy {
            solver,
            _setup_matrix: matrix,
            b,
            x,
            layout: Layout {
                lo,
                ids: sorted_ids,
            },
            iterations: 0,
        });
        Ok(())
    }

    /// BoomerAMG as a preconditioner: one V-cycle from a zero guess, with `[pressure.amg]`.
    fn configure(&self, s: &Solver, singular: bool) -> Result<(), SimError> {
        let c = &self.cfg;
        let (down, up) = c.smoother.hypre_relax_types();
        // SAFETY: each call sets one parameter of a live solver.
        unsafe {
            check(
                "HYPRE_BoomerAMGSetPrintLevel",
                h::HYPRE_BoomerAMGSetPrintLevel(s.0, c.print_level as h::HYPRE_Int),
            )?;
            check(
                "HYPRE_BoomerAMGSetMaxIter",
                h::HYPRE_BoomerAMGSetMaxIter(s.0, 1),
            )?;
            check("HYPRE_BoomerAMGSetTol", h::HYPRE_BoomerAMGSetTol(s.0, 0.0))?;
            check(
                "HYPRE_BoomerAMGSetCoarsenType",
                h::HYPRE_BoomerAMGSetCoarsenType(s.0, c.coarsening.hypre_coarsen_type()),
            )?;
            check(
                "HYPRE_BoomerAMGSetInterpType",
                h::HYPRE_BoomerAMGSetInterpType(s.0, INTERP_EXT_I),
            )?;
            check(
                "HYPRE_BoomerAMGSetPMaxElmts",
                h::HYPRE_BoomerAMGSetPMaxElmts(s.0, c.interp_max_elements as h::HYPRE_Int),
            )?;
            check(
                "HYPRE_BoomerAMGSetStrongThreshold",
                h::HYPRE_BoomerAMGSetStrongThreshold(s.0, c.strong_threshold(self.dim)),
            )?;
            check(
                "HYPRE_BoomerAMGSetAggNumLevels",
                h::HYPRE_BoomerAMGSetAggNumLevels(s.0, c.aggressive_levels as h::HYPRE_Int),
            )?;
            check(
                "HYPRE_BoomerAMGSetRelaxType",
                h::HYPRE_BoomerAMGSetRelaxType(s.0, down),
            )?;
            check(
                "HYPRE_BoomerAMGSetCycleRelaxType",
                h::HYPRE_BoomerAMGSetCycleRelaxType(s.0, up, 2),
            )?;
            check(
                "HYPRE_BoomerAMGSetNumSweeps",
                h::HYPRE_BoomerAMGSetNumSweeps(s.0, c.sweeps as h::HYPRE_Int),
            )?;
            if singular {
                // The coarsest level of a pure-Neumann system is singular: smooth it
                // instead of factorising it.
                check(
                    "HYPRE_BoomerAMGSetCycleRelaxType",
                    h::HYPRE_BoomerAMGSetCycleRelaxType(s.0, 8, 3),
                )?;
                check(
                    "HYPRE_BoomerAMGSetCycleNumSweeps",
                    h::HYPRE_BoomerAMGSetCycleNumSweeps(s.0, 4 * c.sweeps as h::HYPRE_Int, 3),
                )?;
            }
        }
        Ok(())
    }
}

/// Numbers this rank's rows for hypre: row r becomes global row `rows[r]`, lo plus its place
/// among the rows sorted by particle id (stable: a wall's extra rows keep their order after
/// its first). A re-sort of the particles then leaves the numbering, and so the kept
/// hierarchy, as it is. Returns the sorted ids (the layout).
fn number_rows(lo: i64, ids: &[u64], rows: &mut Vec<i64>) -> Vec<u64> {
    let mut order: Vec<u32> = (0..ids.len() as u32).collect();
    order.par_sort_by_key(|&r| ids[r as usize]);
    rows.clear();
    rows.resize(ids.len(), 0);
    for (k, &r) in order.iter().enumerate() {
        rows[r as usize] = lo + k as i64;
    }
    order.iter().map(|&r| ids[r as usize]).collect()
}

/// The global index of every column: this rank's rows' `rows`, then each ghost column's
/// row on its owner, carried by the CG's own refresh.
fn global_columns(rows: &[i64], n_ext: usize, refresh: &mut impl FnMut(&mut [f64])) -> Vec<i64> {
    let mut g = vec![0.0f64; n_ext];
    for (v, &r) in g.iter_mut().zip(rows) {
        *v = r as f64;
    }
    refresh(&mut g);
    g.iter().map(|&v| v as i64).collect()
}

/// The filter of the matrix handed to BoomerAMG (`pressure.amg.filter`): an off-diagonal
/// entry is moved onto the diagonal (`Filter::diagonal`) where it is below
/// theta min(a_ii, a_jj), unless it is the largest of row i or of row j. The test is symmetric (the diagonals and row maxima of
/// the ghost columns come from their owners), so the filtered matrix stays symmetric, and
/// moving an entry onto the diagonal keeps the row sums: it stays positive (semi)definite,
/// as the PPE is, and no row is left without a neighbour.
struct Filter {
    diag: Vec<f64>,
    max: Vec<f64>,
    theta: f64,
}

impl Filter {
    fn new(
        a: &super::CsrMatrix,
        n_ext: usize,
        theta: f64,
        refresh: &mut impl FnMut(&mut [f64]),
    ) -> Filter {
        let n = a.nrows();
        let mut diag = vec![0.0f64; n_ext];
        diag[..n].copy_from_slice(&a.diag);
        refresh(&mut diag);
        let mut max = vec![0.0f64; n_ext];
        max[..n].par_iter_mut().enumerate().for_each(|(i, m)| {
            *m = a.vals[a.row_ptr[i]..a.row_ptr[i + 1]]
                .iter()
                .fold(0.0f64, |m, v| m.max(v.abs()));
        });
        refresh(&mut max);
        Filter { diag, max, theta }
    }

    /// The diagonal of a filtered row: the sum of its kept entries' magnitudes and of what the
    /// row's diagonal held beyond all of them (its Dirichlet and compressibility terms), by a
    /// relative 1e-10 more than the kept sum. A pure-Neumann row of A sums to zero; summed
    /// anew its filtered form could sum to -1e-15 of the diagonal, and a matrix so slightly
    /// indefinite stalls the CG that its V-cycle preconditions (measured on the seed case at
    /// d_p = 1.48 mm).
    fn diagonal(diag: f64, kept: f64, total: f64) -> f64 {
        let beyond = diag - total;
        let beyond = if beyond > 1e-12 * diag { beyond } else { 0.0 };
        kept * (1.0 + 1e-10) + beyond
    }

    /// Whether entry (i, c) of value v is moved onto the diagonal.
    #[inline]
    fn drops(&self, i: usize, c: usize, v: f64) -> bool {
        let v = v.abs();
        v < self.theta * self.diag[i].min(self.diag[c]) && v < self.max[i] && v < self.max[c]
    }
}

/// This step's matrix as a hypre IJ matrix over the global rows lo..=hi (row i of `a` is
/// global row `rows[i]`): each row's diagonal, then its off-diagonal entries with their
/// global columns; with `filter`, less its weak entries (`Filter`).
fn assemble(
    comm: h::MPI_Comm,
    a: &super::CsrMatrix,
    lo: i64,
    hi: i64,
    rows: &[i64],
    cols_global: &[i64],
    filter: Option<&Filter>,
) -> Result<IjMatrix, SimError> {
    let n = a.nrows();
    let nnz = a.vals.len() + n;
    let mut ncols = Vec::with_capacity(n);
    // Indexed by the global row less lo, as hypre reads them.
    let mut diag_sizes = vec![0; n];
    let mut offd_sizes = vec![0; n];
    let mut cols = Vec::with_capacity(nnz);
    let mut vals = Vec::with_capacity(nnz);
    for (i, &row) in rows.iter().enumerate() {
        let (s, e) = (a.row_ptr[i], a.row_ptr[i + 1]);
        let at = vals.len();
        cols.push(row);
        vals.push(a.diag[i]);
        let (mut local, mut all) = (1, 1);
        let (mut kept, mut total) = (0.0f64, 0.0f64);
        for k in s..e {
            let c = a.cols[k] as usize;
            let v = a.vals[k];
            total += v.abs();
            if filter.is_some_and(|f| f.drops(i, c, v)) {
                continue;
            }
            kept += v.abs();
            local += usize::from(c < n);
            all += 1;
            cols.push(cols_global[c]);
            vals.push(v);
        }
        if filter.is_some() && all <= e - s {
            vals[at] = Filter::diagonal(a.diag[i], kept, total);
        }
        ncols.push(all as h::HYPRE_Int);
        let k = (row - lo) as usize;
        diag_sizes[k] = local as h::HYPRE_Int;
        offd_sizes[k] = (all - local) as h::HYPRE_Int;
    }
    let mut m: h::HYPRE_IJMatrix = ptr::null_mut();
    // SAFETY: a valid communicator and square range; the arrays have n rows and nnz
    // entries, as the calls are told.
    unsafe {
        check(
            "HYPRE_IJMatrixCreate",
            h::HYPRE_IJMatrixCreate(comm, lo, hi, lo, hi, &mut m),
        )?;
        let m = IjMatrix(m);
        check(
            "HYPRE_IJMatrixSetObjectType",
            h::HYPRE_IJMatrixSetObjectType(m.0, h::HYPRE_PARCSR as h::HYPRE_Int),
        )?;
        check(
            "HYPRE_IJMatrixSetDiagOffdSizes",
            h::HYPRE_IJMatrixSetDiagOffdSizes(m.0, diag_sizes.as_ptr(), offd_sizes.as_ptr()),
        )?;
        check("HYPRE_IJMatrixInitialize", h::HYPRE_IJMatrixInitialize(m.0))?;
        if n > 0 {
            check(
                "HYPRE_IJMatrixSetValues",
                h::HYPRE_IJMatrixSetValues(
                    m.0,
                    n as h::HYPRE_Int,
                    ncols.as_mut_ptr(),
                    rows.as_ptr(),
                    cols.as_ptr(),
                    vals.as_ptr(),
                ),
            )?;
        }
        check("HYPRE_IJMatrixAssemble", h::HYPRE_IJMatrixAssemble(m.0))?;
        Ok(m)
    }
}
