//! Table-top perception on rendered frames: the RANSAC plane and the objects' recall.

mod common;

use nalgebra::{Isometry3, Point3, Vector3};
use robotd::hardware::sim::camera::{CameraNoise, Intrinsics, RenderScene};
use robotd::perception::synthetic::random_scene;
use robotd::perception::{SegmentSettings, perceive_table};

/// Mybot-KSR's head camera looking down at the table (neck pitched 0.9 rad, as the gaze does
/// when it attends to the table).
fn head_camera() -> (Isometry3<f64>, Intrinsics) {
    let spec = common::robot("mybot-ksr");
    let mut q = spec.home.clone();
    q[spec.dof("neck_pitch").unwrap()] = 0.9;
    let pose = spec.base_pose * spec.model.link_pose(&q, spec.camera_link);
    (pose, Intrinsics::of(&spec.camera))
}

#[test]
fn the_table_plane_and_the_objects_are_found_in_100_rendered_scenes() {
    // At the camera's full 640 x 480 and read 2 x 2 binned, at 320 x 240 (`run.camera_binning`'s
    // default): the same bounds hold at both.
    for binning in [1, 2] {
        table_and_objects_in_100_scenes(binning);
    }
}

fn table_and_objects_in_100_scenes(binning: u32) {
    let (cam, k) = head_camera();
    let k = k.binned(binning);
    // An object seen by 100 pixels at full resolution.
    let min_seen = 100 / (binning * binning) as usize;
    let mut visible = 0;
    let mut found = 0;
    // The open boxes seen, and of them those found whole.
    let mut boxes = (0usize, 0usize);
    let mut worst_angle: f64 = 0.0;
    let mut worst_d: f64 = 0.0;
    for seed in 0..100u64 {
        let n = 1 + (seed % 6) as usize;
        let scene = random_scene(n, seed);
        let rs = RenderScene::from_scene(&scene, &|_| None);
        let (frame, labels) = rs.render_labelled(&cam, &k, &CameraNoise::default(), seed);
        let r = perceive_table(&frame, &SegmentSettings::default()).unwrap();
        // The true table top in the optical frame.
        let top = scene.table.as_ref().unwrap();
        let z = top.center[2] + top.half_extents[2];
        let inv = cam.inverse();
        let n_c = inv.rotation * Vector3::z();
        let d_true = -n_c.dot(&(inv * Point3::new(0.55, 0.0, z)).coords);
        let (n_c, d_true) = if d_true < 0.0 {
            (-n_c, -d_true)
        } else {
            (n_c, d_true)
        };
        let angle = r.plane.n().angle(&n_c).to_degrees();
        worst_angle = worst_angle.max(angle);
        worst_d = worst_d.max((r.plane.d - d_true).abs());
        // Recall: each object seen by at least 100 pixels is the majority of one cluster.
        for (i, it) in rs.items.iter().enumerate() {
            if it.class == "floor" || it.class == "table" {
                continue;
            }
            let seen = labels.iter().filter(|&&l| l as usize == i).count();
            if seen < min_seen {
                continue;
            }
            let open_box = it.class == "box";
            if !open_box {
                visible += 1;
            }
            let matched = r.objects.iter().any(|o| {
                let hits = o
                    .pixels
                    .iter()
                    .filter(|&&p| labels[p] as usize == i)
                    .count();
                hits * 2 > o.pixels.len()
            });
            if open_box {
                // The toy box, open at the top, is seen as its walls apart (the floor between
                // them lies within the table's inlier band): not yet one cluster, a known gap
                // (tasks/toy-in-box.toml's known_gap). Counted, and left out of the recall.
                boxes.0 += 1;
                boxes.1 += usize::from(matched);
            } else if matched {
                found += 1;
            } else {
                let sizes: Vec<(usize, usize)> = r
                    .objects
                    .iter()
                    .map(|o| {
                        (
                            o.points,
                            o.pixels
                                .iter()
                                .filter(|&&p| labels[p] as usize == i)
                                .count(),
                        )
                    })
                    .collect();
                println!(
                    "seed {seed}: missed {} ({seen} px); clusters {sizes:?} plane d {:.3}",
                    it.class, r.plane.d
                );
            }
        }
    }
    let recall = f64::from(found) / f64::from(visible);
    println!("open boxes found whole: {} of {}", boxes.1, boxes.0);
    println!(
        "{} x {}: plane: worst normal {worst_angle:.3} deg, worst offset {:.2} mm; recall {found}/{visible} = {recall:.3}",
        k.width,
        k.height,
        worst_d * 1e3
    );
    assert!(worst_angle < 1.0);
    // An open box's base lies 6 mm over the table, inside the 12 mm that counts as the table
    // (`above_m`): where it fills much of the view, the plane refitted on the inliers rises
    // toward it (5.1 mm in seed 97, a box beside a toy). The widest objects are placed first
    // in these scenes, so boxes are as common as any class.
    assert!(worst_d < 0.006, "worst offset {:.2} mm", worst_d * 1e3);
    assert!(recall >= 0.98);
}

