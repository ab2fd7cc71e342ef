//! Reliability, second sweep (the hunt of 2026-12-24): the surfaces added since the first, a
//! pipeline file, a recording, a credentials file, refuse bad input with the file, the node and
//! the rule named (exit 2), and never panic. Each defect class has a case of its own here, and
//! each surface a property test of random and mutated input.

mod common;

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use robotd::msg::Msg;
use robotd::paths::DataRoot;
use robotd::run::recording::{Recording, StateFile};

/// The text of `file` with the `[[nodes]]` block that names `node` taken out.
fn without_node(text: &str, node: &str) -> String {
    let start = text
        .find(&format!("[[nodes]]\nname = \"{node}\""))
        .unwrap_or_else(|| panic!("no node {node}"));
    let end = text[start + 9..]
        .find("[[nodes]]")
        .map_or(text.len(), |i| start + 9 + i);
    format!("{}{}", &text[..start], &text[end..])
}

/// robotd on `data`: (exit code, stdout, stderr), having checked that nothing panicked.
fn robotd(data: &Path, args: &[&str]) -> (i32, String, String) {
    let r = common::run_robotd(data, &data.join("state"), args);
    assert!(!r.2.contains("panicked"), "{args:?}: {}", r.2);
    r
}

fn refused(data: &Path, args: &[&str], says: &[&str]) {
    let (code, _, err) = robotd(data, args);
    assert_eq!(code, 2, "{args:?}: {err}");
    for s in says {
        assert!(err.contains(s), "{args:?}: no '{s}' in {err}");
    }
}

#[test]
fn a_pipeline_without_its_body_is_refused_rather_than_judged_done() {
    let d = common::data_copy("surf-no-body");
    let posture = d.join("pipelines/posture.toml");
    let text = std::fs::read_to_string(&posture).unwrap();
    // What the hunt found: a hold "done" on a world nobody stepped (n055).
    std::fs::write(&posture, without_node(&text, "body")).unwrap();
    refused(
        &d,
        &["run", "--robot", "mybot-ksr", "--task", "hold"],
        &["posture.toml", "no node of kind 'body'", "exactly one"],
    );
    refused(
        &d,
        &["graph", "--pipeline", "posture"],
        &["no node of kind 'body'"],
    );
    // Two bodies would both step the robot (n046, n056).
    std::fs::write(
        &posture,
        format!(
            "{text}\n[[nodes]]\nname = \"body2\"\nkind = \"body\"\nrate = \"dsp\"\n\
             inputs = {{ commands = \"joint_commands\" }}\n"
        ),
    )
    .unwrap();
    refused(
        &d,
        &["run", "--robot", "mybot-ksr", "--task", "hold"],
        &[
            "node 'body2'",
            "a second node of kind 'body' (the first is 'body')",
        ],
    );
    // The file as shipped runs, and passes: the refusal above is the missing body's.
    std::fs::write(&posture, &text).unwrap();
    let (code, out, err) = robotd(&d, &["run", "--robot", "mybot-ksr", "--task", "hold"]);
    assert_eq!(code, 0, "{out}{err}");
}

