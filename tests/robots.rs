//! The shipped robots: DOF counts, limits, masses, and the TX-40's kinematics against the
//! benchmark problem's definition.

mod common;

use nalgebra::{Point3, Rotation3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn mybot_ksr_has_the_50_dof_of_table_3() {
    let spec = common::robot("mybot-ksr");
    let names: Vec<&str> = spec.model.dof_names().collect();
    assert_eq!(names.len(), 50);
    let count = |pred: &dyn Fn(&str) -> bool| names.iter().filter(|n| pred(n)).count();
    let arm = |n: &str| {
        [
            "shoulder_pitch",
            "shoulder_roll",
            "shoulder_yaw",
            "elbow",
            "wrist_yaw",
        ]
        .iter()
        .any(|j| n.ends_with(j) && (n.starts_with("l_") || n.starts_with("r_")))
    };
    let hand = |n: &str| {
        ["thumb", "index", "middle", "ring", "little"]
            .iter()
            .any(|j| n == format!("l_{j}") || n == format!("r_{j}"))
    };
    let leg = |n: &str| {
        [
            "hip_yaw",
            "hip_roll",
            "hip_pitch",
            "knee",
            "ankle_pitch",
            "ankle_roll",
        ]
        .iter()
        .any(|j| n.ends_with(j))
    };
    assert_eq!(count(&arm), 10, "arms 5 x 2");
    assert_eq!(count(&hand), 10, "hands 5 x 2");
    assert_eq!(count(&leg), 12, "legs 6 x 2");
    assert_eq!(count(&|n| n == "waist_yaw"), 1, "waist 1");
    // Everything else hangs off the head.
    let head = spec.model.link_by_name("neck_yaw_link").unwrap();
    let head_tree = spec.model.subtree(head);
    let head_dofs = names
        .iter()
        .filter(|n| {
            let j = spec.model.dof_joint(spec.dof(n).unwrap());
            j.name == "neck_yaw" || head_tree.contains(&j.child)
        })
        .count();
    assert_eq!(head_dofs, 17, "head 17");
    assert!((spec.model.total_mass() - 58.0).abs() < 1e-6);
}

#[test]
fn mybot_ksr_stands_142_cm_with_a_head_camera() {
    let spec = common::robot("mybot-ksr");
    let q = vec![0.0; spec.dof_count()];
    let poses = spec.model.link_poses(&q);
    let head = spec.model.link_by_name("head").unwrap();
    let top = spec.base_pose * poses[head] * Point3::new(0.0, 0.0, 0.22);
    assert!((top.z - 1.42).abs() < 0.005, "top of head at {} m", top.z);
    // Soles on the floor.
    let foot = spec.model.link_by_name("l_foot").unwrap();
    let sole = spec.base_pose * poses[foot] * Point3::new(0.0, 0.0, -0.04);
    assert!(sole.z.abs() < 1e-9, "sole at {} m", sole.z);
    // The optical frame looks forward (+x) with image x to the right (-y).
    let cam = spec.base_pose * poses[spec.camera_link];
    let z = cam.rotation * Vector3::z();
    let x = cam.rotation * Vector3::x();
    assert!(
        (z - Vector3::x()).norm() < 1e-9 && (x + Vector3::y()).norm() < 1e-9,
        "z {z:?} x {x:?}"
    );
    assert!(spec.camera.depth && spec.camera.width == 640 && spec.camera.height == 480);
}

#[test]
fn tx40_limits_match_the_benchmark() {
    let spec = common::robot("tx40");
    // Six arm joints, then the gripper's two jaws (not in the benchmark).
    assert_eq!(spec.dof_count(), 8);
    let bench: toml::Table = std::fs::read_to_string(bench_path())
        .unwrap()
        .parse()
        .unwrap();
    let arr = |k: &str| -> Vec<f64> {
        bench["limits"][k]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect()
    };
    let (lo, hi) = (arr("lower"), arr("upper"));
    for (d, (l, u)) in spec.model.position_limits().into_iter().take(6).enumerate() {
        assert!(
            (l - lo[d]).abs() < 1e-12 && (u - hi[d]).abs() < 1e-12,
            "joint {d}"
        );
    }
    // The velocity limits named in the URDF's comment (deg/s).
    let deg = [555.0, 475.0, 585.0, 1035.0, 1135.0, 1575.0];
    for (d, v) in deg.iter().enumerate() {
        let got = spec.model.dof_joint(d).limit.velocity;
        assert!((got - f64::to_radians(*v)).abs() < 1e-3, "joint {d}: {got}");
    }
}

fn bench_path() -> std::path::PathBuf {
    let p =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/bench/tx40-tabletop.toml");
    if p.exists() {
        p
    } else {
        // A fresh clone has the same file committed under tests/data.
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tx40-tabletop.toml")
    }
}

/// The benchmark file's kinematics, written out as its comments give them.
fn bench_points(q: &[f64]) -> [Vector3<f64>; 5] {
    let rz = |a: f64| Rotation3::from_axis_angle(&Vector3::z_axis(), a);
    let ry = |a: f64| Rotation3::from_axis_angle(&Vector3::y_axis(), a);
    let shoulder = rz(q[0]) * Vector3::new(0.0, 0.035, 0.320);
    let elbow = shoulder + rz(q[0]) * ry(q[1]) * Vector3::new(0.0, 0.0, 0.225);
    let wrist = elbow + rz(q[0]) * ry(q[1]) * ry(q[2]) * Vector3::new(0.0, 0.0, 0.225);
    let r5 = rz(q[0]) * ry(q[1]) * ry(q[2]) * rz(q[3]) * ry(q[4]);
    let flange = wrist + r5 * Vector3::new(0.0, 0.0, 0.065);
    let tip = flange + r5 * Vector3::new(0.0, 0.0, 0.100);
    [shoulder, elbow, wrist, flange, tip]
}

#[test]
fn tx40_forward_kinematics_matches_the_benchmark_at_1000_configurations() {
    let spec = common::robot("tx40");
    let m = &spec.model;
    let links =
        ["link_2", "link_3", "link_5", "flange", "tool_tip"].map(|n| m.link_by_name(n).unwrap());
    let mut rng = ChaCha8Rng::seed_from_u64(40);
    let limits = m.position_limits();
    let mut worst = 0.0f64;
    for _ in 0..1000 {
        let q: Vec<f64> = limits
            .iter()
            .map(|&(l, u)| rng.random_range(l..=u))
            .collect();
        let poses = m.link_poses(&q);
        let expected = bench_points(&q);
        for (l, e) in links.iter().zip(&expected) {
            worst = worst.max((poses[*l].translation.vector - e).norm());
        }
    }
    assert!(worst < 1e-9, "largest FK difference {worst} m");
}

#[test]
fn tx40_camera_is_on_the_flange_looking_along_the_tool() {
    let spec = common::robot("tx40");
    let q = vec![0.3, 1.0, -0.5, 0.2, 0.7, -1.1, 0.0, 0.0];
    let poses = spec.model.link_poses(&q);
    let flange = poses[spec.model.link_by_name("flange").unwrap()];
    let cam = poses[spec.camera_link];
    let rel = flange.inverse() * cam;
    assert!((rel.rotation * Vector3::z() - Vector3::z()).norm() < 1e-9);
    assert!(rel.translation.vector.norm() < 0.1);
}

#[test]
fn mybot_hands_close_around_a_bottle() {
    // A 6.6 cm bottle held against the palm with its axis along the fingers' flexion axis: each
    // finger, flexing within its limits, reaches the bottle's surface without starting inside it.
    let spec = common::robot("mybot-ksr");
    let m = &spec.model;
    let r_bottle = 0.033;
    for side in ["l", "r"] {
        let hand = m.link_by_name(&format!("{side}_hand")).unwrap();
        let s = if side == "l" { 1.0 } else { -1.0 };
        for finger in ["index", "middle", "ring", "little"] {
            let d = m.dof_by_name(&format!("{side}_{finger}")).unwrap();
            let link = m.dof_joint(d).child;
            let lim = m.dof_joint(d).limit;
            let mut touched = None;
            for k in 0..=150 {
                let theta = lim.lower + (lim.upper - lim.lower) * k as f64 / 150.0;
                let mut q = vec![0.0; m.dof_count()];
                q[d] = theta;
                let poses = m.link_poses(&q);
                let in_hand = poses[hand].inverse() * poses[link];
                // Bottle axis: along the hand's x, against the palm (palm face at y = -s 0.0125).
                let axis_y = -s * (0.0125 + r_bottle);
                let base = in_hand.translation.vector;
                let tip = in_hand * Point3::new(0.0, 0.0, -0.078);
                let dist =
                    |p: &Vector3<f64>| ((p.y - axis_y).powi(2) + (p.z + 0.06).powi(2)).sqrt();
                let closest = (0..=20)
                    .map(|i| base + (tip.coords - base) * (i as f64 / 20.0))
                    .map(|p| dist(&p))
                    .fold(f64::MAX, f64::min);
                if k == 0 {
                    assert!(
                        closest > r_bottle,
                        "{side}_{finger} starts inside the bottle"
                    );
                }
                if closest <= r_bottle + 0.009 {
                    touched = Some(theta);
                    break;
                }
            }
            assert!(
                touched.is_some(),
                "{side}_{finger} never reaches the bottle"
            );
        }
    }
}

#[test]
fn the_open_right_hand_is_clear_of_the_bottle_it_moves_in_on() {
    // The grasp holds a bottle at MYBOT_GRASP's centre (palm-point frame), its axis along the
    // palm's x. The open hand moving in must not touch it before the palm is there: every
    // finger and the thumb clear of the bottle's surface. (Held against the palm, the open
    // thumb was inside the bottle, and the move in pushed it away and tipped it.)
    let spec = common::robot("mybot-ksr");
    let m = &spec.model;
    let geometry = robotd::ioa::nodes::MYBOT_GRASP;
    let arm = spec.arms.iter().find(|a| a.name == "right").unwrap();
    let poses = m.link_poses(&vec![0.0; m.dof_count()]);
    let o = arm.tip_offset;
    let palm = poses[arm.tip] * nalgebra::Translation3::new(o[0], o[1], o[2]);
    let axis = geometry.axis_in_palm.normalize();
    let centre = geometry.centre_in_palm;
    let r_bottle = 0.033;
    // Distance from a point (palm-point frame) to the bottle's axis.
    let from_axis = |p: &Vector3<f64>| {
        let d = p - centre;
        (d - axis * d.dot(&axis)).norm()
    };
    for finger in ["thumb", "index", "middle", "ring", "little"] {
        let link = m.link_by_name(&format!("r_{finger}_link")).unwrap();
        for c in &m.links[link].collisions {
            let robotd::model::Geometry::Capsule { radius, length } = c.geometry else {
                panic!("r_{finger}_link: a capsule expected");
            };
            let at = palm.inverse() * poses[link] * c.origin;
            let closest = (0..=40)
                .map(|i| at * Point3::new(0.0, 0.0, length * (i as f64 / 40.0 - 0.5)))
                .map(|p| from_axis(&p.coords) - radius)
                .fold(f64::MAX, f64::min);
            assert!(
                closest > r_bottle + 0.002,
                "r_{finger}_link is {:.1} mm from the bottle's axis, inside its {r_bottle} m",
                closest * 1000.0
            );
        }
    }
}
