//! The attention module (iOA section 2.3.4, Fig. 5): a state machine that decides where the
//! robot looks, and the head control that turns the decision into neck joint targets.
//!
//! States and transitions (Fig. 5's labels in quotes):
//!
//! | from | event | to |
//! |---|---|---|
//! | Front | look around selected | LookAround |
//! | LookAround | "the object is found" and "a task is recognized" | GazeOM (or the gaze state it left) |
//! | LookAround | "the object is found", "a task is not recognized" | LookAround |
//! | LookAround | objects not found for `search_timeout_s` ("searching is failed") | SearchFailed |
//! | GazeOM | "grasping OM" (hands moved to grasp) | GazeOA |
//! | GazeOA | "manipulation is finished" | GazeOM |
//! | GazeOM, GazeOA | "the object is not found" (objects vanish) | LookAround |
//! | GazeOM, GazeOA, LookAround | "a task is finished" | Front |
//! | SearchFailed | a new task | Front |
//!
//! OM is the moving object, OA the aimed object.

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::model::{DofId, LinkId, RobotModel};

/// Where the robot looks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GazeState {
    /// Straight ahead at the table.
    Front,
    /// Sweeping the head to find objects.
    LookAround,
    /// At the moving object.
    GazeOm,
    /// At the aimed object.
    GazeOa,
    /// Gave up: objects stayed lost too long.
    SearchFailed,
}

/// What the rest of the brain tells the attention module.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GazeEvent {
    /// The behaviour selector chose "look around".
    LookAroundSelected,
    /// Perception sees the task's objects; `task_recognized` if memory recalled a task.
    ObjectsFound { task_recognized: bool },
    /// Perception lost the objects.
    ObjectsLost,
    /// The hands reached OM and grasp it.
    GraspingOm,
    /// The manipulation over OA finished.
    ManipulationFinished,
    /// The task is done.
    TaskFinished,
    /// A new task starts.
    NewTask,
    /// Time passes (s).
    Elapsed(f64),
}

/// `[attention]` settings.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AttentionConfig {
    /// Searching stops after the objects stay lost this long (s).
    pub search_timeout_s: f64,
    /// Neck pitch when looking at the front (rad, positive down).
    pub front_pitch: f64,
    /// Half-width of the look-around sweep of the gaze's yaw (rad): the neck's, and the waist's
    /// beyond `neck_max_yaw` when the robot turns its upper body to look around.
    pub sweep_yaw: f64,
    /// The neck yaw beyond which the waist turns too (rad).
    #[serde(default = "default_neck_max_yaw")]
    pub neck_max_yaw: f64,
    /// Period of the sweep (s).
    pub sweep_period_s: f64,
}

impl AttentionConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.search_timeout_s.is_finite() && self.search_timeout_s > 0.0) {
            return Err(format!(
                "search_timeout_s = {}: must be > 0",
                self.search_timeout_s
            ));
        }
        if !(self.sweep_period_s.is_finite() && self.sweep_period_s > 0.0) {
            return Err(format!(
                "sweep_period_s = {}: must be > 0",
                self.sweep_period_s
            ));
        }
        if !(self.front_pitch.is_finite() && self.sweep_yaw.is_finite() && self.sweep_yaw >= 0.0) {
            return Err("front_pitch and sweep_yaw must be finite, sweep_yaw >= 0".into());
        }
        if self.sweep_yaw > std::f64::consts::PI {
            return Err(format!(
                "sweep_yaw = {}: must be at most pi",
                self.sweep_yaw
            ));
        }
        if !(self.neck_max_yaw.is_finite() && self.neck_max_yaw > 0.0) {
            return Err(format!("neck_max_yaw = {}: must be > 0", self.neck_max_yaw));
        }
        Ok(())
    }
}

fn default_neck_max_yaw() -> f64 {
    1.2
}

/// The gaze state machine.
#[derive(Debug, Clone)]
pub struct Attention {
    state: GazeState,
    resume: GazeState,
    lost_for: f64,
    searching_for: f64,
    timeout: f64,
}

impl Attention {
    /// Starts at the front.
    pub fn new(config: &AttentionConfig) -> Self {
        Self {
            state: GazeState::Front,
            resume: GazeState::GazeOm,
            lost_for: 0.0,
            searching_for: 0.0,
            timeout: config.search_timeout_s,
        }
    }

    /// The current state.
    pub fn state(&self) -> GazeState {
        self.state
    }

    /// How long the current look-around has lasted (s); drives the sweep.
    pub fn searching_for(&self) -> f64 {
        self.searching_for
    }

