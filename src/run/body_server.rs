//! `robotd body`: the body's process. It listens for a brain, builds the world the brain's
//! hello names (the task's scene and start pose, drawn from the seed: the simulator's stand-in
//! for the room the robot is in), and runs the body's node on it tick by tick as the brain
//! asks, refereeing the run on the simulator's truth. It obeys one brain at a time.
//!
//! The world's other nodes (CRR's experimenter, which reads and moves the simulation) run here
//! too, each when the brain's executor would run it.
//!
//! If the brain falls silent for longer than `[network] silence_cycles`, the body commands
//! every joint to hold where it is, says so on its fault topic, and runs the held simulation
//! in real time for a second. It keeps the held world: a brain that says a hello resuming it
//! (`robotd run --body E --resume`) takes it over at the body's time; any other hello builds a
//! new world. Either way the brain is told of the hold.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::criteria::SessionTrials;
use super::experimenter::{EXPERIMENTER_SPEC, ExperimenterNode, Verdicts};
use super::world::{self, Referee};
use super::{RunError, brain};
use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::{Hardware, JointTarget, SafetyLimits, SimHardware, SimTruth};
use crate::msg::{Fault, FaultEvent, Msg};
use crate::net::keys::Side;
use crate::net::{
    Endpoint, Hello, Link, LinkAuth, NetError, NodeCall, Payload, Received, Stepped, StopAsk,
    Welcome,
};
use crate::paths::DataRoot;
use crate::robot::{Fidelity, RobotSpec, load_robot};
use crate::runtime::signal::Interrupt;
use crate::runtime::{BODY_SPEC, BodyNode, Harness, Port};
use crate::task::{SessionPolicy, TaskSpec, load_task};

/// How to serve.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The robot this body is.
    pub robot: String,
    /// Where to listen.
    pub listen: Endpoint,
    /// The credentials a brain must present.
    pub auth: Option<LinkAuth>,
    /// Serve one brain's run, then exit.
    pub once: bool,
    /// The flag a signal sets.
    pub interrupt: Interrupt,
}

/// One run served, as `robotd body` reports it.
#[derive(Debug, Clone, Serialize)]
pub struct Served {
    /// The task whose world was simulated, and its seed.
    pub task: String,
    pub seed: u64,
    /// Ticks stepped, and step requests answered.
    pub ticks: u64,
    pub steps: u64,
    /// The tick this brain took the world over at, when it resumed a held one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resumed_at: Option<u64>,
    /// How the run ended: "finished" (the brain asked for the verdict), or "safe hold" (the
    /// brain fell silent).
    pub ended: String,
    /// After a safe hold: the fastest true joint speed one second of holding later (rad/s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_speed_rad_s: Option<f64>,
    /// Whether every criterion passed, when the brain asked for the verdict.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success: Option<bool>,
}

impl Served {
    /// A run of `task` with `seed` about to be served: nothing stepped yet.
    fn new(task: &str, seed: u64) -> Self {
        Self {
            task: task.to_owned(),
            seed,
            ticks: 0,
            steps: 0,
            resumed_at: None,
            ended: String::new(),
            held_speed_rad_s: None,
            success: None,
        }
    }
}

/// Why the body stopped serving.
#[derive(Debug)]
pub enum ServeEnd {
    /// `--once` and one run served.
    Once,
    /// A signal.
    Signal(i32),
}

/// A node of the world beside the body, run when the brain asks.
struct WorldNodeRun {
    name: String,
    harness: Harness,
    outputs_spec: &'static [Port],
    inputs_spec: &'static [Port],
    inputs: Vec<Option<String>>,
    outputs: Vec<Option<String>>,
}

/// The world of one brain's run.
struct Session {
    brain: u64,
    /// The hello that built it (a resuming hello must match it).
    hello: Hello,
    hw: Arc<Mutex<SafetyLimits<SimHardware>>>,
    harness: Harness,
    world_nodes: Vec<WorldNodeRun>,
    /// The experimenter's verdicts, and the session they belong to (CRR).
    verdicts: Verdicts,
    experiment: Option<(String, SessionPolicy)>,
    inputs: Vec<Option<String>>,
    outputs: Vec<Option<String>>,
    wakes: Vec<bool>,
    faults_topic: Option<String>,
    tick_us: u64,
    served: Served,
    /// Messages dropped so far (the log says the first ones, then every thousandth).
    drops: u64,
    /// The welcome, said again if the brain says its hello again before it starts.
    welcome: Option<Welcome>,
    started: bool,
}

