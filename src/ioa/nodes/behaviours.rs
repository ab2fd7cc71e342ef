//! `behaviour-generation`: the behaviour generation module of iOA's Fig. 1, which carries out
//! the primitive behaviour DoC-MoT chose and reports how it went (for the sequencing).
//!
//! Carried out today:
//! - **approach** (section 3.2): the walking pattern generator ([`WalkingPattern`]) to the
//!   stance from which the procedure's target, where the tracker sees it, lies
//!   `[motion.approach] reach` ahead and to the grasping arm's side, turning in place as it
//!   needs; the legs follow the pattern ([`Legs`]) and the pelvis is placed under the planned
//!   centre of mass. The stance backs off to keep the perceived table clear of the body, and
//!   of the headings that do so the one that leaves the target nearest reach is taken
//!   ([`Stance::to_reach_clear_of`]); the grasping arm is carried raised
//!   (`[motion.approach] carry`). A walk, once begun, is finished before another behaviour is
//!   taken up: a biped cannot stop in mid-stride.
//! - **grasp** (section 3.2, Fig. 4): the closer arm by RRT* around the perceived table and
//!   objects to a pre-grasp, straight in, and the fingers closed until they touch; done when the
//!   body reports the hand holds the object ([`super::grasping`]).
//! - **move**, **tilt** and **pour** with the held object, and the put-down procedure's move
//!   (back where it was taken, set down, let go; [`super::manipulating`]). While a hand holds
//!   something, where the measured joints put it is published each cycle ([`HeldObject`]).
//! - **look around** is the gaze's (the `gaze` node sweeps the head).
//!
//! - **bend body** (Table 2, b3): the upper body turned at the waist so that an arm's shoulder
//!   comes as near the target as the waist allows ([`waist_towards`]; Mybot-KSR's one waist DOF
//!   is a yaw, so the body turns rather than bends forward: see there), along a minimum-jerk
//!   profile. It fails, saying so, when no turn brings a shoulder nearer.
//!
//! When the body reports a safe hold (a CAN node stopped answering, [`Fault::SafeHold`]), no
//! behaviour can be carried out any more: the node ends the run, naming the node the body
//! gave as the reason.
//!
//! The right arm grasps, so the stance puts the target on the robot's right: the pour was
//! demonstrated with the right hand (see docs/simulated.md).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::grasping::{Grasp, GraspInput, Step};
use super::manipulating::{Act, Carry, Holding, Pour, PourPhases, Press, Tipping};
use crate::config::{ApproachConfig, CarryConfig, GraspConfig, PourConfig};
use crate::motion::bend::{Bend, waist_towards};
use crate::motion::learned::LearnedMotion;
use crate::motion::legs::Legs;
use crate::motion::planning::rrt_star::RrtStarSettings;
use crate::motion::walking::{Foot, Gait, Stance, WalkingPattern, distance_to_segment};
use crate::msg::{
    BasePose, BehaviourState, BehaviourStatus, ChosenBehaviour, Fault, FaultEvent, Footstep,
    Footsteps, GripState, HandAction, HandCommand, HeldObject, JointCommand, JointStates,
    JointTarget, MsgType, Pose, RecalledTask, TableScene, TrackedObjects, Zmp,
};
use crate::robot::RobotSpec;
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// A tracked object within this of where the hand let go of an object of its class is that
/// object (m, across).
const PLACED_SEEN_M: f64 = 0.05;

/// A held object within this of the height a lift before walking would bring it to is lifted
/// enough (m).
const LIFTED_M: f64 = 0.01;

/// How long after a walk ended an approach still chosen for the same target means the target
/// is out of reach from the stance the approach finds (s): DoC-MoT sees the new stance within
/// a few cycles.
const STILL_FAR_S: f64 = 2.0;

/// The cell of the table top seen that the approach keeps one point of (m), and how many
/// cells it keeps (a 5 m by 5 m table).
const TABLE_CELL_M: f64 = 0.05;
const MAX_TABLE_CELLS: usize = 10_000;

/// The behaviour generation node's ports.
pub const BEHAVIOURS_SPEC: NodeSpec = NodeSpec {
    kind: "behaviour-generation",
    about: "iOA's behaviour generation: carries out the chosen primitive behaviour (approach: \
            the walking pattern to a stance within reach of the target; grasp: RRT* to a \
            pre-grasp, in, the hand closed until it holds; move and put down: the held object \
            carried upright; tilt and pour: the learned pour, morphed) and reports its status; \
            publishes the grasp's RRT* path, the walk's footsteps and its ZMP",
    inputs: &[
        Port::new("behaviour", MsgType::ChosenBehaviour),
        Port::new("task", MsgType::RecalledTask),
        Port::new("objects", MsgType::TrackedObjects),
        Port::new("base", MsgType::BasePose),
        Port::new("states", MsgType::JointStates),
        Port::new("grip", MsgType::GripState),
        Port::new("scene", MsgType::TableScene),
        Port::new("faults", MsgType::FaultEvent),
    ],
    outputs: &[
        Port::new("commands", MsgType::JointCommand),
        Port::new("base", MsgType::BasePose),
        Port::new("status", MsgType::BehaviourStatus),
        Port::new("hands", MsgType::HandCommand),
        Port::new("held", MsgType::HeldObject),
        Port::new("plan", MsgType::Trajectory),
        Port::new("footsteps", MsgType::Footsteps),
        Port::new("zmp", MsgType::Zmp),
    ],
};

const IN_BEHAVIOUR: usize = 0;
const IN_TASK: usize = 1;
const IN_OBJECTS: usize = 2;
const IN_BASE: usize = 3;
const IN_STATES: usize = 4;
const IN_GRIP: usize = 5;
const IN_SCENE: usize = 6;
const IN_FAULTS: usize = 7;
const OUT_COMMANDS: usize = 0;
const OUT_BASE: usize = 1;
const OUT_STATUS: usize = 2;
const OUT_HANDS: usize = 3;
const OUT_HELD: usize = 4;
const OUT_PLAN: usize = 5;
const OUT_FOOTSTEPS: usize = 6;
const OUT_ZMP: usize = 7;

/// The settings of the behaviours with an object in the hand, and the learned pour.
pub struct Manipulation {
    /// Move and put down.
    pub carry: CarryConfig,
    /// Tilt and pour.
    pub pour: PourConfig,
    /// Push down.
    pub push: crate::config::PushConfig,
    /// The pour learned from the demonstrations (columns x, y, z, tilt: the bottle's mouth
    /// relative to the bowl, and its tilt).
    pub motion: LearnedMotion,
}

