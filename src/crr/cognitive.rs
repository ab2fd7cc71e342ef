//! CRR's cognitive module as a node (Fig. 2.2, Fig. 2.7): it hears the experimenter (AUS), sees
//! the object (VIS), feels the arm (PRS) and the gripper, and drives the cognitive cycle
//! ([`Cognition`]: the task MDP, Q-learning, episodic and semantic memory) over the simulated
//! time. Each action's skill is carried out on the body: the visuomotor module switched on and
//! off (VIC), joint motions to taught postures and to poses found by inverse kinematics (PRC),
//! and the gripper. The skill's outcome is what the body did, never a draw.
//!
//! The skills (the paper names them, section 2.5.4, but does not say how they move the arm;
//! these are the choices made here):
//! - **initialize**: open the gripper and go to the home posture. At the start of a run whose
//!   trials release, the eye first finds the containers: it looks down over the floor from the
//!   task's `look_from`, finds each container's colour region (`perception::color::region`),
//!   and places it where the centroid's ray meets the floor; then, for each one, it centres
//!   over it, looking straight down from `crr.centre_height_m`, and places it again, until its
//!   centroid is within `crr.centred_within` of the image's centre. Centred, the ray is
//!   vertical, so the container's unknown height does not bias where it stands. A container the
//!   eye cannot find, or not centre over, stops the run saying which and where it looked.
//! - **localize**: the object is found when the visual module sees it.
//! - **reach**: the visuomotor module servos until the feature error stays within the
//!   tolerance (eq. 2.4's e, pixels), and fails if the features are lost or time runs out.
//! - **grasp**: where the object is comes from the last features (their centroid, the depth
//!   from the area taught at the goal image); the grasp point goes to a pre-grasp pose behind
//!   it along the tool's axis, then onto it, both by inverse kinematics, and the jaws close
//!   until they touch. It fails unless the grip state says the gripper holds it.
//! - **recall**: episodic memory's last release.
//! - **release at k**: the grasp point goes to the taught release height above where the eye
//!   found container k, the tool pointing down, and the jaws open.
//! - **sleep**: the arm goes to its sleep posture (the eye turned away).
//! - **restart**: open, home, and the trial ends.
//!
//! After a decided act the module waits up to `feedback_s` for the experimenter's word before
//! it decides again or ends the trial: a word is the reward of the last decision. A negative
//! word ends the trial (the arm goes home), as in the model's trial. A skill that fails before
//! anything was decided (the object not in view) ends the trial too: the module reports it on
//! `steps`, and starts over.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

use crate::decision::{Cognition, Feedback, Skill};
use crate::model::LinkId;
use crate::motion::learned::profile::min_jerk;
use crate::msg::{
    AuditoryCommand, CameraFrame, CognitiveStep, GripState, HandAction, HandCommand, HeardCue,
    ImageFeatures, JointCommand, JointStates, JointTarget, MsgType, ServoCommand, ServoStatus,
};
use crate::perception::color::{HsvRange, on_plane, region};
use crate::robot::RobotSpec;
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};
use crate::visuomotor::joint_space::depth_from_area;

/// The cognitive module's ports.
pub const COGNITIVE_SPEC: NodeSpec = NodeSpec {
    kind: "cognitive",
    about: "CRR's cognitive module (Fig. 2.7): the task MDP, Q-learning, episodic and semantic \
            memory; it hears (AUS), sees (VIS), feels (PRS, grip) and commands the visuomotor \
            module (VIC), the arm (PRC) and the gripper",
    inputs: &[
        Port::new("heard", MsgType::HeardCue),
        Port::new("features", MsgType::ImageFeatures),
        Port::new("states", MsgType::JointStates),
        Port::new("servo", MsgType::ServoStatus),
        Port::new("grip", MsgType::GripState),
        Port::new("eye", MsgType::CameraFrame),
    ],
    outputs: &[
        Port::new("vic", MsgType::ServoCommand),
        Port::new("prc", MsgType::JointCommand),
        Port::new("hands", MsgType::HandCommand),
        Port::new("steps", MsgType::CognitiveStep),
        Port::new("auc", MsgType::AuditoryCommand),
    ],
};

const IN_HEARD: usize = 0;
const IN_FEATURES: usize = 1;
const IN_STATES: usize = 2;
const IN_SERVO: usize = 3;
const IN_GRIP: usize = 4;
const IN_EYE: usize = 5;

const OUT_VIC: usize = 0;
const OUT_PRC: usize = 1;
const OUT_HANDS: usize = 2;
const OUT_STEPS: usize = 3;
const OUT_AUC: usize = 4;

