//! CRR's simulated experimenter (section 2.5.1, Fig. 2.3) as a node of the world, beside the
//! body: it presents the ball in front of the robot's eye and says the trial's cue through the
//! room (espeak-ng into the simulated microphone), watches what the robot does, and says
//! "great" or "stop". It is part of the simulation, not of the brain: it reads the simulator's
//! truth to judge, as a person looks.
//!
//! What it watches: the robot's acts, as announced on the cognitive module's `steps` (a person
//! sees the arm start to reach or go to sleep), and the result of each in the physics:
//! - a reach is one when the ball truly lies 8 to 22 cm ahead of the eye, within 15 degrees of
//!   its axis; a reach after "go" is rewarded, after "wait" punished;
//! - a sleep is one when the arm truly rests (every joint slower than 0.05 rad/s) with its eye
//!   turned away from the ball (more than 45 degrees off its axis); a sleep after "wait" is
//!   rewarded, after "go" punished, and one that is not a sleep is punished;
//! - a grasp is punished unless the gripper truly holds the ball;
//! - a release is judged once the ball has come to rest (or after 3 s): rewarded when it lies
//!   in a container (within its wall, below its rim) other than the one it landed in last time
//!   in this run (the first anywhere), punished when it lies in the same one or outside them;
//! - any act the robot reports as failed is punished, but for finding the ball: when the robot
//!   reports that it does not see it (presented out of the camera's view), the trial is not
//!   judged, nor counted, and the ball is presented anew.
//!
//! A trial ends at a punishment or at the judgement of a skill in `ends_after`; the ball is
//! then taken away, and the next trial starts once the arm is back home with its gripper empty.
//! A trial's success is its last judgement's. If the robot does nothing judged for 60 s, the
//! trial ends unjudged, as a failure.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Point3, Vector3};
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::decision::experiment::{Cue, cue_order};
use crate::hardware::{Hardware, SafetyLimits, SimHardware, SimTruth, Voice, speak};
use crate::model::LinkId;
use crate::msg::{CognitiveStep, MsgType, Said};
use crate::robot::RobotSpec;
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port, SharedBody};
use crate::task::{Experiment, ShapeSpec};

/// The experimenter's ports.
pub const EXPERIMENTER_SPEC: NodeSpec = NodeSpec {
    kind: "experimenter",
    about: "CRR's simulated experimenter (section 2.5.1): presents the ball, says the cue, \
            watches the robot's acts and judges them in the physics, says great or stop (part \
            of the world: it reads the simulator's truth)",
    inputs: &[Port::new("steps", MsgType::CognitiveStep)],
    outputs: &[Port::new("said", MsgType::Said)],
};

/// A sleeping arm's joints are all slower than this (rad/s).
const SLEEP_REST_RAD_S: f64 = 0.05;
/// A sleeping eye looks more than this far from the ball (degrees).
const SLEEP_AWAY_DEG: f64 = 45.0;

/// How long the experimenter waits for the arm to rest at home before presenting (s).
const HOME_REST_S: f64 = 1.0;
/// How far from home the arm's joints may be for the arm to be home (rad).
const HOME_TOLERANCE_RAD: f64 = 0.03;
/// The longest the experimenter waits for a release's ball to come to rest (s).
const SETTLE_S: f64 = 3.0;
/// The longest a trial goes with nothing judged (s).
const IDLE_TRIAL_S: f64 = 60.0;

/// What happened in one trial, as the experimenter saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialVerdict {
    /// The trial (from 1).
    pub trial: u32,
    /// The cue said.
    pub cue: String,
    /// Its words after acts, in order, each with the act it judged.
    pub judged: Vec<(String, String)>,
    /// Whether its last judgement was a reward.
    pub success: bool,
    /// Where the ball landed at a release (a container's number; 0 for outside them).
    pub landed: Option<u8>,
    /// The robot's acts it saw, in order (the skills announced on `steps`).
    pub acts: Vec<String>,
    /// Why the robot could not start: it reported that it did not see the ball (presented out
    /// of its camera's view). Such a trial is not judged, and not counted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unseen: Option<String>,
}