#[test]
fn pipeline_files_that_are_ambiguous_or_not_pipelines_are_refused_naming_the_rule() {
    let d = common::data_copy("surf-pipelines");
    let ioa = d.join("pipelines/ioa.toml");
    let text = std::fs::read_to_string(&ioa).unwrap();
    // Two publishers of one sensor topic (n006).
    std::fs::write(
        &ioa,
        text.replacen(
            "[[nodes]]\nname = \"tracker\"",
            "[[nodes]]\nname = \"tracker2\"\nkind = \"object-tracker\"\nrate = \"on-input\"\n\
             inputs = { scene = \"table_scene\" }\noutputs = { objects = \"objects\" }\n\n\
             [[nodes]]\nname = \"tracker\"",
            1,
        ),
    )
    .unwrap();
    refused(
        &d,
        &["graph", "--pipeline", "ioa"],
        &[
            "ioa.toml",
            "node 'tracker'",
            "sensor topic 'objects' has a writer already, node 'tracker2'",
        ],
    );
    // A name that is not the file's (n033).
    std::fs::write(&ioa, text.replacen("name = \"ioa\"", "name = \"other\"", 1)).unwrap();
    refused(
        &d,
        &["graph", "--pipeline", "ioa"],
        &[
            "ioa.toml",
            "the file says name = \"other\"",
            "name = \"ioa\"",
        ],
    );
    std::fs::write(&ioa, &text).unwrap();
    // A path, not a name (n037).
    refused(
        &d,
        &["graph", "--pipeline", "../robots/tx40"],
        &["'../robots/tx40' is not a pipeline's name"],
    );
    // Not regular files: a directory, a FIFO, a device (n034-n036).
    let posture = d.join("pipelines/posture.toml");
    std::fs::remove_file(&posture).unwrap();
    std::fs::create_dir(&posture).unwrap();
    refused(
        &d,
        &["graph", "--pipeline", "posture"],
        &["posture.toml: not a regular file"],
    );
    std::fs::remove_dir(&posture).unwrap();
    let made = std::process::Command::new("mkfifo").arg(&posture).status();
    if made.is_ok_and(|s| s.success()) {
        refused(
            &d,
            &["run", "--robot", "mybot-ksr", "--task", "wave"],
            &["posture.toml: not a regular file"],
        );
        std::fs::remove_file(&posture).unwrap();
    }
    std::os::unix::fs::symlink("/dev/zero", &posture).unwrap();
    refused(
        &d,
        &["run", "--robot", "mybot-ksr", "--task", "wave"],
        &["posture.toml: not a regular file"],
    );
    std::fs::remove_file(&posture).unwrap();
    // A CRR pipeline without its experimenter would run no trial (n043).
    let crr = d.join("pipelines/crr.toml");
    let crr_text = std::fs::read_to_string(&crr).unwrap();
    std::fs::write(&crr, without_node(&crr_text, "experimenter")).unwrap();
    refused(
        &d,
        &["run", "--robot", "tx40", "--task", "crr-reach"],
        &[
            "crr.toml",
            "task 'crr-reach' is an experiment",
            "'experimenter'",
        ],
    );
}

#[test]
fn the_built_in_pipelines_are_shown_as_what_the_tools_run() {
    let d = common::data_copy("surf-built-in");
    for (name, by) in [
        ("controller", "robotd walk"),
        ("reach", "robotd servo reach"),
        ("joint-limits", "robotd servo experiment"),
    ] {
        let (code, out, err) = robotd(&d, &["graph", "--pipeline", name]);
        assert_eq!(code, 0, "{err}");
        assert!(
            out.starts_with("built into robotd, not read from the data directory"),
            "{out}"
        );
        assert!(
            out.contains(by) && out.contains(&format!("pipeline {name}:")),
            "{out}"
        );
        assert!(!d.join(format!("pipelines/{name}.toml")).exists());
    }
    // A file of a built-in's name in the data directory is not what the tools run: refused.
    std::fs::copy(
        d.join("pipelines/posture.toml"),
        d.join("pipelines/controller.toml"),
    )
    .unwrap();
    refused(
        &d,
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            "wave",
            "--pipeline",
            "controller",
        ],
        &["'controller' is a pipeline built into robotd"],
    );
    // walk says which pipeline it runs.
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_robotd"))
        .env("ROBOTD_DATA", &d)
        .env("ROBOTD_STATE", d.join("state"))
        .env_remove("RUST_LOG")
        .args(["--log-level", "info", "walk", "--to", "0.1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("walk runs the pipeline 'controller' built into robotd"),
        "{err}"
    );
}

