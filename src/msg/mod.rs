//! The vocabulary between the parts: every message a node publishes on a topic of the runtime
//! ([`crate::runtime`]). Each is plain data, serde-serialisable for the event log (and for the
//! network), and knows its [`MsgType`], which the pipeline files name and the graph checks.
//!
//! The messages follow the papers' figures: the body's joint states and commands, camera frames
//! and audio, hand and gripper commands and grip state, faults (iOA Fig. 1 and CRR Fig. 2.2's
//! PRS); the perceived table scene (iOA's perception), a heard cue (CRR's AUS), image features
//! (CRR's VIS), a recalled task with its procedures (iOA's memory), the chosen behaviour and the
//! gaze target (iOA's reasoning), and a planned trajectory.

mod image;

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};

pub use image::{CameraFrame, CameraImage, ColorFrame, Intrinsics, RgbdFrame};

/// A rigid pose as plain numbers: translation (m) and a unit quaternion (i, j, k, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Translation (m).
    pub translation: [f64; 3],
    /// Rotation as a unit quaternion, (i, j, k, w).
    pub rotation: [f64; 4],
}

impl From<&Isometry3<f64>> for Pose {
    fn from(p: &Isometry3<f64>) -> Self {
        let q = p.rotation.quaternion();
        Self {
            translation: [p.translation.x, p.translation.y, p.translation.z],
            rotation: [q.i, q.j, q.k, q.w],
        }
    }
}

impl From<&Pose> for Isometry3<f64> {
    fn from(p: &Pose) -> Self {
        let [i, j, k, w] = p.rotation;
        Isometry3::from_parts(
            Translation3::from(p.translation),
            UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)),
        )
    }
}

/// A target for one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "mode", content = "value", rename_all = "kebab-case")]
pub enum JointTarget {
    /// Go to this position (rad).
    Position(f64),
    /// Move at this velocity (rad/s).
    Velocity(f64),
}

impl JointTarget {
    /// The number in the target.
    pub fn value(self) -> f64 {
        match self {
            JointTarget::Position(v) | JointTarget::Velocity(v) => v,
        }
    }
}

/// Something went wrong in the body or its link, or a command was changed for safety.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Fault {
    /// A position target outside the joint's limits was clamped to them.
    TargetClamped {
        joint: String,
        requested: f64,
        applied: f64,
    },
    /// A velocity target above the joint's speed limit was clamped.
    VelocityClamped {
        joint: String,
        requested: f64,
        applied: f64,
    },
    /// A command contained NaN or infinity and was rejected whole.
    NonFiniteTarget { joint: String },
    /// A command arrived during a safe hold and was refused.
    CommandRefused { reason: String },
    /// A CAN node missed its deadline (states not all in by the end of a cycle).
    DeadlineMissed {
        node: u8,
        name: String,
        in_a_row: u32,
    },
    /// A CAN node was declared dead.
    NodeDead { node: u8, name: String, cycles: u32 },
    /// A dead CAN node answers again.
    NodeRecovered { node: u8, name: String },
    /// The link holds every joint where it was last seen.
    SafeHold { reason: String },
    /// More frames were queued than the bus could send in a cycle.
    BusOverrun { backlog: usize },
    /// A message from the network that could not be read (malformed, truncated, of another
    /// format version, or on a key that carries no such message) was dropped.
    MessageDropped { key: String, reason: String },
    /// The brain fell silent for longer than the body's bound: the body holds every joint
    /// where it is, on its own.
    BrainSilent { silent_ms: u64 },
}

/// A fault with the time it happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultEvent {
    /// Simulated time.
    pub t_us: u64,
    /// What happened.
    #[serde(flatten)]
    pub fault: Fault,
}

/// The measured joint states (CRR's PRS), as the link delivers them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointStates {
    /// When the controllers last reported (us).
    pub stamp_us: u64,
    /// Position per DOF (rad).
    pub position: Vec<f64>,
    /// Velocity per DOF (rad/s).
    pub velocity: Vec<f64>,
}

/// Targets for the joints: one entry per DOF, `None` keeps a joint's previous target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointCommand {
    /// Per DOF.
    pub targets: Vec<Option<JointTarget>>,
}