/// A manipulation being carried out.
enum Manip {
    Carry(Carry),
    Pour(Pour),
    Press(Press),
}

/// A stance closer than this to the goal (m, and a tenth of it in rad) is already there.
const ARRIVED_M: f64 = 0.02;

/// How far from the held object's axis what the camera sees is taken for the hand holding it
/// (m): the palm and fingers around a bottle.
const HAND_REACH_M: f64 = 0.08;

/// A target that moved farther than this since the robot walked to it is walked to again (m).
const REPLAN_M: f64 = 0.05;

/// A walk being carried out.
struct Walk {
    pattern: WalkingPattern,
    /// The floor frame the pattern plans in: the stance it started from.
    floor: Isometry3<f64>,
    goal: Stance,
    procedure: String,
    /// When it began, and the carried arm's joints then.
    t0: f64,
    arm_from: Vec<f64>,
}

/// How long the arm takes to reach its carrying posture (s).
const CARRY_S: f64 = 1.0;

/// How fast the waist turns the upper body when bending (rad/s, on average).
const BEND_RAD_PER_S: f64 = 0.5;

/// A bend of the body being carried out.
struct Bending {
    procedure: String,
    t0: f64,
    from: f64,
    bend: Bend,
    duration: f64,
    /// What it does, for its done status.
    what: String,
}

/// The behaviour generation node.
pub struct BehavioursNode {
    spec: RobotSpec,
    grasp_config: GraspConfig,
    rrt: RrtStarSettings,
    seed: u64,
    grasp: Option<(String, Grasp)>,
    /// The table top last perceived (points on it, world).
    table: Option<Vec<[f64; 3]>>,
    /// Every part of the table top seen so far (world x, y, one point per 5 cm cell): where
    /// the body may not stand. The table does not move; the latest scene sees only the part
    /// of it in view.
    table_seen: std::collections::BTreeSet<(i64, i64)>,
    legs: Legs,
    gait: Gait,
    /// Where the target should be from the stance (ahead, left; m).
    reach: [f64; 2],
    /// The table's clearance ahead of the stance, and the body's half width (m).
    table_clearance: f64,
    body_half_width: f64,
    /// The grasping arm's posture while walking.
    carry: Vec<(usize, f64)>,
    dt: f64,
    dofs: usize,
    /// Where the robot stands (world): from the measured base pose until it first walks, then
    /// where its walks ended.
    stance: Option<Stance>,
    walk: Option<Walk>,
    task: Option<RecalledTask>,
    /// The recalled task's put downs seen to go onto (into) the aimed object: once seen so,
    /// they stay so while the task runs (the aimed object seen from another stance, or partly
    /// hidden by the held one, may look narrower than the demonstrations' positions over it).
    onto: Vec<String>,
    /// The (procedure, behaviour) last reported, so that a choice is reported once.
    reported: Option<(String, String)>,
    /// Where the target was when the robot last set out to approach it.
    approached: Option<[f64; 3]>,
    /// When the last walk ended (s): an approach chosen again long after it, for a target that
    /// has not moved, cannot be walked for.
    walked_at: Option<f64>,
    /// Grasps begun for the procedure being served.
    grasps: usize,
    /// The (procedure, behaviour) last done: not begun again (the sequencing moves on).
    done: Option<(String, String)>,
    manipulation: Manipulation,
    phases: PourPhases,
    /// What the hand holds, since the grasp.
    holding: Option<Holding>,
    /// The manipulation being carried out, for (procedure, behaviour).
    manip: Option<(String, String, Manip)>,
    /// How the held bottle tips, once it has tipped.
    tipping: Option<Tipping>,
    /// The waist's DOF (bend body turns it).
    waist: Option<usize>,
    bending: Option<Bending>,
    /// The hand that last held something (push down presses with it).
    last_hand: Option<String>,
    /// What the hand last let go of, and where its top was then (world, from the measured
    /// joints): where it stands, though the camera may see little of it (in a slot, say).
    placed: Option<(String, Vector3<f64>)>,
    /// Where the robot stood when a behaviour could not be done from there, by procedure and
    /// behaviour, and how many approaches it had made then.
    failed_at: Vec<(String, String, Stance, usize)>,
    /// How many approaches (walks, or finding itself within reach already) it has made.
    walks: usize,
}

/// The procedure that sets the held object down.
const PUT_DOWN: &str = "put-down";
/// The behaviour (and the procedure) that pushes an object down.
const PUSH_DOWN: &str = "push-down";

/// The most grasps tried for one procedure before the behaviour generation gives up on it.
const MAX_GRASPS: usize = 3;

impl BehavioursNode {
    /// Behaviours for the robot `spec` walking on `legs`, every `dt` seconds (the link cycle),
    /// with the approach's, the grasp's and the manipulations' settings; `seed` seeds the
    /// planner. An error names a `carry` joint the robot does not have, or a value beyond its
    /// limits, or a learned pour that never tips.
    pub fn new(
        spec: RobotSpec,
        legs: Legs,
        config: &ApproachConfig,
        grasp: (&GraspConfig, &RrtStarSettings),
        manipulation: Manipulation,
        dt: f64,
        seed: u64,
    ) -> Result<Self, String> {
        let phases = PourPhases::of(&manipulation.motion).ok_or(
            "the learned pour never tips the bottle (its tilt column does not rise and fall)",
        )?;
        let dofs = spec.dof_count();
        let carry = config
            .carry
            .iter()
            .map(|(name, &v)| {
                let d = spec.dof(name).ok_or_else(|| {
                    format!("[motion.approach] carry: the robot has no joint '{name}'")
                })?;
                let l = spec.model.dof_joint(d).limit;
                if !(v.is_finite() && v >= l.lower && v <= l.upper) {
                    return Err(format!(
                        "[motion.approach] carry: {name} = {v} is outside its limits [{}, {}]",
                        l.lower, l.upper
                    ));
                }
                Ok((d, v))
            })
            .collect::<Result<_, String>>()?;
        Ok(Self {
            spec,
            grasp_config: grasp.0.clone(),
            rrt: *grasp.1,
            seed,
            grasp: None,
            table: None,
            table_seen: std::collections::BTreeSet::new(),
            legs,
            gait: config.gait(),
            // The right arm grasps: the target on the right.
            reach: [config.reach[0], -config.reach[1]],
            table_clearance: config.table_clearance,
            body_half_width: config.body_half_width,
            carry,
            dt,
            dofs,
            stance: None,
            walk: None,
            task: None,
            onto: Vec::new(),
            reported: None,
            approached: None,
            walked_at: None,
            grasps: 0,
            done: None,
            manipulation,
            phases,
            holding: None,
            manip: None,
            tipping: None,
            waist: None,
            bending: None,
            last_hand: None,
            placed: None,
            failed_at: Vec::new(),
            walks: 0,
        })
    }

