//! `robotd learn`, `robotd memory` and `robotd art cluster`.

mod common;

use common::scratch;

fn run(state: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    common::run_robotd(common::repo(), state, args)
}

#[test]
fn learn_show_and_recall() {
    let d = scratch("learn");
    let (code, out, _) = run(&d, &["learn", "--task", "pour", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let actions: Vec<&str> = v["learned"][0]["sequence"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["action"].as_str().unwrap())
        .collect();
    assert_eq!(actions, ["grasp", "move", "pour", "put down"]);
    let (code, out, _) = run(&d, &["memory", "show"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("F3 0: pour : grasp (0) -> move (1) -> pour (2) -> put down (3)"),
        "{out}"
    );
    let (code, out, _) = run(&d, &["memory", "recall", "--task", "pour", "--seed", "4"]);
    assert_eq!(code, 0);
    assert!(out.contains("recalled task: pour"), "{out}");
    // A scene whose task was never learned.
    let (code, out, _) = run(&d, &["memory", "recall", "--task", "toast"]);
    assert_eq!(code, 1);
    assert!(out.contains("no task in memory fits"), "{out}");
    let (code, _, err) = run(&d, &["learn", "--task", "hold"]);
    assert_eq!(code, 2);
    assert!(err.contains("has no demonstration"), "{err}");
}

#[test]
fn art_cluster_prints_one_category_per_row() {
    let d = scratch("cluster");
    let f = d.join("data.csv");
    std::fs::write(
        &f,
        "a,b,c\n0.1,0.1,0.9\n0.12,0.1,0.88\n0.9,0.8,0.1\n0.11,0.09,0.9\n0.88,0.82,0.12\n",
    )
    .unwrap();
    let (code, out, err) = run(
        &d,
        &[
            "art",
            "cluster",
            "--input",
            f.to_str().unwrap(),
            "--rho",
            "0.8",
            "--alpha",
            "0.01",
            "--beta",
            "1",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert_eq!(out, "0\n0\n1\n0\n1\n");
    assert!(err.contains("5 rows, 2 categories"), "{err}");
    let (code, out, _) = run(
        &d,
        &[
            "art",
            "cluster",
            "--input",
            f.to_str().unwrap(),
            "--channels",
            "2,1",
            "--gamma",
            "0.5,0.5",
            "--rho",
            "0.9,0.5",
            "--alpha",
            "0.01",
            "--beta",
            "1",
            "--norm",
            "l2",
            "--complement",
            "off",
        ],
    );
    assert_eq!(code, 0);
    assert_eq!(out.lines().count(), 5);
}

#[test]
fn art_cluster_rejects_bad_input() {
    let d = scratch("cluster-bad");
    let f = d.join("data.csv");
    std::fs::write(&f, "0.1,0.2\n0.3,1.7\n").unwrap();
    let base = |extra: &[&str]| {
        let mut a = vec![
            "art",
            "cluster",
            "--input",
            f.to_str().unwrap(),
            "--alpha",
            "0.01",
            "--beta",
            "1",
        ];
        a.extend_from_slice(extra);
        run(
            &d,
            &a.iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .iter()
                .map(String::as_str)
                .collect::<Vec<_>>(),
        )
    };
    let (code, _, err) = base(&["--rho", "0.5"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("row 2, column 2: 1.7 is outside [0, 1]"),
        "{err}"
    );
    let (code, out, _) = base(&["--rho", "0.5", "--normalize"]);
    assert_eq!(code, 0);
    assert_eq!(out.lines().count(), 2);
    let (code, _, err) = base(&["--rho", "1.5", "--normalize"]);
    assert_eq!(code, 2);
    assert!(err.contains("rho = 1.5"), "{err}");
    let (code, _, err) = base(&[
        "--rho",
        "0.5",
        "--normalize",
        "--channels",
        "1,1",
        "--gamma",
        "0.5,0.6",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("gamma sum to"), "{err}");
    let (code, _, err) = base(&["--rho", "0.5", "--normalize", "--channels", "1,2"]);
    assert_eq!(code, 2);
    assert!(err.contains("add up to 3, but rows have 2"), "{err}");
    std::fs::write(&f, "").unwrap();
    let (code, _, err) = base(&["--rho", "0.5"]);
    assert_eq!(code, 2);
    assert!(err.contains("no rows"), "{err}");
}
