//! One controller over the body: the `controller` pipeline (`src/runtime/controller.toml`,
//! built into the binary; `robotd graph --pipeline controller` shows it) run in lockstep, for the tools that close one loop over the body (walking,
//! a skill, anytime motion execution, the visual servo).

use std::path::Path;

use super::body::{BODY_SPEC, BodyNode, SharedBody};
use super::node::{Node, NodeSpec, Port};
use super::{Graph, Lockstep, Stop};
use crate::clock::{LoopKind, Schedule, Tick};
use crate::hardware::Hardware;
use crate::msg::MsgType;
use crate::run::EventLog;

/// The controller node's ports: what it reads of the body, and what it commands.
pub const CONTROLLER_SPEC: NodeSpec = NodeSpec {
    kind: "controller",
    about: "one algorithm closing the loop over the body: states, camera and grip in; joint, \
            base and hand commands out",
    inputs: &[
        Port::new("states", MsgType::JointStates),
        Port::new("camera", MsgType::CameraFrame),
        Port::new("grip", MsgType::GripState),
    ],
    outputs: &[
        Port::new("commands", MsgType::JointCommand),
        Port::new("base", MsgType::BasePose),
        Port::new("hands", MsgType::HandCommand),
    ],
};

/// The controller's input ports.
pub mod inputs {
    /// Joint states.
    pub const STATES: usize = 0;
    /// Camera frames.
    pub const CAMERA: usize = 1;
    /// Grip state.
    pub const GRIP: usize = 2;
}

/// The controller's output ports.
pub mod outputs {
    /// Joint commands.
    pub const COMMANDS: usize = 0;
    /// The walking base's pose.
    pub const BASE: usize = 1;
    /// Hand commands.
    pub const HANDS: usize = 2;
}

const PIPELINE: &str = include_str!("controller.toml");

/// The built-in controller pipeline, as built into the binary.
pub fn controller_pipeline() -> Result<Graph, super::GraphError> {
    let spec_of = |k: &str| {
        [BODY_SPEC, CONTROLLER_SPEC]
            .into_iter()
            .find(|s| s.kind == k)
    };
    let g = Graph::parse(
        Path::new("controller.toml (built into robotd)"),
        PIPELINE,
        &spec_of,
        &["body", "controller"],
    )?;
    g.require_one("body", "the robot it drives")?;
    Ok(g)
}

/// The built-in controller pipeline, checked against the body's schedule.
pub fn controller_graph(
    loops: &[(LoopKind, u64)],
    link: LoopKind,
) -> Result<Graph, super::GraphError> {
    let mut g = controller_pipeline()?;
    g.check_rates(loops, link)?;
    Ok(g)
}

/// Runs `controller` over `body` (whose schedule is `loops` with ticks of `tick_us`, exchanging
/// commands on `link`) for at most `max_ticks` ticks, or until the controller asks to stop;
/// `observe` sees every tick after the nodes ran (for measurements on the simulator's truth).
pub fn drive<'a, H: Hardware + Send + 'static>(
    body: SharedBody<H>,
    loops: &[(LoopKind, u64)],
    link: LoopKind,
    tick_us: u64,
    controller: Box<dyn Node + 'a>,
    max_ticks: u64,
    observe: &mut dyn FnMut(&Tick, &mut EventLog),
) -> Result<(Stop, EventLog), String> {
    let graph = controller_graph(loops, link).map_err(|e| e.to_string())?;
    let mut controller = Some(controller);
    let mut nodes: Vec<Box<dyn Node + 'a>> = Vec::new();
    for d in &graph.nodes {
        nodes.push(match d.spec.kind {
            "body" => Box::new(BodyNode::new(body.clone(), link)),
            _ => controller
                .take()
                .ok_or_else(|| format!("node '{}': a second controller", d.name))?,
        });
    }
    let mut exec = Lockstep::new(graph, Schedule::new(tick_us, loops), nodes);
    let stop = exec.run(max_ticks, &|| None, observe);
    Ok((stop, exec.log().clone()))
}
