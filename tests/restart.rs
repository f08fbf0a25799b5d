//! Checkpoint and restart: a restarted run continues bit for bit as the uninterrupted one,
//! on the same or another number of ranks; bad checkpoints are refused clearly.

mod common;
use common::*;

use std::path::{Path, PathBuf};

const STEPS: &str = "time.max_steps=60";
const CKPT: &str = "output.checkpoint_interval=0.002";
const OUT: &str = "output.interval=0.001";

fn checkpoints(out: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(out.join("checkpoints"))
        .expect("checkpoints/")
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

/// Runs `mpsflow run` with `--restart` on `np` ranks; (success, output).
fn restart(np: usize, case: &str, ckpt: &Path, out: &Path, sets: &[&str]) -> (bool, String) {
    let case = root().join("cases").join(case);
    let mut args: Vec<String> = vec![
        "run".into(),
        case.to_str().unwrap().into(),
        "--out".into(),
        out.to_str().unwrap().into(),
        "--quiet".into(),
        "--restart".into(),
        ckpt.to_str().unwrap().into(),
    ];
    for s in sets {
        args.push("--set".into());
        args.push(s.to_string());
    }
    let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    if np > 1 {
        let mut a2 = a.clone();
        a2.extend(["--threads", "1"]);
        mpirun(np, &a2)
    } else {
        mpsflow(&a)
    }
}

fn last_snapshot_equal(a: &Path, b: &Path) {
    let sa = snapshots(a);
    let sb = snapshots(b);
    let (x, y) = (sa.last().unwrap(), sb.last().unwrap());
    assert_eq!(x.time.to_bits(), y.time.to_bits(), "final times differ");
    assert_eq!(x.id, y.id);
    for (k, (p, q)) in x.position.iter().zip(&y.position).enumerate() {
        assert_eq!(p.to_bits(), q.to_bits(), "position {k}: {p} against {q}");
    }
    for (k, (p, q)) in x.velocity.iter().zip(&y.velocity).enumerate() {
        assert_eq!(p.to_bits(), q.to_bits(), "velocity {k}: {p} against {q}");
    }
    for (k, (p, q)) in x.pressure.iter().zip(&y.pressure).enumerate() {
        assert_eq!(p.to_bits(), q.to_bits(), "pressure {k}: {p} against {q}");
    }
}

#[test]
fn a_restarted_run_matches_the_uninterrupted_one_bit_for_bit() {
    // Water droplet in air (CSF, smoothed wall density, pure-Neumann PPE): the checkpoint
    // of step 53 of a 60-step run, continued on one, two and three ranks (three: shares of
    // the rows that do not divide evenly, read by each rank and fetched from the others).
    let full = out_dir("restart_full");
    run_case("laplace_2d.toml", &full, &[STEPS, CKPT, OUT]);
    let ck = checkpoints(&full);
    let names: Vec<String> = ck
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    // Checkpoints at steps 27 and 53 (t >= 0.002, 0.004 s) and at the end; the newest two
    // are kept.
    assert_eq!(
        names,
        ["ckpt_000000000053.h5", "ckpt_000000000060.h5"],
        "{names:?}"
    );
    for np in [1, 2, 3] {
        let out = out_dir(&format!("restart_np{np}"));
        let (ok, text) = restart(np, "laplace_2d.toml", &ck[0], &out, &[STEPS, CKPT, OUT]);
        assert!(ok, "{text}");
        assert!(
            text.contains("restarted from") && text.contains("step 53"),
            "{text}"
        );
        last_snapshot_equal(&full, &out);
        // The stats go on from the step after the checkpoint.
        let s = read_stats(&out);
        assert_eq!(s["step"].first().copied(), Some(54.0));
        assert_eq!(s["step"].last().copied(), Some(60.0));
        // The snapshot numbering continues.
        assert!(out.join("snapshots/snap_000005.h5").exists());
        // The summary counts this run's seven steps, from the checkpoint's step and time.
        let summary: toml::Table = std::fs::read_to_string(out.join("summary.toml"))
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(summary["steps"].as_integer(), Some(7), "{summary}");
        assert_eq!(summary["start_step"].as_integer(), Some(53), "{summary}");
        let (t0, t1) = (
            summary["start_time"].as_float().unwrap(),
            summary["time"].as_float().unwrap(),
        );
        assert!(t0 > 0.0 && t1 > t0, "{summary}");
        let wall = summary["wall_seconds"].as_float().unwrap();
        let per = summary["wall_per_simulated_second"].as_float().unwrap();
        assert!((per - wall / (t1 - t0)).abs() <= 1e-9 * per, "{summary}");
    }
}

#[test]
fn a_free_surface_run_written_on_two_ranks_restarts_on_one() {
    // Dam break (free surface, collisions): checkpoint written on two ranks.
    let sets = [
        "time.max_steps=40",
        "output.checkpoint_interval=0.02",
        "output.interval=0.01",
    ];
    let full = out_dir("restart_db_full");
    run_case_np(2, "dam_break_2d.toml", &full, &sets);
    let ck = checkpoints(&full);
    assert_eq!(ck.len(), 2, "{ck:?}");
    let out = out_dir("restart_db_np1");
    let (ok, text) = restart(1, "dam_break_2d.toml", &ck[0], &out, &sets);
    assert!(ok, "{text}");
    last_snapshot_equal(&full, &out);
}

#[test]
fn bad_checkpoints_are_refused_with_the_cause() {
    let full = out_dir("restart_src");
    run_case("laplace_2d.toml", &full, &[STEPS, CKPT, OUT]);
    let ck = checkpoints(&full);
    let dir = out_dir("restart_bad_files");
    std::fs::create_dir_all(&dir).unwrap();
    // A write killed half-way: the bytes of a truncated file.
    let bytes = std::fs::read(&ck[0]).unwrap();
    let truncated = dir.join("ckpt_truncated.h5");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let snapshot = full.join("snapshots/snap_000001.h5");
    let cases: [(&Path, Vec<&str>, &str); 4] = [
        (
            &truncated,
            vec![STEPS],
            "not a readable HDF5 file",
        ),
        (
            &snapshot,
            vec![STEPS],
            "it has no attribute `next_output`: not a checkpoint (snapshots cannot be restarted from; set output.checkpoint_interval)",
        ),
        (
            &ck[0],
            vec![STEPS, "particles.spacing=0.002"],
            "this case makes",
        ),
        (
            &ck[1],
            vec!["time.end=0.004"],
            "not before time.end = 0.004 s: raise time.end",
        ),
    ];
    for (k, (file, sets, want)) in cases.iter().enumerate() {
        let out = out_dir(&format!("restart_bad_{k}"));
        let (ok, text) = restart(1, "laplace_2d.toml", file, &out, sets);
        assert!(!ok, "case {k} ran:\n{text}");
        let line = format!("Error: cannot restart from {}: ", file.display());
        assert!(text.contains(&line), "case {k}:\n{text}");
        assert!(text.contains(want), "case {k}: want \"{want}\" in\n{text}");
        assert!(!out.exists(), "case {k}: output written");
    }
    // A leftover temporary file of an interrupted checkpoint write does not disturb the
    // complete checkpoint beside it.
    let tmp = ck[1].with_extension("h5.tmp");
    std::fs::write(&tmp, &bytes[..100]).unwrap();
    let out = out_dir("restart_beside_tmp");
    let (ok, text) = restart(1, "laplace_2d.toml", &ck[1], &out, &["time.max_steps=62"]);
    assert!(ok, "{text}");
}

/// Runs `mpsflow run --resume DIR` (the case from DIR/case.toml) on `np` ranks.
fn resume(np: usize, dir: &Path, extra: &[&str]) -> (bool, String) {
    let mut args: Vec<&str> = vec!["run", "--resume", dir.to_str().unwrap(), "--quiet"];
    args.extend_from_slice(extra);
    if np > 1 {
        args.extend(["--threads", "1"]);
        mpirun(np, &args)
    } else {
        mpsflow(&args)
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let q = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_dir(&p, &q);
        } else {
            std::fs::copy(&p, &q).unwrap();
        }
    }
}

