//! The command line's common shape: `--json` prints one JSON value on the last line of stdout in
//! every command, lists go through one parser (clap's value delimiter, numbers checked finite),
//! and tools find their robot in the data, not in code.

mod common;

use common::{run_robotd, scratch};

fn data() -> std::path::PathBuf {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs a command with `--json` and returns the last line of stdout, parsed; every other line
/// of stdout must not be JSON (a pretty-printed object would be).
fn json(state: &std::path::Path, args: &[&str]) -> serde_json::Value {
    let (code, out, err) = run_robotd(&data(), state, args);
    assert!(code == 0 || code == 1, "{args:?}: exit {code}: {err}");
    let lines: Vec<&str> = out.lines().collect();
    let last = lines
        .last()
        .unwrap_or_else(|| panic!("{args:?}: no stdout"));
    let v: serde_json::Value = serde_json::from_str(last)
        .unwrap_or_else(|e| panic!("{args:?}: the last line is not JSON ({e}): {last}"));
    assert!(v.is_object() || v.is_array(), "{args:?}: {v}");
    for l in &lines[..lines.len() - 1] {
        assert!(
            !(l.starts_with('{') || l.starts_with('[') || l.trim() == "}"),
            "{args:?}: JSON spread over several lines: {out}"
        );
    }
    v
}

#[test]
fn every_json_answer_is_one_line() {
    let state = scratch("shape-json");
    let s = &state;
    assert!(json(s, &["robots", "--json"]).is_array());
    assert!(json(s, &["tasks", "--json"]).is_array());
    assert!(json(s, &["graph", "--pipeline", "ioa", "--json"])["nodes"].is_array());
    let v = json(
        s,
        &[
            "doc-mot",
            "--densities",
            "0.3,0.3,0.2",
            "--values",
            "1,0.5,0",
            "--json",
        ],
    );
    assert!(v["choquet"].is_number());
    let v = json(
        s,
        &[
            "behaviors",
            "explain",
            "--situation",
            "1.2,0.8,0.5,10",
            "--json",
        ],
    );
    assert!(v["winner"].is_string());
    let recs = state.join("recs.txt");
    std::fs::write(&recs, "1.5,1.0,0.6,0,approach\n0.3,0.05,0.6,0,grasp\n").unwrap();
    let v = json(s, &["teach", "--file", recs.to_str().unwrap(), "--json"]);
    assert_eq!(v["recommendations"], 2);
    let v = json(s, &["learn", "--json"]);
    assert!(v["learned"].is_array(), "{v}");
    assert!(json(s, &["memory", "show", "--json"])["procedures"].is_array());
    let v = json(s, &["experiment", "crr-es1", "--responses", "5", "--json"]);
    assert!(v["cases"].is_array(), "{v}");
    assert!(json(s, &["decision", "show", "--json"])["entries"].is_array());
    let v = json(
        s,
        &[
            "servo",
            "simulate",
            "--start",
            "0.1,0,1,0,0,0.2",
            "--goal",
            "0,0,0.8,0,0,0",
            "--iterations",
            "20",
            "--json",
        ],
    );
    assert_eq!(v["iterations"], 20);
    let v = json(
        s,
        &[
            "plan",
            "--problem",
            "tests/data/tx40-tabletop.toml",
            "--iterations",
            "300",
            "--time",
            "60",
            "--json",
        ],
    );
    assert!(v.get("success").is_some(), "{v}");
    let v = json(s, &["demo", "learn", "--skill", "pour", "--json"]);
    assert!(v["components"].is_number());
    let v = json(s, &["walk", "--to", "0.4", "--json"]);
    assert!(v["stop_error_m"].is_number());
}

#[test]
fn lists_are_checked_by_one_parser() {
    let state = scratch("shape-lists");
    for (args, needle) in [
        (
            vec!["doc-mot", "--densities", "0.3,x", "--values", "1,0"],
            "'x' is not a number",
        ),
        (
            vec!["doc-mot", "--densities", "0.3,NaN", "--values", "1,0"],
            "not a finite number",
        ),
        (
            vec!["plan", "--robot", "tx40", "--goal", "0,0,inf,0,0,0"],
            "not a finite number",
        ),
        (
            vec!["plan", "--robot", "tx40", "--goal-pose", "0.3,0"],
            "x,y,z or x,y,z,rx,ry,rz",
        ),
        (
            vec![
                "servo",
                "simulate",
                "--start",
                "0,0,1,0,0",
                "--goal",
                "0,0,1,0,0,0",
            ],
            "six numbers",
        ),
        (
            vec!["walk", "--to", "1", "--change-at", "3:0.1"],
            "T:LENGTH:PERIOD",
        ),
        (
            vec![
                "perceive",
                "--rgb",
                "a.png",
                "--depth",
                "b.png",
                "--intrinsics",
                "525,525,1",
            ],
            "fx,fy,cx,cy",
        ),
    ] {
        let (code, _, err) = run_robotd(&data(), &state, &args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn tools_take_their_robot_from_the_data() {
    let state = scratch("shape-robots");
    // The wrong architecture is refused with the robots that fit.
    let (code, _, err) = run_robotd(&data(), &state, &["walk", "--to", "0.4", "--robot", "tx40"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("runs the crr pipeline") && err.contains("mybot-ksr"),
        "{err}"
    );
    // A copy of the humanoid under another name is found with no name given, because it is
    // the only robot of the ioa pipeline in that data root.
    let d = scratch("shape-robots-data");
    for sub in ["config", "tasks", "pipelines"] {
        copy_tree(&data().join(sub), &d.join(sub));
    }
    std::fs::create_dir_all(d.join("robots")).unwrap();
    for f in ["mybot-ksr.urdf", "tx40.urdf", "tx40.toml"] {
        std::fs::copy(data().join("robots").join(f), d.join("robots").join(f)).unwrap();
    }
    let toml = std::fs::read_to_string(data().join("robots/mybot-ksr.toml")).unwrap();
    std::fs::write(
        d.join("robots/humanoid.toml"),
        toml.replace("name = \"mybot-ksr\"", "name = \"humanoid\""),
    )
    .unwrap();
    let (code, out, err) = run_robotd(&d, &state, &["walk", "--to", "0.4", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("stop_error_m"), "{out}");
    // Two robots of one architecture and no name: ask for one.
    std::fs::write(
        d.join("robots/twin.toml"),
        toml.replace("name = \"mybot-ksr\"", "name = \"twin\""),
    )
    .unwrap();
    let (code, _, err) = run_robotd(&d, &state, &["walk", "--to", "0.4"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("humanoid, twin") && err.contains("--robot"),
        "{err}"
    );
}

fn copy_tree(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if e.file_type().unwrap().is_dir() {
            copy_tree(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}
