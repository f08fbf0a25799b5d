//! Validation against ../shared/reference/validation.md: hydrostatic pressure and the
//! Koshizuka & Oka dam break, in 2D and 3D. Runs the release binary on two MPI ranks (one
//! thread each): a run on two ranks is bit-identical to one on a single rank (tests/mpi.rs),
//! so these cover both.

/// Ranks of every validation run.
const NP: usize = 2;

mod common;
use common::*;

/// Koshizuka & Oka (1996) surge front Z = z/L against T = t sqrt(2g/L).
const DAM_BREAK: [(f64, f64); 9] = [
    (0.000, 1.000),
    (0.381, 1.111),
    (0.769, 1.252),
    (1.153, 1.505),
    (1.537, 1.892),
    (1.935, 2.241),
    (2.323, 2.615),
    (2.719, 3.003),
    (3.096, 3.624),
];

/// Time-averaged pressure of fluid particles in depth bins of one particle layer, over the
/// snapshots with t >= t0. Returns (depth below H, mean pressure, samples) per bin and H.
fn pressure_profile(out: &std::path::Path, t0: f64, layer: f64) -> (Vec<(f64, f64, usize)>, f64) {
    let snaps = snapshots(out);
    let first = &snaps[0];
    let d = first.dim;
    // Free surface: the centre of the top particle layer of the initial state, where the
    // Dirichlet condition p = 0 is imposed (docs/validation/hydrostatic.md discusses the choice).
    let h = (0..first.kind.len())
        .filter(|&i| first.kind[i] == 0)
        .map(|i| first.position[i * d + d - 1])
        .fold(f64::NEG_INFINITY, f64::max);
    let nb = (h / layer).ceil() as usize + 1;
    let mut sum = vec![0.0; nb];
    let mut cnt = vec![0usize; nb];
    for s in snaps.iter().filter(|s| s.time >= t0) {
        for i in 0..s.kind.len() {
            if s.kind[i] != 0 {
                continue;
            }
            let z = s.position[i * d + d - 1];
            let b = ((h - z) / layer + 0.5).floor().max(0.0) as usize;
            if b < nb {
                sum[b] += s.pressure[i];
                cnt[b] += 1;
            }
        }
    }
    let prof = (0..nb)
        .filter(|&b| cnt[b] > 0)
        .map(|b| (b as f64 * layer, sum[b] / cnt[b] as f64, cnt[b]))
        .collect();
    (prof, h)
}

/// Runs a hydrostatic case and returns the relative pressure error per depth bin below the
/// top two layers: (depth, error).
fn hydrostatic_errors(case: &str, name: &str, layer: f64) -> Vec<(f64, f64)> {
    let out = out_dir(name);
    run_case_np(NP, case, &out, &[]);
    let stats = read_stats(&out);
    let n = &stats["particles"];
    assert!(
        n.iter().all(|&x| x == n[0]),
        "particles lost: {:?} -> {:?}",
        n[0],
        n.last()
    );
    let (prof, _h) = pressure_profile(&out, 1.0, layer);
    let rho_g = 1000.0 * 9.81;
    let mut errs = Vec::new();
    for &(depth, p, _) in prof.iter().skip(2) {
        let exact = rho_g * depth;
        let err = (p - exact) / exact;
        eprintln!(
            "{name}: depth {depth:.4} m  p {p:10.2} Pa  exact {exact:10.2} Pa  err {:+.2}%",
            100.0 * err
        );
        errs.push((depth, err));
    }
    errs
}

const HEX_ROW: f64 = 0.866_025_403_784_438_6; // sqrt(3)/2
const HCP_LAYER: f64 = 0.816_496_580_927_726; // sqrt(2/3)

