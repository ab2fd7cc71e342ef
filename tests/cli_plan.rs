//! `robotd plan`: the benchmark problem, robots in scenes, and every bad input of the issue.

mod common;

use common::scratch;

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_robotd(common::repo(), &std::env::temp_dir(), args)
}

const PROBLEM: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/tx40-tabletop.toml");

fn scene() -> std::path::PathBuf {
    let d = scratch("plan-scene");
    let p = d.join("scene.toml");
    std::fs::write(
        &p,
        r#"
[[obstacles]]
name = "table"
type = "box"
position = [0.0, 0.0, -0.05]
half_extents = [1.0, 1.0, 0.05]
[[obstacles]]
name = "post"
type = "cylinder"
position = [0.35, 0.0, 0.2]
radius = 0.04
height = 0.4
"#,
    )
    .unwrap();
    p
}

#[test]
fn the_benchmark_problem_prints_the_fields_a_program_needs() {
    let (code, out, err) = run(&[
        "plan",
        "--problem",
        PROBLEM,
        "--iterations",
        "800",
        "--time",
        "30",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["success"], true);
    assert!(v["time_to_first_solution_ms"].as_f64().unwrap() > 0.0);
    let fin = v["final_cost"].as_f64().unwrap();
    assert!(fin > 1.3148 && fin < 3.0, "{fin}");
    for key in ["cost_at_0_1s", "cost_at_1s"] {
        assert!(v.get(key).is_some(), "{key} missing");
    }
    assert!(v["path"].as_array().unwrap().len() >= 3);
}

#[test]
fn a_short_budget_reports_null_for_the_costs_it_did_not_reach() {
    let (code, out, err) = run(&["plan", "--problem", PROBLEM, "--time", "0.05", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(
        v["cost_at_0_1s"].is_null() && v["cost_at_1s"].is_null(),
        "{v}"
    );
    assert!(v["final_cost"].is_number());
}

#[test]
fn an_exhausted_budget_exits_1_with_the_best_partial_result() {
    let (code, _, err) = run(&[
        "plan",
        "--problem",
        PROBLEM,
        "--planner",
        "rrt-connect",
        "--iterations",
        "1",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("closest state reached") && err.contains("rad from the goal"),
        "{err}"
    );
}

#[test]
fn a_robot_plans_around_a_post_to_a_pose_goal() {
    let s = scene();
    let (code, out, err) = run(&[
        "plan",
        "--robot",
        "tx40",
        "--scene",
        s.to_str().unwrap(),
        "--start",
        "0.6,1.0,1.0,0,1.0,0",
        "--goal",
        "-0.6,1.0,1.0,0,1.0,0",
        "--iterations",
        "300",
        "--time",
        "30",
        "--simplify",
        "100",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("path found") && out.contains("after shortcutting"),
        "{out}"
    );
    let (code, out, err) = run(&[
        "plan",
        "--robot",
        "mybot-ksr",
        "--goal-pose",
        "0.35,0.25,0.95",
        "--iterations",
        "100",
        "--time",
        "30",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("arm 'left'"), "{out}");
}

#[test]
fn bad_input_is_explained_with_exit_2() {
    let s = scene();
    let sc = s.to_str().unwrap();
    // Unreachable: says how far.
    let (code, _, err) = run(&["plan", "--robot", "tx40", "--goal-pose", "2,0,0.3"]);
    assert_eq!(code, 2);
    assert!(err.contains("unreachable") && err.contains(" m "), "{err}");
    // Start in collision: names the links and the obstacle.
    let (code, _, err) = run(&[
        "plan",
        "--robot",
        "tx40",
        "--scene",
        sc,
        "--start",
        "0,2.0,0,0,0,0",
        "--goal",
        "0,0,0,0,0,0",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("start is invalid") && err.contains("'post'") && err.contains("link_"),
        "{err}"
    );
    // Goal outside the joint limits.
    let (code, _, err) = run(&["plan", "--robot", "tx40", "--goal", "0,0,0,0,0,9"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("outside its limits") && err.contains("joint_6"),
        "{err}"
    );
    // Malformed scene.
    let d = scratch("plan-bad-scene");
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        "[[obstacles]]\nname = 'x'\ntype = 'box'\nradius = 0.1\nhalf_extents = [0.1, 0.1]\n",
    )
    .unwrap();
    let (code, _, err) = run(&[
        "plan",
        "--robot",
        "tx40",
        "--scene",
        bad.to_str().unwrap(),
        "--goal",
        "0,0,0,0,0,0",
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.toml") && err.contains("obstacles[0]"),
        "{err}"
    );
    // Wrong number of joints, a bad number, an unknown arm, a bad time.
    for (args, needle) in [
        (
            vec!["plan", "--robot", "tx40", "--goal", "0,0,0"],
            "has 6 joints",
        ),
        (
            vec!["plan", "--robot", "tx40", "--goal", "0,0,x,0,0,0"],
            "'x'",
        ),
        (
            vec![
                "plan",
                "--robot",
                "mybot-ksr",
                "--arm",
                "middle",
                "--goal",
                "0,0,0,0,0",
            ],
            "no arm 'middle'",
        ),
        (vec!["plan", "--problem", PROBLEM, "--time", "-1"], "--time"),
        (
            vec!["plan", "--problem", "/nonexistent.toml"],
            "cannot read",
        ),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

#[test]
fn a_robot_without_arms_is_bad_input_not_a_panic() {
    // A data root whose TX-40 file lists no [[arms]].
    let d = scratch("plan-no-arms");
    std::fs::create_dir_all(d.join("robots")).unwrap();
    std::fs::create_dir_all(d.join("tasks")).unwrap();
    let repo = common::repo();
    std::fs::copy(repo.join("robots/tx40.urdf"), d.join("robots/tx40.urdf")).unwrap();
    let toml = std::fs::read_to_string(repo.join("robots/tx40.toml")).unwrap();
    let cut = toml.find("[[arms]]").expect("the shipped TX-40 has arms");
    std::fs::write(d.join("robots/tx40.toml"), &toml[..cut]).unwrap();
    for goal in [["--goal-pose", "0.3,0,0.3"], ["--goal", "0,0,0,0,0,0"]] {
        let (code, _, err) = common::run_robotd(
            &d,
            &std::env::temp_dir(),
            &["plan", "--robot", "tx40", goal[0], goal[1]],
        );
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("no [[arms]]"), "{err}");
    }
}