#[test]
fn a_run_resumed_in_place_continues_its_own_output() {
    // A run stopped after its checkpoint of step 53, with the rows and snapshots it wrote
    // up to step 60 and a statistics row cut short: the copy of a finished run without its
    // last checkpoint.
    let full = out_dir("resume_full");
    run_case("laplace_2d.toml", &full, &[STEPS, CKPT, OUT]);
    let dir = out_dir("resume_dir");
    copy_dir(&full, &dir);
    let ck = checkpoints(&dir);
    std::fs::remove_file(ck.last().unwrap()).unwrap();
    let mut stats = std::fs::OpenOptions::new()
        .append(true)
        .open(dir.join("stats.csv"))
        .unwrap();
    std::io::Write::write_all(&mut stats, b"61,4.4").unwrap();
    drop(stats);
    // Resumed on two ranks, in place: the statistics, the index and the last snapshot are
    // those of the uninterrupted run.
    let (ok, text) = resume(2, &dir, &["--set", STEPS]);
    assert!(ok, "{text}");
    assert!(text.contains("step 53"), "{text}");
    let read = |p: &Path| std::fs::read_to_string(p).unwrap();
    assert_eq!(read(&full.join("stats.csv")), read(&dir.join("stats.csv")));
    assert_eq!(
        read(&full.join("snapshots.xdmf")),
        read(&dir.join("snapshots.xdmf"))
    );
    last_snapshot_equal(&full, &dir);
    // Resumed again, further: the earlier rows stay, the new ones follow.
    let (ok, text) = resume(1, &dir, &["--set", "time.max_steps=66"]);
    assert!(ok, "{text}");
    let s = read_stats(&dir);
    let steps: Vec<f64> = (0..=66).map(|k| k as f64).collect();
    assert_eq!(s["step"], steps);
    assert!(read(&dir.join("stats.csv")).starts_with(&read(&full.join("stats.csv"))));
    let xdmf = read(&dir.join("snapshots.xdmf"));
    assert_eq!(xdmf.matches("<Time ").count(), snapshots(&dir).len());

    // Refusals name the cause and leave the directory as it was.
    let before = read(&dir.join("stats.csv"));
    let (ok, text) = resume(1, &dir, &["--set", "time.max_steps=66"]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("not before time.max_steps = 66: raise time.max_steps"),
        "{text}"
    );
    assert_eq!(before, read(&dir.join("stats.csv")));
    let (ok, text) = resume(1, &dir, &["--set", "time.max_steps=70", "--out", "x"]);
    assert!(
        !ok && text.contains("it takes no --restart, --out or --force"),
        "{text}"
    );
    let bare = out_dir("resume_no_checkpoint");
    run_case("laplace_2d.toml", &bare, &["time.max_steps=5"]);
    let (ok, text) = resume(1, &bare, &[]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("has no complete checkpoint") && text.contains("output.checkpoint_interval"),
        "{text}"
    );
}

