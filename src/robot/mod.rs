//! A robot as robotd knows it: its URDF model plus `robots/<name>.toml`, the data a URDF cannot
//! hold (the link between brain and joint controllers, the actuator and gain of every joint, the
//! camera, the home posture).

mod spec;

pub use spec::{
    ActuatorGroup, ActuatorParams, Architecture, ArmSpec, CameraRate, CameraSpec, CanNodeSpec,
    Fidelity, HandSpec, LinkSpec, MicrophoneSpec, RobotError, RobotSpec, available_robots,
    find_robot, load_robot,
};
