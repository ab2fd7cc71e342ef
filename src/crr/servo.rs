//! The TX-40's visual servo, on the executor (CRR section 2.5.3): the reach pipeline
//! (`src/crr/reach.toml`: the eye's frames every servo period, the visual perception module's
//! colour features, the visuomotor module's IBVS law, 66 Hz) or the joint-limit experiment's
//! (`src/crr/joint-limits.toml`: the same law on exactly projected points), over the
//! simulated TX-40. Both files are built into the binary (`robotd graph --pipeline reach`
//! shows what runs).
//!
//! The visuomotor module computes the joint velocities of eq. (2.5) with J_e = L_e cVn nJ(q)
//! (eq. (2.10)), optionally with the joint-limit task in the null space (eqs. (2.13)-(2.15)),
//! and sends them to the arm as velocity targets.

use std::path::Path;
use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Point3, Vector3};

use super::nodes::{
    COLOR_FEATURES_SPEC, ColorVision, EyeFrame, IBVS_SPEC, PROJECTED_FEATURES_SPEC,
    ProjectedVision, ServoLog, Visuomotor, image_features,
};
use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::{CameraNoise, Hardware, SafetyLimits, SimBuilder, SimHardware};
use crate::motion::Chain;
use crate::motion::kinematics::chain::IkSettings;
use crate::msg::{CameraFrame, Msg};
use crate::perception::color::features;
use crate::robot::RobotSpec;
use crate::runtime::signal::Interrupt;
use crate::runtime::{BODY_SPEC, BodyNode, Graph, Lockstep, Node, Stop};
use crate::task::{Scene, SceneObject, ShapeSpec};
use crate::visuomotor::features::project_points;
use crate::visuomotor::{PointFeature, ServoError};

pub use super::nodes::ServoRow;
pub use crate::visuomotor::joint_space::{
    JointLaw, ServoSettings, feature_points, twist_transform,
};

/// What the servo sees the object with.
#[derive(Debug, Clone)]
pub enum Vision {
    /// The eye-in-hand camera on `scene` (the presented object held still in it), read binned
    /// by `binning`, through CRR's colour features; the depth from the area taught at the goal
    /// (`z_star`, `m00_star`). Every `keep_every`-th frame is kept (VSI mode).
    Eye {
        scene: Scene,
        binning: u32,
        z_star: f64,
        m00_star: f64,
        keep_every: Option<u64>,
        seed: u64,
    },
    /// The object's known points (world), projected exactly (ViSP's ideal sensor).
    Projected(Vec<Point3<f64>>),
}

/// The iterations [`ServoOutcome::final_rms_px`] averages over (0.5 s at 66 Hz).
pub const SETTLE_ITERATIONS: usize = 33;

/// How a servo run ended.
#[derive(Debug, Clone)]
pub struct ServoOutcome {
    /// Every iteration.
    pub log: Vec<ServoRow>,
    /// Why the loop stopped early (features lost), if it did.
    pub stopped: Option<ServoError>,
    /// The frames the eye kept (VSI mode).
    pub frames: Vec<EyeFrame>,
    /// The signal that stopped the run before its duration, if one did.
    pub signal: Option<i32>,
}

impl ServoOutcome {
    /// The last squared feature error.
    pub fn final_err_sq(&self) -> f64 {
        self.log
            .last()
            .map_or(f64::NAN, |r| r.error.iter().map(|e| e * e).sum())
    }

    /// The feature error's RMS over the last [`SETTLE_ITERATIONS`] iterations (about half a
    /// second: the features measured on rendered frames jitter by a fraction of a pixel), in
    /// pixels of a camera of focal length `f_px`.
    pub fn final_rms_px(&self, f_px: f64) -> f64 {
        let tail = &self.log[self.log.len().saturating_sub(SETTLE_ITERATIONS)..];
        let n: usize = tail.iter().map(|r| r.error.len()).sum();
        if n == 0 {
            return f64::NAN;
        }
        let sq: f64 = tail.iter().flat_map(|r| &r.error).map(|e| e * e).sum();
        (sq / n as f64).sqrt() * f_px
    }