/// A joint motion has arrived when every arm joint measures within this of its goal (rad).
const ARRIVED_RAD: f64 = 0.02;
/// How long after its profile's end a motion may take to arrive before it fails (s).
const ARRIVE_TIMEOUT_S: f64 = 2.0;

/// What the cognitive module knew when it stopped (reported by the run).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Learned {
    /// Table 2.2: each decision the MDP labels, how often it was made, and its Q-value.
    pub decisions: Vec<LabelledDecision>,
    /// Every non-zero Q-value: (state, cue heard, action, Q).
    pub q_table: Vec<crate::decision::QEntry>,
    /// Releases in episodic memory.
    pub remembered_releases: usize,
    /// Where the eye found each container, location 1, 2, ... (its centre on the floor, world,
    /// m); `None` for one it did not look for.
    pub containers_seen: Vec<Option<[f64; 3]>>,
    /// The Q-values of the labelled decisions (in `decisions`' order) as each trial ended.
    pub q_by_trial: Vec<QAtTrial>,
}

/// The labelled decisions' Q-values when a trial ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QAtTrial {
    /// The trial (from 1).
    pub trial: u32,
    /// Q of each labelled decision.
    pub q: Vec<f64>,
}

/// One row of Table 2.2.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabelledDecision {
    /// The paper's name for the decision (the MDP's `labels`).
    pub action: String,
    /// How often it was made.
    pub frequency: usize,
    /// Its Q-value.
    pub q: f64,
}

/// Where the cognitive module leaves what it learned when it stops.
pub type LearnedSlot = Arc<Mutex<Option<Learned>>>;

/// How the skills move the TX-40: its postures, the taught release locations, the gripper and
/// the times allowed (`[crr]` in config; the postures and locations from the robot and the task).
#[derive(Debug, Clone)]
pub struct SkillSettings {
    /// The home posture (all DOFs).
    pub home: Vec<f64>,
    /// The sleep posture (all DOFs).
    pub sleep: Vec<f64>,
    /// Each container's colour, location k at k - 1.
    pub colors: Vec<HsvRange>,
    /// Where the eye looks down over the floor from to find them (world, m).
    pub look_from: Point3<f64>,
    /// The grasp point's height when it lets go above a container (m).
    pub release_height: f64,
    /// Whether the run's trials release (then the eye finds the containers first).
    pub survey: bool,
    /// The arm's DOFs (the rest, the jaws, belong to the gripper).
    pub arm: Vec<usize>,
    /// The gripper's name.
    pub gripper: String,
    /// The camera link and the grasp point link.
    pub camera: LinkId,
    pub grasp_point: LinkId,
    /// The goal image's depth and area (Z*, m00*), for the object's depth from its area.
    pub taught: (f64, f64),
    /// The feature error (px, RMS) a reach must stay within (`visuomotor.tolerance_px`).
    pub tolerance_px: f64,
    /// The skills' times, speeds and distances (`[crr]`).
    pub timing: crate::config::CrrConfig,
}

impl SkillSettings {
    /// The times, speeds and distances of `[crr]` and the reach's tolerance, with empty
    /// postures and locations (to be filled in from the robot and the task).
    pub fn timing(c: &crate::config::CrrConfig, tolerance_px: f64) -> Self {
        Self {
            home: Vec::new(),
            sleep: Vec::new(),
            colors: Vec::new(),
            look_from: Point3::origin(),
            release_height: 0.0,
            survey: false,
            arm: Vec::new(),
            gripper: String::new(),
            camera: 0,
            grasp_point: 0,
            taught: (0.0, 0.0),
            tolerance_px,
            timing: *c,
        }
    }
}

/// One phase of a skill on the body.
#[derive(Debug, Clone)]
enum Phase {
    /// Joint motion to `goal` (arm DOFs, computed when the phase starts unless given).
    Move(Goal),
    /// Servo with the visuomotor module until converged.
    Servo,
    /// Wait until the visual module sees the object.
    See,
    /// Close the jaws until the gripper holds something.
    Close,
    /// Find every container in the eye's next frame (looking over the floor), and queue the
    /// centring over each.
    Find,
    /// Place container k again from the eye's next frame, looking down over where it was
    /// placed; look again (at most `crr.centre_looks` times) until it is centred.
    Centre { k: usize, looks: u32 },
    /// Open the jaws and wait `s`.
    Open(f64),
}

#[derive(Debug, Clone)]
enum Goal {
    Posture(Vec<f64>),
    /// The grasp point `behind_m` behind the object along the tool's axis, the tool's
    /// orientation kept.
    Object {
        behind_m: f64,
    },
    /// The grasp point at the release height above container k, the tool pointing down.
    Location(usize),
    /// The eye at the task's `look_from`, looking down.
    Look,
    /// The eye `crr.centre_height_m` above where container k was placed, looking down.
    Above(usize),
}

