//! A pipeline as data: the topics and the nodes bound to them, read from a TOML file
//! (`pipelines/<name>.toml`) and checked before anything runs. Every error names the file, the
//! node and the topic.
//!
//! ```toml
//! name = "ioa"
//! about = "iOA, Fig. 1"
//!
//! [topics.joint_states]
//! type = "JointStates"   # a message type (crate::msg::MsgType)
//! kind = "sensor"        # sensor: readers see the newest; command: readers get every message
//! log = true             # every message goes into the event log
//! delay = true           # delivered at the end of the tick: breaks a cycle
//!
//! [[nodes]]
//! name = "body"
//! kind = "body"          # a node kind the factory knows
//! rate = "dsp"
//! inputs = { commands = "joint_commands" }
//! outputs = { states = "joint_states" }
//! ```
//!
//! Checks: every kind and port exists; a port's type is its topic's; every topic a node reads
//! has a publisher; every topic has one writer (two trackers on one `objects` topic would
//! leave its readers seeing whichever wrote last); the nodes can be ordered so that each runs
//! after the publishers of its undelayed inputs (a cycle needs a delayed topic). A file's
//! `name` is its file's stem ([`Graph::load`]). The rates are checked against the body's
//! schedule when the executor is built ([`Graph::check_rates`]); what a robot's pipeline must
//! hold (one body) is checked by [`Graph::require_one`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::node::{NodeSpec, Rate};
use crate::clock::LoopKind;
use crate::msg::MsgType;

/// How a topic's readers see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TopicKind {
    /// The newest value (camera frames, joint states): in real time, a late reader skips.
    Sensor,
    /// Every message, in order (joint commands): one writer only.
    Command,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TopicFile {
    #[serde(rename = "type")]
    ty: String,
    kind: TopicKind,
    #[serde(default)]
    log: bool,
    #[serde(default)]
    delay: bool,
    #[serde(default)]
    about: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NodeFile {
    name: String,
    kind: String,
    rate: String,
    #[serde(default)]
    inputs: BTreeMap<String, String>,
    #[serde(default)]
    outputs: BTreeMap<String, String>,
    #[serde(default)]
    params: toml::Table,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GraphFile {
    name: String,
    #[serde(default)]
    about: String,
    #[serde(default)]
    topics: BTreeMap<String, TopicFile>,
    #[serde(default)]
    nodes: Vec<NodeFile>,
}

/// A topic of a checked graph.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicDef {
    /// Its name (the event log's and, over the network, the key's).
    pub name: String,
    /// The message type.
    pub ty: MsgType,
    /// Sensor or command.
    pub kind: TopicKind,
    /// Whether every message goes into the event log.
    pub log: bool,
    /// Whether it is delivered at the end of the tick.
    pub delay: bool,
    /// What it carries, in the paper's words.
    pub about: String,
}

/// A node of a checked graph.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeDef {
    /// Its name in this graph.
    pub name: String,
    /// Its kind.
    pub spec: NodeSpec,
    /// Its rate.
    pub rate: Rate,
    /// Topic index per input port (`None`: unbound).
    pub inputs: Vec<Option<usize>>,
    /// Topic index per output port (`None`: unbound).
    pub outputs: Vec<Option<usize>>,
    /// Settings for the node's constructor.
    pub params: toml::Table,
}

/// A checked pipeline.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    /// The file it came from.
    pub path: PathBuf,
    /// Its name.
    pub name: String,
    /// What it is.
    pub about: String,
    /// The topics, by name.
    pub topics: Vec<TopicDef>,
    /// The nodes, in file order.
    pub nodes: Vec<NodeDef>,
    /// The order nodes run in within a tick: publishers before readers of undelayed topics,
    /// file order otherwise.
    pub order: Vec<usize>,
}

/// Why a pipeline file is not a runnable graph.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraphError {
    /// The file cannot be read.
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    /// The file is not valid TOML of the pipeline format.
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    /// Any other error, naming the node and the topic.
    #[error("{path}: node '{node}': {message}")]
    Node {
        path: PathBuf,
        node: String,
        message: String,
    },
    /// A topic's own declaration is wrong.
    #[error("{path}: topic '{topic}': {message}")]
    Topic {
        path: PathBuf,
        topic: String,
        message: String,
    },
    /// The graph as a whole breaks a rule (no body node, a name that is not the file's).
    #[error("{path}: {message}")]
    Rule { path: PathBuf, message: String },
}

