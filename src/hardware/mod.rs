//! The body, as the brain sees it: the [`Hardware`] trait is the only door between them. It
//! reads joint states and sensor frames, takes joint targets, reports faults and is stepped by
//! the schedule. [`SafetyLimits`] wraps any backend with the checks every command must pass.
//! Today the backend is the rapier simulation in [`sim`]; a real robot is a second backend.

pub mod can;
pub mod dsp;
mod limits;
pub mod sim;

use nalgebra::Isometry3;
use serde::Serialize;

use crate::clock::{SimTime, Tick};
use crate::robot::RobotSpec;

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

/// A target for one joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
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

/// Targets for some joints: `None` keeps a joint's previous target.
pub type JointTargets = [Option<JointTarget>];

/// Something went wrong in the body or its link, or a command was changed for safety.
#[derive(Debug, Clone, PartialEq, Serialize)]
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
}

/// A fault with the time it happened.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultEvent {
    /// Simulated time.
    pub t_us: u64,
    /// What happened.
    #[serde(flatten)]
    pub fault: Fault,
}

/// Errors a backend returns (the command is not applied).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HardwareError {
    /// The target list does not have one entry per DOF.
    #[error("expected {expected} joint targets, got {got}")]
    WrongLength { expected: usize, got: usize },
    /// A target is NaN or infinite.
    #[error("joint '{joint}': target {value} is not a finite number")]
    NonFinite { joint: String, value: f64 },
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
}
