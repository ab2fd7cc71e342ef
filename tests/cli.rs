//! The `robotd` binary: exit codes, messages for bad input, the JSON report.

use std::path::{Path, PathBuf};
use std::process::Command;

fn robotd() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robotd"));
    c.env("ROBOTD_DATA", env!("CARGO_MANIFEST_DIR"))
        .env_remove("RUST_LOG")
        .arg("--log-level")
        .arg("error");
    c
}

fn run(args: &[&str]) -> (i32, String, String) {
    let out = robotd().args(args).output().expect("robotd runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robotd-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn json_report_is_the_last_line() {
    let (code, out, _) = run(&[
        "run",
        "--robot",
        "tx40",
        "--task",
        "hold",
        "--duration",
        "1.5",
        "--json",
    ]);
    assert_eq!(code, 0, "{out}");
    let last = out.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    for key in ["success", "robot", "task", "sim_time_s", "wall_time_s"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(v["success"], true);
    assert_eq!(v["robot"], "tx40");
    assert!((v["sim_time_s"].as_f64().unwrap() - 1.5).abs() < 1e-9);
}

#[test]
fn a_task_needing_unbuilt_parts_is_not_reported_done() {
    // On a state directory with no memory the run first learns the tasks' demonstrations
    // (the robot arrives taught), says so, and goes on.
    let state = scratch("unbuilt");
    let st = state.to_str().unwrap();
    let (code, out, err) = run(&[
        "--state",
        st,
        "run",
        "--robot",
        "mybot-ksr",
        "--task",
        "pour",
        "--duration",
        "1",
        "--json",
    ]);
    assert!(out.contains("learned no task here"), "{out}{err}");
    assert!(state.join("memory/procedural.json").is_file());
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(out.lines().last().unwrap()).unwrap();
    assert_eq!(v["success"], false);
    let missing: Vec<&str> = v["missing_parts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    // Every part is built; one simulated second is not enough for the pour, and the criteria
    // measured in the physics say so.
    assert!(missing.is_empty(), "{missing:?}");
    assert!(out.contains("criteria not met"), "{out}");
}

#[test]
fn unknown_robot_and_task_list_the_available_ones() {
    let (code, _, err) = run(&["run", "--robot", "r2d2", "--task", "hold"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("error: run: unknown robot 'r2d2'; available robots: mybot-ksr, tx40"),
        "{err}"
    );
    let (code, _, err) = run(&["run", "--robot", "tx40", "--task", "dance"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("unknown task 'dance'; available tasks: bread-on-dish, crr-es1, crr-es2, crr-reach, hold, pour, toast, toy-in-box, toy-on-dish, tx40-sweep, water-flowers, wave"),
        "{err}"
    );
    let (code, _, err) = run(&["run", "--robot", "tx40", "--task", "wave"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("task 'wave' is for mybot-ksr, not 'tx40'"),
        "{err}"
    );
}

#[test]
fn malformed_urdf_names_file_and_line() {
    let d = scratch("urdf");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    copy_dir(&root.join("robots"), &d.join("robots"));
    copy_dir(&root.join("tasks"), &d.join("tasks"));
    let urdf = d.join("robots/tx40.urdf");
    let text = std::fs::read_to_string(&urdf).unwrap();
    // Break the closing tag of the third joint.
    let broken = text
        .replacen("</joint>", "</joint", 3)
        .replacen("</joint", "</joint>", 2);
    std::fs::write(&urdf, broken).unwrap();
    let out = robotd()
        .env("ROBOTD_DATA", &d)
        .args(["run", "--robot", "tx40", "--task", "hold"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("tx40.urdf:") && err.contains("malformed XML"),
        "{err}"
    );
    let line: usize = err
        .split("tx40.urdf:")
        .nth(1)
        .unwrap()
        .split(':')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(line > 20, "line {line}");
}

#[test]
fn malformed_robot_toml_names_the_line() {
    let d = scratch("robot-toml");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    copy_dir(&root.join("robots"), &d.join("robots"));
    copy_dir(&root.join("tasks"), &d.join("tasks"));
    let p = d.join("robots/tx40.toml");
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replace("kp = 3000.0", "kp = \"stiff\"");
    std::fs::write(&p, text).unwrap();
    let out = robotd()
        .env("ROBOTD_DATA", &d)
        .args(["run", "--robot", "tx40", "--task", "hold"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        err.contains("tx40.toml: line ") && err.contains("kp"),
        "{err}"
    );
}

#[test]
fn config_errors_name_file_key_value_and_range() {
    let d = scratch("config");
    let bad = d.join("bad.toml");
    std::fs::write(&bad, "[can]\nbitrate = 1000000\ndeadline_cycles = 0\n").unwrap();
    let (code, _, err) = run(&[
        "run",
        "--robot",
        "tx40",
        "--task",
        "hold",
        "--config",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.toml: key 'can.deadline_cycles' = 0: allowed: 1 to 100 cycles"),
        "{err}"
    );
    std::fs::write(&bad, "[can]\nbitrate = \n").unwrap();
    let (code, _, err) = run(&[
        "run",
        "--robot",
        "tx40",
        "--task",
        "hold",
        "--config",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.toml: line 2"), "{err}");
    let (code, _, err) = run(&[
        "run",
        "--robot",
        "tx40",
        "--task",
        "hold",
        "--set",
        "sim.gravty=9",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("--set sim.gravty=9: key 'sim.gravty': unknown field"),
        "{err}"
    );
    let (code, _, err) = run(&[
        "run",
        "--robot",
        "tx40",
        "--task",
        "hold",
        "--set",
        "sim.solver_iterations=lots",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("sim.solver_iterations"), "{err}");
}

#[test]
fn bad_duration_is_rejected() {
    let (code, _, err) = run(&["run", "--robot", "tx40", "--task", "hold", "--duration=-1"]);
    assert_eq!(code, 2);
    assert!(err.contains("--duration"), "{err}");
}

#[test]
fn report_directory_gets_events_and_report() {
    let d = scratch("report");
    let (code, _, _) = run(&[
        "run",
        "--robot",
        "mybot-ksr",
        "--task",
        "hold",
        "--duration",
        "1",
        "--report",
        d.to_str().unwrap(),
    ]);
    assert_eq!(
        code, 1,
        "hold needs 1 s of settling plus some tracking: 1 s gives no tracking samples"
    );
    let events = std::fs::read_to_string(d.join("events.jsonl")).unwrap();
    assert!(events.lines().next().unwrap().contains("\"run-start\""));
    assert!(events.lines().last().unwrap().contains("\"run-end\""));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("report.json")).unwrap()).unwrap();
    assert_eq!(report["robot"], "mybot-ksr");
}

#[test]
fn listings_have_json() {
    let (code, out, _) = run(&["robots", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let dofs: Vec<u64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["dof"].as_u64().unwrap())
        .collect();
    // The TX-40: six arm joints and the gripper's two jaws.
    assert_eq!(dofs, [50, 8]);
    let (code, out, _) = run(&["tasks", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(
        v.as_array()
            .unwrap()
            .iter()
            .any(|t| t["name"] == "pour" && t["runnable_to_success"] == true)
    );
    // A task that does not run to success today says so, and where it falls short: the
    // listing does not promise what a run does not do.
    let toast = v
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "toast")
        .unwrap();
    assert_eq!(toast["runnable_to_success"], false);
    assert!(!toast["known_gap"].as_str().unwrap().is_empty());
    let (code, out, _) = run(&["tasks"]);
    assert_eq!(code, 0);
    let line = |name: &str| {
        out.lines()
            .find(|l| l.starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no {name} row in {out}"))
            .to_string()
    };
    assert!(line("pour").contains(" yes "), "{out}");
    assert!(line("toast").contains(" not yet "), "{out}");
}

/// A scene with two objects placed into each other is bad input (exit 2), and the message names
/// both and where they stand.
#[test]
fn overlapping_scene_objects_are_bad_input() {
    let data = scratch("overlap");
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    for d in ["robots", "pipelines", "models", "config"] {
        std::os::unix::fs::symlink(repo.join(d), data.join(d)).unwrap();
    }
    std::fs::create_dir_all(data.join("tasks")).unwrap();
    let pour = std::fs::read_to_string(repo.join("tasks/pour.toml")).unwrap();
    let moved = pour.replace(
        "position = [0.50, 0.22, 0.81]",
        "position = [0.42, -0.12, 0.81]",
    );
    assert_ne!(
        moved, pour,
        "the yellow bottle's line moved in tasks/pour.toml"
    );
    std::fs::write(data.join("tasks/pour.toml"), moved).unwrap();
    let (code, _, err) = run(&[
        "--data",
        data.to_str().unwrap(),
        "--state",
        scratch("overlap-state").to_str().unwrap(),
        "run",
        "--robot",
        "mybot-ksr",
        "--task",
        "pour",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("'red_bottle' and 'yellow_bottle' overlap") && err.contains("(0.420, -0.120"),
        "{err}"
    );
}
