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
    let unfiltered = frame.depth_mm.clone();
    body.apply(frame, camera, links);
    let found = super::recognize::recognize(frame, settings, classifier)?;
    let mut scene = in_world(&found, frame, camera, stamp_us, frame_seq);
    for (seen, o) in scene.objects.iter_mut().zip(&found.objects) {
        seen.touching = body
            .touching(links, seen.box_center, seen.box_axes, seen.box_half_extents)
            .map(str::to_owned);
        // What a hand holds is hidden by the hand, and moves with it: it is seen as it is.
        seen.occluded =
            seen.touching.is_none() && occluded(&o.object.pixels, &unfiltered, frame.intrinsics);
    }
    Ok(scene)
}

/// A pixel this much nearer the camera than an object's pixel beside it lies in front of the
/// object (mm): more than an object's own relief between neighbouring pixels.
const IN_FRONT_MM: u16 = 30;

/// How far beside an object (px) the pixel that may hide it is looked for: a depth camera
/// returns nothing at the far side of an edge (the shadow a structured-light sensor casts), so
/// the first pixel with a depth may lie a pixel or two off.
const BESIDE_PX: i64 = 3;

/// Whether something nearer the camera borders the object of `pixels` (row-major indices) in
/// the depth image `depth_mm` as it was before the robot's body was filtered out of it: the
/// first pixel with a depth, not the object's own, within [`BESIDE_PX`] of it in a row or a
/// column, is [`IN_FRONT_MM`] or more nearer. The robot's arm over an object, or an object
/// held over another, hides part of it, and the part left in view has another centre: the
/// tracker keeps where it saw the object whole.
pub fn occluded(pixels: &[usize], depth_mm: &[u16], k: crate::msg::Intrinsics) -> bool {
    let (w, h) = (k.width as usize, k.height as usize);
    if depth_mm.len() != w * h {
        return false;
    }
    let mut own = vec![false; w * h];
    for &i in pixels {
        if let Some(o) = own.get_mut(i) {
            *o = true;
        }
    }
    let (w, h) = (w as i64, h as i64);
    pixels.iter().filter(|&&i| i < own.len()).any(|&i| {
        let d = depth_mm[i];
        let (u, v) = ((i as i64) % w, (i as i64) / w);
        d > 0
            && [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|&(du, dv)| {
                    (1..=BESIDE_PX)
                        .map(|r| (u + r * du, v + r * dv))
                        .take_while(|&(x, y)| x >= 0 && y >= 0 && x < w && y < h)
                        .map(|(x, y)| (y * w + x) as usize)
                        .take_while(|&j| !own[j])
                        .find(|&j| depth_mm[j] > 0)
                        .is_some_and(|j| depth_mm[j].saturating_add(IN_FRONT_MM) <= d)
                })
    })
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
            occluded: false,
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
    fn an_object_is_occluded_by_what_is_nearer_beside_it() {
        let k = crate::msg::Intrinsics {
            width: 5,
            height: 3,
            fx: 1.0,
            fy: 1.0,
            cx: 0.0,
            cy: 0.0,
        };
        // The object: pixels 6 and 7 (row 1, columns 1 and 2) at 1 m; the table behind at
        // 1.2 m.
        let object = [6, 7];
        let mut depth = vec![1200u16; 15];
        depth[6] = 1000;
        depth[7] = 1010;
        assert!(!occluded(&object, &depth, k));
        // Something 5 cm nearer above it (row 0, column 2): hidden in part.
        depth[2] = 950;
        assert!(occluded(&object, &depth, k));
        // 2 cm nearer is the object's own relief, not something in front.
        depth[2] = 990;
        assert!(!occluded(&object, &depth, k));
        // Behind the edge's shadow (a pixel with no depth), the nearer pixel is found.
        depth[8] = 0;
        assert!(!occluded(&object, &depth, k));
        depth[9] = 950;
        assert!(occluded(&object, &depth, k));
        // Its own pixels never hide it.
        depth[9] = 1200;
        depth[7] = 900;
        assert!(!occluded(&object, &depth, k));
        assert!(!occluded(&object, &depth[..14], k));
    }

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
