//! The z-slab decomposition against one rank: equivalence (matched by id), determinism,
//! and failures on one rank stopping the whole job. Runs the release binary under mpirun.

mod common;
use common::*;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The last snapshot of a run, by id: id -> (position, velocity).
fn last_state(out: &Path) -> (HashMap<u64, Vec<f64>>, usize) {
    let snaps = snapshots(out);
    let s = snaps.last().expect("no snapshot");
    let d = s.dim;
    let mut m = HashMap::new();
    for (k, &id) in s.id.iter().enumerate() {
        m.insert(id, s.position[k * d..(k + 1) * d].to_vec());
    }
    (m, d)
}

fn last_stat(out: &Path, col: &str) -> f64 {
    *read_stats(out)[col].last().expect("empty stats")
}

/// Runs `case` for `steps` steps on 1 rank and on `np` ranks and compares them.
fn compare(case: &str, name: &str, np: usize, steps: u64, dp: f64) {
    compare_with(case, name, np, steps, dp, &[]);
}

/// Runs `case` for `steps` steps on 1 rank and on `np` ranks; returns their output folders.
fn run_pair(case: &str, name: &str, np: usize, steps: u64, extra: &[&str]) -> (PathBuf, PathBuf) {
    let ms = format!("time.max_steps={steps}");
    let mut sets = vec![&ms[..], "time.end=100", "output.interval=0"];
    sets.extend_from_slice(extra);
    let a = out_dir(&format!("{name}_np1"));
    run_case_np(1, case, &a, &sets);
    let b = out_dir(&format!("{name}_np{np}"));
    let text = run_case_np(np, case, &b, &sets);
    assert!(text.contains(&format!("ranks: {np},")), "{text}");
    assert_eq!(last_stat(&a, "step") as u64, steps);
    assert_eq!(last_stat(&b, "step") as u64, steps);
    (a, b)
}

fn compare_with(case: &str, name: &str, np: usize, steps: u64, dp: f64, extra: &[&str]) {
    let (a, b) = run_pair(case, name, np, steps, extra);
    let (pa, d) = last_state(&a);
    let (pb, _) = last_state(&b);
    assert_eq!(pa.len(), pb.len(), "particle counts differ");
    let mut worst: f64 = 0.0;
    for (id, xa) in &pa {
        let xb = pb
            .get(id)
            .unwrap_or_else(|| panic!("id {id} missing on {np} ranks"));
        for k in 0..d {
            worst = worst.max((xa[k] - xb[k]).abs());
        }
    }
    let ka = last_stat(&a, "kinetic_energy");
    let kb = last_stat(&b, "kinetic_energy");
    let rel = (ka - kb).abs() / ka.abs().max(f64::MIN_POSITIVE);
    eprintln!("{case} after {steps} steps, 1 vs {np} ranks: max |dx| = {:.3e} d_p, KE rel. diff {rel:.3e}", worst / dp);
    assert!(
        worst <= 1e-6 * dp,
        "positions differ by {:.3e} d_p",
        worst / dp
    );
    assert!(rel <= 1e-8, "kinetic energy differs by {rel:.3e}");
    assert!(ka > 0.0, "nothing moved");
}

#[test]
fn dam_break_2d_on_two_ranks_matches_one_rank() {
    compare("dam_break_2d.toml", "equiv_db2", 2, 200, 0.004);
}

#[test]
fn dam_break_3d_on_two_ranks_matches_one_rank() {
    compare("dam_break_3d.toml", "equiv_db3", 2, 50, 0.009125);
}

#[test]
fn dam_break_2d_on_four_ranks_matches_one_rank() {
    compare("dam_break_2d.toml", "equiv_db2_4", 4, 200, 0.004);
}

#[test]
fn frequent_rebalancing_on_four_ranks_matches_one_rank() {
    // Re-cut every 5 steps whatever the imbalance: particles cross several slabs (relayed
    // migration) and the result must not change.
    compare_with(
        "dam_break_2d.toml",
        "equiv_rebalance",
        4,
        100,
        0.004,
        &[
            "parallel.rebalance_threshold=1.0",
            "parallel.rebalance_interval=5",
        ],
    );
    let summary = std::fs::read_to_string(out_dir_keep("equiv_rebalance_np4").join("summary.toml"))
        .expect("summary");
    let n: u64 = summary
        .lines()
        .find_map(|l| l.strip_prefix("rebalances = "))
        .and_then(|v| v.trim().parse().ok())
        .expect("rebalances in summary.toml");
    assert!(n >= 10, "only {n} rebalances");
}

