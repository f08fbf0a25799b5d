//! Bad input: one fixture per class of bad case in tests/bad_cases/, each run through the
//! binary. Every one must exit non-zero, print exactly its message, and write no output.

mod common;
use common::*;

use std::path::Path;
use std::process::Command;

/// Runs `mpsflow run CASE --out OUT --quiet`; returns (exit code, stderr).
fn run_bad(case: &Path, out: &Path) -> (Option<i32>, String) {
    let o = Command::new(bin())
        .arg("run")
        .arg(case)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .output()
        .expect("cannot start mpsflow");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn every_bad_case_fixture_fails_with_its_exact_message_and_writes_nothing() {
    let dir = root().join("tests/bad_cases");
    // (fixture, the exact message after "Error: in case PATH: ", or after "Error: " where
    // the message does not name the case)
    let fixtures: [(&str, bool, &str); 14] = [
        (
            "malformed_toml",
            true,
            "case file is not valid: TOML parse error at line 10, column 11\n   |\n10 | spacing = \n   |           ^\nstring values must be quoted, expected literal string\n",
        ),
        (
            "unknown_key",
            true,
            "case file is not valid: unknown field `d_tmax`, expected one of `end`, `dt_max`, `cfl`, `viscous`, `body_force`, `capillary`, `acceleration`, `dt_min`, `max_steps`, `max_speed`\nin `time`\n",
        ),
        (
            "wrong_type",
            true,
            "case file is not valid: invalid type: string \"heavy\", expected f64\nin `fluid.density`\n",
        ),
        (
            "missing_key",
            true,
            "case file is not valid: missing field `viscosity`\nin `fluid`\n",
        ),
        (
            "bad_version",
            true,
            "invalid case: `version` this build reads case format version 1, the file says 2",
        ),
        (
            "zero_density",
            true,
            "invalid case: `fluid[0].density` must be a positive density in kg/m^3, got 0 (fluid \"water\")",
        ),
        (
            "negative_spacing",
            true,
            "invalid case: `particles.spacing` must be a positive length in m, got -0.01",
        ),
        (
            "region_outside",
            true,
            "invalid case: `region[0]` lies outside the domain: move it inside domain.lo .. domain.hi",
        ),
        (
            "unknown_fluid",
            true,
            "invalid case: `region[0].fluid` unknown fluid \"oil\"; the case defines water",
        ),
        (
            "unknown_lattice",
            true,
            "case file is not valid: unknown variant `triangular`, expected one of `auto`, `square`, `hex`, `cubic`, `hcp`\nin `particles.lattice`\n",
        ),
        (
            "no_particles",
            false,
            "the case generates no fluid particles: the regions do not cover any lattice site inside the domain (check region bounds against domain.lo/hi and particles.spacing)",
        ),
        (
            "unbounded_step",
            true,
            "invalid case: `time.dt_max` is needed here: without gravity, viscosity or surface tension no limit bounds the step at rest (the CFL limit needs a speed)",
        ),
        (
            "step_below_dt_min",
            false,
            "invalid case: `time.dt_min` is 1.000e-7 s, above the step at rest, 2.000e-14 s, that the viscous limit sets: the run would stop at its first step. Check the case's viscosities, tensions and spacing, or lower time.dt_min",
        ),
        (
            "bad_slip_face",
            true,
            "invalid case: `walls.slip` face \"+y\" has no wall; add it to walls.faces or remove it from walls.slip",
        ),
    ];
    let mut listed: Vec<String> = fixtures.iter().map(|f| format!("{}.toml", f.0)).collect();
    listed.sort();
    let mut present: Vec<String> = std::fs::read_dir(&dir)
        .expect("tests/bad_cases")
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    present.sort();
    assert_eq!(
        listed, present,
        "every fixture has its expected message here"
    );
    for (name, names_case, msg) in fixtures {
        let case = dir.join(format!("{name}.toml"));
        let out = out_dir(&format!("bad_{name}"));
        let (code, stderr) = run_bad(&case, &out);
        let want = if names_case {
            format!("Error: in case {}: {msg}\n", case.display())
        } else {
            format!("Error: {msg}\n")
        };
        assert_eq!(code, Some(1), "{name}: exit code\n{stderr}");
        assert_eq!(stderr, want, "{name}: message");
        assert!(!out.exists(), "{name}: output was written");
    }
}

#[test]
fn an_output_directory_that_cannot_be_made_is_a_clear_error() {
    // A regular file where a directory of the output path must go: not writable even as root.
    let parent = out_dir("bad_out_parent");
    std::fs::create_dir_all(&parent).unwrap();
    let file = parent.join("a_file");
    std::fs::write(&file, "not a directory").unwrap();
    let out = file.join("run");
    let case = root().join("tests/bad_cases/../../cases/hydrostatic_2d.toml");
    let (code, stderr) = run_bad(&case, &out);
    assert_eq!(code, Some(1), "{stderr}");
    assert_eq!(
        stderr,
        format!(
            "Error: cannot write to output directory {}: Not a directory (os error 20)\n",
            out.display()
        )
    );
    assert_eq!(
        std::fs::read_to_string(&file).unwrap(),
        "not a directory",
        "the file in the way was changed"
    );
}

#[test]
fn a_missing_case_file_is_a_clear_error() {
    let case = root().join("tests/bad_cases/no_such_case.toml");
    let out = out_dir("bad_missing_case");
    let (code, stderr) = run_bad(&case, &out);
    assert_eq!(code, Some(1), "{stderr}");
    assert_eq!(
        stderr,
        format!(
            "Error: in case {0}: cannot read case file {0}: No such file or directory (os error 2)\n",
            case.display()
        )
    );
    assert!(!out.exists());
}

/// Runs `mpsflow check CASE [--set S]...`; returns (exit code, stderr).
fn check(case: &Path, sets: &[&str]) -> (Option<i32>, String) {
    let mut c = Command::new(bin());
    c.arg("check").arg(case);
    for s in sets {
        c.arg("--set").arg(s);
    }
    let o = c.output().expect("cannot start mpsflow");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A bad name of a choice key fails when the case is read, naming the key and every valid
/// name (none falls back to a default).
#[test]
fn a_bad_choice_name_names_the_key_and_the_valid_names() {
    let case = root().join("cases/hydrostatic_2d.toml");
    let cases = [
        (
            "shifting.velocity=\"interpolate\"",
            "unknown variant `interpolate`, expected `carry` or `taylor`\nin `shifting.velocity`\n",
        ),
        (
            "surface_tension.curvature=\"exact\"",
            "unknown variant `exact`, expected `corrected` or `morris`\nin `surface_tension.curvature`\n",
        ),
        (
            "pressure.preconditioner=\"ilu\"",
            "unknown variant `ilu`, expected one of `auto`, `jacobi`, `ssor`, `two_level`, `two_level_additive`, `boomeramg`\nin `pressure.preconditioner`\n",
        ),
        (
            "shifting.model=\"fick\"",
            "unknown variant `fick`, expected `off` or `lind`\nin `shifting.model`\n",
        ),
    ];
    for (set, msg) in cases {
        let (code, stderr) = check(&case, &[set]);
        assert_eq!(code, Some(1), "--set {set}: exit code\n{stderr}");
        let want = format!(
            "Error: in case {}: case file is not valid: {msg}\n",
            case.display()
        );
        assert_eq!(stderr, want, "--set {set}");
    }
    let (code, stderr) = check(&case, &["preset=\"quick\""]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains(
            "`preset` unknown variant `quick`, expected one of `fast`, `balanced`, `accurate`"
        ),
        "{stderr}"
    );
}

/// Every case under cases/ passes `mpsflow check`.
/// Every case file of cases/, by name.
fn all_cases() -> Vec<std::path::PathBuf> {
    let mut cases: Vec<_> = std::fs::read_dir(root().join("cases"))
        .expect("cases/")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    cases.sort();
    cases
}

#[test]
fn every_case_in_cases_passes_check() {
    let cases = all_cases();
    assert!(cases.len() > 10, "{cases:?}");
    for case in cases {
        let (code, stderr) = check(&case, &[]);
        assert_eq!(code, Some(0), "{}:\n{stderr}", case.display());
    }
}

/// A region that reaches beyond the domain is filled only inside it, and `check` says so:
/// the region, its fluid and how far past which face. A region inside the domain gets no
/// note.
#[test]
fn a_region_beyond_the_domain_is_noted_by_check() {
    let case = root().join("cases/dam_break_2d.toml");
    let case = case.to_str().unwrap();
    let set = "region=[{fluid = \"water\", shape = \"sphere\", center = [0.1, 0.0], radius = 0.2}]";
    let (ok, text) = mpsflow(&["check", case, "--set", set]);
    assert!(ok, "{text}");
    assert!(
        text.contains(
            "note: region[0] (sphere, fluid \"water\") reaches beyond the domain (0.1000 m \
             past -x, 0.2000 m past -y): only its part inside the domain is filled"
        ),
        "{text}"
    );
    let (ok, text) = mpsflow(&["check", case]);
    assert!(ok, "{text}");
    assert!(!text.contains("note: region"), "{text}");
}

/// The size `check` prints before building: for every case in cases/ the counts per fluid,
/// wall and dummy of the scene it then builds, to the particle.
#[test]
fn the_size_before_building_counts_every_case() {
    for case in all_cases() {
        let (ok, text) = mpsflow(&["check", case.to_str().unwrap()]);
        assert!(ok, "{text}");
        let size = text
            .lines()
            .find(|l| l.starts_with("size before building: "))
            .unwrap_or_else(|| panic!("no size line: {text}"));
        let at = text.find("\nparticles:\n").expect("counts") + 12;
        let mut built = Vec::new();
        for line in text[at..].lines() {
            let w: Vec<&str> = line.split_whitespace().collect();
            match w.as_slice() {
                ["fluid", name, n] => built.push(format!("{name} {n}")),
                ["wall", n] => built.push(format!("wall {n}")),
                ["dummy", n] => built.push(format!("dummy {n}")),
                _ => break,
            }
        }
        let want = format!("({})", built.join(", "));
        assert!(
            size.contains(&want),
            "{}: {size}\nbuilt {want}",
            case.display()
        );
    }
}

/// A case too big for memory is refused by `check` and `run` before anything is built (in
/// milliseconds; it allocated 6.3 GB in 20 s before), naming the estimate, the limit and the
/// remedy; `run` writes nothing. With the run's share what exceeds, the remedy is more ranks.
#[test]
fn a_case_too_big_for_memory_is_refused_before_building() {
    let case = root().join("cases/dam_break_2d.toml");
    let case = case.to_str().unwrap();
    let (ok, text) = mpsflow(&[
        "check",
        case,
        "--set",
        "particles.spacing=1e-5",
        "--set",
        "parallel.memory_per_rank=16",
    ]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("Error: the case is too big: 492669048 particles need about"),
        "{text}"
    );
    // Each rank builds its own slab alone: more ranks help at start-up too.
    assert!(
        text.contains(
            "50.01 GiB to build the scene, 570.28 GiB to run), above the 16.00 GiB \
             a rank may use (parallel.memory_per_rank). Run on at least 36 ranks"
        ),
        "{text}"
    );
    // On 40 ranks (as `check` under mpirun sees it) it fits; `check` then does not build
    // the whole scene in its one process, says so, and passes.
    let o = Command::new(bin())
        .args(["check", case, "--set", "particles.spacing=1e-5"])
        .args(["--set", "parallel.memory_per_rank=16"])
        .env("OMPI_COMM_WORLD_SIZE", "40")
        .output()
        .expect("cannot start mpsflow");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        text.contains("per rank on 40 rank(s) 1.250 GiB to build the scene"),
        "{text}"
    );
    assert!(
        text.contains(
            "the report is not built by `check`: it builds the whole scene in one process, \
             which would need about 570.28 GiB, above the 16.00 GiB it may use \
             (parallel.memory_per_rank); `run` builds each rank's slab alone"
        ) && text.ends_with("case is valid\n"),
        "{text}"
    );
    // Past the u32 indices of one rank whatever the memory, and `run` too.
    let out = out_dir("too_big_run");
    let (ok, text) = mpsflow(&[
        "run",
        case,
        "--out",
        out.to_str().unwrap(),
        "--set",
        "particles.spacing=1e-6",
    ]);
    assert!(!ok, "{text}");
    assert!(
        text.contains(
            "Error: the case is too big: up to 4.923e10 particles on 1 rank(s) give each rank \
             4.923e10, past the 4294967294 its u32 indices hold. Run on at least 12 ranks"
        ),
        "{text}"
    );
    assert!(!out.exists(), "run wrote {}", out.display());
    let sets = ["particles.spacing=0.0003", "parallel.memory_per_rank=0.1"];
    let (ok, text) = mpsflow(&["check", case, "--set", sets[0], "--set", sets[1]]);
    assert!(!ok, "{text}");
    assert!(
        text.contains(
            "above the 0.10 GiB a rank may use (parallel.memory_per_rank). Run on at least 7 ranks"
        ),
        "{text}"
    );
    // On two ranks (as `check` under mpirun sees it), past the 32-bit counts of the
    // all-to-all that takes snapshots to their writers.
    let case3 = root().join("cases/dam_break_3d.toml");
    let o = Command::new(bin())
        .args([
            "check",
            case3.to_str().unwrap(),
            "--set",
            "particles.spacing=0.0002",
        ])
        .args(["--set", "parallel.memory_per_rank=1000"])
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .output()
        .expect("cannot start mpsflow");
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{text}");
    assert!(
        text.contains("past the 2147483647 that MPI's 32-bit counts address. Run on at least"),
        "{text}"
    );
    let (ok, text) = mpsflow(&["check", case, "--set", "parallel.memory_per_rank=-1"]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("`parallel.memory_per_rank` must be a memory > 0 in GiB, got -1"),
        "{text}"
    );
}