    /// Whether the run ended with its features within `tolerance_px` (RMS, pixels of a camera of
    /// focal length `f_px`) of the desired ones, without stopping early.
    pub fn reached(&self, f_px: f64, tolerance_px: f64) -> bool {
        self.stopped.is_none() && self.final_rms_px(f_px) <= tolerance_px
    }
}

const REACH: &str = include_str!("reach.toml");
const JOINT_LIMITS: &str = include_str!("joint-limits.toml");

/// The built-in servo pipeline: `reach` (the eye's colour features) or `joint-limits` (exactly
/// projected points), as built into the binary.
pub fn servo_pipeline(eye: bool) -> Result<Graph, crate::runtime::GraphError> {
    let (text, file) = if eye {
        (REACH, "reach.toml (built into robotd)")
    } else {
        (JOINT_LIMITS, "joint-limits.toml (built into robotd)")
    };
    let spec_of = |k: &str| {
        std::iter::once(BODY_SPEC)
            .chain(KINDS)
            .find(|s| s.kind == k)
    };
    let kinds = ["body", "color-features", "projected-features", "ibvs"];
    let g = Graph::parse(Path::new(file), text, &spec_of, &kinds)?;
    g.require_one("body", "the TX-40 it servos")?;
    Ok(g)
}

/// The CRR modules' node kinds, with the body's.
pub const KINDS: [crate::runtime::NodeSpec; 3] =
    [COLOR_FEATURES_SPEC, PROJECTED_FEATURES_SPEC, IBVS_SPEC];

/// The noise of the eye: constant light, as in CRR's lab.
pub fn eye_noise() -> CameraNoise {
    CameraNoise {
        light_variation: 0.0,
        ..CameraNoise::default()
    }
}

/// The simulated TX-40 for `vision`, starting at `q0`, the presented object held still.
fn body(
    spec: &RobotSpec,
    config: &Config,
    q0: &[f64],
    vision: &Vision,
) -> Result<SimHardware, String> {
    let mut b = SimBuilder::new(spec.clone(), config).start(q0.to_vec());
    if let Vision::Eye {
        scene,
        binning,
        seed,
        ..
    } = vision
    {
        b = b
            .scene(scene)
            .seed(*seed)
            .camera_binning(*binning)
            .camera_noise(eye_noise());
    }
    let mut sim = b.build();
    if let Vision::Eye { scene, .. } = vision {
        for o in &scene.objects {
            sim.hold_in_place(&o.name)?;
        }
    }
    Ok(sim)
}

/// Runs the servo on the simulated `spec` from `q0` towards `desired` features, seen by
/// `vision`, every servo period.
pub fn run(
    spec: &RobotSpec,
    config: &Config,
    q0: &[f64],
    vision: &Vision,
    desired: &[PointFeature],
    settings: &ServoSettings,
) -> Result<ServoOutcome, String> {
    run_until(
        spec,
        config,
        q0,
        vision,
        desired,
        settings,
        &Interrupt::never(),
    )
}