#[test]
fn shifting_and_free_slip_on_two_ranks_match_one_rank() {
    // The Hysing bubble: particle shifting at the ghosts' corrected positions (and, with the
    // Taylor-corrected velocity, at their corrected velocities), free-slip side walls, the
    // full viscous stress of the case at the interface.
    compare_with(
        "hysing_2d.toml",
        "equiv_hysing",
        2,
        60,
        0.025,
        &["particles.spacing=0.025", "shifting.velocity=\"taylor\""],
    );
}

#[test]
fn periodic_vertical_axis_on_two_and_four_ranks_matches_one_rank() {
    // The falling film: the first and last rank are neighbours across the vertical ring.
    compare("channel_2d.toml", "equiv_channel", 2, 100, 0.001);
    compare("channel_2d.toml", "equiv_channel_4", 4, 100, 0.001);
}

#[test]
fn periodic_horizontal_axis_on_two_ranks_matches_one_rank() {
    // The 2D dam break with the side walls replaced by a periodic x axis (0.584 m is 146
    // spacings): the column collapses both ways and the fronts meet across the boundary.
    compare_with(
        "dam_break_2d.toml",
        "equiv_periodic_x",
        2,
        200,
        0.004,
        &["domain.periodic=[true, false]", "walls.faces=[\"-y\"]"],
    );
}

#[test]
fn the_same_run_twice_on_two_ranks_is_bit_identical() {
    let sets = ["time.max_steps=60", "time.end=100"];
    let a = out_dir("repeat_a");
    let b = out_dir("repeat_b");
    run_case_np(2, "dam_break_2d.toml", &a, &sets);
    run_case_np(2, "dam_break_2d.toml", &b, &sets);
    let sa = std::fs::read(a.join("stats.csv")).expect("stats");
    let sb = std::fs::read(b.join("stats.csv")).expect("stats");
    assert_eq!(sa, sb, "stats.csv differs between two identical runs");
    let xa = snapshots(&a);
    let xb = snapshots(&b);
    assert_eq!(xa.len(), xb.len());
    for (s, t) in xa.iter().zip(&xb) {
        assert_eq!(s.id, t.id);
        assert!(s
            .position
            .iter()
            .zip(&t.position)
            .all(|(p, q)| p.to_bits() == q.to_bits()));
        assert!(s
            .pressure
            .iter()
            .zip(&t.pressure)
            .all(|(p, q)| p.to_bits() == q.to_bits()));
    }
}

#[test]
fn snapshots_on_two_ranks_are_ordered_by_id_and_complete() {
    let out = out_dir("np2_layout");
    run_case_np(2, "hydrostatic_2d.toml", &out, &["time.end=0.02"]);
    for s in snapshots(&out) {
        let n = s.id.len() as u64;
        assert!(s.id.iter().copied().eq(0..n), "ids not 0..{n} in order");
        assert!(s.pressure.iter().all(|p| p.is_finite()));
    }
    let summary = std::fs::read_to_string(out.join("summary.toml")).expect("summary");
    assert!(summary.contains("[[per_rank]]") && summary.contains("bytes_sent_per_step"));
}