/// A chunk of microphone audio.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AudioChunk {
    /// Simulated time of the chunk's first sample (us).
    pub stamp_us: u64,
    /// Sample rate (Hz).
    pub sample_rate_hz: u32,
    /// Mono samples.
    pub samples: Vec<i16>,
}

/// A spoken cue recognised in the audio (CRR's AUS).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeardCue {
    /// When the utterance ended (us).
    pub stamp_us: u64,
    /// The cue's word.
    pub cue: String,
    /// The recogniser's score (pocketsphinx's log score).
    pub score: i32,
}

/// What the auditory module listens for (CRR's AUC, the cognitive module's auditory command):
/// the words its grammar accepts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AuditoryCommand {
    /// The words, each one utterance (pocketsphinx's grammar accepts exactly one of them).
    pub words: Vec<String>,
}

/// An object perceived on the table (iOA's perception: cluster, box, CNN class and colour).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeenObject {
    /// The CNN's class, or "unknown".
    pub class: String,
    /// The class's softmax probability.
    pub score: f64,
    /// Mean colour of its pixels (RGB, 0 to 1).
    pub color: [f64; 3],
    /// Its centre in the world frame (m): the centroid of its points, completed behind what
    /// the camera sees ([`crate::perception::segment`]'s note).
    pub position: [f64; 3],
    /// Oriented box in the world frame: centre (m).
    pub box_center: [f64; 3],
    /// Box axes (unit rows), the table's normal first.
    pub box_axes: [[f64; 3]; 3],
    /// Half extents along the axes (m).
    pub box_half_extents: [f64; 3],
    /// Image region: u_min, v_min, u_max, v_max (px).
    pub region: [u32; 4],
    /// The robot's hand link it touches, if it does: an object the hand holds (or pushes),
    /// which moves with it and is no obstacle to it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub touching: Option<String>,
    /// Whether the image's border cuts it: only part of it is seen, so its centre and extent
    /// are not its own.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub truncated: bool,
    /// Whether something nearer the camera hides part of it (the robot's arm, or an object held
    /// over it): its seen centre and extent are those of the part left in view.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub occluded: bool,
}

/// The perceived table scene: the plane and the objects on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TableScene {
    /// Exposure time of the frame it was seen in (us).
    pub stamp_us: u64,
    /// The camera frame's sequence number.
    pub frame_seq: u64,
    /// The table plane in the world frame, n . x = d (unit n), if one was found.
    pub plane: Option<([f64; 3], f64)>,
    /// The table top seen: a sample of the plane's inlier points (m, world frame), empty if no
    /// plane was found. Their convex hull is the part of the table in view.
    pub table: Vec<[f64; 3]>,
    /// The objects, largest first.
    pub objects: Vec<SeenObject>,
    /// Where the camera looked from, and what it could see: what is out of view is not missed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view: Option<CameraView>,
}

/// A camera's view of the world: its optical frame (world) and intrinsics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraView {
    /// The optical frame in the world (z forward, x right, y down).
    pub pose: Pose,
    /// Its intrinsics.
    pub intrinsics: Intrinsics,
}

impl CameraView {
    /// Whether the camera would see the world point `p` if nothing hid it: in front of it
    /// between `near` and `far` (m), and within the image but for a border of `margin` (a
    /// fraction of each side).
    pub fn sees(&self, p: [f64; 3], near: f64, far: f64, margin: f64) -> bool {
        let iso: nalgebra::Isometry3<f64> = (&self.pose).into();
        let c = iso.inverse() * nalgebra::Point3::from(p);
        if !(c.z > near && c.z < far) {
            return false;
        }
        let k = &self.intrinsics;
        let (u, v) = (k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy);
        let (w, h) = (f64::from(k.width), f64::from(k.height));
        (w * margin..=w * (1.0 - margin)).contains(&u)
            && (h * margin..=h * (1.0 - margin)).contains(&v)
    }
}