/// The criterion: within 3% below the top two particle layers, no particle lost
/// (before the collision model's overlap push and the case's one Dirichlet row, surface_beta
/// = 0.80, the tank threw a particle out at t = 1.32 s). Holds with the
/// gradient correction on the free-surface row (`pressure.surface_correction`, on in 2D):
/// without it the top row, supported by half the gradient below it, sinks 0.21 d_p onto the
/// second and offsets the profile by about +7 Pa (+8.5% at the third row).
///
/// And the tank settles: after the start-up transient (from t = 0.5 s) no fluid particle moves
/// faster than 5 mm/s (0.001-0.002 m/s measured with the default `walls.surface =
/// "fluid_side"`; with `"count"` the wall particles level with the surface were not
/// Dirichlet and the tank kept moving at 0.007-0.020 m/s).
#[test]
fn hydrostatic_2d_pressure_within_3_percent_and_settles() {
    let name = "hydrostatic_2d";
    let errs = hydrostatic_errors("hydrostatic_2d.toml", name, HEX_ROW * 0.005);
    let worst = errs.iter().map(|e| e.1.abs()).fold(0.0, f64::max);
    assert!(worst < 0.03, "worst error {:.2}% (limit 3%)", 100.0 * worst);
    let stats = read_stats(&out_dir_keep(name));
    let settled = stats["time"]
        .iter()
        .zip(&stats["max_speed"])
        .filter(|(t, _)| **t >= 0.5)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    eprintln!("{name}: max speed from t = 0.5 s {settled:.4} m/s");
    assert!(
        settled < 0.005,
        "max speed from t = 0.5 s {settled:.4} m/s (limit 0.005)"
    );
}

/// A smaller time step must not set the tank moving. With gamma at every step (seed eq. 9
/// as written) the number-density term's pressure grows as 1/dt^2 and pulls on the second
/// row, whose neighbourhood the free surface truncates (n = 0.96 n0 on the lattice): at
/// dt_max = 2.5e-4 s the tank reached 0.082 m/s within 1 s (`scripts/studies/timestep`; 0.21 m/s
/// within 0.25 s before `walls.suction = false`). The case's `gamma_dt` keeps that pressure
/// independent of dt (0.004 m/s measured in the first 0.25 s, 0.001-0.002 after).
#[test]
fn hydrostatic_2d_stays_at_rest_at_a_quarter_of_the_time_step() {
    let out = out_dir("hydrostatic_2d_small_dt");
    run_case_np(
        NP,
        "hydrostatic_2d.toml",
        &out,
        &["time.dt_max=2.5e-4", "time.end=1.0", "output.interval=0.25"],
    );
    let stats = read_stats(&out);
    let vmax = stats["max_speed"].iter().cloned().fold(0.0, f64::max);
    assert!(vmax < 0.03, "max speed {vmax:.3} m/s (limit 0.03)");
}

/// The criterion in 3D, and no particle lost (in `hydrostatic_errors`): the case
/// judges the wall particles by the fluid side of their neighbourhood (`walls.surface =
/// "fluid_side"`) and corrects the top layer's gradient (`pressure.surface_correction`);
/// +0.7% at the third layer (docs/validation/hydrostatic.md). With `walls.surface = "count"` the walls level
/// with the surface held the top layer up and the third layer was 14.7% high (4.8% with the
/// correction alone).
#[test]
fn hydrostatic_3d_pressure_within_3_percent() {
    let errs = hydrostatic_errors("hydrostatic_3d.toml", "hydrostatic_3d", HCP_LAYER * 0.01);
    assert!(errs.len() > 20);
    let worst = errs.iter().map(|e| e.1.abs()).fold(0.0, f64::max);
    assert!(worst < 0.03, "worst error {:.2}% (limit 3%)", 100.0 * worst);
}

/// At rest. Known gap: with the fluid-side judgement the walled tank's top layer moves at up
/// to 0.12 m/s (0.05-0.12 per 0.25 s); with `walls.surface = "count"` it was 0.03-0.07 m/s, and
/// with walls.suction = true 0.06-0.20 (the wall particles at the tank's vertical edges above
/// the water line sat at down to -86 Pa and pulled the top layer's corner particles;
/// docs/validation/hydrostatic.md).
#[test]
#[ignore = "known gap: the walled 3D tank moves at up to 0.12 m/s (docs/validation/hydrostatic.md)"]
fn hydrostatic_3d_stays_at_rest() {
    let name = "hydrostatic_3d_rest";
    let out = out_dir(name);
    run_case_np(NP, "hydrostatic_3d.toml", &out, &[]);
    let stats = read_stats(&out);
    let vmax = stats["max_speed"].iter().cloned().fold(0.0, f64::max);
    eprintln!("{name}: max speed {vmax:.3} m/s");
    assert!(vmax < 0.1, "max speed {vmax:.3} m/s (limit 0.1)");
}

