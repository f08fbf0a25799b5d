//! hypre's BoomerAMG as the preconditioner of the pressure CG
//! (`pressure.preconditioner = "boomeramg"`, settings in `[pressure.amg]`): the seam to
//! hypre, and the only module that calls it (all of its `unsafe` is here).
//!
//! Each solve hands this step's matrix (filtered, `Filter`) to hypre as a ParCSR matrix
//! (rank r owns the contiguous global rows after those of ranks 0..r, numbered by particle
//! id; a ghost column is numbered by its owner, through the same halo refresh the CG
//! uses), and runs mpsflow's own CG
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

mod pcg;
use rayon::prelude::*;

use super::cg::{solve_with, CgStats, CgWork, System};
use crate::comm::Reduce;
use crate::config::{AmgCfg, AmgKrylov};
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

/// Initialises hypre once per process (after MPI). HYPRE_Finalize is not called: on a CPU
/// build it frees only hypre's own pools, which the process's exit does too.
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

/// A ParCSR matrix that mpsflow fills itself (`assemble`), destroyed on drop.
struct ParCsr(*mut h::hypre_ParCSRMatrix);

impl Drop for ParCsr {
    fn drop(&mut self) {
        // SAFETY: created by hypre_ParCSRMatrixCreate and destroyed only here.
        unsafe { h::hypre_ParCSRMatrixDestroy(self.0) };
    }
}

impl ParCsr {
    fn par(&self) -> h::HYPRE_ParCSRMatrix {
        self.0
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

/// The hierarchy and its vectors; the field order is the drop order (the solver before the
/// matrix it was built on).
struct Hierarchy {
    solver: Solver,
    /// The matrix of the setup, kept while the hierarchy refers to it.
    _setup_matrix: ParCsr,
    b: IjVector,
    x: IjVector,
    /// The rows' particle ids, sorted, it was built for (with every other rank's: a change
    /// on any rank rebuilds it on all).
    ids: Vec<u64>,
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
        let n_global: i64 = counts.iter().sum();
        let matrix = assemble(
            inp.raw,
            a,
            (lo, hi, n_global),
            &self.rows,
            &cols,
            filter.as_ref(),
        )?;
        let same = self.hier.as_ref().is_some_and(|hr| hr.ids == sorted);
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
            Some(m) => m.par(),
            None => hier._setup_matrix.par(),
        };
        let setup_seconds = t0.elapsed().as_secs_f64();
        if self.cfg.krylov == AmgKrylov::Hypre {
            let mut st = pcg::solve(inp.raw, hier, par_a, sys, x, &self.rows, &mut refresh)?;
            drop(current);
            st.coarse_seconds = setup_seconds;
            st.setups = (self.setups - setups_before) as u32;
            self.note_iterations(st.iterations);
            return Ok(st);
        }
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
        self.note_iterations(st.iterations);
        Ok(st)
    }

    /// Marks the hierarchy stale where a solve's `iterations` grew past `rebuild_growth`
    /// times those of the first solve after its setup.
    fn note_iterations(&mut self, iterations: usize) {
        if let Some(hr) = self.hier.as_mut() {
            if hr.iterations == 0 {
                hr.iterations = iterations.max(1);
            }
            // rebuild_growth = 1: a new hierarchy at every step.
            let limit = self.cfg.rebuild_growth * hr.iterations as f64;
            self.stale = self.cfg.rebuild_growth <= 1.0 || iterations as f64 > limit;
        }
    }

    /// Builds the hierarchy on `matrix` (this step's) and the vectors of its layout.
    fn setup(
        &mut self,
        inp: &AmgInputs<'_>,
        matrix: ParCsr,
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
        let par_a = matrix.par();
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
            ids: sorted_ids,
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
    /// Per column (owned rows, then ghosts): theta a_jj and the row's largest magnitude.
    dm: Vec<[f64; 2]>,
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
        // theta a_ii and the row maximum side by side: one cache line for both.
        let dm = diag
            .iter()
            .zip(&max)
            .map(|(&d, &m)| [theta * d, m])
            .collect();
        Filter { dm }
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
        let (v, [di, mi], [dc, mc]) = (v.abs(), self.dm[i], self.dm[c]);
        v < di.min(dc) && v < mi && v < mc
    }
}

