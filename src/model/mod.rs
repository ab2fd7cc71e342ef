//! The robot's body as a kinematic tree: links with inertia and collision geometry, joints with
//! axes and limits, loaded from URDF. Forward kinematics and the rigid-body dynamics that the
//! actuator model needs (inverse dynamics by recursive Newton-Euler, joint-space inertia diagonal)
//! live here; they take numbers and return numbers and know nothing of rapier.

mod dynamics;
mod jacobian;
mod tree;
mod urdf;

pub use dynamics::{DynamicsWorkspace, GRAVITY};
pub use tree::isometry as isometry_from_xyz_rpy;
pub use tree::{
    DofId, Geometry, Inertial, Joint, JointId, JointKind, JointLimit, Link, LinkId, RobotModel,
    ShapeInstance,
};
pub use urdf::{UrdfError, load_urdf, parse_urdf};