/// Random edits of a pipeline file: a line dropped, doubled, or a character changed.
fn mutate(text: &str, ops: &[(u8, usize, char)]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    for &(op, at, c) in ops {
        if lines.is_empty() {
            break;
        }
        let i = at % lines.len();
        match op % 3 {
            0 => {
                lines.remove(i);
            }
            1 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            _ => {
                let mut chars: Vec<char> = lines[i].chars().collect();
                if !chars.is_empty() {
                    let j = at % chars.len();
                    chars[j] = c;
                }
                lines[i] = chars.into_iter().collect();
            }
        }
    }
    lines.join("\n")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn mutated_and_random_pipeline_files_load_or_are_refused_never_panic(
        which in 0usize..3,
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<char>()), 1..6),
        noise in ".{0,200}",
    ) {
        let root = common::scratch(&format!("surf-prop-pipeline-{}", std::process::id()));
        let dir = root.join("pipelines");
        std::fs::create_dir_all(&dir).unwrap();
        let name = ["ioa", "crr", "posture"][which];
        let text = std::fs::read_to_string(common::repo().join(format!("pipelines/{name}.toml")))
            .unwrap();
        for body in [mutate(&text, &ops), noise.clone()] {
            std::fs::write(dir.join(format!("{name}.toml")), &body).unwrap();
            if let Ok(g) = robotd::run::load_pipeline(&DataRoot::at(&root), name) {
                // What loads keeps every rule: one body, one writer per topic.
                prop_assert_eq!(g.nodes.iter().filter(|n| n.spec.kind == "body").count(), 1);
                for t in 0..g.topics.len() {
                    let writers = g.nodes.iter().filter(|n| n.outputs.contains(&Some(t))).count();
                    prop_assert!(writers <= 1);
                }
            }
        }
    }
}

/// A short recorded wave run, and the data it ran on.
fn recorded_wave(name: &str) -> (PathBuf, PathBuf) {
    let d = common::data_copy(name);
    let rec = d.join("rec");
    let (code, out, err) = robotd(
        &d,
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            "wave",
            "--duration",
            "0.5",
            "--record",
            rec.to_str().unwrap(),
        ],
    );
    assert!(code == 0 || code == 1, "{out}{err}");
    (d, rec)
}

/// The recording at `rec`, changed by `edit`, written to `to`.
fn edited(rec: &Path, to: &Path, edit: impl FnOnce(&mut Recording)) -> PathBuf {
    let mut r = Recording::read(rec).unwrap();
    edit(&mut r);
    r.write(to).unwrap();
    to.to_owned()
}

