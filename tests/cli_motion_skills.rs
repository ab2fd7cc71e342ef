//! `robotd demo` and `robotd walk`: output and bad input.

mod common;

use common::scratch;

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_robotd(common::repo(), &std::env::temp_dir(), args)
}

#[test]
fn demo_record_learn_and_run() {
    let d = scratch("demo");
    let out_csv = d.join("pour.csv");
    let (code, _, err) = run(&[
        "demo",
        "record",
        "--skill",
        "pour",
        "--seed",
        "9",
        "--out",
        out_csv.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let text = std::fs::read_to_string(&out_csv).unwrap();
    assert!(text.contains("t,x,y,z,tilt") && text.lines().count() > 300);
    let (code, out, err) = run(&["demo", "learn", "--skill", "shake", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["components"].as_u64().unwrap() >= 2);
    let run_csv = d.join("run.csv");
    let (code, out, err) = run(&[
        "demo",
        "run",
        "--skill",
        "pour",
        "--bowl",
        "0.32,-0.10,0.73",
        "--json",
        "--csv",
        run_csv.to_str().unwrap(),
    ]);
    // A bowl 2 cm to the right and 2 cm farther than in the demonstrations: the learned pour,
    // morphed to it, is judged in the physics by the balls that land in it.
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["balls_in_bowl"].as_u64().unwrap() >= 27, "{v}");
    assert_eq!(v["balls"], 30);
    // The stream lands beyond the mouth, the way the bottle tipped: what `[motion.pour]
    // lead_m` allows for (0.055 m).
    let lead = v["stream_lead_m"].as_f64().unwrap();
    assert!((0.03..0.09).contains(&lead), "{v}");
    assert!(v["max_bottle_tilt_deg"].as_f64().unwrap() > 70.0, "{v}");
    assert!(v["final_bottle_tilt_deg"].as_f64().unwrap() < 10.0, "{v}");
    assert!(v["goal_error_m"].as_f64().unwrap() < 0.01, "{v}");
    assert!(
        std::fs::read_to_string(&run_csv)
            .unwrap()
            .starts_with("t,cmd_x")
    );
}

#[test]
fn walk_reports_where_it_stopped() {
    let (code, out, err) = run(&["walk", "--to", "1.5", "--change-at", "3:0.15:0.9", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["stop_error_m"].as_f64().unwrap() < 0.05, "{v}");
    assert!(v["min_zmp_margin_m"].as_f64().unwrap() > 0.0, "{v}");
}

#[test]
fn bad_input_exits_2_with_a_message() {
    for (args, needle) in [
        (
            vec!["demo", "run", "--skill", "pour", "--bowl", "0.9,-0.02,0.73"],
            "out of the right arm's reach",
        ),
        (
            vec!["demo", "run", "--skill", "pour", "--bowl", "0.3,0.1"],
            "three numbers",
        ),
        (
            vec!["demo", "learn", "--skill", "pour", "--components", "500"],
            "samples cannot fit 500 components",
        ),
        (
            vec!["walk", "--to", "1.5", "--step-length", "0.9"],
            "step length",
        ),
        (
            vec!["walk", "--to", "1.5", "--change-at", "3:x"],
            "'x' is not a number",
        ),
    ] {
        let (code, _, err) = run(&args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
