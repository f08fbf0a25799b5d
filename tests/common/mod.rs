//! Helpers of the integration tests: run the release binary on a case, read its output.
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

pub fn bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_mpsflow"))
}

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh output directory for one test under target/test-out.
/// The output directory of a test run, left as it is.
pub fn out_dir_keep(name: &str) -> PathBuf {
    root().join("target").join("test-out").join(name)
}

pub fn out_dir(name: &str) -> PathBuf {
    let d = root().join("target").join("test-out").join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `mpsflow run` on one rank and panics with its output if it fails.
pub fn run_case(case: &str, out: &Path, sets: &[&str]) -> String {
    run_case_np(1, case, out, sets)
}

/// Runs `mpsflow run` on `np` ranks (mpirun, one thread per rank, when np > 1) and panics
/// with its output if it fails.
pub fn run_case_np(np: usize, case: &str, out: &Path, sets: &[&str]) -> String {
    let mut cmd = if np > 1 {
        mpirun_command(np)
    } else {
        Command::new(bin())
    };
    cmd.arg("run")
        .arg(root().join("cases").join(case))
        .arg("--out")
        .arg(out)
        .arg("--quiet");
    if np > 1 {
        cmd.args(["--threads", "1"]);
    }
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let o = cmd.output().expect("cannot start mpsflow");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "mpsflow run {case} failed:\n{text}");
    text
}

/// stats.csv as columns by name.
pub fn read_stats(out: &Path) -> HashMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(out.join("stats.csv")).expect("stats.csv");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(|s| s.to_string())
        .collect();
    let mut cols: HashMap<String, Vec<f64>> = header.iter().map(|h| (h.clone(), vec![])).collect();
    for l in lines {
        for (h, v) in header.iter().zip(l.split(',')) {
            cols.get_mut(h).unwrap().push(v.parse().expect("number"));
        }
    }
    cols
}

pub struct Snapshot {
    pub time: f64,
    pub dim: usize,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub pressure: Vec<f64>,
    pub kind: Vec<u8>,
    pub fluid: Vec<i32>,
    pub id: Vec<u64>,
}

pub fn read_snapshot(path: &Path) -> Snapshot {
    let f = hdf5::File::open(path).expect("open snapshot");
    let pos = f.dataset("position").unwrap();
    let dim = pos.shape()[1];
    Snapshot {
        time: f.attr("time").unwrap().read_scalar::<f64>().unwrap(),
        dim,
        position: pos.read_raw::<f64>().unwrap(),
        velocity: f.dataset("velocity").unwrap().read_raw::<f64>().unwrap(),
        pressure: f.dataset("pressure").unwrap().read_raw::<f64>().unwrap(),
        kind: f.dataset("kind").unwrap().read_raw::<u8>().unwrap(),
        fluid: f.dataset("fluid").unwrap().read_raw::<i32>().unwrap(),
        id: f.dataset("id").unwrap().read_raw::<u64>().unwrap(),
    }
}

/// All snapshots of a run, in time order.
pub fn snapshots(out: &Path) -> Vec<Snapshot> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("snapshots"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().map(|e| e == "h5").unwrap_or(false))
        .collect();
    files.sort();
    files.iter().map(|p| read_snapshot(p)).collect()
}

/// Runs the binary on one process with `args`; returns (success, stdout + stderr).
pub fn mpsflow(args: &[&str]) -> (bool, String) {
    let o = Command::new(bin())
        .args(args)
        .output()
        .expect("cannot start mpsflow");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

/// Runs the binary under OpenMPI's mpirun with `np` ranks (oversubscribed, unbound, as root
/// allowed); returns (success, stdout + stderr). scripts/setup installs mpirun.
pub fn mpirun(np: usize, args: &[&str]) -> (bool, String) {
    let o = mpirun_command(np)
        .args(args)
        .output()
        .expect("cannot start mpirun: run scripts/setup to install OpenMPI");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.success(), text)
}

/// `mpirun -np N BIN` (oversubscribed, unbound, as root allowed), arguments to follow.
pub fn mpirun_command(np: usize) -> Command {
    let mut c = Command::new("mpirun");
    c.env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .args([
            "--oversubscribe",
            "--bind-to",
            "none",
            "-np",
            &np.to_string(),
        ])
        .arg(bin());
    c
}