#[test]
fn replay_refuses_a_recording_it_cannot_replay_naming_what_is_wrong() {
    let (d, rec) = recorded_wave("surf-replay");
    let replay = |dir: &Path| -> (i32, String) {
        let (code, _, err) = robotd(&d, &["replay", dir.to_str().unwrap()]);
        (code, err)
    };
    // As recorded: the same.
    let (code, err) = replay(&rec);
    assert_eq!(code, 0, "{err}");
    // Joint states of another body (r016b: a panic in model/tree.rs).
    let short = edited(&rec, &d.join("short"), |r| {
        for m in &mut r.messages {
            if let Msg::JointStates(s) = &mut m.msg {
                s.position.truncate(3);
                s.velocity.truncate(3);
            }
        }
    });
    let (code, err) = replay(&short);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("joint states for 3 joints, and this robot has 50"),
        "{err}"
    );
    // A config that `--set` would refuse (r029b).
    let eta = edited(&rec, &d.join("eta"), |r| {
        let mut c: serde_json::Value = serde_json::from_str(&r.header.config).unwrap();
        c["reasoning"]["eta"] = serde_json::json!(5.0);
        r.header.config = c.to_string();
    });
    let (code, err) = replay(&eta);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("the recording's config") && err.contains("eta = 5"),
        "{err}"
    );
    // No loops: blamed on the recording, not on pipelines/posture.toml (r027).
    let loops = edited(&rec, &d.join("loops"), |r| r.header.loops.clear());
    let (code, err) = replay(&loops);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("the recording names no loops") && !err.contains("posture.toml"),
        "{err}"
    );
    // A small file that decompresses to more learned state than a recording keeps (r036).
    let bomb = edited(&rec, &d.join("bomb"), |r| {
        r.header.state = Some(vec![StateFile {
            path: "reasoning/links.json".into(),
            bytes: vec![0; 80 << 20],
        }]);
    });
    let size = std::fs::metadata(bomb.join("recording.cbor.gz"))
        .unwrap()
        .len();
    assert!(size < 1 << 20, "the bomb is small: {size} bytes");
    let (code, err) = replay(&bomb);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("decompresses to more than the 65 MiB"),
        "{err}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn damaged_recordings_are_read_or_refused_never_panic(
        flips in prop::collection::vec((any::<usize>(), any::<u8>()), 1..8),
        cut in any::<usize>(),
    ) {
        static REC: std::sync::OnceLock<(PathBuf, PathBuf)> = std::sync::OnceLock::new();
        let (_, rec) = REC.get_or_init(|| recorded_wave("surf-prop-recording"));
        let bytes = std::fs::read(rec.join("recording.cbor.gz")).unwrap();
        let dir = common::scratch(&format!("surf-prop-rec-{}", std::process::id()));
        // Bytes changed in the compressed stream, then the file cut short.
        let mut b = bytes.clone();
        for (at, v) in &flips {
            let i = at % b.len();
            b[i] ^= v | 1;
        }
        b.truncate(cut % (b.len() + 1));
        std::fs::write(dir.join("recording.cbor.gz"), &b).unwrap();
        let _ = Recording::read(&dir);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn edited_recordings_replay_or_are_refused_never_panic(
        edits in prop::collection::vec((0u8..6, any::<usize>(), any::<u64>()), 1..5),
    ) {
        static REC: std::sync::OnceLock<(PathBuf, PathBuf)> = std::sync::OnceLock::new();
        let (d, rec) = REC.get_or_init(|| recorded_wave("surf-prop-replay"));
        let dir = common::scratch(&format!("surf-prop-replay-{}", std::process::id()));
        let edited = edited(rec, &dir, |r| {
            for &(op, at, v) in &edits {
                if r.messages.is_empty() {
                    break;
                }
                let i = at % r.messages.len();
                match op {
                    0 => {
                        r.messages.remove(i);
                    }
                    1 => {
                        let m = r.messages[i].clone();
                        r.messages.insert(i, m);
                    }
                    2 => r.messages[i].tick = v % (r.end.last_tick + 10),
                    3 => r.messages[i].topic = format!("t{}", v % 3),
                    4 => r.messages[i].node = ["body", "posture", "nobody"][(v % 3) as usize].into(),
                    _ => {
                        if let Msg::JointStates(s) = &mut r.messages[i].msg
                            && let Some(q) = s.position.first_mut()
                        {
                            *q = f64::from_bits(v);
                        }
                    }
                }
            }
            r.end.messages = r.messages.len() as u64;
        });
        let got = std::panic::catch_unwind(|| {
            robotd::run::replay::replay(
                &DataRoot::at(d),
                &edited,
                &robotd::run::replay::ReplayOptions {
                    until_s: None,
                    interrupt: robotd::runtime::signal::Interrupt::never(),
                    rerun: None,
                },
            )
        });
        prop_assert!(got.is_ok(), "replay panicked on {edits:?}");
    }
}