/// A skill under way.
#[derive(Debug, Clone)]
struct Act {
    /// The MDP action (`None`: the arm going home after a punishment).
    action: Option<usize>,
    state: usize,
    decided: bool,
    phases: VecDeque<Phase>,
    /// When the current phase started (us), and the motion it runs (from, to, duration s).
    since: Option<u64>,
    motion: Option<(Vec<f64>, Vec<f64>, f64)>,
    /// Since when the servo error has been within tolerance (us).
    settled: Option<u64>,
}

/// The cognitive module.
pub struct CognitiveNode {
    mind: Cognition,
    model: crate::model::RobotModel,
    base: Isometry3<f64>,
    skills: SkillSettings,
    /// Skills taken without choosing.
    given: Vec<Skill>,
    trial: u32,
    act: Option<Act>,
    /// The cue heard in this trial, before the listening state was reached.
    cue: Option<String>,
    /// Whether the listening decision of this trial was made.
    cue_used: bool,
    /// A cue heard after it, while this trial ends: the next trial's.
    next_cue: Option<String>,
    /// When the current state was entered (us).
    entered: u64,
    /// When the last decided act ended (us), and whether a word came since.
    decided_end: Option<u64>,
    word_since: bool,
    /// Whether a decided act ended in this trial.
    decided_in_trial: bool,
    punished: bool,
    /// The object's position estimated by the last reach (world).
    object: Option<Point3<f64>>,
    /// Where the eye placed each container (its centre on the floor, world); `None` until seen.
    places: Vec<Option<Point3<f64>>>,
    /// Why the run cannot go on (a container not found): the node fails with it.
    fatal: Option<String>,
    /// Where learned state is saved at the end, and under which name.
    save: Option<(PathBuf, String)>,
    /// Where what it learned is reported at the end.
    report: Option<LearnedSlot>,
    /// The labelled decisions' values as each trial ended.
    q_by_trial: Vec<QAtTrial>,
}

impl CognitiveNode {
    /// The module with `mind` (what it knows: fresh, or loaded from a state directory) for
    /// `spec`, moving with `skills`; `given` skills are taken without choosing.
    pub fn new(
        mind: Cognition,
        spec: &RobotSpec,
        skills: SkillSettings,
        given: Vec<Skill>,
    ) -> Self {
        let places = vec![None; skills.colors.len()];
        Self {
            mind,
            model: spec.model.clone(),
            base: spec.base_pose,
            skills,
            given,
            trial: 1,
            act: None,
            cue: None,
            cue_used: false,
            next_cue: None,
            entered: 0,
            decided_end: None,
            word_since: false,
            decided_in_trial: false,
            punished: false,
            object: None,
            places,
            fatal: None,
            save: None,
            report: None,
            q_by_trial: Vec::new(),
        }
    }

    /// Leaves what it learned in `slot` when the run stops.
    pub fn reporting_to(mut self, slot: LearnedSlot) -> Self {
        self.report = Some(slot);
        self
    }

    /// Saves the Q-table and episodic memory into `state` when the run stops, as learned by
    /// `learner` (the task's name).
    pub fn saving_to(mut self, state: PathBuf, learner: &str) -> Self {
        self.save = Some((state, learner.to_owned()));
        self
    }

    fn arm_targets(&self, q: &[f64], n: usize) -> Vec<Option<JointTarget>> {
        let mut t = vec![None; n];
        for (&d, &v) in self.skills.arm.iter().zip(q) {
            t[d] = Some(JointTarget::Position(v));
        }
        t
    }

    /// The arm's joints putting `link` at `goal` (world), from `q` (all DOFs).
    fn ik(&self, link: LinkId, goal: &Isometry3<f64>, q: &[f64]) -> Result<Vec<f64>, String> {
        super::servo::link_ik(&self.model, &self.base, link, goal, q)
            .map(|full| self.skills.arm.iter().map(|&d| full[d]).collect())
    }