/// An object tracked across frames, in the world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackedObject {
    /// Its id, kept while it is tracked.
    pub id: u32,
    /// The CNN's class, or "unknown".
    pub class: String,
    /// The latest sighting's class probability.
    pub score: f64,
    /// Mean colour (RGB, 0 to 1), smoothed.
    pub color: [f64; 3],
    /// Centre in the world frame (m, as [`SeenObject::position`]), smoothed.
    pub position: [f64; 3],
    /// The latest sighting's box half extents (m), the table's normal first.
    pub half_extents: [f64; 3],
    /// When it was first seen (us).
    pub first_seen_us: u64,
    /// When it was last seen (us).
    pub last_seen_us: u64,
    /// How many frames it was seen in.
    pub sightings: u32,
    /// Whether the latest frame saw it.
    pub visible: bool,
    /// The robot's hand link the latest sighting touched, if any ([`SeenObject::touching`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub touching: Option<String>,
    /// How long it has gone unseen where the camera would have seen it (us): out of view, it
    /// is not missed.
    #[serde(default)]
    pub missed_us: u64,
}

impl TrackedObject {
    /// Its top as seen (world, m): its centre raised by its half extent along the table's
    /// normal.
    pub fn top(&self) -> [f64; 3] {
        [
            self.position[0],
            self.position[1],
            self.position[2] + self.half_extents[0],
        ]
    }
}

/// The objects tracked so far (iOA's perception after tracking).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackedObjects {
    /// The frame this update came from (us).
    pub stamp_us: u64,
    /// The tracks, oldest first.
    pub objects: Vec<TrackedObject>,
}

impl TrackedObjects {
    /// The track of class `class` seen in the most frames, if any.
    pub fn best(&self, class: &str) -> Option<&TrackedObject> {
        self.objects
            .iter()
            .filter(|o| o.class == class)
            .max_by_key(|o| o.sightings)
    }
}

/// One procedure of a recalled task, with its objects (iOA Fig. 7: OM moves, OA is aimed at).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcedureStep {
    /// The procedure (grasp, move, pour, ...).
    pub procedure: String,
    /// The moving object OM.
    pub moving_object: Option<String>,
    /// The aimed object OA.
    pub aimed_object: Option<String>,
    /// How the demonstrations did it, as memory learned it (F2's weights): the range of OM's
    /// position relative to OA, [low, high] per axis (m), and of OM's inclination, [low, high]
    /// per roll, pitch, yaw (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learned: Option<LearnedProcedure>,
}

/// A procedure as memory learned it from the demonstrations (iOA Fig. 3's channels F1^3 and
/// F1^4, as F2's weights hold them).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnedProcedure {
    /// OM relative to OA: [low, high] per x, y, z (m).
    pub relative: [[f64; 2]; 3],
    /// OM's inclination: [low, high] per roll, pitch, yaw (rad).
    pub inclination: [[f64; 2]; 3],
}

impl LearnedProcedure {
    /// Whether the demonstrations put OM down over OA: every relative position they passed
    /// through lies within `radius` (m) of OA's axis. (A put down that takes OM back where it
    /// stood passes through positions far from OA.)
    pub fn over_aimed(&self, radius: f64) -> bool {
        self.relative[..2]
            .iter()
            .all(|[lo, hi]| lo.abs() <= radius && hi.abs() <= radius)
    }

    /// The largest tilt the demonstrations gave OM (rad): the largest roll or pitch in
    /// magnitude.
    pub fn tilt(&self) -> f64 {
        self.inclination[..2]
            .iter()
            .flat_map(|r| r.iter())
            .fold(0.0, |m: f64, v| m.max(v.abs()))
    }
}

impl ProcedureStep {
    /// The object the procedure's behaviours aim for: OM for a grasp (the object to take),
    /// OA otherwise (where it goes).
    pub fn target(&self) -> Option<&String> {
        if self.procedure == "grasp" {
            self.moving_object.as_ref()
        } else {
            self.aimed_object.as_ref()
        }
    }

    /// Whether a put down sets OM down on (or into) OA rather than back where it was taken: as
    /// the demonstrations did, memory's learned positions of OM relative to OA all lying over
    /// OA as `objects` see it ([`LearnedProcedure::over_aimed`]).
    pub fn puts_onto(&self, objects: &TrackedObjects) -> bool {
        let (Some(learned), Some(oa)) = (
            self.learned,
            self.aimed_object.as_ref().and_then(|c| objects.best(c)),
        ) else {
            return false;
        };
        learned.over_aimed(oa.half_extents[1].max(oa.half_extents[2]))
    }

