//! The step's phases on a tiny scene through the serial communicator.

use super::{Simulation, StepPhase, STEP};
use crate::comm::Comm;
use crate::config::Case;

/// The coarse 2D dam break, a few steps long.
fn tiny_dam_break() -> Simulation<2> {
    let sets = [
        "particles.spacing=0.02".to_string(),
        "time.max_steps=3".to_string(),
    ];
    let case = Case::from_str_with(include_str!("../../cases/dam_break_2d.toml"), &sets)
        .expect("the dam-break case parses");
    Simulation::<2>::new(case, &Comm::serial()).expect("the dam break builds")
}

#[test]
fn a_step_runs_the_phases_of_step_in_order_once_each() {
    let comm = Comm::serial();
    let mut sim = tiny_dam_break();
    sim.diag.trace = Some(Vec::new());
    let dt = sim.limits(&comm).dt();
    sim.advance(dt, &comm).expect("one step");
    sim.advance(dt, &comm).expect("a second step");
    let trace = sim.diag.trace.take().unwrap_or_default();
    let twice: Vec<StepPhase> = STEP.iter().chain(STEP.iter()).copied().collect();
    assert_eq!(trace, twice);
    assert_eq!(sim.clock.step, 2);
    assert!((sim.clock.time - 2.0 * dt).abs() <= 1e-15 * dt);
}

#[test]
fn every_phase_is_in_step_once() {
    for (k, a) in STEP.iter().enumerate() {
        assert_eq!(STEP.iter().filter(|b| *b == a).count(), 1, "{a:?} at {k}");
    }
}

/// docs/method.md numbers the step's phases "N. **Name.**" under "## Time step": the same
/// names in the same order as `STEP`.
#[test]
fn docs_method_numbers_the_phases_of_step() {
    let text = include_str!("../../docs/method.md");
    let start = text
        .find("\n## Time step")
        .expect("docs/method.md has a Time step section");
    let section = &text[start + 1..];
    let end = section[1..].find("\n## ").map_or(section.len(), |e| e + 1);
    let mut names = Vec::new();
    for line in section[..end].lines() {
        let Some((num, rest)) = line.split_once(". **") else {
            continue;
        };
        let Ok(n) = num.trim().parse::<usize>() else {
            continue;
        };
        let name = rest.split("**").next().unwrap_or("");
        let name = name.trim_end_matches('.').to_lowercase();
        names.push((n, name));
    }
    let expected: Vec<(usize, String)> = STEP
        .iter()
        .enumerate()
        .map(|(k, p)| (k + 1, p.name().to_string()))
        .collect();
    assert_eq!(names, expected);
}

#[test]
fn the_first_layout_gives_every_owned_dummy_its_wall_partner() {
    let sim = tiny_dam_break();
    let p = &sim.state.p;
    let mut dummies = 0;
    for i in 0..p.n_owned {
        if p.kind[i] == crate::particles::Kind::Dummy
            && p.partner[i] != crate::particles::NO_PARTNER
        {
            dummies += 1;
            let w = sim.domain.partner_local[i] as usize;
            assert_eq!(p.id[w], p.partner[i]);
            assert_eq!(p.kind[w], crate::particles::Kind::Wall);
        }
    }
    assert!(dummies > 0);
}