/// Serves brains until `--once` is satisfied or a signal arrives; `on_served` sees each run.
pub fn serve(
    data: &DataRoot,
    config: &Config,
    opts: &ServeOptions,
    on_served: &mut dyn FnMut(&Served),
) -> Result<ServeEnd, RunError> {
    let spec = load_robot(&data.robots(), &opts.robot)?;
    let session = crate::net::session::open_body(&opts.listen, opts.auth.as_ref())
        .map_err(|e| RunError::Setup(e.to_string()))?;
    let mut link = brain::link(session, &spec, config, Side::Body)?;
    tracing::info!(
        "body {}: listening at {} for a brain (robotd run --robot {} --body {})",
        spec.name,
        opts.listen,
        spec.name,
        opts.listen
    );
    // A hello that came while the body held a world, and was not for that world.
    let mut next: Option<(u64, Hello)> = None;
    let mut held_since: Option<u64> = None;
    loop {
        let (from, hello) = match next.take() {
            Some(h) => h,
            None => match wait_for_hello(&mut link, &opts.interrupt)? {
                Some(h) => h,
                None => return Ok(ServeEnd::Signal(opts.interrupt.signal().unwrap_or(2))),
            },
        };
        if hello.resume {
            let why =
                "this body holds no world to resume: start the run without --resume".to_string();
            tracing::warn!("refused a brain's hello: {why}");
            let _ = link.send(Payload::Refused { to: from, why });
            continue;
        }
        let (mut session, task, prepared) = match open_session(data, config, &spec, from, &hello) {
            Ok(s) => s,
            Err(why) => {
                tracing::warn!("refused a brain's hello: {why}");
                let _ = link.send(Payload::Refused { to: from, why });
                continue;
            }
        };
        greet(
            &mut link,
            &spec,
            config,
            &mut session,
            from,
            held_since.take(),
            None,
        )?;
        tracing::info!(
            "a brain greeted the body: task {}, seed {}",
            hello.task,
            hello.seed
        );
        let mut referee = Referee::new(&task, &prepared.spec, &prepared.script, config);
        // One brain's run of this world, then, after a safe hold, each brain's that resumes it.
        loop {
            let held = run_session(&mut link, &mut session, &mut referee, &opts.interrupt)?;
            link.set_peer(None);
            on_served(&session.served);
            if let Some(sig) = opts.interrupt.signal() {
                return Ok(ServeEnd::Signal(sig));
            }
            if opts.once {
                return Ok(ServeEnd::Once);
            }
            let Some(t) = held else { break };
            match wait_for_resume(&mut link, &session, &opts.interrupt)? {
                Resume::Signal => {
                    return Ok(ServeEnd::Signal(opts.interrupt.signal().unwrap_or(2)));
                }
                Resume::Other(from, hello) => {
                    held_since = Some(t);
                    next = Some((from, *hello));
                    break;
                }
                Resume::Resumed(from) => {
                    let at = session.harness.next_index();
                    for w in &mut session.world_nodes {
                        w.harness.skip_to(at);
                    }
                    session.started = false;
                    session.served = Served {
                        resumed_at: Some(at),
                        ..Served::new(&session.served.task, session.served.seed)
                    };
                    greet(
                        &mut link,
                        &spec,
                        config,
                        &mut session,
                        from,
                        Some(t),
                        Some(at),
                    )?;
                    tracing::info!(
                        "a brain resumed the held world at t = {:.2} s",
                        (at * session.tick_us) as f64 * 1e-6
                    );
                }
            }
        }
    }
}

/// Welcomes brain `from` to `session`'s world (telling it of a safe hold at `was_held`, and
/// the tick it resumes at), and makes it the peer whose silence counts.
fn greet(
    link: &mut Link,
    spec: &RobotSpec,
    config: &Config,
    session: &mut Session,
    from: u64,
    was_held: Option<u64>,
    resumes_at: Option<u64>,
) -> Result<(), RunError> {
    let mut w = welcome(spec, config, session, was_held)?;
    w.resumes_at = resumes_at;
    link.send(Payload::Welcome(w.clone()))
        .map_err(|e| RunError::Setup(e.to_string()))?;
    session.welcome = Some(w);
    session.brain = from;
    link.set_peer(Some(from));
    link.reset_silence();
    Ok(())
}