    /// The behaviours with bend body turning the waist DOF `waist` (without one, bend body
    /// fails saying the robot has no waist).
    pub fn with_waist(mut self, waist: Option<usize>) -> Self {
        self.waist = waist;
        self
    }

    /// Begins bending the body for `procedure`'s target, or reports why it cannot.
    fn begin_bend(&mut self, io: &mut Io<'_>, procedure: &str) {
        let fail = |io: &mut Io<'_>, why: String| {
            Self::status(io, procedure, "bend-body", BehaviourState::Failed, why);
        };
        let Some(waist) = self.waist else {
            return fail(io, "the robot has no waist to bend".into());
        };
        let (Some(target), Some(states)) = (
            self.target_of(io, procedure),
            io.latest::<JointStates>(IN_STATES).cloned(),
        ) else {
            return fail(
                io,
                "the target is not tracked, or no joint states yet".into(),
            );
        };
        let target = nalgebra::Point3::from(target);
        let model = &self.spec.model;
        let best = self
            .spec
            .arms
            .iter()
            .filter_map(|arm| {
                let shoulder = model.dof_joint(*arm.dofs.first()?).child;
                let b = waist_towards(
                    model,
                    &self.spec.base_pose,
                    &states.position,
                    waist,
                    shoulder,
                    &target,
                )?;
                Some((arm.name.clone(), b))
            })
            .min_by(|a, b| a.1.to_m.total_cmp(&b.1.to_m));
        let Some((arm, bend)) = best else {
            return fail(
                io,
                "no turn of the waist brings a shoulder nearer the target".into(),
            );
        };
        let from = states.position[waist];
        let duration = ((bend.waist - from).abs() / BEND_RAD_PER_S).max(0.5);
        let what = format!(
            "the upper body turned {:.0} deg at the waist: the {arm} shoulder {:.2} m from the \
             target, from {:.2} m",
            (bend.waist - from).to_degrees(),
            bend.to_m,
            bend.from_m
        );
        Self::status(
            io,
            procedure,
            "bend-body",
            BehaviourState::Running,
            format!(
                "turning the upper body {:.0} deg at the waist towards the target at ({:.2}, \
                 {:.2}, {:.2}), {duration:.1} s",
                (bend.waist - from).to_degrees(),
                target.x,
                target.y,
                target.z
            ),
        );
        self.bending = Some(Bending {
            procedure: procedure.to_string(),
            t0: io.now().secs(),
            from,
            bend,
            duration,
            what,
        });
    }

    /// One link cycle of a bend; `true` while it goes on, or when it ended this cycle.
    fn bend_on(&mut self, io: &mut Io<'_>) -> bool {
        let (Some(b), Some(waist)) = (self.bending.as_ref(), self.waist) else {
            return false;
        };
        let u = (io.now().secs() - b.t0) / b.duration;
        let v = b.from + (b.bend.waist - b.from) * crate::motion::learned::profile::min_jerk(u);
        let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
        targets[waist] = Some(JointTarget::Position(v));
        io.publish(OUT_COMMANDS, JointCommand { targets });
        if u >= 1.0 {
            let (procedure, what) = (b.procedure.clone(), b.what.clone());
            self.bending = None;
            self.done = Some((procedure.clone(), "bend-body".into()));
            Self::status(io, &procedure, "bend-body", BehaviourState::Done, what);
        }
        true
    }

    fn hand(io: &mut Io<'_>, hand: &str, action: HandAction) {
        io.publish(
            OUT_HANDS,
            HandCommand {
                hand: hand.to_string(),
                action,
            },
        );
    }

    /// Begins a grasp of `procedure`'s target, or reports why it cannot.
    fn begin_grasp(&mut self, io: &mut Io<'_>, procedure: &str) {
        self.grasps += 1;
        let fail = |io: &mut Io<'_>, why: String| {
            Self::status(io, procedure, "grasp", BehaviourState::Failed, why);
        };
        let class = self
            .task
            .as_ref()
            .and_then(|t| t.procedures.iter().find(|p| p.procedure == procedure))
            .and_then(|s| s.target().cloned());
        let Some(objects) = io.latest::<TrackedObjects>(IN_OBJECTS).cloned() else {
            return fail(io, "nothing is tracked".into());
        };
        let Some(target) = class.as_deref().and_then(|c| objects.best(c)) else {
            return fail(
                io,
                format!("no {} is tracked", class.as_deref().unwrap_or("target")),
            );
        };
        let (Some(table), Some(states), Some(base)) = (
            self.table.clone(),
            io.latest::<JointStates>(IN_STATES).cloned(),
            io.latest::<BasePose>(IN_BASE).cloned(),
        ) else {
            return fail(
                io,
                "no table, joint states or base pose perceived yet".into(),
            );
        };
        let mut spec = self.spec.clone();
        spec.base_pose = (&base.pose).into();
        let others = objects
            .objects
            .iter()
            .filter(|o| o.id != target.id)
            .collect();
        let input = GraspInput {
            spec: &spec,
            q: &states.position,
            target,
            others,
            table: &table,
        };
        let t = io.now().secs();
        let seed = self.seed.wrapping_add(self.grasps as u64);
        match Grasp::begin(&input, &self.grasp_config, &self.rrt, t, seed) {
            Ok(mut g) => {
                if let Some(plan) = g.take_planned() {
                    io.publish(OUT_PLAN, plan);
                }
                let p = target.position;
                Self::hand(io, &g.hand, HandAction::Open);
                Self::status(
                    io,
                    procedure,
                    "grasp",
                    BehaviourState::Running,
                    format!(
                        "the {} arm to the {} at ({:.2}, {:.2}, {:.2}), by RRT* around the table \
                         and {} other objects",
                        g.hand,
                        target.class,
                        p[0],
                        p[1],
                        p[2],
                        objects.objects.len() - 1
                    ),
                );
                self.grasp = Some((procedure.to_string(), g));
            }
            // No arm configuration holds the object from this stance (it does not reach, or
            // only through the robot or the scene): moving may help.
            Err(e) => self.cannot_from_here(io, procedure, "grasp", e),
        }
    }

    /// One link cycle of a grasp; `true` while it goes on, or when it ended this cycle (its
    /// status is then the cycle's news: the sequencing must hear it before anything else).
    fn grasp_on(&mut self, io: &mut Io<'_>) -> bool {
        let Some((procedure, g)) = self.grasp.as_mut() else {
            return false;
        };
        let Some(states) = io.latest::<JointStates>(IN_STATES) else {
            return true;
        };
        let q_arm: Vec<f64> = g.dofs.iter().map(|&d| states.position[d]).collect();
        let grip = io.latest::<GripState>(IN_GRIP).cloned();
        let t = io.now().secs();
        let step = g.step(
            t,
            &q_arm,
            grip.as_ref(),
            &self.grasp_config,
            &self.rrt,
            self.seed,
        );
        if let Some(plan) = g.take_planned() {
            io.publish(OUT_PLAN, plan);
        }
        let (procedure, hand, dofs) = (procedure.clone(), g.hand.clone(), g.dofs.clone());
        match step {
            Step::Arm(q) => {
                let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
                for (&d, &v) in dofs.iter().zip(&q) {
                    targets[d] = Some(JointTarget::Position(v));
                }
                io.publish(OUT_COMMANDS, JointCommand { targets });
                true
            }
            Step::Close => {
                Self::hand(io, &hand, HandAction::Close);
                true
            }
            Step::Open => {
                Self::hand(io, &hand, HandAction::Open);
                true
            }
            Step::Held => {
                let mut detail = format!("the {hand} hand holds what it closed on");
                if let Some((_, g)) = self.grasp.as_ref() {
                    self.holding = Some(Holding::from_grasp(g));
                    self.placed = None;
                    for (first, last, switches) in g.improvements() {
                        detail.push_str(&format!(
                            "; the path to the pre-grasp {first:.2} rad when the arm set out, \
                             {last:.2} rad as improved while it moved ({switches} switches)"
                        ));
                    }
                }
                self.tipping = None;
                self.grasp = None;
                self.grasps = 0;
                self.done = Some((procedure.clone(), "grasp".into()));
                Self::status(io, &procedure, "grasp", BehaviourState::Done, detail);
                true
            }
            Step::Failed(why) => {
                self.grasp = None;
                Self::hand(io, &hand, HandAction::Open);
                Self::status(io, &procedure, "grasp", BehaviourState::Failed, why);
                true
            }
        }
    }

    /// Publishes where the held object is, while a hand holds one.
    fn report_held(&self, io: &mut Io<'_>) {
        let (Some(h), Some(states)) = (&self.holding, io.latest::<JointStates>(IN_STATES)) else {
            return;
        };
        let Ok((top, axis)) = h.estimate(&self.spec, &states.position) else {
            return;
        };
        let msg = HeldObject {
            stamp_us: io.now().us(),
            hand: h.hand.clone(),
            class: h.class.clone(),
            top: top.into(),
            axis: axis.into(),
            origin: h.origin.into(),
            height: h.held.height(),
        };
        io.publish(OUT_HELD, msg);
    }

    /// Begins `behaviour` (move, tilt or pour) with the held object for `procedure`, or
    /// reports why it cannot.
    fn begin_manip(&mut self, io: &mut Io<'_>, procedure: &str, behaviour: &str) {
        let fail = |io: &mut Io<'_>, why: String| {
            Self::status(io, procedure, behaviour, BehaviourState::Failed, why);
        };
        let Some(holding) = self.holding.clone() else {
            return fail(
                io,
                format!("{behaviour} needs an object in the hand; none is held"),
            );
        };
        let Some(states) = io.latest::<JointStates>(IN_STATES).cloned() else {
            return fail(io, "no joint states yet".into());
        };
        let objects = io.latest::<TrackedObjects>(IN_OBJECTS).cloned();
        let aimed = self.target_of(io, procedure).map(Vector3::from);
        let t = io.now().secs();
        let m = &self.manipulation;
        let begun = match behaviour {
            "move" => {
                // A put down sets the object down where it was taken, or on (into) the aimed
                // object as the demonstrations did: its bottom just over the seen top.
                let onto = procedure == PUT_DOWN
                    && self
                        .step_of(procedure)
                        .is_some_and(|s| self.puts_onto(io, s));
                // A move brings its bottom over the aimed object's seen top.
                let aimed_seen = self
                    .step_of(procedure)
                    .and_then(|s| s.aimed_object.as_ref())
                    .and_then(|c| objects.as_ref()?.best(c));
                // The aimed object's footprint (centre across, radius): what is seen standing
                // in it, for a put down onto it, is it, misnamed in part, or what the held
                // object is set on with it.
                let aimed_footprint = aimed_seen.map(|o| {
                    (
                        Vector3::from(o.position).xy(),
                        o.half_extents[1].max(o.half_extents[2]),
                    )
                });
                let aimed_top = aimed_seen.map(|o| Vector3::from(o.top()));
                let h = holding.held.height();
                let goal = if procedure == PUT_DOWN && !onto {
                    Some(holding.origin + Vector3::z() * m.carry.set_down_m)
                } else if onto {
                    aimed_top.map(|t| t + Vector3::z() * (h + m.carry.set_down_m))
                } else {
                    aimed_top.map(|t| t + Vector3::z() * (h + m.carry.clearance_m))
                };
                let Some(goal) = goal else {
                    return fail(io, "the aimed object is not tracked".into());
                };
                // Obstacles: what is seen, but the held object, and whatever is seen where the
                // hand holds it (the camera looking at the hand sees the hand and the bottle as
                // an object of some class).
                let in_hand = holding.estimate(&self.spec, &states.position).ok();
                let by_the_hand = |o: &crate::msg::TrackedObject| {
                    in_hand.is_some_and(|(top, axis)| {
                        let p = Vector3::from(o.position) - top;
                        let along = (-p.dot(&axis)).clamp(0.0, holding.held.height());
                        (p + axis * along).norm() < holding.radius + HAND_REACH_M
                    })
                };
                // Nor what was last seen touching a hand: it was held (a part of the held
                // object the fingers hid the rest of), and moves with the hand.
                // Nor, for a put down onto the aimed object, that object (nor what is seen
                // standing in its footprint): the held one is set down on its seen top, which
                // the carry's check would call a hit, and the carry comes down onto it from
                // straight above.
                let others: Vec<&crate::msg::TrackedObject> = objects
                    .iter()
                    .flat_map(|o| &o.objects)
                    .filter(|o| o.class != holding.class && !by_the_hand(o) && o.touching.is_none())
                    .filter(|o| {
                        !(onto
                            && aimed_footprint.is_some_and(|(c, r)| {
                                (Vector3::from(o.position).xy() - c).norm() < r
                            }))
                    })
                    .collect();
                let table = self.table.clone().unwrap_or_default();
                Carry::begin(
                    &holding,
                    &self.spec,
                    &states.position,
                    goal,
                    &m.carry,
                    (&table, &others),
                    procedure == PUT_DOWN,
                    (t, self.dt),
                )
                .map(|c| {
                    let what = format!(
                        "carrying the {} upright, its top to ({:.2}, {:.2}, {:.2}), {:.1} s",
                        holding.class,
                        goal.x,
                        goal.y,
                        goal.z,
                        c.duration()
                    );
                    (Manip::Carry(c), what)
                })
            }
            _ => {
                let Some(bowl) = aimed else {
                    return fail(io, "the aimed object is not tracked".into());
                };
                let ph = self.phases;
                // The tipping chooses how to tip so that the righting can follow it. A tilt
                // that is a procedure of its own (watering: no pour follows it) plays the
                // whole learned motion, tipping and righting.
                let (part, about, then) = if behaviour == "tilt" && procedure == "tilt" {
                    ((ph.tip, ph.end), None, None)
                } else if behaviour == "tilt" {
                    ((ph.tip, ph.steepest), None, Some((ph.steepest, ph.end)))
                } else {
                    ((ph.steepest, ph.end), self.tipping, None)
                };
                let yaw = self.spec.base_pose.rotation.euler_angles().2;
                Pour::begin(
                    &holding,
                    &self.spec,
                    &states.position,
                    &m.motion,
                    part,
                    (bowl, yaw),
                    about,
                    then,
                    (t, &m.pour),
                )
                .map(|p| {
                    self.tipping = Some(p.tipping());
                    let what = format!(
                        "the learned pour's {} phase of the {}, morphed over the aimed object at \
                         ({:.2}, {:.2}, {:.2}), the mouth held {:.1} cm short of it the way it \
                         tips, {:.1} s",
                        if behaviour == "tilt" {
                            "tipping"
                        } else {
                            "holding and righting"
                        },
                        holding.class,
                        bowl.x,
                        bowl.y,
                        bowl.z,
                        p.tipping().lead * 100.0,
                        p.duration()
                    );
                    (Manip::Pour(p), what)
                })
            }
        };
        match begun {
            Ok((m, what)) => {
                Self::status(io, procedure, behaviour, BehaviourState::Running, what);
                self.manip = Some((procedure.to_string(), behaviour.to_string(), m));
            }
            // Out of reach from where the robot stands: DoC-MoT chooses another behaviour
            // (approach: the robot walks, the object in its hand).
            Err(e) if e.out_of_reach => self.cannot_from_here(io, procedure, behaviour, e.why),
            Err(e) => fail(io, e.why),
        }
    }

    /// Begins pushing down `procedure`'s moving object (the toast's bread, its lever under it),
    /// or reports why it cannot: with the hand that last held something, else the arm whose
    /// shoulder is nearest the object.
    fn begin_push(&mut self, io: &mut Io<'_>, procedure: &str) {
        let fail = |io: &mut Io<'_>, why: String| {
            Self::status(io, procedure, PUSH_DOWN, BehaviourState::Failed, why);
        };
        if self.holding.is_some() {
            return fail(
                io,
                "push down needs a free hand; this one still holds something".into(),
            );
        }
        let (Some(step), Some(states)) = (
            self.step_of(procedure).cloned(),
            io.latest::<JointStates>(IN_STATES).cloned(),
        ) else {
            return fail(io, "no task or no joint states yet".into());
        };
        let om = step
            .moving_object
            .clone()
            .unwrap_or_else(|| "object".into());
        let Some((_, top)) = self.to_push(io, &om) else {
            return fail(io, format!("no {om} is tracked to push down"));
        };
        let model = &self.spec.model;
        let arm = self
            .last_hand
            .as_ref()
            .and_then(|h| self.spec.arms.iter().find(|a| &a.name == h))
            .or_else(|| {
                self.spec.arms.iter().min_by(|a, b| {
                    let d = |arm: &crate::robot::ArmSpec| {
                        arm.dofs.first().map_or(f64::INFINITY, |&d0| {
                            let l = model.dof_joint(d0).child;
                            let p = self.spec.base_pose * model.link_pose(&states.position, l);
                            (p.translation.vector - top).norm()
                        })
                    };
                    d(a).total_cmp(&d(b))
                })
            })
            .cloned();
        let Some(arm) = arm else {
            return fail(io, "the robot has no arm".into());
        };
        let t = io.now().secs();
        match Press::begin(
            &self.spec,
            &arm,
            &states.position,
            top,
            &self.manipulation.push,
            t,
        ) {
            Ok(p) => {
                Self::hand(io, &arm.name, HandAction::Close);
                Self::status(
                    io,
                    procedure,
                    PUSH_DOWN,
                    BehaviourState::Running,
                    format!(
                        "the closed {} hand down on the {}'s top at ({:.2}, {:.2}, {:.2}), {:.1} \
                         cm down, {:.1} s",
                        arm.name,
                        om,
                        top.x,
                        top.y,
                        top.z,
                        self.manipulation.push.depth_m * 100.0,
                        p.duration()
                    ),
                );
                self.manip = Some((
                    procedure.to_string(),
                    PUSH_DOWN.to_string(),
                    Manip::Press(p),
                ));
            }
            Err(e) if e.out_of_reach => self.cannot_from_here(io, procedure, PUSH_DOWN, e.why),
            Err(e) => fail(io, e.why),
        }
    }

    /// One link cycle of a manipulation; `true` while it goes on, or when it ended this cycle.
    fn manip_on(&mut self, io: &mut Io<'_>) -> bool {
        if let Some((procedure, behaviour, Manip::Press(p))) = self.manip.as_mut() {
            let (procedure, behaviour) = (procedure.clone(), behaviour.clone());
            let dofs = p.arm.dofs.clone();
            match p.step(io.now().secs()) {
                Act::Arm(q) => {
                    let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
                    for (&d, &v) in dofs.iter().zip(&q) {
                        targets[d] = Some(JointTarget::Position(v));
                    }
                    io.publish(OUT_COMMANDS, JointCommand { targets });
                }
                Act::Done(what) => {
                    self.manip = None;
                    self.done = Some((procedure.clone(), behaviour.clone()));
                    Self::status(io, &procedure, &behaviour, BehaviourState::Done, what);
                }
                Act::Failed(why) => {
                    self.manip = None;
                    Self::status(io, &procedure, &behaviour, BehaviourState::Failed, why);
                }
                Act::Open => {}
            }
            return true;
        }
        let (Some((procedure, behaviour, m)), Some(holding)) =
            (self.manip.as_mut(), self.holding.as_ref())
        else {
            return false;
        };
        let t = io.now().secs();
        let grip = io.latest::<GripState>(IN_GRIP).cloned();
        let (act, release) = match m {
            Manip::Carry(c) => (
                c.step(t, holding, grip.as_ref(), &self.manipulation.carry),
                c.releases(),
            ),
            Manip::Pour(p) => (p.step(t), false),
            Manip::Press(_) => unreachable!("a press is stepped above"),
        };
        let (procedure, behaviour) = (procedure.clone(), behaviour.clone());
        match act {
            Act::Arm(q) => {
                let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
                for (&d, &v) in holding.arm.dofs.iter().zip(&q) {
                    targets[d] = Some(JointTarget::Position(v));
                }
                io.publish(OUT_COMMANDS, JointCommand { targets });
            }
            Act::Open => {
                // Where the object is let go of: where its top is as the hand opens.
                let q = io
                    .latest::<JointStates>(IN_STATES)
                    .map(|s| s.position.clone());
                self.placed = q.and_then(|q| {
                    let (top, _) = holding.estimate(&self.spec, &q).ok()?;
                    Some((holding.class.clone(), top))
                });
                let hand = holding.hand.clone();
                Self::hand(io, &hand, HandAction::Open);
            }
            // The lift before a walk: the walk follows.
            Act::Done(_) if behaviour == "approach" => {
                self.manip = None;
                if let Some(here) = self.stance
                    && let Err(e) = self.begin_approach(io, &procedure, here)
                {
                    Self::status(io, &procedure, &behaviour, BehaviourState::Failed, e.0);
                }
            }
            Act::Done(what) => {
                self.manip = None;
                if release {
                    self.last_hand = self.holding.take().map(|h| h.hand);
                }
                self.done = Some((procedure.clone(), behaviour.clone()));
                Self::status(io, &procedure, &behaviour, BehaviourState::Done, what);
            }
            Act::Failed(why) => {
                self.manip = None;
                Self::status(io, &procedure, &behaviour, BehaviourState::Failed, why);
            }
        }
        true
    }

    /// Where `procedure`'s target is: where the tracker sees its object (OM for a grasp and a
    /// push down, OA otherwise), but for a put down that takes the held object back where it
    /// was taken ([`Self::puts_onto`]): there.
    fn target_of(&self, io: &Io<'_>, procedure: &str) -> Option<[f64; 3]> {
        let step = self.step_of(procedure)?;
        if procedure == PUT_DOWN
            && let Some(h) = &self.holding
            && !self.puts_onto(io, step)
        {
            return Some(h.origin.into());
        }
        if procedure == PUSH_DOWN {
            return self
                .to_push(io, step.moving_object.as_ref()?)
                .map(|(p, _)| p.into());
        }
        Some(
            io.latest::<TrackedObjects>(IN_OBJECTS)?
                .best(step.target()?)?
                .position,
        )
    }

    /// The object of class `class` a push down presses, as (where it is, its top), world: the
    /// one the hand last let go of, as the tracker sees it near where it was let go, or, where
    /// the camera sees too little of it to track (the bread down in a toaster's slot), where
    /// the hand let go of it; else the track of that class seen in the most frames.
    fn to_push(&self, io: &Io<'_>, class: &str) -> Option<(Vector3<f64>, Vector3<f64>)> {
        let objects = io.latest::<TrackedObjects>(IN_OBJECTS);
        let top = |o: &crate::msg::TrackedObject| (Vector3::from(o.position), o.top().into());
        if let Some((c, at)) = &self.placed
            && c == class
        {
            let seen = objects.and_then(|o| {
                o.objects
                    .iter()
                    .filter(|o| o.class == class)
                    .map(|o| (top(o), (Vector3::from(o.position) - at).xy().norm()))
                    .filter(|(_, d)| *d < PLACED_SEEN_M)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
            });
            return Some(seen.map_or((*at, *at), |(t, _)| t));
        }
        objects?.best(class).map(top)
    }

    /// The recalled task's step for `procedure`.
    fn step_of(&self, procedure: &str) -> Option<&crate::msg::ProcedureStep> {
        self.task
            .as_ref()?
            .procedures
            .iter()
            .find(|p| p.procedure == procedure)
    }

    /// Whether a put down sets the held object down on (or into) the aimed object, not back
    /// where it was taken ([`crate::msg::ProcedureStep::puts_onto`]).
    /// Once seen so, it stays so while the task runs ([`Self::onto`]).
    fn puts_onto(&self, io: &Io<'_>, step: &crate::msg::ProcedureStep) -> bool {
        self.onto.contains(&step.procedure)
            || io
                .latest::<TrackedObjects>(IN_OBJECTS)
                .is_some_and(|o| step.puts_onto(o))
    }

    /// Reports that `behaviour` failed for `procedure` because it cannot be done from where
    /// the robot stands: moving elsewhere may help (DoC-MoT then leaves it out until the
    /// situation changes). Failed so again where it already failed so (the approach brought the
    /// robot back to the same stance, the nearest it can stand), it cannot be done from
    /// anywhere the robot can stand: the run ends saying why.
    fn cannot_from_here(&mut self, io: &mut Io<'_>, procedure: &str, behaviour: &str, why: String) {
        let here = self.stance;
        let walked = self.walks;
        let again = here.is_some_and(|h| {
            self.failed_at.iter().any(|(p, b, s, w)| {
                p == procedure && b == behaviour && *w < walked && {
                    let r = s.relative(&h);
                    r.x.hypot(r.y) < REPLAN_M && r.yaw.abs() < 0.1
                }
            })
        });
        if again {
            io.request_stop(format!(
                "the task cannot be done from where the robot stands, nor from where it walked \
                 to for it: {behaviour} ({procedure}): {why}"
            ));
        }
        if let Some(h) = here {
            self.failed_at
                .push((procedure.to_string(), behaviour.to_string(), h, walked));
        }
        Self::report(io, procedure, behaviour, BehaviourState::Failed, why, true);
    }

    fn status(
        io: &mut Io<'_>,
        procedure: &str,
        behaviour: &str,
        state: BehaviourState,
        detail: String,
    ) {
        Self::report(io, procedure, behaviour, state, detail, false);
    }

    fn report(
        io: &mut Io<'_>,
        procedure: &str,
        behaviour: &str,
        state: BehaviourState,
        detail: String,
        from_here: bool,
    ) {
        tracing::info!(t_s = io.now().secs(), procedure, behaviour, ?state, %detail, "behaviour");
        // The objects as memory bound them, from the task as this cycle has it.
        let objects = io
            .latest::<RecalledTask>(IN_TASK)
            .and_then(|t| t.procedures.iter().find(|p| p.procedure == procedure))
            .map(|s| s.acted_on(behaviour))
            .unwrap_or_default();
        io.publish(
            OUT_STATUS,
            BehaviourStatus {
                stamp_us: io.now().us(),
                procedure: procedure.to_string(),
                behaviour: behaviour.to_string(),
                state,
                detail,
                objects,
                from_here,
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
        let step = self.step_of(procedure);
        let class = step.and_then(|s| {
            if procedure == PUSH_DOWN {
                s.moving_object.as_ref()
            } else {
                s.target()
            }
        });
        // What it walks to: the procedure's target (a put down's where the object goes).
        let Some(p) = self.target_of(io, procedure) else {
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
        let label = match (&self.holding, procedure) {
            (Some(h), PUT_DOWN) if !step.is_some_and(|s| self.puts_onto(io, s)) => {
                format!("where the {} was taken", h.class)
            }
            _ => class.map_or("target".to_string(), |c| format!("the {c}")),
        };
        let table: Vec<[f64; 2]> = self
            .table_seen
            .iter()
            .map(|&(i, j)| [i as f64 * TABLE_CELL_M, j as f64 * TABLE_CELL_M])
            .collect();
        let goal = here.to_reach_clear_of(
            [p[0], p[1]],
            self.reach,
            &table,
            self.body_half_width,
            self.table_clearance,
        );
        let rel = here.relative(&goal);
        if rel.x.hypot(rel.y) < ARRIVED_M && rel.yaw.abs() < ARRIVED_M * 0.1 {
            self.walks += 1;
            Self::status(
                io,
                procedure,
                "approach",
                BehaviourState::Done,
                "already standing within reach".into(),
            );
            return Ok(());
        }
        if self.lift_before_walking(io, procedure, (&here, &goal)) {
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
                "walking to ({:.2}, {:.2}) facing {:.0} deg, {steps} steps, for {label} at \
                 ({:.2}, {:.2}){}",
                goal.x,
                goal.y,
                goal.yaw.to_degrees(),
                p[0],
                p[1],
                self.holding
                    .as_ref()
                    .map_or(String::new(), |h| format!(", the {} in the hand", h.class))
            ),
        );
        let floor = Isometry3::from_parts(
            Translation3::new(here.x, here.y, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), here.yaw),
        );
        let footsteps = Footsteps {
            stamp_us: io.now().us(),
            steps: pattern
                .steps
                .iter()
                .map(|f| Footstep {
                    foot: match f.foot {
                        Foot::Left => "left",
                        Foot::Right => "right",
                    }
                    .to_owned(),
                    position: on_floor(&floor, [f.x, f.y]),
                    yaw: here.yaw + f.yaw,
                    t_land_s: f.t_land.max(0.0),
                })
                .collect(),
        };
        io.publish(OUT_FOOTSTEPS, footsteps);
        self.walk = Some(Walk {
            pattern,
            floor,
            goal,
            procedure: procedure.to_string(),
            t0: io.now().secs(),
            arm_from: {
                let q = io
                    .latest::<JointStates>(IN_STATES)
                    .map(|s| s.position.clone());
                self.carry
                    .iter()
                    .map(|&(d, v)| q.as_ref().map_or(v, |q| q[d]))
                    .collect()
            },
        });
        Ok(())
    }

    /// Before the robot walks with an object in the hand, the object is lifted straight up
    /// until its bottom clears, by the carry's `clearance_m`, the tallest object seen on the
    /// table; where the arm cannot lift it so high, the tallest of those the hand passes over
    /// as the robot walks `from` one stance `to` the other (the held object's straight line
    /// between where it is and where it will be, widened by each object's footprint); else the
    /// table by less. Walking sideways, a hand that holds what it just took from the table
    /// would sweep it through whatever stands beside it. `true` when the lift has begun (the
    /// walk follows it, [`Self::manip_on`]); `false` when there is nothing to lift, or the arm
    /// cannot lift it so high (then the robot walks with it where it is).
    fn lift_before_walking(
        &mut self,
        io: &mut Io<'_>,
        procedure: &str,
        (from, to): (&Stance, &Stance),
    ) -> bool {
        let Some(holding) = self.holding.clone() else {
            return false;
        };
        let Some(states) = io.latest::<JointStates>(IN_STATES).cloned() else {
            return false;
        };
        let Ok((top, _)) = holding.estimate(&self.spec, &states.position) else {
            return false;
        };
        let table = self.table.clone().unwrap_or_default();
        let table_z = table.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
        let on_table: Vec<&crate::msg::TrackedObject> = io
            .latest::<TrackedObjects>(IN_OBJECTS)
            .map(|o| o.objects.as_slice())
            .unwrap_or_default()
            .iter()
            .filter(|o| o.class != holding.class && o.touching.is_none())
            .collect();
        let tallest = on_table.iter().map(|o| o.top()[2]).fold(table_z, f64::max);
        if !tallest.is_finite() {
            return false;
        }
        let carry = &self.manipulation.carry;
        // From where the held object is to where it will be once walked, the arm held as it is.
        let (a, b) = ([top.x, top.y], from.carried_to(to, [top.x, top.y]));
        let passed_over = on_table
            .iter()
            .filter(|o| {
                let d = distance_to_segment([o.position[0], o.position[1]], a, b);
                d < o.half_extents[1].max(o.half_extents[2]) + holding.radius + carry.clearance_m
            })
            .map(|o| o.top()[2])
            .fold(table_z, f64::max);
        let h = holding.held.height();
        // Clear of the tallest object if the arm can lift it so high, else of the tallest it
        // passes over (and of the table by twice the clearance), else of the table by twice
        // the clearance, else by the clearance (what a dish or a tray needs).
        let t = io.now().secs();
        let heights = [
            tallest + carry.clearance_m,
            (passed_over + carry.clearance_m).max(table_z + 2.0 * carry.clearance_m),
            table_z + 2.0 * carry.clearance_m,
            table_z + carry.clearance_m,
        ];
        for bottom in heights {
            let want = bottom + h;
            if top.z >= want - LIFTED_M {
                return false;
            }
            let goal = Vector3::new(top.x, top.y, want);
            let Ok(c) = Carry::begin(
                &holding,
                &self.spec,
                &states.position,
                goal,
                carry,
                (&table, &[]),
                false,
                (t, self.dt),
            ) else {
                continue;
            };
            Self::status(
                io,
                procedure,
                "approach",
                BehaviourState::Running,
                format!(
                    "lifting the {} {:.0} cm, its bottom {:.0} cm over the table, before \
                     walking with it ({:.1} s)",
                    holding.class,
                    (want - top.z) * 100.0,
                    (bottom - table_z) * 100.0,
                    c.duration()
                ),
            );
            self.manip = Some((procedure.to_string(), "approach".into(), Manip::Carry(c)));
            return true;
        }
        false
    }

    /// One link cycle of the walk; `true` while it goes on, or when it ended this cycle.
    fn walk_on(&mut self, io: &mut Io<'_>) -> bool {
        let Some(walk) = self.walk.as_mut() else {
            return false;
        };
        let Some(s) = walk.pattern.step() else {
            let (goal, procedure) = (walk.goal, walk.procedure.clone());
            self.walk = None;
            self.stance = Some(goal);
            self.walks += 1;
            self.walked_at = Some(io.now().secs());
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
            return true;
        };
        let pose = self.legs.pose(&s);
        io.publish(
            OUT_ZMP,
            Zmp {
                stamp_us: io.now().us(),
                zmp: on_floor(&walk.floor, s.zmp),
                zmp_ref: on_floor(&walk.floor, s.zmp_ref),
                com: (walk.floor * nalgebra::Point3::from(s.com)).into(),
                support: s.support,
            },
        );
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
        // The grasping arm to its carrying posture, smoothly; an arm holding something is
        // left where it holds it (upright).
        if self.holding.is_none() {
            let u =
                crate::motion::learned::profile::min_jerk((io.now().secs() - walk.t0) / CARRY_S);
            for (&(d, to), &from) in self.carry.iter().zip(&walk.arm_from) {
                targets[d] = Some(JointTarget::Position(from + (to - from) * u));
            }
        }
        io.publish(OUT_COMMANDS, JointCommand { targets });
        true
    }
}

