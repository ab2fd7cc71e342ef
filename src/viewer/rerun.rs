//! The rerun recording of a run (feature `rerun`): [`Viewer`] logs what the runtime's topics
//! carry onto the simulation's timeline (`sim`, in seconds), and the world's objects as the
//! referee samples them. [`ViewerTap`] is its tap on the executor.
//!
//! What is logged, by message:
//! - joint states: the robot's links, posed by forward kinematics of the measured joints and
//!   drawn with the URDF's collision shapes (`world/robot/<link>`), the hands' paths
//!   (`world/robot/paths/<hand>`), the camera's pose, and each commanded joint's tracking error
//!   (`topics/<states>/tracking_error/<joint>`);
//! - camera frames: RGB and depth, under the camera's pinhole, so that what is logged in the world
//!   frame is also drawn on the image;
//! - the table scene: the RANSAC plane's inliers as points, the objects' boxes with their classes
//!   in the world and on the image; tracked objects as ellipsoids; the gaze point;
//! - the behaviour chosen, with every candidate's E(b) as a time series; the situation s1..s4;
//!   procedures, statuses, cues, the experimenter's words and faults as text;
//! - CRR's feature points (current, on the image, and desired) and the feature error;
//! - the walking base's pose and path; the walk's planned footsteps as soles on the floor, and
//!   its ZMP, ZMP reference and centre of mass, with the ZMP's path;
//! - the grasp's planned RRT* path (a trajectory), drawn where forward kinematics puts its
//!   wrist; the executed path is the hand's;
//! - the CAN bus's load and frames per cycle as time series.
//!
//! Throttled to [`POSE_HZ`] for the robot's pose and the tracking errors, so a 2 kHz schedule
//! does not log 2000 poses a second.

use std::collections::BTreeMap;
use std::net::ToSocketAddrs;

use nalgebra::{Isometry3, Point3, Rotation3, UnitQuaternion};
use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::archetypes::{
    Boxes2D, Boxes3D, Capsules3D, Cylinders3D, DepthImage, Ellipsoids3D, Image, LineStrips3D,
    Pinhole, Points2D, Points3D, Scalars, TextLog, Transform3D,
};
use re_sdk_types::components::TextLogLevel;
use re_sdk_types::datatypes::Quaternion;

use super::RerunSink;
use crate::model::{Geometry, LinkId, RobotModel};
use crate::msg::{CameraImage, Intrinsics, Msg};
use crate::runtime::{Published, Tap};
use crate::task::{Scene, ShapeSpec};

/// How often the robot's pose and the tracking errors are logged (Hz of simulated time).
pub const POSE_HZ: f64 = 30.0;

/// What a viewer needs to know of the robot and its world.
#[derive(Debug, Clone)]
pub struct ViewerSetup {
    /// The robot's kinematic tree, with its collision shapes.
    pub model: RobotModel,
    /// Its base in the world, for a robot that does not walk (a walker's comes on its topic).
    pub base_pose: Isometry3<f64>,
    /// The camera's link (its optical frame: z forward, x right, y down).
    pub camera_link: LinkId,
    /// The hands, by name, with their palm links.
    pub hands: Vec<(String, LinkId)>,
    /// The task's scene as built (the objects' shapes; their poses come from the referee).
    pub scene: Scene,
    /// The visuomotor module's desired feature points (normalised image coordinates), for CRR.
    pub desired_features: Option<Vec<[f64; 2]>>,
    /// The nodes whose joint states and base poses are the body's measurements (the body's;
    /// a command topic of the same type only shows where it aims).
    pub body_nodes: Vec<String>,
}

impl ViewerSetup {
    /// The setup for `robot` in an empty scene, with no desired features and `body` the node
    /// whose measurements pose it.
    pub fn for_robot(robot: &crate::robot::RobotSpec, body: &[String]) -> Self {
        Self {
            model: robot.model.clone(),
            base_pose: robot.base_pose,
            camera_link: robot.camera_link,
            hands: robot
                .hands
                .iter()
                .map(|h| (h.name.clone(), h.palm))
                .collect(),
            scene: Scene::default(),
            desired_features: None,
            body_nodes: body.to_vec(),
        }
    }
}