impl TrialVerdict {
    /// Whether the robot recalled the last release before it released in this trial.
    pub fn recalled_before_release(&self) -> bool {
        let recall = self.acts.iter().position(|a| a == "recall");
        let release = self.acts.iter().position(|a| a == "release");
        matches!((recall, release), (Some(t), Some(r)) if t < r)
    }

    /// Whether the robot remembered the last release before releasing, and the release was
    /// rewarded (the ball lay in the other container): ES2 learned.
    pub fn thought_and_alternated(&self) -> bool {
        self.success
            && self.recalled_before_release()
            && self
                .judged
                .last()
                .is_some_and(|(_, a)| a.starts_with("release"))
    }
}

/// The verdicts, shared with the run's scoring.
pub type Verdicts = Arc<Mutex<Vec<TrialVerdict>>>;

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// Waiting for the arm to rest in its ready posture (since when it has).
    WaitHome(Option<u64>),
    /// The ball presented, the robot watched.
    Watching,
    /// A release seen at this time; waiting for the ball to rest (its last position).
    Settling(u64, Point3<f64>, u8),
    /// Every trial done.
    Done,
}

/// The experimenter.
pub struct ExperimenterNode {
    hw: SharedBody<SafetyLimits<SimHardware>>,
    plan: Experiment,
    cues: Vec<Cue>,
    seed: u64,
    home: Vec<f64>,
    arm: Vec<usize>,
    camera: LinkId,
    voice: Voice,
    spoken: BTreeMap<String, Vec<i16>>,
    phase: Phase,
    trial: u32,
    /// When the ball was presented, and the last judgement's time.
    active_since: u64,
    verdict: Option<TrialVerdict>,
    last_landed: Option<u8>,
    verdicts: Verdicts,
    /// Where the ball is kept between trials (world).
    parking: Isometry3<f64>,
    /// The ball's drift (world, m/s) while it moves: from its presentation until the robot
    /// has reached it.
    drift: Option<Vector3<f64>>,
    /// When it last moved the ball (us).
    moved_at: u64,
}

impl ExperimenterNode {
    /// An experimenter following `plan` with the simulated `hw` of `spec`, whose ready posture
    /// is `ready` (it presents the ball before the eye in that posture), its presentations
    /// drawn from `seed`; it speaks with espeak-ng's default voice (checked now: a missing
    /// voice is this call's error). Its verdicts go to `verdicts`.
    pub fn new(
        hw: SharedBody<SafetyLimits<SimHardware>>,
        spec: &RobotSpec,
        plan: Experiment,
        ready: Vec<f64>,
        seed: u64,
        verdicts: Verdicts,
    ) -> Result<Self, String> {
        let cues = cue_order(&plan.cues, plan.trials, seed)?;
        let voice = Voice::default();
        let mut spoken = BTreeMap::new();
        for w in ["wait", "go", "great", "stop"] {
            spoken.insert(w.to_string(), speak(w, &voice).map_err(|e| e.to_string())?);
        }
        let arm = spec
            .arms
            .first()
            .map(|a| a.dofs.clone())
            .ok_or_else(|| format!("robot '{}' has no arm", spec.name))?;
        let parking = {
            let hw = hw.lock().map_err(|_| "the body's lock was poisoned")?;
            hw.object_pose(&plan.object)
                .ok_or_else(|| format!("no object '{}' in the scene", plan.object))?
        };
        Ok(Self {
            hw,
            cues,
            seed,
            home: ready,
            arm,
            camera: spec.camera_link,
            voice,
            spoken,
            phase: Phase::WaitHome(None),
            trial: 0,
            active_since: 0,
            verdict: None,
            last_landed: None,
            verdicts,
            parking,
            plan,
            drift: None,
            moved_at: 0,
        })
    }

    fn say(&mut self, io: &mut Io<'_>, word: &str, about: String) -> Result<(), NodeError> {
        let samples = match self.spoken.get(word) {
            Some(s) => s.clone(),
            None => speak(word, &self.voice).map_err(|e| NodeError(e.to_string()))?,
        };
        let mut hw = self.lock()?;
        hw.inner_mut().play(samples).map_err(NodeError)?;
        drop(hw);
        io.publish(
            0,
            Said {
                stamp_us: io.now().us(),
                trial: self.trial,
                word: word.into(),
                about,
            },
        );
        Ok(())
    }