    /// Applies an event; returns the new state.
    pub fn handle(&mut self, event: GazeEvent) -> GazeState {
        use GazeEvent as E;
        use GazeState as S;
        let next = match (self.state, event) {
            (S::SearchFailed, E::NewTask) => S::Front,
            (S::SearchFailed, _) => S::SearchFailed,
            (_, E::TaskFinished) | (_, E::NewTask) => S::Front,
            (S::Front, E::LookAroundSelected) => S::LookAround,
            (
                S::LookAround,
                E::ObjectsFound {
                    task_recognized: true,
                },
            ) => self.resume,
            (
                S::LookAround,
                E::ObjectsFound {
                    task_recognized: false,
                },
            ) => S::LookAround,
            (S::LookAround, E::Elapsed(dt)) => {
                self.lost_for += dt;
                if self.lost_for >= self.timeout {
                    S::SearchFailed
                } else {
                    S::LookAround
                }
            }
            (s @ (S::GazeOm | S::GazeOa), E::ObjectsLost | E::LookAroundSelected) => {
                self.resume = s;
                S::LookAround
            }
            (
                S::Front,
                E::ObjectsFound {
                    task_recognized: true,
                },
            ) => S::GazeOm,
            (S::GazeOm, E::GraspingOm) => S::GazeOa,
            (S::GazeOa, E::ManipulationFinished) => S::GazeOm,
            (s, _) => s,
        };
        if next == S::LookAround
            && let E::Elapsed(dt) = event
        {
            self.searching_for += dt;
        }
        if next != self.state {
            if next == S::LookAround {
                self.lost_for = 0.0;
                self.searching_for = 0.0;
            }
            if next == S::Front {
                self.resume = S::GazeOm;
            }
        }
        self.state = next;
        next
    }
}

/// Turns a gaze decision into neck yaw and pitch targets (and, with [`HeadControl::with_waist`],
/// a waist yaw that turns the upper body when the neck alone cannot look far enough).
#[derive(Debug, Clone)]
pub struct HeadControl {
    yaw: DofId,
    pitch: DofId,
    camera: LinkId,
    config: AttentionConfig,
    /// The waist's yaw DOF and the neck yaw beyond which the waist takes the rest (rad).
    waist: Option<(DofId, f64)>,
}

/// Where the head control points the head: neck yaw and pitch, and the waist's yaw when it
/// helps (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadTargets {
    /// The waist's yaw, when the head control turns the upper body.
    pub waist: Option<f64>,
    /// Neck yaw.
    pub yaw: f64,
    /// Neck pitch (positive looking down).
    pub pitch: f64,
}

impl HeadControl {
    /// Head control for a robot whose neck has DOFs `yaw` (about z) and `pitch` (about y,
    /// positive looking down) carrying the camera link `camera`.
    pub fn new(yaw: DofId, pitch: DofId, camera: LinkId, config: AttentionConfig) -> Self {
        Self {
            yaw,
            pitch,
            camera,
            config,
            waist: None,
        }
    }

    /// Lets the waist's yaw `waist` turn the upper body for the part of a gaze direction beyond
    /// `neck_max` (rad) of neck yaw: the look-around sweep then covers what is behind the
    /// robot's shoulders, as a person turns their trunk to look around.
    pub fn with_waist(mut self, waist: DofId, neck_max: f64) -> Self {
        self.waist = Some((waist, neck_max.abs()));
        self
    }

    /// Splits a yaw (rad, about the upper body's base) between the neck and the waist.
    fn split(&self, model: &RobotModel, total: f64) -> (Option<f64>, f64) {
        let ly = model.dof_joint(self.yaw).limit;
        match self.waist {
            None => (None, ly.clamp(total)),
            Some((w, neck_max)) => {
                let neck = total.clamp(-neck_max, neck_max);
                let waist = model.dof_joint(w).limit.clamp(total - neck);
                (Some(waist), ly.clamp(total - waist))
            }
        }
    }

    /// The neck (yaw, pitch) that points the camera's optical axis at `target` (world frame),
    /// given the robot's base pose and the other joints at `q`, with the waist taking the yaw
    /// beyond the neck's share when the head control has one. Solved by fixed-point iteration
    /// on the camera's forward kinematics (the camera sits off the neck axes).
    pub fn aim(
        &self,
        model: &RobotModel,
        base: &Isometry3<f64>,
        q: &[f64],
        target: &Point3<f64>,
    ) -> HeadTargets {
        let mut q = q.to_vec();
        let lp = model.dof_joint(self.pitch).limit;
        for _ in 0..8 {
            let cam = base * model.link_pose(&q, self.camera);
            let to = cam.inverse() * target;
            // Camera frame: z forward, x right, y down. Error angles about the head's yaw and
            // pitch axes.
            let d = to.coords;
            if d.z <= 1e-6 && d.norm() < 1e-9 {
                break;
            }
            let yaw_err = (-d.x).atan2(d.z);
            let pitch_err = d.y.atan2(Vector3::new(d.x, 0.0, d.z).norm());
            let total = q[self.yaw] + self.waist.map_or(0.0, |(w, _)| q[w]) + yaw_err;
            let (waist, neck) = self.split(model, total);
            if let (Some(v), Some((w, _))) = (waist, self.waist) {
                q[w] = v;
            }
            q[self.yaw] = neck;
            q[self.pitch] = lp.clamp(q[self.pitch] + pitch_err);
        }
        HeadTargets {
            waist: self.waist.map(|(w, _)| q[w]),
            yaw: q[self.yaw],
            pitch: q[self.pitch],
        }
    }

