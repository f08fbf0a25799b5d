//! The `mpsflow` command: `run` a case or `check` it without running.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use mpsflow::comm::Comm;
use mpsflow::config::Case;
use mpsflow::sim::{RunOptions, Simulation};

const USAGE: &str = "\
mpsflow: multiphase MPS fluid solver

USAGE:
    mpsflow run CASE.toml [--out DIR] [--set KEY=VALUE ...] [--force] [--threads N] [--quiet]
                          [--restart CHECKPOINT.h5]
    mpsflow run [CASE.toml] --resume DIR [--set KEY=VALUE ...] [--threads N] [--quiet]
    mpsflow check CASE.toml [--set KEY=VALUE ...]

OPTIONS:
    --out DIR          output directory (default: the case's output.dir, else out/<name>)
    --set KEY=VALUE    override a case key by its dotted path, e.g. --set particles.spacing=0.002
                       (list elements by index: --set fluid.0.density=998)
    --force            replace the results of an earlier run in the output directory
    --threads N        rayon threads per rank (default: RAYON_NUM_THREADS or all cores)
    --quiet            no progress lines
    --restart FILE     continue from a checkpoint (output.checkpoint_interval) on any number of
                       ranks; pass the case it was written from (its time.end may be raised)
    --resume DIR       continue the run in DIR from its newest checkpoint, writing on into DIR:
                       its statistics and snapshots after that checkpoint are replaced by the
                       continued run's. CASE defaults to DIR/case.toml
";

struct Args {
    command: String,
    case: PathBuf,
    out: Option<PathBuf>,
    sets: Vec<String>,
    force: bool,
    threads: Option<usize>,
    quiet: bool,
    restart: Option<PathBuf>,
    /// `--resume DIR`: the run in DIR goes on in DIR.
    resume: Option<PathBuf>,
}

fn parse_args() -> Result<Args> {
    let mut it = std::env::args().skip(1);
    let command = match it.next() {
        Some(c) if c == "--help" || c == "-h" || c == "help" => {
            print!("{USAGE}");
            std::process::exit(0);
        }
        Some(c) if c == "--version" || c == "-V" => {
            println!("mpsflow {}", env!("CARGO_PKG_VERSION"));
            std::process::exit(0);
        }
        Some(c) if c == "run" || c == "check" => c,
        Some(c) => bail!("unknown command \"{c}\"\n\n{USAGE}"),
        None => bail!("no command given\n\n{USAGE}"),
    };
    let mut a = Args {
        command,
        case: PathBuf::new(),
        out: None,
        sets: Vec::new(),
        force: false,
        threads: None,
        quiet: false,
        restart: None,
        resume: None,
    };
    let mut case = None;
    while let Some(arg) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .with_context(|| format!("{name} needs a value\n\n{USAGE}"))
        };
        match arg.as_str() {
            "--out" => a.out = Some(PathBuf::from(value("--out")?)),
            "--set" => a.sets.push(value("--set")?),
            "--force" => a.force = true,
            "--quiet" => a.quiet = true,
            "--restart" => a.restart = Some(PathBuf::from(value("--restart")?)),
            "--resume" => a.resume = Some(PathBuf::from(value("--resume")?)),
            "--threads" => {
                let v = value("--threads")?;
                let n: usize =
                    v.parse().ok().filter(|n| *n > 0).with_context(|| {
                        format!("--threads needs a positive integer, got \"{v}\"")
                    })?;
                a.threads = Some(n);
            }
            s if s.starts_with("--set=") => a.sets.push(s["--set=".len()..].to_string()),
            s if s.starts_with('-') => bail!("unknown option \"{s}\"\n\n{USAGE}"),
            s => {
                if case.is_some() {
                    bail!("more than one case file given (\"{s}\")");
                }
                case = Some(PathBuf::from(s));
            }
        }
    }
    if a.command == "check" && (a.restart.is_some() || a.resume.is_some()) {
        bail!("`check` runs nothing: --restart and --resume apply to `run`");
    }
    if let Some(dir) = &a.resume {
        if a.restart.is_some() || a.out.is_some() || a.force {
            bail!("--resume DIR continues the run in DIR from its newest checkpoint: it takes no --restart, --out or --force (to continue into another directory, use --restart FILE --out NEW_DIR)");
        }
        a.restart = Some(mpsflow::checkpoint::newest_in(dir)?);
        a.out = Some(dir.clone());
        if case.is_none() {
            case = Some(dir.join("case.toml"));
        }
    }
    a.case = case.with_context(|| format!("no case file given\n\n{USAGE}"))?;
    if a.command == "check" && (a.out.is_some() || a.force) {
        bail!("`check` writes nothing: --out and --force apply to `run`");
    }
    Ok(a)
}