#[test]
fn a_restart_keeps_the_acceleration_limit_of_its_step() {
    // The acceleration limit reads the last correction's largest acceleration: the
    // checkpoint carries it, so the first step after the restart is the uninterrupted one's
    // (a dam break whose step it holds at about 2e-4 s from its second step on, under
    // dt_max = 1e-3 s).
    let sets = [
        "time.max_steps=40",
        "time.end=1",
        "time.acceleration=0.02",
        "output.checkpoint_interval=0.005",
        "output.interval=0.005",
    ];
    let full = out_dir("restart_accel_full");
    run_case("dam_break_2d.toml", &full, &sets);
    let s = read_stats(&full);
    assert!(
        s["dt"].iter().skip(2).all(|&dt| dt < 5e-4),
        "the acceleration limit does not hold the step: {:?}",
        s["dt"]
    );
    let ck = checkpoints(&full);
    assert!(ck.len() == 2, "{ck:?}");
    let out = out_dir("restart_accel_np2");
    let (ok, text) = restart(2, "dam_break_2d.toml", &ck[0], &out, &sets);
    assert!(ok, "{text}");
    last_snapshot_equal(&full, &out);
}

#[test]
fn gas_leaving_an_open_face_leaves_the_run_and_its_checkpoint_restarts_on_two_ranks() {
    // Air falling up (gravity reversed) out of a tank open at the top: the gas that passes
    // the open face leaves the run. A checkpoint written after some has left (ids with
    // gaps, fewer particles than the case makes) restarts on two ranks and continues bit
    // for bit as the uninterrupted one-rank run.
    let case = "../tests/cases/open_air_2d.toml";
    let sets = [
        "time.end=0.06",
        "output.checkpoint_interval=0.01",
        "output.interval=0.01",
    ];
    let full = out_dir("restart_open_full");
    let text = run_case(case, &full, &sets);
    let s = read_stats(&full);
    let n = &s["particles"];
    let (first, last) = (n[0], *n.last().unwrap());
    // 565 air particles at t = 0; the top (at 0.040 m) reaches the open face at 0.05 m
    // after about 0.04 s.
    assert_eq!(first, 565.0);
    assert!(last < first - 10.0, "{first} -> {last}");
    assert!(n.windows(2).all(|w| w[1] <= w[0]), "the count only falls");
    let summary: toml::Table = std::fs::read_to_string(full.join("summary.toml"))
        .unwrap()
        .parse()
        .unwrap();
    let vented = summary["vented_particles"].as_integer().unwrap() as f64;
    assert_eq!(vented, first - last, "{summary}");
    assert!(
        text.contains("left through the open faces"),
        "the summary says how much gas left: {text}"
    );
    let ck = checkpoints(&full);
    let held = read_snapshot(&ck[0])
        .kind
        .iter()
        .filter(|&&k| k == 0)
        .count() as f64;
    assert!(
        held < first,
        "the checkpoint holds {held} of {first} fluid particles"
    );
    let out = out_dir("restart_open_np2");
    let (ok, text) = restart(2, case, &ck[0], &out, &sets);
    assert!(ok, "{text}");
    last_snapshot_equal(&full, &out);
    let summary: toml::Table = std::fs::read_to_string(out.join("summary.toml"))
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(
        summary["vented_particles"].as_integer().map(|v| v as f64),
        Some(vented),
        "counted from t = 0 after the restart too: {summary}"
    );
}