#[test]
fn an_empty_view_and_a_blank_depth_image_are_reported() {
    let (_, k) = head_camera();
    // Looking at the sky: nothing returns.
    let up = Isometry3::translation(0.0, 0.0, 1.0);
    let rs = RenderScene::from_scene(&Default::default(), &|_| None);
    let frame = rs.render(&up, &k, &CameraNoise::default(), 0);
    let e = perceive_table(&frame, &SegmentSettings::default()).unwrap_err();
    assert!(e.to_string().contains("valid pixels"), "{e}");
}

#[test]
fn random_depth_noise_is_no_table() {
    // Each pixel a random depth (0.3 to 4 m), and random colours: no surface at all. RANSAC
    // once found a "table" through the camera's centre in it (d near 0), a plane the camera
    // could only see edge-on.
    use rand::{RngExt, SeedableRng};
    let (_, k) = head_camera();
    let n = (k.width * k.height) as usize;
    for seed in 0..5 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let frame = robotd::msg::RgbdFrame {
            intrinsics: k,
            rgb: (0..3 * n).map(|_| rng.random_range(0..=255u8)).collect(),
            depth_mm: (0..n).map(|_| rng.random_range(300..4000u16)).collect(),
        };
        match perceive_table(&frame, &SegmentSettings::default()) {
            Err(e) => assert!(e.to_string().contains("plane"), "{e}"),
            Ok(r) => panic!(
                "seed {seed}: a table at d = {:.3} m, normal {:?}, in random noise",
                r.plane.d, r.plane.normal
            ),
        }
    }
}

#[test]
fn the_simulated_robot_sees_the_pour_tasks_table() {
    let spec = common::robot("mybot-ksr");
    let task = robotd::task::load_task(&common::data().tasks(), "pour").unwrap();
    let mut q = spec.home.clone();
    q[spec.dof("neck_pitch").unwrap()] = 0.9;
    let config = robotd::config::Config::builtin();
    let sim = robotd::hardware::sim::SimBuilder::new(spec.clone(), &config)
        .scene(&task.scene)
        .start(q)
        .build();
    let frame = sim.render_camera(&CameraNoise::default(), 0);
    let r = perceive_table(&frame, &SegmentSettings::default()).unwrap();
    // The table top is 0.70 m high; the camera about 1.3 m: the plane is 0.5-0.7 m away.
    assert!(r.plane.d > 0.4 && r.plane.d < 0.8, "{}", r.plane.d);
    assert_eq!(
        r.objects.len(),
        task.scene.objects.len(),
        "{:?}",
        r.objects.iter().map(|o| o.points).collect::<Vec<_>>()
    );
}

