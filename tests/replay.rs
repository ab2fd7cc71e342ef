//! `robotd run --record DIR` and `robotd replay DIR`: a recorded run's brain, run again on what
//! its world sent, publishes what it published; a changed input shows at or after the change,
//! never before; damaged, cut-short and foreign recordings are refused with the item named.

mod common;

use std::path::{Path, PathBuf};

use robotd::config::Config;
use robotd::msg::Msg;
use robotd::run::recording::{FILE, Recording};
use robotd::run::replay::{ReplayOptions, ReplayReport, replay};
use robotd::run::{RunOptions, run_task};
use robotd::runtime::Phase;
use robotd::runtime::signal::Interrupt;

fn record(
    robot: &str,
    task: &str,
    seed: u64,
    duration_s: f64,
    state: Option<PathBuf>,
    dir: &Path,
) -> Vec<u8> {
    let opts = RunOptions {
        seed,
        duration_s: Some(duration_s),
        state,
        record: Some(dir.to_path_buf()),
        ..RunOptions::new(robot, task)
    };
    run_task(&common::data(), &Config::builtin(), &opts)
        .unwrap()
        .events
        .bytes()
        .to_vec()
}

fn replayed(dir: &Path, until_s: Option<f64>) -> ReplayReport {
    let opts = ReplayOptions {
        until_s,
        interrupt: Interrupt::never(),
        rerun: None,
    };
    replay(&common::data(), dir, &opts).unwrap()
}

#[test]
fn a_recorded_wave_replays_the_same_and_recording_leaves_the_event_log_as_it_was() {
    let dir = common::scratch("replay-wave");
    let with = record("mybot-ksr", "wave", 3, 3.0, None, &dir.join("rec"));
    let opts = RunOptions {
        seed: 3,
        duration_s: Some(3.0),
        ..RunOptions::new("mybot-ksr", "wave")
    };
    let without = run_task(&common::data(), &Config::builtin(), &opts).unwrap();
    assert!(
        with == without.events.bytes(),
        "recording the run changed its event log"
    );
    let r = replayed(&dir.join("rec"), None);
    assert!(r.same, "{}: {:?}", r.summary, r.divergence);
    // The joint script's commands at every CAN cycle were checked; the body's states fed.
    assert!(r.checked >= 300, "{}", r.checked);
    assert!(r.fed >= 300, "{}", r.fed);
    assert_eq!(r.replayed_nodes, ["body"]);
    assert!(
        (r.replayed_until_s - 3.0).abs() < 1e-9,
        "{}",
        r.replayed_until_s
    );

    // A recorded command the script would not give: the replay's first command differs there.
    let mut rec = Recording::read(&dir.join("rec")).unwrap();
    let k = rec
        .messages
        .iter()
        .position(|m| m.node == "posture" && m.tick >= 2000)
        .expect("a command after 1 s");
    let tick = rec.messages[k].tick;
    let Msg::JointCommand(c) = &mut rec.messages[k].msg else {
        panic!("the script publishes joint commands")
    };
    let Some(robotd::msg::JointTarget::Position(q)) = c.targets[0].as_mut() else {
        panic!("a position target")
    };
    *q += 0.1;
    rec.write(&dir.join("edited")).unwrap();
    let r = replayed(&dir.join("edited"), None);
    let d = r
        .divergence
        .expect("the edited command is not what the script gives");
    assert_eq!(
        (d.tick, d.node.as_str(), d.topic.as_str()),
        (tick, "posture", "joint_commands")
    );
    assert!(!r.same);
    assert!(d.recorded.is_some() && d.replayed.is_some() && d.recorded != d.replayed);
}

#[test]
fn a_recorded_crr_trial_replays_the_same_and_an_edited_sensor_value_diverges_at_or_after_it() {
    let dir = common::scratch("replay-crr");
    let state = dir.join("state");
    // Seed 961: the eye has found the containers by 10 s; the first cue is "go", and from
    // 10.6 s to 13.7 s the robot reaches for the ball by visual servoing.
    record(
        "tx40",
        "crr-reach",
        961,
        16.0,
        Some(state),
        &dir.join("rec"),
    );
    let r = replayed(&dir.join("rec"), None);
    assert!(r.same, "{}: {:?}", r.summary, r.divergence);
    assert_eq!(r.replayed_nodes, ["body", "experimenter"]);
    // The cognitive module's acts, the visuomotor module's velocities, the gripper: all checked.
    assert!(r.checked >= 800, "{}", r.checked);
    let rec = Recording::read(&dir.join("rec")).unwrap();
    let topics: std::collections::BTreeSet<&str> =
        rec.messages.iter().map(|m| m.topic.as_str()).collect();
    for topic in ["steps", "vmc", "aus", "vis"] {
        assert!(
            topics.contains(topic),
            "the recording has no '{topic}': {topics:?}"
        );
    }

    // One joint angle of the proprioception 0.05 rad off for 0.1 s from 12 s, while the
    // visuomotor module servos on it (prs is a sensor topic: a reader sees the newest).
    let mut edited = rec.clone();
    let mut first = None;
    for m in edited
        .messages
        .iter_mut()
        .filter(|m| m.node == "body" && m.topic == "prs" && (24_000..24_200).contains(&m.tick))
    {
        let Msg::JointStates(s) = &mut m.msg else {
            panic!("prs carries joint states")
        };
        s.position[1] += 0.05;
        first.get_or_insert(m.tick);
    }
    let tick = first.expect("joint states after 12 s");
    edited.write(&dir.join("edited")).unwrap();
    let r = replayed(&dir.join("edited"), None);
    let d = r.divergence.expect("the brain reads the edited angle");
    assert!(
        d.tick >= tick,
        "diverged at tick {} before the edit at {tick}",
        d.tick
    );
    assert!(d.phase == Phase::Process);
    // Before the edit, the replay is the recording's: cut just before it, it is the same.
    let before = replayed(&dir.join("edited"), Some((tick - 1) as f64 * 0.0005));
    assert!(before.same, "{}: {:?}", before.summary, before.divergence);
    assert!(
        before.checked > 0 && before.checked <= r.checked,
        "{} {}",
        before.checked,
        r.checked
    );
}

