//! CRR's modules as nodes (Fig. 2.2): the visual perception module (the eye's frames to the
//! colour features, VIS), its ideal stand-in for the joint-limit experiment (known points
//! projected), and the visuomotor module (VIS and PRS to joint velocities by the IBVS law).
//! They wire parts: the features are `perception::color`'s, the law `visuomotor`'s.

use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Point3};

use crate::model::{LinkId, RobotModel};
use crate::msg::{
    CameraFrame, ImageFeatures, JointCommand, JointStates, JointTarget, MsgType, ServoCommand,
    ServoStatus,
};
use crate::perception::color::{ColorConfig, ColorFeatures, features};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};
use crate::visuomotor::joint_space::{JointLaw, ServoSettings, depth_from_area};
use crate::visuomotor::{PointFeature, ServoError, project_points};

/// The visual perception module's ports.
pub const COLOR_FEATURES_SPEC: NodeSpec = NodeSpec {
    kind: "color-features",
    about: "CRR's visual perception: HSV binarisation, moments, the two -45 degree feature \
            points of the red object in the eye's frame (eqs. 2.6-2.9)",
    inputs: &[Port::new("camera", MsgType::CameraFrame)],
    outputs: &[Port::new("features", MsgType::ImageFeatures)],
};

/// The ideal feature sensor's ports.
pub const PROJECTED_FEATURES_SPEC: NodeSpec = NodeSpec {
    kind: "projected-features",
    about: "an ideal sensor (ViSP's): the object's known points projected into the camera \
            placed by forward kinematics of the measured joints",
    inputs: &[Port::new("states", MsgType::JointStates)],
    outputs: &[Port::new("features", MsgType::ImageFeatures)],
};

/// The visuomotor module's ports.
pub const IBVS_SPEC: NodeSpec = NodeSpec {
    kind: "ibvs",
    about: "CRR's visuomotor module: eq. (2.5) with J_e = L_e cVn nJ(q) (eq. 2.10) and \
            joint-limit avoidance (eqs. 2.13-2.15), joint velocities every servo period",
    inputs: &[
        Port::new("features", MsgType::ImageFeatures),
        Port::new("states", MsgType::JointStates),
        Port::new("command", MsgType::ServoCommand),
    ],
    outputs: &[
        Port::new("commands", MsgType::JointCommand),
        Port::new("status", MsgType::ServoStatus),
    ],
};

/// A frame the eye kept (CRR's VSI mode): its sequence number, colour bytes and what was found.
#[derive(Debug, Clone)]
pub struct EyeFrame {
    /// Servo iterations before it (the frame's sequence number).
    pub iteration: u64,
    /// RGB bytes of the binned frame.
    pub rgb: Vec<u8>,
    /// The features found in it.
    pub found: Option<ColorFeatures>,
}

/// The visual perception module.
pub struct ColorVision {
    color: ColorConfig,
    keep_every: Option<u64>,
    kept: Arc<Mutex<Vec<EyeFrame>>>,
}

impl ColorVision {
    /// The module with `color`'s thresholds, keeping every `keep_every`-th frame in `kept`.
    pub fn new(
        color: ColorConfig,
        keep_every: Option<u64>,
        kept: Arc<Mutex<Vec<EyeFrame>>>,
    ) -> Self {
        Self {
            color,
            keep_every,
            kept,
        }
    }
}

/// The image features of `f` (or why there are none), stamped `stamp_us`.
pub fn image_features(f: Result<&ColorFeatures, String>, stamp_us: u64) -> ImageFeatures {
    match f {
        Ok(f) => ImageFeatures {
            stamp_us,
            lost: None,
            points: f.points.to_vec(),
            depths: Vec::new(),
            area: f.m00,
        },
        Err(why) => ImageFeatures {
            stamp_us,
            lost: Some(why),
            points: Vec::new(),
            depths: Vec::new(),
            area: 0.0,
        },
    }
}