/// What came while the body held a world.
enum Resume {
    /// A brain resuming it.
    Resumed(u64),
    /// Another brain's hello, for a new world.
    Other(u64, Box<Hello>),
    /// A signal.
    Signal,
}

/// Waits, holding `session`'s world, for a brain: one that resumes it (the same hello, but for
/// `resume`), or one that starts anew. A resuming hello for another world is refused.
fn wait_for_resume(
    link: &mut Link,
    session: &Session,
    interrupt: &Interrupt,
) -> Result<Resume, RunError> {
    loop {
        let Some((from, hello)) = wait_for_hello(link, interrupt)? else {
            return Ok(Resume::Signal);
        };
        if !hello.resume {
            return Ok(Resume::Other(from, Box::new(hello)));
        }
        let held = Hello {
            resume: true,
            ..session.hello.clone()
        };
        if hello == held {
            return Ok(Resume::Resumed(from));
        }
        let why = format!(
            "the body holds the world of task {} (seed {}, pipeline {}); a brain resuming it must be started as that one was",
            session.hello.task, session.hello.seed, session.hello.pipeline
        );
        tracing::warn!("refused a brain's hello: {why}");
        let _ = link.send(Payload::Refused { to: from, why });
    }
}

/// Waits for a brain's hello (`None` after a signal); heartbeats and strays are skipped.
fn wait_for_hello(
    link: &mut Link,
    interrupt: &Interrupt,
) -> Result<Option<(u64, Hello)>, RunError> {
    loop {
        if interrupt.signal().is_some() {
            return Ok(None);
        }
        // Waiting for a brain, no brain's silence counts.
        link.reset_silence();
        match link.try_recv_for(Duration::from_millis(100)) {
            Ok(Some(Received::Control {
                from,
                payload: Payload::Hello(h),
            })) => return Ok(Some((from, h))),
            Ok(Some(Received::Garbage { key, why })) => {
                tracing::warn!("dropped a message on {key}: {why}");
            }
            Ok(_) => {}
            Err(e) => return Err(RunError::Setup(e.to_string())),
        }
    }
}

/// The world a hello asks for, with its task and the task made ready for the robot (for the
/// referee), or why the body refuses it.
fn open_session(
    data: &DataRoot,
    config: &Config,
    spec: &RobotSpec,
    brain: u64,
    hello: &Hello,
) -> Result<(Session, crate::task::TaskSpec, world::Prepared), String> {
    if hello.robot != spec.name {
        return Err(format!(
            "this body is {}, the brain was started for {}",
            spec.name, hello.robot
        ));
    }
    let n_in = BODY_SPEC.inputs.len();
    let n_out = BODY_SPEC.outputs.len();
    if hello.inputs.len() != n_in
        || hello.queued.len() != n_in
        || hello.outputs.len() != n_out
        || hello.wakes.len() != n_out
    {
        return Err(format!(
            "the hello binds {} inputs and {} outputs; the body node has {n_in} and {n_out}",
            hello.inputs.len(),
            hello.outputs.len()
        ));
    }
    let mut task = load_task(&data.tasks(), &hello.task).map_err(|e| e.to_string())?;
    let experiment = match (&mut task.experiment, &hello.session) {
        (Some(e), Some(s)) => {
            e.cues = s.cues.clone();
            let policy = [SessionPolicy::Learned, SessionPolicy::Random]
                .into_iter()
                .find(|p| p.name() == s.policy)
                .ok_or_else(|| format!("unknown policy '{}'", s.policy))?;
            Some((s.cues.clone(), policy))
        }
        (Some(e), None) => Some((e.cues.clone(), SessionPolicy::Learned)),
        (None, _) => None,
    };
    let fidelity = match &hello.fidelity {
        None => None,
        Some(f) => Some(
            [Fidelity::Actuator, Fidelity::FullDynamics]
                .into_iter()
                .find(|k| k.name() == f)
                .ok_or_else(|| format!("unknown fidelity '{f}'"))?,
        ),
    };
    let prepared =
        world::prepare(spec.clone(), &task, config, hello.seed).map_err(|e| e.to_string())?;
    let sim = world::build_sim(&prepared.spec, &task, config, hello.seed, fidelity);
    let loops = sim.schedule_loops(config);
    let link_loop = sim.link_loop();
    let schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let tick_us = schedule.tick_us();
    let hw = Arc::new(Mutex::new(SafetyLimits::new(sim)));
    let node = BodyNode::new(hw.clone(), link_loop);
    let verdicts = Verdicts::default();
    let world_nodes = hello
        .world_nodes
        .iter()
        .map(|w| {
            world_node(
                w,
                &task,
                &prepared.spec,
                &hw,
                hello.seed,
                &verdicts,
                &schedule,
            )
        })
        .collect::<Result<Vec<_>, _>>()?;
    let harness = Harness::new(Box::new(node), BODY_SPEC, schedule, &hello.queued)
        .with_bound(hello.outputs.iter().map(Option::is_some).collect());
    let faults_topic = BODY_SPEC
        .outputs
        .iter()
        .position(|p| p.name == "faults")
        .and_then(|i| hello.outputs[i].clone());
    let session = Session {
        brain,
        hello: hello.clone(),
        hw,
        harness,
        world_nodes,
        verdicts,
        experiment,
        inputs: hello.inputs.clone(),
        outputs: hello.outputs.clone(),
        wakes: hello.wakes.clone(),
        faults_topic,
        tick_us,
        served: Served::new(&task.name, hello.seed),
        welcome: None,
        started: false,
        drops: 0,
    };
    Ok((session, task, prepared))
}