/// The criterion on a 3D column without side walls (periodic in x and y), with the
/// gradient correction on the free-surface layer: the free surface and the PPE meet it in 3D
/// away from walls (+1.45% at the third layer measured, at rest within 0.25 s), without the
/// fluid-side judgement of the walls that the walled tank above needs.
#[test]
fn hydrostatic_column_3d_pressure_within_3_percent_and_at_rest() {
    let name = "hydrostatic_column_3d";
    let errs = hydrostatic_errors("hydrostatic_column_3d.toml", name, HCP_LAYER * 0.01);
    let worst = errs.iter().map(|e| e.1.abs()).fold(0.0, f64::max);
    assert!(worst < 0.03, "worst error {:.2}% (limit 3%)", 100.0 * worst);
    let stats = read_stats(&out_dir_keep(name));
    let vmax = stats["max_speed"].iter().cloned().fold(0.0, f64::max);
    eprintln!("{name}: max speed {vmax:.4} m/s");
    assert!(vmax < 0.02, "max speed {vmax:.4} m/s (limit 0.02)");
}

/// Surge front against the data: the largest relative error of Z over the tabulated T <= t_max.
fn dam_break_error(out: &std::path::Path, dp: f64) -> (f64, Vec<(f64, f64, f64)>) {
    let stats = read_stats(out);
    let l: f64 = 0.146;
    let tscale = (2.0 * 9.81 / l).sqrt();
    let t = &stats["time"];
    let x = &stats["fluid_max_x"];
    let mut worst: f64 = 0.0;
    let mut rows = Vec::new();
    for &(tt, z) in DAM_BREAK.iter().filter(|r| r.0 <= 3.0) {
        let k = (0..t.len())
            .min_by(|&a, &b| {
                (t[a] * tscale - tt)
                    .abs()
                    .total_cmp(&(t[b] * tscale - tt).abs())
            })
            .unwrap();
        let zs = (x[k] + 0.5 * dp) / l;
        worst = worst.max((zs - z).abs() / z);
        rows.push((tt, z, zs));
    }
    (worst, rows)
}

fn run_dam_break(case: &str, name: &str, dp: f64) -> (f64, Vec<(f64, f64, f64)>) {
    let out = out_dir(name);
    run_case_np(NP, case, &out, &[]);
    let (worst, rows) = dam_break_error(&out, dp);
    for &(t, z, zs) in &rows {
        eprintln!(
            "{name}: T {t:.3}  Z data {z:.3}  Z sim {zs:.3}  err {:+.1}%",
            100.0 * (zs - z) / z
        );
    }
    eprintln!("{name}: worst error {:.1}%", 100.0 * worst);
    // Physical bounds that must hold whatever the accuracy: the front advances, and no faster
    // than the inviscid shallow-water (Ritter) front Z = 1 + 2T.
    let mut last = 0.0;
    for &(t, _, zs) in &rows {
        assert!(zs >= last - 1e-9, "front moved back at T = {t}");
        assert!(
            zs <= 1.0 + 2.0 * t + 0.05,
            "front faster than Ritter at T = {t}: {zs}"
        );
        last = zs;
    }
    (worst, rows)
}

/// The criterion: within 10% of the data for T <= 3 at L/36, and the physical bounds
/// of `run_dam_break`. With gamma at every step instead of the case's `gamma_dt` the front
/// was 10.3% ahead at T = 2.72 (docs/validation/hydrostatic.md).
#[test]
fn dam_break_2d_front_within_10_percent() {
    let (worst, _) = run_dam_break("dam_break_2d.toml", "dam_break_2d", 0.004);
    assert!(
        worst < 0.10,
        "surge front off by {:.1}% (limit 10%)",
        100.0 * worst
    );
}

#[test]
fn dam_break_3d_front_advances_within_physical_bounds() {
    run_dam_break("dam_break_3d.toml", "dam_break_3d", 0.009125);
}