    fn goal_of(&self, goal: &Goal, q: &[f64]) -> Result<Vec<f64>, String> {
        match goal {
            Goal::Posture(p) => Ok(self.skills.arm.iter().map(|&d| p[d]).collect()),
            Goal::Object { behind_m } => {
                let object = self.object.ok_or("the object was not located by a reach")?;
                let tool = self.base * self.model.link_pose(q, self.skills.grasp_point);
                let axis = tool.rotation * Vector3::z();
                let at = object - axis * *behind_m;
                self.ik(
                    self.skills.grasp_point,
                    &Isometry3::from_parts(at.coords.into(), tool.rotation),
                    q,
                )
            }
            Goal::Location(k) => {
                let p = self.place(*k)?;
                let h = self.floor_z() + self.skills.release_height;
                self.down_over(self.skills.grasp_point, &p, &[h, h - 0.03, h - 0.06], q)
                    .map_err(|e| {
                        format!(
                            "container {} stands at ({:.3}, {:.3}) m, where the arm cannot let go above it: {e}",
                            k + 1,
                            p.x,
                            p.y
                        )
                    })
            }
            Goal::Look => self
                .ik(self.skills.camera, &release_pose(&self.skills.look_from), q)
                .map_err(|e| format!("the eye cannot look down from look_from: {e}")),
            Goal::Above(k) => {
                let p = self.place(*k)?;
                let h = self.floor_z() + self.skills.timing.centre_height_m;
                self.down_over(self.skills.camera, &p, &[h, h - 0.05, h - 0.1], q)
                    .map_err(|e| {
                        format!(
                            "the eye cannot look down over container {} at ({:.3}, {:.3}) m: {e}",
                            k + 1,
                            p.x,
                            p.y
                        )
                    })
            }
        }
    }

    /// The arm's joints putting `link` over `p` (x, y), its z axis pointing down: the first
    /// pose the arm can take at the `heights` (world z) in turn, the link facing away from the
    /// base or turned a quarter or a half turn about the vertical (which a look straight down
    /// and a release do not mind).
    fn down_over(
        &self,
        link: LinkId,
        p: &Point3<f64>,
        heights: &[f64],
        q: &[f64],
    ) -> Result<Vec<f64>, String> {
        let mut last = String::new();
        for &z in heights {
            for turn in [0.0, 0.5, -0.5, 1.0] {
                let pose = looking_down(
                    &Point3::new(p.x, p.y, z),
                    p.y.atan2(p.x) + turn * std::f64::consts::PI,
                );
                match self.ik(link, &pose, q) {
                    Ok(goal) => return Ok(goal),
                    Err(e) => last = e,
                }
            }
        }
        Err(last)
    }

    /// Where the eye placed container k (`k` from 0).
    fn place(&self, k: usize) -> Result<Point3<f64>, String> {
        self.places
            .get(k)
            .copied()
            .flatten()
            .ok_or_else(|| format!("container {} has not been seen", k + 1))
    }

    /// The floor's height: the plane the robot's base stands on.
    fn floor_z(&self) -> f64 {
        self.base.translation.z
    }

    /// The eye's pose (world) at joints `q`.
    fn eye_pose(&self, q: &[f64]) -> Isometry3<f64> {
        self.base * self.model.link_pose(q, self.skills.camera)
    }

    /// No frame yet after `elapsed` s of a look: wait, or, once `crr.localize_timeout_s` has
    /// passed, fail the run (the containers cannot be found without the eye).
    fn no_frame(&mut self, elapsed: f64, what: &str) -> Option<Result<(), String>> {
        let limit = self.skills.timing.localize_timeout_s;
        if elapsed <= limit {
            return None;
        }
        self.fatal = Some(format!(
            "the eye gave no frame in {limit} s {what} (is the pipeline's cognitive node's input \
             'eye' wired to the camera?)"
        ));
        Some(Err("the eye gave no frame".into()))
    }

    /// The eye's frame exposed after `since` (us), if one came.
    fn frame_since<'a>(io: &'a Io<'_>, since: u64) -> Option<&'a CameraFrame> {
        io.latest::<CameraFrame>(IN_EYE)
            .filter(|f| f.stamp_us >= since)
    }

    /// Starts the skill of `action` (or the arm going home after a punishment).
    fn start(&mut self, action: Option<usize>, decided: bool) {
        let skill = action.map(|a| self.mind.mdp().skills[a]);
        let home = Goal::Posture(self.skills.home.clone());
        let phases: Vec<Phase> = match skill {
            Some((Skill::Initialize, _))
                if self.skills.survey && self.places.iter().any(Option::is_none) =>
            {
                vec![
                    Phase::Open(0.3),
                    Phase::Move(Goal::Look),
                    Phase::Find,
                    Phase::Move(home),
                ]
            }
            None | Some((Skill::Restart | Skill::Initialize, _)) => {
                vec![Phase::Open(0.3), Phase::Move(home)]
            }
            Some((Skill::Localize, _)) => vec![Phase::See],
            Some((Skill::Reach, _)) => vec![Phase::Servo],
            Some((Skill::Sleep, _)) => vec![Phase::Move(Goal::Posture(self.skills.sleep.clone()))],
            Some((Skill::Grasp, _)) => vec![
                Phase::Move(Goal::Object {
                    behind_m: self.skills.timing.approach_m,
                }),
                Phase::Move(Goal::Object { behind_m: 0.0 }),
                Phase::Close,
            ],
            Some((Skill::Recall, _)) => Vec::new(),
            Some((Skill::Release, loc)) => vec![
                Phase::Move(Goal::Location(
                    usize::from(loc.unwrap_or(1)).saturating_sub(1),
                )),
                Phase::Open(0.5),
            ],
        };
        self.act = Some(Act {
            action,
            state: self.mind.state(),
            decided,
            phases: phases.into(),
            since: None,
            motion: None,
            settled: None,
        });
    }

