//! `situation`: the procedure being served and its situation s1..s4 (iOA section 2.3.1,
//! Table 1), computed from the tracked objects and the measured joint states and base pose,
//! never from the simulator's truth. Each link cycle with news it publishes a [`Situation`]
//! for DoC-MoT.
//!
//! Before memory has recalled a task there is no procedure to serve: the node serves `search`
//! (`[[reasoning.procedures]]`), with no target (s1 = s2 = 5 m, the top of Table 1's range),
//! and DoC-MoT chooses among its candidates. Once a task is recalled it serves the task's
//! procedures in order, each with its target (OM for grasp, OA otherwise) where the tracker last
//! saw it; a put down's target, once the object is in the hand, is where it was taken. A procedure is complete when the behaviour generation reports its completing
//! behaviour (`completes_with`) done; then the next is served, and after the last the run ends.

use nalgebra::{Isometry3, Vector3};

use crate::model::RobotModel;
use crate::msg::{
    BasePose, BehaviourState, BehaviourStatus, HeldObject, JointStates, MsgType, RecalledTask,
    Situation, TrackedObjects,
};
use crate::reasoning::sequencing::{Procedure, find_procedure};
use crate::reasoning::situation::{Carried, SituationFrames, SituationObjects, at, situation};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The procedure served before a task is recalled.
pub const SEARCH: &str = "search";

/// The situation node's ports.
pub const SITUATION_SPEC: NodeSpec = NodeSpec {
    kind: "situation",
    about: "iOA's sequencing: the procedure being served and its situation s1..s4 (Table 1) \
            from the tracked objects and the measured joints",
    inputs: &[
        Port::new("task", MsgType::RecalledTask),
        Port::new("objects", MsgType::TrackedObjects),
        Port::new("states", MsgType::JointStates),
        Port::new("base", MsgType::BasePose),
        Port::new("status", MsgType::BehaviourStatus),
        Port::new("held", MsgType::HeldObject),
    ],
    outputs: &[Port::new("situation", MsgType::Situation)],
};

const IN_TASK: usize = 0;
const IN_OBJECTS: usize = 1;
const IN_STATES: usize = 2;
const IN_BASE: usize = 3;
const IN_STATUS: usize = 4;
const IN_HELD: usize = 5;

/// Where a procedure wants the held object: how high over the aimed object's centre its top
/// goes (m), and the tilt the pour aims at (rad).
#[derive(Debug, Clone, Copy)]
pub struct CarryGoals {
    /// How far over the aimed object's top the held object's bottom goes (m).
    pub clearance_m: f64,
    /// The pour's tilt (rad).
    pub pour_tilt: f64,
    /// How far above the aimed object's top a put down onto it sets the held object (m).
    pub set_down_m: f64,
}

/// The situation node.
pub struct SituationNode {
    model: RobotModel,
    frames: SituationFrames,
    base: Isometry3<f64>,
    procedures: Vec<Procedure>,
    goals: CarryGoals,
    task: Option<RecalledTask>,
    /// The task whose procedures are being served.
    serving: Option<String>,
    /// The task's procedure being served.
    index: usize,
    last: Option<(String, [f64; 4])>,
}

impl SituationNode {
    /// For a robot `model` measured from `frames`, standing at `base` until the body reports
    /// its base pose; `procedures` say which behaviour completes each procedure, and `goals`
    /// where the held object should go.
    pub fn new(
        model: RobotModel,
        frames: SituationFrames,
        base: Isometry3<f64>,
        procedures: Vec<Procedure>,
        goals: CarryGoals,
    ) -> Self {
        Self {
            model,
            frames,
            base,
            procedures,
            goals,
            task: None,
            serving: None,
            index: 0,
            last: None,
        }
    }

    /// Advances past the procedure being served if `status` completes it; `true` when it did.
    fn complete(&mut self, status: &BehaviourStatus) -> bool {
        let Some(step) = self
            .task
            .as_ref()
            .and_then(|t| t.procedures.get(self.index))
        else {
            return false;
        };
        let completes = find_procedure(&self.procedures, &step.procedure)
            .is_some_and(|p| p.completes_with.name() == status.behaviour);
        if status.state == BehaviourState::Done && status.procedure == step.procedure && completes {
            self.index += 1;
            return true;
        }
        false
    }
}