    /// The objects `behaviour` acts on when carried out for this procedure (iOA Fig. 7's
    /// "Objects"): the approach and the bend the procedure's target; the grasp OM; a move OM
    /// to OA, but the put-down's move, which takes OM back where it stood; tilt and pour OM
    /// over OA. Looking around acts on none.
    pub fn acted_on(&self, behaviour: &str) -> Vec<String> {
        let om = self.moving_object.iter().cloned();
        let both = || {
            om.clone()
                .chain(self.aimed_object.iter().cloned())
                .collect()
        };
        match behaviour {
            "approach" | "bend-body" => self.target().into_iter().cloned().collect(),
            "grasp" => om.clone().collect(),
            "move" if self.procedure == "put-down" => om.clone().collect(),
            "move" | "tilt" | "pour" | "push-down" => both(),
            "put-down" => om.clone().collect(),
            _ => Vec::new(),
        }
    }
}

/// A task recalled by procedural memory (F3), with its procedures (F2) in order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RecalledTask {
    /// The task's name.
    pub task: String,
    /// Its choice value in F3.
    pub activation: f64,
    /// The procedures in order.
    pub procedures: Vec<ProcedureStep>,
    /// Why the task cannot be done with what is seen, when it cannot (its moving object is not
    /// on the table, say); then `procedures` is empty.
    pub cannot: Option<String>,
    /// Its match value in F3 (eq. 2): the share of the cue it holds.
    #[serde(default)]
    pub matched: f64,
    /// The perceived classes it was recalled from (its procedures' moving and aimed objects).
    #[serde(default)]
    pub seen: Vec<String>,
    /// The task that fitted next best, and how well.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub runner_up: Option<TaskCandidate>,
}

impl RecalledTask {
    /// Whether this task can be done and every object its procedures handle (OM and OA) is
    /// among `classes`, the classes the robot has now.
    pub fn still_doable(&self, classes: &[&str]) -> bool {
        self.cannot.is_none()
            && !self.procedures.is_empty()
            && self.procedures.iter().all(|p| {
                [&p.moving_object, &p.aimed_object]
                    .into_iter()
                    .flatten()
                    .all(|c| classes.contains(&c.as_str()))
            })
    }
}

/// A task of procedural memory's F3 and how well it fits a cue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskCandidate {
    /// The task's name.
    pub task: String,
    /// Its choice value T (eq. 1).
    pub choice: f64,
    /// Its match value M (eq. 2).
    pub matched: f64,
}

/// The primitive behaviour DoC-MoT chose this cycle, with every candidate's evaluation E(b).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChosenBehaviour {
    /// The procedure being served.
    pub procedure: String,
    /// The winner.
    pub behaviour: String,
    /// The situation s1..s4 (iOA Table 1) it was chosen in.
    pub situation: [f64; 4],
    /// E(b) of every candidate, in the candidates' order.
    pub evaluations: Vec<(String, f64)>,
}

/// Where a behaviour's execution stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BehaviourState {
    /// It is being carried out.
    Running,
    /// It finished as it should.
    Done,
    /// It could not be carried out, or did not achieve what it should.
    Failed,
}

/// What the behaviour generation module reports about the behaviour it carries out: the
/// sequencing advances a procedure when its completing behaviour is done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BehaviourStatus {
    /// When (us).
    pub stamp_us: u64,
    /// The procedure it was carried out for.
    pub procedure: String,
    /// The behaviour.
    pub behaviour: String,
    /// Running, done or failed.
    pub state: BehaviourState,
    /// What happened, in words (where it walked to, why it failed).
    pub detail: String,
    /// The objects it acts on, as memory bound them (OM, then OA where it goes to one).
    #[serde(default)]
    pub objects: Vec<String>,
    /// For a failure: it cannot be done from where the robot stands (the arm does not reach,
    /// or reaches only through the robot's own body): moving elsewhere may help.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub from_here: bool,
}

