//! The runtime: the papers' modules as nodes exchanging typed messages ([`crate::msg`]) over
//! topics, a pipeline as a graph in a data file ([`Graph`]), and two executors over the same
//! graph: [`Lockstep`] (the default: deterministic, every logged message in the event log) and
//! [`realtime`] (nodes as tokio tasks paced by the wall clock, with each node's lateness).
//!
//! Time is the schedule's ([`crate::clock`]): a node runs at one of its loops, at the body's
//! command loop (`link`), or when an input arrives. The body is a node like the others
//! ([`BodyNode`]): it takes joint and hand commands, steps the [`crate::hardware::Hardware`]
//! behind it every tick, and publishes what its sensors give.

mod body;
pub mod drive;
mod graph;
mod harness;
mod lockstep;
mod node;
pub mod realtime;
pub mod remote_body;
pub mod remote_world;
pub mod replay;
pub mod signal;
pub mod tap;

pub use body::{BODY_SPEC, BodyNode, SharedBody};
pub use graph::{Graph, GraphError, NodeDef, TopicDef, TopicKind};
pub use harness::Harness;
pub use lockstep::Lockstep;
pub use node::{Inbox, Io, Node, NodeError, NodeSpec, Port, Rate, StopRequest};
pub use remote_body::{RemoteBodyNode, RoundTrips, SharedLink, SharedRoundTrips, WorldReports};
pub use remote_world::RemoteWorldNode;
pub use tap::{Phase, Published, Tap};

/// Why a run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "stop", rename_all = "kebab-case")]
pub enum Stop {
    /// Every tick asked for was run.
    Finished,
    /// A signal (SIGINT 2, SIGTERM 15, SIGHUP 1) interrupted it.
    Signal { signal: i32 },
    /// A node returned an error.
    NodeFailed { node: String, error: String },
    /// A node asked to end the run.
    Requested { node: String, why: String },
    /// A node said the run's work is complete (iOA: every procedure of the task done).
    Completed { node: String, why: String },
}

impl Stop {
    /// Whether the run ended as it should: every tick run, or its work complete.
    pub fn is_finished(&self) -> bool {
        matches!(self, Stop::Finished | Stop::Completed { .. })
    }
}

impl Stop {
    /// One phrase for reports.
    pub fn describe(&self) -> String {
        match self {
            Stop::Finished => "finished".into(),
            Stop::Signal { signal: s } => format!("interrupted by {}", signal::name(*s)),
            Stop::NodeFailed { node, error } => format!("node '{node}' failed: {error}"),
            Stop::Requested { node, why } => format!("node '{node}' ended the run: {why}"),
            Stop::Completed { node, why } => format!("node '{node}' completed the run: {why}"),
        }
    }
}

/// The failure of a node that published `msg` on a topic of another type.
pub(crate) fn type_mismatch(node: &str, topic: &TopicDef, msg: &crate::msg::Msg) -> Option<Stop> {
    (msg.ty() != topic.ty).then(|| Stop::NodeFailed {
        node: node.to_owned(),
        error: format!(
            "published a {} on topic '{}', which carries {}",
            msg.ty(),
            topic.name,
            topic.ty
        ),
    })
}

/// Who reads what: each node's inboxes, which outputs are bound, each topic's readers.
pub(crate) struct Wiring {
    pub inboxes: Vec<Vec<Inbox>>,
    pub bound_out: Vec<Vec<bool>>,
    pub subs: Vec<Vec<(usize, usize)>>,
}

impl Wiring {
    pub fn of(graph: &Graph) -> Self {
        let mut subs = vec![Vec::new(); graph.topics.len()];
        let inboxes = graph
            .nodes
            .iter()
            .enumerate()
            .map(|(ni, n)| {
                n.inputs
                    .iter()
                    .enumerate()
                    .map(|(p, t)| match t {
                        Some(t) => {
                            subs[*t].push((ni, p));
                            Inbox::bound(graph.topics[*t].kind == TopicKind::Command)
                        }
                        None => Inbox::default(),
                    })
                    .collect()
            })
            .collect();
        let bound_out = graph
            .nodes
            .iter()
            .map(|n| n.outputs.iter().map(Option::is_some).collect())
            .collect();
        Self {
            inboxes,
            bound_out,
            subs,
        }
    }
}