/// The world node `w` a hello names, built on the world's simulation `hw`.
fn world_node(
    w: &crate::net::WorldNode,
    task: &TaskSpec,
    spec: &RobotSpec,
    hw: &Arc<Mutex<SafetyLimits<SimHardware>>>,
    seed: u64,
    verdicts: &Verdicts,
    schedule: &Schedule,
) -> Result<WorldNodeRun, String> {
    let (node, ports): (Box<dyn crate::runtime::Node>, _) = match w.kind.as_str() {
        "experimenter" => {
            let plan = task.experiment.clone().ok_or_else(|| {
                format!(
                    "node '{}': an experimenter needs a task with an [experiment], and '{}' has none",
                    w.name, task.name
                )
            })?;
            // The posture the robot rests in between trials, which the experimenter watches for.
            let ready = super::nodes::posture(spec, task, &plan.ready, "ready")?;
            let e = ExperimenterNode::new(hw.clone(), spec, plan, ready, seed, verdicts.clone())
                .map_err(|e| format!("node '{}': {e}", w.name))?;
            (Box::new(e), EXPERIMENTER_SPEC)
        }
        other => {
            return Err(format!(
                "node '{}' is of kind '{other}', which the body does not run (it runs: {})",
                w.name,
                brain::WORLD_KINDS.join(", ")
            ));
        }
    };
    if w.inputs.len() != ports.inputs.len()
        || w.queued.len() != ports.inputs.len()
        || w.outputs.len() != ports.outputs.len()
    {
        return Err(format!(
            "the hello binds {} inputs and {} outputs of node '{}'; a {} has {} and {}",
            w.inputs.len(),
            w.outputs.len(),
            w.name,
            ports.kind,
            ports.inputs.len(),
            ports.outputs.len()
        ));
    }
    Ok(WorldNodeRun {
        name: w.name.clone(),
        harness: Harness::new(node, ports, schedule.clone(), &w.queued)
            .with_bound(w.outputs.iter().map(Option::is_some).collect()),
        outputs_spec: ports.outputs,
        inputs_spec: ports.inputs,
        inputs: w.inputs.clone(),
        outputs: w.outputs.clone(),
    })
}

