//! A node: one part of a pipeline with a lifecycle (constructed by its factory, then `start`,
//! `process` at its rate, `stop`), in the style of copper-rs tasks. It reads its input ports and
//! publishes on its output ports through [`Io`]; which topics the ports are bound to is the
//! pipeline file's business, not the node's.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::clock::{LoopKind, SimTime, Tick};
use crate::msg::{Message, Msg, MsgType};

/// When a node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rate {
    /// At every tick of one of the schedule's loops.
    Loop(LoopKind),
    /// At the body's command loop: the CAN cycle on Mybot-KSR, the controller on the TX-40.
    Link,
    /// When any of its inputs has a new message.
    OnInput,
}

impl Rate {
    /// The names a pipeline file may give.
    pub const NAMES: &'static str = "dsp (0.5 ms), can-cycle (10 ms), controller (4 ms), servo (15 ms), camera (33 ms), \
         physics, link (the body's command loop) or on-input";

    /// The name in pipeline files.
    pub fn name(self) -> &'static str {
        match self {
            Rate::Loop(k) => k.name(),
            Rate::Link => "link",
            Rate::OnInput => "on-input",
        }
    }
}

impl std::str::FromStr for Rate {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "link" => Ok(Rate::Link),
            "on-input" => Ok(Rate::OnInput),
            _ => LoopKind::named(s)
                .map(Rate::Loop)
                .ok_or_else(|| format!("unknown rate '{s}'; a rate is {}", Rate::NAMES)),
        }
    }
}

/// A port of a node kind: its name and the type of message it carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Port {
    /// The name pipeline files bind.
    pub name: &'static str,
    /// The message type.
    pub ty: MsgType,
}

impl Port {
    /// A port.
    pub const fn new(name: &'static str, ty: MsgType) -> Self {
        Self { name, ty }
    }
}

/// What a kind of node is: its ports, in the order [`Io`] indexes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct NodeSpec {
    /// The kind's name in pipeline files.
    pub kind: &'static str,
    /// One line on what it does, in the papers' words.
    pub about: &'static str,
    /// Inputs.
    pub inputs: &'static [Port],
    /// Outputs.
    pub outputs: &'static [Port],
}

/// A node failed; the run stops and reports it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NodeError(pub String);

impl From<String> for NodeError {
    fn from(s: String) -> Self {
        NodeError(s)
    }
}

/// A part of a pipeline.
pub trait Node: Send {
    /// Called once before the first tick.
    fn start(&mut self, _io: &mut Io<'_>) -> Result<(), NodeError> {
        Ok(())
    }
    /// Called at the node's rate.
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError>;
    /// Called once after the last tick, also when the run was interrupted.
    fn stop(&mut self, _io: &mut Io<'_>) -> Result<(), NodeError> {
        Ok(())
    }
    /// Whether the node uses [`Io::quiet_ticks`] (the executor computes it only for those that
    /// do).
    fn wants_lookahead(&self) -> bool {
        false
    }
}

/// What one input port holds: the newest message, and for a command topic the queue of those
/// not taken yet.
#[derive(Debug, Default, Clone)]
pub struct Inbox {
    pub(crate) latest: Option<Arc<Msg>>,
    pub(crate) queue: VecDeque<Arc<Msg>>,
    pub(crate) fresh: bool,
    pub(crate) queued: bool,
}

impl Inbox {
    /// An inbox for an input bound to a topic (`queued`: a command topic).
    pub(crate) fn bound(queued: bool) -> Self {
        Self {
            queued,
            ..Self::default()
        }
    }

    pub(crate) fn deliver(&mut self, m: Arc<Msg>) {
        if self.queued {
            self.queue.push_back(m.clone());
        }
        self.latest = Some(m);
        self.fresh = true;
    }
}

/// A node's view of its ports during one call.
pub struct Io<'a> {
    tick: Tick,
    inputs: &'a mut [Inbox],
    outputs_bound: &'a [bool],
    out: &'a mut Vec<(usize, Msg)>,
    stop: &'a mut Option<StopRequest>,
    quiet: u64,
}

