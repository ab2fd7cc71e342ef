//! `behaviour-generation`: the behaviour generation module of iOA's Fig. 1, which carries out
//! the primitive behaviour DoC-MoT chose and reports how it went (for the sequencing).
//!
//! Carried out today:
//! - **approach** (section 3.2): the walking pattern generator ([`WalkingPattern`]) to the
//!   stance from which the procedure's target, where the tracker sees it, lies
//!   `[motion.approach] reach` ahead and to the grasping arm's side ([`Stance::to_reach`]),
//!   turning in place as it needs; the legs follow the pattern ([`Legs`]) and the pelvis is
//!   placed under the planned centre of mass. A walk, once begun, is finished before another
//!   behaviour is taken up: a biped cannot stop in mid-stride.
//! - **look around** is the gaze's (the `gaze` node sweeps the head).
//!
//! The other behaviours of Table 2 (bend body, grasp, move, tilt, pour) are reported `failed`
//! with "not carried out yet", once each time they are chosen: they are still to be wired.
//!
//! The right arm grasps, so the stance puts the target on the robot's right: the pour was
//! demonstrated with the right hand (see the README).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::config::ApproachConfig;
use crate::motion::legs::Legs;
use crate::motion::walking::{Gait, Stance, WalkingPattern};
use crate::msg::{
    BasePose, BehaviourState, BehaviourStatus, ChosenBehaviour, JointCommand, JointTarget, MsgType,
    Pose, RecalledTask, TrackedObjects,
};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The behaviour generation node's ports.
pub const BEHAVIOURS_SPEC: NodeSpec = NodeSpec {
    kind: "behaviour-generation",
    about: "iOA's behaviour generation: carries out the chosen primitive behaviour (approach: \
            the walking pattern to a stance within reach of the target) and reports its status",
    inputs: &[
        Port::new("behaviour", MsgType::ChosenBehaviour),
        Port::new("task", MsgType::RecalledTask),
        Port::new("objects", MsgType::TrackedObjects),
        Port::new("base", MsgType::BasePose),
    ],
    outputs: &[
        Port::new("commands", MsgType::JointCommand),
        Port::new("base", MsgType::BasePose),
        Port::new("status", MsgType::BehaviourStatus),
    ],
};

const IN_BEHAVIOUR: usize = 0;
const IN_TASK: usize = 1;
const IN_OBJECTS: usize = 2;
const IN_BASE: usize = 3;
const OUT_COMMANDS: usize = 0;
const OUT_BASE: usize = 1;
const OUT_STATUS: usize = 2;

/// A stance closer than this to the goal (m, and a tenth of it in rad) is already there.
const ARRIVED_M: f64 = 0.02;

/// A target that moved farther than this since the robot walked to it is walked to again (m).
const REPLAN_M: f64 = 0.05;

/// A walk being carried out.
struct Walk {
    pattern: WalkingPattern,
    /// The floor frame the pattern plans in: the stance it started from.
    floor: Isometry3<f64>,
    goal: Stance,
    procedure: String,
}

/// The behaviour generation node.
pub struct BehavioursNode {
    legs: Legs,
    gait: Gait,
    /// Where the target should be from the stance (ahead, left; m).
    reach: [f64; 2],
    dt: f64,
    dofs: usize,
    /// Where the robot stands (world): from the measured base pose until it first walks, then
    /// where its walks ended.
    stance: Option<Stance>,
    walk: Option<Walk>,
    task: Option<RecalledTask>,
    /// The (procedure, behaviour) last reported, so that a choice is reported once.
    reported: Option<(String, String)>,
    /// Where the target was when the robot last set out to approach it.
    approached: Option<[f64; 3]>,
}

impl BehavioursNode {
    /// Behaviours for a robot of `dofs` joints walking on `legs`, every `dt` seconds (the link
    /// cycle), with the approach's `config`.
    pub fn new(legs: Legs, config: &ApproachConfig, dt: f64, dofs: usize) -> Self {
        Self {
            legs,
            gait: config.gait(),
            // The right arm grasps: the target on the right.
            reach: [config.reach[0], -config.reach[1]],
            dt,
            dofs,
            stance: None,
            walk: None,
            task: None,
            reported: None,
            approached: None,
        }
    }

    /// Where the tracker sees `procedure`'s target, and its class.
    fn target_of(&self, io: &Io<'_>, procedure: &str) -> Option<[f64; 3]> {
        let step = self
            .task
            .as_ref()?
            .procedures
            .iter()
            .find(|p| p.procedure == procedure)?;
        let class = step.target()?;
        Some(
            io.latest::<TrackedObjects>(IN_OBJECTS)?
                .best(class)?
                .position,
        )
    }

    fn status(
        io: &mut Io<'_>,
        procedure: &str,
        behaviour: &str,
        state: BehaviourState,
        detail: String,
    ) {
        tracing::info!(t_s = io.now().secs(), procedure, behaviour, ?state, %detail, "behaviour");
        io.publish(
            OUT_STATUS,
            BehaviourStatus {
                stamp_us: io.now().us(),
                procedure: procedure.to_string(),
                behaviour: behaviour.to_string(),
                state,
                detail,
            },
        );
    }

