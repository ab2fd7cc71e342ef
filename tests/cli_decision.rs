//! `robotd experiment crr-es1|crr-es2` and `robotd decision show`.

mod common;

use common::{run_robotd as run, scratch};

#[test]
fn es1_json_has_the_table_and_the_q_table_persists() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let state = scratch("es1");
    let (code, out, err) = run(
        root,
        &state,
        &["experiment", "crr-es1", "--seed", "2", "--json"],
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 5);
    for key in [
        "case",
        "rl_successes",
        "rl_rate",
        "random_successes",
        "random_rate",
    ] {
        assert!(cases[0].get(key).is_some(), "{key}");
    }
    let (code, out, _) = run(root, &state, &["decision", "show"]);
    assert_eq!(code, 0);
    assert!(out.contains("S6") && out.contains("reach"), "{out}");
    let (code, out, _) = run(root, &state, &["experiment", "crr-es2", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["actions"][0]["action"], "think-Remember");
}

#[test]
fn a_broken_mdp_file_is_bad_input() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let data = scratch("mdp");
    for dir in [
        "robots",
        "tasks",
        "tasks/mdp",
        "tasks/memory",
        "tasks/demos",
    ] {
        std::fs::create_dir_all(data.join(dir)).unwrap();
    }
    std::fs::copy(
        root.join("tasks/memory/crr-stimuli.toml"),
        data.join("tasks/memory/crr-stimuli.toml"),
    )
    .unwrap();
    let mdp = std::fs::read_to_string(root.join("tasks/mdp/crr-reach.toml")).unwrap();
    std::fs::write(
        data.join("tasks/mdp/crr-reach.toml"),
        mdp.replace("to = \"S5\", p = 0.98", "to = \"S5\", p = 0.5"),
    )
    .unwrap();
    let (code, _, err) = run(&data, &scratch("mdp-state"), &["experiment", "crr-es1"]);
    assert_eq!(code, 2);
    assert!(err.contains("sum to"), "{err}");
}
