//! Typed errors of the library. The binary reports them through anyhow.

use thiserror::Error;

/// A problem with the case file or its overrides.
#[derive(Debug, Error)]
pub enum CaseError {
    // The I/O error is part of the message (named `cause`, not `source`, so that a
    // report of the error chain does not print it twice).
    #[error("cannot read case file {path}: {cause}")]
    Read { path: String, cause: std::io::Error },
    #[error("case file is not valid: {0}")]
    Parse(String),
    #[error("cannot apply --set {set}: {msg}")]
    Set { set: String, msg: String },
    #[error("invalid case: `{key}` {msg}")]
    Invalid { key: String, msg: String },
    #[error("cannot write the case as TOML: {0}")]
    Serialize(String),
}

/// A failure while setting up or advancing a simulation.
#[derive(Debug, Error)]
pub enum SimError {
    #[error(transparent)]
    Case(#[from] CaseError),
    #[error("the case generates no fluid particles: the regions do not cover any lattice site inside the domain (check region bounds against domain.lo/hi and particles.spacing)")]
    NoParticles,
    #[error("{count} particles ({limit} allowed by the u32 neighbour indices of one rank); use more ranks or a coarser spacing")]
    TooManyParticles { count: usize, limit: usize },
    #[error("the case is too big: {msg}. {hint}")]
    TooBig { msg: String, hint: String },
    #[error("hypre's {call} failed with error code {code}: BoomerAMG could not set up or apply its hierarchy. Choose pressure.preconditioner = \"two_level_additive\", or change [pressure.amg] (a lower filter, another strong_threshold or smoother)")]
    Hypre { call: &'static str, code: i32 },
    #[error("pressure.preconditioner = \"boomeramg\" needs MPI initialised (run the mpsflow binary, with or without mpirun)")]
    HypreNeedsMpi,
    #[error("pressure solve did not converge at step {step} (t = {time:.6e} s): relative residual {residual:.3e} after {iterations} iterations, tolerance {tolerance:.1e}. Reduce time.dt_max or time.cfl, raise pressure.max_iterations, or loosen pressure.tolerance")]
    CgNotConverged {
        step: u64,
        time: f64,
        iterations: usize,
        residual: f64,
        tolerance: f64,
    },
    #[error("non-finite {field} at step {step} (t = {time:.6e} s), particle id {id}: the run has blown up. Reduce time.dt_max or time.cfl")]
    NonFinite {
        field: &'static str,
        step: u64,
        time: f64,
        id: u64,
    },
    #[error("particle id {id} moves at {speed:.3e} m/s, above time.max_speed {limit:.3e} m/s, at step {step} (t = {time:.6e} s): the flow is blowing up. Reduce time.cfl or time.dt_max, or raise time.max_speed if the speed is physical")]
    SpeedLimit {
        id: u64,
        speed: f64,
        limit: f64,
        step: u64,
        time: f64,
    },
    #[error("particle id {id} left the domain through {face} at step {step} (t = {time:.6e} s), position {position:?}. {hint}")]
    LeftDomain {
        id: u64,
        face: String,
        hint: &'static str,
        step: u64,
        time: f64,
        position: Vec<f64>,
    },
    #[error("time step {dt:.3e} s fell below time.dt_min {dt_min:.3e} s at step {step} (t = {time:.6e} s, max speed {max_speed:.3e} m/s): the flow is blowing up. {remedy}, or lower time.dt_min if the speed is physical{gas}{open}")]
    DtTooSmall {
        dt: f64,
        dt_min: f64,
        step: u64,
        time: f64,
        max_speed: f64,
        remedy: &'static str,
        /// A further remedy for gas flows (empty where none applies).
        gas: &'static str,
        /// A further remedy for an open tank (empty where none applies).
        open: &'static str,
    },
    #[error("too many ranks for this domain: the slab of rank {rank} of {ranks} is {thickness:.4e} m thick, less than the halo depth {min_thickness:.4e} m (r_e). Run on at most {max_ranks} ranks, or use a finer particles.spacing")]
    SlabTooThin {
        rank: usize,
        ranks: usize,
        thickness: f64,
        min_thickness: f64,
        max_ranks: usize,
    },
    #[error("internal error: the global particle count changed from {expected} to {found} during migration between ranks; please report this with the case file")]
    ParticleCount { expected: u64, found: u64 },
    #[error("internal error: {0}; please report this with the case file")]
    Internal(String),
    #[error("cannot restart from {path}: {msg}")]
    Restart { path: String, msg: String },
    #[error("on rank {rank}: {msg}")]
    OnRank { rank: usize, msg: String },
    #[error(transparent)]
    Output(#[from] OutputError),
}

/// A failure writing results.
#[derive(Debug, Error)]
pub enum OutputError {
    #[error("output directory {dir} exists and is not empty; pass --force to replace its results, or choose another --out")]
    NotEmpty { dir: String },
    #[error("cannot write to output directory {dir}: {cause}")]
    NotWritable { dir: String, cause: std::io::Error },
    #[error("I/O error on {path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("HDF5 error writing {path}: {msg}")]
    Hdf5 { path: String, msg: String },
    #[error("cannot resume the run in {dir}: {msg}")]
    Resume { dir: String, msg: String },
}