#[test]
fn the_header_fields_of_a_recording_are_checked_before_a_replay_runs() {
    let (d, rec) = recorded_wave("surf-replay-header");
    let data = DataRoot::at(&d);
    let replay = |dir: &Path| {
        robotd::run::replay::replay(
            &data,
            dir,
            &robotd::run::replay::ReplayOptions {
                until_s: None,
                interrupt: robotd::runtime::signal::Interrupt::never(),
                rerun: None,
            },
        )
    };
    type Edit = Box<dyn Fn(&mut Recording)>;
    let cases: Vec<(&str, Edit)> = vec![
        ("tick", Box::new(|r| r.header.tick_us = 0)),
        ("tick-odd", Box::new(|r| r.header.tick_us = 333)),
        (
            "robot",
            Box::new(|r| r.header.robot = "../robots/tx40".into()),
        ),
        ("task", Box::new(|r| r.header.task = "no-such-task".into())),
        (
            "pipeline",
            Box::new(|r| r.header.pipeline = "controller".into()),
        ),
        ("first", Box::new(|r| r.header.first_tick = u64::MAX)),
        ("loop", Box::new(|r| r.header.loops[0].1 = 7)),
        ("link", Box::new(|r| r.header.link_loop = "warp".into())),
        (
            "replayed",
            Box::new(|r| r.header.replayed = vec!["nobody".into()]),
        ),
    ];
    for (name, edit) in cases {
        let dir = edited(&rec, &d.join(name), |r| edit(r));
        let got = std::panic::catch_unwind(|| replay(&dir));
        match got {
            Ok(Err(_)) => {}
            Ok(Ok(r)) => assert!(!r.same, "{name}: a changed header replayed as the same"),
            Err(_) => panic!("{name}: replay panicked"),
        }
    }
}

