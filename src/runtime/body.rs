//! The body as a node: it takes joint and hand commands, steps the [`Hardware`] behind it
//! every tick of the schedule, and publishes what the body measures (joint states when the link
//! delivers them; grip, base pose and the CAN bus's load at the link's cycle; camera frames at
//! the camera's; audio as it comes; faults). The hardware is shared so that the run's scoring
//! can read the simulator's truth after each tick: the brain's nodes only ever see the topics.

use std::sync::{Arc, Mutex, MutexGuard};

use super::node::{Io, Node, NodeError, NodeSpec, Port};
use crate::clock::LoopKind;
use crate::hardware::Hardware;
use crate::msg::{
    BasePose, Fault, FaultEvent, HandCommand, JointCommand, JointStates, MsgType, Pose,
};

/// A body shared between its node and the run's scoring.
pub type SharedBody<H> = Arc<Mutex<H>>;

const IN_COMMANDS: usize = 0;
const IN_HANDS: usize = 1;
const IN_BASE: usize = 2;
const IN_JOINTS: usize = 3;
const OUT_STATES: usize = 0;
const OUT_CAMERA: usize = 1;
const OUT_AUDIO: usize = 2;
const OUT_GRIP: usize = 3;
const OUT_BASE: usize = 4;
const OUT_FAULTS: usize = 5;
const OUT_BUS: usize = 6;

/// The body node's ports.
pub const BODY_SPEC: NodeSpec = NodeSpec {
    kind: "body",
    about: "the robot: joint, hand and base commands in (and a second stream of joint commands, \
            `joints`, which set only the joints they name, after the others: the gaze's head, \
            CRR's PRC); joint states, camera, audio, grip, base pose, \
            faults and the CAN bus's load per cycle out (every tick)",
    inputs: &[
        Port::new("commands", MsgType::JointCommand),
        Port::new("hands", MsgType::HandCommand),
        Port::new("base", MsgType::BasePose),
        Port::new("joints", MsgType::JointCommand),
    ],
    outputs: &[
        Port::new("states", MsgType::JointStates),
        Port::new("camera", MsgType::CameraFrame),
        Port::new("audio", MsgType::AudioChunk),
        Port::new("grip", MsgType::GripState),
        Port::new("base", MsgType::BasePose),
        Port::new("faults", MsgType::FaultEvent),
        Port::new("bus", MsgType::BusLoad),
    ],
};

/// The body's node.
pub struct BodyNode<H> {
    hw: SharedBody<H>,
    link: LoopKind,
    /// The stamp of the joint states published last.
    published: Option<u64>,
}

impl<H: Hardware> BodyNode<H> {
    /// The node of `hw`, whose link exchanges states and commands on `link`.
    pub fn new(hw: SharedBody<H>, link: LoopKind) -> Self {
        Self {
            hw,
            link,
            published: None,
        }
    }
}

fn lock<H>(hw: &SharedBody<H>) -> Result<MutexGuard<'_, H>, NodeError> {
    hw.lock()
        .map_err(|_| NodeError("the body's lock was poisoned by a panic".into()))
}

fn publish_faults<H: Hardware>(hw: &mut H, io: &mut Io<'_>) {
    for f in hw.drain_faults() {
        tracing::warn!(t_s = f.t_us as f64 * 1e-6, fault = ?f.fault, "fault");
        io.publish(OUT_FAULTS, f);
    }
}

fn publish_states<H: Hardware>(hw: &H, io: &mut Io<'_>) {
    let s = hw.sensors();
    io.publish(
        OUT_STATES,
        JointStates {
            stamp_us: s.stamp.us(),
            position: s.joints.iter().map(|j| j.position).collect(),
            velocity: s.joints.iter().map(|j| j.velocity).collect(),
        },
    );
}

impl<H: Hardware + Send> Node for BodyNode<H> {
    /// The body's state before the first tick: a controller's first cycle has states to read.
    fn start(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let hw = lock(&self.hw)?;
        publish_states(&*hw, io);
        self.published = Some(hw.sensors().stamp.us());
        Ok(())
    }

    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let tick = *io.tick();
        let mut hw = lock(&self.hw)?;
        let t_us = hw.sensors().stamp.us();
        let mut refused = Vec::new();
        while let Some(c) = io.pop::<JointCommand>(IN_COMMANDS) {
            if let Err(e) = hw.command(&c.targets) {
                refused.push(e.to_string());
            }
        }
        while let Some(c) = io.pop::<JointCommand>(IN_JOINTS) {
            if let Err(e) = hw.command(&c.targets) {
                refused.push(e.to_string());
            }
        }
        while let Some(c) = io.pop::<HandCommand>(IN_HANDS) {
            if let Err(e) = hw.command_hand(&c) {
                refused.push(e.to_string());
            }
        }
        while let Some(b) = io.pop::<BasePose>(IN_BASE) {
            if let Err(e) = hw.command_base(&(&b.pose).into()) {
                refused.push(e.to_string());
            }
        }
        for reason in refused {
            io.publish(
                OUT_FAULTS,
                FaultEvent {
                    t_us,
                    fault: Fault::CommandRefused { reason },
                },
            );
        }
        hw.step(&tick);
        // Joint states as soon as the link has delivered new ones.
        let stamp = hw.sensors().stamp.us();
        if self.published != Some(stamp) {
            publish_states(&*hw, io);
            self.published = Some(stamp);
        }
        let link = tick.fires(self.link);
        if link {
            if io.is_bound(OUT_GRIP) {
                io.publish(OUT_GRIP, hw.grip_state());
            }
            if io.is_bound(OUT_BASE)
                && let Some(p) = hw.base_pose()
            {
                io.publish(
                    OUT_BASE,
                    BasePose {
                        stamp_us: tick.now.us(),
                        pose: Pose::from(&p),
                    },
                );
            }
            if io.is_bound(OUT_BUS)
                && let Some(load) = hw.link_stats().last_cycle
            {
                io.publish(OUT_BUS, load);
            }
        }
        if io.is_bound(OUT_CAMERA)
            && let Some(f) = hw.camera_frame()
        {
            io.publish(OUT_CAMERA, f);
        }
        if io.is_bound(OUT_AUDIO)
            && let Some(a) = hw.audio()
        {
            io.publish(OUT_AUDIO, a);
        }
        if link || tick.fires(LoopKind::Camera) {
            publish_faults(&mut *hw, io);
        }
        Ok(())
    }

    /// Applies the commands still queued (a controller's last word, such as stopping the arm)
    /// and reports the last faults.
    fn stop(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let mut hw = lock(&self.hw)?;
        while let Some(c) = io.pop::<JointCommand>(IN_COMMANDS) {
            let _ = hw.command(&c.targets);
        }
        publish_faults(&mut *hw, io);
        Ok(())
    }
}