fn welcome(
    spec: &RobotSpec,
    config: &Config,
    s: &Session,
    was_held: Option<u64>,
) -> Result<Welcome, RunError> {
    let hw =
        s.hw.lock()
            .map_err(|_| RunError::Setup("the body's lock was poisoned".into()))?;
    let sim = hw.inner();
    Ok(Welcome {
        robot: spec.name.clone(),
        dofs: spec.dof_count(),
        fidelity: sim.fidelity().name().to_owned(),
        tick_us: config.schedule.dsp_period_us,
        loops: sim
            .schedule_loops(config)
            .into_iter()
            .map(|(k, p)| (k.name().to_owned(), p))
            .collect(),
        link_loop: sim.link_loop().name().to_owned(),
        was_held,
        resumes_at: None,
    })
}

/// Sends the body node's messages on their topics; how many were sent.
fn send_out(link: &Link, s: &Session, out: Vec<(String, Msg)>) -> Result<u32, NetError> {
    publish(link, BODY_SPEC.outputs, &s.outputs, out)
}

/// Sends a node's messages, by its output ports `ports`, on the topics bound to them;
/// how many were sent.
fn publish(
    link: &Link,
    ports: &[Port],
    topics: &[Option<String>],
    out: Vec<(String, Msg)>,
) -> Result<u32, NetError> {
    let mut sent = 0;
    for (port, msg) in out {
        let Some(i) = ports.iter().position(|p| p.name == port) else {
            continue;
        };
        if let Some(topic) = &topics[i] {
            link.publish(topic, &msg)?;
            sent += 1;
        }
    }
    Ok(sent)
}