    /// Head targets for `state`: the front, the look-around sweep (the waist turning too when
    /// the head control has it), OM, OA.
    #[allow(clippy::too_many_arguments)]
    pub fn head_targets(
        &self,
        attention: &Attention,
        model: &RobotModel,
        base: &Isometry3<f64>,
        q: &[f64],
        om: Option<&Point3<f64>>,
        oa: Option<&Point3<f64>>,
    ) -> HeadTargets {
        let at = |yaw: f64| {
            let (waist, yaw) = self.split(model, yaw);
            HeadTargets {
                waist,
                yaw,
                pitch: self.config.front_pitch,
            }
        };
        match attention.state() {
            GazeState::Front | GazeState::SearchFailed => at(0.0),
            GazeState::LookAround => {
                let phase =
                    std::f64::consts::TAU * attention.searching_for() / self.config.sweep_period_s;
                at(self.config.sweep_yaw * phase.sin())
            }
            GazeState::GazeOm => om.map_or(at(0.0), |p| self.aim(model, base, q, p)),
            GazeState::GazeOa => oa.map_or(at(0.0), |p| self.aim(model, base, q, p)),
        }
    }

    /// The look-around sweep for an object lost close by: the sweep's yaw, with the camera
    /// pitched down to where the object was last seen (`near`, world) instead of to the front.
    /// Beside the table the front pitch looks over it; this sweep looks along its top.
    pub fn sweep_near(
        &self,
        attention: &Attention,
        model: &RobotModel,
        base: &Isometry3<f64>,
        q: &[f64],
        near: &Point3<f64>,
    ) -> HeadTargets {
        let mut h = self.head_targets(attention, model, base, q, None, None);
        if attention.state() == GazeState::LookAround {
            h.pitch = self.aim(model, base, q, near).pitch;
        }
        h
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> AttentionConfig {
        AttentionConfig {
            search_timeout_s: 3.0,
            front_pitch: 0.35,
            sweep_yaw: 0.8,
            neck_max_yaw: 1.2,
            sweep_period_s: 4.0,
        }
    }

    #[test]
    fn every_transition_of_fig_5() {
        use GazeEvent as E;
        use GazeState as S;
        let mut a = Attention::new(&config());
        assert_eq!(a.state(), S::Front);
        assert_eq!(a.handle(E::LookAroundSelected), S::LookAround);
        assert_eq!(
            a.handle(E::ObjectsFound {
                task_recognized: false
            }),
            S::LookAround,
            "task not recognized"
        );
        assert_eq!(
            a.handle(E::ObjectsFound {
                task_recognized: true
            }),
            S::GazeOm,
            "task recognized"
        );
        assert_eq!(a.handle(E::GraspingOm), S::GazeOa, "grasping OM");
        assert_eq!(a.handle(E::ObjectsLost), S::LookAround, "object not found");
        assert_eq!(
            a.handle(E::ObjectsFound {
                task_recognized: true
            }),
            S::GazeOa,
            "gaze control resumes"
        );
        assert_eq!(
            a.handle(E::ManipulationFinished),
            S::GazeOm,
            "manipulation finished"
        );
        assert_eq!(a.handle(E::TaskFinished), S::Front, "task finished");
        // Search fails after the timeout, and only a new task leaves that state.
        a.handle(E::LookAroundSelected);
        assert_eq!(a.handle(E::Elapsed(2.0)), S::LookAround);
        assert_eq!(
            a.handle(E::Elapsed(1.5)),
            S::SearchFailed,
            "searching is failed"
        );
        assert_eq!(
            a.handle(E::ObjectsFound {
                task_recognized: true
            }),
            S::SearchFailed
        );
        assert_eq!(a.handle(E::NewTask), S::Front);
        // The front goes straight to gaze control when a task is recognized.
        assert_eq!(
            a.handle(E::ObjectsFound {
                task_recognized: true
            }),
            S::GazeOm
        );
        assert_eq!(
            a.handle(E::LookAroundSelected),
            S::LookAround,
            "look around selected"
        );
        assert_eq!(
            a.handle(E::Elapsed(2.9)),
            S::LookAround,
            "timer restarted on entry"
        );
    }
}
