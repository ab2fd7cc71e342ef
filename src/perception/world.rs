//! What the head camera saw, placed in the world frame (iOA Fig. 1: "objects ... placed in the
//! world frame from the head's pose"). The camera's pose is the robot's measured base pose
//! composed with forward kinematics of its measured joints: what the brain knows, never the
//! simulator's truth.

use nalgebra::{Isometry3, Point3};

use super::recognize::Perceived;
use crate::model::{LinkId, RobotModel};
use crate::msg::{RgbdFrame, SeenObject, TableScene};

/// The camera's pose in the world: the base pose times the camera link's pose at joints `q`.
pub fn camera_pose(
    model: &RobotModel,
    base: &Isometry3<f64>,
    q: &[f64],
    camera: LinkId,
) -> Isometry3<f64> {
    base * model.link_pose(q, camera)
}

/// Perceives one RGB-D frame in the world, as the robot's perception does: the robot's own
/// body (`body`, its links at `links`) filtered out of the depth, the table plane and the
/// objects on it recognised ([`super::recognize::recognize`]), placed in the world from the
/// camera's pose `camera`, and each object that touches a hand said to. `frame` is left as
/// filtered.
#[allow(clippy::too_many_arguments)]
pub fn perceive_in_world(
    frame: &mut RgbdFrame,
    camera: &Isometry3<f64>,
    links: &[Isometry3<f64>],
    body: &super::self_filter::SelfFilter,
    settings: &super::SegmentSettings,
    classifier: &mut super::cnn::Classifier,
    stamp_us: u64,
    frame_seq: u64,
) -> Result<TableScene, super::recognize::RecognizeError> {
    body.apply(frame, camera, links);
    let found = super::recognize::recognize(frame, settings, classifier)?;
    let mut scene = in_world(&found, frame, camera, stamp_us, frame_seq);
    for seen in &mut scene.objects {
        seen.touching = body
            .touching(links, seen.box_center, seen.box_axes, seen.box_half_extents)
            .map(str::to_owned);
    }
    Ok(scene)
}

/// Every link's pose in the world at joints `q`, the robot's base at `base`.
pub fn link_poses(model: &RobotModel, base: &Isometry3<f64>, q: &[f64]) -> Vec<Isometry3<f64>> {
    let mut poses = model.link_poses(q);
    for p in &mut poses {
        *p = base * *p;
    }
    poses
}

/// The mean colour (RGB, 0 to 1) of the pixels `pixels` (row-major indices) of `frame`.
pub fn mean_color(frame: &RgbdFrame, pixels: &[usize]) -> [f64; 3] {
    let mut sum = [0.0f64; 3];
    let mut n = 0usize;
    for &i in pixels {
        if let Some(px) = frame.rgb.get(3 * i..3 * i + 3) {
            for k in 0..3 {
                sum[k] += f64::from(px[k]);
            }
            n += 1;
        }
    }
    if n == 0 {
        return [0.0; 3];
    }
    sum.map(|s| s / (255.0 * n as f64))
}

/// The perceived table scene in the world frame: the plane (n . x = d) and each object's
/// centroid and box, with its class, score and mean colour, seen by a camera at `camera`.
pub fn in_world(
    perceived: &Perceived,
    frame: &RgbdFrame,
    camera: &Isometry3<f64>,
    stamp_us: u64,
    frame_seq: u64,
) -> TableScene {
    let r = camera.rotation;
    let point = |p: [f64; 3]| {
        let w = camera * Point3::from(p);
        [w.x, w.y, w.z]
    };
    let vector = |v: [f64; 3]| {
        let w = r * nalgebra::Vector3::from(v);
        [w.x, w.y, w.z]
    };
    // Optical frame: n . p + d = 0. World: (R n) . x = (R n) . t - d.
    let n = r * perceived.plane.n();
    let d = n.dot(&camera.translation.vector) - perceived.plane.d;
    let objects = perceived
        .objects
        .iter()
        .map(|o| SeenObject {
            class: o.class.clone(),
            score: f64::from(o.score),
            color: mean_color(frame, &o.object.pixels),
            position: point(o.object.centre),
            box_center: point(o.object.box_center),
            box_axes: o.object.box_axes.map(vector),
            box_half_extents: o.object.box_half_extents,
            region: o.object.region,
            touching: None,
            truncated: {
                let [u0, v0, u1, v1] = o.object.region;
                let k = &frame.intrinsics;
                u0 == 0 || v0 == 0 || u1 + 1 >= k.width || v1 + 1 >= k.height
            },
        })
        .collect();
    TableScene {
        stamp_us,
        frame_seq,
        plane: Some(([n.x, n.y, n.z], d)),
        table: perceived.table_points.iter().map(|&p| point(p)).collect(),
        objects,
        view: Some(crate::msg::CameraView {
            pose: camera.into(),
            intrinsics: frame.intrinsics,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::plane::Plane;
    use crate::perception::recognize::StageTimes;

    #[test]
    fn the_plane_and_points_move_with_the_camera() {
        // A camera 1 m above the floor looking straight down (optical z = world -z).
        let camera = Isometry3::from_parts(
            nalgebra::Translation3::new(0.5, 0.0, 1.0),
            nalgebra::UnitQuaternion::from_axis_angle(
                &nalgebra::Vector3::x_axis(),
                std::f64::consts::PI,
            ),
        );
        // The floor, 1 m ahead along the optical axis: n = (0, 0, -1), n . p + 1 = 0.
        let perceived = Perceived {
            plane: Plane {
                normal: [0.0, 0.0, -1.0],
                d: 1.0,
            },
            table_points: vec![[0.0, 0.0, 1.0]],
            objects: Vec::new(),
            timings: StageTimes {
                segment_ms: 0.0,
                classify_ms: 0.0,
            },
        };
        let frame = RgbdFrame {
            intrinsics: crate::msg::Intrinsics {
                width: 1,
                height: 1,
                fx: 1.0,
                fy: 1.0,
                cx: 0.0,
                cy: 0.0,
            },
            rgb: vec![0; 3],
            depth_mm: vec![0],
        };
        let s = in_world(&perceived, &frame, &camera, 0, 0);
        let (n, d) = s.plane.unwrap();
        // The world's floor z = 0: n = +z, d = 0.
        assert!((n[2] - 1.0).abs() < 1e-12 && d.abs() < 1e-12, "{n:?} {d}");
    }
}