/// The object a hand holds, where the arm's measured joints put it: the behaviour generation's
/// estimate from the grasp it made (the object's seen height and where the hand took it), for
/// Table 1's s3 and s4.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldObject {
    /// When (us).
    pub stamp_us: u64,
    /// The hand that holds it.
    pub hand: String,
    /// Its class, as perceived when it was grasped.
    pub class: String,
    /// Its top (a bottle's mouth), in the world (m).
    pub top: [f64; 3],
    /// Its axis, base to top, in the world (a unit vector).
    pub axis: [f64; 3],
    /// Where its top was when it was grasped (world, m): where it is put back.
    pub origin: [f64; 3],
    /// Its height as seen when it was grasped (m).
    #[serde(default)]
    pub height: f64,
}

/// The situation of iOA's Table 1, as the world is perceived: s1 (body to the object), s2 (hand
/// to the object), s3 (the object to its target) in metres, s4 (the object's orientation
/// difference to its goal) in degrees, for the procedure being served.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Situation {
    /// When it was perceived (us).
    pub stamp_us: u64,
    /// The procedure being served ("grasp", "move", ...; see `[reasoning] procedures`).
    pub procedure: String,
    /// s1..s4.
    pub s: [f64; 4],
}

/// A person's recommendation of a behaviour in a situation: what iOA's link strengths learn
/// from (eq. 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Recommendation {
    /// The situation s1..s4.
    pub s: [f64; 4],
    /// The behaviour recommended in it (a name of Table 2 or push down, or b1..b8).
    pub behaviour: String,
}

/// Where the gaze state machine wants the head to look.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GazeTarget {
    /// The point to look at, world frame (m).
    pub point: [f64; 3],
    /// The state machine's state (Fig. 5).
    pub state: String,
}

/// Image features (CRR's VIS): the object's feature points and its area in the image.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ImageFeatures {
    /// Exposure time of the frame (us).
    pub stamp_us: u64,
    /// Why the object was not seen, if it was not (then the rest is empty).
    pub lost: Option<String>,
    /// Feature points in normalised image coordinates (x = (u - cx) / fx, y = (v - cy) / fy).
    pub points: Vec<[f64; 2]>,
    /// The points' depths where the sensor measures them (m); empty for a colour camera.
    pub depths: Vec<f64>,
    /// Zeroth moment m00: the region's area (px), 0 where not measured.
    pub area: f64,
}

/// A command to the visuomotor module (CRR's VIC): servo towards the taught features, or stop
/// and leave the arm to the other commands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServoCommand {
    /// When it was given (us).
    pub stamp_us: u64,
    /// Servo (true) or stop (false).
    pub active: bool,
}

/// How the visuomotor module's servo stands, each period it runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServoStatus {
    /// When (us).
    pub stamp_us: u64,
    /// The feature error's RMS in pixels of the camera (0 while features are lost).
    pub error_px: f64,
    /// Why the features are lost, if they are.
    pub lost: Option<String>,
}

/// One act of CRR's cognitive module: the action it took in a state (decided, or the only one
/// there was), the skill it ran and how that ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CognitiveStep {
    /// When the skill ended (us).
    pub stamp_us: u64,
    /// The trial (from 1 in this run).
    pub trial: u32,
    /// The MDP state's id the action was taken in.
    pub state: String,
    /// The action's id.
    pub action: String,
    /// Its skill (`reach`, `release`, ...).
    pub skill: String,
    /// A release's location.
    pub location: Option<u8>,
    /// Whether the agent chose it among others.
    pub decided: bool,
    /// The skill's outcome (`done`, `failed`, `recalled:<id>`, ...).
    pub outcome: String,
    /// Why it failed, if it did.
    pub why: Option<String>,
}

/// What the simulated experimenter said, and what it judged (section 2.5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Said {
    /// When it started speaking (us).
    pub stamp_us: u64,
    /// The trial.
    pub trial: u32,
    /// The word.
    pub word: String,
    /// What it said it about: the cue of a presentation, or the act judged and what was seen.
    pub about: String,
}

/// A timed joint-space trajectory for some DOFs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// The DOFs, in the order of each point's entries.
    pub dofs: Vec<usize>,
    /// Time of each point from the trajectory's start (s).
    pub times: Vec<f64>,
    /// Joint positions at each time (rad).
    pub points: Vec<Vec<f64>>,
}