#[test]
fn the_rest_of_the_first_sweep_is_refused_with_the_file_or_flag_at_fault() {
    let d = common::data_copy("surf-rest");
    // Config errors in an array element are blamed on the --set that gave them (a032, h041).
    refused(
        &d,
        &[
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            "wave",
            "--set",
            "faults.dead_nodes=[-1]",
        ],
        &["--set faults.dead_nodes=[-1]: key 'faults.dead_nodes[0]'"],
    );
    // Link strengths that overflow eq. (4) (e-links-huge).
    let links = d.join("state/reasoning/links.json");
    std::fs::create_dir_all(links.parent().unwrap()).unwrap();
    let rows: Vec<[f64; 4]> = vec![[1e308; 4]; 8];
    std::fs::write(
        &links,
        serde_json::json!({
            "format": "robotd-link-strengths", "version": 1,
            "behaviours": ["look-around", "approach", "bend-body", "grasp", "move", "tilt", "pour", "push-down"],
            "situations": ["s1", "s2", "s3", "s4"], "l": rows, "recommendations": 1
        })
        .to_string(),
    )
    .unwrap();
    refused(
        &d,
        &["behaviors", "explain", "--situation", "1,1,1,1"],
        &[
            "links.json",
            "a link strength of 1e308: each must be within [0, 1e12]",
        ],
    );
    // A task whose name is not its file's (b083, b084), a waypoint after the task's end (b064).
    std::fs::copy(d.join("tasks/wave.toml"), d.join("tasks/wave2.toml")).unwrap();
    refused(
        &d,
        &["run", "--robot", "mybot-ksr", "--task", "wave2"],
        &["wave2.toml", "the file says name = \"wave\""],
    );
    std::fs::remove_file(d.join("tasks/wave2.toml")).unwrap();
    let wave = std::fs::read_to_string(d.join("tasks/wave.toml")).unwrap();
    std::fs::write(
        d.join("tasks/wave.toml"),
        wave.replacen("t_s = 6.0", "t_s = 60.0", 1),
    )
    .unwrap();
    refused(
        &d,
        &["run", "--robot", "mybot-ksr", "--task", "wave"],
        &["wave.toml", "t_s = 60 comes after the task's end"],
    );
    std::fs::write(d.join("tasks/wave.toml"), wave).unwrap();
    // A robot file that does not load is named when no --robot is given (b030).
    let tx40 = std::fs::read_to_string(d.join("robots/tx40.toml")).unwrap();
    std::fs::write(
        d.join("robots/tx40.toml"),
        tx40.replacen("fx = 1194.0", "fx = 0.0", 1),
    )
    .unwrap();
    refused(
        &d,
        &["servo", "reach", "--duration", "1"],
        &["tx40.toml", "[camera]", "fx 0"],
    );
    std::fs::write(d.join("robots/tx40.toml"), tx40).unwrap();
    // No tasks at all: the directory is named (a055).
    let (code, _, err) = common::run_robotd(
        Path::new("/nonexistent"),
        &d.join("state"),
        &["run", "--robot", "mybot-ksr", "--task", "wave"],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/nonexistent/tasks holds no task"), "{err}");
    // Recall from an empty memory says it is empty (a131).
    let (code, _, err) = robotd(&d, &["memory", "recall", "--task", "pour"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("holds no task, so nothing can be recalled"),
        "{err}"
    );
    // A plot into a directory that does not exist (a198).
    refused(
        &d,
        &[
            "servo",
            "simulate",
            "--goal",
            "0,0,0.75,0,0,0",
            "--start",
            "0,0,1,0,0,0",
            "--plot",
            d.join("nodir/x.png").to_str().unwrap(),
        ],
        &["nodir/x.png: cannot write the figure: the directory"],
    );
    // Values the range of --normalize overflows, and infinities (d020, d021).
    let csv = d.join("huge.csv");
    std::fs::write(&csv, "1e308,-1e308\n-1e308,1e308\n0,0\n").unwrap();
    let (code, _, err) = robotd(
        &d,
        &[
            "art",
            "cluster",
            "--rho",
            "0.7",
            "--alpha",
            "0.01",
            "--beta",
            "1",
            "--input",
            csv.to_str().unwrap(),
            "--normalize",
        ],
    );
    assert_eq!(code, 0, "{err}");
    std::fs::write(&csv, "0.1,inf\n").unwrap();
    refused(
        &d,
        &[
            "art",
            "cluster",
            "--rho",
            "0.7",
            "--alpha",
            "0.01",
            "--beta",
            "1",
            "--input",
            csv.to_str().unwrap(),
            "--normalize",
        ],
        &["huge.csv: row 1, column 2: 'inf' is not a finite number"],
    );
    // No demonstrations: where it looked (b143).
    for e in std::fs::read_dir(d.join("tasks/motions/pour")).unwrap() {
        std::fs::remove_file(e.unwrap().path()).unwrap();
    }
    refused(
        &d,
        &["demo", "learn", "--skill", "pour"],
        &["motions/pour: no demonstration here"],
    );
}

#[test]
fn a_frame_too_small_or_a_focal_length_no_camera_has_is_refused() {
    let d = common::scratch("surf-frames");
    let write = |name: &str, w: i32, h: i32, depth: bool| -> PathBuf {
        use opencv::core::{CV_8UC3, CV_16UC1, Mat, Scalar};
        let m = if depth {
            Mat::new_rows_cols_with_default(h, w, CV_16UC1, Scalar::all(1000.0)).unwrap()
        } else {
            Mat::new_rows_cols_with_default(h, w, CV_8UC3, Scalar::all(128.0)).unwrap()
        };
        let p = d.join(name);
        opencv::imgcodecs::imwrite(p.to_str().unwrap(), &m, &opencv::core::Vector::new()).unwrap();
        p
    };
    let (rgb, depth) = (
        write("col.png", 1, 480, false),
        write("dcol.png", 1, 480, true),
    );
    // h081: a 1 x 480 frame reported a table plane through the camera centre.
    refused(
        &d,
        &[
            "perceive",
            "--intrinsics",
            "525,525,0,239.5",
            "--rgb",
            rgb.to_str().unwrap(),
            "--depth",
            depth.to_str().unwrap(),
        ],
        &["the frame is 1 x 480 px"],
    );
    let (rgb, depth) = (
        write("rgb.png", 64, 48, false),
        write("depth.png", 64, 48, true),
    );
    // c035: fx = fy = 1e-300 px.
    refused(
        &d,
        &[
            "perceive",
            "--intrinsics",
            "1e-300,1e-300,31.5,23.5",
            "--rgb",
            rgb.to_str().unwrap(),
            "--depth",
            depth.to_str().unwrap(),
        ],
        &["focal lengths fx = 0.", "within [1, 100000] px"],
    );
}

#[test]
fn a_plan_with_a_long_budget_stops_on_a_signal_with_what_it_had() {
    let d = common::scratch("surf-plan");
    let child = common::robotd(common::repo(), &d)
        .args([
            "plan",
            "--robot",
            "tx40",
            "--goal",
            "0.5,1,-1,0,0.5,0",
            "--time",
            "600",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(2));
    // SAFETY: kill(2) on the child's own pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    // It stopped well inside its ten minutes, and says when.
    let cut: f64 = err
        .split("cut short at ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no 'cut short at' in {err}"));
    assert!(cut < 600.0 && err.contains("of its 600 s"), "{err}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("path found"));
    // And --time has an upper bound.
    let (code, _, err) = common::run_robotd(
        common::repo(),
        &d,
        &[
            "plan",
            "--robot",
            "tx40",
            "--goal",
            "0.5,1,-1,0,0.5,0",
            "--time",
            "1e9",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("in (0, 3600]"), "{err}");
}

/// The rule Zenoh reads the body's dictionary by (zenoh-transport's usrpwd.rs): each line
/// trimmed, blank ones skipped, split at its first ':', the user and the password trimmed; a
/// line that does not read refuses the file. `Some(first entry)`, or `None` when refused.
fn zenoh_reads(text: &str) -> Option<Option<(String, String)>> {
    let mut first = None;
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let (u, p) = line.split_at(line.find(':')?);
        let (u, p) = (u.trim(), p[1..].trim());
        if u.is_empty() || p.is_empty() {
            return None;
        }
        first.get_or_insert((u.to_owned(), p.to_owned()));
    }
    Some(first)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn a_credentials_file_reads_on_the_brain_as_zenoh_reads_it_on_the_body(
        user in "[ a-z]{0,6}", sep in "[ ]{0,2}:[ ]{0,2}", pass in "[ a-z0-9:]{0,8}",
        tail in "[ \t]{0,3}", garbage in ".{0,40}",
    ) {
        let dir = common::scratch(&format!("surf-prop-auth-{}", std::process::id()));
        for text in [format!("{user}{sep}{pass}{tail}\n"), garbage.clone()] {
            let f = dir.join("auth.txt");
            std::fs::write(&f, &text).unwrap();
            let brain = robotd::net::LinkAuth::load(&f);
            match (brain, zenoh_reads(&text)) {
                (Ok(a), Some(Some((u, p)))) => {
                    let shown = format!("{a:?}");
                    prop_assert!(shown.contains(&format!("user: {u:?}")), "{shown}");
                    prop_assert!(shown.contains(&format!("password: {p:?}")), "{shown}");
                }
                // Refused by both; or a file with no entry, which the brain refuses.
                (Err(_), None) | (Err(_), Some(None)) => {}
                (b, z) => prop_assert!(false, "{text:?}: the brain read {b:?}, Zenoh {z:?}"),
            }
        }
    }
}

#[test]
fn long_commands_stop_on_sigterm_saying_what_they_had_done() {
    let d = common::scratch("surf-signals");
    let csv = d.join("many.csv");
    let rows: String = (0..200_000u64)
        .map(|i| {
            let x = (i.wrapping_mul(2_654_435_761) % 1000) as f64 / 1000.0;
            let y = (i.wrapping_mul(40_503) % 997) as f64 / 997.0;
            format!("{x},{y}\n")
        })
        .collect();
    std::fs::write(&csv, rows).unwrap();
    let cases: [(&[&str], u64, &str); 2] = [
        (
            &["experiment", "crr-es1", "--embodied"],
            3,
            "stopped by SIGTERM after",
        ),
        (
            &[
                "art",
                "cluster",
                "--rho",
                "0.99",
                "--alpha",
                "0.01",
                "--beta",
                "1",
                "--input",
                csv.to_str().unwrap(),
            ],
            1,
            "stopped by SIGTERM after",
        ),
    ];
    for (args, after_s, says) in cases {
        let child = common::robotd(common::repo(), &d)
            .args(args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_secs(after_s));
        // SAFETY: kill(2) on the child's own pid.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(143), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}
