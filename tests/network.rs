//! Brain and body in two processes over Zenoh, on loopback: `robotd body` and
//! `robotd run --body`. Each test gives its body a port of its own.

mod common;

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

/// A loopback port nobody listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A child process killed when the test ends, however it ends.
struct Proc(Option<Child>);

impl Proc {
    /// kill -9.
    fn kill(&mut self) {
        if let Some(c) = self.0.as_mut() {
            c.kill().expect("kill -9");
        }
    }

    /// Waits for it to end: its exit code.
    fn wait(&mut self) -> Option<i32> {
        self.0
            .as_mut()
            .and_then(|c| c.wait().ok())
            .and_then(|s| s.code())
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn robotd(state: &Path, level: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robotd"));
    c.env("ROBOTD_DATA", common::repo())
        .env("ROBOTD_STATE", state)
        .env_remove("RUST_LOG")
        .args(["--log-level", level]);
    c
}

/// `robotd run` of the wave on Mybot-KSR against the body at `endpoint`, logging errors only.
fn wave_brain(state: &Path, endpoint: &str) -> Command {
    let mut c = robotd(state, "error");
    c.args([
        "run",
        "--robot",
        "mybot-ksr",
        "--task",
        "wave",
        "--body",
        endpoint,
    ]);
    c
}

/// `robotd body` for `robot` at a fresh endpoint, with `extra` arguments; its endpoint.
fn body(robot: &str, extra: &[&str]) -> (Proc, String) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let child = robotd(&common::scratch("network-body-state"), "warn")
        .args([
            "body", "--robot", robot, "--once", "--json", "--listen", &endpoint,
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("robotd body starts");
    (Proc(Some(child)), endpoint)
}

/// Waits for a process to end: (exit code, stdout, stderr).
fn finish(mut p: Proc) -> (i32, String, String) {
    let child = p.0.take().expect("running");
    let o = child.wait_with_output().expect("the process ends");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A brain running `task` against `endpoint` in the background, its progress on stderr every
/// 0.5 s of simulated time; returns once it has simulated `until_s` seconds.
fn brain_running(state: &Path, endpoint: &str, task: &str, until_s: f64, extra: &[&str]) -> Proc {
    let mut child = robotd(state, "info")
        .args([
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            task,
            "--body",
            endpoint,
        ])
        .args(["--set", "run.progress_every_s=0.5"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the brain starts");
    let err = child.stderr.take().expect("piped");
    let mut lines = BufReader::new(err).lines();
    let want = format!("t = {until_s:.1} s");
    loop {
        match lines.next() {
            Some(Ok(l)) if l.contains(&want) => break,
            Some(Ok(_)) => {}
            _ => panic!("the brain ended before simulating {until_s} s"),
        }
    }
    // Keep draining its stderr so that it never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    Proc(Some(child))
}

/// The first line where two event logs differ, both ways, for a failure's message.
fn first_difference(a: &[u8], b: &[u8]) -> String {
    let (a, b) = (String::from_utf8_lossy(a), String::from_utf8_lossy(b));
    for (i, (x, y)) in a.lines().zip(b.lines()).enumerate() {
        if x != y {
            let cut = |s: &str| s.chars().take(400).collect::<String>();
            return format!(
                "line {}:\n one process: {}\n split:       {}",
                i + 1,
                cut(x),
                cut(y)
            );
        }
    }
    format!("{} lines against {}", a.lines().count(), b.lines().count())
}

/// Runs one task of `robot` in one process and split across a body and a brain: both event
/// logs, and the body's account of what it served.
fn both_ways(
    robot: &str,
    task: &str,
    args: &[&str],
    state: Option<&Path>,
) -> (Vec<u8>, Vec<u8>, String) {
    let dir = common::scratch(&format!("network-both-{task}"));
    fn copy_dir(from: &Path, to: &Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_dir() {
                copy_dir(&e.path(), &to.join(e.file_name()));
            } else {
                std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
            }
        }
    }
    // Each run learns link strengths into its state: each starts from a copy.
    let copy = |name: &str| -> PathBuf {
        let to = dir.join(name);
        std::fs::create_dir_all(&to).unwrap();
        if let Some(s) = state {
            copy_dir(s, &to);
        }
        to
    };
    let run = |state: &Path, report: &Path, body: Option<&str>| {
        let mut c = robotd(state, "error");
        c.args(["run", "--robot", robot, "--task", task])
            .args(args)
            .arg("--report")
            .arg(report);
        if let Some(b) = body {
            c.args(["--body", b]);
        }
        let o = c.output().expect("robotd runs");
        assert!(
            o.status.code() == Some(0) || o.status.code() == Some(1),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read(report.join("events.jsonl")).expect("the event log")
    };
    let one = run(&copy("state-one"), &dir.join("one"), None);
    let (b, endpoint) = body(robot, &[]);
    let two = run(&copy("state-two"), &dir.join("two"), Some(&endpoint));
    let (code, out, err) = finish(b);
    assert_eq!(code, 0, "{out}{err}");
    (one, two, out)
}

#[test]
fn a_wave_split_across_two_processes_logs_what_one_process_logs() {
    let (one, two, served) = both_ways("mybot-ksr", "wave", &["--seed", "3"], None);
    assert!(one.len() > 10_000, "the log has content");
    assert!(one == two, "{}", first_difference(&one, &two));
    // The body was asked for stretches of ticks, not for every tick.
    let s: serde_json::Value = serde_json::from_str(served.trim()).unwrap();
    assert_eq!(s["ended"], "finished");
    assert!(
        s["steps"].as_u64().unwrap() * 4 < s["ticks"].as_u64().unwrap(),
        "{s}"
    );
}

#[test]
fn a_pour_split_across_two_processes_logs_what_one_process_logs() {
    // Camera frames (RGB-D), perception, memory, the walk: four seconds of the pour.
    let state = common::learned_state("network-pour", &["pour"]);
    let (one, two, _) = both_ways(
        "mybot-ksr",
        "pour",
        &["--seed", "1", "--duration", "4"],
        Some(&state),
    );
    assert!(
        common::messages(&one, "table_scene").len() > 5,
        "the robot saw the table"
    );
    assert!(one == two, "{}", first_difference(&one, &two));
}

#[test]
fn a_crr_trial_split_across_two_processes_logs_what_one_process_logs() {
    // The experimenter, part of the world, runs in the body's process: it presents the ball,
    // speaks into the microphone and judges, at the ticks it would in one process. (The eye
    // finds the containers in the run's first 10 s; the first trial follows.)
    let (one, two, served) = both_ways(
        "tx40",
        "crr-reach",
        &["--seed", "2", "--duration", "22"],
        None,
    );
    let said = common::messages(&one, "said");
    assert!(
        said.iter()
            .any(|m| m["msg"]["word"] == "great" || m["msg"]["word"] == "stop"),
        "the experimenter judged an act: {said:?}"
    );
    assert!(
        !common::messages(&one, "aus").is_empty(),
        "the robot heard the cue"
    );
    assert!(one == two, "{}", first_difference(&one, &two));
    let s: serde_json::Value = serde_json::from_str(served.trim()).unwrap();
    assert_eq!(s["ended"], "finished", "{s}");
}

/// Reads a process's stderr lines into a channel, so that a test can wait for one while the
/// process goes on.
fn stderr_lines(p: &mut Proc) -> std::sync::mpsc::Receiver<String> {
    let err = p.0.as_mut().and_then(|c| c.stderr.take()).expect("piped");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for l in BufReader::new(err).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

/// Waits (at most a minute) for a line containing `what`.
fn wait_for_line(lines: &std::sync::mpsc::Receiver<String>, what: &str) {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match lines.recv_timeout(left) {
            Ok(l) if l.contains(what) => return,
            Ok(_) => {}
            Err(_) => panic!("no line saying '{what}' came"),
        }
    }
}

#[test]
fn a_brain_that_comes_back_resumes_the_held_world_where_it_was() {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let dir = common::scratch("network-resume");
    // Not --once: the body serves one brain after another.
    let mut b = Proc(Some(
        robotd(&dir, "warn")
            .args([
                "body",
                "--robot",
                "mybot-ksr",
                "--json",
                "--listen",
                &endpoint,
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("robotd body starts"),
    ));
    let body_log = stderr_lines(&mut b);
    let brain = |extra: &[&str], report: &Path| {
        robotd(&dir, "warn")
            .args(["run", "--robot", "mybot-ksr", "--task", "wave"])
            .args(["--duration", "20", "--body", &endpoint, "--report"])
            .arg(report)
            .args(extra)
            .output()
            .unwrap()
    };
    // Nothing is held yet: there is nothing to resume.
    let o = brain(&["--resume"], &dir.join("nothing"));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("holds no world to resume"), "{err}");

    // Mid-wave, the brain dies; the body holds.
    let mut first = brain_running(&dir, &endpoint, "wave", 1.0, &["--duration", "20"]);
    first.kill();
    wait_for_line(&body_log, "safe hold: after 1 s");
    // A brain for another world may not take this one over...
    let o = brain(&["--resume", "--seed", "7"], &dir.join("other"));
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("holds the world of task wave"), "{err}");
    // ... the same one does, at the body's time, and runs to the task's end.
    let report = dir.join("resumed");
    let o = brain(&["--resume"], &report);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{err}");
    assert!(err.contains("had gone to a safe hold"), "{err}");
    let log = std::fs::read(report.join("events.jsonl")).unwrap();
    let start: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&log).lines().next().unwrap()).unwrap();
    let at = start["resumed_at_us"]
        .as_u64()
        .expect("the run says it resumed");
    assert!(at >= 2_000_000, "killed after 1 s, then held 1 s: {start}");
    assert_eq!(start["t_us"].as_u64(), Some(at));
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["stopped"]["stop"], "finished", "{}", r["stopped"]);
    assert!(
        (r["sim_time_s"].as_f64().unwrap() - 20.0).abs() < 1e-6,
        "{}",
        r["sim_time_s"]
    );
    assert!((r["resumed_at_s"].as_f64().unwrap() - at as f64 * 1e-6).abs() < 1e-9);
    // The robot it took over stood still where the hold had left it, mid-wave, not at home
    // (where a new world would start).
    let states = common::messages(&log, "joint_states");
    let held = &states[0]["msg"];
    let home = common::robot("mybot-ksr").home;
    let q: Vec<f64> = serde_json::from_value(held["position"].clone()).unwrap();
    let qd: Vec<f64> = serde_json::from_value(held["velocity"].clone()).unwrap();
    let off_home = q
        .iter()
        .zip(&home)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let speed = qd.iter().map(|v| v.abs()).fold(0.0, f64::max);
    assert!(
        off_home > 0.05,
        "the arm is mid-wave, {off_home} rad from home"
    );
    assert!(speed < 0.01, "the held robot moves at {speed} rad/s");
}

#[test]
fn a_brain_killed_mid_run_leaves_the_body_holding_the_robot_still() {
    let (b, endpoint) = body("mybot-ksr", &[]);
    let state = common::scratch("network-brain-killed");
    // Mid-wave: the arm is moving when the brain dies.
    let mut brain = brain_running(&state, &endpoint, "wave", 1.0, &["--duration", "100"]);
    brain.kill();
    let (code, out, err) = finish(b);
    assert_eq!(code, 1, "--once and the brain fell silent: {out}{err}");
    let s: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
    assert_eq!(s["ended"], "safe hold", "{s}");
    assert!(err.contains("safe hold at t ="), "{err}");
    let speed = s["held_speed_rad_s"].as_f64().expect("measured");
    assert!(
        speed < 0.01,
        "a joint still moves at {speed} rad/s after 1 s of holding"
    );
}

#[test]
fn a_body_killed_mid_run_ends_the_brain_with_a_report_and_exit_1() {
    let (mut b, endpoint) = body("mybot-ksr", &[]);
    let dir = common::scratch("network-body-killed");
    let report = dir.join("report");
    let brain = brain_running(
        &dir,
        &endpoint,
        "wave",
        1.0,
        &["--duration", "100", "--report", report.to_str().unwrap()],
    );
    b.kill();
    let (code, _, err) = finish(brain);
    assert_eq!(code, 1, "{err}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["success"], false);
    assert_eq!(r["stopped"]["stop"], "node-failed", "{}", r["stopped"]);
    assert_eq!(r["stopped"]["node"], "body");
    assert!(
        r["summary"].as_str().unwrap().contains("said nothing"),
        "{}",
        r["summary"]
    );
    assert!(
        r["criteria"]
            .as_array()
            .unwrap()
            .iter()
            .any(|c| c["kind"] == "body-reachable" && c["passed"] == false)
    );
}

#[test]
fn wrong_credentials_are_refused_and_logged() {
    let dir = common::scratch("network-auth");
    let good = dir.join("good.txt");
    let bad = dir.join("bad.txt");
    std::fs::write(&good, "robotd:s3cret\n").unwrap();
    std::fs::write(&bad, "robotd:guess\n").unwrap();
    let (b, endpoint) = body("mybot-ksr", &["--auth", good.to_str().unwrap()]);
    let o = wave_brain(&dir, &endpoint)
        .args(["--auth", bad.to_str().unwrap()])
        .args(["--set", "network.connect_timeout_s=2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("listens but did not accept this brain's handshake")
            && err.contains("the credentials differ"),
        "{err}"
    );
    // The right ones are let in.
    let o = wave_brain(&dir, &endpoint)
        .args([
            "--auth",
            good.to_str().unwrap(),
            "--duration",
            "0.5",
            "--json",
        ])
        .output()
        .unwrap();
    // Half a second of the wave, too short for its final pose: it ran, and was not done.
    let out = String::from_utf8_lossy(&o.stdout);
    let r: serde_json::Value =
        serde_json::from_str(out.lines().last().unwrap_or_default()).expect("a JSON report");
    assert_eq!(r["stopped"]["stop"], "finished", "{out}");
    let (code, _, err) = finish(b);
    assert_eq!(code, 0);
    assert!(
        err.contains("refused a peer: its credentials are wrong"),
        "{err}"
    );
}

#[test]
fn a_second_brain_is_refused_and_a_body_of_another_robot_is_not_driven() {
    let (b, endpoint) = body("mybot-ksr", &[]);
    let dir = common::scratch("network-second-brain");
    let _first = brain_running(&dir, &endpoint, "wave", 0.5, &["--duration", "100"]);
    let o = wave_brain(&dir, &endpoint).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("another brain commands this body"), "{err}");
    drop(b);

    let (tx40, endpoint) = body("tx40", &[]);
    let o = wave_brain(&dir, &endpoint)
        .args(["--set", "network.connect_timeout_s=3"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no body of mybot-ksr answered"), "{err}");
    drop(tx40);
}

#[test]
fn garbage_on_a_command_key_is_dropped_with_a_fault_and_the_run_goes_on() {
    use zenoh::Wait;
    let (b, endpoint) = body("mybot-ksr", &[]);
    let dir = common::scratch("network-garbage");
    let report = dir.join("report");
    let mut brain = brain_running(
        &dir,
        &endpoint,
        "wave",
        0.5,
        &["--duration", "10", "--report", report.to_str().unwrap()],
    );
    let ep = robotd::net::Endpoint::parse(&endpoint).unwrap();
    let stranger = robotd::net::session::open_brain(&ep, None, 5000).expect("a peer connects");
    // Until the run ends: the stranger's first puts may go before it knows who subscribes.
    let garbage = [
        b"not robotd".to_vec(),
        robotd::net::wire::encode(&"a string, not a message"),
        vec![b'R', b'D', 9, 0, 0xa0],
    ];
    let mut code = None;
    for k in 0..3000 {
        stranger
            .put("robotd/mybot-ksr/joint_commands", garbage[k % 3].clone())
            .wait()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(5));
        if let Some(Ok(Some(s))) = brain.0.as_mut().map(|c| c.try_wait()) {
            code = s.code();
            break;
        }
    }
    let code = code.or_else(|| brain.wait());

    assert!(matches!(code, Some(0) | Some(1)), "{code:?}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["stopped"]["stop"], "finished", "{}", r["stopped"]);
    let events = std::fs::read(report.join("events.jsonl")).unwrap();
    let dropped = String::from_utf8_lossy(&events)
        .lines()
        .filter(|l| l.contains("\"message-dropped\""))
        .count();
    assert!(dropped >= 3, "{dropped} message-dropped faults in the log");
    let (code, _, _) = finish(b);
    assert_eq!(code, 0);
}

#[test]
fn the_safe_hold_stops_a_joint_the_brain_left_moving() {
    // A brain of this test's own, speaking the protocol: it sets the waist turning at
    // 0.2 rad/s (a velocity target, which the joint keeps until told otherwise), steps a
    // little, and falls silent. Without the hold, the waist would go on turning.
    use robotd::msg::{JointCommand, JointTarget, Msg};
    use robotd::net::keys::Side;
    use robotd::net::{Keys, Link, Payload, Received};
    let (b, endpoint) = body("mybot-ksr", &[]);
    let spec = common::robot("mybot-ksr");
    let waist = spec
        .model
        .dof_names()
        .position(|n| n == "waist_yaw")
        .unwrap();
    let ep = robotd::net::Endpoint::parse(&endpoint).unwrap();
    let session = robotd::net::session::open_brain(&ep, None, 10_000).expect("connects");
    let beat = std::time::Duration::from_millis(10);
    let mut link = Link::new(
        session,
        Keys::new("mybot-ksr"),
        Side::Brain,
        beat,
        beat * 500,
    )
    .unwrap();
    // The posture pipeline's hello: the body's joint commands in, its states and faults out.
    let graph = robotd::run::load_pipeline(
        &robotd::paths::DataRoot::at(env!("CARGO_MANIFEST_DIR")),
        "posture",
    )
    .unwrap();
    let hello = robotd::run::brain::hello(&graph, "mybot-ksr", "hold", 0, None, None).unwrap();
    // Until the body answers (it may not know of this subscriber yet).
    let mut welcomed = false;
    for _ in 0..100 {
        link.send(Payload::Hello(hello.clone())).unwrap();
        if let Ok(Some(Received::Control {
            payload: Payload::Welcome(_),
            ..
        })) = link.try_recv_for(std::time::Duration::from_millis(100))
        {
            welcomed = true;
            break;
        }
    }
    assert!(welcomed, "the body welcomed the test's brain");
    let last_speed = std::cell::Cell::new(0.0);
    let answer = |link: &mut Link| loop {
        match link.recv().expect("the body answers") {
            Received::Control { payload, .. } => break payload,
            Received::Topic { msg, .. } => {
                if let Msg::JointStates(s) = msg {
                    last_speed.set(s.velocity[waist]);
                }
            }
            Received::Garbage { why, .. } => panic!("{why}"),
        }
    };
    link.send(Payload::Start).unwrap();
    assert!(matches!(answer(&mut link), Payload::Started { .. }));
    let mut targets = vec![None; spec.dof_count()];
    targets[waist] = Some(JointTarget::Velocity(0.2));
    link.publish(
        "joint_commands",
        &Msg::JointCommand(JointCommand { targets }),
    )
    .unwrap();
    // Half a second of simulated time, 100 ticks a step.
    for k in 0..10 {
        link.send(Payload::Step {
            from_tick: k * 100,
            ticks: 100,
        })
        .unwrap();
        assert!(matches!(answer(&mut link), Payload::Stepped(_)));
    }
    assert!(
        last_speed.get() > 0.1,
        "the waist turns at {} rad/s before the brain falls silent",
        last_speed.get()
    );
    drop(link);
    let (code, out, err) = finish(b);
    assert_eq!(code, 1, "{out}{err}");
    let s: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON line");
    assert_eq!(s["ended"], "safe hold", "{s}");
    let speed = s["held_speed_rad_s"].as_f64().expect("measured");
    assert!(
        speed < 0.01,
        "a joint still moves at {speed} rad/s after 1 s of holding"
    );
}

#[test]
fn a_split_run_goes_in_real_time_one_tick_a_round_trip() {
    let (b, endpoint) = body("mybot-ksr", &[]);
    let dir = common::scratch("network-realtime");
    let o = wave_brain(&dir, &endpoint)
        .args(["--realtime", "--duration", "1", "--json"])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let r: serde_json::Value =
        serde_json::from_str(out.lines().last().unwrap_or_default()).expect("a JSON report");
    assert_eq!(r["stopped"]["stop"], "finished", "{out}");
    // The real-time executor does not look ahead: every tick is a round trip.
    let n = &r["network"];
    assert_eq!(n["round_trips"], n["ticks"], "{n}");
    assert_eq!(n["ticks"], 2001, "{n}");
    assert!(r["realtime"].is_array(), "each node's lateness is reported");
    let (code, _, _) = finish(b);
    assert_eq!(code, 0);
}

#[test]
fn a_brain_whose_schedule_differs_from_the_bodys_is_refused_naming_both() {
    let (b, endpoint) = body("mybot-ksr", &[]);
    let dir = common::scratch("network-schedule");
    let o = wave_brain(&dir, &endpoint)
        .args(["--set", "schedule.can_cycle_us=20000"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("the body runs its can-cycle loop every 10000 us, this brain's [schedule] every 20000 us"),
        "{err}"
    );
    drop(b);
}

#[test]
fn one_credentials_file_serves_both_sides_and_a_one_sided_auth_is_said_at_once() {
    let dir = common::scratch("network-auth-spaces");
    let auth = dir.join("auth.txt");
    // Spaces around the user and the password are not theirs, on either side.
    std::fs::write(&auth, "  alice : secret \n").unwrap();
    let (b, endpoint) = body("mybot-ksr", &["--auth", auth.to_str().unwrap()]);
    let o = wave_brain(&dir, &endpoint)
        .args([
            "--auth",
            auth.to_str().unwrap(),
            "--duration",
            "0.5",
            "--json",
        ])
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    let r: serde_json::Value = serde_json::from_str(out.lines().last().unwrap_or_default())
        .unwrap_or_else(|_| panic!("no JSON report: {}", String::from_utf8_lossy(&o.stderr)));
    assert_eq!(r["stopped"]["stop"], "finished", "{out}");
    let (code, _, err) = finish(b);
    assert_eq!(code, 0, "{err}");
    // A brain without --auth against a body that asks for it: the credentials are named.
    let (b, endpoint) = body("mybot-ksr", &["--auth", auth.to_str().unwrap()]);
    let o = wave_brain(&dir, &endpoint).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("this brain has no --auth, and the body asks for credentials"),
        "{err}"
    );
    drop(b);
    // And the reverse: a brain with --auth against a body without it.
    let (b, endpoint) = body("mybot-ksr", &[]);
    let o = wave_brain(&dir, &endpoint)
        .args(["--auth", auth.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("the credentials differ"), "{err}");
    drop(b);
}

#[test]
fn a_body_stopped_by_sigterm_tells_its_brain_why() {
    let (b, endpoint) = body("mybot-ksr", &[]);
    let dir = common::scratch("network-body-sigterm");
    let report = dir.join("report");
    let brain = brain_running(
        &dir,
        &endpoint,
        "wave",
        1.0,
        &["--duration", "100", "--report", report.to_str().unwrap()],
    );
    let pid = b.0.as_ref().expect("running").id();
    // SAFETY: kill(2) on the body's own pid.
    unsafe { libc::kill(pid as i32, libc::SIGTERM) };
    let (code, _, err) = finish(brain);
    assert_eq!(code, 1, "{err}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(report.join("report.json")).unwrap()).unwrap();
    assert!(
        r["summary"]
            .as_str()
            .unwrap()
            .contains("the body was stopped by SIGTERM"),
        "{}",
        r["summary"]
    );
    let (code, _, _) = finish(b);
    assert_eq!(code, 143);
}
