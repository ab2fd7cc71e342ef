//! The brain's side of a run whose body is another process (`robotd run --body`): the
//! greeting, the checks of the body's answer against what the brain expects, the referee's
//! samples as they arrive, and the verdict at the end.

use std::time::Duration;

use super::RunError;
use super::world::{StateSample, WorldVerdict};
use crate::clock::LoopKind;
use crate::config::Config;
use crate::net::keys::Side;
use crate::net::{Hello, Keys, Link, Payload, Received, Welcome};
use crate::robot::{Fidelity, LinkSpec, RobotSpec};
use crate::runtime::{Graph, NodeDef, SharedLink, Stop, TopicKind, WorldReports};
use crate::task::TaskSpec;

/// The link to the body as the report gives it: how many round trips the run took and how
/// long they were (wall time, from the step request to the body's answer: the network both
/// ways and the body stepping its stretch of ticks).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct NetworkSummary {
    /// The body's endpoint.
    pub body: String,
    /// Step requests answered, and the ticks they covered.
    pub round_trips: u64,
    pub ticks: u64,
    /// Round trip (ms): median, 99th percentile, largest.
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl NetworkSummary {
    /// The summary of `trips` to `body`.
    pub fn of(body: &crate::net::Endpoint, trips: &crate::runtime::RoundTrips) -> Self {
        let mut s = trips.step_us.clone();
        s.sort_unstable();
        let pct = |p: f64| {
            if s.is_empty() {
                0.0
            } else {
                f64::from(s[((s.len() - 1) as f64 * p).round() as usize]) / 1e3
            }
        };
        Self {
            body: body.to_string(),
            round_trips: s.len() as u64,
            ticks: trips.ticks,
            p50_ms: pct(0.5),
            p99_ms: pct(0.99),
            max_ms: s.last().map_or(0.0, |&m| f64::from(m) / 1e3),
        }
    }
}

/// A body reached and greeted.
pub struct Connected {
    /// The link to it.
    pub link: SharedLink,
    /// Where its referee's samples arrive.
    pub reports: WorldReports,
    /// What it simulates at.
    pub fidelity: Fidelity,
    /// Its schedule's loops, and the loop of its command link.
    pub loops: Vec<(LoopKind, u64)>,
    pub link_loop: LoopKind,
    /// The tick at which the run takes over the world the body held, if it resumes one.
    pub resumes_at: Option<u64>,
}

/// The wall time of one cycle of `spec`'s command link (us): the heartbeat's period, and the
/// unit of `[network] silence_cycles`.
pub fn link_cycle_us(spec: &RobotSpec, config: &Config) -> u64 {
    match spec.link {
        LinkSpec::Can { .. } => config.schedule.can_cycle_us,
        LinkSpec::Controller => config.schedule.controller_period_us,
    }
}

/// The link of `side` for `spec` over `session`, with the heartbeat and bound of `config`.
pub fn link(
    session: zenoh::Session,
    spec: &RobotSpec,
    config: &Config,
    side: Side,
) -> Result<Link, RunError> {
    let cycle = Duration::from_micros(link_cycle_us(spec, config));
    Link::new(
        session,
        Keys::new(&spec.name),
        side,
        cycle,
        cycle * config.network.silence_cycles,
    )
    .map_err(|e| RunError::Setup(e.to_string()))
}

/// The topics bound to the body node `def`'s ports: each input's (with whether it is a command
/// topic, which the body queues), each output's.
pub fn body_topics(graph: &Graph, def: &NodeDef) -> (Vec<Option<String>>, Vec<Option<String>>) {
    let name = |t: &Option<usize>| t.map(|t| graph.topics[t].name.clone());
    (
        def.inputs.iter().map(name).collect(),
        def.outputs.iter().map(name).collect(),
    )
}

/// The kinds of node that are part of the simulated world, not of the brain: with a remote
/// body, the body's process runs them beside the body ([`crate::net::WorldNode`]).
pub const WORLD_KINDS: &[&str] = &["experimenter"];

/// The topics bound to `def`'s inputs with whether each is a command topic (queued), and its
/// outputs' topics.
type Bound = (Vec<Option<String>>, Vec<bool>, Vec<Option<String>>);

fn bound(graph: &Graph, def: &NodeDef) -> Bound {
    let (inputs, outputs) = body_topics(graph, def);
    let queued = def
        .inputs
        .iter()
        .map(|t| t.is_some_and(|t| graph.topics[t].kind == TopicKind::Command))
        .collect();
    (inputs, queued, outputs)
}

