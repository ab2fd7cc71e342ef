//! The situational information of Table 1, computed from the world state: where the robot's
//! links are (forward kinematics of its joint states) and where the objects are (as perception
//! reports them).

use nalgebra::{Isometry3, Point3, Vector3};

use super::doc_mot::{SITUATION_INFO, Situation};
use crate::model::{LinkId, RobotModel};

/// The robot parts Table 1 measures from.
#[derive(Debug, Clone)]
pub struct SituationFrames {
    /// The upper body (s1 is measured from its origin).
    pub upper_body: LinkId,
    /// The hands (s2 is measured from the closer one's origin).
    pub hands: Vec<LinkId>,
}

impl SituationFrames {
    /// Mybot-KSR's frames: the torso and both hands.
    pub fn for_model(model: &RobotModel, upper_body: &str, hands: &[&str]) -> Option<Self> {
        Some(Self {
            upper_body: model.link_by_name(upper_body)?,
            hands: hands
                .iter()
                .map(|h| model.link_by_name(h))
                .collect::<Option<_>>()?,
        })
    }
}

/// The objects a situation is about.
#[derive(Debug, Clone, Copy, Default)]
pub struct SituationObjects {
    /// The target object's pose, if it is perceived.
    pub target: Option<Isometry3<f64>>,
    /// The held object and where it should go, if a procedure moves one.
    pub grasped: Option<Carried>,
}

/// A held object against its goal. Its orientation is its tilt from upright: the objects iOA
/// carries (bottles) are symmetric about their axes, so the tilt is all of the orientation a
/// goal can ask for.
#[derive(Debug, Clone, Copy)]
pub struct Carried {
    /// Where its reference point (a bottle's mouth) is (world, m).
    pub position: Vector3<f64>,
    /// Its tilt from upright (rad).
    pub tilt: f64,
    /// Where the reference point should go (world, m).
    pub goal: Vector3<f64>,
    /// The tilt it should have (rad).
    pub goal_tilt: f64,
}

/// s1..s4 (Table 1's units: m, m, m, degrees). A target that is not perceived is "as far as can
/// be": s1 = s2 = 5 m, the top of Table 1's range; with no held object s3 = s4 = 0.
pub fn situation(
    model: &RobotModel,
    base: &Isometry3<f64>,
    q: &[f64],
    frames: &SituationFrames,
    objects: &SituationObjects,
) -> Situation {
    let far = SITUATION_INFO[0].4;
    let (s1, s2) = match objects.target {
        None => (far, SITUATION_INFO[1].4),
        Some(t) => {
            let poses = model.link_poses(q);
            let p = Point3::from(t.translation.vector);
            let at = |l: LinkId| Point3::from((base * poses[l]).translation.vector);
            let s1 = (p - at(frames.upper_body)).norm();
            let s2 = frames
                .hands
                .iter()
                .map(|&h| (p - at(h)).norm())
                .fold(f64::INFINITY, f64::min);
            (s1, s2)
        }
    };
    let (s3, s4) = match objects.grasped {
        None => (0.0, 0.0),
        Some(c) => (
            (c.position - c.goal).norm(),
            (c.tilt - c.goal_tilt).abs().to_degrees(),
        ),
    };
    [s1, s2, s3, s4]
}

/// A pose at a position with no rotation (for objects given by position only).
pub fn at(p: Vector3<f64>) -> Isometry3<f64> {
    Isometry3::translation(p.x, p.y, p.z)
}