    fn lock(&self) -> Result<std::sync::MutexGuard<'_, SafetyLimits<SimHardware>>, NodeError> {
        self.hw
            .lock()
            .map_err(|_| NodeError("the body's lock was poisoned by a panic".into()))
    }

    fn camera_pose(&self, q: &[f64], hw: &SimHardware) -> Isometry3<f64> {
        let spec = hw.spec();
        spec.base_pose * spec.model.link_pose(q, self.camera)
    }

    /// Presents the ball for the next trial and says its cue.
    fn present(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.trial += 1;
        let cue = self.cues[(self.trial - 1) as usize];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(
            self.seed
                .wrapping_mul(0x9E37_79B9)
                .wrapping_add(u64::from(self.trial)),
        );
        let (lo, hi) = (self.plan.present_min, self.plan.present_max);
        let offset = Vector3::from_fn(|i, _| {
            if hi[i] > lo[i] {
                rng.random_range(lo[i]..hi[i])
            } else {
                lo[i]
            }
        });
        {
            let mut hw = self.lock()?;
            let camera = self.camera_pose(&self.home, hw.inner());
            let at = camera * Point3::from(offset);
            let drift = camera.rotation * Vector3::from(self.plan.drift_m_s);
            let sim = hw.inner_mut();
            sim.hold_in_place(&self.plan.object).map_err(NodeError)?;
            sim.place_held_in_place(&self.plan.object, Isometry3::translation(at.x, at.y, at.z))
                .map_err(NodeError)?;
            drop(hw);
            self.drift = (drift.norm() > 0.0).then_some(drift);
        }
        self.verdict = Some(TrialVerdict {
            trial: self.trial,
            cue: cue.word().into(),
            judged: Vec::new(),
            success: false,
            landed: None,
            acts: Vec::new(),
            unseen: None,
        });
        self.active_since = io.now().us();
        self.phase = Phase::Watching;
        tracing::info!(
            trial = self.trial,
            cue = cue.word(),
            "the experimenter presents the ball"
        );
        self.say(io, cue.word(), "cue".into())
    }

    /// Says its judgement of `act`; ends the trial after a punishment or an act that ends it.
    fn judge(
        &mut self,
        io: &mut Io<'_>,
        act: &str,
        good: bool,
        seen: String,
    ) -> Result<(), NodeError> {
        let word = if good { "great" } else { "stop" };
        if let Some(v) = self.verdict.as_mut() {
            v.judged.push((word.into(), format!("{act}: {seen}")));
            v.success = good;
        }
        self.active_since = io.now().us();
        self.say(io, word, format!("{act}: {seen}"))?;
        if !good || self.plan.ends_after.iter().any(|s| s == act) {
            self.end_trial()?;
        } else {
            self.phase = Phase::Watching;
        }
        Ok(())
    }

    fn end_trial(&mut self) -> Result<(), NodeError> {
        self.drift = None;
        if let Some(v) = self.verdict.take() {
            tracing::info!(trial = v.trial, success = v.success, "the trial ends");
            self.verdicts
                .lock()
                .map_err(|_| NodeError("the verdicts were poisoned".into()))?
                .push(v);
        }
        // After the last trial the run ends once the robot is back (it hears the last word).
        self.phase = Phase::WaitHome(None);
        Ok(())
    }

    /// Where the ball lies: in container k (from 1), or 0 outside them.
    fn landed(&self, hw: &SimHardware, ball: &Point3<f64>) -> u8 {
        for (k, c) in self.plan.containers.iter().enumerate() {
            let (Some(pose), Some(o)) = (
                hw.object_pose(c),
                hw.scene_spec().objects.iter().find(|o| o.name == *c),
            ) else {
                continue;
            };
            if crate::run::criteria::particles_inside(&[*ball], &o.shape, &pose) == 1
                && matches!(o.shape, ShapeSpec::Container { .. })
            {
                return (k + 1) as u8;
            }
        }
        0
    }

    fn watch(&mut self, io: &mut Io<'_>, step: CognitiveStep) -> Result<(), NodeError> {
        let cue = self
            .verdict
            .as_ref()
            .map(|v| v.cue.clone())
            .unwrap_or_default();
        let failed = step.outcome == "failed";
        let skill = step.skill.as_str();
        if let Some(v) = self.verdict.as_mut() {
            v.acts.push(skill.to_owned());
        }
        match skill {
            // The robot says it cannot see the ball: the trial cannot start. Nothing is judged
            // (the robot did nothing wrong), and the ball is presented anew in the next trial.
            "localize" if failed => {
                let why = step.why.unwrap_or_else(|| "the ball was not seen".into());
                tracing::warn!(trial = self.trial, "the robot reports: {why}");
                if let Some(v) = self.verdict.as_mut() {
                    v.unseen = Some(why);
                }
                self.end_trial()
            }
            "initialize" | "localize" | "restart" | "recall" => Ok(()),
            _ if failed => self.judge(
                io,
                skill,
                false,
                format!("it failed ({})", step.why.unwrap_or_default()),
            ),
            "reach" => {
                // Reached: the experimenter holds the ball still for the grasp.
                self.drift = None;
                let (ok, seen) = {
                    let hw = self.lock()?;
                    let sim = hw.inner();
                    let camera = self.camera_pose(sim.true_positions(), sim);
                    match sim.object_pose(&self.plan.object) {
                        Some(b) => {
                            let p = camera.inverse() * Point3::from(b.translation.vector);
                            let angle =
                                (p.z / p.coords.norm()).clamp(-1.0, 1.0).acos().to_degrees();
                            let ok = (0.08..=0.22).contains(&p.z) && angle <= 15.0;
                            (
                                ok,
                                format!(
                                    "the ball {:.3} m ahead of the eye, {angle:.1} deg off its axis",
                                    p.z
                                ),
                            )
                        }
                        None => (false, "no ball".into()),
                    }
                };
                if !ok {
                    return self.judge(io, skill, false, format!("not at the ball: {seen}"));
                }
                self.judge(
                    io,
                    skill,
                    cue == "go",
                    format!("reached after '{cue}': {seen}"),
                )
            }
            "sleep" => {
                // The experimenter looks: is the arm still, its eye turned from the ball?
                let asleep = {
                    let hw = self.lock()?;
                    let sim = hw.inner();
                    let fastest = sim
                        .true_velocities()
                        .iter()
                        .fold(0.0_f64, |m, v| m.max(v.abs()));
                    let camera = self.camera_pose(sim.true_positions(), sim);
                    let off = sim.object_pose(&self.plan.object).map(|b| {
                        let p = camera.inverse() * Point3::from(b.translation.vector);
                        (p.z / p.coords.norm()).clamp(-1.0, 1.0).acos().to_degrees()
                    });
                    if fastest >= SLEEP_REST_RAD_S {
                        Err(format!("the arm still moves ({fastest:.2} rad/s)"))
                    } else if off.is_some_and(|a| a <= SLEEP_AWAY_DEG) {
                        Err(format!(
                            "the eye still looks at the ball ({:.0} deg off its axis)",
                            off.unwrap_or_default()
                        ))
                    } else {
                        Ok(())
                    }
                };
                match asleep {
                    Err(why) => self.judge(io, skill, false, format!("not asleep: {why}")),
                    Ok(()) => self.judge(io, skill, cue == "wait", format!("slept after '{cue}'")),
                }
            }
            "grasp" => {
                let holds = {
                    let hw = self.lock()?;
                    hw.grip_state()
                        .holding
                        .iter()
                        .any(|(_, o)| *o == self.plan.object)
                };
                if holds {
                    Ok(())
                } else {
                    self.judge(
                        io,
                        skill,
                        false,
                        "the gripper does not hold the ball".into(),
                    )
                }
            }
            "release" => {
                let hw = self.lock()?;
                let at = hw
                    .inner()
                    .object_pose(&self.plan.object)
                    .map(|p| Point3::from(p.translation.vector))
                    .unwrap_or_else(Point3::origin);
                drop(hw);
                self.phase = Phase::Settling(io.now().us(), at, step.location.unwrap_or(0));
                Ok(())
            }
            _ => Ok(()),
        }
    }
}

