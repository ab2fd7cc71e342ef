//! A lockstep run with a seed is reproducible byte for byte.

mod common;

use robotd::config::Config;
use robotd::run::{RunOptions, run_task};

fn events(task: &str, robot: &str, seed: u64, sets: &[&str]) -> Vec<u8> {
    events_with(task, robot, seed, sets, false)
}

fn events_with(task: &str, robot: &str, seed: u64, sets: &[&str], frames: bool) -> Vec<u8> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let config = Config::load(None, &sets).unwrap();
    // The pour's task comes from memory: learn it first.
    let state =
        (task == "pour").then(|| common::learned_state(&format!("determinism-{seed}"), &["pour"]));
    let opts = RunOptions {
        seed,
        duration_s: Some(2.0),
        state,
        frames,
        ..RunOptions::new(robot, task)
    };
    run_task(&common::data(), &config, &opts)
        .unwrap()
        .events
        .bytes()
        .to_vec()
}

#[test]
fn same_seed_same_event_log() {
    // Frame losses and object placement both draw from the seed. (With 2 % of frames lost a
    // node misses 3 cycles in a row within 2 s, and the safe hold ends the run: a node is
    // declared dead here only after 20.)
    let sets = ["faults.drop_rate=0.02", "can.deadline_cycles=20"];
    let a = events("pour", "mybot-ksr", 7, &sets);
    let b = events("pour", "mybot-ksr", 7, &sets);
    assert!(a.len() > 10_000, "the log has content");
    // The pipeline's messages are in the log: the joint states and the head's commands (the gaze
    // looking around) on every CAN cycle.
    let text = String::from_utf8(a.clone()).unwrap();
    let count = |topic: &str| {
        text.lines()
            .filter(|l| l.contains(&format!("\"event\":\"{topic}\"")))
            .count()
    };
    assert!(count("head_commands") >= 200, "{}", count("head_commands"));
    assert!(count("joint_states") >= 150, "{}", count("joint_states"));
    // The iOA loop's messages too: what the camera saw (at 10 Hz, `[schedule]
    // camera_period_us`), and the behaviour chosen.
    assert!(count("table_scene") >= 15, "{}", count("table_scene"));
    assert!(count("behaviour") >= 1, "{}", count("behaviour"));
    assert!(a == b, "two runs with seed 7 differ");
    // The report's frames only read: the log is the same with them taken.
    let f = events_with("pour", "mybot-ksr", 7, &sets, true);
    assert!(a == f, "taking the report's frames changed the run");
    let c = events("pour", "mybot-ksr", 8, &sets);
    assert!(a != c, "another seed gives another run");
}

#[test]
fn full_dynamics_is_deterministic_too() {
    let a = events("tx40-sweep", "tx40", 1, &[]);
    let b = events("tx40-sweep", "tx40", 1, &[]);
    assert!(a == b);
}
