//! What brain and body say to each other on their control streams (`robotd/<robot>/ctl/*`).
//!
//! 1. The brain says [`Hello`]: the robot it expects, the task and seed whose world the body is
//!    to simulate. The body answers [`Welcome`] (its robot, its schedule, whether it had been
//!    in a safe hold) or [`Payload::Refused`] (another robot, a second brain, an unknown task).
//! 2. [`Payload::Start`]: the body's node starts (the joint states before the first tick).
//! 3. [`Payload::Step`] after the brain's commands of the tick: the body steps from that tick
//!    for at most `ticks` ticks, stopping after the first tick in which it published a message
//!    that wakes a node of the brain (one on a topic an on-input node reads), and answers
//!    [`Stepped`] after its messages of all those ticks. The brain asks for more than one tick only
//!    when the rest of its graph will not run in them unless the body publishes (the
//!    executor's lookahead), so the split run computes what one process computes.
//!    A node of the world beside the body (CRR's experimenter, [`WorldNode`]) runs in the body's
//!    process when the brain's executor would run it: [`Payload::Run`], answered [`Payload::Ran`].
//! 4. [`Payload::Stop`] and [`Payload::Finish`]: the body's node stops; the world's verdict.
//!
//! The world's own reports (the scorer's samples, the verdict) travel as opaque CBOR, written
//! and read by whoever scores the run (`run::world`): the protocol does not know them.

use serde::{Deserialize, Serialize};

use super::wire::WireMsg;

/// One message on a control stream or a topic, with its sender.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    /// The sender's id (random per process): the body obeys one brain at a time.
    pub from: u64,
    /// What it says.
    pub payload: Payload,
}

/// The brain's greeting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    /// The robot the brain was started for.
    pub robot: String,
    /// The task whose world the body simulates (its scene and its start pose).
    pub task: String,
    /// The seed of the world's random draws.
    pub seed: u64,
    /// A fidelity the brain asked for (`--fidelity`), else the body's config's.
    pub fidelity: Option<String>,
    /// The brain's pipeline.
    pub pipeline: String,
    /// The topic bound to each of the body node's input ports (`None`: unbound), whether each
    /// is a command topic (queued), and the topic of each output port.
    pub inputs: Vec<Option<String>>,
    pub queued: Vec<bool>,
    pub outputs: Vec<Option<String>>,
    /// Whether a message on each output port wakes a node of the brain (an on-input reader):
    /// a stretch of ticks ends after the first tick with such a message.
    pub wakes: Vec<bool>,
    /// The nodes of the world beside the body that the body's process runs (CRR's
    /// experimenter, which needs the simulation), with their ports' topics.
    #[serde(default)]
    pub world_nodes: Vec<WorldNode>,
    /// The experiment's session, for a task with an experimenter: its cue order and policy.
    #[serde(default)]
    pub session: Option<SessionHello>,
    /// Take over the world the body holds (after a safe hold) at its time, instead of a new
    /// one: the body must be holding a world of this task and seed.
    #[serde(default)]
    pub resume: bool,
}

/// A node of the world beside the body, which the body's process runs when the brain asks
/// ([`Payload::Run`]), as the brain's graph binds it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldNode {
    /// Its name in the graph, and its kind (`experimenter`).
    pub name: String,
    pub kind: String,
    /// The topic of each input port, whether each is a command topic, the topic of each
    /// output port (`None`: unbound).
    pub inputs: Vec<Option<String>>,
    pub queued: Vec<bool>,
    pub outputs: Vec<Option<String>>,
}

/// An experiment's session as the brain runs it (its cue order; the policy deciding, for the
/// referee's policy criteria).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionHello {
    pub cues: String,
    pub policy: String,
}

/// Which of a node's calls the brain asks the body to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NodeCall {
    Start,
    Process,
    Stop,
}

/// A node's request to end the run, carried back to the brain's executor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StopAsk {
    /// Why.
    pub why: String,
    /// Because the run's work is complete, not because it cannot go on.
    pub complete: bool,
}

/// The body's answer to a hello it accepts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    /// The robot the body is.
    pub robot: String,
    /// Its degrees of freedom.
    pub dofs: usize,
    /// The fidelity it simulates at.
    pub fidelity: String,
    /// The schedule's tick (us) and its loops as (name, period in us).
    pub tick_us: u64,
    pub loops: Vec<(String, u64)>,
    /// The loop of the body's command link.
    pub link_loop: String,
    /// Whether the body had gone to a safe hold because its last brain fell silent, and when
    /// (simulated time, us).
    pub was_held: Option<u64>,
    /// For a hello that resumes: the tick at which the brain's run takes over the held world.
    #[serde(default)]
    pub resumes_at: Option<u64>,
}

/// The body's answer to a step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stepped {
    /// The first and the last tick stepped.
    pub from_tick: u64,
    pub last_tick: u64,
    /// The messages the body sent on topics before this reply, in order: how many belong to
    /// each tick that had any, as (tick, count).
    pub sent: Vec<(u64, u32)>,
    /// The world's reports for the ticks stepped (opaque), as (tick, bytes).
    pub world: Vec<(u64, serde_bytes::ByteBuf)>,
}

/// Everything said on the network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Payload {
    /// Brain to body: the greeting.
    Hello(Hello),
    /// Body to brain: accepted.
    Welcome(Welcome),
    /// Body to a brain (`to`): not accepted, and why.
    Refused { to: u64, why: String },
    /// Brain to body: start the body's node.
    Start,
    /// Body to brain: started (its messages were sent first).
    Started { sent: u32 },
    /// Brain to body: step from `from_tick` for at most `ticks` ticks.
    Step { from_tick: u64, ticks: u64 },
    /// Body to brain: stepped.
    Stepped(Stepped),
    /// Brain to body: make `call` of the world node `node` at tick `tick` (what the brain
    /// published for it was sent first).
    Run {
        node: String,
        call: NodeCall,
        tick: u64,
    },
    /// Body to brain: ran (its messages were sent first), with the node's request to end the
    /// run if it made one, or the node's failure.
    Ran {
        sent: u32,
        stop: Option<StopAsk>,
        #[serde(default)]
        failed: Option<String>,
    },
    /// Brain to body: stop the body's node at the last tick.
    Stop,
    /// Body to brain: stopped (its last messages were sent first).
    Stopped { sent: u32 },
    /// Brain to body: the run is over; `faults` fault events were counted.
    Finish { faults: u64 },
    /// Body to brain: the world's verdict (opaque).
    Verdict(serde_bytes::ByteBuf),
    /// Either side: still here (every link cycle of wall time).
    Alive,
    /// Either side, on a topic's key: a message of that topic.
    Topic(WireMsg),
}

impl Payload {
    /// What it is, in words (for messages about a payload out of place).
    pub fn name(&self) -> &'static str {
        match self {
            Payload::Hello(_) => "hello",
            Payload::Welcome(_) => "welcome",
            Payload::Refused { .. } => "refusal",
            Payload::Start => "start",
            Payload::Started { .. } => "started",
            Payload::Step { .. } => "step",
            Payload::Stepped(_) => "stepped",
            Payload::Run { .. } => "run",
            Payload::Ran { .. } => "ran",
            Payload::Stop => "stop",
            Payload::Stopped { .. } => "stopped",
            Payload::Finish { .. } => "finish",
            Payload::Verdict(_) => "verdict",
            Payload::Alive => "heartbeat",
            Payload::Topic(_) => "topic message",
        }
    }
}