/// A run's rerun recording.
pub struct Viewer {
    rec: RecordingStream,
    setup: ViewerSetup,
    base: Isometry3<f64>,
    /// Simulated time of the last pose logged (s).
    last_pose_s: f64,
    /// The last position target of each DOF.
    targets: Vec<Option<f64>>,
    /// Each hand's path so far, and the base's.
    paths: Vec<Vec<[f32; 3]>>,
    base_path: Vec<[f32; 3]>,
    /// The ZMP's path since the walk's footsteps were planned.
    zmp_path: Vec<[f32; 3]>,
    /// The camera's topic, its intrinsics, and the last joint positions.
    camera: Option<(String, Intrinsics)>,
    q: Vec<f64>,
    /// What each text topic said last (to log only changes).
    said: BTreeMap<String, String>,
}

fn v3(p: &Point3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn quat(r: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion::from_xyzw([r.i as f32, r.j as f32, r.k as f32, r.w as f32])
}

fn transform(p: &Isometry3<f64>) -> Transform3D {
    let t = p.translation.vector;
    Transform3D::from_translation_rotation([t.x as f32, t.y as f32, t.z as f32], quat(&p.rotation))
}

impl Viewer {
    /// Opens the recording `sink` for a run described by `setup`. A file in a directory that
    /// does not exist, or a URL that is not a viewer's, is an error; a viewer that does not
    /// answer is `Ok(None)`, with a warning: the run goes on without it.
    pub fn open(sink: &RerunSink, setup: ViewerSetup) -> Result<Option<Self>, String> {
        let builder = RecordingStreamBuilder::new("robotd");
        let rec = match sink {
            RerunSink::File(path) => {
                let dir = path
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .unwrap_or(std::path::Path::new("."));
                if !dir.is_dir() {
                    return Err(format!(
                        "--rerun {}: the directory {} does not exist",
                        path.display(),
                        dir.display()
                    ));
                }
                builder
                    .save(path)
                    .map_err(|e| format!("--rerun {}: {e}", path.display()))?
            }
            RerunSink::Connect(url) => {
                let addr = viewer_address(url)?;
                let answers = addr
                    .to_socket_addrs()
                    .ok()
                    .and_then(|mut a| a.next())
                    .is_some_and(|a| {
                        std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_secs(1))
                            .is_ok()
                    });
                if !answers {
                    tracing::warn!(
                        "--rerun-connect {url}: no viewer answers at {addr}; the run goes on without it"
                    );
                    return Ok(None);
                }
                builder
                    .connect_grpc_opts(url.clone())
                    .map_err(|e| format!("--rerun-connect {url}: {e}"))?
            }
        };
        let n = setup.model.dof_count();
        let mut v = Self {
            rec,
            base: setup.base_pose,
            last_pose_s: f64::NEG_INFINITY,
            targets: vec![None; n],
            paths: vec![Vec::new(); setup.hands.len()],
            base_path: Vec::new(),
            zmp_path: Vec::new(),
            camera: None,
            q: Vec::new(),
            said: BTreeMap::new(),
            setup,
        };
        v.log_static();
        Ok(Some(v))
    }

    /// The robot's shapes, the table and the objects' shapes: logged once, for all time.
    fn log_static(&mut self) {
        let rec = &self.rec;
        for link in &self.setup.model.links {
            for (k, s) in link.collisions.iter().enumerate() {
                let path = format!("world/robot/{}/shape{k}", link.name);
                let _ = rec.log_static(path.as_str(), &transform(&s.origin));
                let _ = match s.geometry {
                    Geometry::Box { half_extents: h } => rec.log_static(
                        path.as_str(),
                        &Boxes3D::from_half_sizes([[h.x as f32, h.y as f32, h.z as f32]]),
                    ),
                    Geometry::Cylinder { radius, length } => rec.log_static(
                        path.as_str(),
                        &Cylinders3D::from_lengths_and_radii([length as f32], [radius as f32]),
                    ),
                    Geometry::Capsule { radius, length } => rec.log_static(
                        path.as_str(),
                        &Capsules3D::from_lengths_and_radii([length as f32], [radius as f32]),
                    ),
                    Geometry::Sphere { radius } => {
                        rec.log_static(path.as_str(), &Ellipsoids3D::from_radii([radius as f32]))
                    }
                };
            }
        }
        if let Some(t) = &self.setup.scene.table {
            let _ = rec.log_static(
                "world/truth/table",
                &Boxes3D::from_centers_and_half_sizes(
                    [t.center.map(|v| v as f32)],
                    [t.half_extents.map(|v| v as f32)],
                ),
            );
        }
        for o in &self.setup.scene.objects {
            let path = format!("world/truth/objects/{}/shape", o.name);
            let color = o.color.map(|c| (c.clamp(0.0, 1.0) * 255.0) as u8);
            let _ = match o.shape.outer() {
                ShapeSpec::Box { half_extents }
                | ShapeSpec::Tray { half_extents, .. }
                | ShapeSpec::Slotted { half_extents, .. } => rec.log_static(
                    path.as_str(),
                    &Boxes3D::from_half_sizes([half_extents.map(|v| v as f32)])
                        .with_colors([color])
                        .with_labels([o.name.as_str()]),
                ),
                ShapeSpec::Sphere { radius } => rec.log_static(
                    path.as_str(),
                    &Ellipsoids3D::from_radii([radius as f32])
                        .with_colors([color])
                        .with_labels([o.name.as_str()]),
                ),
                ShapeSpec::Cylinder { radius, height }
                | ShapeSpec::Container { radius, height, .. } => rec.log_static(
                    path.as_str(),
                    &Cylinders3D::from_lengths_and_radii([height as f32], [radius as f32])
                        .with_colors([color])
                        .with_labels([o.name.as_str()]),
                ),
            };
        }
    }

    fn at(&self, t_s: f64) {
        self.rec.set_duration_secs("sim", t_s);
    }

    /// The world's objects where the referee sampled them at `t_s` (the simulator's truth, for
    /// looking at only), by name: their positions (m).
    pub fn world(&mut self, t_s: f64, objects: &BTreeMap<String, [f64; 3]>) {
        self.at(t_s);
        for (name, p) in objects {
            let _ = self.rec.log(
                format!("world/truth/objects/{name}"),
                &Transform3D::from_translation(p.map(|v| v as f32)),
            );
        }
    }

    /// Logs one message published on the executor.
    pub fn message(&mut self, p: &Published<'_>) {
        let t = p.tick.now.secs();
        self.at(t);
        let topic = p.topic;
        let measured = self.setup.body_nodes.iter().any(|n| n == p.node);
        let rec = &self.rec;
        match p.msg {
            Msg::JointStates(_) | Msg::CameraFrame(_) if !measured => {}
            Msg::BasePose(b) if !measured => {
                let t = b.pose.translation;
                let _ = rec.log(
                    format!("world/{topic}"),
                    &Points3D::new([t.map(|v| v as f32)])
                        .with_radii([0.03])
                        .with_labels([topic]),
                );
            }
            Msg::JointStates(s) => {
                self.q.clone_from(&s.position);
                if t - self.last_pose_s < 1.0 / POSE_HZ - 1e-9 {
                    return;
                }
                self.last_pose_s = t;
                self.log_robot(topic);
            }
            Msg::JointCommand(c) => {
                for (slot, target) in self.targets.iter_mut().zip(&c.targets) {
                    if let Some(crate::msg::JointTarget::Position(q)) = target {
                        *slot = Some(*q);
                    }
                }
            }
            Msg::BasePose(b) => {
                self.base = Isometry3::from(&b.pose);
                let _ = rec.log("world/robot", &transform(&self.base));
                self.base_path
                    .push(v3(&Point3::from(self.base.translation.vector)));
                let _ = rec.log(
                    format!("world/{topic}/path"),
                    &LineStrips3D::new([self.base_path.clone()]),
                );
            }
            Msg::CameraFrame(f) => {
                let path = format!("world/camera/{topic}");
                let (i, rgb) = match &f.image {
                    CameraImage::Rgbd(i) => (i.intrinsics, &i.rgb),
                    CameraImage::Color(i) => (i.intrinsics, &i.rgb),
                };
                if self.camera.as_ref().is_none_or(|(_, old)| *old != i) {
                    let _ = rec.log_static(
                        path.as_str(),
                        &Pinhole::from_focal_length_and_resolution(
                            [i.fx as f32, i.fy as f32],
                            [i.width as f32, i.height as f32],
                        )
                        .with_principal_point([i.cx as f32, i.cy as f32]),
                    );
                    if let Some(d) = &self.setup.desired_features {
                        let px: Vec<[f32; 2]> = d.iter().map(|x| pixel(&i, x)).collect();
                        let _ = rec.log_static(
                            format!("{path}/desired"),
                            &Points2D::new(px).with_radii([4.0]).with_labels(["desired"]),
                        );
                    }
                    self.camera = Some((topic.to_owned(), i));
                }
                let _ = rec.log(
                    format!("{path}/rgb"),
                    &Image::from_rgb24(rgb.clone(), [i.width, i.height]),
                );
                if let CameraImage::Rgbd(d) = &f.image {
                    let bytes: Vec<u8> = d.depth_mm.iter().flat_map(|v| v.to_le_bytes()).collect();
                    let _ = rec.log(
                        format!("{path}/depth"),
                        &DepthImage::from_gray16(bytes, [i.width, i.height]).with_meter(1000.0),
                    );
                }
            }
            Msg::TableScene(s) => {
                let _ = rec.log(
                    format!("world/{topic}/plane_inliers"),
                    &Points3D::new(s.table.iter().map(|p| p.map(|v| v as f32))).with_radii([0.004]),
                );
                let labels: Vec<String> = s
                    .objects
                    .iter()
                    .map(|o| format!("{} {:.2}", o.class, o.score))
                    .collect();
                let quats: Vec<Quaternion> = s
                    .objects
                    .iter()
                    .map(|o| {
                        let m = nalgebra::Matrix3::from_fn(|r, c| o.box_axes[c][r]);
                        let r = Rotation3::from_matrix(&m);
                        quat(&UnitQuaternion::from_rotation_matrix(&r))
                    })
                    .collect();
                let _ = rec.log(
                    format!("world/{topic}/objects"),
                    &Boxes3D::from_centers_and_half_sizes(
                        s.objects.iter().map(|o| o.box_center.map(|v| v as f32)),
                        s.objects
                            .iter()
                            .map(|o| o.box_half_extents.map(|v| v as f32)),
                    )
                    .with_quaternions(quats)
                    .with_labels(labels.clone()),
                );
                if let Some((cam, _)) = &self.camera {
                    let _ = rec.log(
                        format!("world/camera/{cam}/{topic}"),
                        &Boxes2D::from_mins_and_sizes(
                            s.objects
                                .iter()
                                .map(|o| [o.region[0] as f32, o.region[1] as f32]),
                            s.objects.iter().map(|o| {
                                [
                                    o.region[2].saturating_sub(o.region[0]) as f32,
                                    o.region[3].saturating_sub(o.region[1]) as f32,
                                ]
                            }),
                        )
                        .with_labels(labels),
                    );
                }
            }
            Msg::TrackedObjects(o) => {
                let _ = rec.log(
                    format!("world/{topic}"),
                    &Ellipsoids3D::from_centers_and_half_sizes(
                        o.objects.iter().map(|o| o.position.map(|v| v as f32)),
                        o.objects.iter().map(|o| o.half_extents.map(|v| v as f32)),
                    )
                    .with_labels(o.objects.iter().map(|o| format!("{} #{}", o.class, o.id)))
                    .with_colors(
                        o.objects
                            .iter()
                            .map(|o| o.color.map(|c| (c.clamp(0.0, 1.0) * 255.0) as u8)),
                    ),
                );
            }
            Msg::GazeTarget(g) => {
                let _ = rec.log(
                    format!("world/{topic}"),
                    &Points3D::new([g.point.map(|v| v as f32)])
                        .with_radii([0.02])
                        .with_labels([g.state.as_str()]),
                );
                self.text(topic, format!("gaze: {}", g.state), TextLogLevel::INFO);
            }
            Msg::ChosenBehaviour(b) => {
                for (name, e) in &b.evaluations {
                    let _ = rec.log(format!("topics/{topic}/E/{name}"), &Scalars::single(*e));
                }
                self.text(
                    topic,
                    format!("{}: {} (s = {:.2?})", b.procedure, b.behaviour, b.situation),
                    TextLogLevel::INFO,
                );
            }
            Msg::Situation(s) => {
                for (k, v) in s.s.iter().enumerate() {
                    let _ = rec.log(format!("topics/{topic}/s{}", k + 1), &Scalars::single(*v));
                }
            }
            Msg::ImageFeatures(f) => {
                if let Some((cam, i)) = &self.camera {
                    let px: Vec<[f32; 2]> = f.points.iter().map(|x| pixel(i, x)).collect();
                    let _ = rec.log(
                        format!("world/camera/{cam}/{topic}"),
                        &Points2D::new(px).with_radii([3.0]),
                    );
                }
            }
            Msg::ServoStatus(s) => {
                let _ = rec.log(
                    format!("topics/{topic}/error_px"),
                    &Scalars::single(s.error_px),
                );
            }
            Msg::FaultEvent(_) => {
                self.text(
                    topic,
                    crate::runtime::replay::describe(p.msg),
                    TextLogLevel::WARN,
                );
            }
            Msg::RecalledTask(_)
            | Msg::BehaviourStatus(_)
            | Msg::HeardCue(_)
            | Msg::AuditoryCommand(_)
            | Msg::CognitiveStep(_)
            | Msg::Said(_)
            | Msg::HandCommand(_)
            | Msg::ServoCommand(_)
            | Msg::GripState(_)
            | Msg::HeldObject(_)
            | Msg::Recommendation(_) => {
                let mut s = crate::runtime::replay::describe(p.msg);
                // A grip state's and a held object's stamp changes every cycle: log what they say.
                if matches!(p.msg, Msg::GripState(_) | Msg::HeldObject(_))
                    && let Some(i) = s.find(',')
                {
                    s = s[i + 1..].to_owned();
                }
                self.text(topic, s, TextLogLevel::INFO);
            }
            Msg::Trajectory(tr) => {
                // The path the trajectory's last joint's link takes, by forward kinematics from
                // the measured joints.
                let Some(&last) = tr.dofs.last() else { return };
                let link = self.setup.model.dof_joint(last).child;
                let mut q = self.q.clone();
                let strip: Vec<[f32; 3]> = tr
                    .points
                    .iter()
                    .filter_map(|pt| {
                        for (d, v) in tr.dofs.iter().zip(pt) {
                            *q.get_mut(*d)? = *v;
                        }
                        let p = self.base * self.setup.model.link_pose(&q, link);
                        Some(v3(&Point3::from(p.translation.vector)))
                    })
                    .collect();
                let _ = rec.log(format!("world/{topic}"), &LineStrips3D::new([strip]));
            }
            Msg::Footsteps(f) => {
                // The soles where the feet will stand, left blue and right red.
                let sole = crate::motion::walking::Sole::default();
                let yaws: Vec<UnitQuaternion<f64>> = f
                    .steps
                    .iter()
                    .map(|s| UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), s.yaw))
                    .collect();
                let centers = f.steps.iter().zip(&yaws).map(|(s, r)| {
                    let c = Point3::from(s.position) + r * nalgebra::Vector3::x() * sole.x_offset;
                    [c.x as f32, c.y as f32, 0.002]
                });
                let _ = rec.log(
                    format!("world/{topic}"),
                    &Boxes3D::from_centers_and_half_sizes(
                        centers,
                        f.steps
                            .iter()
                            .map(|_| [sole.half_length as f32, sole.half_width as f32, 0.002]),
                    )
                    .with_quaternions(yaws.iter().map(quat))
                    .with_colors(f.steps.iter().map(|s| {
                        if s.foot == "left" {
                            [60, 110, 220]
                        } else {
                            [220, 70, 60]
                        }
                    }))
                    .with_labels(
                        f.steps
                            .iter()
                            .map(|s| format!("{} {:.2} s", s.foot, s.t_land_s)),
                    ),
                );
                self.zmp_path.clear();
            }
            Msg::Zmp(z) => {
                self.zmp_path.push(z.zmp.map(|v| v as f32));
                let _ = rec.log(
                    format!("world/{topic}"),
                    &Points3D::new([z.zmp, z.zmp_ref, z.com].map(|p| p.map(|v| v as f32)))
                        .with_radii([0.012, 0.008, 0.02])
                        .with_labels(["ZMP", "ZMP ref", "CoM"]),
                );
                let _ = rec.log(
                    format!("world/{topic}/path"),
                    &LineStrips3D::new([self.zmp_path.clone()]),
                );
            }
            Msg::BusLoad(b) => {
                let _ = rec.log(format!("topics/{topic}/load"), &Scalars::single(b.load));
                let _ = rec.log(
                    format!("topics/{topic}/frames"),
                    &Scalars::single(f64::from(b.frames)),
                );
            }
            Msg::AudioChunk(_) => {}
        }
    }

    /// A text topic's line, when it says something new.
    fn text(&mut self, topic: &str, line: String, level: &str) {
        if self.said.get(topic) == Some(&line) {
            return;
        }
        let _ = self.rec.log(
            format!("topics/{topic}"),
            &TextLog::new(line.clone()).with_level(level),
        );
        self.said.insert(topic.to_owned(), line);
    }

    /// The robot posed by the joints `q`, the hands' paths, the camera, the tracking errors.
    fn log_robot(&mut self, topic: &str) {
        let model = &self.setup.model;
        if self.q.len() != model.dof_count() {
            return;
        }
        let poses = model.link_poses(&self.q);
        for (link, pose) in model.links.iter().zip(&poses) {
            let _ = self
                .rec
                .log(format!("world/robot/{}", link.name), &transform(pose));
        }
        if !matches!(self.rec.log("world/robot", &transform(&self.base)), Ok(())) {
            return;
        }
        for (k, (hand, palm)) in self.setup.hands.iter().enumerate() {
            let p = self.base * poses[*palm];
            self.paths[k].push(v3(&Point3::from(p.translation.vector)));
            let _ = self.rec.log(
                format!("world/robot/paths/{hand}"),
                &LineStrips3D::new([self.paths[k].clone()]),
            );
        }
        if let Some((cam, _)) = &self.camera {
            let c = self.base * poses[self.setup.camera_link];
            let _ = self.rec.log(format!("world/camera/{cam}"), &transform(&c));
        }
        for (d, target) in self.targets.iter().enumerate() {
            if let (Some(target), Some(q)) = (target, self.q.get(d)) {
                let joint = &model.joints[model.dofs[d]].name;
                let _ = self.rec.log(
                    format!("topics/{topic}/tracking_error/{joint}"),
                    &Scalars::single(target - q),
                );
            }
        }
    }

    /// Flushes what is buffered to the file or the viewer.
    pub fn flush(&self) {
        let _ = self.rec.flush_blocking();
    }
}

