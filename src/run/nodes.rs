//! The node kinds a pipeline file may name, and how `robotd run` builds each from what the run
//! has (the body, the task's script). A kind is its [`NodeSpec`] (ports and types) plus a
//! constructor; the graph is checked against the specs before anything is built.

use crate::clock::LoopKind;
use crate::hardware::Hardware;
use crate::msg::{JointCommand, JointTarget, MsgType};
use crate::runtime::{
    BODY_SPEC, BodyNode, Io, Node, NodeDef, NodeError, NodeSpec, Port, SharedBody,
};
use crate::task::ResolvedScript;

/// The joint-script node's ports.
pub const SCRIPT_SPEC: NodeSpec = NodeSpec {
    kind: "joint-script",
    about: "plays the task's scripted joint trajectory (or holds the home posture) as position \
            targets, one command per activation",
    inputs: &[],
    outputs: &[Port::new("commands", MsgType::JointCommand)],
};

/// Every kind, for the graph's checks and `robotd graph`.
pub const KINDS: &[NodeSpec] = &[
    BODY_SPEC,
    SCRIPT_SPEC,
    crate::runtime::drive::CONTROLLER_SPEC,
    crate::crr::nodes::COLOR_FEATURES_SPEC,
    crate::crr::nodes::PROJECTED_FEATURES_SPEC,
    crate::crr::nodes::IBVS_SPEC,
    crate::ioa::nodes::DOC_MOT_SPEC,
];

/// The spec of `kind`.
pub fn spec_of(kind: &str) -> Option<NodeSpec> {
    KINDS.iter().find(|k| k.kind == kind).copied()
}

/// The kinds' names.
pub fn kind_names() -> Vec<&'static str> {
    KINDS.iter().map(|k| k.kind).collect()
}

/// Plays a [`ResolvedScript`].
pub struct ScriptNode {
    script: ResolvedScript,
    reference: Vec<f64>,
}

impl ScriptNode {
    /// A node playing `script` for a robot of `dofs` joints.
    pub fn new(script: ResolvedScript, dofs: usize) -> Self {
        Self {
            script,
            reference: vec![0.0; dofs],
        }
    }
}

impl Node for ScriptNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.script.at(io.now().secs(), &mut self.reference);
        let targets = self
            .reference
            .iter()
            .map(|&r| Some(JointTarget::Position(r)))
            .collect();
        io.publish(0, JointCommand { targets });
        Ok(())
    }
}

/// What a run's nodes are built from.
pub struct RunParts<H> {
    /// The body.
    pub body: SharedBody<H>,
    /// The loop on which the body's link exchanges commands and states.
    pub link: LoopKind,
    /// The task's script.
    pub script: ResolvedScript,
    /// The robot's DOF count.
    pub dofs: usize,
    /// iOA's behaviour selection settings.
    pub reasoning: crate::reasoning::DocMotConfig,
    /// Where learned state is loaded from and saved to (`None`: learned in memory only).
    pub state: Option<std::path::PathBuf>,
}

/// Builds the node `def` from `parts`.
pub fn build<H: Hardware + Send + 'static>(
    def: &NodeDef,
    parts: &RunParts<H>,
) -> Result<Box<dyn Node>, String> {
    match def.spec.kind {
        "body" => Ok(Box::new(BodyNode::new(parts.body.clone(), parts.link))),
        "joint-script" => Ok(Box::new(ScriptNode::new(parts.script.clone(), parts.dofs))),
        "doc-mot" => Ok(Box::new(
            crate::ioa::nodes::DocMotNode::new(&parts.reasoning, parts.state.as_deref())
                .map_err(|e| format!("node '{}': {e}", def.name))?,
        )),
        other => Err(format!(
            "node '{}': `robotd run` cannot build a '{other}' node; the tools that drive one \
             build it (`robotd walk`, `robotd demo`, `robotd servo`)",
            def.name
        )),
    }
}