/// What a brain running `graph` says to greet a body for `task` (its world drawn from
/// `seed`, simulated at `fidelity` or the body's own, an experiment's `session`): the topics of
/// the body node's ports, which of its outputs wake the brain, and the world's other nodes.
pub fn hello(
    graph: &Graph,
    robot: &str,
    task: &str,
    seed: u64,
    fidelity: Option<Fidelity>,
    session: Option<crate::net::SessionHello>,
) -> Result<Hello, RunError> {
    let def = graph
        .nodes
        .iter()
        .find(|d| d.spec.kind == "body")
        .ok_or_else(|| {
            RunError::Setup(format!(
                "--body: pipeline '{}' has no body node to run remotely",
                graph.name
            ))
        })?;
    let (inputs, queued, outputs) = bound(graph, def);
    // A message on an output wakes the brain if an on-input node reads its topic.
    let wakes =
        def.outputs
            .iter()
            .map(|t| {
                t.is_some_and(|t| {
                    graph.nodes.iter().any(|n| {
                        n.rate == crate::runtime::Rate::OnInput && n.inputs.contains(&Some(t))
                    })
                })
            })
            .collect();
    let world_nodes = graph
        .nodes
        .iter()
        .filter(|d| WORLD_KINDS.contains(&d.spec.kind))
        .map(|d| {
            let (inputs, queued, outputs) = bound(graph, d);
            crate::net::WorldNode {
                name: d.name.clone(),
                kind: d.spec.kind.to_owned(),
                inputs,
                queued,
                outputs,
            }
        })
        .collect();
    Ok(Hello {
        wakes,
        robot: robot.to_owned(),
        task: task.to_owned(),
        seed,
        fidelity: fidelity.map(|f| f.name().to_owned()),
        pipeline: graph.name.clone(),
        inputs,
        queued,
        outputs,
        world_nodes,
        session,
        resume: false,
    })
}

/// Reaches the body at `remote`, greets it for `task` and checks its welcome.
pub fn connect(
    remote: &super::RemoteBody,
    config: &Config,
    spec: &RobotSpec,
    task: &TaskSpec,
    opts: &super::RunOptions,
    graph: &Graph,
    session: Option<crate::net::SessionHello>,
) -> Result<Connected, RunError> {
    let setup = |e: crate::net::NetError| RunError::Setup(e.to_string());
    let timeout_ms = (config.network.connect_timeout_s * 1e3) as u64;
    let mut hello = hello(
        graph,
        &spec.name,
        &task.name,
        opts.seed,
        opts.fidelity,
        session,
    )?;
    hello.resume = remote.resume;
    let session =
        crate::net::session::open_brain(&remote.endpoint, remote.auth.as_ref(), timeout_ms)
            .map_err(setup)?;
    let mut link = link(session, spec, config, Side::Brain)?;
    // The hello is said again until it is answered: the body may not know of this brain's
    // subscription yet, and it may take a while to build the world (its heartbeat says it is
    // there, but only its answer counts).
    let deadline = std::time::Instant::now() + Duration::from_millis(timeout_ms.max(1));
    let mut said: Option<std::time::Instant> = None;
    let welcome = loop {
        let now = std::time::Instant::now();
        if now >= deadline {
            return Err(RunError::Setup(format!(
                "--body {}: no body of {} answered within {:.1} s ([network] connect_timeout_s); is the body there `robotd body --robot {}`?",
                remote.endpoint, spec.name, config.network.connect_timeout_s, spec.name
            )));
        }
        if said.is_none_or(|t| now.duration_since(t) >= Duration::from_millis(250)) {
            link.send(Payload::Hello(hello.clone())).map_err(setup)?;
            said = Some(now);
        }
        link.reset_silence();
        match link
            .try_recv_for(Duration::from_millis(50))
            .map_err(setup)?
        {
            Some(Received::Control {
                from,
                payload: Payload::Welcome(w),
            }) => {
                link.set_peer(Some(from));
                link.reset_silence();
                break w;
            }
            Some(Received::Control {
                payload: Payload::Refused { to, why },
                ..
            }) if to == link.id() => {
                return Err(RunError::Setup(format!(
                    "--body {}: the body refused: {why}",
                    remote.endpoint
                )));
            }
            _ => {}
        }
    };
    let (fidelity, loops, link_loop) = check_welcome(&welcome, spec, config)?;
    if let Some(t_us) = welcome.was_held {
        tracing::warn!(
            "the body had gone to a safe hold at t = {:.2} s, its last brain having fallen silent; it now follows this one",
            t_us as f64 * 1e-6
        );
    }
    if hello.resume && welcome.resumes_at.is_none() {
        return Err(RunError::Setup(format!(
            "--body {} --resume: the body welcomed a new world instead of resuming one",
            remote.endpoint
        )));
    }
    if let Some(k) = welcome.resumes_at {
        tracing::warn!(
            "resuming the body's held world at t = {:.2} s (this brain starts with no memory of the run so far)",
            (k * config.schedule.dsp_period_us) as f64 * 1e-6
        );
    }
    Ok(Connected {
        link: std::sync::Arc::new(std::sync::Mutex::new(link)),
        reports: WorldReports::default(),
        fidelity,
        loops,
        link_loop,
        resumes_at: welcome.resumes_at,
    })
}

/// The body's fidelity, its schedule's loops and its command link's loop.
type BodySchedule = (Fidelity, Vec<(LoopKind, u64)>, LoopKind);