/// A normalised image point (x = (u - cx) / fx) in pixels.
fn pixel(i: &Intrinsics, x: &[f64; 2]) -> [f32; 2] {
    [(x[0] * i.fx + i.cx) as f32, (x[1] * i.fy + i.cy) as f32]
}

/// The HOST:PORT of a viewer's URL, `rerun+http://HOST:PORT/proxy`.
fn viewer_address(url: &str) -> Result<String, String> {
    let rest = url
        .strip_prefix("rerun+http://")
        .or_else(|| url.strip_prefix("rerun+https://"))
        .ok_or_else(|| {
            format!(
                "--rerun-connect {url}: not a viewer's URL; a viewer listens at \
                 rerun+http://HOST:PORT/proxy (rerun's default: {})",
                re_sdk::DEFAULT_CONNECT_URL
            )
        })?;
    let addr = rest.split('/').next().unwrap_or_default();
    if addr.is_empty() || !addr.contains(':') {
        return Err(format!("--rerun-connect {url}: no HOST:PORT in it"));
    }
    Ok(addr.to_owned())
}

/// The tap that logs every message into a [`Viewer`].
pub struct ViewerTap(pub std::sync::Arc<std::sync::Mutex<Viewer>>);

impl Tap for ViewerTap {
    fn name(&self) -> &str {
        "rerun"
    }

    fn publish(&mut self, p: &Published<'_>) -> Result<(), String> {
        if let Ok(mut v) = self.0.lock() {
            v.message(p);
        }
        Ok(())
    }
}

/// The entity paths an `.rrd` file holds data for (rerun's own decoder), sorted: what a
/// recording contains, for tests and tools.
pub fn entities_in(path: &std::path::Path) -> Result<Vec<String>, String> {
    use re_sdk::external::re_log_types::LogMsg;
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = std::collections::BTreeSet::new();
    for msg in re_log_encoding::DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let msg = msg.map_err(|e| format!("{}: {e}", path.display()))?;
        if let LogMsg::ArrowMsg(_, arrow) = msg {
            let chunk = re_sdk::log::Chunk::from_arrow_msg(&arrow)
                .map_err(|e| format!("{}: {e}", path.display()))?;
            out.insert(chunk.entity_path().to_string());
        }
    }
    Ok(out.into_iter().collect())
}
