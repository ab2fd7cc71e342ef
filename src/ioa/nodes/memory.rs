//! `procedural-memory`: the task recalled from the tracked objects (iOA section 2.2, Fig. 7).
//! The perceived classes cue F2 and F3 ([`ProceduralMemory::recall`]); each procedure's moving
//! object OM and aimed object OA are then bound to the perceived objects of the instances the
//! task remembers ([`bind_object`]), so that the pour takes the red bottle, not the yellow
//! one. A new recall, or a change in it, is published; when the task cannot be done with what
//! is seen, the message says why.

use crate::memory::ProceduralMemory;
use crate::memory::procedural::bind_object;
use crate::msg::{MsgType, ProcedureStep, RecalledTask, TrackedObjects};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The procedural memory's ports.
pub const MEMORY_SPEC: NodeSpec = NodeSpec {
    kind: "procedural-memory",
    about: "iOA's procedural memory: the task recalled from the tracked objects' classes \
            (fusion ART F1 -> F2 -> F3), its procedures in order with OM and OA bound to the \
            objects seen",
    inputs: &[Port::new("objects", MsgType::TrackedObjects)],
    outputs: &[Port::new("task", MsgType::RecalledTask)],
};

/// The procedural memory as a node.
pub struct MemoryNode {
    memory: ProceduralMemory,
    last: Option<RecalledTask>,
}

impl MemoryNode {
    /// Recalls from `memory` (learned by `robotd learn`).
    pub fn new(memory: ProceduralMemory) -> Self {
        Self { memory, last: None }
    }

    fn recall(&self, classes: &[&str]) -> Option<RecalledTask> {
        let r = self.memory.recall(classes)?;
        let mut procedures = Vec::new();
        let mut cannot = None;
        for p in &r.procedures {
            let om = bind_object(p.moving, &r.instances, classes);
            let oa = bind_object(p.aimed, &r.instances, classes);
            match (om, oa) {
                (Ok(om), Ok(oa)) => procedures.push(ProcedureStep {
                    procedure: p.action.replace(' ', "-"),
                    moving_object: Some(om),
                    aimed_object: Some(oa),
                }),
                (Err(e), _) | (_, Err(e)) => {
                    cannot = Some(format!("task '{}': {e}", r.task));
                    break;
                }
            }
        }
        if cannot.is_some() {
            procedures.clear();
        }
        Some(RecalledTask {
            task: r.task,
            activation: r.choice,
            procedures,
            cannot,
        })
    }
}

impl Node for MemoryNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if !io.fresh(0) {
            return Ok(());
        }
        let Some(objects) = io.latest::<TrackedObjects>(0) else {
            return Ok(());
        };
        let mut classes: Vec<&str> = objects
            .objects
            .iter()
            .map(|o| o.class.as_str())
            .filter(|c| *c != crate::perception::cnn::UNKNOWN)
            .collect();
        classes.sort_unstable();
        classes.dedup();
        let recalled = self.recall(&classes);
        let Some(recalled) = recalled else {
            return Ok(());
        };
        let changed = self.last.as_ref().is_none_or(|l| {
            l.task != recalled.task
                || l.procedures != recalled.procedures
                || l.cannot != recalled.cannot
        });
        if changed {
            tracing::info!(
                task = %recalled.task,
                cannot = ?recalled.cannot,
                "procedural memory recalled a task"
            );
            io.publish(0, recalled.clone());
            self.last = Some(recalled);
        }
        Ok(())
    }
}
