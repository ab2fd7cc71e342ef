//! A biped's legs following a walking pattern ([`super::walking`]): each sample places the
//! pelvis under the planned centre of mass, turned to the mean heading of the feet, and each
//! leg's joints come from damped-least-squares IK to the planned ankle pose in the pelvis frame.
//!
//! Simplification, said plainly: the floating base is kinematic. The pelvis follows the planned
//! centre of mass (offset by the whole-body CoM's place in the pelvis frame at the walking
//! posture); balance is the pattern's (the ZMP of the cart-table model stays in the support
//! polygon), not the simulation's.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::kinematics::chain::{Chain, IkError, IkSettings};
use super::walking::WalkSample;
use crate::model::DofId;

/// The ankle's height above the floor when the sole is on it (m).
pub const ANKLE_HEIGHT: f64 = 0.04;
/// The pelvis's height while walking (m): knees slightly bent.
pub const PELVIS_HEIGHT: f64 = 0.72;

/// One leg: the chain from the pelvis to the foot and the robot DOFs it moves.
#[derive(Debug, Clone)]
pub struct Leg {
    /// Pelvis to foot.
    pub chain: Chain,
    /// The chain's joints as robot DOFs, in chain order.
    pub dofs: Vec<DofId>,
}

/// Where the legs put the robot for one pattern sample.
#[derive(Debug, Clone)]
pub struct LegPose {
    /// The pelvis in the pattern's floor frame.
    pub pelvis: Isometry3<f64>,
    /// Every leg DOF's position (rad).
    pub joints: Vec<(DofId, f64)>,
    /// The larger of the two legs' IK position errors (m); 0 when both reached.
    pub ik_error_m: f64,
}

/// Both legs of a biped, left then right, with their last joint solution (the next IK's start).
#[derive(Debug, Clone)]
pub struct Legs {
    legs: [Leg; 2],
    q: [Vec<f64>; 2],
    /// The whole body's CoM in the pelvis frame at the walking posture.
    com: Vector3<f64>,
    ik: IkSettings,
}

impl Legs {
    /// The `left` and `right` legs, starting from `q` (indexed by robot DOF), whose whole-body
    /// centre of mass lies at `com` in the pelvis frame.
    pub fn new(left: Leg, right: Leg, q: &[f64], com: Vector3<f64>) -> Self {
        let start = |l: &Leg| l.dofs.iter().map(|&d| q[d]).collect::<Vec<_>>();
        Self {
            q: [start(&left), start(&right)],
            legs: [left, right],
            com,
            ik: IkSettings {
                restarts: 0,
                iterations: 50,
                tol_position: 1e-5,
                tol_rotation: 1e-4,
                rotation_weight: 0.3,
                ..IkSettings::default()
            },
        }
    }

    /// The legs, left then right.
    pub fn legs(&self) -> &[Leg; 2] {
        &self.legs
    }

    /// The CoM height the pattern should plan for (m).
    pub fn com_height(&self) -> f64 {
        PELVIS_HEIGHT + self.com.z
    }

    /// The pelvis and leg joints for pattern sample `s` (in the pattern's floor frame).
    pub fn pose(&mut self, s: &WalkSample) -> LegPose {
        // The pelvis turns with the feet: their mean heading.
        let (ys, yc) = s
            .feet_yaw
            .iter()
            .fold((0.0, 0.0), |(a, b), y| (a + y.sin(), b + y.cos()));
        let yaw = ys.atan2(yc);
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let off = rot * Vector3::new(self.com.x, self.com.y, 0.0);
        let pelvis = Isometry3::from_parts(
            Translation3::new(s.com[0] - off.x, s.com[1] - off.y, PELVIS_HEIGHT),
            rot,
        );
        let inv = pelvis.inverse();
        let mut joints = Vec::new();
        let mut worst: f64 = 0.0;
        for (fi, leg) in self.legs.iter().enumerate() {
            let f = s.feet[fi];
            let ankle = Isometry3::from_parts(
                Translation3::new(f[0], f[1], ANKLE_HEIGHT + f[2]),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), s.feet_yaw[fi]),
            );
            let q = match leg.chain.ik_dls(&(inv * ankle), &self.q[fi], &self.ik) {
                Ok(q) => q,
                Err(IkError::Unreachable {
                    position_m, best, ..
                }) => {
                    worst = worst.max(position_m);
                    best
                }
            };
            joints.extend(leg.dofs.iter().copied().zip(q.iter().copied()));
            self.q[fi] = q;
        }
        LegPose {
            pelvis,
            joints,
            ik_error_m: worst,
        }
    }
}