/// Open or close a hand or gripper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HandAction {
    /// Open the fingers or jaws.
    Open,
    /// Close until contact.
    Close,
}

/// A command to one hand (Mybot-KSR's `left` or `right`) or gripper (the TX-40's `gripper`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HandCommand {
    /// Which hand.
    pub hand: String,
    /// What to do.
    pub action: HandAction,
}

/// A link of the robot touching a scene object.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Contact {
    /// The robot's link.
    pub link: String,
    /// The object.
    pub object: String,
}

/// The measured grip state: which links touch what, and what each hand holds.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct GripState {
    /// When it was measured (us).
    pub stamp_us: u64,
    /// Robot links in contact with objects, sorted.
    pub contacts: Vec<Contact>,
    /// (hand, object) for every hand that holds an object.
    pub holding: Vec<(String, String)>,
    /// The touches that earned each hold: the links that touched the held object when the
    /// hand's fingers had all stopped (a held object reports no contacts of its own).
    #[serde(default)]
    pub grasped_with: Vec<Contact>,
}

/// The walking base's pose (Mybot-KSR's pelvis) in the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BasePose {
    /// When it was measured (us).
    pub stamp_us: u64,
    /// The pose.
    pub pose: Pose,
}

/// One footstep of a planned walk, in the world frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Footstep {
    /// Which foot: "left" or "right".
    pub foot: String,
    /// Where its ankle stands on the floor (m, world).
    pub position: [f64; 3],
    /// The foot's heading about the vertical (rad, world).
    pub yaw: f64,
    /// When it lands, from the walk's start (s); the two standing feet land at 0.
    pub t_land_s: f64,
}

/// The footsteps the walking pattern generator planned for a walk (iOA's approach), published
/// when the walk begins: the two feet it starts on, then every step to the goal stance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Footsteps {
    /// When the walk began (us).
    pub stamp_us: u64,
    /// The steps in the order they land.
    pub steps: Vec<Footstep>,
}

/// The walk's balance this cycle, in the world frame: the cart-table model's ZMP and its
/// reference (on the floor), the centre of mass the preview control places, and which feet
/// are on the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Zmp {
    /// When (us).
    pub stamp_us: u64,
    /// The ZMP (m, world, on the floor).
    pub zmp: [f64; 3],
    /// The ZMP reference the footsteps set (m, world, on the floor).
    pub zmp_ref: [f64; 3],
    /// The centre of mass (m, world).
    pub com: [f64; 3],
    /// Whether the left and the right foot stand on the floor.
    pub support: [bool; 2],
}

/// The CAN bus's traffic in the cycle that just ended (iOA's 10 ms bus to the DSP nodes).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BusLoad {
    /// When the cycle ended (us).
    pub stamp_us: u64,
    /// Frames that went on the wire in the cycle.
    pub frames: u32,
    /// Frames lost in the cycle (fault injection).
    pub dropped: u32,
    /// Bits they occupied, stuffing included.
    pub bits: u64,
    /// The share of the cycle's time the bus was busy, 0 to 1.
    pub load: f64,
}

/// Declares the message enum: each type, its variant and its name in pipeline files.
macro_rules! messages {
    ($($ty:ident),* $(,)?) => {
        /// Any message on a topic.
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "type", content = "msg")]
        pub enum Msg {
            $(
                #[doc = concat!("A [`", stringify!($ty), "`].")]
                $ty($ty),
            )*
        }

        /// The type of a message, as pipeline files name it.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        pub enum MsgType {
            $(
                #[doc = concat!("[`", stringify!($ty), "`].")]
                $ty,
            )*
        }

        impl MsgType {
            /// Every type.
            pub const ALL: &'static [MsgType] = &[$(MsgType::$ty),*];

            /// The name pipeline files use.
            pub fn name(self) -> &'static str {
                match self {
                    $(MsgType::$ty => stringify!($ty),)*
                }
            }
        }

        impl Msg {
            /// The message's type.
            pub fn ty(&self) -> MsgType {
                match self {
                    $(Msg::$ty(_) => MsgType::$ty,)*
                }
            }

            /// Writes the message inside (without its type tag) as JSON.
            pub fn write_body<W: std::io::Write>(&self, w: W) -> serde_json::Result<()> {
                match self {
                    $(Msg::$ty(m) => serde_json::to_writer(w, m),)*
                }
            }
        }

        $(
            impl Message for $ty {
                const TYPE: MsgType = MsgType::$ty;
                fn of(msg: &Msg) -> Option<&Self> {
                    match msg {
                        Msg::$ty(m) => Some(m),
                        #[allow(unreachable_patterns)]
                        _ => None,
                    }
                }
            }

            impl From<$ty> for Msg {
                fn from(m: $ty) -> Msg {
                    Msg::$ty(m)
                }
            }
        )*
    };
}

