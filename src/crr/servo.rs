//! The TX-40's visual servo loop (CRR section 2.5.3): every servo period (15 ms, 66 Hz) the two
//! point features are measured, the joint velocities of eq. (2.5) with J_e = L_e cVn nJ(q)
//! (eq. (2.10)) are computed, optionally with the joint-limit secondary task in the null space
//! (eqs. (2.13)-(2.15)), and sent to the arm through the Hardware trait as velocity targets.
//!
//! The features come from a [`FeatureSensor`]: the rendered eye-in-hand camera and CRR's
//! colour features ([`Eye`]) for reaching, exactly projected points for the joint-limit
//! experiment.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point3, Vector3};

use super::eye::{Eye, FeatureSensor};
use crate::clock::{LoopKind, Schedule};
use crate::config::Config;
use crate::hardware::sim::camera::RenderScene;
use crate::hardware::sim::{SimBuilder, SimTruth};
use crate::hardware::{Hardware, JointTarget, SafetyLimits};
use crate::perception::color::ColorError;
use crate::robot::RobotSpec;
use crate::task::{Scene, SceneObject, ShapeSpec};
use crate::visuomotor::features::project_points;
use crate::visuomotor::joint_limits::secondary_task;
use crate::visuomotor::{
    InteractionScheme, PointFeature, ServoError, feature_error, joint_velocity, scheme_interaction,
};

/// The servo's settings.
#[derive(Debug, Clone)]
pub struct ServoSettings {
    /// Gain lambda.
    pub lambda: f64,
    /// Where the interaction matrix is evaluated.
    pub scheme: InteractionScheme,
    /// Joint-limit avoidance (rho, beta), or none.
    pub joint_limits: Option<(f64, f64)>,
    /// Simulated duration (s).
    pub duration_s: f64,
}

/// One servo iteration's log line (CRR's VSL mode).
#[derive(Debug, Clone, PartialEq)]
pub struct ServoRow {
    /// Current features (x, y), normalised image coordinates.
    pub features: Vec<(f64, f64)>,
    /// Time (s).
    pub t: f64,
    /// Measured joint positions (rad).
    pub q: Vec<f64>,
    /// Commanded joint velocities (rad/s).
    pub qd: Vec<f64>,
    /// Feature error e (4 values).
    pub error: Vec<f64>,
    /// Camera velocity L_e^+-equivalent: cVn nJ qd (m/s, rad/s).
    pub camera_velocity: [f64; 6],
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

/// The 6 x 6 twist transformation cVn for the pose `c_m_n` of frame n in the camera frame.
pub fn twist_transform(c_m_n: &Isometry3<f64>) -> DMatrix<f64> {
    let r = c_m_n.rotation.to_rotation_matrix().into_inner();
    let t: Matrix3<f64> = c_m_n.translation.vector.cross_matrix();
    let mut v = DMatrix::zeros(6, 6);
    v.view_mut((0, 0), (3, 3)).copy_from(&r);
    v.view_mut((0, 3), (3, 3)).copy_from(&(t * r));
    v.view_mut((3, 3), (3, 3)).copy_from(&r);
    v
}

/// Two feature points beside `centroid` on a line of -45 degrees in the image, `half` metres
/// from it, in the plane facing the camera at `camera` (CRR section 2.5.2).
pub fn feature_points(
    camera: &Isometry3<f64>,
    centroid: &Point3<f64>,
    half: f64,
) -> [Point3<f64>; 2] {
    // Image x right, y down: a -45 degree slope goes right and up, i.e. (+x, -y).
    let dir = camera.rotation * Vector3::new(1.0, -1.0, 0.0).normalize();
    [centroid + dir * half, centroid - dir * half]
}

/// The joint-space control law of one servo iteration, eq. (2.5) with J_e = L_e cVn nJ(q)
/// (eq. (2.10)) and the joint-limit task of eqs. (2.13)-(2.15) in the null space.
pub struct JointLaw<'a> {
    spec: &'a RobotSpec,
    flange: crate::model::LinkId,
    c_v_n: DMatrix<f64>,
    limits: Vec<(f64, f64)>,
}

impl<'a> JointLaw<'a> {
    /// The law for `spec`'s camera on its flange (the link named "flange", else the camera's).
    pub fn new(spec: &'a RobotSpec) -> Self {
        let flange = spec
            .model
            .link_by_name("flange")
            .unwrap_or(spec.camera_link);
        // The camera's pose on the flange, and the twist transform from flange to camera.
        let zero = vec![0.0; spec.dof_count()];
        let f_m_c = spec.model.link_pose(&zero, flange).inverse()
            * spec.model.link_pose(&zero, spec.camera_link);
        Self {
            spec,
            flange,
            c_v_n: twist_transform(&f_m_c.inverse()),
            limits: spec.model.position_limits(),
        }
    }

