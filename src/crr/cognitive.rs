//! CRR's cognitive module as a node (Fig. 2.2, Fig. 2.7): it hears the experimenter (AUS), sees
//! the object (VIS), feels the arm (PRS) and the gripper, and drives the cognitive cycle
//! ([`Cognition`]: the task MDP, Q-learning, episodic and semantic memory) over the simulated
//! time. Each action's skill is carried out on the body: the visuomotor module switched on and
//! off (VIC), joint motions to taught postures and to poses found by inverse kinematics (PRC),
//! and the gripper. The skill's outcome is what the body did, never a draw.
//!
//! The skills (the paper names them, section 2.5.4, but does not say how they move the arm;
//! these are the choices made here):
//! - **initialize**: open the gripper and go to the home posture.
//! - **localize**: the object is found when the visual module sees it.
//! - **reach**: the visuomotor module servos until the feature error stays within the
//!   tolerance (eq. 2.4's e, pixels), and fails if the features are lost or time runs out.
//! - **grasp**: where the object is comes from the last features (their centroid, the depth
//!   from the area taught at the goal image); the grasp point goes to a pre-grasp pose behind
//!   it along the tool's axis, then onto it, both by inverse kinematics, and the jaws close
//!   until they touch. It fails unless the grip state says the gripper holds it.
//! - **recall**: episodic memory's last release.
//! - **release at k**: the grasp point goes above the taught location k, the tool pointing
//!   down, and the jaws open.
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
    AuditoryCommand, CognitiveStep, GripState, HandAction, HandCommand, HeardCue, ImageFeatures,
    JointCommand, JointStates, JointTarget, MsgType, ServoCommand, ServoStatus,
};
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
const OUT_VIC: usize = 0;
const OUT_PRC: usize = 1;
const OUT_HANDS: usize = 2;
const OUT_STEPS: usize = 3;
const OUT_AUC: usize = 4;

/// What the cognitive module knew when it stopped (reported by the run).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Learned {
    /// Table 2.2: each decision the MDP labels, how often it was made, and its Q-value.
    pub decisions: Vec<LabelledDecision>,
    /// Every non-zero Q-value: (state, cue heard, action, Q).
    pub q_table: Vec<crate::decision::QEntry>,
    /// Releases in episodic memory.
    pub remembered_releases: usize,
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
    /// Where the grasp point lets go above each location (world, m), location k at k - 1.
    pub locations: Vec<Point3<f64>>,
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
            locations: Vec::new(),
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
    /// Above location k, the tool pointing down.
    Location(usize),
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
    /// Where learned state is saved at the end, and under which name.
    save: Option<(PathBuf, String)>,
    /// Where what it learned is reported at the end.
    report: Option<LearnedSlot>,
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
            save: None,
            report: None,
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
                let p = self
                    .skills
                    .locations
                    .get(*k)
                    .ok_or_else(|| format!("no release location {}", k + 1))?;
                self.ik(self.skills.grasp_point, &release_pose(p), q)
            }
        }
    }

    /// Starts the skill of `action` (or the arm going home after a punishment).
    fn start(&mut self, action: Option<usize>, decided: bool) {
        let skill = action.map(|a| self.mind.mdp().skills[a]);
        let home = Goal::Posture(self.skills.home.clone());
        let phases: Vec<Phase> = match skill {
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
            Phase::Move(goal) => {
                if act.motion.is_none() {
                    let from: Vec<f64> = self.skills.arm.iter().map(|&d| q[d]).collect();
                    let to = match self.goal_of(&goal, q) {
                        Ok(t) => t,
                        Err(e) => return Some(Err(e)),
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
                    next(self.act.as_mut()?);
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
    let yaw = p.y.atan2(p.x);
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

/// Checks that every taught location can be reached with the tool pointing down from `q`,
/// naming the first that cannot.
pub fn check_locations(spec: &RobotSpec, skills: &SkillSettings, q: &[f64]) -> Result<(), String> {
    for (k, p) in skills.locations.iter().enumerate() {
        super::servo::link_ik(&spec.model, &spec.base_pose, skills.grasp_point, &release_pose(p), q)
            .map_err(|e| {
                format!(
                    "release location {} at ({:.3}, {:.3}, {:.3}) m is out of the arm's reach with the tool pointing down: {e}",
                    k + 1,
                    p.x,
                    p.y,
                    p.z
                )
            })?;
    }
    Ok(())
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
            };
            *slot
                .lock()
                .map_err(|_| NodeError("the learned report was poisoned".into()))? = Some(learned);
        }
        if let Some((dir, learner)) = &self.save {
            crate::decision::store::save_q_table(dir, &self.mind.q_entries(), learner)
                .map_err(NodeError)?;
            crate::memory::store::save_episodic(dir, &self.mind.episodic).map_err(NodeError)?;
        }
        Ok(())
    }
}