/// [`run`], stopping early (with the iterations done, and the signal in
/// [`ServoOutcome::signal`]) when `interrupt` reports a signal.
pub fn run_until(
    spec: &RobotSpec,
    config: &Config,
    q0: &[f64],
    vision: &Vision,
    desired: &[PointFeature],
    settings: &ServoSettings,
    interrupt: &Interrupt,
) -> Result<ServoOutcome, String> {
    let sim = body(spec, config, q0, vision)?;
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let hw = Arc::new(Mutex::new(SafetyLimits::new(sim)));
    let mut graph =
        servo_pipeline(matches!(vision, Vision::Eye { .. })).map_err(|e| e.to_string())?;
    graph.check_rates(&loops, link).map_err(|e| e.to_string())?;
    let log = Arc::new(Mutex::new(ServoLog::default()));
    let kept = Arc::new(Mutex::new(Vec::new()));
    let mut nodes: Vec<Box<dyn Node>> = Vec::new();
    for d in &graph.nodes {
        nodes.push(match (d.spec.kind, vision) {
            ("body", _) => Box::new(BodyNode::new(hw.clone(), link)),
            ("color-features", Vision::Eye { keep_every, .. }) => Box::new(ColorVision::new(
                config.perception.color,
                *keep_every,
                kept.clone(),
            )),
            ("projected-features", Vision::Projected(points)) => Box::new(ProjectedVision::new(
                spec.model.clone(),
                spec.base_pose,
                spec.camera_link,
                points.clone(),
            )),
            ("ibvs", _) => Box::new(Visuomotor::new(
                JointLaw::new(spec),
                desired.to_vec(),
                settings.clone(),
                match vision {
                    Vision::Eye {
                        z_star, m00_star, ..
                    } => Some((*z_star, *m00_star)),
                    Vision::Projected(_) => None,
                },
                spec.dof_count(),
                log.clone(),
            )),
            (k, _) => {
                return Err(format!(
                    "{}: node '{}' of kind '{k}' does not fit this vision",
                    graph.path.display(),
                    d.name
                ));
            }
        });
    }
    let schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let ticks = (settings.duration_s * 1e6 / schedule.tick_us() as f64).round() as u64;
    let mut exec = Lockstep::new(graph, schedule, nodes);
    let signal = match exec.run(ticks + 1, &|| interrupt.signal(), &mut |_, _| {}) {
        Stop::Finished | Stop::Requested { .. } | Stop::Completed { .. } => None,
        Stop::Signal { signal } => Some(signal),
        other => return Err(other.describe()),
    };
    let log = std::mem::take(&mut *log.lock().map_err(|_| "the servo's log was poisoned")?);
    let frames = std::mem::take(&mut *kept.lock().map_err(|_| "the eye's frames were poisoned")?);
    Ok(ServoOutcome {
        log: log.rows,
        stopped: log.stopped,
        frames,
        signal,
    })
}

/// The CRR joint-limit experiment (Figs. 2.9-2.11): the TX-40 at q = (0, 90, -90, 0, 0, 0)
/// degrees, the object presented rotated `rotation_deg` about the camera's z axis, q6 limited
/// to +-`q6_limit_deg`; returns the spec with that limit, q0, the object's feature points and
/// the desired features.
pub fn joint_limit_setup(
    spec: &RobotSpec,
    rotation_deg: f64,
    q6_limit_deg: f64,
) -> (RobotSpec, Vec<f64>, Vec<Point3<f64>>, Vec<PointFeature>) {
    let mut spec = spec.clone();
    let j6 = spec.model.dofs[5];
    spec.model.joints[j6].limit.lower = -q6_limit_deg.to_radians();
    spec.model.joints[j6].limit.upper = q6_limit_deg.to_radians();
    let q0 = vec![0.0, 90f64.to_radians(), -90f64.to_radians(), 0.0, 0.0, 0.0];
    let camera = spec.base_pose * spec.model.link_pose(&q0, spec.camera_link);
    // The object 0.30 m in front of the camera, its feature points 3 cm either side.
    let centroid = camera * Point3::new(0.0, 0.0, 0.30);
    let desired_points = feature_points(&camera, &centroid, 0.03);
    let desired =
        project_points(&camera.inverse(), &desired_points).expect("in front of the camera");
    // Presented rotated about the camera's optical axis.
    let axis = camera.rotation * Vector3::z_axis();
    let rot = nalgebra::UnitQuaternion::from_axis_angle(&axis, rotation_deg.to_radians());
    let points = desired_points
        .iter()
        .map(|p| centroid + rot * (p - centroid))
        .collect();
    (spec, q0, points, desired)
}

/// The radius of the red ball CRR reaches (m).
pub const BALL_RADIUS_M: f64 = 0.03;
/// The depth of the ball's centre at the grasp pose (m).
pub const GRASP_DEPTH_M: f64 = 0.15;