#[test]
fn a_panic_on_one_rank_aborts_the_job_at_once() {
    let out = out_dir("np2_panic");
    let case = root().join("cases/dam_break_2d.toml");
    let t0 = Instant::now();
    let o = mpirun_command(2)
        .env("MPSFLOW_TEST_PANIC_RANK", "1")
        .args([
            "run",
            case.to_str().unwrap(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .expect("mpirun");
    let text = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(text.contains("deliberate panic on rank 1"), "{text}");
    assert!(t0.elapsed() < Duration::from_secs(60), "the job hung");
}

#[test]
fn an_error_on_one_rank_stops_all_and_is_reported_once() {
    // The open floor: particles leave through -y, which the bottom rank owns.
    let out = out_dir("np2_open_floor");
    let case = root().join("cases/hydrostatic_2d.toml");
    let (ok, text) = mpirun(
        2,
        &[
            "run",
            case.to_str().unwrap(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "walls.faces=[\"-x\", \"+x\"]",
            "--set",
            "time.end=0.5",
        ],
    );
    assert!(!ok, "{text}");
    assert_eq!(
        text.matches("left the domain through the open face -y")
            .count(),
        1,
        "{text}"
    );
    // The failing state is kept: a diagnostic snapshot after the first one.
    assert!(snapshots(&out).len() >= 2);
}

#[test]
fn too_many_ranks_for_the_domain_is_a_clear_error() {
    let out = out_dir("np4_thin");
    let case = root().join("cases/hydrostatic_2d.toml");
    // A tank (and its side walls) two layers deep cannot be cut into four slabs of at least r_e.
    let (ok, text) = mpirun(
        4,
        &[
            "run",
            case.to_str().unwrap(),
            "--quiet",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "domain.hi=[0.1, 0.012]",
            "--set",
            "region.0.hi=[0.1, 0.01]",
        ],
    );
    assert!(!ok, "{text}");
    assert_eq!(
        text.matches("too many ranks for this domain").count(),
        1,
        "{text}"
    );
    assert!(
        text.contains(
            "Error: too many ranks for this domain: the slab of rank 0 of 4 is 6.4952e-3 m thick, \
             less than the halo depth 1.0500e-2 m (r_e). Run on at most 2 ranks, or use a finer \
             particles.spacing\n"
        ),
        "{text}"
    );
    assert!(!out.exists(), "output written before the error");
}

#[test]
fn three_fluids_with_csf_on_two_ranks_match_one_rank() {
    // Water, oil, bubble and air: ghost normals of the CSF, per-fluid walls.
    compare_with(
        "bubble_water_oil.toml",
        "equiv_bwo",
        2,
        30,
        0.004,
        &["particles.spacing=0.004"],
    );
}

#[test]
fn potential_tension_on_two_ranks_matches_one_rank() {
    // Ghost band weights and tensions of the potential model.
    compare_with(
        "bubble_water.toml",
        "equiv_bw_potential",
        2,
        30,
        0.004,
        &[
            "particles.spacing=0.004",
            "surface_tension.model=\"potential\"",
        ],
    );
}

/// Runs `case` for `steps` steps on 1 rank and on `np` ranks: the same stats.csv to the
/// last digit and the same positions to the bit.
fn identical(case: &str, name: &str, np: usize, steps: u64, extra: &[&str]) {
    let (a, b) = run_pair(case, name, np, steps, extra);
    let read = |d: &Path| std::fs::read_to_string(d.join("stats.csv")).expect("stats.csv");
    assert!(
        read(&a) == read(&b),
        "{case}: stats.csv differs on {np} ranks"
    );
    let (pa, _) = last_state(&a);
    let (pb, _) = last_state(&b);
    assert_eq!(pa.len(), pb.len());
    for (id, xa) in &pa {
        assert_eq!(
            Some(xa),
            pb.get(id),
            "{case}: particle {id} differs on {np} ranks"
        );
    }
}

#[test]
fn gas_smoothing_is_bit_identical_on_any_number_of_ranks() {
    // The 2D gas bubble under air: each gas particle's velocity relaxed toward its
    // neighbours' at the ghosts' corrected positions and velocities.
    for np in [2, 3] {
        identical(
            "bubble_2d.toml",
            &format!("gas_smoothing_np{np}"),
            np,
            40,
            &["particles.spacing=0.002", "gas_smoothing.model=\"xsph\""],
        );
    }
    // With shifting after it (which then takes the ghosts' positions as the smoothing left
    // them) and the Taylor-corrected velocity.
    identical(
        "bubble_2d.toml",
        "gas_smoothing_shift",
        2,
        40,
        &[
            "particles.spacing=0.002",
            "gas_smoothing.model=\"xsph\"",
            "shifting.model=\"lind\"",
            "shifting.velocity=\"taylor\"",
        ],
    );
    // The smoothing moved the run: the same steps without it end elsewhere.
    let off = out_dir("gas_smoothing_off");
    let sets = ["time.max_steps=40", "time.end=100", "output.interval=0"];
    run_case_np(
        1,
        "bubble_2d.toml",
        &off,
        &[&sets[..], &["particles.spacing=0.002"]].concat(),
    );
    let on = out_dir_keep("gas_smoothing_np3_np1");
    let (a, b) = (
        last_stat(&on, "kinetic_energy"),
        last_stat(&off, "kinetic_energy"),
    );
    assert!(
        a != b,
        "the smoothing changed nothing: kinetic energy {a} both ways"
    );
}

#[test]
fn two_level_additive_is_bit_identical_on_any_number_of_ranks() {
    // Its coarse space is global: boxes of one grid and A_c summed exactly over the ranks.
    // The three-fluid bubble in 3D (density 1:1000, CSF), the falling film across the
    // vertical ring (periodic images among the ghost columns), the dam break on 4 ranks.
    let pre = "pressure.preconditioner=\"two_level_additive\"";
    identical(
        "bubble_water_oil.toml",
        "additive_bwo",
        2,
        20,
        &["particles.spacing=0.004", pre],
    );
    identical("channel_2d.toml", "additive_channel", 2, 60, &[pre]);
    identical("dam_break_2d.toml", "additive_db2_4", 4, 150, &[pre]);
}

/// Per-phase walls (`walls.pair_density = "per_phase"`): the ghost walls' extra columns
/// travel with the halo and through the CG's refresh, so a run is the one-rank run bit for
/// bit: the three-fluid bubble in 3D, and the 3D two-layer tank periodic along x (the
/// extra rows of wall images) on three ranks.
#[test]
fn per_phase_walls_are_bit_identical_on_any_number_of_ranks() {
    let pp = "walls.pair_density=\"per_phase\"";
    identical(
        "bubble_water_oil.toml",
        "per_phase_bwo",
        2,
        20,
        &["particles.spacing=0.004", pp],
    );
    identical(
        "layers_at_rest_3d.toml",
        "per_phase_layers",
        3,
        60,
        &[
            pp,
            "domain.periodic=[true, false, false]",
            "walls.faces=[\"-y\", \"+y\", \"-z\", \"+z\"]",
        ],
    );
}

/// The last snapshot's pressure by id.
fn last_pressure(out: &Path) -> HashMap<u64, f64> {
    let snaps = snapshots(out);
    let s = snaps.last().expect("no snapshot");
    s.id.iter()
        .copied()
        .zip(s.pressure.iter().copied())
        .collect()
}

/// BoomerAMG (`pressure.preconditioner = "boomeramg"`) smooths Gauss-Seidel within a rank
/// and Jacobi across ranks, so two ranks are not one rank bit for bit. Both solve each
/// step to the same relative residual (1e-8): after 5 steps the pressures agree to 1e-5
/// of the largest one (measured: 2e-10 to 3e-10) and no particle has moved apart by more
/// than 1e-9 m. The dam break has free-surface (Dirichlet) rows; the seed's closed tank is
/// pure Neumann, where hypre's coarsest level is singular. Its iterations are at most a
/// quarter of Jacobi's there (measured: 12.0 against 119.5). hypre's PCG in place of
/// mpsflow's CG holds the same.
#[test]
fn boomeramg_on_two_ranks_agrees_with_one_rank_within_the_solver_tolerance() {
    let pre = "pressure.preconditioner=\"boomeramg\"";
    // The last: hypre's PCG around the hierarchy (`pressure.amg.krylov`), unfiltered.
    let pcg = [
        "particles.spacing=0.004",
        "pressure.amg.filter=0",
        "pressure.amg.krylov=\"hypre\"",
    ];
    for (case, name, sets) in [
        ("dam_break_2d.toml", "amg_db2", &[][..]),
        (
            "bubble_water_oil.toml",
            "amg_bwo",
            &["particles.spacing=0.004"][..],
        ),
        ("bubble_water_oil.toml", "amg_pcg", &pcg[..]),
    ] {
        let mut extra = vec![pre];
        extra.extend(sets);
        let (a, b) = run_pair(case, name, 2, 5, &extra);
        let (pa, pb) = (last_pressure(&a), last_pressure(&b));
        assert_eq!(pa.len(), pb.len());
        let pmax = pa.values().fold(0.0f64, |m, p| m.max(p.abs()));
        let worst = pa
            .iter()
            .map(|(id, p)| (p - pb[id]).abs())
            .fold(0.0f64, f64::max);
        eprintln!(
            "{case}: pressure differs by {:.3e} of its largest",
            worst / pmax
        );
        assert!(
            pmax > 0.0 && worst <= 1e-5 * pmax,
            "{case}: {worst} of {pmax}"
        );
        let (xa, d) = last_state(&a);
        let (xb, _) = last_state(&b);
        for (id, x) in &xa {
            for k in 0..d {
                assert!((x[k] - xb[id][k]).abs() < 1e-9, "{case}: particle {id}");
            }
        }
    }
    let out = out_dir("amg_bwo_jacobi");
    run_case_np(
        1,
        "bubble_water_oil.toml",
        &out,
        &[
            "time.max_steps=5",
            "time.end=100",
            "output.interval=0",
            "particles.spacing=0.004",
            "pressure.preconditioner=\"jacobi\"",
        ],
    );
    let mean = |d: &Path| {
        let c = &read_stats(d)["cg_iterations"];
        c.iter().sum::<f64>() / c.len() as f64
    };
    let (amg, jac) = (mean(&out_dir_keep("amg_bwo_np1")), mean(&out));
    eprintln!("CG iterations: BoomerAMG {amg:.1}, Jacobi {jac:.1}");
    assert!(amg <= 0.25 * jac, "BoomerAMG {amg} against Jacobi {jac}");
}
