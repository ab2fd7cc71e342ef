//! `robotd run --scene FILE` with no task named (iOA section 3.2: "the robot inferred which
//! task would be best fit in the given situation, mainly by identifying objects"): the robot
//! perceives the scene, memory recalls the task that fits what it sees, and the run is judged
//! by that task's criteria on the scene's objects. A scene that fits no learned task fails,
//! saying what was seen and what the closest task lacks.

mod common;

/// The `--json` report on the last line of `stdout`.
fn report(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().expect("a report line")).expect("JSON")
}

/// A criterion of `kind` in `r`: (passed, detail).
fn criterion(r: &serde_json::Value, kind: &str) -> (bool, String) {
    let c = r["criteria"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["kind"] == kind)
        .unwrap_or_else(|| panic!("no {kind} criterion in {r}"));
    (
        c["passed"].as_bool().unwrap(),
        c["detail"].as_str().unwrap().to_string(),
    )
}

#[test]
fn on_the_pour_table_with_no_task_named_the_robot_infers_the_pour_and_does_it() {
    let state = common::scratch("scene-pour");
    let scene = common::repo().join("tasks/scenes/bottles-and-bowl.toml");
    let (code, out, err) = common::run_robotd(
        common::repo(),
        &state,
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--scene",
            scene.to_str().unwrap(),
            "--seed",
            "1",
            "--json",
        ],
    );
    let r = report(&out);
    assert_eq!(code, 0, "{out}\n{err}");
    assert_eq!(r["task"], "pour", "{r}");
    assert_eq!(r["inferred"]["task"], "pour", "{r}");
    let (passed, detail) = criterion(&r, "task-inferred");
    assert!(passed, "{detail}");
    assert!(
        detail.contains("red bottle") && detail.contains("bowl"),
        "{detail}"
    );
    // Judged as the pour: the balls in the bowl, in the physics.
    let (passed, detail) = criterion(&r, "particles-in");
    assert!(passed, "{detail}");
}

#[test]
fn a_scene_that_fits_no_learned_task_fails_saying_what_was_seen() {
    let dir = common::scratch("scene-none");
    let text =
        std::fs::read_to_string(common::repo().join("tasks/scenes/bottles-and-bowl.toml")).unwrap();
    // The same table without the red bottle and its balls, and without the bowl: a yellow bottle
    // and a mustard, which no learned task handles.
    let mut kept = Vec::new();
    for block in text.split("\n[[") {
        if block.contains("name = \"red_bottle\"")
            || block.contains("name = \"bowl\"")
            || block.starts_with("scene.particles")
        {
            continue;
        }
        kept.push(block);
    }
    let scene = dir.join("no-task.toml");
    std::fs::write(&scene, kept.join("\n[[")).unwrap();
    let (code, out, err) = common::run_robotd(
        common::repo(),
        &dir.join("state"),
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--scene",
            scene.to_str().unwrap(),
            "--seed",
            "1",
            "--duration",
            "30",
            "--json",
        ],
    );
    assert_eq!(code, 1, "{out}\n{err}");
    let r = report(&out);
    assert_eq!(r["success"], false);
    let (passed, detail) = criterion(&r, "task-inferred");
    assert!(!passed, "{detail}");
    assert!(detail.contains("memory inferred no task"), "{detail}");
}

#[test]
fn a_task_named_in_a_scene_that_lacks_its_objects_is_reported_not_done() {
    let scene = common::repo().join("tasks/scenes/bottles-and-bowl.toml");
    let (code, out, err) = common::run_robotd(
        common::repo(),
        &common::scratch("scene-lacks"),
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            "toast",
            "--scene",
            scene.to_str().unwrap(),
            "--duration",
            "10",
            "--json",
        ],
    );
    assert_eq!(code, 1, "{out}\n{err}");
    let r = report(&out);
    let (passed, detail) = criterion(&r, "named-task-on-table");
    assert!(!passed, "{detail}");
    assert!(
        detail.contains("no bread") && detail.contains("no toaster"),
        "{detail}"
    );
    // What memory inferred there is reported, and it is not the task named.
    let (passed, detail) = criterion(&r, "task-inferred");
    assert!(
        !passed && detail.contains("not the task 'toast'"),
        "{detail}"
    );
}

use common::IOA_TASKS as SIX;

#[test]
fn task_inference_is_right_in_19_of_20_scenes_drawn_across_the_table_with_distractors() {
    let state = common::learned_state("inference-six", &SIX);
    let out_dir = state.join("report");
    let (code, out, err) = common::run_robotd(
        common::repo(),
        &state,
        &[
            "memory",
            "evaluate",
            "--scenes",
            "20",
            "--report",
            out_dir.to_str().unwrap(),
            "--json",
        ],
    );
    let e = report(&out);
    let c = &e["confusion"];
    let tasks: Vec<&str> = c["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    assert_eq!(tasks.len(), 6, "{tasks:?}");
    let right = |task: &str| {
        let i = tasks.iter().position(|t| *t == task).unwrap();
        let row: Vec<u64> = c["counts"][i]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_u64().unwrap())
            .collect();
        assert_eq!(row.iter().sum::<u64>(), 20, "{task}: {row:?}");
        row[i]
    };
    for task in SIX {
        assert!(
            right(task) >= 19,
            "{task}: {} of 20 right\n{err}",
            right(task)
        );
    }
    // Each scene had one or two distractors, and its objects stood apart.
    for v in e["scenes"].as_array().unwrap() {
        let n = v["distractors"].as_array().unwrap().len();
        assert!((1..=2).contains(&n), "{v}");
    }
    // Every task meets the bar (95 %): exit 0. (The next test shows one falling short.)
    assert_eq!(code, 0, "{err}");
    assert_eq!(e["short"], serde_json::json!([]));
    assert_eq!(e["min_right"], 0.95);
    assert!(out_dir.join("confusion.png").is_file());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("confusion.json")).unwrap())
            .unwrap();
    assert_eq!(json["confusion"], *c);
}

#[test]
fn task_inference_evaluation_fails_for_a_task_memory_never_learned_and_refuses_bad_input() {
    let state = common::learned_state("inference-pour", &["pour"]);
    let run = |args: &[&str]| common::run_robotd(common::repo(), &state, args);
    let (code, out, err) = run(&[
        "memory", "evaluate", "--scenes", "3", "--task", "pour", "--task", "toast",
    ]);
    assert_eq!(code, 1, "{out}{err}");
    assert!(out.contains("3/3 right"), "{out}");
    assert!(
        out.contains("FAIL toast: 0 of 3 scenes inferred right"),
        "{out}"
    );
    let (code, _, err) = run(&["memory", "evaluate", "--min-right", "1.5"]);
    assert_eq!(code, 2);
    assert!(err.contains("--min-right 1.5"), "{err}");
    let (code, _, err) = run(&["memory", "evaluate", "--task", "no-such-task"]);
    assert_eq!(code, 2);
    assert!(err.contains("no-such-task"), "{err}");
    let (code, _, err) = run(&["memory", "evaluate", "--scenes", "0"]);
    assert_eq!(code, 2, "{err}");
    let empty = common::scratch("inference-empty");
    let (code, _, err) = common::run_robotd(common::repo(), &empty, &["memory", "evaluate"]);
    assert_eq!(code, 1);
    assert!(err.contains("holds no task"), "{err}");
}