/// This step's matrix as a hypre ParCSR matrix over the global rows lo..=hi of n_global
/// (row i of `a` is global row `rows[i]`), filled directly (the IJ interface searches every
/// row for each entry it sets: 0.23 s a step for the seed case's 423k rows, against the
/// CG's 1.1 s): each row's diagonal first, then its kept off-diagonal entries, those of
/// this rank's columns in `diag` and the others in `offd` over the sorted global columns of
/// `col_map_offd`; with `filter`, less its weak entries (`Filter`). Collective (the
/// matrix-vector communication package).
fn assemble(
    comm: h::MPI_Comm,
    a: &super::CsrMatrix,
    (lo, hi, n_global): (i64, i64, i64),
    rows: &[i64],
    cols_global: &[i64],
    filter: Option<&Filter>,
) -> Result<ParCsr, SimError> {
    let n = a.nrows();
    // The rows in hypre's order: local row k is row inv[k] of `a`.
    let mut inv = vec![0usize; n];
    for (i, &r) in rows.iter().enumerate() {
        inv[(r - lo) as usize] = i;
    }
    // Chunks of hypre's rows in parallel, each its rows' entries; then joined in order.
    let parts: Vec<Rows> = inv
        .par_chunks(ROWS_CHUNK)
        .map(|ks| {
            let mut p = Rows::with_capacity(ks.len(), ks.len() * 24);
            for &i in ks {
                p.row(a, i, rows[i] - lo, (lo, hi), cols_global, filter);
            }
            p
        })
        .collect();
    let (mut di, mut dj, mut dv) = (Vec::with_capacity(n + 1), Vec::new(), Vec::new());
    let (mut oi, mut og, mut ov) = (Vec::with_capacity(n + 1), Vec::new(), Vec::new());
    let nd: usize = parts.iter().map(|p| p.dv.len()).sum();
    let no: usize = parts.iter().map(|p| p.ov.len()).sum();
    dj.reserve(nd);
    dv.reserve(nd);
    og.reserve(no);
    ov.reserve(no);
    di.push(0 as h::HYPRE_Int);
    oi.push(0 as h::HYPRE_Int);
    for p in &parts {
        let (d0, o0) = (dj.len() as h::HYPRE_Int, og.len() as h::HYPRE_Int);
        di.extend(p.di.iter().map(|&c| d0 + c));
        oi.extend(p.oi.iter().map(|&c| o0 + c));
        dj.extend_from_slice(&p.dj);
        dv.extend_from_slice(&p.dv);
        og.extend_from_slice(&p.og);
        ov.extend_from_slice(&p.ov);
    }
    drop(parts);
    let mut col_map = og.clone();
    col_map.par_sort_unstable();
    col_map.dedup();
    let oj: Vec<h::HYPRE_Int> = og
        .par_iter()
        .map(|g| col_map.binary_search(g).unwrap_or(0) as h::HYPRE_Int)
        .collect();
    let (mut row_starts, mut col_starts) = ([lo, hi + 1], [lo, hi + 1]);
    // SAFETY: hypre_ParCSRMatrixCreate copies the two starts; Initialize allocates diag
    // (n + 1 row pointers, dv.len() entries), offd (n + 1, ov.len()) and col_map_offd
    // (col_map.len()), which the copies fill exactly; the communication package is made
    // on every rank (collective).
    unsafe {
        let m = h::hypre_ParCSRMatrixCreate(
            comm,
            n_global,
            n_global,
            row_starts.as_mut_ptr(),
            col_starts.as_mut_ptr(),
            col_map.len() as h::HYPRE_Int,
            dv.len() as h::HYPRE_Int,
            ov.len() as h::HYPRE_Int,
        );
        if m.is_null() {
            return Err(SimError::Hypre {
                call: "hypre_ParCSRMatrixCreate",
                code: -1,
            });
        }
        let m = ParCsr(m);
        check(
            "hypre_ParCSRMatrixInitialize",
            h::hypre_ParCSRMatrixInitialize(m.0),
        )?;
        let (diag, offd) = ((*m.0).diag, (*m.0).offd);
        copy(&di, (*diag).i);
        copy(&dj, (*diag).j);
        copy(&dv, (*diag).data);
        copy(&oi, (*offd).i);
        copy(&oj, (*offd).j);
        copy(&ov, (*offd).data);
        copy(&col_map, (*m.0).col_map_offd);
        check(
            "hypre_ParCSRMatrixSetNumNonzeros",
            h::hypre_ParCSRMatrixSetNumNonzeros(m.0),
        )?;
        check(
            "hypre_MatvecCommPkgCreate",
            h::hypre_MatvecCommPkgCreate(m.0),
        )?;
        Ok(m)
    }
}