/// CRR's reaching task, set up: the start, the eye on the ball's scene, and the desired
/// features taught from the grasp pose.
pub struct Reach {
    /// Start joint positions (home).
    pub q0: Vec<f64>,
    /// The ball's centre (world).
    pub ball: Point3<f64>,
    /// The eye on the ball's scene, with what it was taught.
    pub vision: Vision,
    /// The features of the ball seen from the grasp pose.
    pub desired: Vec<PointFeature>,
}

/// The joints (all DOFs, those off the chain kept from `q0`) that put `link` of `model`,
/// standing at `base`, at `goal` (world), from `q0`, by damped least squares.
pub fn link_ik(
    model: &crate::model::RobotModel,
    base: &Isometry3<f64>,
    link: crate::model::LinkId,
    goal: &Isometry3<f64>,
    q0: &[f64],
) -> Result<Vec<f64>, String> {
    let mut chain = Chain::from_model(model, model.root, link, None, q0)
        .ok_or("the link is not below the robot's root")?;
    chain.base = base * chain.base;
    let dofs = chain.dofs.clone();
    let q_start: Vec<f64> = dofs.iter().map(|&d| q0[d]).collect();
    let q = chain
        .ik_dls(goal, &q_start, &IkSettings::default())
        .map_err(|e| format!("the pose is out of the arm's reach: {e}"))?;
    let mut full = q0.to_vec();
    for (&d, &v) in dofs.iter().zip(&q) {
        full[d] = v;
    }
    Ok(full)
}

/// The arm's joints that put the camera at `goal` (world), from `q0`, by damped least squares.
fn camera_ik(spec: &RobotSpec, goal: &Isometry3<f64>, q0: &[f64]) -> Result<Vec<f64>, String> {
    link_ik(&spec.model, &spec.base_pose, spec.camera_link, goal, q0)
        .map_err(|e| e.replace("the pose is", "the grasp pose is"))
}

/// The goal image's feature points, each at the grasp depth Z* ([`GRASP_DEPTH_M`]).
fn at_grasp_depth(points: &[[f64; 2]]) -> Vec<PointFeature> {
    points
        .iter()
        .map(|p| PointFeature {
            x: p[0],
            y: p[1],
            z: GRASP_DEPTH_M,
        })
        .collect()
}

/// The frame the eye sees with the arm at `q` (the first of its schedule), through the body.
fn frame_at(
    spec: &RobotSpec,
    config: &Config,
    q: &[f64],
    vision: &Vision,
) -> Result<CameraFrame, String> {
    let mut sim = body(spec, config, q, vision)?;
    let loops = sim.schedule_loops(config);
    let tick = Schedule::new(config.schedule.dsp_period_us, &loops).next_tick();
    sim.step(&tick);
    sim.camera_frame()
        .ok_or_else(|| "the eye gave no frame at its first tick".to_string())
}