/// Serves one brain's run (what was served goes into `s.served`); the time of a safe hold if
/// the brain fell silent.
fn run_session(
    link: &mut Link,
    s: &mut Session,
    referee: &mut Referee<'_>,
    interrupt: &Interrupt,
) -> Result<Option<u64>, RunError> {
    let net = |e: NetError| RunError::Setup(e.to_string());
    // Faults about what the body could not read, sent with its next answer.
    let mut dropped: Vec<FaultEvent> = Vec::new();
    loop {
        if let Some(sig) = interrupt.signal() {
            s.served.ended = "interrupted".into();
            // The brain is told why the body goes, rather than finding it silent.
            let _ = link.send(Payload::Refused {
                to: s.brain,
                why: format!(
                    "the body was stopped by {} (`robotd body` ended) and serves no more",
                    crate::runtime::signal::name(sig)
                ),
            });
            return Ok(None);
        }
        let got = match link.try_recv_for(Duration::from_millis(100)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(NetError::Silent { silent_ms, .. }) => {
                let t = hold(link, s, referee, silent_ms, interrupt);
                s.served.ended = "safe hold".into();
                return Ok(Some(t));
            }
            Err(e) => return Err(net(e)),
        };
        let now_us = s.harness.next_index().saturating_sub(1) * s.tick_us;
        match got {
            Received::Garbage { key, why } => {
                s.drops += 1;
                if s.drops <= 10 || s.drops.is_multiple_of(1000) {
                    tracing::warn!("dropped a message on {key} ({} so far): {why}", s.drops);
                }
                dropped.push(FaultEvent {
                    t_us: now_us,
                    fault: Fault::MessageDropped { key, reason: why },
                });
            }
            Received::Topic { from, topic, msg } => {
                if from != s.brain {
                    tracing::warn!(
                        "dropped a message on {topic} from a brain that does not command this body"
                    );
                    continue;
                }
                let fed = feed(s, &topic, msg);
                if let Err(why) = fed {
                    tracing::warn!("dropped a message on {topic}: {why}");
                    dropped.push(FaultEvent {
                        t_us: now_us,
                        fault: Fault::MessageDropped {
                            key: link.keys().topic(&topic),
                            reason: why,
                        },
                    });
                }
            }
            Received::Control { from, payload } if from != s.brain => {
                if let Payload::Hello(_) = payload {
                    tracing::warn!("refused a second brain: another brain commands this body");
                    let _ = link.send(Payload::Refused {
                        to: from,
                        why: "another brain commands this body".into(),
                    });
                }
            }
            Received::Control { payload, .. } => match payload {
                // The brain had not heard the welcome yet.
                Payload::Hello(_) if !s.started => {
                    if let Some(w) = &s.welcome {
                        link.send(Payload::Welcome(w.clone())).map_err(net)?;
                    }
                }
                Payload::Start => {
                    s.started = true;
                    let out = s.harness.start().map_err(|e| RunError::Setup(e.0))?;
                    let sent = send_out(link, s, out).map_err(net)?
                        + send_faults(link, s, &mut dropped).map_err(net)?;
                    link.send(Payload::Started { sent }).map_err(net)?;
                }
                Payload::Step { from_tick, ticks } => {
                    if from_tick != s.harness.next_index() || ticks == 0 {
                        return Err(RunError::Setup(format!(
                            "the brain asked for tick {from_tick}, the body's next is {}",
                            s.harness.next_index()
                        )));
                    }
                    let mut world = Vec::new();
                    let mut sent = Vec::new();
                    let mut last;
                    let mut k = 0;
                    loop {
                        let (tick, out) = s.harness.tick().map_err(|e| RunError::Setup(e.0))?;
                        last = tick.index;
                        k += 1;
                        let sample = match s.hw.lock() {
                            Ok(hw) => referee.observe(&tick, &*hw),
                            Err(_) => None,
                        };
                        if let Some(sample) = sample {
                            world.push((
                                tick.index,
                                serde_bytes::ByteBuf::from(crate::net::wire::encode(&sample)),
                            ));
                        }
                        let wakes = out.iter().any(|(port, _)| {
                            BODY_SPEC
                                .outputs
                                .iter()
                                .position(|p| p.name == port)
                                .is_some_and(|i| s.wakes[i])
                        });
                        let mut n = send_out(link, s, out).map_err(net)?;
                        if k == 1 {
                            n += send_faults(link, s, &mut dropped).map_err(net)?;
                        }
                        if n > 0 {
                            sent.push((tick.index, n));
                        }
                        if wakes || k >= ticks {
                            break;
                        }
                    }
                    s.served.ticks += k;
                    s.served.steps += 1;
                    link.send(Payload::Stepped(Stepped {
                        from_tick,
                        last_tick: last,
                        sent,
                        world,
                    }))
                    .map_err(net)?;
                }
                Payload::Run { node, call, tick } => {
                    let (sent, stop, failed) = run_world_node(link, s, &node, call, tick)?;
                    link.send(Payload::Ran { sent, stop, failed })
                        .map_err(net)?;
                }
                Payload::Stop => {
                    let out = s.harness.stop().map_err(|e| RunError::Setup(e.0))?;
                    let sent = send_out(link, s, out).map_err(net)?
                        + send_faults(link, s, &mut dropped).map_err(net)?;
                    link.send(Payload::Stopped { sent }).map_err(net)?;
                }
                Payload::Finish { faults } => {
                    let sessions = match &s.experiment {
                        Some((case, policy)) => vec![SessionTrials {
                            case: case.clone(),
                            policy: *policy,
                            verdicts: s.verdicts.lock().map(|v| v.clone()).unwrap_or_default(),
                        }],
                        None => Vec::new(),
                    };
                    let verdict = match s.hw.lock() {
                        Ok(hw) => referee.finish(&*hw, faults as usize, sessions),
                        Err(_) => world::WorldVerdict::lost("the body's lock was poisoned"),
                    };
                    s.served.success = Some(verdict.criteria.iter().all(|c| c.passed));
                    link.send(Payload::Verdict(serde_bytes::ByteBuf::from(
                        crate::net::wire::encode(&verdict),
                    )))
                    .map_err(net)?;
                    s.served.ended = "finished".into();
                    return Ok(None);
                }
                _ => {}
            },
        }
    }
}

/// Delivers a message of `topic` from the brain to every port of the body's node and the
/// world's nodes that reads it; an error if none does, or a reader takes another type.
fn feed(s: &mut Session, topic: &str, msg: Msg) -> Result<(), String> {
    let mut read = false;
    let reads = |bound: &[Option<String>]| {
        bound
            .iter()
            .enumerate()
            .filter(|(_, t)| t.as_deref() == Some(topic))
            .map(|(i, _)| i)
            .collect::<Vec<_>>()
    };
    for i in reads(&s.inputs) {
        s.harness.feed(BODY_SPEC.inputs[i].name, msg.clone())?;
        read = true;
    }
    for w in &mut s.world_nodes {
        for i in reads(&w.inputs) {
            w.harness.feed(w.inputs_spec[i].name, msg.clone())?;
            read = true;
        }
    }
    if read {
        Ok(())
    } else {
        Err(format!("topic '{topic}' is not one the body reads"))
    }
}