fn run_dim<const D: usize>(case: Case, args: &Args, comm: &Comm) -> Result<()> {
    // The case's size before anything is built: `check` under mpirun sizes it for the
    // launcher's ranks (it starts no MPI itself).
    let ranks = if args.command == "check" {
        launcher_size()
    } else {
        comm.size()
    };
    let csf = mpsflow::sim::csf_phases(&case);
    let bytes = |nb: f64, amg: bool| mpsflow::sim::bytes_per_particle::<D>(nb, amg, csf);
    let mut sizing = mpsflow::sizing::Sizing::of(&case, ranks, bytes)?;
    let threads = rayon::current_num_threads() as f64;
    if sizing.particles <= mpsflow::sizing::COUNT_PER_THREAD * threads {
        let counts = mpsflow::scene::count::<D>(&case)?;
        let names = case.fluids.iter().map(|f| f.name.clone()).collect();
        sizing = sizing.with_counts(counts, names, bytes, &case);
    }
    if args.command == "check" && launcher_root() {
        println!("{sizing}");
    }
    sizing.refuse()?;
    if args.command == "check" && !check_builds(&case, &sizing, bytes)? {
        return Ok(());
    }
    let mut sim = Simulation::<D>::new(case.clone(), comm)?;
    let report = sim.report(comm);
    if let (Some(path), "run") = (&args.restart, args.command.as_str()) {
        let ck = mpsflow::checkpoint::Checkpoint::open(path)?;
        sim.restore(&ck, comm)?;
        if comm.is_root() {
            println!(
                "restarted from {} at t = {} s, step {}",
                path.display(),
                ck.time,
                ck.step
            );
        }
    }
    // Test seam: a panic on the named rank must abort the whole job (tests/mpi.rs).
    if let Ok(r) = std::env::var("MPSFLOW_TEST_PANIC_RANK") {
        if r.parse::<usize>().ok() == Some(comm.rank()) && args.command == "run" {
            panic!("MPSFLOW_TEST_PANIC_RANK={r}: deliberate panic on rank {r}");
        }
    }
    if args.command == "check" {
        // `check` starts no MPI: under mpirun, only the launcher's rank 0 prints.
        if launcher_root() {
            report.print(&case);
            println!("case is valid");
        }
        return Ok(());
    }
    let out_dir = args
        .out
        .clone()
        .or_else(|| case.output.dir.as_ref().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("out").join(&case.name));
    if comm.is_root() {
        report.print(&case);
        println!("output: {}", out_dir.display());
    }
    let opts = RunOptions {
        out_dir: out_dir.clone(),
        force: args.force,
        quiet: args.quiet,
        in_place: args.resume.is_some(),
    };
    let summary = sim.run(comm, &opts)?;
    if comm.is_root() {
        summary.print();
        println!("results in {}", out_dir.display());
    }
    Ok(())
}

