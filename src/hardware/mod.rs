//! The body, as the brain sees it: the [`Hardware`] trait is the only door between them. It
//! reads joint states and sensor frames, takes joint targets, reports faults and is stepped by
//! the schedule. [`SafetyLimits`] wraps any backend with the checks every command must pass.
//! Today the backend is the rapier simulation in [`sim`]; a real robot is a second backend.

pub mod can;
pub mod dsp;
mod limits;
pub mod sim;

/// The simulated body, for the places that build one (`robotd run` and the tools) and for
/// scoring on its truth; the brain's parts never use these.
pub use sim::camera::{CameraNoise, RenderScene};
pub use sim::voice::{Voice, VoiceError, speak};
pub use sim::{SimBuilder, SimHardware, SimTruth, SimWallTimes};

use nalgebra::Isometry3;
use serde::Serialize;

use crate::clock::{SimTime, Tick};
use crate::msg::{AudioChunk, BusLoad, CameraFrame, GripState, HandCommand};
use crate::robot::RobotSpec;

pub use crate::msg::{Fault, FaultEvent, JointTarget};
pub use limits::SafetyLimits;

/// One joint's measured state.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct JointState {
    /// Position (rad).
    pub position: f64,
    /// Velocity (rad/s).
    pub velocity: f64,
}

/// What the body reports at one instant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorFrame {
    /// When the joint states were last updated from the controllers.
    pub stamp: SimTime,
    /// Joint states per DOF, as delivered by the link (quantised and delayed on a CAN bus).
    pub joints: Vec<JointState>,
    /// Pose of the camera's optical frame in the world (z forward, x right, y down).
    #[serde(skip)]
    pub camera_pose: Isometry3<f64>,
}

/// Targets for some joints: `None` keeps a joint's previous target.
pub type JointTargets = [Option<JointTarget>];

/// Errors a backend returns (the command is not applied).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HardwareError {
    /// The target list does not have one entry per DOF.
    #[error("expected {expected} joint targets, got {got}")]
    WrongLength { expected: usize, got: usize },
    /// A target is NaN or infinite.
    #[error("joint '{joint}': target {value} is not a finite number")]
    NonFinite { joint: String, value: f64 },
    /// The body has no such capability (no hand of that name, no gripper).
    #[error("{0}")]
    Unsupported(String),
}

/// Traffic statistics of the brain-to-controller link.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct LinkStats {
    /// "can" or "controller".
    pub kind: &'static str,
    /// Link cycles run.
    pub cycles: u64,
    /// Frames sent (CAN only).
    pub frames: u64,
    /// Frames lost (CAN only).
    pub dropped: u64,
    /// Mean bus load per cycle, 0 to 1 (CAN only).
    pub bus_load_mean: f64,
    /// Highest bus load in a cycle (CAN only).
    pub bus_load_max: f64,
    /// Bits in the busiest cycle (CAN only).
    pub bits_max: u64,
    /// The traffic of the last cycle that ended (CAN only).
    #[serde(skip)]
    pub last_cycle: Option<BusLoad>,
}

/// A robot body: simulated, or (one day) real.
pub trait Hardware {
    /// The robot this is.
    fn spec(&self) -> &RobotSpec;

    /// The latest sensor frame.
    fn sensors(&self) -> &SensorFrame;

    /// Sets joint targets (one entry per DOF; `None` keeps the previous target). Backends may
    /// assume the targets are finite and within limits: wrap them in [`SafetyLimits`].
    fn command(&mut self, targets: &JointTargets) -> Result<(), HardwareError>;

    /// Advances the body by one schedule tick.
    fn step(&mut self, tick: &Tick);

    /// Faults since the last call.
    fn drain_faults(&mut self) -> Vec<FaultEvent>;

    /// Link traffic so far.
    fn link_stats(&self) -> LinkStats;

    /// The camera's newest frame on its schedule, once per frame: `None` when no frame came
    /// since the last call, or the body has no camera. RGB-D on Mybot-KSR's head, colour on the
    /// TX-40's flange.
    fn camera_frame(&mut self) -> Option<CameraFrame> {
        None
    }

    /// Microphone audio that arrived since the last call, if any.
    fn audio(&mut self) -> Option<AudioChunk> {
        None
    }

    /// Opens or closes a hand or gripper.
    fn command_hand(&mut self, cmd: &HandCommand) -> Result<(), HardwareError> {
        Err(HardwareError::Unsupported(format!(
            "this body has no hand or gripper '{}'",
            cmd.hand
        )))
    }

    /// The measured grip state: which links touch what, what each hand holds.
    fn grip_state(&self) -> GripState {
        GripState::default()
    }

    /// The walking base's pose in the world, for a body that walks.
    fn base_pose(&self) -> Option<Isometry3<f64>> {
        None
    }

    /// Places the walking base (Mybot-KSR's pelvis) at `pose`: the simulation's floating base
    /// is kinematic, posed by the walking controller under its planned centre of mass.
    fn command_base(&mut self, _pose: &Isometry3<f64>) -> Result<(), HardwareError> {
        Err(HardwareError::Unsupported(
            "this body has no walking base".into(),
        ))
    }
}