#[test]
fn the_hsv_centroid_is_within_a_pixel_of_the_objects_projected_centre() {
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
    use robotd::perception::color::features;
    use robotd::task::{Scene, SceneObject, ShapeSpec, Table};
    let config = robotd::config::Config::builtin();
    let spec = common::robot("tx40");
    let k = Intrinsics::of(&spec.camera);
    // The eye-in-hand camera 0.4 m above a table, looking straight down at a red card (flat, so
    // that its visible region is its top face, whose centroid projects to the image centroid).
    let r = Matrix3::from_columns(&[-Vector3::y(), -Vector3::x(), -Vector3::z()]);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let mut worst: f64 = 0.0;
    for seed in 0..20u64 {
        let (x, y) = (
            0.45 + 0.004 * seed as f64 - 0.04,
            -0.03 + 0.003 * seed as f64,
        );
        let scene = Scene {
            particles: Vec::new(),
            moves: Vec::new(),
            placement: None,
            table: Some(Table {
                center: [0.5, 0.0, -0.02],
                half_extents: [0.4, 0.4, 0.02],
            }),
            objects: vec![SceneObject {
                name: "target".into(),
                class: "red object".into(),
                shape: ShapeSpec::Box {
                    half_extents: [0.03, 0.02, 0.0005],
                },
                mass: 0.1,
                position: [x, y, 0.0005],
                rpy: [0.0, 0.0, 0.3 * seed as f64],
                color: [0.8, 0.1, 0.1],
                jitter: 0.0,
            }],
        };
        let cam = Isometry3::from_parts(nalgebra::Translation3::new(0.5, 0.0, 0.4), rot);
        let frame = RenderScene::from_scene(&scene, &|_| None).render(
            &cam,
            &k,
            &CameraNoise::default(),
            seed,
        );
        let f = features(&frame.rgb, &k, &config.perception.color).unwrap();
        let top = cam.inverse() * Point3::new(x, y, 0.001);
        let (u, v) = (k.fx * top.x / top.z + k.cx, k.fy * top.y / top.z + k.cy);
        let err = ((f.centroid_px[0] - u).powi(2) + (f.centroid_px[1] - v).powi(2)).sqrt();
        worst = worst.max(err);
        // The two points straddle the centroid on the -45 degree line.
        let d = [
            f.points_px[0][0] - f.centroid_px[0],
            f.points_px[0][1] - f.centroid_px[1],
        ];
        assert!((d[0] + d[1]).abs() < 1e-9 && d[0] > 0.0);
    }
    println!("HSV centroid within {worst:.3} px of the projected centre");
    assert!(worst < 1.0);
}

#[test]
fn colour_features_report_an_object_out_of_view_and_a_wrong_size() {
    use robotd::perception::color::{ColorError, features};
    let config = robotd::config::Config::builtin();
    let k = Intrinsics::of(&common::robot("tx40").camera);
    let grey = vec![128u8; (k.width * k.height * 3) as usize];
    assert!(matches!(
        features(&grey, &k, &config.perception.color),
        Err(ColorError::NotFound)
    ));
    assert!(matches!(
        features(&grey[..30], &k, &config.perception.color),
        Err(ColorError::Size { .. })
    ));
}

#[test]
fn camera_frames_come_on_the_33_ms_schedule_and_show_the_world_at_their_tick() {
    use robotd::hardware::JointTarget;
    let spec = common::robot("mybot-ksr");
    let task = robotd::task::load_task(&common::data().tasks(), "pour").unwrap();
    // The sensor's own 30 Hz (a run reads every third frame by default).
    let config =
        robotd::config::Config::load(None, &["schedule.camera_period_us=33000".into()]).unwrap();
    let yaw = spec.dof("neck_yaw").unwrap();
    let pitch = spec.dof("neck_pitch").unwrap();
    let mut q = spec.home.clone();
    q[pitch] = 0.9;
    let sim = robotd::hardware::sim::SimBuilder::new(spec.clone(), &config)
        .scene(&task.scene)
        .start(q.clone())
        .build();
    let loops = sim.schedule_loops(&config);
    let link = sim.link_loop();
    let mut hw = robotd::hardware::SafetyLimits::new(sim);
    let mut schedule = robotd::clock::Schedule::new(config.schedule.dsp_period_us, &loops);
    let noise = CameraNoise::default();
    assert!(hw.inner().stamped_frame(&noise, 0, true).is_none());
    let mut frames = Vec::new();
    // The head turns while the camera runs; read a frame every 10 ms.
    for i in 0..=600u64 {
        let tick = schedule.next_tick();
        let t = tick.now.secs();
        if tick.fires(link) {
            let mut targets: Vec<Option<JointTarget>> = vec![None; spec.dof_count()];
            targets[pitch] = Some(JointTarget::Position(0.9));
            targets[yaw] = Some(JointTarget::Position(0.3 * t));
            robotd::hardware::Hardware::command(&mut hw, &targets).unwrap();
        }
        robotd::hardware::Hardware::step(&mut hw, &tick);
        if i % 20 == 0 {
            frames.push(hw.inner().stamped_frame(&noise, 0, true).unwrap());
        }
    }
    // 300 ms: camera ticks at 0, 33, ..., 297 ms.
    let last = frames.last().unwrap();
    assert_eq!(last.seq, 9);
    assert!((last.stamp_s - 0.297).abs() < 1e-9, "{}", last.stamp_s);
    for f in &frames {
        assert!((f.stamp_s - f.seq as f64 * 0.033).abs() < 1e-9);
    }
    // Two reads within one camera period give the same frame; frames of different ticks differ
    // (the head has turned).
    let same: Vec<_> = frames.windows(2).filter(|w| w[0].seq == w[1].seq).collect();
    assert!(!same.is_empty());
    for w in same {
        assert_eq!(w[0].frame, w[1].frame);
    }
    assert_ne!(frames[2].frame.rgb, frames.last().unwrap().frame.rgb);
}

