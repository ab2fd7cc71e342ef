//! Reliability: what a careless or unlucky user does to robotd (a closed or full stdout, ...)
//! ends in a clear message and a defined exit code, never a panic, a hang or a false success.

mod common;

use std::process::{Command, Stdio};

fn robotd() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robotd"));
    c.env("ROBOTD_DATA", env!("CARGO_MANIFEST_DIR"))
        .env_remove("RUST_LOG")
        .arg("--log-level")
        .arg("error");
    c
}

/// Commands that print more than a line, in text and in JSON.
const PRINTING: &[&[&str]] = &[
    &["tasks"],
    &["robots"],
    &["robots", "--json"],
    &["graph", "--pipeline", "ioa"],
    &["graph", "--pipeline", "ioa", "--dot"],
    &["doc-mot", "--densities", "0.3,0.4", "--values", "0.5,0.9"],
];

#[test]
fn a_closed_stdout_ends_quietly() {
    for args in PRINTING {
        let mut child = robotd()
            .args(*args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes away before robotd writes (as `robotd tasks | head -c 0` would).
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(stderr.is_empty(), "{args:?}: {stderr}");
    }
}

#[test]
fn a_full_stdout_is_an_error_that_says_so() {
    for args in PRINTING {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = robotd()
            .args(*args)
            .stdout(Stdio::from(full))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains("error: writing to standard output")
                && stderr.contains("No space left on device")
                && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
}

/// A fresh directory of its own (tests run in parallel: each call gets another).
fn scratch(name: &str) -> std::path::PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("robotd-rel-{name}-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Starts robotd on `state` with `args`, `input` on its stdin.
fn start(state: &std::path::Path, args: &[&str], input: &str) -> std::process::Child {
    use std::io::Write;
    let mut c = robotd()
        .arg("--state")
        .arg(state)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    c.stdin.take().unwrap().write_all(input.as_bytes()).unwrap();
    c
}

fn finish(c: std::process::Child) {
    let out = c.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn two_teach_runs_at_once_keep_both_runs_recommendations() {
    let state = scratch("teach");
    let lines = |b: &str, n: usize| format!("0.3,0.2,0,0,{b}\n").repeat(n);
    for round in 0..5 {
        let a = start(&state, &["teach"], &lines("grasp", 40));
        let b = start(&state, &["teach"], &lines("approach", 30));
        finish(a);
        finish(b);
        let links: serde_json::Value =
            serde_json::from_slice(&std::fs::read(state.join("reasoning/links.json")).unwrap())
                .unwrap();
        assert_eq!(links["recommendations"], 70 * (round + 1), "round {round}");
    }
}

#[test]
fn two_learn_runs_at_once_keep_both_tasks() {
    for round in 0..3 {
        let state = scratch(&format!("learn-{round}"));
        let a = start(&state, &["learn", "--task", "pour"], "");
        let b = start(&state, &["learn", "--task", "toast"], "");
        finish(a);
        finish(b);
        let out = robotd()
            .arg("--state")
            .arg(&state)
            .args(["memory", "show", "--json"])
            .output()
            .unwrap();
        let shown = String::from_utf8_lossy(&out.stdout);
        let v: serde_json::Value = serde_json::from_str(shown.lines().last().unwrap()).unwrap();
        let tasks = v["tasks"].to_string();
        assert!(
            tasks.contains("pour") && tasks.contains("toast"),
            "round {round}: {tasks}"
        );
    }
}

#[test]
fn a_report_directory_being_written_is_refused_to_a_second_run() {
    let dir = scratch("report");
    let _held = robotd::persist::DirLock::hold(&dir, robotd::persist::WhenHeld::Refuse).unwrap();
    let report_run = || {
        robotd()
            .args([
                "run",
                "--robot",
                "tx40",
                "--task",
                "hold",
                "--duration",
                "1.5",
                "--report",
            ])
            .arg(&dir)
            .output()
            .unwrap()
    };
    let out = report_run();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--report") && stderr.contains("another robotd is writing there"),
        "{stderr}"
    );
    // Once it is free, the run writes its report there.
    drop(_held);
    let out = report_run();
    assert_eq!(out.status.code(), Some(0));
    assert!(dir.join("report.json").exists());
}

/// Learns the pour into a fresh state directory and returns it with the procedural memory's
/// file parsed.
fn learned_pour(name: &str) -> (std::path::PathBuf, serde_json::Value) {
    let state = scratch(name);
    finish(start(&state, &["learn", "--task", "pour"], ""));
    let p = state.join("memory/procedural.json");
    let v = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    (state, v)
}

#[test]
fn a_procedural_memory_that_does_not_hold_together_is_refused_naming_the_file() {
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 4] = [
        // Once loaded as valid, and then `memory recall` panicked.
        (
            "fewer tasks than F3 nodes",
            |v| v["memory"]["tasks"] = serde_json::json!([]),
            "task nodes in F3",
        ),
        (
            "a task naming a procedure F2 lacks",
            |v| v["memory"]["tasks"][0]["sequence"][0] = 999.into(),
            "names procedure 999",
        ),
        (
            "a weight beyond [0, 1]",
            |v| v["memory"]["f2"]["weights"][0][0][0] = 7.into(),
            "weights do not fit",
        ),
        (
            "an absurd F3 width",
            |v| v["memory"]["max_procedures"] = 100_000_000.into(),
            "max_procedures",
        ),
    ];
    for (what, edit, says) in edits {
        let (state, mut v) = learned_pour("corrupt");
        edit(&mut v);
        std::fs::write(state.join("memory/procedural.json"), v.to_string()).unwrap();
        for args in [
            &["memory", "show"][..],
            &["memory", "recall", "--task", "pour"][..],
        ] {
            let out = robotd()
                .arg("--state")
                .arg(&state)
                .args(args)
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{what}, {args:?}: {stderr}");
            assert!(
                stderr.contains("procedural.json") && stderr.contains(says),
                "{what}, {args:?}: {stderr}"
            );
        }
    }
}

/// Replaces the first `from` in the file at `path` with `to`.
fn edit(path: &std::path::Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(text.contains(from), "{}: no {from}", path.display());
    std::fs::write(path, text.replacen(from, to, 1)).unwrap();
}

/// robotd on the data root `data` (or the repository's), with a scratch state directory.
fn bad(data: Option<&std::path::Path>, args: &[&str], code: i32, says: &[&str]) {
    let mut c = robotd();
    if let Some(d) = data {
        c.env("ROBOTD_DATA", d);
    }
    let out = c
        .arg("--state")
        .arg(scratch("bad-state"))
        .args(args)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: {stderr}");
    for s in says {
        assert!(stderr.contains(s), "{args:?}: no '{s}' in {stderr}");
    }
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn no_false_success_from_nan_or_no_time_at_all() {
    // A NaN in a URDF origin once filled the simulation with NaN, and the sweep was "done".
    let d = common::data_copy("nan-urdf");
    edit(
        &d.join("robots/tx40.urdf"),
        "<origin xyz=\"0 0 ",
        "<origin xyz=\"nan 0 ",
    );
    bad(
        Some(&d),
        &["run", "--robot", "tx40", "--task", "tx40-sweep"],
        2,
        &["tx40.urdf:", "must be finite numbers"],
    );
    // A run shorter than one command cycle once reported "done".
    bad(
        None,
        &[
            "run",
            "--robot",
            "tx40",
            "--task",
            "hold",
            "--duration",
            "1e-9",
        ],
        2,
        &[
            "--duration",
            "shorter than one of the robot's command cycles",
        ],
    );
}

#[test]
fn absurd_numbers_are_refused_naming_the_file_and_key() {
    let d = common::data_copy("absurd");
    edit(
        &d.join("tasks/pour.toml"),
        "color = [0.80, 0.10, 0.10]",
        "color = [9.5, 0.10, 0.10]",
    );
    bad(
        Some(&d),
        &["run", "--robot", "mybot-ksr", "--task", "pour"],
        2,
        &["pour.toml", "red_bottle", "color"],
    );
    edit(
        &d.join("tasks/mdp/crr-reach.toml"),
        "reward_positive = 2.0",
        "reward_positive = nan",
    );
    bad(
        Some(&d),
        &["experiment", "crr-es1", "--responses", "2"],
        2,
        &["crr-reach.toml", "reward_positive"],
    );
    for (set, says) in [
        ("memory.procedural.max_procedures=100000000", "1 to 10000"),
        ("faults.dead_nodes=[40]", "40 not on mybot-ksr's bus"),
    ] {
        bad(
            None,
            &[
                "run",
                "--robot",
                "mybot-ksr",
                "--task",
                "hold",
                "--duration",
                "1",
                "--set",
                set,
            ],
            2,
            &[says],
        );
    }
}

#[test]
fn errors_are_neither_swallowed_nor_blamed_on_the_wrong_file() {
    // A range error given by --set names the --set, not the built-in defaults.
    bad(
        None,
        &[
            "run",
            "--robot",
            "tx40",
            "--task",
            "hold",
            "--set",
            "reasoning.densities=[2.0,0.3,0.2,0.25]",
        ],
        2,
        &["--set reasoning.densities=", "[reasoning] densities"],
    );
    // CAN faults on a robot with no CAN bus are not ignored.
    bad(
        None,
        &[
            "run",
            "--robot",
            "tx40",
            "--task",
            "hold",
            "--set",
            "faults.dead_nodes=[3]",
        ],
        2,
        &["[faults]", "tx40 has none"],
    );
    // A negative number names its option.
    bad(
        None,
        &["run", "--robot", "tx40", "--task", "hold", "--seed", "-1"],
        2,
        &["'--seed <SEED>'"],
    );
    // Huge counts are refused before anything is allocated ("capacity overflow" once).
    bad(
        None,
        &[
            "experiment",
            "crr-es2",
            "--responses",
            "18446744073709551615",
        ],
        2,
        &["--responses", "1..=1000000"],
    );
    bad(
        None,
        &[
            "plan",
            "--robot",
            "tx40",
            "--iterations",
            "18446744073709551615",
        ],
        2,
        &["--iterations"],
    );
    let d = common::data_copy("camera");
    edit(&d.join("robots/tx40.toml"), "width = ", "width = 60000 #");
    bad(Some(&d), &["robots"], 2, &["60000 x", "1 to 4096 px"]);
    // An output directory that cannot be made is bad input.
    bad(
        None,
        &["dataset", "--out", "/dev/null/x", "--scenes", "1"],
        2,
        &["/dev/null/x"],
    );
    // `learn` with no --task does not skip a task file it cannot read.
    let d = common::data_copy("learn-broken");
    std::fs::write(d.join("tasks/broken.toml"), "name = \"broken\"\nrobots = [").unwrap();
    bad(Some(&d), &["learn"], 2, &["broken.toml"]);
}

/// Sends `sig` to `child` once its stderr has said `when` (at once for ""), and returns its
/// exit code and all it said.
fn signal_when(mut child: std::process::Child, when: &str, sig: i32) -> (Option<i32>, String) {
    use std::io::Read;
    let mut err = child.stderr.take().unwrap();
    let mut seen = String::new();
    let mut buf = [0u8; 256];
    while !seen.contains(when) {
        match err.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => seen.push_str(&String::from_utf8_lossy(&buf[..n])),
        }
    }
    // SAFETY: kill on our own child's pid.
    unsafe { libc::kill(child.id() as i32, sig) };
    let mut rest = String::new();
    let _ = err.read_to_string(&mut rest);
    let status = child.wait().unwrap();
    (status.code(), seen + &rest)
}

#[test]
fn a_dataset_stopped_by_a_signal_writes_the_scenes_it_rendered_and_exits_130() {
    let out = scratch("dataset-sigint");
    let child = robotd()
        .args(["dataset", "--scenes", "2000", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (code, stderr) = signal_when(child, "rendered 100/2000 scenes", libc::SIGINT);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(stderr.contains("stopped by SIGINT after"), "{stderr}");
    let classes: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("classes.json")).unwrap()).unwrap();
    let scenes = classes["scenes"].as_u64().unwrap();
    assert!((100..2000).contains(&scenes), "{scenes}");
    assert!(out.join("inputs.npy").exists() && out.join("labels.npy").exists());
}

#[test]
fn an_experiment_stopped_by_sigterm_saves_what_it_learned_and_exits_143() {
    let state = scratch("es2-sigterm");
    let child = robotd()
        .arg("--state")
        .arg(&state)
        .args(["experiment", "crr-es2", "--embodied", "--responses", "1000"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The first reach's simulation has begun when its robot is built.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let (code, stderr) = signal_when(child, "", libc::SIGTERM);
    assert_eq!(code, Some(143), "{stderr}");
    assert!(
        stderr.contains("stopped by SIGTERM after") && stderr.contains("what it learned is saved"),
        "{stderr}"
    );
    let out = robotd()
        .arg("--state")
        .arg(&state)
        .args(["decision", "show"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("learned in crr-es2"));
}

#[test]
fn kill_9_while_learning_never_leaves_state_that_fails_to_load() {
    let state = scratch("kill9");
    for i in 0..20u64 {
        let mut child = robotd()
            .arg("--state")
            .arg(&state)
            .arg("learn")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Spread over the command's life, its write included.
        std::thread::sleep(std::time::Duration::from_millis(5 * i));
        let _ = child.kill();
        let _ = child.wait();
        let out = robotd()
            .arg("--state")
            .arg(&state)
            .args(["memory", "show"])
            .output()
            .unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "after a kill at {} ms: {}",
            5 * i,
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn files_that_are_not_files_are_refused_at_once() {
    let dir = scratch("fifo");
    let fifo = dir.join("config.toml");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo on a valid C string.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    for args in [
        vec![
            "run",
            "--robot",
            "tx40",
            "--task",
            "hold",
            "--config",
            fifo.to_str().unwrap(),
        ],
        vec!["teach", "--file", "/dev/zero"],
        vec![
            "art",
            "cluster",
            "--input",
            "/dev/zero",
            "--rho",
            "0.8",
            "--alpha",
            "0.01",
            "--beta",
            "1",
        ],
    ] {
        let mut child = robotd()
            .args(&args)
            .arg("--state")
            .arg(dir.join("state"))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // A FIFO once blocked the reader forever, and /dev/zero filled memory.
        let mut waited = 0;
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            assert!(waited < 200, "{args:?} still runs after 20 s");
            std::thread::sleep(std::time::Duration::from_millis(100));
            waited += 1;
        };
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains("not a regular file"), "{args:?}: {stderr}");
    }
}

#[test]
fn state_goes_to_the_platforms_state_directory_and_robotd_says_so_once() {
    let xdg = scratch("xdg");
    let learn = || {
        let out = Command::new(env!("CARGO_BIN_EXE_robotd"))
            .env("ROBOTD_DATA", env!("CARGO_MANIFEST_DIR"))
            .env_remove("ROBOTD_STATE")
            .env("XDG_STATE_HOME", &xdg)
            .args(["--log-level", "error", "learn", "--task", "pour"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0));
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let first = learn();
    let dir = xdg.join("robotd");
    assert!(dir.join("memory/procedural.json").exists(), "{first}");
    assert!(
        first.contains(&format!("learned state is kept in {}", dir.display())),
        "{first}"
    );
    assert!(!learn().contains("learned state is kept in"));
}

#[test]
fn a_benchmark_of_many_plans_stopped_by_a_signal_summarises_the_runs_done() {
    let problem =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tx40-tabletop.toml");
    let mut child = robotd()
        .arg("plan")
        .arg("--problem")
        .arg(&problem)
        .args(["--runs", "100", "--time", "0.2"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    let (code, stderr) = signal_when(child, "run 3/100", libc::SIGINT);
    let mut printed = String::new();
    std::io::Read::read_to_string(&mut out, &mut printed).unwrap();
    assert_eq!(code, Some(130), "{stderr}");
    assert!(stderr.contains("stopped by SIGINT after"), "{stderr}");
    assert!(printed.contains(" runs of rrt-star"), "{printed}");
}

#[test]
fn a_long_servo_reach_stopped_by_sigterm_reports_what_it_did() {
    let mut child = robotd()
        .args(["servo", "reach", "--duration", "600"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = child.stdout.take().unwrap();
    // Ten minutes of simulated servoing: well under way after two seconds.
    std::thread::sleep(std::time::Duration::from_secs(2));
    let (code, stderr) = signal_when(child, "", libc::SIGTERM);
    let mut printed = String::new();
    std::io::Read::read_to_string(&mut out, &mut printed).unwrap();
    assert_eq!(code, Some(143), "{stderr}");
    assert!(
        stderr.contains("robotd servo reach: stopped by SIGTERM after"),
        "{stderr}"
    );
    assert!(printed.contains("servo iterations (66 Hz)"), "{printed}");
}