#[test]
fn damaged_cut_short_and_foreign_recordings_are_refused_naming_the_item() {
    let dir = common::scratch("replay-bad");
    record("mybot-ksr", "wave", 0, 1.0, None, &dir.join("rec"));
    let err = |d: &Path| match replay(
        &common::data(),
        d,
        &ReplayOptions {
            until_s: None,
            interrupt: Interrupt::never(),
            rerun: None,
        },
    ) {
        Ok(r) => panic!("{} replayed: {}", d.display(), r.summary),
        Err(e) => e.to_string(),
    };
    // No recording at all.
    let e = err(&dir.join("nothing"));
    assert!(
        e.contains("no recording here") && e.contains("--record"),
        "{e}"
    );

    // Cut short: half the file.
    let bytes = std::fs::read(dir.join("rec").join(FILE)).unwrap();
    std::fs::create_dir_all(dir.join("cut")).unwrap();
    std::fs::write(dir.join("cut").join(FILE), &bytes[..bytes.len() / 2]).unwrap();
    let e = err(&dir.join("cut"));
    assert!(e.contains("item ") && e.contains(FILE), "{e}");

    // Not a recording.
    std::fs::create_dir_all(dir.join("junk")).unwrap();
    std::fs::write(dir.join("junk").join(FILE), b"not gzip at all").unwrap();
    let e = err(&dir.join("junk"));
    assert!(e.contains("item 1"), "{e}");

    // Another robotd's.
    let mut rec = Recording::read(&dir.join("rec")).unwrap();
    rec.header.robotd = "0.0.1".into();
    rec.write(&dir.join("old")).unwrap();
    let e = err(&dir.join("old"));
    assert!(
        e.contains("robotd 0.0.1") && e.contains("record the run again"),
        "{e}"
    );
}

#[test]
fn robotd_replay_exits_0_when_the_same_1_when_it_diverged_and_2_for_bad_input() {
    let dir = common::scratch("replay-cli");
    let state = dir.join("state");
    let rec = dir.join("rec");
    let rec_s = rec.to_str().unwrap();
    let (code, out, err) = common::run_robotd(
        common::repo(),
        &state,
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            "wave",
            "--duration",
            "2",
            "--record",
            rec_s,
        ],
    );
    assert!(code == 0 || code == 1, "{code}: {err}");
    assert!(out.contains("robotd replay"), "{out}");
    let (code, out, err) = common::run_robotd(common::repo(), &state, &["replay", rec_s, "--json"]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("same: all"), "{out}");
    let json: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(json["same"], true);

    let mut r = Recording::read(&rec).unwrap();
    let m = r
        .messages
        .iter_mut()
        .rev()
        .find(|m| m.node == "posture")
        .unwrap();
    let Msg::JointCommand(c) = &mut m.msg else {
        panic!()
    };
    c.targets[0] = None;
    r.write(&dir.join("edited")).unwrap();
    let (code, out, _) = common::run_robotd(
        common::repo(),
        &state,
        &["replay", dir.join("edited").to_str().unwrap()],
    );
    assert_eq!(code, 1, "{out}");
    assert!(
        out.contains("diverged at t =") && out.contains("recorded:"),
        "{out}"
    );

    let (code, _, err) =
        common::run_robotd(common::repo(), &state, &["replay", "/nonexistent/dir"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("no recording here"), "{err}");
    let (code, _, err) =
        common::run_robotd(common::repo(), &state, &["replay", rec_s, "--until", "-1"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, err) = common::run_robotd(
        common::repo(),
        &state,
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            "wave",
            "--realtime",
            "--duration",
            "1",
            "--record",
            rec_s,
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--record") && err.contains("lockstep"),
        "{err}"
    );
}
