//! Safety as a wrapper around any [`Hardware`]: every command is checked before the backend
//! sees it. Non-finite numbers reject the whole command; positions outside a joint's limits and
//! speeds above its limit are clamped and reported as faults, never changed silently.

use super::{
    Fault, FaultEvent, Hardware, HardwareError, JointTarget, JointTargets, LinkStats, SensorFrame,
};
use crate::clock::Tick;
use crate::msg::{AudioChunk, CameraFrame, GripState, HandCommand};
use crate::robot::RobotSpec;

/// A [`Hardware`] whose commands are checked against the robot's joint limits.
#[derive(Debug)]
pub struct SafetyLimits<H> {
    inner: H,
    faults: Vec<FaultEvent>,
    scratch: Vec<Option<JointTarget>>,
}

impl<H: Hardware> SafetyLimits<H> {
    /// Wraps `inner`.
    pub fn new(inner: H) -> Self {
        Self {
            inner,
            faults: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// The wrapped backend.
    pub fn inner(&self) -> &H {
        &self.inner
    }

    /// The wrapped backend, mutably.
    pub fn inner_mut(&mut self) -> &mut H {
        &mut self.inner
    }
}

impl<H: Hardware> Hardware for SafetyLimits<H> {
    fn spec(&self) -> &RobotSpec {
        self.inner.spec()
    }

    fn sensors(&self) -> &SensorFrame {
        self.inner.sensors()
    }

    fn command(&mut self, targets: &JointTargets) -> Result<(), HardwareError> {
        let model = &self.inner.spec().model;
        let n = model.dof_count();
        if targets.len() != n {
            return Err(HardwareError::WrongLength {
                expected: n,
                got: targets.len(),
            });
        }
        let t_us = self.inner.sensors().stamp.us();
        for (d, t) in targets.iter().enumerate() {
            if let Some(t) = t
                && !t.value().is_finite()
            {
                let joint = model.dof_joint(d).name.clone();
                self.faults.push(FaultEvent {
                    t_us,
                    fault: Fault::NonFiniteTarget {
                        joint: joint.clone(),
                    },
                });
                return Err(HardwareError::NonFinite {
                    joint,
                    value: t.value(),
                });
            }
        }
        self.scratch.clear();
        for (d, t) in targets.iter().enumerate() {
            let joint = model.dof_joint(d);
            let checked = t.map(|t| match t {
                JointTarget::Position(q) => {
                    let applied = joint.limit.clamp(q);
                    if applied != q {
                        self.faults.push(FaultEvent {
                            t_us,
                            fault: Fault::TargetClamped {
                                joint: joint.name.clone(),
                                requested: q,
                                applied,
                            },
                        });
                    }
                    JointTarget::Position(applied)
                }
                JointTarget::Velocity(v) => {
                    let vmax = joint.limit.velocity;
                    let applied = v.clamp(-vmax, vmax);
                    if applied != v {
                        self.faults.push(FaultEvent {
                            t_us,
                            fault: Fault::VelocityClamped {
                                joint: joint.name.clone(),
                                requested: v,
                                applied,
                            },
                        });
                    }
                    JointTarget::Velocity(applied)
                }
            });
            self.scratch.push(checked);
        }
        let scratch = std::mem::take(&mut self.scratch);
        let r = self.inner.command(&scratch);
        self.scratch = scratch;
        r
    }

    fn step(&mut self, tick: &Tick) {
        self.inner.step(tick);
    }

    fn drain_faults(&mut self) -> Vec<FaultEvent> {
        let mut f = std::mem::take(&mut self.faults);
        f.extend(self.inner.drain_faults());
        f.sort_by_key(|e| e.t_us);
        f
    }

    fn link_stats(&self) -> LinkStats {
        self.inner.link_stats()
    }

    fn camera_frame(&mut self) -> Option<CameraFrame> {
        self.inner.camera_frame()
    }

    fn audio(&mut self) -> Option<AudioChunk> {
        self.inner.audio()
    }

    fn command_hand(&mut self, cmd: &HandCommand) -> Result<(), HardwareError> {
        self.inner.command_hand(cmd)
    }

    fn grip_state(&self) -> GripState {
        self.inner.grip_state()
    }

    fn base_pose(&self) -> Option<nalgebra::Isometry3<f64>> {
        self.inner.base_pose()
    }

    fn command_base(&mut self, pose: &nalgebra::Isometry3<f64>) -> Result<(), HardwareError> {
        let v = pose.to_homogeneous();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(HardwareError::NonFinite {
                joint: "base".into(),
                value: f64::NAN,
            });
        }
        self.inner.command_base(pose)
    }
}