/// The object found whose pixels are mostly item `i`'s, and at least 300 of them.
fn seen_well<'a>(
    objects: &'a [robotd::perception::DetectedObject],
    labels: &[u16],
    i: usize,
) -> Option<&'a robotd::perception::DetectedObject> {
    objects.iter().find(|o| {
        let hits = o
            .pixels
            .iter()
            .filter(|&&p| labels[p] as usize == i)
            .count();
        hits * 2 > o.pixels.len() && hits >= 300
    })
}

/// The median of `v` (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn a_round_objects_centre_is_found_behind_the_side_the_camera_sees() {
    // The camera sees a bottle's front: the centroid of its points lies in front of its axis.
    // The completed centre (its back as deep as it is wide) is where the axis is. Measured on
    // every upright cylinder seen by at least 300 pixels in 100 rendered scenes, horizontally,
    // against where the scene put it.
    let (cam, k) = head_camera();
    let (mut centroid_err, mut centre_err) = (Vec::new(), Vec::new());
    for seed in 0..100u64 {
        let scene = random_scene(1 + (seed % 6) as usize, seed);
        let rs = RenderScene::from_scene(&scene, &|_| None);
        let (frame, labels) = rs.render_labelled(&cam, &k, &CameraNoise::default(), seed);
        let r = perceive_table(&frame, &SegmentSettings::default()).unwrap();
        for (i, it) in rs.items.iter().enumerate() {
            let Some(obj) = scene.objects.iter().find(|o| o.name == it.name) else {
                continue;
            };
            if !matches!(obj.shape, robotd::task::ShapeSpec::Cylinder { .. }) {
                continue;
            }
            let Some(o) = seen_well(&r.objects, &labels, i) else {
                continue;
            };
            let truth = Vector3::from(obj.position).xy();
            let horizontal = |p: [f64; 3]| (cam * Point3::from(p)).coords.xy();
            centroid_err.push((horizontal(o.centroid) - truth).norm());
            centre_err.push((horizontal(o.centre) - truth).norm());
        }
    }
    let n = centre_err.len();
    let (a, b) = (median(&mut centroid_err), median(&mut centre_err));
    println!(
        "{n} cylinders: median horizontal error {:.1} mm for the centroid, {:.1} mm for the centre",
        a * 1e3,
        b * 1e3
    );
    assert!(n >= 50, "{n} cylinders seen");
    assert!(b < 0.003, "centre {b}");
    assert!(b < a / 4.0, "centre {b} vs centroid {a}");
}