/// What a world node's call gave: messages sent, its request to end the run, its failure.
type Ran = (u32, Option<StopAsk>, Option<String>);

/// Makes `call` of the world node `name` at `tick` and sends what it published.
fn run_world_node(
    link: &Link,
    s: &mut Session,
    name: &str,
    call: NodeCall,
    tick: u64,
) -> Result<Ran, RunError> {
    let Some(w) = s.world_nodes.iter_mut().find(|w| w.name == name) else {
        let why = format!("the brain asked to run node '{name}', which is not one of this world's");
        return Ok((0, None, Some(why)));
    };
    let out = match call {
        NodeCall::Start => w.harness.start(),
        NodeCall::Process => w.harness.tick_at(tick).map(|(_, out)| out),
        NodeCall::Stop => w.harness.stop(),
    };
    let out = match out {
        Ok(out) => out,
        Err(e) => return Ok((0, None, Some(e.0))),
    };
    let sent = publish(link, w.outputs_spec, &w.outputs, out)
        .map_err(|e| RunError::Setup(e.to_string()))?;
    let stop = w.harness.take_stop_request().map(|r| StopAsk {
        why: r.why,
        complete: r.complete,
    });
    Ok((sent, stop, None))
}

/// Sends the faults of messages the body dropped; how many.
fn send_faults(link: &Link, s: &Session, dropped: &mut Vec<FaultEvent>) -> Result<u32, NetError> {
    let mut sent = 0;
    for f in dropped.drain(..) {
        if let Some(topic) = &s.faults_topic {
            link.publish(topic, &Msg::FaultEvent(f))?;
            sent += 1;
        }
    }
    Ok(sent)
}

/// The safe hold: every joint commanded to where it is, the fault said on the fault topic,
/// and the simulation run on in real time, held and refereed, for a second (or until a
/// signal), the fastest true joint speed then measured. The world's other nodes (the
/// experimenter) pause. Returns the simulated time of the hold.
fn hold(
    link: &mut Link,
    s: &mut Session,
    referee: &mut Referee<'_>,
    silent_ms: u64,
    interrupt: &Interrupt,
) -> u64 {
    let t_us = s.harness.next_index().saturating_sub(1) * s.tick_us;
    tracing::warn!(
        "safe hold at t = {:.2} s: the brain said nothing for {silent_ms} ms; every joint holds where it is",
        t_us as f64 * 1e-6
    );
    if let Ok(mut hw) = s.hw.lock() {
        let targets: Vec<Option<JointTarget>> = hw
            .sensors()
            .joints
            .iter()
            .map(|j| Some(JointTarget::Position(j.position)))
            .collect();
        if let Err(e) = hw.command(&targets) {
            tracing::error!("the safe hold's command was refused: {e}");
        }
    }
    let fault = Msg::FaultEvent(FaultEvent {
        t_us,
        fault: Fault::BrainSilent { silent_ms },
    });
    if let Some(topic) = &s.faults_topic {
        let _ = link.publish(topic, &fault);
    }
    // Held, the body goes on in real time: one second of it, then the speed is measured.
    let start = Instant::now();
    let second = (1_000_000 / s.tick_us.max(1)) as usize;
    for i in 0..second {
        if interrupt.signal().is_some() {
            break;
        }
        let due = start + Duration::from_micros(i as u64 * s.tick_us);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        if let Ok((tick, out)) = s.harness.tick() {
            // The referee scores the held world too (a run resumed is scored whole).
            if let Ok(hw) = s.hw.lock() {
                referee.observe(&tick, &*hw);
            }
            // Watchers see the held robot's states; nobody answers them.
            let _ = send_out(link, s, out);
        }
    }
    let speed = s.hw.lock().ok().and_then(|hw| {
        hw.true_velocities()
            .iter()
            .map(|v| v.abs())
            .reduce(f64::max)
    });
    s.served.held_speed_rad_s = speed;
    tracing::warn!(
        "safe hold: after 1 s the fastest joint moves at {:.4} rad/s",
        speed.unwrap_or(0.0)
    );
    t_us
}
