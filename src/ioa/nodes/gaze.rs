//! `gaze`: the attention module (iOA section 2.3.4, Fig. 5) driving the head. The gaze state
//! machine ([`Attention`]) hears what the rest of the brain does (the behaviour chosen, the
//! objects seen, the task recalled) and [`HeadControl`] turns its state into neck and waist
//! targets each link cycle: the look-around sweep, or the camera aimed at OM or OA where the
//! tracker last saw them.
//!
//! While a hand holds an object (the behaviour generation reports it, [`HeldObject`]) the gaze
//! looks at it, in the hand, with the neck alone: the waist carries the arm, so it is not turned
//! while the arm manipulates. What must stay found then is OA: when the tracker loses it (unseen
//! for `[perception.tracking] forget_s`), the gaze looks around, the neck alone sweeping, until
//! OA is seen again, or the search times out; the sweep looks along the table where OA was last
//! seen ([`HeadControl::sweep_near`]). Once the body has been bent for the arm (bend body turns
//! the waist), the neck alone turns the head: the waist is the arm's.
//!
//! When searching fails (nothing that fits a task was seen for `[attention] search_timeout_s`
//! of looking around), the node ends the run, saying what was and was not seen: the task cannot
//! be done from here.

use nalgebra::{Isometry3, Point3};

use crate::model::{DofId, RobotModel};
use crate::msg::{
    BasePose, ChosenBehaviour, GazeTarget, HeldObject, JointCommand, JointStates, JointTarget,
    MsgType, RecalledTask, TrackedObjects,
};
use crate::reasoning::{Attention, AttentionConfig, GazeEvent, GazeState, HeadControl};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The gaze node's ports.
pub const GAZE_SPEC: NodeSpec = NodeSpec {
    kind: "gaze",
    about: "iOA's attention module: the gaze state machine of Fig. 5 and the head control \
            (neck, and the waist for looking around), from the chosen behaviour, the tracked \
            objects and the recalled task",
    inputs: &[
        Port::new("behaviour", MsgType::ChosenBehaviour),
        Port::new("task", MsgType::RecalledTask),
        Port::new("objects", MsgType::TrackedObjects),
        Port::new("states", MsgType::JointStates),
        Port::new("base", MsgType::BasePose),
        Port::new("held", MsgType::HeldObject),
    ],
    outputs: &[
        Port::new("commands", MsgType::JointCommand),
        Port::new("gaze", MsgType::GazeTarget),
    ],
};

const IN_BEHAVIOUR: usize = 0;
const IN_TASK: usize = 1;
const IN_OBJECTS: usize = 2;
const IN_STATES: usize = 3;
const IN_BASE: usize = 4;
const IN_HELD: usize = 5;
const OUT_COMMANDS: usize = 0;
const OUT_GAZE: usize = 1;

/// The head's joints.
#[derive(Debug, Clone, Copy)]
pub struct HeadJoints {
    /// Neck yaw.
    pub yaw: DofId,
    /// Neck pitch (positive looking down).
    pub pitch: DofId,
    /// The waist's yaw, which turns the upper body to look around.
    pub waist: Option<DofId>,
}

/// The gaze node.
pub struct GazeNode {
    model: RobotModel,
    joints: HeadJoints,
    head: HeadControl,
    /// The head control with the neck alone (while the arm holds something).
    neck: HeadControl,
    attention: Attention,
    base: Isometry3<f64>,
    dofs: usize,
    task: Option<RecalledTask>,
    behaviour: Option<String>,
    found: bool,
    /// Where OA was last tracked (world): where the gaze looks around for it once it is lost.
    oa_last: Option<Point3<f64>>,
    /// The body was bent (the waist turned) for the arm: the neck alone turns from then on.
    bent: bool,
    last_t: Option<f64>,
    last_state: GazeState,
}