/// A point `p` on the floor of a walk's frame `floor`, in the world.
fn on_floor(floor: &Isometry3<f64>, p: [f64; 2]) -> [f64; 3] {
    (floor * nalgebra::Point3::new(p[0], p[1], 0.0)).into()
}

impl Node for BehavioursNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        while let Some(f) = io.pop::<FaultEvent>(IN_FAULTS) {
            if let Fault::SafeHold { reason } = f.fault {
                io.request_stop(format!(
                    "the body went to a safe hold at {:.2} s ({reason}): no behaviour can be \
                     carried out",
                    f.t_us as f64 * 1e-6
                ));
                return Ok(());
            }
        }
        if io.fresh(IN_TASK) {
            let task = io.latest::<RecalledTask>(IN_TASK).cloned();
            if task.as_ref().map(|t| &t.task) != self.task.as_ref().map(|t| &t.task) {
                self.onto.clear();
            }
            self.task = task;
        }
        if io.fresh(IN_OBJECTS)
            && let (Some(task), Some(seen)) = (&self.task, io.latest::<TrackedObjects>(IN_OBJECTS))
        {
            for step in &task.procedures {
                if !self.onto.contains(&step.procedure) && step.puts_onto(seen) {
                    self.onto.push(step.procedure.clone());
                }
            }
        }
        if self.stance.is_none()
            && let Some(b) = io.latest::<BasePose>(IN_BASE)
        {
            let iso: Isometry3<f64> = (&b.pose).into();
            let (_, _, yaw) = iso.rotation.euler_angles();
            self.stance = Some(Stance::new(iso.translation.x, iso.translation.y, yaw));
        }
        if io.fresh(IN_SCENE)
            && let Some(s) = io.latest::<TableScene>(IN_SCENE)
            && !s.table.is_empty()
        {
            self.table = Some(s.table.clone());
            for p in &s.table {
                if self.table_seen.len() < MAX_TABLE_CELLS {
                    self.table_seen.insert((
                        (p[0] / TABLE_CELL_M).round() as i64,
                        (p[1] / TABLE_CELL_M).round() as i64,
                    ));
                }
            }
        }
        if let Some(b) = io.latest::<BasePose>(IN_BASE) {
            self.spec.base_pose = (&b.pose).into();
        }
        self.report_held(io);
        if self.walk_on(io) || self.bend_on(io) || self.grasp_on(io) || self.manip_on(io) {
            return Ok(());
        }
        let Some(chosen) = io.latest::<ChosenBehaviour>(IN_BEHAVIOUR).cloned() else {
            return Ok(());
        };
        if self.done.as_ref() == Some(&(chosen.procedure.clone(), chosen.behaviour.clone())) {
            return Ok(());
        }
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
                if (self.reported.as_ref() != Some(&key) || moved)
                    && let Some(here) = self.stance
                {
                    self.approached = target;
                    self.begin_approach(io, &chosen.procedure, here)?;
                    self.walk_on(io);
                } else if let Some(t) = self.walked_at
                    && io.now().secs() - t > STILL_FAR_S
                {
                    // Walked for it, and the target is still out of reach from where it stood:
                    // walking there again cannot help.
                    io.request_stop(format!(
                        "the task cannot be done from where the robot stands: the approach for \
                         {} brought it to the stance it finds for the target, and the target is \
                         still out of reach there",
                        chosen.procedure
                    ));
                }
            }
            "grasp" => {
                let key = (chosen.procedure.clone(), chosen.behaviour.clone());
                if self.reported.as_ref() != Some(&key) {
                    self.grasps = 0;
                }
                if self.grasps < MAX_GRASPS {
                    self.begin_grasp(io, &chosen.procedure);
                    self.grasp_on(io);
                }
            }
            "bend-body" => {
                let key = (chosen.procedure.clone(), chosen.behaviour.clone());
                if self.reported.as_ref() != Some(&key) {
                    self.begin_bend(io, &chosen.procedure);
                    self.bend_on(io);
                }
            }
            "move" | "tilt" | "pour" => {
                let key = (chosen.procedure.clone(), chosen.behaviour.clone());
                if self.reported.as_ref() != Some(&key) {
                    self.begin_manip(io, &chosen.procedure, &chosen.behaviour);
                    self.manip_on(io);
                }
            }
            PUSH_DOWN => {
                let key = (chosen.procedure.clone(), chosen.behaviour.clone());
                if self.reported.as_ref() != Some(&key) {
                    self.begin_push(io, &chosen.procedure);
                    self.manip_on(io);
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
