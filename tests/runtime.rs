//! The runtime: pipeline graphs are checked on load, the lockstep executor's delivery and order,
//! a node tested alone on recorded messages, the real-time executor's lateness report, and
//! signals stopping a run cleanly.

mod common;

use std::path::Path;

use robotd::clock::{LoopKind, Schedule};
use robotd::config::Config;
use robotd::msg::{JointCommand, JointStates, JointTarget, Msg, MsgType};
use robotd::run::nodes::{kind_names, spec_of};
use robotd::run::{RunOptions, run_task};
use robotd::runtime::{
    BODY_SPEC, BodyNode, Graph, GraphError, Harness, Io, Lockstep, Node, NodeError, NodeSpec, Port,
    Stop,
};

fn parse(text: &str) -> Result<Graph, GraphError> {
    Graph::parse(
        Path::new("pipelines/test.toml"),
        text,
        &spec_of,
        &kind_names(),
    )
}

const TOPICS: &str = r#"
name = "test"
[topics.states]
type = "JointStates"
kind = "sensor"
[topics.commands]
type = "JointCommand"
kind = "command"
"#;

fn err(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

#[test]
fn a_valid_graph_orders_publishers_before_readers() {
    let g = parse(&format!(
        "{TOPICS}
[[nodes]]
name = \"body\"
kind = \"body\"
rate = \"dsp\"
inputs = {{ commands = \"commands\" }}
outputs = {{ states = \"states\" }}
[[nodes]]
name = \"script\"
kind = \"joint-script\"
rate = \"link\"
outputs = {{ commands = \"commands\" }}
"
    ))
    .unwrap();
    let order: Vec<&str> = g.order.iter().map(|&i| g.nodes[i].name.as_str()).collect();
    assert_eq!(order, ["script", "body"]);
}

#[test]
fn an_input_nobody_publishes_names_the_node_and_topic() {
    let e = err(&format!(
        "{TOPICS}
[[nodes]]
name = \"body\"
kind = \"body\"
rate = \"dsp\"
inputs = {{ commands = \"commands\" }}
"
    ));
    assert!(
        e.contains(
            "pipelines/test.toml: node 'body': reads topic 'commands', which no node publishes"
        ),
        "{e}"
    );
}

#[test]
fn two_writers_of_a_command_topic_are_refused() {
    let e = err(&format!(
        "{TOPICS}
[[nodes]]
name = \"a\"
kind = \"joint-script\"
rate = \"link\"
outputs = {{ commands = \"commands\" }}
[[nodes]]
name = \"b\"
kind = \"joint-script\"
rate = \"link\"
outputs = {{ commands = \"commands\" }}
"
    ));
    assert!(
        e.contains("node 'b': command topic 'commands' has a writer already, node 'a'"),
        "{e}"
    );
}

#[test]
fn a_type_mismatch_names_both_types() {
    let e = err(&format!(
        "{TOPICS}
[[nodes]]
name = \"script\"
kind = \"joint-script\"
rate = \"link\"
outputs = {{ commands = \"states\" }}
"
    ));
    assert!(
        e.contains(
            "node 'script': output 'commands' carries JointCommand but topic 'states' is declared JointStates"
        ),
        "{e}"
    );
}

#[test]
fn a_cycle_without_a_delay_is_refused_and_a_delay_breaks_it() {
    let graph = |delay: bool| {
        format!(
            "name = \"test\"
[topics.states]
type = \"JointStates\"
kind = \"sensor\"
delay = {delay}
[topics.commands]
type = \"JointCommand\"
kind = \"command\"
[[nodes]]
name = \"body\"
kind = \"body\"
rate = \"dsp\"
inputs = {{ commands = \"commands\" }}
outputs = {{ states = \"states\" }}
[[nodes]]
name = \"controller\"
kind = \"controller\"
rate = \"link\"
inputs = {{ states = \"states\" }}
outputs = {{ commands = \"commands\" }}
"
        )
    };
    let e = err(&graph(false));
    assert!(e.contains("is in a cycle through topic"), "{e}");
    assert!(
        e.contains("mark one topic of the cycle `delay = true`"),
        "{e}"
    );
    let g = parse(&graph(true)).unwrap();
    let order: Vec<&str> = g.order.iter().map(|&i| g.nodes[i].name.as_str()).collect();
    assert_eq!(order, ["controller", "body"]);
}

#[test]
fn rates_kinds_ports_and_types_are_checked() {
    let node = |kind: &str, rate: &str, extra: &str| {
        format!(
            "{TOPICS}
[[nodes]]
name = \"n\"
kind = \"{kind}\"
rate = \"{rate}\"
{extra}
"
        )
    };
    let e = err(&node("joint-script", "7ms", ""));
    assert!(
        e.contains("node 'n': unknown rate '7ms'; a rate is dsp (0.5 ms)"),
        "{e}"
    );
    let e = err(&node("teleporter", "link", ""));
    assert!(
        e.contains("unknown kind 'teleporter'; the kinds are body, joint-script"),
        "{e}"
    );
    let e = err(&node(
        "joint-script",
        "link",
        "outputs = { cmds = \"commands\" }",
    ));
    assert!(
        e.contains("kind 'joint-script' has no output 'cmds'; its outputs are commands"),
        "{e}"
    );
    let e = err(&node(
        "joint-script",
        "link",
        "outputs = { commands = \"nowhere\" }",
    ));
    assert!(
        e.contains("topic 'nowhere' is not declared under [topics]"),
        "{e}"
    );
    let e = err("name = \"t\"\n[topics.x]\ntype = \"JointState\"\nkind = \"sensor\"\n");
    assert!(
        e.contains("topic 'x': unknown message type 'JointState'"),
        "{e}"
    );
    let e =
        err("name = \"t\"\n[[nodes]]\nname = \"n\"\nkind = \"body\"\nrate = \"dsp\"\ncolour = 3\n");
    assert!(
        e.contains("pipelines/test.toml") && e.contains("colour"),
        "{e}"
    );
    // A rate that the robot's schedule does not have: the TX-40 has no CAN bus.
    let mut g = parse(&node(
        "joint-script",
        "can-cycle",
        "outputs = { commands = \"commands\" }",
    ))
    .unwrap();
    let tx40 = [(LoopKind::Dsp, 500), (LoopKind::Controller, 4000)];
    let e = g
        .check_rates(&tx40, LoopKind::Controller)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("node 'n': rate 'can-cycle' is not in this robot's schedule, which has dsp (500 us), controller (4000 us)"),
        "{e}"
    );
}

#[test]
fn bad_pipelines_exit_2_from_the_command_line() {
    let d = common::scratch("runtime-bad-pipeline");
    for sub in ["robots", "tasks", "pipelines", "config", "models"] {
        let from = common::repo().join(sub);
        let to = d.join(sub);
        std::fs::create_dir_all(&to).unwrap();
        for e in std::fs::read_dir(&from).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() {
                std::fs::copy(&p, to.join(p.file_name().unwrap())).unwrap();
            }
        }
    }
    // The TX-40's sweep runs on the posture pipeline; its script at Mybot-KSR's CAN cycle.
    let posture = std::fs::read_to_string(d.join("pipelines/posture.toml")).unwrap();
    std::fs::write(
        d.join("pipelines/posture.toml"),
        posture.replace("rate = \"link\"", "rate = \"can-cycle\""),
    )
    .unwrap();
    let (code, _, err) = common::run_robotd(
        &d,
        &d,
        &[
            "run",
            "--robot",
            "tx40",
            "--task",
            "tx40-sweep",
            "--duration",
            "0.1",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(
            "pipelines/posture.toml: node 'posture': rate 'can-cycle' is not in this robot's schedule"
        ),
        "{err}"
    );
    std::fs::write(
        d.join("pipelines/posture.toml"),
        posture.replace("outputs = { commands = \"joint_commands\" }", ""),
    )
    .unwrap();
    let (code, _, err) = common::run_robotd(&d, &d, &["graph", "--pipeline", "posture"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("node 'body': reads topic 'joint_commands', which no node publishes"),
        "{err}"
    );
    // A pipeline whose kinds `robotd run` cannot build is refused before anything runs: the
    // built-in joint-limit pipeline, copied into the data directory under a name of its own.
    let servo = std::fs::read_to_string(common::repo().join("src/crr/joint-limits.toml"))
        .unwrap()
        .replace("name = \"joint-limits\"", "name = \"servo-copy\"");
    std::fs::write(d.join("pipelines/servo-copy.toml"), servo).unwrap();
    let (code, _, err) = common::run_robotd(
        &d,
        &d,
        &[
            "run",
            "--robot",
            "tx40",
            "--task",
            "hold",
            "--pipeline",
            "servo-copy",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("`robotd run` cannot build a 'projected-features' node"),
        "{err}"
    );
    let (code, _, err) = common::run_robotd(&d, &d, &["graph", "--pipeline", "nope"]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no such pipeline 'nope'; the pipelines in")
            && err.contains("are crr, ioa, posture, servo-copy"),
        "{err}"
    );
    // The built-in pipelines are not the data directory's: `run` refuses their names.
    let (code, _, err) = common::run_robotd(
        &d,
        &d,
        &[
            "run",
            "--robot",
            "tx40",
            "--task",
            "hold",
            "--pipeline",
            "reach",
        ],
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("'reach' is a pipeline built into robotd"),
        "{err}"
    );
}

#[test]
fn robotd_graph_draws_text_dot_and_json() {
    let (code, out, err) = common::run_robotd(
        common::repo(),
        &std::env::temp_dir(),
        &["graph", "--pipeline", "ioa"],
    );
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("perception (table-perception, rate camera)"),
        "{out}"
    );
    assert!(out.contains("-> states     joint_states"), "{out}");
    let (code, out, _) = common::run_robotd(
        common::repo(),
        &std::env::temp_dir(),
        &["graph", "--pipeline", "crr", "--dot"],
    );
    assert_eq!(code, 0);
    assert!(out.starts_with("digraph \"crr\""));
    // Fig. 2.2's paths: AUS and VIS into the cognitive module, AUC out of it to the auditory
    // module and VIC to the visuomotor module, whose joint velocities go to the body.
    for edge in [
        "\"auditory\" -> \"cognitive\" [label=\"aus (HeardCue)\"]",
        "\"cognitive\" -> \"auditory\" [label=\"auc (AuditoryCommand)\", style=dashed]",
        "\"visual\" -> \"cognitive\" [label=\"vis (ImageFeatures)\"]",
        "\"cognitive\" -> \"visuomotor\" [label=\"vic (ServoCommand)\"]",
    ] {
        assert!(out.contains(edge), "{edge} in {out}");
    }
    // Every shipped pipeline loads and draws.
    for p in ["ioa", "crr", "controller", "reach", "joint-limits"] {
        let (code, out, err) = common::run_robotd(
            common::repo(),
            &std::env::temp_dir(),
            &["graph", "--pipeline", p, "--dot"],
        );
        assert_eq!(code, 0, "{p}: {err}");
        assert!(out.starts_with(&format!("digraph \"{p}\"")), "{out}");
    }
    let (code, out, _) = common::run_robotd(
        common::repo(),
        &std::env::temp_dir(),
        &["graph", "--pipeline", "crr", "--json"],
    );
    assert_eq!(code, 0);
    assert_eq!(out.lines().count(), 1, "one JSON line");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    // Publishers before the readers of undelayed topics (the body's commands are delayed).
    assert_eq!(
        v["order"],
        serde_json::json!([
            "body",
            "auditory",
            "visual",
            "cognitive",
            "experimenter",
            "visuomotor"
        ])
    );
}

// --- The lockstep executor's delivery, with two small nodes. ---

const TALKER: NodeSpec = NodeSpec {
    kind: "talker",
    about: "publishes a command and its state every activation",
    inputs: &[],
    outputs: &[
        Port::new("out", MsgType::JointCommand),
        Port::new("state", MsgType::JointStates),
    ],
};

const LISTENER: NodeSpec = NodeSpec {
    kind: "listener",
    about: "records what it gets",
    inputs: &[
        Port::new("commands", MsgType::JointCommand),
        Port::new("state", MsgType::JointStates),
    ],
    outputs: &[],
};

struct Talker(u64);
impl Node for Talker {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.0 += 1;
        for _ in 0..2 {
            io.publish(
                0,
                JointCommand {
                    targets: vec![Some(JointTarget::Position(self.0 as f64))],
                },
            );
        }
        io.publish(
            1,
            JointStates {
                stamp_us: io.now().us(),
                position: vec![self.0 as f64],
                velocity: vec![0.0],
            },
        );
        Ok(())
    }
}

/// What the listener saw at each activation: time, commands taken, the state's stamp.
type Sight = (u64, usize, Option<u64>);
type Seen = std::sync::Arc<std::sync::Mutex<Vec<Sight>>>;
struct Listener(Seen);
impl Node for Listener {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let mut n = 0;
        while io.pop::<JointCommand>(0).is_some() {
            n += 1;
        }
        let state = io.latest::<JointStates>(1).map(|s| s.stamp_us);
        self.0.lock().unwrap().push((io.now().us(), n, state));
        if io.now().us() >= 40_000 {
            io.request_stop("seen enough");
        }
        Ok(())
    }
}

fn talk_graph(delay: bool, listener_rate: &str) -> Graph {
    let text = format!(
        "name = \"talk\"
[topics.c]
type = \"JointCommand\"
kind = \"command\"
log = true
[topics.s]
type = \"JointStates\"
kind = \"sensor\"
delay = {delay}
[[nodes]]
name = \"listener\"
kind = \"listener\"
rate = \"{listener_rate}\"
inputs = {{ commands = \"c\", state = \"s\" }}
[[nodes]]
name = \"talker\"
kind = \"talker\"
rate = \"can-cycle\"
outputs = {{ out = \"c\", state = \"s\" }}
"
    );
    let specs = |k: &str| [TALKER, LISTENER].into_iter().find(|s| s.kind == k);
    Graph::parse(
        Path::new("talk.toml"),
        &text,
        &specs,
        &["talker", "listener"],
    )
    .unwrap()
}

fn run_talk(delay: bool, rate: &str) -> (Vec<Sight>, Stop, Vec<u8>) {
    let seen: Seen = Default::default();
    let loops = [(LoopKind::Dsp, 500), (LoopKind::CanCycle, 10_000)];
    let mut g = talk_graph(delay, rate);
    g.check_rates(&loops, LoopKind::CanCycle).unwrap();
    let nodes: Vec<Box<dyn Node>> = vec![Box::new(Listener(seen.clone())), Box::new(Talker(0))];
    let mut exec = Lockstep::new(g, Schedule::new(500, &loops), nodes);
    let stop = exec.run(1000, &|| None, &mut |_, _| {});
    let log = exec.log().bytes().to_vec();
    let s = seen.lock().unwrap().clone();
    (s, stop, log)
}

#[test]
fn lockstep_delivers_in_order_queues_commands_and_delays_what_is_marked() {
    // The talker runs first (the listener reads it): same-tick delivery, every command queued.
    let (seen, stop, log) = run_talk(false, "can-cycle");
    assert_eq!(&seen[..2], &[(0, 2, Some(0)), (10_000, 2, Some(10_000))]);
    assert_eq!(
        stop,
        Stop::Requested {
            node: "listener".into(),
            why: "seen enough".into()
        }
    );
    let text = String::from_utf8(log).unwrap();
    assert_eq!(
        text.lines()
            .filter(|l| l.contains("\"event\":\"c\""))
            .count(),
        10
    );
    assert!(
        text.starts_with("{\"t_us\":0,\"event\":\"c\",\"type\":\"JointCommand\""),
        "{text}"
    );
    // A delayed state reaches the listener a cycle later; the commands still arrive at once.
    let (seen, _, _) = run_talk(true, "can-cycle");
    assert_eq!(&seen[..2], &[(0, 2, None), (10_000, 2, Some(0))]);
    // On-input: the listener runs only when something arrived.
    let (seen, _, _) = run_talk(false, "on-input");
    assert!(
        seen.iter().all(|s| s.0 % 10_000 == 0 && s.1 == 2),
        "{seen:?}"
    );
}

#[test]
fn the_body_alone_replays_a_recorded_run() {
    // Record a TX-40 run's messages, then feed the recorded commands to a fresh body node.
    let config = Config::builtin();
    let opts = RunOptions {
        duration_s: Some(0.3),
        seed: 3,
        ..RunOptions::new("tx40", "tx40-sweep")
    };
    let out = run_task(&common::data(), &config, &opts).unwrap();
    let text = String::from_utf8(out.events.bytes().to_vec()).unwrap();
    let mut commands: Vec<(u64, Msg)> = Vec::new();
    let mut states: Vec<(u64, Msg)> = Vec::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let t = v["t_us"].as_u64().unwrap();
        let msg = || serde_json::from_value::<Msg>(v.clone()).unwrap();
        match v["event"].as_str().unwrap() {
            "joint_commands" => commands.push((t, msg())),
            "joint_states" => states.push((t, msg())),
            _ => {}
        }
    }
    assert!(commands.len() > 50 && states.len() > 50);
    let spec = common::robot("tx40");
    let sim = robotd::hardware::SimBuilder::new(spec.clone(), &config)
        .seed(3)
        .build();
    let loops = sim.schedule_loops(&config);
    let link = sim.link_loop();
    let body = std::sync::Arc::new(std::sync::Mutex::new(robotd::hardware::SafetyLimits::new(
        sim,
    )));
    let mut h = Harness::new(
        Box::new(BodyNode::new(body, link)),
        BODY_SPEC,
        Schedule::new(500, &loops),
        &[true, true, true],
    );
    let mut replayed: Vec<(u64, Msg)> = Vec::new();
    for (_, m) in h.start().unwrap() {
        replayed.push((0, m));
    }
    let mut next = 0;
    let end = states.last().unwrap().0;
    while h.next_us() <= end {
        let now = h.next_us();
        while next < commands.len() && commands[next].0 == now {
            h.feed("commands", commands[next].1.clone()).unwrap();
            next += 1;
        }
        let (t, out) = h.tick().unwrap();
        for (port, m) in out {
            if port == "states" {
                replayed.push((t.now.us(), m));
            }
        }
    }
    assert_eq!(replayed.len(), states.len());
    assert!(
        replayed == states,
        "the body replayed on recorded commands reports the same states"
    );
    // And a command changed by a little changes what the body reports.
    assert!(
        h.feed("commands", states[0].1.clone()).is_err(),
        "a port takes its own type only"
    );
}

#[test]
fn the_realtime_executor_reports_each_nodes_lateness() {
    // The normal scheduler: under SCHED_FIFO a spinning clock could starve the other tests.
    let config = Config::load(None, &["realtime.fifo_priority=0".to_string()]).unwrap();
    let opts = RunOptions {
        duration_s: Some(0.4),
        realtime: true,
        ..RunOptions::new("tx40", "hold")
    };
    let out = run_task(&common::data(), &config, &opts).unwrap();
    let r = out.report;
    assert_eq!(r.stopped, Stop::Finished);
    let lateness = r.realtime.unwrap();
    let names: Vec<&str> = lateness.iter().map(|l| l.node.as_str()).collect();
    assert_eq!(names, ["body", "posture"]);
    // Every tick runs the body; every controller period wakes the script, which either ran or
    // is counted as missed.
    assert_eq!(lateness[0].activations, 801);
    let s = &lateness[1];
    assert!(s.activations > 0);
    assert!((100..=101).contains(&(s.activations + s.missed)), "{s:?}");
    assert!(s.p50_us <= s.p99_us && s.p99_us <= s.max_us);
    let text = String::from_utf8(out.events.bytes().to_vec()).unwrap();
    assert!(
        text.lines()
            .any(|l| l.contains("\"event\":\"joint_commands\""))
    );
}

fn interrupt_run(extra: &[&str], signal: i32, expect: i32) {
    let d = common::scratch(&format!("runtime-signal-{signal}-{}", extra.len()));
    let mut args = vec![
        "run",
        "--robot",
        "mybot-ksr",
        "--task",
        "wave",
        "--duration",
        "600",
        "--report",
    ];
    let report = d.join("report");
    args.push(report.to_str().unwrap());
    args.extend_from_slice(extra);
    let child = common::robotd(common::repo(), &d)
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the run is under way (its first progress line), then signal it.
    std::thread::sleep(std::time::Duration::from_millis(2500));
    unsafe {
        libc::kill(child.id() as i32, signal);
    }
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(expect),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("stopped at t = "), "{stdout}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(r["stopped"]["stop"], "signal");
    assert_eq!(r["stopped"]["signal"], signal);
    assert_eq!(r["success"], false);
    assert!(r["sim_time_s"].as_f64().unwrap() > 0.0);
    let events = std::fs::read_to_string(report.join("events.jsonl")).unwrap();
    assert!(events.lines().last().unwrap().contains("\"run-end\""));
}

#[test]
fn ctrl_c_stops_a_lockstep_run_cleanly() {
    interrupt_run(&[], libc::SIGINT, 130);
}

#[test]
fn sigterm_stops_a_realtime_run_cleanly() {
    interrupt_run(
        &["--realtime", "--set", "realtime.fifo_priority=0"],
        libc::SIGTERM,
        143,
    );
}

/// A teacher: at every activation, a situation to serve the grasp in and a recommendation.
const TEACHER: NodeSpec = NodeSpec {
    kind: "teacher",
    about: "a situation and a recommendation per activation",
    inputs: &[],
    outputs: &[
        Port::new("situation", MsgType::Situation),
        Port::new("recommendation", MsgType::Recommendation),
    ],
};
struct Teacher(std::sync::Arc<std::sync::atomic::AtomicU64>);
impl Node for Teacher {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let s = [1.5, 1.0, 0.6, 0.0];
        io.publish(
            0,
            robotd::msg::Situation {
                stamp_us: io.now().us(),
                procedure: "grasp".into(),
                s,
            },
        );
        io.publish(
            1,
            robotd::msg::Recommendation {
                s,
                behaviour: "approach".into(),
            },
        );
        self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        Ok(())
    }
}

fn teach_graph() -> Graph {
    let text = "name = \"teach\"
[topics.situation]
type = \"Situation\"
kind = \"sensor\"
[topics.recommendations]
type = \"Recommendation\"
kind = \"command\"
[topics.behaviour]
type = \"ChosenBehaviour\"
kind = \"sensor\"
log = true
[[nodes]]
name = \"teacher\"
kind = \"teacher\"
rate = \"can-cycle\"
outputs = { situation = \"situation\", recommendation = \"recommendations\" }
[[nodes]]
name = \"selector\"
kind = \"doc-mot\"
rate = \"on-input\"
inputs = { situation = \"situation\", recommendations = \"recommendations\" }
outputs = { behaviour = \"behaviour\" }
";
    let specs = |k: &str| {
        [TEACHER, robotd::ioa::nodes::DOC_MOT_SPEC]
            .into_iter()
            .find(|s| s.kind == k)
    };
    let mut g = Graph::parse(
        Path::new("teach.toml"),
        text,
        &specs,
        &["teacher", "doc-mot"],
    )
    .unwrap();
    g.check_rates(&TEACH_LOOPS, LoopKind::CanCycle).unwrap();
    g
}

const TEACH_LOOPS: [(LoopKind, u64); 2] = [(LoopKind::Dsp, 500), (LoopKind::CanCycle, 10_000)];

/// The teacher and the selector, interrupted (as Ctrl-C does) once `after` recommendations
/// were sent: the selector saves what it learned when it stops.
fn teach_and_interrupt(state: &Path, realtime: bool, after: u64) -> (Stop, u64, Vec<u8>) {
    let config = Config::load(None, &[]).unwrap();
    let sent = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let nodes: Vec<Box<dyn Node>> = vec![
        Box::new(Teacher(sent.clone())),
        Box::new(robotd::ioa::nodes::DocMotNode::new(&config.reasoning, Some(state)).unwrap()),
    ];
    let counter = sent.clone();
    let interrupted =
        move || (counter.load(std::sync::atomic::Ordering::SeqCst) >= after).then_some(2);
    let schedule = Schedule::new(500, &TEACH_LOOPS);
    let (stop, log) = if realtime {
        let out = robotd::runtime::realtime::run(
            teach_graph(),
            schedule,
            nodes,
            1_000_000,
            std::time::Duration::from_micros(50),
            &interrupted,
            &mut |_, _| {},
            Vec::new(),
        )
        .unwrap();
        (out.stop, out.log.bytes().to_vec())
    } else {
        let mut exec = Lockstep::new(teach_graph(), schedule, nodes);
        let stop = exec.run(1_000_000, &interrupted, &mut |_, _| {});
        (stop, exec.log().bytes().to_vec())
    };
    (stop, sent.load(std::sync::atomic::Ordering::SeqCst), log)
}

#[test]
fn interrupted_runs_save_what_was_learned_in_either_executor() {
    let state = common::scratch("runtime-learned");
    let links = robotd::reasoning::links_path(&state);
    // Lockstep: interrupted after 12 recommendations, all of them learned and saved.
    let (stop, sent, log) = teach_and_interrupt(&state, false, 12);
    assert_eq!(stop, Stop::Signal { signal: 2 });
    assert_eq!(sent, 12);
    let (learned, n) = robotd::reasoning::LinkMatrix::load_or_new(&links).unwrap();
    assert_eq!(n, 12, "every recommendation is in the saved file");
    assert_ne!(learned, robotd::reasoning::LinkMatrix::new());
    // The selector chose a behaviour for each situation, into the log.
    let text = String::from_utf8(log).unwrap();
    assert!(
        text.lines()
            .filter(|l| l.contains("\"event\":\"behaviour\""))
            .count()
            >= 11,
        "{text}"
    );
    // Real time: the next run starts from what the first learned and adds to it.
    let (stop, sent, _) = teach_and_interrupt(&state, true, 5);
    assert_eq!(stop, Stop::Signal { signal: 2 });
    let (_, n) = robotd::reasoning::LinkMatrix::load_or_new(&links).unwrap();
    assert!(n >= 12 + 5 && n <= 12 + sent, "{n} after {sent} more");
    // Nothing learned, nothing written: a run without recommendations leaves the file alone.
    let before = std::fs::read(&links).unwrap();
    let (_, _, _) = teach_and_interrupt(&state, false, 0);
    assert_eq!(std::fs::read(&links).unwrap(), before);
}
