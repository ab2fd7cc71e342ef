//! The TX-40's visual servo loop and CRR's joint-limit experiment (Figs. 2.9-2.11).

mod common;

use robotd::config::Config;
use robotd::crr::servo::{ServoSettings, joint_limit_setup, run};
use robotd::visuomotor::InteractionScheme;

fn experiment(secondary: bool) -> (f64, f64, f64) {
    let spec = common::robot("tx40");
    let config = Config::builtin();
    let (spec, q0, points, desired) = joint_limit_setup(&spec, -10.0, 5.0);
    let settings = ServoSettings {
        lambda: 0.5,
        scheme: InteractionScheme::Current,
        joint_limits: secondary.then_some((0.5, 1.0)),
        duration_s: 12.0,
    };
    let out = run(&spec, &config, &q0, &points, &desired, &settings);
    assert!(out.stopped.is_none(), "{:?}", out.stopped);
    let first: f64 = out.log[0].error.iter().map(|e| e * e).sum();
    let q6_max = out.log.iter().map(|r| r.q[5].abs()).fold(0.0, f64::max);
    println!(
        "secondary task {secondary}: squared error {first:.3e} -> {:.3e}, |q6| at most {:.2} deg",
        out.final_err_sq(),
        q6_max.to_degrees()
    );
    (first, out.final_err_sq(), q6_max)
}

#[test]
fn joint_limit_avoidance_lets_the_task_converge_with_q6_inside() {
    let (first, last_without, q6_without) = experiment(false);
    let (_, last_with, q6_with) = experiment(true);
    let limit = 5f64.to_radians();
    // Without the secondary task q6 runs into its limit; the error then decays only through
    // joint 4's share of the minimum-norm solution, and is far from done after 12 s.
    assert!(q6_without > limit - 0.002, "q6 reached {q6_without}");
    assert!(
        last_without > 1e-3 * first,
        "without: {last_without} of {first}"
    );
    assert!(
        last_without > 50.0 * last_with,
        "without {last_without}, with {last_with}"
    );
    // With it the task converges and q6 stays inside its limits.
    assert!(last_with < 1e-4 * first, "with: {last_with} of {first}");
    assert!(q6_with < limit - 0.005, "q6 reached {q6_with}");
}

#[test]
fn the_tx40_reaches_the_object_from_50_seeded_placements() {
    use robotd::crr::servo::reach_setup;
    let spec = common::robot("tx40");
    let config = Config::builtin();
    let settings = ServoSettings {
        lambda: 1.0,
        scheme: InteractionScheme::Current,
        joint_limits: None,
        duration_s: 6.0,
    };
    for seed in 0..50 {
        let (q0, points, desired) = reach_setup(&spec, seed);
        let out = run(&spec, &config, &q0, &points, &desired, &settings);
        assert!(out.stopped.is_none(), "seed {seed}: {:?}", out.stopped);
        let first: f64 = out.log[0].error.iter().map(|e| e * e).sum();
        assert!(
            out.final_err_sq() < 1e-4 * first,
            "seed {seed}: {first} -> {}",
            out.final_err_sq()
        );
    }
}