impl Node for SituationNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if io.fresh(IN_TASK) {
            let task = io.latest::<RecalledTask>(IN_TASK).cloned();
            // A different task that can be done starts from its first procedure; one that
            // cannot (its objects are not all seen now) leaves the task served where it was.
            if let Some(t) = task.as_ref().filter(|t| !t.procedures.is_empty())
                && self.serving.as_deref() != Some(t.task.as_str())
            {
                self.index = 0;
                self.serving = Some(t.task.clone());
            }
            // The procedures of the task served stay while it cannot be done (the selector's
            // s1..s4 then say that its object is not seen, and DoC-MoT looks around).
            if self.serving.is_none() || task.as_ref().is_some_and(|t| !t.procedures.is_empty()) {
                self.task = task;
            }
        }
        if io.fresh(IN_STATUS)
            && let Some(status) = io.latest::<BehaviourStatus>(IN_STATUS).cloned()
            && self.complete(&status)
        {
            let total = self.task.as_ref().map_or(0, |t| t.procedures.len());
            tracing::info!(procedure = %status.procedure, "procedure complete");
            if self.index >= total {
                io.complete("every procedure of the task is complete");
                return Ok(());
            }
        }
        if let Some(b) = io.latest::<BasePose>(IN_BASE) {
            self.base = (&b.pose).into();
        }
        let Some(states) = io.latest::<JointStates>(IN_STATES) else {
            return Ok(());
        };
        let step = self
            .task
            .as_ref()
            .and_then(|t| t.procedures.get(self.index));
        let procedure = step.map_or(SEARCH.to_string(), |p| p.procedure.clone());
        // The held object, when the behaviour generation reported it this cycle.
        let held = io
            .fresh(IN_HELD)
            .then(|| io.latest::<HeldObject>(IN_HELD))
            .flatten();
        // A put down's target is the place the held object goes back to, where it was taken
        // (it needs nothing else in view), or, as the demonstrations did, the aimed object it
        // is set down on; a push down's is the moving object it pushes.
        let objects = io.latest::<TrackedObjects>(IN_OBJECTS);
        let onto = step
            .zip(objects)
            .is_some_and(|(p, o)| p.procedure == "put-down" && p.puts_onto(o));
        let putting_back = step.is_some_and(|p| p.procedure == "put-down") && !onto;
        let seen = |class: Option<&String>| {
            class
                .and_then(|c| objects?.best(c))
                .map(|o| Vector3::from(o.position))
        };
        let target_at = match (held, step) {
            (Some(h), _) if putting_back => Some(Vector3::from(h.origin)),
            (_, Some(p)) if p.procedure == "push-down" => seen(p.moving_object.as_ref()),
            (_, p) => seen(p.and_then(|p| p.target())),
        };
        // The top of the aimed object, over which a move brings the held one and on which a
        // put down onto it sets it.
        let aimed_top = step
            .and_then(|p| p.aimed_object.as_ref())
            .and_then(|c| objects?.best(c))
            .map(|o| Vector3::from(o.top()));
        let target = target_at.map(at);
        let grasped = match (held, step) {
            (Some(h), Some(step)) if step.procedure != "grasp" => {
                let top = Vector3::from(h.top);
                let tilt = crate::motion::carry::tilt_of(&Vector3::from(h.axis));
                let over = |_: Vector3<f64>| {
                    aimed_top.map_or(top, |t| {
                        t + Vector3::z() * (h.height + self.goals.clearance_m)
                    })
                };
                match step.procedure.as_str() {
                    "put-down" if onto => aimed_top
                        .map(|t| (t + Vector3::z() * (h.height + self.goals.set_down_m), 0.0)),
                    "put-down" => Some((Vector3::from(h.origin), 0.0)),
                    "pour" | "tilt" => target_at.map(|t| (over(t), self.goals.pour_tilt)),
                    _ => target_at.map(|t| (over(t), 0.0)),
                }
                .map(|(goal, goal_tilt)| Carried {
                    position: top,
                    tilt,
                    goal,
                    goal_tilt,
                })
            }
            _ => None,
        };
        let s = situation(
            &self.model,
            &self.base,
            &states.position,
            &self.frames,
            &SituationObjects { target, grasped },
        );
        // Situations are compared at a millimetre and a tenth of a degree: finer changes are
        // the tracker's smoothing, not news for the selector.
        let rounded = [
            (s[0] * 1e3).round() / 1e3,
            (s[1] * 1e3).round() / 1e3,
            (s[2] * 1e3).round() / 1e3,
            (s[3] * 10.0).round() / 10.0,
        ];
        let news = (procedure.clone(), rounded);
        if self.last.as_ref() == Some(&news) {
            return Ok(());
        }
        self.last = Some(news);
        io.publish(
            0,
            Situation {
                stamp_us: io.now().us(),
                procedure,
                s: rounded,
            },
        );
        Ok(())
    }
}