/// Rows per parallel chunk of `assemble`.
const ROWS_CHUNK: usize = 4096;

/// The entries of a chunk of hypre's rows: row ends (after the first row) into the
/// chunk's own entries, this rank's columns (`diag`, local) and the others (`offd`,
/// global).
struct Rows {
    di: Vec<h::HYPRE_Int>,
    dj: Vec<h::HYPRE_Int>,
    dv: Vec<f64>,
    oi: Vec<h::HYPRE_Int>,
    og: Vec<i64>,
    ov: Vec<f64>,
}

impl Rows {
    fn with_capacity(rows: usize, entries: usize) -> Rows {
        Rows {
            di: Vec::with_capacity(rows),
            dj: Vec::with_capacity(entries),
            dv: Vec::with_capacity(entries),
            oi: Vec::with_capacity(rows),
            og: Vec::new(),
            ov: Vec::new(),
        }
    }

    /// Row i of `a` as hypre's local row `local`: its diagonal first, then its kept
    /// entries (with `filter`, the diagonal is the filtered row's, `Filter::diagonal`).
    #[inline]
    fn row(
        &mut self,
        a: &super::CsrMatrix,
        i: usize,
        local: i64,
        (lo, hi): (i64, i64),
        cols_global: &[i64],
        filter: Option<&Filter>,
    ) {
        let (s, e) = (a.row_ptr[i], a.row_ptr[i + 1]);
        let at = self.dv.len();
        self.dj.push(local as h::HYPRE_Int);
        self.dv.push(a.diag[i]);
        let (mut kept, mut total, mut dropped) = (0.0f64, 0.0f64, false);
        for k in s..e {
            let c = a.cols[k] as usize;
            let v = a.vals[k];
            total += v.abs();
            if filter.is_some_and(|f| f.drops(i, c, v)) {
                dropped = true;
                continue;
            }
            kept += v.abs();
            let g = cols_global[c];
            if (lo..=hi).contains(&g) {
                self.dj.push((g - lo) as h::HYPRE_Int);
                self.dv.push(v);
            } else {
                self.og.push(g);
                self.ov.push(v);
            }
        }
        if dropped {
            self.dv[at] = Filter::diagonal(a.diag[i], kept, total);
        }
        self.di.push(self.dj.len() as h::HYPRE_Int);
        self.oi.push(self.og.len() as h::HYPRE_Int);
    }
}

/// Copies `src` into hypre's array `dst` (allocated for at least `src.len()` items; null
/// only where that is 0).
///
/// # Safety
/// `dst` must be valid for `src.len()` writes.
unsafe fn copy<T: Copy>(src: &[T], dst: *mut T) {
    if !src.is_empty() {
        // SAFETY: the caller's guarantee; the two do not overlap (hypre's own memory).
        unsafe { ptr::copy_nonoverlapping(src.as_ptr(), dst, src.len()) };
    }
}
