//! The command line and the case format: validation messages, overrides, output safety.

mod common;
use common::*;

use mpsflow::config::Case;

fn base_case() -> String {
    std::fs::read_to_string(root().join("cases/dam_break_2d.toml")).unwrap()
}

#[test]
fn unknown_key_is_rejected_with_its_name() {
    let text = base_case().replace("cfl = 0.2", "cfl = 0.2\nclf = 0.3");
    let e = Case::from_str_with(&text, &[]).unwrap_err().to_string();
    assert!(e.contains("unknown field `clf`"), "{e}");
}

#[test]
fn malformed_toml_is_rejected() {
    let e = Case::from_str_with("version = 1\nname = ", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("case file is not valid"), "{e}");
}

#[test]
fn impossible_values_name_the_key() {
    let cases = [
        (
            "particles.spacing=-0.01",
            "`particles.spacing` must be a positive length",
        ),
        (
            "fluid.0.density=0",
            "`fluid[0].density` must be a positive density",
        ),
        ("region.0.fluid=\"oil\"", "unknown fluid \"oil\""),
        ("region.0.lo=[1.0,1.0]", "box needs lo < hi"),
        (
            "walls.faces=[\"-q\"]",
            "unknown variant `-q`, expected one of `-x`, `+x`, `-y`, `+y`, `-z`, `+z`\nin `walls.faces`",
        ),
        ("walls.faces=[\"-z\"]", "unknown face \"-z\" for a 2D case"),
        ("particles.lattice=\"hcp\"", "\"hcp\" is not a 2D lattice"),
        ("dim=4", "`dim` must be 2 or 3"),
        ("time.cfl=2.0", "`time.cfl` must be <= 1"),
        (
            "pressure.gamma_dt=0",
            "`pressure.gamma_dt` must be a time step > 0",
        ),
        ("shifting.dt=-1e-3", "`shifting.dt` must be a time step > 0"),
        (
            "walls.surface=\"wet\"",
            "unknown variant `wet`, expected `count` or `fluid_side`",
        ),
        (
            "physics.viscosity_mean=\"geometric\"",
            "unknown variant `geometric`, expected `harmonic` or `arithmetic`\nin `physics.viscosity_mean`",
        ),
        (
            "physics.viscous_stress=\"symmetric\"",
            "unknown variant `symmetric`, expected `laplacian` or `full`\nin `physics.viscous_stress`",
        ),
        (
            "shifting.velocity=\"interpolate\"",
            "unknown variant `interpolate`, expected `carry` or `taylor`\nin `shifting.velocity`",
        ),
        (
            "surface_tension.curvature=\"exact\"",
            "unknown variant `exact`, expected `corrected` or `morris`\nin `surface_tension.curvature`",
        ),
    ];
    for (set, want) in cases {
        let e = Case::from_str_with(&base_case(), &[set.to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(want),
            "--set {set}: got \"{e}\", want \"{want}\""
        );
    }
}

#[test]
fn set_overrides_nested_keys_and_list_elements() {
    let sets = [
        "particles.spacing=0.002".to_string(),
        "time.end=0.1".to_string(),
        "fluid.0.density=998.0".to_string(),
        "pressure.gamma=0.02".to_string(),
    ];
    let c = Case::from_str_with(&base_case(), &sets).unwrap();
    assert_eq!(c.particles.spacing, 0.002);
    assert_eq!(c.time.end, 0.1);
    assert_eq!(c.fluids[0].density, 998.0);
    assert_eq!(c.pressure.gamma, 0.02);
    let e = Case::from_str_with(&base_case(), &["fluid.3.density=1".to_string()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("index 3 is past the end"), "{e}");
}

#[test]
fn gamma_scales_with_the_square_of_the_step_below_gamma_dt_and_stays_at_most_one() {
    let unset = base_case().replace("gamma_dt = 1.0e-3", "");
    let c = Case::from_str_with(&unset, &["pressure.gamma=0.01".to_string()]).unwrap();
    assert_eq!(
        c.pressure.gamma_at(1e-4),
        0.01,
        "unset: gamma at every step"
    );
    assert!(!c.to_toml().unwrap().contains("gamma_dt"));
    let c = Case::from_str_with(
        &base_case(),
        &[
            "pressure.gamma=0.01".to_string(),
            "pressure.gamma_dt=1e-3".to_string(),
        ],
    )
    .unwrap();
    assert_eq!(c.pressure.gamma_at(1e-3), 0.01);
    assert!((c.pressure.gamma_at(2.5e-4) - 0.01 / 16.0).abs() < 1e-15);
    assert_eq!(c.pressure.gamma_at(1.0), 1.0);
    assert!(c.to_toml().unwrap().contains("gamma_dt = 0.001"));
}

#[test]
fn the_shift_scales_with_the_step_below_shifting_dt_and_never_exceeds_the_coefficient() {
    let c = Case::from_str_with(&base_case(), &["shifting.coefficient=0.4".to_string()]).unwrap();
    assert_eq!(
        c.shifting.coefficient_at(1e-4),
        0.4,
        "unset: A at every step"
    );
    assert!(!c.to_toml().unwrap().contains("[shifting]\ndt"));
    let c = Case::from_str_with(
        &base_case(),
        &[
            "shifting.coefficient=0.4".to_string(),
            "shifting.dt=2e-3".to_string(),
        ],
    )
    .unwrap();
    assert_eq!(c.shifting.coefficient_at(2e-3), 0.4);
    assert!((c.shifting.coefficient_at(5e-4) - 0.1).abs() < 1e-15);
    assert_eq!(c.shifting.coefficient_at(1.0), 0.4);
    let text = c.to_toml().unwrap();
    let c2 = Case::from_str_with(&text, &[]).unwrap();
    assert_eq!(c2.shifting.dt, Some(2e-3), "{text}");
}

#[test]
fn written_case_reloads_identically() {
    let c = Case::from_str_with(&base_case(), &[]).unwrap();
    let text = c.to_toml().unwrap();
    let c2 = Case::from_str_with(&text, &[]).unwrap();
    assert_eq!(text, c2.to_toml().unwrap());
    assert!(
        text.contains("surface_density"),
        "defaults are filled in:\n{text}"
    );
}

#[test]
fn the_surface_correction_defaults_by_dimension_and_is_written_out() {
    let case = |f: &str, sets: &[&str]| {
        let text = std::fs::read_to_string(root().join("cases").join(f)).unwrap();
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        Case::from_str_with(&text, &sets).unwrap()
    };
    let two = case("dam_break_2d.toml", &[]);
    let three = case("dam_break_3d.toml", &[]);
    assert!(two.surface_correction() && !three.surface_correction());
    assert!(two.to_toml().unwrap().contains("surface_correction = true"));
    assert!(three
        .to_toml()
        .unwrap()
        .contains("surface_correction = false"));
    let set = case("dam_break_3d.toml", &["pressure.surface_correction=true"]);
    assert!(set.surface_correction(), "an explicit value wins");
}

#[test]
fn check_prints_counts_and_limits() {
    let case = root().join("cases/dam_break_2d.toml");
    let (ok, out) = mpsflow(&["check", case.to_str().unwrap()]);
    assert!(ok, "{out}");
    for want in [
        "fluid water",
        "wall",
        "dummy",
        "memory estimate",
        "body force",
        "derived dt",
        "n0 = 8.1746",
    ] {
        assert!(out.contains(want), "missing \"{want}\" in:\n{out}");
    }
}

/// Output into a pipe that is closed early (`mpsflow check CASE | head`) ends the process
/// with SIGPIPE's exit code and no panic message.
#[test]
fn a_closed_output_pipe_ends_check_quietly() {
    let mut child = std::process::Command::new(bin())
        .args([
            "check",
            root().join("cases/dam_break_2d.toml").to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("mpsflow starts");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("mpsflow ends");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(141), "{stderr}");
}

/// The output of `mpsflow check` on a case of cases/ with `--set`s; panics if it fails.
fn check_output(case: &str, sets: &[&str]) -> String {
    let path = root().join("cases").join(case);
    let mut args = vec!["check", path.to_str().unwrap_or_default()];
    for s in sets {
        args.extend(["--set", s]);
    }
    let (ok, out) = mpsflow(&args);
    assert!(ok, "{out}");
    out
}

#[test]
fn check_says_which_preconditioners_give_the_same_bits_on_any_number_of_ranks() {
    let line = |sets: &[&str]| {
        let out = check_output("dam_break_2d.toml", sets);
        out.lines()
            .find(|l| l.starts_with("CG: "))
            .unwrap_or_else(|| panic!("no CG line in:\n{out}"))
            .to_string()
    };
    let any = "bit-identical on any number of ranks and threads";
    // The default, `auto`, is two_level_additive on this small case, and says why.
    let default = line(&[]);
    assert!(default.contains(any), "{default}");
    assert!(
        default.contains("two_level_additive (auto, 4.126e3 particles: below 3e5 particles)"),
        "{default}"
    );
    let amg = line(&["pressure.preconditioner=\"boomeramg\""]);
    assert!(amg.contains("depend on the number of ranks"), "{amg}");
    let additive = line(&["pressure.preconditioner=\"two_level_additive\""]);
    assert!(additive.contains(any), "{additive}");
    let local = line(&["pressure.preconditioner=\"two_level\""]);
    assert!(local.contains("depend on the number of ranks"), "{local}");
    let f64_sums = line(&["pressure.reproducible=false"]);
    assert!(
        f64_sums.contains("for a given number of ranks"),
        "{f64_sums}"
    );
}

/// Walls keep the compression part of their number-density term only where the free
/// surface is judged (void within the domain), unless `walls.suction` is set; in a closed
/// domain that particles fill (no judgement) they pull, as seed eq. 9 has it.
#[test]
fn walls_pull_only_without_a_free_surface_or_with_suction() {
    let line = |case: &str, sets: &[&str]| {
        check_output(case, sets)
            .lines()
            .find(|l| l.starts_with("walls:"))
            .unwrap_or_default()
            .to_string()
    };
    let free = line("dam_break_2d.toml", &[]);
    assert!(free.contains("compression part only"), "{free}");
    let forced = line("dam_break_2d.toml", &["walls.suction=true"]);
    assert!(
        forced.contains("deficit pulls") && forced.contains("walls.suction = true"),
        "{forced}"
    );
    let filled = line("hysing_2d.toml", &[]);
    assert!(
        filled.contains("deficit pulls") && filled.contains("particles fill"),
        "{filled}"
    );
}

/// `check` names the pair mean of the viscosities where the fluids' dynamic viscosities
/// differ, with the viscosity the viscous limit takes, and the limit follows the mean.
#[test]
fn check_prints_the_viscosity_mean_and_its_viscous_limit() {
    let run = |case: &str, sets: &[&str]| {
        let out = check_output(case, sets);
        let pick = |start: &str| {
            out.lines()
                .find(|l| l.trim_start().starts_with(start))
                .unwrap_or_default()
                .to_string()
        };
        (pick("viscosity between fluids"), pick("viscous "))
    };
    let (harm, limit_h) = run("hysing_2d.toml", &[]);
    assert!(
        harm.contains("harmonic mean") && harm.contains("1.4091e-2"),
        "{harm}"
    );
    let (arith, limit_a) = run("hysing_2d.toml", &["physics.viscosity_mean=\"arithmetic\""]);
    assert!(
        arith.contains("arithmetic mean") && arith.contains("3.2500e-2"),
        "{arith}"
    );
    // viscous d_p^2 / nu: the case's 0.25 * 0.025^2 / 0.014091 and / 0.0325.
    let secs = |l: &str| -> f64 {
        l.split_whitespace()
            .nth(1)
            .unwrap_or_default()
            .parse()
            .unwrap_or(0.0)
    };
    // (printed to four digits)
    assert!((secs(&limit_h) / 1.1089e-2 - 1.0).abs() < 1e-3, "{limit_h}");
    assert!((secs(&limit_a) / 4.8077e-3 - 1.0).abs() < 1e-3, "{limit_a}");
    let (one, _) = run("dam_break_2d.toml", &[]);
    assert!(one.is_empty(), "one fluid: {one}");
    // The stress of the viscous term: the case's full stress, and the Laplacian on request.
    let stress = |sets: &[&str]| -> String {
        check_output("hysing_2d.toml", sets)
            .lines()
            .find(|l| l.starts_with("stress of the viscous term"))
            .unwrap_or_default()
            .to_string()
    };
    let full = stress(&[]);
    assert!(full.contains("grad u^T"), "{full}");
    let lap = stress(&["physics.viscous_stress=\"laplacian\""]);
    assert!(lap.contains("the Laplacian alone"), "{lap}");
}

#[test]
fn bad_case_exits_nonzero_and_writes_nothing() {
    let out = out_dir("bad_case");
    let case = root().join("cases/dam_break_2d.toml");
    let (ok, text) = mpsflow(&[
        "run",
        case.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--set",
        "particles.spacing=0",
    ]);
    assert!(!ok);
    assert!(text.contains("particles.spacing"), "{text}");
    assert!(!out.exists(), "output was written for a bad case");
}

#[test]
fn existing_output_is_not_overwritten_without_force() {
    let out = out_dir("no_overwrite");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "precious").unwrap();
    let case = root().join("cases/hydrostatic_2d.toml");
    let args = |force: bool| {
        let mut a = vec![
            "run".to_string(),
            case.to_str().unwrap().to_string(),
            "--out".into(),
            out.to_str().unwrap().to_string(),
            "--quiet".into(),
            "--set".into(),
            "time.end=0.005".into(),
        ];
        if force {
            a.push("--force".into());
        }
        a
    };
    let a = args(false);
    let (ok, text) = mpsflow(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert!(!ok);
    assert!(text.contains("pass --force"), "{text}");
    let a = args(true);
    let (ok, text) = mpsflow(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert!(ok, "{text}");
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "precious"
    );
    for f in [
        "case.toml",
        "stats.csv",
        "snapshots.xdmf",
        "summary.toml",
        "snapshots/snap_000000.h5",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let stats = read_stats(&out);
    for col in [
        "step",
        "time",
        "dt",
        "cg_iterations",
        "cg_residual",
        "max_speed",
        "kinetic_energy",
        "particles",
    ] {
        assert!(stats.contains_key(col), "stats.csv lacks {col}");
    }
    let snaps = snapshots(&out);
    let last = snaps.last().unwrap();
    assert!((last.time - 0.005).abs() < 1e-12);
    assert!(
        last.id.windows(2).all(|w| w[0] < w[1]),
        "snapshot not ordered by id"
    );
    assert_eq!(last.position.len(), 2 * last.id.len());
    assert!(last.kind.contains(&1) && last.kind.contains(&2));
    assert!(last
        .fluid
        .iter()
        .zip(&last.kind)
        .all(|(&f, &k)| (k == 0) == (f >= 0)));
    let xdmf = std::fs::read_to_string(out.join("snapshots.xdmf")).unwrap();
    assert_eq!(xdmf.matches("<Grid Name=\"snapshots/").count(), snaps.len());
    // Every HDF5 path the index names exists, with a dataset of the named size.
    for item in xdmf.split("Format=\"HDF\">").skip(1) {
        let path = item.split('<').next().unwrap();
        let (file, dataset) = path.split_once(":/").unwrap();
        let f = hdf5::File::open(out.join(file)).unwrap();
        assert!(f.dataset(dataset).is_ok(), "{path} missing");
    }
}

#[test]
fn runs_under_mpirun_with_one_rank() {
    let out = out_dir("mpirun_np1");
    let case = root().join("cases/hydrostatic_2d.toml");
    let (ok, text) = mpirun(
        1,
        &[
            "run",
            case.to_str().unwrap(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "time.end=0.01",
        ],
    );
    assert!(ok, "{text}");
    assert!(text.contains("ranks: 1,"), "{text}");
}

#[test]
fn results_do_not_depend_on_thread_count() {
    // 14,441 particles: several 4096-row chunks in every parallel sum.
    let case = root().join("cases/dam_break_2d.toml");
    let mut stats = Vec::new();
    for t in ["1", "2"] {
        let out = out_dir(&format!("threads_{t}"));
        let (ok, text) = mpsflow(&[
            "run",
            case.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--threads",
            t,
            "--set",
            "time.end=0.03",
            "--set",
            "particles.spacing=0.002",
        ]);
        assert!(ok, "{text}");
        stats.push(std::fs::read_to_string(out.join("stats.csv")).unwrap());
    }
    assert_eq!(stats[0], stats[1], "1 and 2 threads differ");
}

/// Runs `mpsflow run` on a case with overrides; returns (success, output, out dir).
fn run_with(case: &str, name: &str, sets: &[&str]) -> (bool, String, std::path::PathBuf) {
    let out = out_dir(name);
    let case = root().join("cases").join(case);
    let mut args = vec![
        "run".to_string(),
        case.to_str().unwrap().to_string(),
        "--out".into(),
        out.to_str().unwrap().to_string(),
        "--quiet".into(),
    ];
    for s in sets {
        args.push("--set".into());
        args.push(s.to_string());
    }
    let (ok, text) = mpsflow(&args.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    (ok, text, out)
}

#[test]
fn blow_up_is_stopped_with_a_diagnosis_and_a_final_snapshot() {
    let (ok, text, out) = run_with(
        "dam_break_2d.toml",
        "blow_up",
        // Without the collision model, which keeps this run stable to 0.2 s (without its
        // overlap push alone the run once collapsed too, but by its last bits only: it has
        // reached the end since the cell search's neighbour order changed). With the former wall judgement and
        // Jacobi's CG, under which the step collapses within 0.03 s (with the default
        // "fluid_side" or two_level_additive a particle leaves through the open top first,
        // the error that `particle_leaving_through_an_open_face_is_an_error_naming_it` covers).
        &[
            "pressure.preconditioner=\"jacobi\"",
            "pressure.gradient=\"consistent\"",
            "collision.enabled=false",
            "walls.surface=\"count\"",
            "time.end=0.2",
        ],
    );
    assert!(!ok, "the unstable run did not fail:\n{text}");
    assert!(text.contains("fell below time.dt_min"), "{text}");
    // Without an acceleration limit the message names it as the remedy.
    assert!(text.contains("or set time.acceleration = 0.15"), "{text}");
    // No gas: no word of the gas's remedy.
    assert!(!text.contains("Where a gas sheds"), "{text}");
    assert!(!text.contains("This tank is open"), "{text}");
    let snaps = snapshots(&out);
    let last = snaps.last().unwrap();
    assert!(
        last.time > 0.0 && last.time < 0.2,
        "no diagnostic snapshot: {}",
        last.time
    );
    assert!(read_stats(&out)["step"].len() > 1);
}

#[test]
fn a_speed_above_the_bound_stops_the_run_with_a_diagnostic_snapshot() {
    // The dam-break front passes 1 m/s at t = 0.05 s: with time.max_speed = 1 that is
    // taken for a blow-up, and the run stops naming the particle, with the state kept.
    let (ok, text, out) = run_with("dam_break_2d.toml", "speed_bound", &["time.max_speed=1.0"]);
    assert!(!ok, "the run did not stop:\n{text}");
    assert!(
        text.contains("above time.max_speed 1.000e0 m/s") && text.contains("particle id"),
        "{text}"
    );
    let snaps = snapshots(&out);
    let last = snaps.last().unwrap();
    let d = last.dim;
    let vmax = (0..last.kind.len())
        .filter(|&i| last.kind[i] == 0)
        .map(|i| {
            (0..d)
                .map(|k| last.velocity[i * d + k].powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    assert!(
        vmax > 1.0,
        "the final snapshot is not the failing state: {vmax} m/s"
    );
}

#[test]
fn particle_leaving_through_an_open_face_is_an_error_naming_it() {
    let (ok, text, _) = run_with(
        "hydrostatic_2d.toml",
        "open_floor",
        &["walls.faces=[\"-x\", \"+x\"]", "time.end=0.5"],
    );
    assert!(!ok);
    assert!(
        text.contains("left the domain through the open face -y") && text.contains("particle id"),
        "{text}"
    );
}

#[test]
fn cg_not_converging_is_an_error_with_the_fix() {
    let (ok, text, _) = run_with(
        "hydrostatic_2d.toml",
        "cg_limit",
        &["pressure.max_iterations=2", "time.end=0.01"],
    );
    assert!(!ok);
    assert!(
        text.contains("pressure solve did not converge")
            && text.contains("pressure.max_iterations"),
        "{text}"
    );
}

#[test]
fn pnd_source_clamping_and_compressibility_run() {
    let (ok, text, out) = run_with(
        "hydrostatic_2d.toml",
        "pnd_source",
        &[
            "pressure.source=\"pnd\"",
            "pressure.gamma=0.2",
            "pressure.clamp_negative=true",
            "pressure.compressibility=1e-9",
            "time.end=0.1",
        ],
    );
    assert!(ok, "{text}");
    let last = snapshots(&out).pop().unwrap();
    let fluid_p: Vec<f64> = (0..last.kind.len())
        .filter(|&i| last.kind[i] == 0)
        .map(|i| last.pressure[i])
        .collect();
    assert!(
        fluid_p.iter().all(|p| *p >= 0.0),
        "clamped pressure is negative"
    );
    let pmax = fluid_p.iter().cloned().fold(0.0, f64::max);
    // Bottom pressure of a 0.2 m column is about 1960 Pa; the PND source must build it.
    assert!(pmax > 1000.0 && pmax < 10_000.0, "bottom pressure {pmax}");
}

/// Runs cases/channel_2d.toml; its last snapshot, the fluid particles in it and their mean
/// vertical velocity.
fn falling_film(name: &str, sets: &[&str]) -> (Snapshot, Vec<usize>, f64) {
    let (ok, text, out) = run_with("channel_2d.toml", name, sets);
    assert!(ok, "{text}");
    let last = snapshots(&out).pop().expect("snapshot");
    let d = last.dim;
    let fluid: Vec<usize> = (0..last.kind.len())
        .filter(|&i| last.kind[i] == 0)
        .collect();
    let mean = fluid.iter().map(|&i| last.velocity[i * d + 1]).sum::<f64>() / fluid.len() as f64;
    (last, fluid, mean)
}

#[test]
fn falling_film_on_a_periodic_axis_follows_the_stokes_layer() {
    // cases/channel_2d.toml: mean velocity g t (1 - c sqrt(nu t) / h), c = 4 / (3 sqrt(pi)).
    let (last, fluid, mean) = falling_film("channel", &[]);
    let d = last.dim;
    assert_eq!(fluid.len(), 12 * 40, "fluid particles lost or gained");
    let (g, nu, h, t) = (9.81, 1.0e-4, 0.012, last.time);
    let c = 4.0 / (3.0 * std::f64::consts::PI.sqrt());
    let want = -g * t * (1.0 - c * (nu * t).sqrt() / h);
    let err = (mean - want).abs() / want.abs();
    eprintln!(
        "falling film at t = {t}: mean v_y {mean:.5} m/s, Stokes layer {want:.5} m/s ({:.2}%)",
        100.0 * err
    );
    assert!(err < 0.05, "mean velocity {mean} against {want}");
    // Every particle is back inside [0, 0.04) along the periodic axis.
    for &i in &fluid {
        let y = last.position[i * d + 1];
        assert!((0.0..0.04 + 1e-3).contains(&y), "y = {y}");
    }
}

#[test]
fn a_free_slip_wall_lets_the_film_fall_freely() {
    // cases/channel_2d.toml with the wall at x = 0 free-slip: no Stokes layer, so the film
    // falls at g t (the no-slip film above lags by 4/(3 sqrt(pi)) sqrt(nu t)/h = 3.4%).
    let (last, fluid, mean) = falling_film("channel_slip", &["walls.slip=[\"-x\", \"+x\"]"]);
    let d = last.dim;
    let t = last.time;
    let want = -9.81 * t;
    let err = (mean - want).abs() / want.abs();
    eprintln!(
        "free-slip film at t = {t}: mean v_y {mean:.5} m/s, free fall {want:.5} m/s ({:.3}%)",
        100.0 * err
    );
    assert!(err < 0.005, "mean velocity {mean} against free fall {want}");
    // The tangential velocity is uniform across the film: no boundary layer at the wall.
    let (mut near, mut far) = (Vec::new(), Vec::new());
    for &i in &fluid {
        let x = last.position[i * d];
        if x < 0.002 {
            near.push(last.velocity[i * d + 1]);
        } else if x > 0.004 && x < 0.008 {
            far.push(last.velocity[i * d + 1]);
        }
    }
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let lag = (avg(&near) - avg(&far)).abs() / avg(&far).abs();
    assert!(lag < 0.005, "the wall layer lags the bulk by {lag}");
    // (A slip face without a wall: tests/bad_cases/bad_slip_face.toml.)
}

#[test]
fn periodic_axes_are_checked() {
    let case = root().join("cases/channel_2d.toml");
    let (ok, text) = mpsflow(&[
        "check",
        case.to_str().unwrap(),
        "--set",
        "walls.faces=[\"-x\", \"-y\"]",
    ]);
    assert!(!ok);
    assert!(
        text.contains("axis y is periodic, but walls.faces puts a wall"),
        "{text}"
    );
    let (ok, text) = mpsflow(&[
        "check",
        case.to_str().unwrap(),
        "--set",
        "domain.hi=[0.012, 0.0405]",
    ]);
    assert!(!ok);
    assert!(
        text.contains("whole number of lattice periods") && text.contains("domain.hi.1"),
        "{text}"
    );
}

#[test]
fn fast_sums_run_and_stay_close_to_reproducible_ones() {
    let (ok, text, out) = run_with(
        "dam_break_2d.toml",
        "fast_sums",
        &[
            "pressure.reproducible=false",
            "time.max_steps=40",
            "time.end=1",
        ],
    );
    assert!(ok, "{text}");
    let (ok, text, exact) = run_with(
        "dam_break_2d.toml",
        "exact_sums",
        &["time.max_steps=40", "time.end=1"],
    );
    assert!(ok, "{text}");
    let a = read_stats(&out);
    let b = read_stats(&exact);
    let (ka, kb) = (a["kinetic_energy"][40], b["kinetic_energy"][40]);
    // Different rounding of the dot products only: the same flow to solver tolerance.
    assert!((ka - kb).abs() <= 1e-6 * kb, "{ka} vs {kb}");
}

/// `gas = "void"`: the fluid's region holds no particles, the liquid beside it has a free
/// surface, and the run is the same, bit for bit, as the case without that fluid.
#[test]
fn a_void_gas_costs_nothing_and_matches_the_case_without_it() {
    let faces = "walls.faces=[\"-x\", \"+x\", \"-y\", \"+y\"]";
    let fluids = "fluid=[{name = \"water\", density = 1000.0, viscosity = 1.0e-6}, \
                  {name = \"air\", density = 1.2, viscosity = 1.5e-5, gas = true}]";
    let regions =
        "region=[{fluid = \"air\", shape = \"box\", lo = [0.0, 0.0], hi = [0.584, 0.35]}, \
                   {fluid = \"water\", shape = \"box\", lo = [0.0, 0.0], hi = [0.146, 0.292]}]";
    let end = "time.end=0.02";
    let (ok, text, void) = run_with(
        "dam_break_2d.toml",
        "void_gas",
        &[faces, fluids, regions, "fluid.1.gas=\"void\"", end],
    );
    assert!(ok, "{text}");
    let (ok, text, plain) = run_with("dam_break_2d.toml", "void_plain", &[faces, end]);
    assert!(ok, "{text}");
    let s = |d: &std::path::Path| std::fs::read_to_string(d.join("stats.csv")).unwrap();
    assert_eq!(s(&void), s(&plain), "a void fluid changed the run");
    let last = snapshots(&void).pop().unwrap();
    assert!(
        last.fluid.iter().all(|&f| f <= 0),
        "a particle of the void fluid"
    );
    let written = std::fs::read_to_string(void.join("case.toml")).unwrap();
    assert!(written.contains("gas = \"void\""), "{written}");
    // The same case with air particles has them.
    let case = root().join("cases/dam_break_2d.toml");
    let (ok, text) = mpsflow(&[
        "check",
        case.to_str().unwrap(),
        "--set",
        faces,
        "--set",
        fluids,
        "--set",
        regions,
    ]);
    assert!(
        ok && text.contains("fluid air                     11630"),
        "{text}"
    );
    let e = Case::from_str_with(&base_case(), &["fluid.0.gas=\"vacuum\"".to_string()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("expected true, false or \"void\""), "{e}");
    // A tension that would face the void under CSF is refused, not lost; so is an
    // interface with a void.
    let sets = |more: &[&str]| -> Vec<String> {
        [faces, fluids, regions, "fluid.1.gas=\"void\""]
            .iter()
            .chain(more)
            .map(|s| s.to_string())
            .collect()
    };
    let e = Case::from_str_with(&base_case(), &sets(&["fluid.0.surface_tension=0.072"]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"csf\" needs the fluid on the other side"),
        "{e}"
    );
    let three = "fluid=[{name = \"water\", density = 1000.0, viscosity = 1.0e-6, surface_tension = 0.072}, \
                 {name = \"air\", density = 1.2, viscosity = 1.5e-5, gas = \"void\"}, \
                 {name = \"oil\", density = 900.0, viscosity = 1.0e-5}]";
    let e = Case::from_str_with(&base_case(), &sets(&[three]))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("puts no force on a liquid's surface against the void \"air\""),
        "{e}"
    );
    let itf = "interface=[{fluids = [\"water\", \"air\"], tension = 0.07}]";
    let e = Case::from_str_with(&base_case(), &sets(&[itf]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("names the void \"air\""), "{e}");
}

/// The higher-order PPE Laplacian holds the tank at rest: the bottom pressure is rho g H.
#[test]
fn higher_order_laplacian_holds_the_hydrostatic_pressure() {
    let (ok, text, out) = run_with(
        "hydrostatic_2d.toml",
        "higher_order",
        &["pressure.laplacian=\"higher_order\"", "time.end=0.2"],
    );
    assert!(ok, "{text}");
    let stats = read_stats(&out);
    // After the start-up (0.145 m/s at t = 0.017 s with either Laplacian), the standard
    // one's tank stays below 0.03 m/s from t = 0.1 s to 0.2 s.
    let umax = (0..stats["time"].len())
        .filter(|&k| stats["time"][k] >= 0.1)
        .map(|k| stats["max_speed"][k])
        .fold(0.0, f64::max);
    assert!(umax < 0.06, "max speed {umax} m/s after t = 0.1 s");
    let last = snapshots(&out).pop().unwrap();
    let pmax = (0..last.kind.len())
        .filter(|&i| last.kind[i] == 0)
        .map(|i| last.pressure[i])
        .fold(0.0, f64::max);
    // Bottom of a 0.2 m column: about 1960 Pa.
    assert!(pmax > 1500.0 && pmax < 2500.0, "bottom pressure {pmax}");
}

#[test]
fn the_run_reaches_time_end_without_a_sliver_of_a_step() {
    // dt = dt_max = 1e-3 s at rest; time.end = 0.0101 s is ten steps and a tenth. The last
    // two steps share what is left (a step of 1e-4 s would kick the particles through the
    // PPE's number-density source, which scales as 1/dt^2).
    let out = out_dir("no_sliver");
    run_case("hydrostatic_2d.toml", &out, &["time.end=0.0101"]);
    let s = read_stats(&out);
    let (t, dt) = (&s["time"], &s["dt"]);
    let n = t.len();
    assert!((t[n - 1] - 0.0101).abs() < 1e-12, "ends at {}", t[n - 1]);
    let full = dt[1];
    assert!((full - 1e-3).abs() < 1e-15, "dt {full}");
    for (k, d) in dt.iter().enumerate().skip(1) {
        assert!(*d >= 0.5 * full, "step {k}: dt {d} after {full}");
    }
    assert!((dt[n - 1] - 5.5e-4).abs() < 1e-12 && (dt[n - 2] - 5.5e-4).abs() < 1e-12);
    // The summary counts the steps by the limit that set them: nine of dt_max, the last
    // two cut to reach the end.
    let summary: toml::Table =
        toml::from_str(&std::fs::read_to_string(out.join("summary.toml")).expect("summary.toml"))
            .expect("summary.toml parses");
    let limits = summary["step_limits"].as_table().expect("step_limits");
    let steps = |k: &str| limits[k]["steps"].as_integer().expect("steps");
    let secs = |k: &str| limits[k]["simulated_seconds"].as_float().expect("seconds");
    assert_eq!(limits.len(), 2, "{limits:?}");
    assert_eq!((steps("dt_max"), steps("end")), (9, 2));
    assert!((secs("dt_max") - 9e-3).abs() < 1e-12 && (secs("end") - 1.1e-3).abs() < 1e-12);
}

#[test]
fn the_two_level_preconditioners_solve_the_same_flow_in_fewer_iterations() {
    // The Hysing bubble at h = 1/40 (density ratio 10), 30 steps, on one rank and on two.
    let sets = ["particles.spacing=0.025", "time.max_steps=30"];
    let run = |pc: &str, np: usize| {
        let out = out_dir(&format!("precond_{pc}_{np}"));
        let pre = format!("pressure.preconditioner=\"{pc}\"");
        let mut all: Vec<&str> = sets.to_vec();
        all.push(&pre);
        run_case_np(np, "hysing_2d.toml", &out, &all);
        let s = read_stats(&out);
        let it = &s["cg_iterations"];
        let mean = it[1..].iter().sum::<f64>() / (it.len() - 1) as f64;
        (mean, snapshots(&out).pop().unwrap())
    };
    let (it_j, snap_j) = run("jacobi", 1);
    // Fewest-iterations factor each must reach against Jacobi.
    for (pc, factor) in [("two_level", 3.0), ("two_level_additive", 2.0)] {
        for np in [1, 2] {
            let (it_t, snap_t) = run(pc, np);
            eprintln!("{pc} on {np} rank(s): {it_t:.1} iterations a step, Jacobi {it_j:.1}");
            assert!(
                factor * it_t < it_j,
                "{pc} on {np} rank(s): {it_t} iterations a step against Jacobi {it_j}"
            );
            // Both solve to the tolerance: the particles end where they did with Jacobi.
            assert_eq!(snap_j.id, snap_t.id);
            let dp = 0.025;
            let dx = snap_j
                .position
                .iter()
                .zip(&snap_t.position)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            assert!(
                dx < 1e-6 * dp,
                "{pc} on {np} rank(s): positions differ by {dx}"
            );
        }
    }
}

#[test]
fn shifting_dt_scales_the_shift_of_a_run() {
    // The Hysing bubble at h = 1/40 (shifting A = 0.1), 20 steps: with shifting.dt far above
    // the step the shift all but vanishes, and the particles end where they do with shifting
    // off; with shifting.dt at or below the step the run is the one with A at every step.
    let run = |name: &str, sets: &[&str]| {
        let out = out_dir(&format!("shift_dt_{name}"));
        let mut all = vec!["particles.spacing=0.025", "time.max_steps=20"];
        all.extend_from_slice(sets);
        run_case("hysing_2d.toml", &out, &all);
        snapshots(&out).pop().unwrap()
    };
    let on = run("on", &[]);
    let off = run("off", &["shifting.model=\"off\""]);
    let far = run("far", &["shifting.dt=1e3"]);
    let near = run("near", &["shifting.dt=1e-9"]);
    // Largest coordinate difference, particles matched by id.
    let diff = |a: &Snapshot, b: &Snapshot| {
        let d = a.dim;
        let by_id = |s: &Snapshot| {
            let mut k: Vec<usize> = (0..s.id.len()).collect();
            k.sort_by_key(|&i| s.id[i]);
            k
        };
        let (ka, kb) = (by_id(a), by_id(b));
        assert_eq!(ka.len(), kb.len());
        let mut m = 0.0f64;
        for (&i, &j) in ka.iter().zip(&kb) {
            assert_eq!(a.id[i], b.id[j]);
            for c in 0..d {
                m = m.max((a.position[i * d + c] - b.position[j * d + c]).abs());
            }
        }
        m
    };
    let (d_on, d_far) = (diff(&on, &off), diff(&far, &off));
    assert!(
        d_on > 1e-4 * 0.025,
        "shifting moved the particles by {d_on}"
    );
    assert!(d_far < 1e-3 * d_on, "{d_far} against {d_on}");
    assert_eq!(diff(&near, &on), 0.0);
}

#[test]
fn check_says_whether_the_gas_is_smoothed() {
    let off = check_output("bubble_2d.toml", &[]);
    assert!(!off.contains("gas smoothing"), "{off}");
    let on = check_output(
        "bubble_2d.toml",
        &[
            "gas_smoothing.model=\"xsph\"",
            "gas_smoothing.coefficient=0.2",
        ],
    );
    assert!(
        on.contains("gas smoothing: xsph, each gas particle's velocity moves toward its fluid neighbours' weighted mean by the share 0.2 per step"),
        "{on}"
    );
    let timed = check_output(
        "bubble_2d.toml",
        &["gas_smoothing.model=\"xsph\"", "gas_smoothing.dt=4e-4"],
    );
    assert!(
        timed.contains("by the share 0.1 min(dt / 4e-4 s, 1) per step (the rate 250 per second)"),
        "{timed}"
    );
}