    /// Runs the current phase; `Some(Ok(()))` when the whole skill is done, `Some(Err(why))`
    /// when it failed.
    fn run_phase(&mut self, io: &mut Io<'_>, q: &[f64]) -> Option<Result<(), String>> {
        let now = io.now().us();
        let n = q.len();
        let act = self.act.as_mut()?;
        let Some(phase) = act.phases.front().cloned() else {
            return Some(Ok(()));
        };
        let since = *act.since.get_or_insert(now);
        let elapsed = (now - since) as f64 * 1e-6;
        let next = |act: &mut Act| {
            act.phases.pop_front();
            act.since = None;
            act.motion = None;
            act.settled = None;
        };
        match phase {
            Phase::Open(wait) => {
                if elapsed == 0.0 {
                    io.publish(
                        OUT_HANDS,
                        HandCommand {
                            hand: self.skills.gripper.clone(),
                            action: HandAction::Open,
                        },
                    );
                }
                if elapsed >= wait {
                    next(act);
                }
            }
            Phase::See => match io.latest::<ImageFeatures>(IN_FEATURES) {
                Some(f) if f.lost.is_none() && f.stamp_us >= since => next(act),
                _ if elapsed > self.skills.timing.localize_timeout_s => {
                    return Some(Err(format!(
                        "the object was not seen in {} s",
                        self.skills.timing.localize_timeout_s
                    )));
                }
                _ => {}
            },
            Phase::Servo => {
                if elapsed == 0.0 {
                    io.publish(
                        OUT_VIC,
                        ServoCommand {
                            stamp_us: now,
                            active: true,
                        },
                    );
                }
                let stop = |io: &mut Io<'_>| {
                    io.publish(
                        OUT_VIC,
                        ServoCommand {
                            stamp_us: now,
                            active: false,
                        },
                    )
                };
                let status = io
                    .latest::<ServoStatus>(IN_SERVO)
                    .filter(|s| s.stamp_us > since)
                    .cloned();
                if let Some(s) = &status {
                    if let Some(why) = &s.lost {
                        stop(io);
                        return Some(Err(format!("the object was lost: {why}")));
                    }
                    if s.error_px <= self.skills.tolerance_px {
                        let t0 = *act.settled.get_or_insert(now);
                        if (now - t0) as f64 * 1e-6 >= self.skills.timing.settle_s {
                            stop(io);
                            // Where the object is: the features' centroid at the depth its
                            // area gives, from the camera where the joints put it.
                            let located = io.latest::<ImageFeatures>(IN_FEATURES).and_then(|f| {
                                locate(f, self.skills.taught).map(|p| {
                                    let cam =
                                        self.base * self.model.link_pose(q, self.skills.camera);
                                    cam * p
                                })
                            });
                            self.object = located;
                            // Hold the arm where it stopped.
                            let here: Vec<f64> = self.skills.arm.iter().map(|&d| q[d]).collect();
                            io.publish(
                                OUT_PRC,
                                JointCommand {
                                    targets: self.arm_targets(&here, n),
                                },
                            );
                            let act = self.act.as_mut()?;
                            next(act);
                            return if self.object.is_some() {
                                None
                            } else {
                                Some(Err("the object's position could not be measured".into()))
                            };
                        }
                    } else {
                        act.settled = None;
                    }
                }
                if elapsed > self.skills.timing.reach_timeout_s {
                    stop(io);
                    return Some(Err(format!(
                        "the servo did not converge in {} s (error {:.1} px)",
                        self.skills.timing.reach_timeout_s,
                        status.map_or(f64::NAN, |s| s.error_px)
                    )));
                }
            }
            Phase::Close => {
                if elapsed == 0.0 {
                    io.publish(
                        OUT_HANDS,
                        HandCommand {
                            hand: self.skills.gripper.clone(),
                            action: HandAction::Close,
                        },
                    );
                }
                let holds = io.latest::<GripState>(IN_GRIP).is_some_and(|g| {
                    g.stamp_us > since && g.holding.iter().any(|(h, _)| *h == self.skills.gripper)
                });
                if holds {
                    next(act);
                } else if elapsed > self.skills.timing.grip_timeout_s {
                    return Some(Err(format!(
                        "the gripper held nothing after {} s",
                        self.skills.timing.grip_timeout_s
                    )));
                }
            }
            Phase::Find => {
                let Some(f) = Self::frame_since(io, since) else {
                    return self.no_frame(elapsed, "to find the containers");
                };
                let (rgb, k) = (f.image.rgb(), f.image.intrinsics());
                let eye = self.eye_pose(q);
                let mut centring = Vec::new();
                for (i, range) in self.skills.colors.iter().enumerate() {
                    let placed = region(rgb, k, range)
                        .ok()
                        .and_then(|r| on_plane(&eye, r.centroid, self.floor_z()));
                    let Some(p) = placed else {
                        let ahead = on_plane(&eye, [0.0, 0.0], self.floor_z())
                            .map_or_else(String::new, |c| {
                                format!(" over the floor around ({}, {}) m", cm(c.x), cm(c.y))
                            });
                        self.fatal = Some(format!(
                            "container {} ({range}) is not in the eye's view: it looked down \
                             from {}{ahead}; no release is made without seeing where it stands",
                            i + 1,
                            metres(&eye.translation.vector.into()),
                        ));
                        return Some(Err(format!("container {} was not found", i + 1)));
                    };
                    self.places[i] = Some(p);
                    centring.push(Phase::Move(Goal::Above(i)));
                    centring.push(Phase::Centre { k: i, looks: 1 });
                }
                let act = self.act.as_mut()?;
                next(act);
                for p in centring.into_iter().rev() {
                    act.phases.push_front(p);
                }
            }
            Phase::Centre { k: i, looks } => {
                let Some(f) = Self::frame_since(io, since) else {
                    return self.no_frame(elapsed, &format!("to centre over container {}", i + 1));
                };
                let eye = self.eye_pose(q);
                let range = self.skills.colors[i];
                let seen = region(f.image.rgb(), f.image.intrinsics(), &range).ok();
                let placed = seen.as_ref().and_then(|r| {
                    on_plane(&eye, r.centroid, self.floor_z()).map(|p| (p, r.centroid, r.cut))
                });
                let Some((p, c, cut)) = placed else {
                    self.fatal = Some(format!(
                        "container {} ({range}) left the eye's view when it looked down from {} \
                         over where it had seen it",
                        i + 1,
                        metres(&eye.translation.vector.into()),
                    ));
                    return Some(Err(format!("container {} was lost", i + 1)));
                };
                self.places[i] = Some(p);
                let off = c[0].hypot(c[1]);
                tracing::debug!(
                    container = i + 1,
                    looks,
                    eye_x = eye.translation.x,
                    eye_y = eye.translation.y,
                    eye_z = eye.translation.z,
                    x = p.x,
                    y = p.y,
                    off,
                    cut,
                    "a centring look"
                );
                let act = self.act.as_mut()?;
                next(act);
                if cut || off > self.skills.timing.centred_within {
                    if looks >= self.skills.timing.centre_looks {
                        self.fatal = Some(format!(
                            "the eye could not centre over container {} ({range}) in {looks} \
                             looks: its centroid stayed {off:.3} from the image's centre{}",
                            i + 1,
                            if cut {
                                ", cut by the image's border"
                            } else {
                                ""
                            }
                        ));
                        return Some(Err(format!("container {} was not centred", i + 1)));
                    }
                    act.phases.push_front(Phase::Centre {
                        k: i,
                        looks: looks + 1,
                    });
                    act.phases.push_front(Phase::Move(Goal::Above(i)));
                } else {
                    tracing::info!(
                        container = i + 1,
                        x = p.x,
                        y = p.y,
                        looks,
                        "the eye found the container"
                    );
                }
            }
            Phase::Move(goal) => {
                if act.motion.is_none() {
                    let from: Vec<f64> = self.skills.arm.iter().map(|&d| q[d]).collect();
                    let to = match self.goal_of(&goal, q) {
                        Ok(t) => t,
                        Err(e) => {
                            if matches!(goal, Goal::Look | Goal::Above(_)) {
                                // Not finding the containers, the robot cannot release at all.
                                self.fatal = Some(format!("the containers cannot be found: {e}"));
                            }
                            return Some(Err(e));
                        }
                    };
                    let far = from
                        .iter()
                        .zip(&to)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    let dur =
                        (far / self.skills.timing.joint_speed).max(self.skills.timing.min_move_s);
                    let act = self.act.as_mut()?;
                    act.motion = Some((from, to, dur));
                }
                let (from, to, dur) = self.act.as_ref()?.motion.clone()?;
                let s = min_jerk(elapsed / dur);
                let at: Vec<f64> = from.iter().zip(&to).map(|(a, b)| a + s * (b - a)).collect();
                io.publish(
                    OUT_PRC,
                    JointCommand {
                        targets: self.arm_targets(&at, n),
                    },
                );
                if elapsed >= dur + 0.3 {
                    // Arrived when every arm joint measures within ARRIVED_RAD of its goal.
                    let off = self
                        .skills
                        .arm
                        .iter()
                        .zip(&to)
                        .map(|(&d, g)| (q[d] - g).abs())
                        .fold(0.0, f64::max);
                    if off <= ARRIVED_RAD {
                        next(self.act.as_mut()?);
                    } else if elapsed >= dur + 0.3 + ARRIVE_TIMEOUT_S {
                        return Some(Err(format!(
                            "the arm did not arrive: a joint stayed {off:.3} rad from its goal \
                             {ARRIVE_TIMEOUT_S} s after the motion's end"
                        )));
                    }
                }
            }
        }
        None
    }

    /// A skill ended: the outcome goes to the cycle and on the steps topic.
    fn finish(&mut self, io: &mut Io<'_>, result: Result<(), String>) {
        let Some(act) = self.act.take() else { return };
        let now = io.now().us();
        let Some(a) = act.action else {
            // The arm is home after a punishment: the trial is over.
            self.new_trial(now);
            return;
        };
        let (skill, location) = self.mind.mdp().skills[a];
        let outcome = match (&result, skill) {
            (Err(_), _) => "failed".to_string(),
            (Ok(()), Skill::Recall) => self.mind.recall(),
            (Ok(()), _) => "done".to_string(),
        };
        let mdp = self.mind.mdp();
        let step = CognitiveStep {
            stamp_us: now,
            trial: self.trial,
            state: mdp.states[act.state].0.clone(),
            action: mdp.actions[a].0.clone(),
            skill: skill_name(skill).into(),
            location,
            decided: act.decided,
            outcome: outcome.clone(),
            why: result.err(),
        };
        if let Some(why) = &step.why {
            tracing::info!(trial = self.trial, skill = %step.skill, "failed: {why}");
        }
        let step_failed = step.why.is_some();
        io.publish(OUT_STEPS, step);
        self.mind.outcome(a, &outcome);
        self.entered = now;
        if act.decided {
            self.decided_in_trial = true;
            self.decided_end = Some(now);
            self.word_since = false;
        }
        if skill == Skill::Restart {
            self.new_trial(now);
        } else if step_failed
            && !self.decided_in_trial
            && self.mind.state() == self.mind.mdp().start
        {
            // A skill failed before any decision (the object not found): the trial cannot go
            // on, and nothing was decided to learn from. The next trial starts over.
            self.new_trial(now);
        }
    }

    fn new_trial(&mut self, now: u64) {
        self.mind.begin();
        self.q_by_trial.push(QAtTrial {
            trial: self.trial,
            q: self.mind.labelled_decisions().iter().map(|d| d.2).collect(),
        });
        self.trial += 1;
        self.cue = self.next_cue.take();
        self.cue_used = false;
        self.punished = false;
        self.decided_in_trial = false;
        self.decided_end = None;
        self.object = None;
        self.entered = now;
    }

    /// Whether the trial is ending: its state leads only back to the start (a restart).
    fn ending(&self) -> bool {
        let mdp = self.mind.mdp();
        let avail = mdp.available(self.mind.state());
        avail.len() == 1 && mdp.skills[avail[0]].0 == Skill::Restart
    }

    /// Whether the module is still waiting for the experimenter's word on its last decision.
    fn awaiting_word(&self, now: u64) -> bool {
        self.decided_end.is_some_and(|t| {
            !self.word_since && (now - t) as f64 * 1e-6 < self.skills.timing.feedback_s
        })
    }
}