messages!(
    JointStates,
    JointCommand,
    CameraFrame,
    AudioChunk,
    HeardCue,
    AuditoryCommand,
    TableScene,
    TrackedObjects,
    RecalledTask,
    Situation,
    Recommendation,
    ChosenBehaviour,
    BehaviourStatus,
    HeldObject,
    GazeTarget,
    ImageFeatures,
    ServoCommand,
    ServoStatus,
    CognitiveStep,
    Said,
    Trajectory,
    HandCommand,
    GripState,
    BasePose,
    Footsteps,
    Zmp,
    BusLoad,
    FaultEvent,
);

/// A message type: the [`Msg`] variant it is carried in.
pub trait Message: Into<Msg> + Sized {
    /// Its type.
    const TYPE: MsgType;
    /// The message inside `msg`, if `msg` is of this type.
    fn of(msg: &Msg) -> Option<&Self>;
}

impl std::str::FromStr for MsgType {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        MsgType::ALL
            .iter()
            .copied()
            .find(|t| t.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = MsgType::ALL.iter().map(|t| t.name()).collect();
                format!(
                    "unknown message type '{s}'; the types are {}",
                    names.join(", ")
                )
            })
    }
}

impl std::fmt::Display for MsgType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

impl Msg {
    /// Checks that a message from outside the process (the network, a recording) fits a robot
    /// of `dofs` joints: joint states and commands carry one entry per DOF, and a part indexing
    /// them by the robot's joints must never meet a shorter list.
    pub fn check_dofs(&self, dofs: usize) -> Result<(), String> {
        let (what, n) = match self {
            Msg::JointStates(s) if s.position.len() != dofs || s.velocity.len() != dofs => (
                "joint states",
                if s.position.len() != dofs {
                    s.position.len()
                } else {
                    s.velocity.len()
                },
            ),
            Msg::JointCommand(c) if c.targets.len() != dofs => ("a joint command", c.targets.len()),
            _ => return Ok(()),
        };
        Err(format!(
            "{what} for {n} joints, and this robot has {dofs}: the message is of another body"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_round_trips_through_json() {
        let msgs: Vec<Msg> = vec![
            JointStates {
                stamp_us: 10_000,
                position: vec![0.1, -0.2],
                velocity: vec![0.0, 1.5],
            }
            .into(),
            JointCommand {
                targets: vec![Some(JointTarget::Position(0.3)), None],
            }
            .into(),
            HandCommand {
                hand: "right".into(),
                action: HandAction::Close,
            }
            .into(),
            FaultEvent {
                t_us: 5,
                fault: Fault::SafeHold {
                    reason: "test".into(),
                },
            }
            .into(),
        ];
        for m in msgs {
            let s = serde_json::to_string(&m).unwrap();
            let back: Msg = serde_json::from_str(&s).unwrap();
            assert_eq!(back, m, "{s}");
        }
    }

    #[test]
    fn types_parse_by_name_and_reject_others() {
        assert_eq!("JointStates".parse::<MsgType>(), Ok(MsgType::JointStates));
        let e = "JointState".parse::<MsgType>().unwrap_err();
        assert!(e.contains("unknown message type 'JointState'"), "{e}");
        assert!(e.contains("JointCommand"), "{e}");
    }

    #[test]
    fn poses_convert_both_ways() {
        let iso = Isometry3::new(
            nalgebra::Vector3::new(1.0, 2.0, 3.0),
            nalgebra::Vector3::new(0.1, 0.2, 0.3),
        );
        let back: Isometry3<f64> = (&Pose::from(&iso)).into();
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-12);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-12);
    }
}