/// The welcome's fidelity and schedule, if they are what the brain can run with.
fn check_welcome(w: &Welcome, spec: &RobotSpec, config: &Config) -> Result<BodySchedule, RunError> {
    let bad = |m: String| RunError::Setup(format!("--body: {m}"));
    if w.robot != spec.name || w.dofs != spec.dof_count() {
        return Err(bad(format!(
            "the body is {} with {} joints, the brain was started for {} with {}",
            w.robot,
            w.dofs,
            spec.name,
            spec.dof_count()
        )));
    }
    let (loops, link_loop) = schedule_loops(config, w.tick_us, &w.loops, &w.link_loop)
        .map_err(|m| bad(format!("the body {m}")))?;
    // The brain's nodes run at its own [schedule]'s rates: a body on another would silently
    // run the brain at the body's.
    let s = &config.schedule;
    for (kind, period) in &loops {
        let own = match kind {
            LoopKind::Dsp => s.dsp_period_us,
            LoopKind::CanCycle => s.can_cycle_us,
            LoopKind::Controller => s.controller_period_us,
            LoopKind::Servo => s.servo_period_us,
            LoopKind::Camera => s.camera_period_us,
            // The physics step is the body's simulation's own.
            LoopKind::Physics => *period,
        };
        if own != *period {
            return Err(bad(format!(
                "the body runs its {} loop every {period} us, this brain's [schedule] every \
                 {own} us: give both the same [schedule] (the same --config and --set \
                 schedule.* on `robotd body` and `robotd run`)",
                kind.name()
            )));
        }
    }
    let fidelity = [Fidelity::Actuator, Fidelity::FullDynamics]
        .into_iter()
        .find(|f| f.name() == w.fidelity)
        .ok_or_else(|| {
            bad(format!(
                "the body simulates at an unknown fidelity '{}'",
                w.fidelity
            ))
        })?;
    Ok((fidelity, loops, link_loop))
}

/// The loops of a schedule named by another process or a recording, as (name, period in us),
/// ticking every `tick_us`, and its command link's loop `link`, if this robotd can run them
/// with `config`: the same tick, known loops, periods that are multiples of the tick. An error
/// says which, to follow "the body" or "the recording".
pub(crate) fn schedule_loops(
    config: &Config,
    tick_us: u64,
    named: &[(String, u64)],
    link: &str,
) -> Result<(Vec<(LoopKind, u64)>, LoopKind), String> {
    let tick = config.schedule.dsp_period_us;
    if tick_us != tick {
        return Err(format!(
            "ticks every {tick_us} us, the brain every {tick} us: give both the same [schedule]"
        ));
    }
    let kind = |name: &str| {
        LoopKind::named(name)
            .ok_or_else(|| format!("names a loop '{name}' this robotd does not know"))
    };
    if named.is_empty() {
        return Err("names no loops: a schedule has at least the body's".into());
    }
    let mut loops = Vec::new();
    for (name, p) in named {
        if *p < tick || p % tick != 0 {
            return Err(format!(
                "has a loop '{name}' with a period of {p} us, not a multiple of the {tick} us tick"
            ));
        }
        loops.push((kind(name)?, *p));
    }
    Ok((loops, kind(link)?))
}

/// The referee's state sample for tick `index`, if the body sent one.
pub fn sample_at(reports: &WorldReports, index: u64) -> Option<StateSample> {
    let mut r = reports.lock().ok()?;
    while r.front().is_some_and(|(k, _)| *k < index) {
        r.pop_front();
    }
    if r.front().is_some_and(|(k, _)| *k == index) {
        let (_, bytes) = r.pop_front()?;
        return crate::net::wire::decode(&bytes).ok();
    }
    None
}

/// Asks the body for the referee's verdict, `faults` fault events having been counted. A body
/// that is gone leaves a verdict that says so, and the run's stop names it.
pub fn finish(
    link: &SharedLink,
    faults: usize,
    stopped: Stop,
) -> Result<(WorldVerdict, Stop), RunError> {
    let lost = |why: String, stopped: Stop| {
        let stopped = if stopped.is_finished() {
            Stop::NodeFailed {
                node: "body".into(),
                error: why.clone(),
            }
        } else {
            stopped
        };
        Ok((WorldVerdict::lost(&why), stopped))
    };
    let Ok(mut link) = link.lock() else {
        return lost("the link's lock was poisoned by a panic".into(), stopped);
    };
    if let Err(e) = link.send(Payload::Finish {
        faults: faults as u64,
    }) {
        return lost(e.to_string(), stopped);
    }
    loop {
        match link.recv() {
            Ok(Received::Control {
                payload: Payload::Verdict(bytes),
                ..
            }) => {
                return match crate::net::wire::decode::<WorldVerdict>(&bytes) {
                    Ok(v) => Ok((v, stopped)),
                    Err(e) => lost(format!("the body's verdict cannot be read: {e}"), stopped),
                };
            }
            Ok(_) => {}
            Err(e) => return lost(e.to_string(), stopped),
        }
    }
}