/// The tool pointing down with the grasp point at `p`, turned to face it from the base.
fn release_pose(p: &Point3<f64>) -> Isometry3<f64> {
    looking_down(p, p.y.atan2(p.x))
}

/// A frame at `p` whose z axis points down, its x axis at heading `yaw` (world).
fn looking_down(p: &Point3<f64>, yaw: f64) -> Isometry3<f64> {
    let rot = nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, yaw)
        * nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    Isometry3::from_parts(p.coords.into(), rot)
}

/// The object's centre in the camera's frame from its features: their centroid (normalised
/// coordinates) at the depth its area gives against the goal image's (Z*, m00*).
fn locate(f: &ImageFeatures, (z_star, m00_star): (f64, f64)) -> Option<Point3<f64>> {
    if f.lost.is_some() || f.points.is_empty() || f.area <= 0.0 {
        return None;
    }
    let n = f.points.len() as f64;
    let x = f.points.iter().map(|p| p[0]).sum::<f64>() / n;
    let y = f.points.iter().map(|p| p[1]).sum::<f64>() / n;
    let z = depth_from_area(z_star, m00_star, f.area);
    Some(Point3::new(x * z, y * z, z))
}

/// A point as "(x, y, z) m" to the centimetre.
fn metres(p: &Point3<f64>) -> String {
    format!("({}, {}, {}) m", cm(p.x), cm(p.y), cm(p.z))
}

