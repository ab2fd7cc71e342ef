//! `robotd run --rerun FILE` (feature `rerun`): the `.rrd` a run writes, read back with rerun's
//! own decoder, holds the robot, the camera, what perception saw, the gaze, the behaviours
//! with their evaluations, and the world's objects; the event log is the one of a run without
//! it. A recording in a directory that does not exist is refused; a viewer that does not answer
//! leaves the run to go on.
#![cfg(feature = "rerun")]

mod common;

use robotd::config::Config;
use robotd::run::{RunOptions, run_task};
use robotd::viewer::RerunSink;
use robotd::viewer::rerun::entities_in;

fn pour(rerun: Option<RerunSink>, state: &std::path::Path) -> Result<Vec<u8>, String> {
    run("pour", 6.0, rerun, Some(state))
}

fn run(
    task: &str,
    duration_s: f64,
    rerun: Option<RerunSink>,
    state: Option<&std::path::Path>,
) -> Result<Vec<u8>, String> {
    let opts = RunOptions {
        seed: 1,
        duration_s: Some(duration_s),
        state: state.map(|s| s.to_path_buf()),
        rerun,
        ..RunOptions::new("mybot-ksr", task)
    };
    run_task(&common::data(), &Config::builtin(), &opts)
        .map(|o| o.events.bytes().to_vec())
        .map_err(|e| e.to_string())
}

#[test]
fn a_pour_recorded_for_rerun_holds_the_robot_the_camera_what_was_seen_and_the_behaviours() {
    let state = common::learned_state("viewer-pour", &["pour"]);
    let dir = common::scratch("viewer-pour-out");
    let rrd = dir.join("pour.rrd");
    let with = pour(Some(RerunSink::File(rrd.clone())), &state).unwrap();
    let without = pour(None, &state).unwrap();
    assert!(with == without, "the rerun recording changed the event log");

    let entities = entities_in(&rrd).unwrap();
    let has = |e: &str| entities.iter().any(|x| x == e);
    for e in [
        // The robot, posed from its joints, with its URDF shapes.
        "/world/robot",
        "/world/robot/head",
        "/world/robot/head/shape0",
        // The head camera's view, with what perception found on it.
        "/world/camera/camera",
        "/world/camera/camera/rgb",
        "/world/camera/camera/depth",
        "/world/camera/camera/table_scene",
        // The RANSAC plane's inliers and the objects, in the world.
        "/world/table_scene/plane_inliers",
        "/world/table_scene/objects",
        "/world/objects",
        "/world/gaze",
        // The task recalled (at 5.25 s, once the red bottle is seen).
        "/topics/task",
        // The walk that begins then: its planned footsteps, and the ZMP with its path.
        "/world/footsteps",
        "/world/zmp",
        "/world/zmp/path",
        // The CAN bus's load in each cycle.
        "/topics/can_bus/load",
        "/topics/can_bus/frames",
        // The behaviour chosen with each E(b), and the tracking errors as time series.
        "/topics/behaviour",
        "/topics/joint_states/tracking_error/neck_yaw",
        // The world as simulated.
        "/world/truth/table",
        "/world/truth/objects/red_bottle",
    ] {
        assert!(has(e), "no {e} in the recording: {entities:?}");
    }
    assert!(
        entities
            .iter()
            .any(|e| e.starts_with("/topics/behaviour/E/")),
        "no E(b) series: {entities:?}"
    );
}

#[test]
fn a_planned_path_is_drawn_in_the_world_where_the_arm_would_take_the_wrist() {
    use robotd::clock::Tick;
    use robotd::msg::{JointStates, Msg, Trajectory};
    use robotd::runtime::{Phase, Published};
    use robotd::viewer::rerun::{Viewer, ViewerSetup};

    let spec = common::robot("mybot-ksr");
    let arm = &spec.arms[0];
    let setup = ViewerSetup::for_robot(&spec, &["body".into()]);
    let dir = common::scratch("viewer-plan");
    let rrd = dir.join("plan.rrd");
    let mut viewer = Viewer::open(&RerunSink::File(rrd.clone()), setup)
        .unwrap()
        .unwrap();
    let n = spec.model.dof_count();
    let states = Msg::JointStates(JointStates {
        stamp_us: 0,
        position: vec![0.0; n],
        velocity: vec![0.0; n],
    });
    let plan = Msg::Trajectory(Trajectory {
        dofs: arm.dofs.clone(),
        times: vec![0.0, 1.0],
        points: vec![vec![0.0; arm.dofs.len()], vec![0.3; arm.dofs.len()]],
    });
    for (node, topic, msg) in [
        ("body", "joint_states", &states),
        ("behaviours", "plan", &plan),
    ] {
        viewer.message(&Published {
            phase: Phase::Process,
            tick: Tick::start(),
            node,
            topic,
            msg,
        });
    }
    viewer.flush();
    drop(viewer);
    let entities = entities_in(&rrd).unwrap();
    assert!(
        entities.iter().any(|e| e == "/world/plan"),
        "no planned path: {entities:?}"
    );
}

#[test]
fn a_recording_in_a_missing_directory_is_refused_and_a_silent_viewer_is_only_a_warning() {
    let wave = |rerun| run("wave", 1.0, rerun, None);
    let e = wave(Some(RerunSink::File("/nonexistent/dir/out.rrd".into()))).unwrap_err();
    assert!(
        e.contains("/nonexistent/dir") && e.contains("does not exist"),
        "{e}"
    );
    let e = wave(Some(RerunSink::Connect("http://127.0.0.1:9".into()))).unwrap_err();
    assert!(e.contains("rerun+http://"), "{e}");
    // Port 9 (discard) has no viewer: the run goes on, and logs what it would have.
    let silent = wave(Some(RerunSink::Connect(
        "rerun+http://127.0.0.1:9/proxy".into(),
    )))
    .unwrap();
    assert!(silent == wave(None).unwrap());
}
