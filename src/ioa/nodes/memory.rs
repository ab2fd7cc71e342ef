//! `procedural-memory`: the task recalled from the tracked objects (iOA section 2.2, Fig. 7).
//! The perceived classes cue F2 and F3 ([`ProceduralMemory::recall`]); each procedure's moving
//! object OM and aimed object OA are then bound to the perceived objects of the instances the
//! task remembers ([`bind_object`]), so that the pour takes the red bottle, not the yellow
//! one. What a hand holds counts as had, seen or hidden by the hand (the behaviour
//! generation's held object). A new recall, or a change in it, is published; when the task
//! cannot be done with what is seen, or no task fits it, the message says why. A task that can
//! be done is kept while every object it handles is still had (an intention persists: a new
//! object in view does not recall another task half-way through).

use crate::memory::ProceduralMemory;
use crate::memory::procedural::bind_object;
use crate::msg::{
    HeldObject, LearnedProcedure, MsgType, ProcedureStep, RecalledTask, TaskCandidate,
    TrackedObjects,
};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The procedural memory's ports.
pub const MEMORY_SPEC: NodeSpec = NodeSpec {
    kind: "procedural-memory",
    about: "iOA's procedural memory: the task recalled from the tracked objects' classes \
            (fusion ART F1 -> F2 -> F3), its procedures in order with OM and OA bound to the \
            objects seen",
    inputs: &[
        Port::new("objects", MsgType::TrackedObjects),
        Port::new("held", MsgType::HeldObject),
    ],
    outputs: &[Port::new("task", MsgType::RecalledTask)],
};

const IN_OBJECTS: usize = 0;
const IN_HELD: usize = 1;

/// A held object reported within this long before now is in the hand (us): the behaviour
/// generation reports it every link cycle while a hand holds it.
const HELD_RECENT_US: u64 = 50_000;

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
        let Some(r) = self.memory.recall(classes) else {
            // No task fits what is seen: the closest one, and what it misses, so the run can
            // say why (nothing seen yet is no news).
            if classes.is_empty() {
                return None;
            }
            let c = self.memory.closest(classes)?;
            let missing: Vec<String> = c.missing.iter().map(|m| format!("no {m}")).collect();
            return Some(RecalledTask {
                task: c.task.clone(),
                activation: 0.0,
                procedures: Vec::new(),
                cannot: Some(format!(
                    "no learned task fits what is seen ({}): the closest, '{}', needs what is \
                     not seen ({})",
                    if classes.is_empty() {
                        "nothing".to_string()
                    } else {
                        classes.join(", ")
                    },
                    c.task,
                    missing.join(", ")
                )),
                matched: 0.0,
                seen: Vec::new(),
                runner_up: None,
            });
        };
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
                    learned: Some(LearnedProcedure {
                        relative: p.relative,
                        inclination: p.inclination,
                    }),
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
            matched: r.matched,
            seen: r.seen,
            runner_up: r.runner_up.map(|f| TaskCandidate {
                task: f.task,
                choice: f.choice,
                matched: f.matched,
            }),
        })
    }
}

impl Node for MemoryNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if !io.fresh(IN_OBJECTS) {
            return Ok(());
        }
        let Some(objects) = io.latest::<TrackedObjects>(IN_OBJECTS) else {
            return Ok(());
        };
        // What a hand holds is part of what the robot has, seen or hidden by the hand.
        let now = io.now().us();
        let held = io
            .latest::<HeldObject>(IN_HELD)
            .filter(|h| now.saturating_sub(h.stamp_us) <= HELD_RECENT_US)
            .map(|h| h.class.as_str());
        let mut classes: Vec<&str> = objects
            .objects
            .iter()
            .map(|o| o.class.as_str())
            .chain(held)
            .filter(|c| *c != crate::perception::cnn::UNKNOWN)
            .collect();
        classes.sort_unstable();
        classes.dedup();
        // A task taken up is kept while every object it handles is still had: what else comes
        // into view (or what the CNN takes for something else near the hand) does not make the
        // robot drop one task for another half-way through.
        if self.last.as_ref().is_some_and(|l| l.still_doable(&classes)) {
            return Ok(());
        }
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