/// CRR's reaching task: the TX-40 starts at its home pose and a red ball (radius
/// [`BALL_RADIUS_M`]) is presented in view 18 to 24 cm from the camera, placed by `seed`, and
/// held still there. The desired features are taught from the image the eye takes with the arm
/// at the grasp pose, the ball centred [`GRASP_DEPTH_M`] ahead. (Much farther and the arm must
/// stretch through its elbow singularity.) The eye reads the camera binned by `binning`.
pub fn reach_setup(
    spec: &RobotSpec,
    config: &Config,
    seed: u64,
    binning: u32,
) -> Result<Reach, String> {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let q0 = spec.home.clone();
    let camera = spec.base_pose * spec.model.link_pose(&q0, spec.camera_link);
    let ball = camera
        * Point3::new(
            rng.random_range(-0.06..0.06),
            rng.random_range(-0.04..0.04),
            rng.random_range(0.18..0.24),
        );
    let scene = Scene {
        particles: Vec::new(),
        moves: Vec::new(),
        placement: None,
        table: None,
        objects: vec![SceneObject {
            name: "ball".into(),
            class: "toy".into(),
            shape: ShapeSpec::Sphere {
                radius: BALL_RADIUS_M,
            },
            mass: 0.1,
            position: [ball.x, ball.y, ball.z],
            rpy: [0.0; 3],
            color: [0.80, 0.10, 0.10],
            jitter: 0.0,
        }],
    };
    let mut vision = Vision::Eye {
        scene,
        binning,
        z_star: GRASP_DEPTH_M,
        m00_star: 0.0,
        keep_every: None,
        seed,
    };
    // The grasp pose: the camera's start orientation, the ball centred GRASP_DEPTH_M ahead.
    let goal = Isometry3::from_parts(
        nalgebra::Translation3::from(
            ball.coords - camera.rotation * Vector3::new(0.0, 0.0, GRASP_DEPTH_M),
        ),
        camera.rotation,
    );
    let q_goal = camera_ik(spec, &goal, &q0)?;
    let f = frame_at(spec, config, &q_goal, &vision)?;
    let found = features(
        f.image.rgb(),
        f.image.intrinsics(),
        &config.perception.color,
    )
    .map_err(|e| format!("the eye does not see the ball at the grasp pose: {e}"))?;
    if let Vision::Eye { m00_star, .. } = &mut vision {
        *m00_star = found.m00;
    }
    let desired = at_grasp_depth(&found.points);
    Ok(Reach {
        q0,
        ball,
        vision,
        desired,
    })
}

/// The goal image CRR's reach servos to, taught by showing: `object` held still
/// [`GRASP_DEPTH_M`] ahead of the eye on its axis, the arm at `q`, seen through the colour
/// features. Returns the desired features (each at depth Z* = [`GRASP_DEPTH_M`]) and the goal
/// image's area m00*, from which a reach reads the object's depth (eq. 2.5's Z). The image is
/// rendered in a simulation of its own, before the run: the teaching session that precedes the
/// experiments.
pub fn teach(
    spec: &RobotSpec,
    config: &Config,
    q: &[f64],
    object: &SceneObject,
    binning: u32,
) -> Result<(Vec<PointFeature>, f64), String> {
    let camera = spec.base_pose * spec.model.link_pose(q, spec.camera_link);
    let at = camera * Point3::new(0.0, 0.0, GRASP_DEPTH_M);
    let mut shown = object.clone();
    shown.position = [at.x, at.y, at.z];
    let vision = Vision::Eye {
        scene: Scene {
            particles: Vec::new(),
            moves: Vec::new(),
            placement: None,
            table: None,
            objects: vec![shown],
        },
        binning,
        z_star: GRASP_DEPTH_M,
        m00_star: 0.0,
        keep_every: None,
        seed: 0,
    };
    let f = frame_at(spec, config, q, &vision)?;
    let found = features(
        f.image.rgb(),
        f.image.intrinsics(),
        &config.perception.color,
    )
    .map_err(|e| {
        format!(
            "the eye does not see '{}' in the goal image: {e}",
            object.name
        )
    })?;
    let desired = at_grasp_depth(&found.points);
    Ok((desired, found.m00))
}

/// The features the eye measures with the arm at `q` (a check of the setup), as the
/// visuomotor module would get them.
pub fn look(spec: &RobotSpec, config: &Config, q: &[f64], vision: &Vision) -> Result<Msg, String> {
    let f = frame_at(spec, config, q, vision)?;
    let found = features(
        f.image.rgb(),
        f.image.intrinsics(),
        &config.perception.color,
    );
    Ok(image_features(found.as_ref().map_err(|e| e.to_string()), f.stamp_us).into())
}

/// The projection check of the joint-limit setup: the points' features from the camera at `q`.
pub fn project_at(
    spec: &RobotSpec,
    q: &[f64],
    points: &[Point3<f64>],
) -> Result<Vec<PointFeature>, ServoError> {
    let camera = spec.base_pose * spec.model.link_pose(q, spec.camera_link);
    project_points(&camera.inverse(), points)
}