impl Node for ColorVision {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let Some(frame) = io.latest::<CameraFrame>(0) else {
            return Ok(());
        };
        let (seq, stamp) = (frame.seq, frame.stamp_us);
        let found = features(frame.image.rgb(), frame.image.intrinsics(), &self.color);
        if self.keep_every.is_some_and(|n| seq % n.max(1) == 0)
            && let Ok(mut kept) = self.kept.lock()
        {
            kept.push(EyeFrame {
                iteration: seq,
                rgb: frame.image.rgb().to_vec(),
                found: found.as_ref().ok().cloned(),
            });
        }
        let msg = image_features(found.as_ref().map_err(|e| e.to_string()), stamp);
        io.publish(0, msg);
        Ok(())
    }
}

/// The ideal feature sensor.
pub struct ProjectedVision {
    model: RobotModel,
    base: Isometry3<f64>,
    camera: LinkId,
    points: Vec<Point3<f64>>,
}

impl ProjectedVision {
    /// Projects `points` (world) into the camera link `camera` of `model` standing at `base`.
    pub fn new(
        model: RobotModel,
        base: Isometry3<f64>,
        camera: LinkId,
        points: Vec<Point3<f64>>,
    ) -> Self {
        Self {
            model,
            base,
            camera,
            points,
        }
    }
}

impl Node for ProjectedVision {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let Some(s) = io.latest::<JointStates>(0) else {
            return Ok(());
        };
        let camera = self.base * self.model.link_pose(&s.position, self.camera);
        let msg = match project_points(&camera.inverse(), &self.points) {
            Ok(p) => ImageFeatures {
                stamp_us: s.stamp_us,
                lost: None,
                points: p.iter().map(|f| [f.x, f.y]).collect(),
                depths: p.iter().map(|f| f.z).collect(),
                area: 0.0,
            },
            Err(e) => image_features(Err(e.to_string()), s.stamp_us),
        };
        io.publish(0, msg);
        Ok(())
    }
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
    /// Camera velocity cVn nJ qd (m/s, rad/s).
    pub camera_velocity: [f64; 6],
}

/// What the visuomotor module did: every iteration, and why it stopped early if it did.
#[derive(Debug, Clone, Default)]
pub struct ServoLog {
    /// Every iteration.
    pub rows: Vec<ServoRow>,
    /// Why the loop stopped early (features lost), if it did.
    pub stopped: Option<ServoError>,
}

/// The visuomotor module.
pub struct Visuomotor {
    law: JointLaw,
    desired: Vec<PointFeature>,
    settings: ServoSettings,
    /// (Z*, m00*) for the depth from the area, where the features carry no depth.
    taught: Option<(f64, f64)>,
    dofs: usize,
    log: Arc<Mutex<ServoLog>>,
    /// Commanded by the cognitive module (VIC), with the camera's focal length (px) for the
    /// status: servo only while told to, and never end the run.
    commanded: Option<f64>,
    /// Whether it servoed in its last period.
    was_active: bool,
    /// eq. (2.5)'s moving-target term, when it is on.
    tracking: Option<crate::visuomotor::target_motion::TargetMotion>,
}

impl Visuomotor {
    /// The module servoing towards `desired` with `law` and `settings`; `taught` is the goal
    /// image's depth and area for a colour camera.
    pub fn new(
        law: JointLaw,
        desired: Vec<PointFeature>,
        settings: ServoSettings,
        taught: Option<(f64, f64)>,
        dofs: usize,
        log: Arc<Mutex<ServoLog>>,
    ) -> Self {
        Self {
            law,
            desired,
            settings,
            taught,
            dofs,
            log,
            commanded: None,
            was_active: false,
            tracking: None,
        }
    }

    /// With eq. (2.5)'s moving-target term: the target's motion estimated with `smoothing`
    /// and fed forward.
    pub fn tracking(mut self, smoothing: f64) -> Self {
        self.tracking = Some(crate::visuomotor::target_motion::TargetMotion::new(
            smoothing,
        ));
        self
    }

    /// The module as the cognitive module commands it (CRR's VIC, input `command`): it servos
    /// while the last command says so and stops the arm when told to stop; lost features stop
    /// the arm and are reported on `status` (the error in pixels of focal length `f_px`), and
    /// the run goes on.
    pub fn commanded(mut self, f_px: f64) -> Self {
        self.commanded = Some(f_px);
        self
    }

