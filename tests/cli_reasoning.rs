//! `robotd doc-mot`, `robotd behaviors explain` and `robotd teach`.

mod common;

use std::io::Write;
use std::process::Stdio;

use common::scratch;

fn robotd(state: &std::path::Path) -> std::process::Command {
    common::robotd(common::repo(), state)
}

fn run(state: &std::path::Path, args: &[&str]) -> (i32, String, String) {
    common::run_robotd(common::repo(), state, args)
}

#[test]
fn doc_mot_prints_lambda_and_both_integrals() {
    let d = scratch("docmot");
    let (code, out, _) = run(
        &d,
        &[
            "doc-mot",
            "--densities",
            "0.25,0.25,0.5",
            "--values",
            "0.2,0.9,0.5",
            "--json",
        ],
    );
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["lambda"], 0.0);
    assert!((v["choquet"].as_f64().unwrap() - 0.525).abs() < 1e-12);
    assert!((v["sugeno"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    let (code, out, _) = run(
        &d,
        &[
            "doc-mot",
            "--densities",
            "0.2,0.3,0.2",
            "--values",
            "1,0,0.5",
        ],
    );
    assert_eq!(code, 0);
    assert!(
        out.contains("lambda = ")
            && out.contains("Choquet integral")
            && out.contains("Sugeno integral")
    );
    for (dens, vals, want) in [
        ("0.5,1.5", "0.1,0.2", "densities must be numbers in [0, 1]"),
        ("0.5,0.5", "0.1", "1 values for 2 densities"),
        ("0.5,NaN", "0.1,0.2", "'NaN' is not a finite number"),
        ("0,0", "0.1,0.2", "all densities are 0"),
        // Finite, but no partial evaluations: their Choquet integral was once infinite.
        (
            "0.5,0.5",
            "-1e308,1e308",
            "partial evaluations are numbers in [0, 1]",
        ),
    ] {
        let (code, _, err) = run(&d, &["doc-mot", "--densities", dens, "--values", vals]);
        assert_eq!(code, 2, "{dens} {vals}");
        assert!(err.contains(want), "{err}");
    }
}

#[test]
fn explain_names_the_winner_and_reports_clamping() {
    let d = scratch("explain");
    let (code, out, _) = run(
        &d,
        &[
            "behaviors",
            "explain",
            "--situation",
            "2,2.3,0.5,90",
            "--json",
        ],
    );
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["winner"], "approach");
    assert_eq!(v["scores"].as_array().unwrap().len(), 8);
    let (code, out, _) = run(
        &d,
        &[
            "behaviors",
            "explain",
            "--situation",
            "0.4,0.05,0.5,400",
            "--procedure",
            "grasp",
            "--json",
        ],
    );
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["winner"], "grasp");
    assert_eq!(v["clamped"][0]["input"], "s4");
    assert_eq!(v["scores"].as_array().unwrap().len(), 4);
    let (code, _, err) = run(&d, &["behaviors", "explain", "--situation", "1,2,3"]);
    assert_eq!(code, 2);
    assert!(err.contains("expected 4 numbers"), "{err}");
    let (code, _, err) = run(
        &d,
        &[
            "behaviors",
            "explain",
            "--situation",
            "1,2,3,4",
            "--procedure",
            "juggle",
        ],
    );
    assert_eq!(code, 2);
    assert!(err.contains("known procedures: search, grasp"), "{err}");
    let (code, _, err) = run(
        &d,
        &[
            "behaviors",
            "explain",
            "--situation",
            "1,2,3,4",
            "--set",
            "reasoning.densities=[0.5, 1.5, 0.1, 0.1]",
        ],
    );
    assert_eq!(code, 2);
    assert!(err.contains("[reasoning] densities"), "{err}");
}

#[test]
fn teach_persists_link_strengths_and_rejects_bad_lines() {
    let d = scratch("teach");
    let mut child = robotd(&d)
        .args(["teach", "--json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"# s1,s2,s3,s4,behaviour\n2.0,2.2,0.5,90,approach\n0.4,0.05,0.5,90,b4\n\n5,5,0.5,90,look-around\n")
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["recommendations"], 3);
    let file = d.join("reasoning/links.json");
    let saved: serde_json::Value = serde_json::from_slice(&std::fs::read(&file).unwrap()).unwrap();
    assert_eq!(saved["version"], 1);
    assert_eq!(saved["recommendations"], 3);
    // Approach learned on s1 and s2: 1 + eta * 1.
    assert!((saved["l"][1][0].as_f64().unwrap() - 1.1).abs() < 1e-12);
    // The next command starts from what was learned.
    let (_, out, _) = run(
        &d,
        &["behaviors", "explain", "--situation", "1,1,0,0", "--json"],
    );
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["recommendations_learned"], 3);

    let bad = d.join("bad.txt");
    std::fs::write(&bad, "1,1,1,1,grasp\n1,1,1,fly\n").unwrap();
    let (code, _, err) = run(&d, &["teach", "--file", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("bad.txt:2: expected s1,s2,s3,s4,behaviour"),
        "{err}"
    );
    std::fs::write(&bad, "1,1,1,1,juggle\n").unwrap();
    let (code, _, err) = run(&d, &["teach", "--file", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown behaviour 'juggle'"), "{err}");
    // Link strengths that sum to zero cannot select anything.
    let zeros = serde_json::json!({
        "format": "robotd-link-strengths", "version": 1,
        "behaviours": ["look-around", "approach", "bend-body", "grasp", "move", "tilt", "pour", "push-down"],
        "situations": ["s1", "s2", "s3", "s4"], "l": vec![[0.0; 4]; 8], "recommendations": 0
    });
    std::fs::write(&file, zeros.to_string()).unwrap();
    let (code, _, err) = run(&d, &["behaviors", "explain", "--situation", "1,1,0,0"]);
    assert_eq!(code, 2);
    assert!(err.contains("sum to zero"), "{err}");
    // A corrupt state file is reported, not overwritten.
    std::fs::write(&file, b"{\"format\": 3}").unwrap();
    let (code, _, err) = run(&d, &["behaviors", "explain", "--situation", "1,1,0,0"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("links.json: not a link-strength file"),
        "{err}"
    );
}