impl Graph {
    /// Reads and checks the pipeline file at `path`; `spec_of` gives the node kinds.
    pub fn load(
        path: &Path,
        spec_of: &dyn Fn(&str) -> Option<NodeSpec>,
        known_kinds: &[&str],
    ) -> Result<Graph, GraphError> {
        let text = crate::persist::read_text(path).map_err(|e| GraphError::Io {
            path: path.to_owned(),
            message: e.to_string(),
        })?;
        let g = Self::parse(path, &text, spec_of, known_kinds)?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        if g.name != stem {
            return Err(GraphError::Rule {
                path: path.to_owned(),
                message: format!(
                    "the file says name = \"{}\", but a pipeline's name is its file's: \
                     write name = \"{stem}\", or rename the file to {}.toml",
                    g.name, g.name
                ),
            });
        }
        Ok(g)
    }

    /// Checks that exactly one node is of kind `kind` (`what` says what it is for): a robot's
    /// pipeline has one body, and a task judged on a world nobody steps would be a false
    /// success.
    pub fn require_one(&self, kind: &str, what: &str) -> Result<(), GraphError> {
        let of: Vec<&NodeDef> = self.nodes.iter().filter(|n| n.spec.kind == kind).collect();
        match of.as_slice() {
            [_] => Ok(()),
            [] => Err(GraphError::Rule {
                path: self.path.clone(),
                message: format!("no node of kind '{kind}'; a pipeline needs exactly one ({what})"),
            }),
            [first, second, ..] => Err(GraphError::Node {
                path: self.path.clone(),
                node: second.name.clone(),
                message: format!(
                    "a second node of kind '{kind}' (the first is '{}'); a pipeline needs \
                     exactly one ({what})",
                    first.name
                ),
            }),
        }
    }

    /// Checks the pipeline in `text` (read from `path`).
    pub fn parse(
        path: &Path,
        text: &str,
        spec_of: &dyn Fn(&str) -> Option<NodeSpec>,
        known_kinds: &[&str],
    ) -> Result<Graph, GraphError> {
        let file: GraphFile = toml::from_str(text).map_err(|e| GraphError::Parse {
            path: path.to_owned(),
            message: crate::config::describe_toml_error(text, &e),
        })?;
        let p = || path.to_owned();
        let mut topics = Vec::new();
        for (name, t) in &file.topics {
            let ty =
                t.ty.parse::<MsgType>()
                    .map_err(|message| GraphError::Topic {
                        path: p(),
                        topic: name.clone(),
                        message,
                    })?;
            topics.push(TopicDef {
                name: name.clone(),
                ty,
                kind: t.kind,
                log: t.log,
                delay: t.delay,
                about: t.about.clone(),
            });
        }
        let topic_index = |node: &str, topic: &str| -> Result<usize, GraphError> {
            topics
                .iter()
                .position(|t| t.name == topic)
                .ok_or_else(|| GraphError::Node {
                    path: p(),
                    node: node.to_owned(),
                    message: format!("topic '{topic}' is not declared under [topics]"),
                })
        };
        let mut nodes: Vec<NodeDef> = Vec::new();
        for n in &file.nodes {
            let err = |message: String| GraphError::Node {
                path: p(),
                node: n.name.clone(),
                message,
            };
            if nodes.iter().any(|m| m.name == n.name) {
                return Err(err("a second node of this name".into()));
            }
            let spec = spec_of(&n.kind).ok_or_else(|| {
                err(format!(
                    "unknown kind '{}'; the kinds are {}",
                    n.kind,
                    known_kinds.join(", ")
                ))
            })?;
            let rate = n.rate.parse::<Rate>().map_err(&err)?;
            let bind = |ports: &[super::node::Port],
                        given: &BTreeMap<String, String>,
                        dir: &str|
             -> Result<Vec<Option<usize>>, GraphError> {
                let mut out = vec![None; ports.len()];
                for (port, topic) in given {
                    let Some(i) = ports.iter().position(|q| q.name == port) else {
                        let names: Vec<&str> = ports.iter().map(|q| q.name).collect();
                        return Err(err(format!(
                            "kind '{}' has no {dir} '{port}'; its {dir}s are {}",
                            spec.kind,
                            if names.is_empty() {
                                "none".to_string()
                            } else {
                                names.join(", ")
                            }
                        )));
                    };
                    let t = topic_index(&n.name, topic)?;
                    if topics[t].ty != ports[i].ty {
                        return Err(err(format!(
                            "{dir} '{port}' carries {} but topic '{topic}' is declared {}",
                            ports[i].ty, topics[t].ty
                        )));
                    }
                    out[i] = Some(t);
                }
                Ok(out)
            };
            let inputs = bind(spec.inputs, &n.inputs, "input")?;
            let outputs = bind(spec.outputs, &n.outputs, "output")?;
            if rate == Rate::OnInput && inputs.iter().all(Option::is_none) {
                return Err(err(
                    "rate on-input needs at least one bound input to wake it".into(),
                ));
            }
            nodes.push(NodeDef {
                name: n.name.clone(),
                spec,
                rate,
                inputs,
                outputs,
                params: n.params.clone(),
            });
        }
        // Publishers.
        let mut writers: Vec<Vec<usize>> = vec![Vec::new(); topics.len()];
        for (ni, n) in nodes.iter().enumerate() {
            for t in n.outputs.iter().flatten() {
                writers[*t].push(ni);
            }
        }
        for (t, w) in writers.iter().enumerate() {
            if w.len() > 1 {
                let kind = match topics[t].kind {
                    TopicKind::Command => "command",
                    TopicKind::Sensor => "sensor",
                };
                return Err(GraphError::Node {
                    path: p(),
                    node: nodes[w[1]].name.clone(),
                    message: format!(
                        "{kind} topic '{}' has a writer already, node '{}'; a topic has one \
                         writer (publish to a topic of its own)",
                        topics[t].name, nodes[w[0]].name
                    ),
                });
            }
        }
        for n in &nodes {
            for t in n.inputs.iter().flatten() {
                if writers[*t].is_empty() {
                    return Err(GraphError::Node {
                        path: p(),
                        node: n.name.clone(),
                        message: format!(
                            "reads topic '{}', which no node publishes",
                            topics[*t].name
                        ),
                    });
                }
            }
        }
        let order = order(&nodes, &topics, &writers).map_err(|(node, topic)| GraphError::Node {
            path: p(),
            node: nodes[node].name.clone(),
            message: format!(
                "is in a cycle through topic '{}' with no delay; mark one topic of the cycle \
                 `delay = true`",
                topics[topic].name
            ),
        })?;
        Ok(Graph {
            path: path.to_owned(),
            name: file.name,
            about: file.about,
            topics,
            nodes,
            order,
        })
    }

