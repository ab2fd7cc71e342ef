//! `robotd servo simulate` and `robotd servo experiment joint-limits`.

mod common;

use common::scratch;

fn run(args: &[&str]) -> (i32, String, String) {
    common::run_robotd(common::repo(), &std::env::temp_dir(), args)
}

const START: &str = "0.15,-0.1,1,0.174533,-0.174533,0.872665";

#[test]
fn simulate_writes_the_csv_and_the_plot() {
    let d = scratch("sim");
    let csv = d.join("ibvs.csv");
    let png = d.join("ibvs.png");
    let (code, out, err) = run(&[
        "servo",
        "simulate",
        "--start",
        START,
        "--goal",
        "0,0,0.75,0,0,0",
        "--points",
        "square:0.2",
        "--lambda",
        "0.5",
        "--dt",
        "0.04",
        "--iterations",
        "250",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        png.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["monotonic"], true);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(
        text.lines().next().unwrap(),
        "iter,err_sq,vx,vy,vz,wx,wy,wz"
    );
    assert_eq!(text.lines().count(), 251);
    let png_bytes = std::fs::read(&png).unwrap();
    assert_eq!(&png_bytes[1..4], b"PNG");
}

#[test]
fn simulate_rejects_bad_input_and_stops_safely_when_features_are_lost() {
    for (args, want) in [
        (
            vec!["--start", "0,0,1,0,0", "--goal", "0,0,1,0,0,0"],
            "expected six numbers",
        ),
        (
            vec!["--start", "0,0,-1,0,0,0", "--goal", "0,0,1,0,0,0"],
            "at or behind the camera",
        ),
        (
            vec!["--start", START, "--goal", "0,0,1,0,0,0", "--lambda", "0"],
            "gain must be positive",
        ),
        (
            vec![
                "--start",
                START,
                "--goal",
                "0,0,1,0,0,0",
                "--points",
                "square:-1",
            ],
            "side must be positive",
        ),
    ] {
        let mut a = vec!["servo", "simulate"];
        a.extend(args);
        let (code, _, err) = run(&a);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(want), "{err}");
    }
    // A gain far too high for the step overshoots the target plane: the points end up behind
    // the camera, and the run stops there.
    let (code, out, _) = run(&[
        "servo",
        "simulate",
        "--start",
        START,
        "--goal",
        "0,0,0.2,0,0,0",
        "--lambda",
        "60",
        "--dt",
        "0.1",
    ]);
    assert_eq!(code, 1, "{out}");
    assert!(out.contains("stopped safely"), "{out}");
}

#[test]
fn the_joint_limit_experiment_writes_its_report() {
    let d = scratch("jl");
    let (code, out, err) = run(&[
        "servo",
        "experiment",
        "joint-limits",
        "--report",
        d.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let runs = v["runs"].as_array().unwrap();
    assert!(runs[0]["q6_max_abs_deg"].as_f64().unwrap() > 4.9);
    assert!(runs[1]["q6_max_abs_deg"].as_f64().unwrap() < 4.5);
    for f in [
        "with-secondary.csv",
        "without-secondary.csv",
        "with-secondary-joints.png",
        "without-secondary-error.png",
    ] {
        assert!(d.join(f).exists(), "{f}");
    }
}

#[test]
fn reach_modes_write_what_they_say() {
    let d = scratch("reach");
    let (code, out, err) = run(&[
        "servo",
        "reach",
        "--seed",
        "2",
        "--mode",
        "vsil",
        "--report",
        d.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["reached"], true);
    let csv = std::fs::read_to_string(d.join("reach.csv")).unwrap();
    assert!(csv.starts_with("t,q1,q2,q3,q4,q5,q6,qd1"));
    assert_eq!(
        csv.lines().count() as u64,
        v["iterations"].as_u64().unwrap() + 1
    );
    assert!(d.join("frame-00000.png").exists());
    let (code, _, err) = run(&["servo", "reach", "--mode", "vsl"]);
    assert_eq!(code, 2);
    assert!(err.contains("give --report DIR"), "{err}");
}