    /// Begins the approach for `procedure`, or says why it cannot.
    fn begin_approach(
        &mut self,
        io: &mut Io<'_>,
        procedure: &str,
        here: Stance,
    ) -> Result<(), NodeError> {
        let step = self
            .task
            .as_ref()
            .and_then(|t| t.procedures.iter().find(|p| p.procedure == procedure));
        let class = step.and_then(|s| s.target());
        let target = class.and_then(|c| io.latest::<TrackedObjects>(IN_OBJECTS)?.best(c));
        let Some(target) = target else {
            let what = class.map_or("no target".to_string(), |c| format!("no {c} is tracked"));
            Self::status(
                io,
                procedure,
                "approach",
                BehaviourState::Failed,
                format!("nothing to approach: {what}"),
            );
            return Ok(());
        };
        let p = target.position;
        let goal = here.to_reach([p[0], p[1]], self.reach);
        let rel = here.relative(&goal);
        if rel.x.hypot(rel.y) < ARRIVED_M && rel.yaw.abs() < ARRIVED_M * 0.1 {
            Self::status(
                io,
                procedure,
                "approach",
                BehaviourState::Done,
                "already standing within reach".into(),
            );
            return Ok(());
        }
        let pattern = WalkingPattern::to(rel, self.gait, self.legs.com_height(), self.dt)
            .map_err(|e| NodeError(format!("the approach cannot be walked: {e}")))?;
        let steps = pattern.steps.len() - 2;
        Self::status(
            io,
            procedure,
            "approach",
            BehaviourState::Running,
            format!(
                "walking to ({:.2}, {:.2}) facing {:.0} deg, {steps} steps, for the {} at \
                 ({:.2}, {:.2})",
                goal.x,
                goal.y,
                goal.yaw.to_degrees(),
                target.class,
                p[0],
                p[1]
            ),
        );
        self.walk = Some(Walk {
            pattern,
            floor: Isometry3::from_parts(
                Translation3::new(here.x, here.y, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), here.yaw),
            ),
            goal,
            procedure: procedure.to_string(),
        });
        Ok(())
    }

    /// One link cycle of the walk; `true` while it goes on.
    fn walk_on(&mut self, io: &mut Io<'_>) -> bool {
        let Some(walk) = self.walk.as_mut() else {
            return false;
        };
        let Some(s) = walk.pattern.step() else {
            let (goal, procedure) = (walk.goal, walk.procedure.clone());
            self.walk = None;
            self.stance = Some(goal);
            Self::status(
                io,
                &procedure,
                "approach",
                BehaviourState::Done,
                format!(
                    "stood at ({:.2}, {:.2}) facing {:.0} deg",
                    goal.x,
                    goal.y,
                    goal.yaw.to_degrees()
                ),
            );
            return false;
        };
        let pose = self.legs.pose(&s);
        io.publish(
            OUT_BASE,
            BasePose {
                stamp_us: io.now().us(),
                pose: Pose::from(&(walk.floor * pose.pelvis)),
            },
        );
        let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
        for &(d, v) in &pose.joints {
            targets[d] = Some(JointTarget::Position(v));
        }
        io.publish(OUT_COMMANDS, JointCommand { targets });
        true
    }
}

impl Node for BehavioursNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if io.fresh(IN_TASK) {
            self.task = io.latest::<RecalledTask>(IN_TASK).cloned();
        }
        if self.stance.is_none() {
            if let Some(b) = io.latest::<BasePose>(IN_BASE) {
                let iso: Isometry3<f64> = (&b.pose).into();
                let (_, _, yaw) = iso.rotation.euler_angles();
                self.stance = Some(Stance::new(iso.translation.x, iso.translation.y, yaw));
            }
        }
        if self.walk_on(io) {
            return Ok(());
        }
        let Some(chosen) = io.latest::<ChosenBehaviour>(IN_BEHAVIOUR).cloned() else {
            return Ok(());
        };
        match chosen.behaviour.as_str() {
            // The gaze node carries it out.
            "look-around" => {}
            "approach" => {
                let key = (chosen.procedure.clone(), chosen.behaviour.clone());
                let target = self.target_of(io, &chosen.procedure);
                // Once walked for, an approach is walked again only if its target moved.
                let moved = match (self.approached, target) {
                    (Some(a), Some(t)) => (Vector3::from(a) - Vector3::from(t)).norm() > REPLAN_M,
                    _ => true,
                };
                if self.reported.as_ref() != Some(&key) || moved {
                    if let Some(here) = self.stance {
                        self.approached = target;
                        self.begin_approach(io, &chosen.procedure, here)?;
                        self.walk_on(io);
                    }
                }
            }
            other => {
                let key = (chosen.procedure.clone(), other.to_string());
                if self.reported.as_ref() != Some(&key) {
                    Self::status(
                        io,
                        &chosen.procedure,
                        other,
                        BehaviourState::Failed,
                        format!("the {other} behaviour is not carried out yet"),
                    );
                }
                self.reported = Some(key);
                return Ok(());
            }
        }
        self.reported = Some((chosen.procedure.clone(), chosen.behaviour.clone()));
        Ok(())
    }
}