impl GazeNode {
    /// The gaze of a robot `model` with head `joints` and camera link `camera`, standing at
    /// `base` until the body reports its base pose.
    pub fn new(
        model: RobotModel,
        joints: HeadJoints,
        camera: crate::model::LinkId,
        base: Isometry3<f64>,
        config: &AttentionConfig,
    ) -> Self {
        let neck = HeadControl::new(joints.yaw, joints.pitch, camera, config.clone());
        let mut head = neck.clone();
        if let Some(w) = joints.waist {
            head = head.with_waist(w, config.neck_max_yaw);
        }
        let dofs = model.dof_count();
        Self {
            model,
            joints,
            head,
            neck,
            attention: Attention::new(config),
            base,
            dofs,
            task: None,
            behaviour: None,
            found: false,
            oa_last: None,
            bent: false,
            last_t: None,
            last_state: GazeState::Front,
        }
    }

    /// Where the task's object `class` was last seen.
    fn where_is(objects: Option<&TrackedObjects>, class: Option<&String>) -> Option<Point3<f64>> {
        objects?.best(class?).map(|o| Point3::from(o.position))
    }
}

impl Node for GazeNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let t = io.now().secs();
        let dt = self.last_t.map_or(0.0, |l| t - l);
        self.last_t = Some(t);
        if let Some(b) = io.latest::<BasePose>(IN_BASE) {
            self.base = (&b.pose).into();
        }
        if io.fresh(IN_TASK) {
            self.task = io.latest::<RecalledTask>(IN_TASK).cloned();
        }
        if io.fresh(IN_BEHAVIOUR)
            && let Some(b) = io.latest::<ChosenBehaviour>(IN_BEHAVIOUR)
            && self.behaviour.as_deref() != Some(b.behaviour.as_str())
        {
            if b.behaviour == "look-around" {
                self.attention.handle(GazeEvent::LookAroundSelected);
            }
            if b.behaviour == "bend-body" {
                self.bent = true;
            }
            self.behaviour = Some(b.behaviour.clone());
        }
        let objects = io.latest::<TrackedObjects>(IN_OBJECTS);
        let step = self
            .task
            .as_ref()
            .and_then(|t| t.procedures.first().cloned());
        let recognized = step.is_some();
        // "The object is found": the task's objects when a task is recognized, else anything.
        let visible = |class: Option<&String>| {
            objects.is_some_and(|o| {
                o.objects
                    .iter()
                    .any(|x| x.visible && class.is_none_or(|c| &x.class == c))
            })
        };
        // While a hand holds OM, OM is always in view: what must be found is OA, tracked
        // (the selector's s1 and s2 are from the tracked objects too).
        let holding = io.fresh(IN_HELD) && io.latest::<HeldObject>(IN_HELD).is_some();
        let found = match &step {
            Some(p) if holding => Self::where_is(objects, p.aimed_object.as_ref()).is_some(),
            Some(p) => visible(p.moving_object.as_ref()) || visible(p.aimed_object.as_ref()),
            None => visible(None),
        };
        if found {
            self.attention.handle(GazeEvent::ObjectsFound {
                task_recognized: recognized,
            });
        } else if self.found {
            self.attention.handle(GazeEvent::ObjectsLost);
        }
        self.found = found;
        self.attention.handle(GazeEvent::Elapsed(dt));
        let state = self.attention.state();
        if state != self.last_state {
            tracing::info!(t_s = t, from = ?self.last_state, to = ?state, "gaze");
            self.last_state = state;
        }
        if state == GazeState::SearchFailed {
            let lost_oa = step
                .as_ref()
                .and_then(|p| p.aimed_object.as_ref())
                .filter(|_| holding);
            let why = match self.task.as_ref().and_then(|t| t.cannot.clone()) {
                Some(c) => c,
                None if lost_oa.is_some() => format!(
                    "the {} was lost from view while the hand held the {}, and not seen again",
                    lost_oa.map_or("", |c| c.as_str()),
                    step.as_ref()
                        .and_then(|p| p.moving_object.as_deref())
                        .unwrap_or("object")
                ),
                // A task recalled, and what it handles lost from view: not found again.
                None if step.is_some() => {
                    let step = step.as_ref();
                    let wanted: Vec<&str> = step
                        .into_iter()
                        .flat_map(|p| [p.moving_object.as_deref(), p.aimed_object.as_deref()])
                        .flatten()
                        .filter(|c| !visible(Some(&c.to_string())))
                        .collect();
                    format!(
                        "task '{}': the {} {} lost from view, and not seen again",
                        self.task.as_ref().map_or("", |t| t.task.as_str()),
                        if wanted.is_empty() {
                            "object it handles".to_string()
                        } else {
                            wanted.join(" and the ")
                        },
                        if wanted.len() > 1 { "were" } else { "was" }
                    )
                }
                None if objects.is_some_and(|o| !o.objects.is_empty()) => {
                    let mut seen: Vec<&str> = objects
                        .map(|o| o.objects.iter().map(|x| x.class.as_str()).collect())
                        .unwrap_or_default();
                    seen.sort_unstable();
                    seen.dedup();
                    format!(
                        "memory recalls no task for what is seen ({})",
                        seen.join(", ")
                    )
                }
                None => "no object was seen".to_string(),
            };
            io.request_stop(format!("searching failed after looking around: {why}"));
            return Ok(());
        }
        let Some(states) = io.latest::<JointStates>(IN_STATES) else {
            return Ok(());
        };
        if let Some(h) = io
            .fresh(IN_HELD)
            .then(|| io.latest::<HeldObject>(IN_HELD).cloned())
            .flatten()
            .filter(|_| state != GazeState::LookAround)
        {
            let states = states.clone();
            let top = Point3::from(h.top);
            let n = self
                .neck
                .aim(&self.model, &self.base, &states.position, &top);
            let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
            targets[self.joints.yaw] = Some(JointTarget::Position(n.yaw));
            targets[self.joints.pitch] = Some(JointTarget::Position(n.pitch));
            io.publish(OUT_COMMANDS, JointCommand { targets });
            io.publish(
                OUT_GAZE,
                GazeTarget {
                    point: h.top,
                    state: "GazeHand".into(),
                },
            );
            return Ok(());
        }
        let om = Self::where_is(
            objects,
            step.as_ref().and_then(|p| p.moving_object.as_ref()),
        );
        let oa = Self::where_is(objects, step.as_ref().and_then(|p| p.aimed_object.as_ref()));
        if oa.is_some() {
            self.oa_last = oa;
        }
        // With an object in the hand, or the body bent for the arm, the neck alone turns; looking
        // around with an object in the hand, it sweeps along the table where OA was last seen.
        let control = if holding || self.bent {
            &self.neck
        } else {
            &self.head
        };
        let (model, base, q) = (&self.model, &self.base, &states.position);
        let h = match (holding, self.oa_last.as_ref()) {
            (true, Some(near)) => control.sweep_near(&self.attention, model, base, q, near),
            _ => control.head_targets(&self.attention, model, base, q, om.as_ref(), oa.as_ref()),
        };
        let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
        targets[self.joints.yaw] = Some(JointTarget::Position(h.yaw));
        targets[self.joints.pitch] = Some(JointTarget::Position(h.pitch));
        if let (Some(w), Some(v)) = (self.joints.waist, h.waist) {
            targets[w] = Some(JointTarget::Position(v));
        }
        io.publish(OUT_COMMANDS, JointCommand { targets });
        let point = match state {
            GazeState::GazeOm => om,
            GazeState::GazeOa => oa,
            _ => None,
        };
        if let Some(p) = point {
            io.publish(
                OUT_GAZE,
                GazeTarget {
                    point: [p.x, p.y, p.z],
                    state: format!("{state:?}"),
                },
            );
        }
        Ok(())
    }
}
