//! The TX-40's visual servo loop and CRR's joint-limit experiment (Figs. 2.9-2.11).

mod common;

use robotd::config::Config;
use robotd::crr::servo::{ServoSettings, Vision, joint_limit_setup, run};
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
    let out = run(
        &spec,
        &config,
        &q0,
        &Vision::Projected(points),
        &desired,
        &settings,
    )
    .unwrap();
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
    use robotd::crr::servo::{GRASP_DEPTH_M, reach_setup};
    let spec = common::robot("tx40");
    let config = Config::builtin();
    let settings = ServoSettings {
        lambda: 1.0,
        scheme: InteractionScheme::Current,
        joint_limits: None,
        duration_s: 6.0,
    };
    let mut worst: f64 = 0.0;
    for seed in 0..50 {
        let r = reach_setup(&spec, &config, seed, config.visuomotor.binning).unwrap();
        let out = run(&spec, &config, &r.q0, &r.vision, &r.desired, &settings).unwrap();
        assert!(out.stopped.is_none(), "seed {seed}: {:?}", out.stopped);
        let rms = out.final_rms_px(spec.camera.fx);
        let first: f64 = out.log[0].error.iter().map(|e| e * e).sum();
        assert!(
            out.reached(spec.camera.fx, config.visuomotor.tolerance_px),
            "seed {seed}: squared error {first} -> {}, RMS {rms} px",
            out.final_err_sq()
        );
        // The features were perceived on rendered frames; the ball really is at the grasp
        // pose: centred, GRASP_DEPTH_M ahead.
        let q = &out.log.last().unwrap().q;
        let camera = spec.base_pose * spec.model.link_pose(q, spec.camera_link);
        let ball = camera.inverse() * r.ball;
        let off = (ball.coords - nalgebra::Vector3::new(0.0, 0.0, GRASP_DEPTH_M)).norm();
        worst = worst.max(off);
        assert!(
            off < 0.005,
            "seed {seed}: the ball is {off} m from the grasp pose"
        );
    }
    eprintln!("worst distance from the grasp pose over 50 reaches: {worst} m");
}

#[test]
fn the_reach_stops_safely_when_the_eye_loses_the_ball() {
    use robotd::crr::servo::{look, reach_setup};
    use robotd::visuomotor::ServoError;
    let spec = common::robot("tx40");
    let config = Config::builtin();
    let r = reach_setup(&spec, &config, 0, config.visuomotor.binning).unwrap();
    // The arm turned a quarter turn away: the ball is out of view from the first frame.
    let mut q0 = r.q0.clone();
    q0[0] += std::f64::consts::FRAC_PI_2;
    let settings = ServoSettings {
        lambda: 1.0,
        scheme: InteractionScheme::Current,
        joint_limits: None,
        duration_s: 1.0,
    };
    let out = run(&spec, &config, &q0, &r.vision, &r.desired, &settings).unwrap();
    assert!(
        matches!(out.stopped, Some(ServoError::NotSeen(_))),
        "{:?}",
        out.stopped
    );
    assert!(out.log.is_empty());
    assert!(!out.reached(spec.camera.fx, config.visuomotor.tolerance_px));
    // From the start pose the same eye sees it.
    let seen = look(&spec, &config, &r.q0, &r.vision).unwrap();
    let robotd::msg::Msg::ImageFeatures(f) = seen else {
        panic!("{seen:?}")
    };
    assert_eq!(f.lost, None);
    assert_eq!(f.points.len(), 2);
    let turned = look(&spec, &config, &q0, &r.vision).unwrap();
    let robotd::msg::Msg::ImageFeatures(f) = turned else {
        panic!("{turned:?}")
    };
    assert!(f.lost.is_some() && f.points.is_empty(), "{f:?}");
}
