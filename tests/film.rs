//! `[[film]]` (src/film.rs): a water film between a bubble and oil held to its drainage.

mod common;
use common::*;

const FILM: &str =
    "film=[{fluid = \"water\", gas = \"bubble\", outside = \"oil\", critical_thickness = 1e-5}]";
const CASE: &str = "../tests/cases/film_2d.toml";
const END: &str = "time.end=0.132";

fn last(s: &std::collections::HashMap<String, Vec<f64>>, key: &str) -> f64 {
    *s[key].last().expect("a stats row")
}

#[test]
fn a_held_film_keeps_the_bubble_off_the_oil_thins_by_reynolds_law_and_restarts() {
    let (free, held) = (out_dir("film_free"), out_dir("film_held"));
    run_case(CASE, &free, &[END]);
    run_case(CASE, &held, &[END, FILM, "output.checkpoint_interval=0.1"]);
    let (sf, sh) = (read_stats(&free), read_stats(&held));
    // The film formed and is held: particles of it at the end, a thickness below d_p.
    let n = "film_water_bubble_oil_particles";
    let h = "film_water_bubble_oil_thickness";
    assert!(!sf.contains_key(n), "no film columns without [[film]]");
    assert!(
        last(&sh, n) > 0.0,
        "film particles at the end: {}",
        last(&sh, n)
    );
    // Reynolds' law from the first row with a thickness (the film forms at that step).
    let (t, th) = (&sh["time"], &sh[h]);
    let k0 = th
        .iter()
        .position(|x| x.is_finite())
        .expect("the film forms");
    assert!((th[k0] - 0.0015).abs() < 1e-15, "h0 = d_p, got {}", th[k0]);
    // 2D: tau = 2 mu R^2 / dp, dp = sigma / R, R from the bubble's 102 particles.
    let volume = 102.0 * 0.0015f64.powi(2) * 3f64.sqrt() / 2.0;
    let (r, mu) = ((volume / std::f64::consts::PI).sqrt(), 997.0 * 8.93e-7);
    let tau = 2.0 * mu * r * r / (0.072 / r);
    let want = 1.0 / (1.0 / 0.0015f64.powi(2) + (t[t.len() - 1] - t[k0]) / tau).sqrt();
    assert!(
        (last(&sh, h) / want - 1.0).abs() < 1e-6, // stats.csv holds 7 digits
        "thickness {} against Reynolds' {want}",
        last(&sh, h)
    );
    // The bubble's gas meets less oil within r_e with the film held than without.
    let ob = "interface_oil_bubble";
    assert!(
        last(&sh, ob) < 0.75 * last(&sf, ob),
        "oil/bubble interface particles at t = 0.132 s: held {} against free {}",
        last(&sh, ob),
        last(&sf, ob)
    );
    // Resumed on two ranks from its checkpoint of t = 0.1 s, after the film formed, the run
    // writes the same statistics as uninterrupted on one.
    let dir = out_dir("film_resumed");
    copy_dir(&held, &dir);
    let mut ck: Vec<_> = std::fs::read_dir(dir.join("checkpoints"))
        .expect("checkpoints")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    ck.sort();
    assert!(ck.len() >= 2, "checkpoints at 0.1 s and at the end: {ck:?}");
    for later in &ck[1..] {
        std::fs::remove_file(later).expect("remove");
    }
    let d = dir.to_str().expect("utf-8 path");
    let (ok, text) = mpirun(
        2,
        &[
            "run",
            "--resume",
            d,
            "--quiet",
            "--threads",
            "1",
            "--set",
            END,
        ],
    );
    assert!(ok, "resume failed:\n{text}");
    let read = |p: &std::path::Path| std::fs::read_to_string(p).expect("stats.csv");
    assert!(
        read(&held.join("stats.csv")) == read(&dir.join("stats.csv")),
        "the resumed run's statistics differ from the uninterrupted run's"
    );
}

/// A `[[film]]` override.
fn film(fluid: &str, gas: &str, outside: &str, critical: &str) -> String {
    format!(
        "film=[{{fluid = \"{fluid}\", gas = \"{gas}\", outside = \"{outside}\", critical_thickness = {critical}}}]"
    )
}

fn check(set: &str) -> (bool, String) {
    let case = root().join("tests/cases/film_2d.toml");
    mpsflow(&["check", &case.to_string_lossy(), "--set", set])
}

#[test]
fn bad_films_are_refused_with_the_key_and_check_prints_the_film() {
    let (ok, text) = check(FILM);
    assert!(ok, "{text}");
    assert!(
        text.contains("film: water between bubble and oil held to Reynolds' drainage"),
        "{text}"
    );
    let bad = [
        (film("water", "oil", "oil", "1e-5"), "film[0].gas"),
        (film("water", "bubble", "water", "1e-5"), "film[0].outside"),
        (film("air", "bubble", "oil", "1e-5"), "film[0].fluid"),
        (
            film("steam", "bubble", "oil", "1e-5"),
            "unknown fluid \"steam\"",
        ),
        (
            film("water", "bubble", "oil", "0.002"),
            "film[0].critical_thickness",
        ),
        (
            film("water", "bubble", "oil", "0"),
            "film[0].critical_thickness",
        ),
    ];
    for (set, want) in bad {
        let (ok, text) = check(&set);
        assert!(!ok && text.contains(want), "{set}: {text}");
    }
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read_dir") {
        let p = e.expect("entry").path();
        let q = to.join(p.file_name().expect("a name"));
        if p.is_dir() {
            copy_dir(&p, &q);
        } else {
            std::fs::copy(&p, &q).expect("copy");
        }
    }
}