    /// The joint velocities at `q` for `current` features towards `desired`; also the error e
    /// and the camera velocity cVn nJ qd.
    pub fn step(
        &self,
        q: &[f64],
        current: &[PointFeature],
        desired: &[PointFeature],
        settings: &ServoSettings,
    ) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        let l = scheme_interaction(settings.scheme, current, desired);
        let e = feature_error(current, desired);
        let n_j = self.spec.model.link_jacobian(q, self.flange);
        // eq. (2.10)
        let j_e = &l * &self.c_v_n * &n_j;
        // eq. (2.5), static target; the joint-limit task moves against e_s.
        let g = settings
            .joint_limits
            .map(|(rho, beta)| -secondary_task(q, &self.limits, rho, beta));
        let (qd, _) = joint_velocity(&j_e, &e, settings.lambda, None, g.as_ref());
        let v_cam = &self.c_v_n * &n_j * &qd;
        (qd, e, v_cam)
    }
}

/// Runs the servo on the simulated `spec` from `q0` towards `desired` features, measured by
/// `sensor` every servo period.
pub fn run(
    spec: &RobotSpec,
    config: &Config,
    q0: &[f64],
    sensor: &mut dyn FeatureSensor,
    desired: &[PointFeature],
    settings: &ServoSettings,
) -> ServoOutcome {
    let sim = SimBuilder::new(spec.clone(), config)
        .start(q0.to_vec())
        .build();
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let mut hw = SafetyLimits::new(sim);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let law = JointLaw::new(spec);
    let ticks = (settings.duration_s * 1e6 / schedule.tick_us() as f64).round() as u64;
    let mut log = Vec::new();
    let mut command: Vec<Option<JointTarget>> =
        vec![Some(JointTarget::Velocity(0.0)); spec.dof_count()];
    let mut iteration = 0u64;
    for _ in 0..=ticks {
        let tick = schedule.next_tick();
        if tick.fires(LoopKind::Servo) {
            let q: Vec<f64> = hw.sensors().joints.iter().map(|j| j.position).collect();
            let camera =
                spec.base_pose * spec.model.link_pose(hw.true_positions(), spec.camera_link);
            let measured = sensor.measure(&camera, iteration);
            iteration += 1;
            let current = match measured.and_then(|c| {
                if c.len() == desired.len() {
                    Ok(c)
                } else {
                    Err(ServoError::Count {
                        current: c.len(),
                        desired: desired.len(),
                    })
                }
            }) {
                Ok(c) => c,
                Err(e) => {
                    // Features lost: stop the arm and report.
                    let stop = vec![Some(JointTarget::Velocity(0.0)); spec.dof_count()];
                    let _ = hw.command(&stop);
                    return ServoOutcome {
                        log,
                        stopped: Some(e),
                    };
                }
            };
            let (qd, e, v_cam) = law.step(&q, &current, desired, settings);
            for (c, v) in command.iter_mut().zip(qd.iter()) {
                *c = Some(JointTarget::Velocity(*v));
            }
            log.push(ServoRow {
                features: current.iter().map(|f| (f.x, f.y)).collect(),
                t: tick.now.secs(),
                q,
                qd: qd.iter().copied().collect(),
                error: e.iter().copied().collect(),
                camera_velocity: std::array::from_fn(|k| v_cam[k]),
            });
        }
        if tick.fires(link) {
            let _ = hw.command(&command);
        }
        hw.step(&tick);
    }
    ServoOutcome { log, stopped: None }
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

/// CRR's reaching task, set up: the start, the eye that sees the ball, and the desired
/// features taught from the grasp pose.
pub struct Reach {
    /// Start joint positions (home).
    pub q0: Vec<f64>,
    /// The ball's centre (world).
    pub ball: Point3<f64>,
    /// The eye-in-hand camera on the ball's scene.
    pub eye: Eye,
    /// The features of the ball seen from the grasp pose.
    pub desired: Vec<PointFeature>,
}

/// CRR's reaching task: the TX-40 starts at its home pose and a red ball (radius
/// [`BALL_RADIUS_M`]) is presented in view 18 to 24 cm from the camera, placed by `seed`. The
/// desired features are those the eye sees with the ball centred [`GRASP_DEPTH_M`] ahead (the
/// grasp pose in front of it). (Much farther and the arm must stretch through its elbow
/// singularity.) The eye reads the camera binned by `binning`.
pub fn reach_setup(
    spec: &RobotSpec,
    config: &Config,
    seed: u64,
    binning: u32,
) -> Result<Reach, ColorError> {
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
    let mut eye = Eye::new(
        RenderScene::from_scene(&scene, &|_| None),
        &spec.camera,
        binning,
        config.perception.color,
        seed,
    );
    // The grasp pose: the camera's start orientation, the ball centred GRASP_DEPTH_M ahead.
    let goal = Isometry3::from_parts(
        nalgebra::Translation3::from(
            ball.coords - camera.rotation * Vector3::new(0.0, 0.0, GRASP_DEPTH_M),
        ),
        camera.rotation,
    );
    let desired = eye.teach(&goal, GRASP_DEPTH_M)?;
    Ok(Reach {
        q0,
        ball,
        eye,
        desired,
    })
}