impl<'a> Io<'a> {
    /// A view over `inputs` at `tick`; published messages go to `out`.
    pub fn new(
        tick: Tick,
        inputs: &'a mut [Inbox],
        outputs_bound: &'a [bool],
        out: &'a mut Vec<(usize, Msg)>,
        stop: &'a mut Option<StopRequest>,
    ) -> Self {
        Self {
            tick,
            inputs,
            outputs_bound,
            out,
            stop,
            quiet: 1,
        }
    }

    /// The view, told that the rest of the graph stays quiet for `ticks` ticks.
    pub fn with_quiet_ticks(mut self, ticks: u64) -> Self {
        self.quiet = ticks.max(1);
        self
    }

    /// The executor's lookahead, for a node that [`Node::wants_lookahead`]: how many ticks from
    /// this one on (this one included) no other node of the graph will run unless this node
    /// publishes something. At least 1; 1 when another node runs in this tick, or when the
    /// executor does not look ahead (real time).
    pub fn quiet_ticks(&self) -> u64 {
        self.quiet
    }

    /// The tick being run.
    pub fn tick(&self) -> &Tick {
        &self.tick
    }

    /// Simulated time now.
    pub fn now(&self) -> SimTime {
        self.tick.now
    }

    /// The newest message on input `port`, if any has arrived and it is an `M`.
    pub fn latest<M: Message>(&self, port: usize) -> Option<&M> {
        self.inputs.get(port)?.latest.as_deref().and_then(M::of)
    }

    /// Whether input `port` has a message the node has not been called with yet.
    pub fn fresh(&self, port: usize) -> bool {
        self.inputs.get(port).is_some_and(|i| i.fresh)
    }

    /// Takes the oldest queued message of input `port` (a command topic), if it is an `M`.
    pub fn pop<M: Message + Clone>(&mut self, port: usize) -> Option<M> {
        let inbox = self.inputs.get_mut(port)?;
        loop {
            let m = inbox.queue.pop_front()?;
            if let Some(m) = M::of(&m) {
                return Some(m.clone());
            }
        }
    }

    /// What input `port` brought since the node's last call, to pass on unread (a proxy of a
    /// node that runs elsewhere): every queued message of a command topic, or the newest of a
    /// sensor topic if it is fresh.
    pub fn take_news(&mut self, port: usize) -> Vec<Msg> {
        let Some(inbox) = self.inputs.get_mut(port) else {
            return Vec::new();
        };
        if inbox.queued {
            inbox.queue.drain(..).map(|m| (*m).clone()).collect()
        } else if inbox.fresh {
            inbox.latest.iter().map(|m| (**m).clone()).collect()
        } else {
            Vec::new()
        }
    }

    /// Whether output `port` is bound to a topic (publishing on an unbound one is dropped;
    /// a node may skip costly work nobody reads, such as rendering a camera frame).
    pub fn is_bound(&self, port: usize) -> bool {
        self.outputs_bound.get(port).copied().unwrap_or(false)
    }

    /// Publishes `msg` on output `port`.
    pub fn publish(&mut self, port: usize, msg: impl Into<Msg>) {
        if self.is_bound(port) {
            self.out.push((port, msg.into()));
        }
    }

    /// Asks the executor to end the run after this tick, saying why.
    pub fn request_stop(&mut self, why: impl Into<String>) {
        if self.stop.is_none() {
            *self.stop = Some(StopRequest {
                why: why.into(),
                complete: false,
            });
        }
    }

    /// Asks the executor to end the run after this tick because its work is complete (the
    /// last procedure of the task done), saying so: the run then counts as finished.
    pub fn complete(&mut self, why: impl Into<String>) {
        if self.stop.is_none() {
            *self.stop = Some(StopRequest {
                why: why.into(),
                complete: true,
            });
        }
    }
}

/// A node's request to end the run.
#[derive(Debug, Clone, PartialEq)]
pub struct StopRequest {
    /// Why.
    pub why: String,
    /// Because the run's work is complete ([`Io::complete`]), not because it cannot go on.
    pub complete: bool,
}

impl StopRequest {
    /// The run's stop, the request coming from `node`.
    pub fn into_stop(self, node: String) -> super::Stop {
        if self.complete {
            super::Stop::Completed {
                node,
                why: self.why,
            }
        } else {
            super::Stop::Requested {
                node,
                why: self.why,
            }
        }
    }
}