#[test]
fn a_containers_top_is_found_at_its_rim() {
    // The camera sees a bowl's or a flowerpot's rim and inner wall more than its outer side,
    // so the centroid of its points lies centimetres above its middle. The centre's height is
    // the middle of what is seen, so that the centre plus the half height is the rim: the
    // height over which a move carries what it pours, and onto which a put down sets it.
    // Measured on the pour's bowl and the watering's flowerpot, each moved to 15 places across
    // the table in its task's scene.
    let (cam, k) = head_camera();
    let (mut centre_err, mut centroid_err) = (Vec::new(), Vec::new());
    for (task, container) in [("pour", "bowl"), ("water-flowers", "flowerpot")] {
        let task = robotd::task::load_task(&common::data().tasks(), task).unwrap();
        for (j, (dx, dy)) in [-0.08, 0.0, 0.08]
            .into_iter()
            .flat_map(|dx| [-0.2, -0.1, 0.0, 0.1, 0.2].map(|dy| (dx, dy)))
            .enumerate()
        {
            let mut scene = task.scene.clone();
            // The others out of the way: the container alone on the table.
            scene.objects.retain(|o| o.name == container);
            let obj = &mut scene.objects[0];
            obj.position[0] += dx;
            obj.position[1] += dy;
            let robotd::task::ShapeSpec::Container { height, .. } = obj.shape else {
                panic!("{container} is not a container");
            };
            let rim = obj.position[2] + height / 2.0;
            let rs = RenderScene::from_scene(&scene, &|_| None);
            let (frame, labels) = rs.render_labelled(&cam, &k, &CameraNoise::default(), j as u64);
            let r = perceive_table(&frame, &SegmentSettings::default()).unwrap();
            let i = rs.items.iter().position(|it| it.name == container).unwrap();
            let Some(o) = seen_well(&r.objects, &labels, i) else {
                continue;
            };
            let up = o.box_half_extents[0];
            let world_z = |p: [f64; 3]| (cam * Point3::from(p)).z;
            centre_err.push((world_z(o.centre) + up - rim).abs());
            centroid_err.push((world_z(o.centroid) + up - rim).abs());
        }
    }
    let n = centre_err.len();
    assert!(n >= 20, "{n} containers seen of 30");
    let (a, b) = (median(&mut centroid_err), median(&mut centre_err));
    println!(
        "{n} containers: median error of the rim's height {:.1} mm from the centroid, {:.1} mm \
         from the centre",
        a * 1e3,
        b * 1e3
    );
    assert!(b < 0.005, "rim from the centre {b}");
    assert!(
        b < a / 2.0,
        "rim from the centre {b} vs from the centroid {a}"
    );
}

/// A posture of Mybot-KSR's right arm that holds an upright bottle before the head camera
/// (neck pitched 0.8 rad, down at the table), and where that bottle's centre is: the grasp's own
/// inverse kinematics ([`MYBOT_GRASP`]), for a point ahead of the camera.
fn arm_raised_before_the_camera(
    spec: &robotd::robot::RobotSpec,
) -> (Vec<f64>, nalgebra::Vector3<f64>) {
    use robotd::ioa::nodes::MYBOT_GRASP;
    let mut q = spec.home.clone();
    q[spec.dof("neck_pitch").unwrap()] = 0.8;
    let arm = spec.arms.iter().find(|a| a.name == "right").unwrap();
    let chain = robotd::motion::planning::arm::arm_chain(spec, arm, &q).unwrap();
    let camera = spec.base_pose * spec.model.link_pose(&q, spec.camera_link);
    let q0: Vec<f64> = arm.dofs.iter().map(|&d| q[d]).collect();
    for ahead in [0.45, 0.5, 0.4, 0.55, 0.6, 0.35, 0.65] {
        for right in [0.05, 0.1, 0.0, 0.15, -0.05] {
            for down in [0.0, 0.05, -0.05, 0.1] {
                let centre = (camera * Point3::new(right, down, ahead)).coords;
                if let Ok(qa) = MYBOT_GRASP.hold_at(&chain, &centre, &q0, 500) {
                    for (&d, v) in arm.dofs.iter().zip(qa) {
                        q[d] = v;
                    }
                    return (q, centre);
                }
            }
        }
    }
    panic!("no arm posture holds a bottle before the camera");
}

