//! Bend body (iOA Table 2, b3): the upper body turned at the waist so that the grasping arm's
//! shoulder comes as near the target as the waist allows, for an object near the body but out
//! of the hand's reach.
//!
//! The simplification, stated: Mybot-KSR's waist has one DOF (Table 3 gives the count, not the
//! axis), and robotd's model has it as a yaw (the gaze turns the upper body with it to look
//! around). So the body is not bent forward: it is turned towards the target, which brings the
//! shoulder, and the arm's reach, round to it.

use nalgebra::Point3;

use crate::model::{DofId, LinkId, RobotModel};

/// Waist angles tried across the joint's range.
const SAMPLES: usize = 81;

/// A turn of the waist less than this nearer (m) is no bend at all.
pub const MIN_GAIN_M: f64 = 0.02;

/// A bend of the body: the waist angle, and the shoulder's distance from the target before
/// and after.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bend {
    /// The waist angle to turn to (rad).
    pub waist: f64,
    /// The shoulder's distance from the target now (m).
    pub from_m: f64,
    /// And at `waist` (m).
    pub to_m: f64,
}

/// The waist angle (within the joint's limits) that brings `shoulder` nearest `target`
/// (world), the robot standing at `base` with its joints at `q`; `None` when no angle brings it
/// [`MIN_GAIN_M`] nearer than it is.
pub fn waist_towards(
    model: &RobotModel,
    base: &nalgebra::Isometry3<f64>,
    q: &[f64],
    waist: DofId,
    shoulder: LinkId,
    target: &Point3<f64>,
) -> Option<Bend> {
    let limit = model.dof_joint(waist).limit;
    let mut q = q.to_vec();
    let distance = |q: &[f64]| {
        let s = base * model.link_pose(q, shoulder);
        (Point3::from(s.translation.vector) - target).norm()
    };
    let from_m = distance(&q);
    let mut best = (q[waist], from_m);
    for i in 0..SAMPLES {
        let a = limit.lower + (limit.upper - limit.lower) * i as f64 / (SAMPLES - 1) as f64;
        q[waist] = a;
        let d = distance(&q);
        if d < best.1 {
            best = (a, d);
        }
    }
    (best.1 < from_m - MIN_GAIN_M).then_some(Bend {
        waist: best.0,
        from_m,
        to_m: best.1,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_waist_turns_the_right_shoulder_round_to_an_object_on_the_left_and_not_for_one_in_front_of_it()
     {
        let robots = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots");
        let spec = crate::robot::load_robot(&robots, "mybot-ksr").unwrap();
        let m = &spec.model;
        let (waist, shoulder) = (
            spec.dof("waist_yaw").unwrap(),
            m.link_by_name("r_shoulder_pitch_link").unwrap(),
        );
        let base = nalgebra::Isometry3::identity();
        let q = spec.home.clone();
        let s = base * m.link_pose(&q, shoulder);
        // An object ahead and to the left: the body turns left (positive yaw), the shoulder
        // comes nearer.
        let left = Point3::new(0.35, 0.25, s.translation.z);
        let b = waist_towards(m, &base, &q, waist, shoulder, &left).unwrap();
        assert!(b.waist > 0.3, "{b:?}");
        assert!(b.to_m < b.from_m - 0.1, "{b:?}");
        // Straight out from the waist's axis through the shoulder: no turn brings it nearer.
        let ahead = Point3::new(
            2.0 * s.translation.x,
            2.0 * s.translation.y,
            s.translation.z,
        );
        assert_eq!(waist_towards(m, &base, &q, waist, shoulder, &ahead), None);
    }
}