impl Node for ExperimenterNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let now = io.now().us();
        match self.phase.clone() {
            Phase::Done => while io.pop::<CognitiveStep>(0).is_some() {},
            Phase::WaitHome(since) => {
                while io.pop::<CognitiveStep>(0).is_some() {}
                let home = {
                    let hw = self.lock()?;
                    let q = hw.true_positions();
                    let qd = hw.true_velocities();
                    self.arm.iter().all(|&d| {
                        (q[d] - self.home[d]).abs() <= HOME_TOLERANCE_RAD && qd[d].abs() < 0.05
                    }) && hw.grip_state().holding.is_empty()
                };
                match (home, since) {
                    (false, _) => self.phase = Phase::WaitHome(None),
                    (true, None) => self.phase = Phase::WaitHome(Some(now)),
                    (true, Some(t)) if (now - t) as f64 * 1e-6 >= HOME_REST_S => {
                        if self.trial as usize >= self.plan.trials {
                            self.phase = Phase::Done;
                            io.complete(format!(
                                "the experimenter's {} trials are done",
                                self.plan.trials
                            ));
                        } else {
                            self.present(io)?;
                        }
                    }
                    _ => {}
                }
            }
            Phase::Watching => {
                if let Some(v) = self.drift {
                    let dt = (now - self.moved_at) as f64 * 1e-6;
                    self.moved_at = now;
                    let mut hw = self.lock()?;
                    let sim = hw.inner_mut();
                    if let Some(p) = sim.object_pose(&self.plan.object) {
                        let next = Isometry3::from_parts(
                            (p.translation.vector + v * dt).into(),
                            p.rotation,
                        );
                        sim.move_held_in_place(&self.plan.object, next)
                            .map_err(NodeError)?;
                    }
                }
                while let Some(step) = io.pop::<CognitiveStep>(0) {
                    self.watch(io, step)?;
                    if self.phase != Phase::Watching {
                        break;
                    }
                }
                if self.phase == Phase::Watching
                    && (now - self.active_since) as f64 * 1e-6 > IDLE_TRIAL_S
                {
                    tracing::warn!(trial = self.trial, "nothing judged for {IDLE_TRIAL_S} s");
                    self.end_trial()?;
                }
            }
            Phase::Settling(t0, last, intended) => {
                let at = {
                    let hw = self.lock()?;
                    hw.inner()
                        .object_pose(&self.plan.object)
                        .map(|p| Point3::from(p.translation.vector))
                        .unwrap_or(last)
                };
                let resting = (at - last).norm() < 1e-4;
                let waited = (now - t0) as f64 * 1e-6;
                if (resting && waited > 0.3) || waited > SETTLE_S {
                    let landed = {
                        let hw = self.lock()?;
                        self.landed(hw.inner(), &at)
                    };
                    if let Some(v) = self.verdict.as_mut() {
                        v.landed = Some(landed);
                    }
                    let alternated = landed != 0 && self.last_landed != Some(landed);
                    let seen = match landed {
                        0 => format!("aimed at {intended}, the ball lies outside the containers"),
                        k => format!(
                            "aimed at {intended}, the ball lies in container {k}, last time {:?}",
                            self.last_landed
                        ),
                    };
                    if landed != 0 {
                        self.last_landed = Some(landed);
                    }
                    // Pick up the ball: the robot must not find it where it fell.
                    {
                        let mut hw = self.lock()?;
                        let sim = hw.inner_mut();
                        sim.hold_in_place(&self.plan.object).map_err(NodeError)?;
                        sim.place_held_in_place(&self.plan.object, self.parking)
                            .map_err(NodeError)?;
                    }
                    self.judge(io, "release", alternated, seen)?;
                } else {
                    self.phase = Phase::Settling(t0, at, intended);
                }
            }
        }
        Ok(())
    }
}
