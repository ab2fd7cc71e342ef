//! `robotd body`: the body's process. It listens for a brain, builds the world the brain's
//! hello names (the task's scene and start pose, drawn from the seed: the simulator's stand-in
//! for the room the robot is in), and runs the body's node on it tick by tick as the brain
//! asks, refereeing the run on the simulator's truth. It obeys one brain at a time.
//!
//! If the brain falls silent for longer than `[network] silence_cycles`, the body commands
//! every joint to hold where it is, says so on its fault topic, and keeps the simulation
//! running in real time, held, until a brain greets it again (and is told of the hold).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;

use super::world::{self, Referee};
use super::{RunError, brain};
use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::{Hardware, JointTarget, SafetyLimits, SimHardware, SimTruth};
use crate::msg::{Fault, FaultEvent, Msg};
use crate::net::keys::Side;
use crate::net::{Endpoint, Hello, Link, LinkAuth, NetError, Payload, Received, Stepped, Welcome};
use crate::paths::DataRoot;
use crate::robot::{Fidelity, RobotSpec, load_robot};
use crate::runtime::signal::Interrupt;
use crate::runtime::{BODY_SPEC, BodyNode, Harness};
use crate::task::load_task;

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

/// Why the body stopped serving.
#[derive(Debug)]
pub enum ServeEnd {
    /// `--once` and one run served.
    Once,
    /// A signal.
    Signal(i32),
}

/// The world of one brain's run.
struct Session {
    brain: u64,
    hw: Arc<Mutex<SafetyLimits<SimHardware>>>,
    harness: Harness,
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
    let mut held_since: Option<u64> = None;
    loop {
        let Some((from, hello)) = wait_for_hello(&mut link, &opts.interrupt)? else {
            return Ok(ServeEnd::Signal(opts.interrupt.signal().unwrap_or(2)));
        };
        let (mut session, task, prepared) = match open_session(data, config, &spec, from, &hello) {
            Ok(s) => s,
            Err(why) => {
                tracing::warn!("refused a brain's hello: {why}");
                let _ = link.send(Payload::Refused { to: from, why });
                continue;
            }
        };
        let welcome = welcome(&spec, config, &session, held_since.take())?;
        link.send(Payload::Welcome(welcome.clone()))
            .map_err(|e| RunError::Setup(e.to_string()))?;
        session.welcome = Some(welcome);
        tracing::info!(
            "a brain greeted the body: task {}, seed {}",
            hello.task,
            hello.seed
        );
        link.set_peer(Some(from));
        link.reset_silence();
        let mut referee = Referee::new(&task, &prepared.spec, &prepared.script, config);
        let (served, held) = run_session(&mut link, session, &mut referee, &opts.interrupt)?;
        link.set_peer(None);
        if let Some(t) = held {
            held_since = Some(t);
        }
        on_served(&served);
        if let Some(sig) = opts.interrupt.signal() {
            return Ok(ServeEnd::Signal(sig));
        }
        if opts.once {
            return Ok(ServeEnd::Once);
        }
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
    let task = load_task(&data.tasks(), &hello.task).map_err(|e| e.to_string())?;
    if task.experiment.is_some() {
        return Err(format!(
            "task '{}' has an experimenter, which the body does not run over the network",
            task.name
        ));
    }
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
    let harness = Harness::new(Box::new(node), BODY_SPEC, schedule, &hello.queued)
        .with_bound(hello.outputs.iter().map(Option::is_some).collect());
    let faults_topic = BODY_SPEC
        .outputs
        .iter()
        .position(|p| p.name == "faults")
        .and_then(|i| hello.outputs[i].clone());
    let session = Session {
        brain,
        hw,
        harness,
        inputs: hello.inputs.clone(),
        outputs: hello.outputs.clone(),
        wakes: hello.wakes.clone(),
        faults_topic,
        tick_us,
        served: Served {
            task: task.name.clone(),
            seed: hello.seed,
            ticks: 0,
            steps: 0,
            ended: String::new(),
            held_speed_rad_s: None,
            success: None,
        },
        welcome: None,
        started: false,
        drops: 0,
    };
    Ok((session, task, prepared))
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
    })
}

/// Sends the node's messages on their topics; how many were sent.
fn send_out(link: &Link, s: &Session, out: Vec<(String, Msg)>) -> Result<u32, NetError> {
    let mut sent = 0;
    for (port, msg) in out {
        let Some(i) = BODY_SPEC.outputs.iter().position(|p| p.name == port) else {
            continue;
        };
        if let Some(topic) = &s.outputs[i] {
            link.publish(topic, &msg)?;
            sent += 1;
        }
    }
    Ok(sent)
}

/// Serves one brain's run; what was served, and the time of a safe hold if the brain fell
/// silent.
fn run_session(
    link: &mut Link,
    mut s: Session,
    referee: &mut Referee<'_>,
    interrupt: &Interrupt,
) -> Result<(Served, Option<u64>), RunError> {
    let net = |e: NetError| RunError::Setup(e.to_string());
    // Faults about what the body could not read, sent with its next answer.
    let mut dropped: Vec<FaultEvent> = Vec::new();
    loop {
        if interrupt.signal().is_some() {
            s.served.ended = "interrupted".into();
            return Ok((s.served, None));
        }
        let got = match link.try_recv_for(Duration::from_millis(100)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(NetError::Silent { silent_ms, .. }) => {
                let t = hold(link, &mut s, silent_ms, interrupt);
                s.served.ended = "safe hold".into();
                return Ok((s.served, Some(t)));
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
                let port = s
                    .inputs
                    .iter()
                    .position(|t| t.as_deref() == Some(topic.as_str()))
                    .map(|i| BODY_SPEC.inputs[i].name);
                let fed = match port {
                    Some(p) => s.harness.feed(p, msg),
                    None => Err(format!("topic '{topic}' is not one the body reads")),
                };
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
                    let sent = send_out(link, &s, out).map_err(net)?
                        + send_faults(link, &s, &mut dropped).map_err(net)?;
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
                        let mut n = send_out(link, &s, out).map_err(net)?;
                        if k == 1 {
                            n += send_faults(link, &s, &mut dropped).map_err(net)?;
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
                Payload::Stop => {
                    let out = s.harness.stop().map_err(|e| RunError::Setup(e.0))?;
                    let sent = send_out(link, &s, out).map_err(net)?
                        + send_faults(link, &s, &mut dropped).map_err(net)?;
                    link.send(Payload::Stopped { sent }).map_err(net)?;
                }
                Payload::Finish { faults } => {
                    let verdict = match s.hw.lock() {
                        Ok(hw) => referee.finish(&*hw, faults as usize, Vec::new()),
                        Err(_) => world::WorldVerdict::lost("the body's lock was poisoned"),
                    };
                    s.served.success = Some(verdict.criteria.iter().all(|c| c.passed));
                    link.send(Payload::Verdict(serde_bytes::ByteBuf::from(
                        crate::net::wire::encode(&verdict),
                    )))
                    .map_err(net)?;
                    s.served.ended = "finished".into();
                    return Ok((s.served, None));
                }
                _ => {}
            },
        }
    }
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
/// and the simulation run on in real time, held, for a second (or until a signal), the
/// fastest true joint speed then measured. Returns the simulated time of the hold.
fn hold(link: &mut Link, s: &mut Session, silent_ms: u64, interrupt: &Interrupt) -> u64 {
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
        if let Ok((_, out)) = s.harness.tick() {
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