/// A length in metres to the centimetre, with no "-0.00".
fn cm(v: f64) -> String {
    match format!("{v:.2}") {
        s if s == "-0.00" => "0.00".into(),
        s => s,
    }
}

fn skill_name(s: Skill) -> &'static str {
    match s {
        Skill::Initialize => "initialize",
        Skill::Localize => "localize",
        Skill::Reach => "reach",
        Skill::Sleep => "sleep",
        Skill::Grasp => "grasp",
        Skill::Recall => "recall",
        Skill::Release => "release",
        Skill::Restart => "restart",
    }
}

impl Node for CognitiveNode {
    fn start(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.mind.begin();
        // AUC: the auditory module listens for the words this mind can use when heard.
        io.publish(
            OUT_AUC,
            AuditoryCommand {
                words: self.mind.heard_words(),
            },
        );
        Ok(())
    }

    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let now = io.now().us();
        // What was heard: the trial's cue before its listening decision, else feedback.
        while let Some(h) = io.pop::<HeardCue>(IN_HEARD) {
            let is_cue = self.mind.mdp().cue_index(&h.cue).is_some();
            if is_cue && !self.cue_used {
                self.cue = Some(h.cue);
                continue;
            }
            if is_cue
                && (self.punished
                    || self.act.as_ref().is_some_and(|a| a.action.is_none())
                    || self.ending())
            {
                // The experimenter presents again while this trial is ending.
                self.next_cue = Some(h.cue.clone());
            }
            let fb = self.mind.feedback(Some(&h.cue));
            self.word_since = true;
            match fb {
                Feedback::Reward(r) if r < 0.0 => self.punished = true,
                Feedback::Unknown => {
                    tracing::warn!(word = %h.cue, "an unknown word: no stimulus in semantic memory")
                }
                _ => {}
            }
        }
        if let Some(why) = self.fatal.take() {
            return Err(NodeError(why));
        }
        let Some(q) = io
            .latest::<JointStates>(IN_STATES)
            .map(|s| s.position.clone())
        else {
            return Ok(());
        };
        if self.act.is_some() {
            if let Some(result) = self.run_phase(io, &q) {
                self.finish(io, result);
            } else if self.act.as_ref().is_some_and(|a| a.phases.is_empty()) {
                self.finish(io, Ok(()));
            }
            return Ok(());
        }
        if self.punished {
            // A punishment ends the trial: home first.
            self.punished = false;
            self.start(None, false);
            return Ok(());
        }
        let s = self.mind.state();
        let avail = self.mind.mdp().available(s).len();
        // The word on the last decision is awaited before deciding again or ending the trial.
        if (avail != 1 || self.ending()) && self.awaiting_word(now) {
            return Ok(());
        }
        if self.mind.wants_cue() {
            if let Some(c) = self.cue.take() {
                self.mind.hear_cue(Some(&c));
                self.cue_used = true;
            } else if (now - self.entered) as f64 * 1e-6 >= self.skills.timing.cue_s {
                self.mind.hear_cue(None);
                self.cue_used = true;
            } else {
                return Ok(());
            }
        }
        let decides = avail > 1
            && !self
                .mind
                .mdp()
                .available(s)
                .iter()
                .any(|&a| self.given.contains(&self.mind.mdp().skills[a].0));
        match self.mind.decide(&self.given) {
            Some(a) => self.start(Some(a), decides),
            None => self.new_trial(now),
        }
        Ok(())
    }

    fn stop(&mut self, _io: &mut Io<'_>) -> Result<(), NodeError> {
        self.mind.end();
        if let Some(slot) = &self.report {
            let learned = Learned {
                decisions: self
                    .mind
                    .labelled_decisions()
                    .into_iter()
                    .map(|(action, frequency, q)| LabelledDecision {
                        action,
                        frequency,
                        q,
                    })
                    .collect(),
                q_table: self.mind.q_entries(),
                remembered_releases: self.mind.episodic.episodes().len(),
                containers_seen: self
                    .places
                    .iter()
                    .map(|p| p.map(|p| [p.x, p.y, p.z]))
                    .collect(),
                q_by_trial: self.q_by_trial.clone(),
            };
            *slot
                .lock()
                .map_err(|_| NodeError("the learned report was poisoned".into()))? = Some(learned);
        }
        if let Some((dir, learner)) = &self.save {
            crate::decision::store::save_q_table(dir, &self.mind.learned(), learner)
                .map_err(NodeError)?;
            crate::memory::store::save_episodic(dir, &self.mind.episodic).map_err(NodeError)?;
        }
        Ok(())
    }
}