/// What Mybot-KSR's perception reports of `scene` seen with its joints at `q`, with its own body
/// filtered out of the depth (as the perception node does) or, unfiltered, with a padding of 0
/// around no link at all.
fn perceived(
    spec: &robotd::robot::RobotSpec,
    scene: &robotd::task::Scene,
    q: &[f64],
    filter: bool,
) -> Vec<robotd::msg::SeenObject> {
    use robotd::perception::self_filter::{SelfFilter, SelfFilterSettings};
    use robotd::perception::world::{camera_pose, link_poses, perceive_in_world};
    let config = robotd::config::Config::builtin();
    let sim = robotd::hardware::sim::SimBuilder::new(spec.clone(), &config)
        .scene(scene)
        .start(q.to_vec())
        .camera_binning(config.run.camera_binning)
        .build();
    let mut frame = sim.render_camera(&CameraNoise::default(), 3);
    let camera = camera_pose(&spec.model, &spec.base_pose, q, spec.camera_link);
    // Unfiltered: a robot of no links.
    let mut bare = spec.model.clone();
    bare.links.iter_mut().for_each(|l| l.collisions.clear());
    let palms: Vec<_> = spec.hands.iter().map(|h| h.palm).collect();
    let body = if filter {
        SelfFilter::new(&spec.model, &config.perception.self_filter).with_hands(&spec.model, &palms)
    } else {
        SelfFilter::new(&bare, &SelfFilterSettings::default())
    };
    let model = config.perception.cnn.model_path(common::repo());
    let mut cnn = robotd::perception::cnn::Classifier::load(&model).unwrap();
    let links = link_poses(&spec.model, &spec.base_pose, q);
    let before = frame.depth_mm.iter().filter(|&&d| d > 0).count();
    let scene = perceive_in_world(
        &mut frame,
        &camera,
        &links,
        &body,
        &SegmentSettings::default(),
        &mut cnn,
        0,
        0,
    )
    .expect("the table is seen");
    let after = frame.depth_mm.iter().filter(|&&d| d > 0).count();
    if filter {
        assert!(
            before - after > 500,
            "only {} pixels of the arm dropped",
            before - after
        );
    }
    scene.objects
}

#[test]
fn the_robots_own_arm_before_its_camera_is_no_object_and_what_its_hand_holds_is() {
    let spec = common::robot("mybot-ksr");
    let (q, centre) = arm_raised_before_the_camera(&spec);
    // The pour's table, empty.
    let mut task = robotd::task::load_task(&common::data().tasks(), "pour").unwrap();
    task.scene.objects.clear();
    task.scene.particles.clear();
    // Unfiltered, the arm is taken for objects: the camera does see it.
    let raw = perceived(&spec, &task.scene, &q, false);
    assert!(!raw.is_empty(), "the arm is not in view");
    // Filtered from the measured joints, nothing is on the table.
    let seen = perceived(&spec, &task.scene, &q, true);
    assert!(seen.is_empty(), "the arm reported: {seen:?}");
    // A red bottle in the hand: it is reported where it is held, and the hand is not.
    let bottle = robotd::task::SceneObject {
        name: "red_bottle".into(),
        class: "red bottle".into(),
        shape: robotd::task::ShapeSpec::Cylinder {
            radius: 0.033,
            height: 0.22,
        },
        mass: 0.5,
        position: centre.into(),
        rpy: [0.0; 3],
        color: [0.80, 0.10, 0.10],
        jitter: 0.0,
    };
    task.scene.objects.push(bottle);
    let seen = perceived(&spec, &task.scene, &q, true);
    assert_eq!(seen.len(), 1, "{seen:?}");
    assert_eq!(seen[0].class, "red bottle", "{seen:?}");
    // Where it is held: on its axis, within its height (the hand hides its middle, so the
    // points seen lie above and below the fingers).
    let d = Vector3::from(seen[0].position) - centre;
    assert!(
        d.xy().norm() < 0.04 && d.z.abs() < 0.11,
        "the bottle seen at {:?}, held at {centre:?}",
        seen[0].position
    );
    // And perception says the hand holds it.
    let by = seen[0].touching.as_deref().unwrap_or_default();
    assert!(by.starts_with("r_"), "touching {by:?}");
}