/// Rank 0 of the launcher (or no launcher), known before MPI starts: the other ranks stay
/// quiet where MPI is not running (argument errors, `check`).
/// Whether `check` builds the case to report it: it does so in this one process, so only
/// the launcher's rank 0 does, and only where the whole scene fits one process (`run`
/// builds each rank's slab alone). Prints why not, where it does not.
fn check_builds(
    case: &Case,
    sizing: &mpsflow::sizing::Sizing,
    bytes: impl Fn(f64, bool) -> f64,
) -> Result<bool> {
    if !launcher_root() {
        return Ok(false);
    }
    if sizing.ranks == 1 {
        return Ok(true);
    }
    let mut one = mpsflow::sizing::Sizing::of(case, 1, &bytes)?;
    if let Some((counts, names)) = &sizing.counts {
        one = one.with_counts(counts.clone(), names.clone(), &bytes, case);
    }
    if one.refuse().is_err() {
        let gib = |b: f64| b / (1u64 << 30) as f64;
        let limit = match &one.limit {
            Some((l, source)) if one.need() > *l => {
                format!(", above the {:.2} GiB it may use ({source})", gib(*l))
            }
            _ => ", and more particles than one process's u32 indices hold".to_string(),
        };
        println!(
            "the report is not built by `check`: it builds the whole scene in one process, \
             which would need about {:.2} GiB{limit}; `run` builds each rank's slab alone",
            gib(one.need())
        );
        println!("case is valid");
        return Ok(false);
    }
    Ok(true)
}

fn launcher_root() -> bool {
    let rank = std::env::var("OMPI_COMM_WORLD_RANK")
        .or_else(|_| std::env::var("PMI_RANK"))
        .unwrap_or_default();
    rank.is_empty() || rank == "0"
}

/// The number of ranks the launcher started (1 without one).
fn launcher_size() -> usize {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"]
        .iter()
        .find_map(|v| std::env::var(v).ok()?.parse::<usize>().ok())
        .unwrap_or(1)
}

/// Output piped into a reader that stops early (`mpsflow check CASE | head`) ends the
/// process quietly with the shell's code for SIGPIPE, instead of a panic's backtrace.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if msg.starts_with("failed printing to std") && msg.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}

/// Errors are printed once (by rank 0), as the chain of causes, and the process exits 1.
fn main() {
    quiet_on_broken_pipe();
    let code = match parse_args().and_then(|args| {
        let mut pool = rayon::ThreadPoolBuilder::new();
        if let Some(n) = args.threads {
            pool = pool.num_threads(n);
        }
        let pool = pool.build().context("cannot set up the thread pool")?;
        Ok((args, pool))
    }) {
        Err(e) => {
            if launcher_root() {
                eprintln!("Error: {e:#}");
            }
            1
        }
        // The whole run inside the pool: this thread is one of its workers, so a parallel
        // loop on one thread runs in place instead of waking another thread. MPI is
        // initialised, called and finalised on this one thread.
        Ok((args, pool)) => pool.install(|| {
            let comm = if args.command == "run" {
                Comm::init()
            } else {
                Comm::serial()
            };
            // `run` knows its rank from MPI; `check` starts no MPI and asks the launcher.
            let root = if args.command == "run" {
                comm.is_root()
            } else {
                launcher_root()
            };
            let code = match real_main(&comm, &args) {
                Ok(()) => 0,
                Err(e) => {
                    if root {
                        eprintln!("Error: {e:#}");
                    }
                    1
                }
            };
            drop(comm);
            code
        }),
    };
    std::process::exit(code);
}

fn real_main(comm: &Comm, args: &Args) -> Result<()> {
    let case = Case::load(&args.case, &args.sets)
        .with_context(|| format!("in case {}", args.case.display()));
    // Every rank reads the case: a failure on one (a file another node cannot see) must
    // stop all of them.
    let failure = comm.first_failure(case.as_ref().err().map(|e| format!("{e:#}")));
    let case = match (case, failure) {
        (Err(e), _) => return Err(e),
        (Ok(_), Some((rank, msg))) => bail!("on rank {rank}: {msg}"),
        (Ok(c), None) => c,
    };
    match case.dim {
        2 => run_dim::<2>(case, args, comm),
        _ => run_dim::<3>(case, args, comm),
    }
}