    /// Checks every node's rate against the body's schedule (`loops`) and resolves `link` to
    /// `link_loop`.
    pub fn check_rates(
        &mut self,
        loops: &[(LoopKind, u64)],
        link_loop: LoopKind,
    ) -> Result<(), GraphError> {
        for n in &mut self.nodes {
            if n.rate == Rate::Link {
                n.rate = Rate::Loop(link_loop);
            }
            if let Rate::Loop(k) = n.rate
                && !loops.iter().any(|(l, _)| *l == k)
            {
                let have: Vec<String> = loops
                    .iter()
                    .map(|(l, p)| format!("{} ({} us)", l.name(), p))
                    .collect();
                return Err(GraphError::Node {
                    path: self.path.clone(),
                    node: n.name.clone(),
                    message: format!(
                        "rate '{}' is not in this robot's schedule, which has {}",
                        k.name(),
                        have.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    /// The topic called `name`.
    pub fn topic(&self, name: &str) -> Option<usize> {
        self.topics.iter().position(|t| t.name == name)
    }

    /// The node called `name`.
    pub fn node(&self, name: &str) -> Option<usize> {
        self.nodes.iter().position(|n| n.name == name)
    }
}

/// Kahn's order over undelayed edges, ties in file order; on a cycle, a node in it and the
/// topic through which it waits.
fn order(
    nodes: &[NodeDef],
    topics: &[TopicDef],
    writers: &[Vec<usize>],
) -> Result<Vec<usize>, (usize, usize)> {
    let n = nodes.len();
    // deps[i]: (writer, topic) pairs node i waits for.
    let deps: Vec<Vec<(usize, usize)>> = nodes
        .iter()
        .enumerate()
        .map(|(i, nd)| {
            let mut d = Vec::new();
            for &t in nd.inputs.iter().flatten() {
                if topics[t].delay {
                    continue;
                }
                for &w in &writers[t] {
                    if w != i {
                        d.push((w, t));
                    }
                }
            }
            d
        })
        .collect();
    let mut done = vec![false; n];
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let next = (0..n).find(|&i| !done[i] && deps[i].iter().all(|&(w, _)| done[w]));
        match next {
            Some(i) => {
                done[i] = true;
                out.push(i);
            }
            None => {
                let i = (0..n).find(|&i| !done[i]).unwrap_or(0);
                let t = deps[i].iter().find(|(w, _)| !done[*w]).map_or(0, |d| d.1);
                return Err((i, t));
            }
        }
    }
    Ok(out)
}