    fn stop_arm(&self, io: &mut Io<'_>) {
        let targets = (0..self.dofs)
            .map(|d| {
                self.law
                    .moves_flange(d)
                    .then_some(JointTarget::Velocity(0.0))
            })
            .collect();
        io.publish(0, JointCommand { targets });
    }

    fn current(&self, f: Option<&ImageFeatures>) -> Result<Vec<PointFeature>, ServoError> {
        let f = f.ok_or_else(|| ServoError::NotSeen("no image features yet".into()))?;
        if let Some(why) = &f.lost {
            return Err(ServoError::NotSeen(why.clone()));
        }
        let depths: Vec<f64> = if f.depths.len() == f.points.len() {
            f.depths.clone()
        } else {
            let (z_star, m00_star) = self
                .taught
                .ok_or_else(|| ServoError::NotSeen("no goal image was taught".into()))?;
            vec![depth_from_area(z_star, m00_star, f.area); f.points.len()]
        };
        if f.points.len() != self.desired.len() {
            return Err(ServoError::Count {
                current: f.points.len(),
                desired: self.desired.len(),
            });
        }
        Ok(f.points
            .iter()
            .zip(depths)
            .map(|(p, z)| PointFeature {
                x: p[0],
                y: p[1],
                z,
            })
            .collect())
    }
}

impl Node for Visuomotor {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let Some(q) = io.latest::<JointStates>(1).map(|s| s.position.clone()) else {
            return Ok(());
        };
        if let Some(f_px) = self.commanded {
            let active = io.latest::<ServoCommand>(2).is_some_and(|c| c.active);
            if !active {
                if self.was_active {
                    self.stop_arm(io);
                }
                self.was_active = false;
                if let Some(m) = self.tracking.as_mut() {
                    m.reset();
                }
                return Ok(());
            }
            self.was_active = true;
            let stamp_us = io.now().us();
            let measured_qd = io
                .latest::<JointStates>(1)
                .map(|s| s.velocity.clone())
                .unwrap_or_default();
            match self.current(io.latest::<ImageFeatures>(0)) {
                Ok(current) => {
                    let t = io.now().secs();
                    let tracking = self
                        .tracking
                        .as_mut()
                        .map(|m| (m, t, measured_qd.as_slice()));
                    let (qd, e, _) = self.law.step_tracking(
                        &q,
                        tracking,
                        &current,
                        &self.desired,
                        &self.settings,
                    );
                    let targets = qd
                        .iter()
                        .enumerate()
                        .map(|(d, &v)| self.law.moves_flange(d).then_some(JointTarget::Velocity(v)))
                        .collect();
                    io.publish(0, JointCommand { targets });
                    let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64).sqrt();
                    io.publish(
                        1,
                        ServoStatus {
                            stamp_us,
                            error_px: rms * f_px,
                            lost: None,
                        },
                    );
                }
                Err(e) => {
                    self.stop_arm(io);
                    if let Some(m) = self.tracking.as_mut() {
                        m.reset();
                    }
                    io.publish(
                        1,
                        ServoStatus {
                            stamp_us,
                            error_px: 0.0,
                            lost: Some(e.to_string()),
                        },
                    );
                }
            }
            return Ok(());
        }
        let mut log = self
            .log
            .lock()
            .map_err(|_| NodeError("the servo's log was poisoned".into()))?;
        match self.current(io.latest::<ImageFeatures>(0)) {
            Ok(current) => {
                let (qd, e, v_cam) = self.law.step(&q, &current, &self.desired, &self.settings);
                let targets = qd.iter().map(|&v| Some(JointTarget::Velocity(v))).collect();
                io.publish(0, JointCommand { targets });
                log.rows.push(ServoRow {
                    features: current.iter().map(|f| (f.x, f.y)).collect(),
                    t: io.now().secs(),
                    q,
                    qd: qd.iter().copied().collect(),
                    error: e.iter().copied().collect(),
                    camera_velocity: std::array::from_fn(|k| v_cam[k]),
                });
            }
            Err(e) => {
                // Features lost: stop the arm and end the reach.
                let targets = vec![Some(JointTarget::Velocity(0.0)); self.dofs];
                io.publish(0, JointCommand { targets });
                io.request_stop(e.to_string());
                log.stopped = Some(e);
            }
        }
        Ok(())
    }
}
