//! `robots/<name>.toml` and its validation against the URDF.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde::Deserialize;

use crate::model::{DofId, LinkId, RobotModel, UrdfError, load_urdf};
use crate::motion::OpwParams;

/// How faithfully the joints are simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fidelity {
    /// One actuator model per joint (motor, harmonic drive, the DSP's PD, torque limit, load
    /// torque from the links' inverse dynamics); the joint states pose kinematic links in rapier.
    Actuator,
    /// Rigid-body dynamics of the whole tree in rapier (a reduced-coordinate multibody), driven
    /// by the same DSP controllers and actuator parameters.
    FullDynamics,
}

impl Fidelity {
    /// The name used in config files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Fidelity::Actuator => "actuator",
            Fidelity::FullDynamics => "full-dynamics",
        }
    }
}

/// Why a robot could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// No such robot in the robots directory.
    #[error("unknown robot '{name}'; available robots: {}", available.join(", "))]
    Unknown {
        name: String,
        available: Vec<String>,
    },
    /// The robot file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The robot file is not valid TOML or does not match the schema.
    #[error("{path}: {message}")]
    Toml { path: PathBuf, message: String },
    /// The URDF could not be loaded.
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The robot file disagrees with the URDF or with itself.
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
    /// The robot runs another architecture than the tool needs.
    #[error("robot '{name}' runs the {runs} pipeline; this needs a robot of the {needs} pipeline ({})", if candidates.is_empty() { "there is none".to_string() } else { candidates.join(", ") })]
    WrongArchitecture {
        name: String,
        runs: String,
        needs: &'static str,
        candidates: Vec<String>,
    },
    /// No robot, or several, run the architecture a tool needs, and none was named.
    #[error("{} robots in {dir} run the {needs} pipeline ({}); name one with --robot", candidates.len(), candidates.join(", "))]
    Ambiguous {
        dir: PathBuf,
        needs: &'static str,
        candidates: Vec<String>,
    },
}

/// The two architectures robotd implements, named as the robots' `pipeline` names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Architecture {
    /// iOA on a humanoid (Mybot-KSR): `pipeline = "ioa"`.
    Ioa,
    /// CRR on an arm with an eye-in-hand camera (TX-40): `pipeline = "crr"`.
    Crr,
}

impl Architecture {
    /// The pipeline name a robot of this architecture runs.
    pub fn pipeline(self) -> &'static str {
        match self {
            Architecture::Ioa => "ioa",
            Architecture::Crr => "crr",
        }
    }
}

/// The robot named `name`, checked to run `architecture`; or, when no name is given, the one
/// robot in `robots_dir` that runs it. Tools take robot names from the data this way, never
/// from code.
pub fn find_robot(
    robots_dir: &Path,
    name: Option<&str>,
    architecture: Architecture,
) -> Result<RobotSpec, RobotError> {
    let needs = architecture.pipeline();
    let candidates = || -> Vec<String> {
        available_robots(robots_dir)
            .into_iter()
            .filter(|n| load_robot(robots_dir, n).is_ok_and(|s| s.pipeline == needs))
            .collect()
    };
    if let Some(name) = name {
        let spec = load_robot(robots_dir, name)?;
        if spec.pipeline != needs {
            return Err(RobotError::WrongArchitecture {
                name: name.to_owned(),
                runs: spec.pipeline,
                needs,
                candidates: candidates(),
            });
        }
        return Ok(spec);
    }
    let found = candidates();
    match found.as_slice() {
        [one] => load_robot(robots_dir, one),
        // None runs it: a robot file that does not load may be the one meant; its error says
        // what is wrong with it, where "0 robots" would hide it.
        [] => match available_robots(robots_dir)
            .iter()
            .find_map(|n| load_robot(robots_dir, n).err())
        {
            Some(e) => Err(e),
            None => Err(RobotError::Ambiguous {
                dir: robots_dir.to_owned(),
                needs,
                candidates: found,
            }),
        },
        _ => Err(RobotError::Ambiguous {
            dir: robots_dir.to_owned(),
            needs,
            candidates: found,
        }),
    }
}

/// Parameters of one joint's drive train and DSP controller.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ActuatorParams {
    /// Harmonic-drive reduction ratio N (motor turns per joint turn).
    pub gear_ratio: f64,
    /// Rotor inertia at the motor shaft (kg m^2); the joint sees N^2 times it.
    pub rotor_inertia: f64,
    /// Proportional gain at the joint (N m/rad).
    pub kp: f64,
    /// Derivative gain at the joint (N m s/rad).
    pub kd: f64,
    /// Integral gain at the joint (N m/(rad s)); 0 for a pure PD.
    pub ki: f64,
    /// The integrator runs only while |r - q| is below this (rad): conditional integration, so
    /// that the lag of a moving reference does not wind it up.
    pub integral_zone: f64,
    /// Viscous friction of the drive at the joint (N m s/rad).
    pub viscous: f64,
    /// Dry (Coulomb) friction of the drive at the joint (N m).
    pub coulomb: f64,
}

fn default_integral_zone() -> f64 {
    0.01
}

impl ActuatorParams {
    /// The rotor inertia reflected through the gear to the joint, N^2 J_rotor (kg m^2).
    pub fn reflected_inertia(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia
    }
}

/// A set of joints sharing actuator parameters, as written in `[[actuators]]`; the fields are
/// those of [`ActuatorParams`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorGroup {
    /// Group name (for reports).
    pub name: String,
    /// The joints in the group (URDF names).
    pub joints: Vec<String>,
    gear_ratio: f64,
    rotor_inertia: f64,
    kp: f64,
    kd: f64,
    #[serde(default)]
    ki: f64,
    #[serde(default = "default_integral_zone")]
    integral_zone: f64,
    #[serde(default)]
    viscous: f64,
    #[serde(default)]
    coulomb: f64,
}

impl ActuatorGroup {
    /// The group's parameters.
    pub fn params(&self) -> ActuatorParams {
        ActuatorParams {
            gear_ratio: self.gear_ratio,
            rotor_inertia: self.rotor_inertia,
            kp: self.kp,
            kd: self.kd,
            ki: self.ki,
            integral_zone: self.integral_zone,
            viscous: self.viscous,
            coulomb: self.coulomb,
        }
    }
}

/// One DSP node on Mybot-KSR's CAN bus.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanNodeSpec {
    /// Node number, 1 to 63; frame identifiers are derived from it.
    pub id: u8,
    /// A readable name.
    pub name: String,
    /// The joints this DSP drives, in the order they are packed into frames.
    pub joints: Vec<String>,
}

/// How the brain reaches the joint controllers.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LinkSpec {
    /// A CAN 2.0A bus to DSP nodes, cycled every `[schedule] can_cycle_us`.
    Can {
        /// The DSP nodes.
        nodes: Vec<CanNodeSpec>,
    },
    /// A controller that takes joint targets and returns joint states every
    /// `[schedule] controller_period_us` (the Staubli CS8's joint interface).
    Controller,
}

/// The largest camera image side robotd accepts (px): a frame is allocated at this size
/// before anything else is checked.
pub const MAX_CAMERA_SIDE: u32 = 4096;

/// A pinhole camera mounted on a link.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// The URDF link whose frame is the optical frame (z forward, x right, y down).
    pub frame: String,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Focal lengths and principal point (px).
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// Whether the camera also measures depth.
    #[serde(default)]
    pub depth: bool,
    /// The schedule's loop it delivers frames on: `camera` (33 ms, a 30 Hz RGB-D camera) or
    /// `servo` (15 ms, the TX-40's eye feeding the 66 Hz visual servo).
    #[serde(default)]
    pub rate: CameraRate,
}

/// The loop a camera delivers frames on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CameraRate {
    /// The schedule's camera loop (`[schedule] camera_period_us`).
    #[default]
    Camera,
    /// The visual servo loop (`[schedule] servo_period_us`).
    Servo,
}

impl CameraRate {
    /// The schedule's loop.
    pub fn loop_kind(self) -> crate::clock::LoopKind {
        match self {
            CameraRate::Camera => crate::clock::LoopKind::Camera,
            CameraRate::Servo => crate::clock::LoopKind::Servo,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotFile {
    name: String,
    description: String,
    urdf: String,
    default_fidelity: Fidelity,
    /// Pose of the URDF root in the world: x y z (m) then roll pitch yaw (rad).
    base_pose: [f64; 6],
    #[serde(default)]
    home: BTreeMap<String, f64>,
    link: LinkSpec,
    camera: CameraSpec,
    actuators: Vec<ActuatorGroup>,
    #[serde(default)]
    arms: Vec<ArmFile>,
    /// The pipeline `robotd run` runs this robot's tasks on (`pipelines/<name>.toml`).
    pipeline: String,
    #[serde(default)]
    hands: Vec<HandFile>,
    #[serde(default)]
    microphone: Option<MicrophoneSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct HandFile {
    name: String,
    joints: Vec<String>,
    palm: String,
    #[serde(default = "default_close_speed")]
    close_speed: f64,
}

fn default_close_speed() -> f64 {
    1.5
}

/// A hand (or gripper): fingers that open to their lower joint limits and close towards their
/// upper ones until they touch something, and the palm an object is held by.
#[derive(Debug, Clone, PartialEq)]
pub struct HandSpec {
    /// Name ("left", "right", "gripper"), as hand commands name it.
    pub name: String,
    /// The finger joints.
    pub dofs: Vec<DofId>,
    /// The link that holds a grasped object.
    pub palm: LinkId,
    /// How fast a finger closes (rad/s).
    pub close_speed: f64,
}

/// The microphone: mono audio at one sample rate.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct MicrophoneSpec {
    /// Samples per second (CRR's recogniser takes 16 kHz).
    pub sample_rate_hz: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ArmFile {
    name: String,
    joints: Vec<String>,
    tip: String,
    #[serde(default)]
    tip_offset: [f64; 3],
    #[serde(default)]
    opw: Option<OpwParams>,
}

/// An arm the motion planner moves: its joints, base to tip, and the point it reaches with.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSpec {
    /// Name ("left", "right", "arm").
    pub name: String,
    /// The arm's DOFs, base to tip.
    pub dofs: Vec<DofId>,
    /// The link it reaches with.
    pub tip: LinkId,
    /// The reaching point in the tip link's frame (m).
    pub tip_offset: [f64; 3],
    /// The arm's ortho-parallel geometry, for closed-form inverse kinematics, when it has one
    /// (the TX-40's `[arms.opw]`).
    pub opw: Option<OpwParams>,
}

/// A loaded, validated robot.
#[derive(Debug, Clone)]
pub struct RobotSpec {
    /// Robot name (the file stem).
    pub name: String,
    /// One line saying what it is.
    pub description: String,
    /// The kinematic and inertial model.
    pub model: RobotModel,
    /// The URDF file it was loaded from.
    pub urdf_path: PathBuf,
    /// Fidelity used unless the config says otherwise.
    pub default_fidelity: Fidelity,
    /// Where the root link stands in the world.
    pub base_pose: Isometry3<f64>,
    /// Home posture per DOF (rad).
    pub home: Vec<f64>,
    /// The brain-to-controller link.
    pub link: LinkSpec,
    /// The camera.
    pub camera: CameraSpec,
    /// The camera's link.
    pub camera_link: LinkId,
    /// Actuator parameters per DOF.
    pub actuators: Vec<ActuatorParams>,
    /// Actuator group name per DOF.
    pub actuator_group: Vec<String>,
    /// The arms, for motion planning.
    pub arms: Vec<ArmSpec>,
    /// The pipeline its tasks run on (`pipelines/<name>.toml`).
    pub pipeline: String,
    /// The hands or grippers.
    pub hands: Vec<HandSpec>,
    /// The microphone, if the body hears.
    pub microphone: Option<MicrophoneSpec>,
}

impl RobotSpec {
    /// Number of degrees of freedom.
    pub fn dof_count(&self) -> usize {
        self.model.dof_count()
    }

    /// The DOF index of a joint name.
    pub fn dof(&self, joint: &str) -> Option<DofId> {
        self.model.dof_by_name(joint)
    }
}

/// Names of the robots in `robots_dir` (every `*.toml`), sorted.
pub fn available_robots(robots_dir: &Path) -> Vec<String> {
    crate::paths::toml_stems(robots_dir)
}

/// Loads robot `name` from `robots_dir/<name>.toml` and the URDF it names.
pub fn load_robot(robots_dir: &Path, name: &str) -> Result<RobotSpec, RobotError> {
    let available = available_robots(robots_dir);
    if !available.iter().any(|a| a == name) {
        return Err(RobotError::Unknown {
            name: name.to_owned(),
            available,
        });
    }
    let path = robots_dir.join(format!("{name}.toml"));
    let text = crate::persist::read_text(&path).map_err(|source| RobotError::Io {
        path: path.clone(),
        source,
    })?;
    let file: RobotFile = toml::from_str(&text).map_err(|e| RobotError::Toml {
        path: path.clone(),
        message: crate::config::describe_toml_error(&text, &e),
    })?;
    let invalid = |message: String| RobotError::Invalid {
        path: path.clone(),
        message,
    };
    if file.name != name {
        return Err(invalid(format!(
            "name = '{}' but the file is {name}.toml",
            file.name
        )));
    }
    let urdf_path = robots_dir.join(&file.urdf);
    let model = load_urdf(&urdf_path)?;
    let n = model.dof_count();

    let lookup = |joint: &str, what: &str| {
        model.dof_by_name(joint).ok_or_else(|| {
            invalid(format!(
                "{what} names joint '{joint}', which is not a movable joint of {}",
                urdf_path.display()
            ))
        })
    };

    let mut home = vec![0.0; n];
    for (joint, &q) in &file.home {
        let d = lookup(joint, "[home]")?;
        let lim = model.dof_joint(d).limit;
        if !(q.is_finite() && lim.contains(q)) {
            return Err(invalid(format!(
                "[home] {joint} = {q} is outside its limits [{}, {}]",
                lim.lower, lim.upper
            )));
        }
        home[d] = q;
    }
    for (d, h) in home.iter_mut().enumerate() {
        *h = model.dof_joint(d).limit.clamp(*h);
    }

    let mut actuators: Vec<Option<(ActuatorParams, String)>> = vec![None; n];
    for g in &file.actuators {
        let p = &g.params();
        let checks = [
            ("gear_ratio", p.gear_ratio, p.gear_ratio > 0.0),
            ("rotor_inertia", p.rotor_inertia, p.rotor_inertia >= 0.0),
            ("kp", p.kp, p.kp > 0.0),
            ("kd", p.kd, p.kd >= 0.0),
            ("ki", p.ki, p.ki >= 0.0),
            ("integral_zone", p.integral_zone, p.integral_zone > 0.0),
            ("viscous", p.viscous, p.viscous >= 0.0),
            ("coulomb", p.coulomb, p.coulomb >= 0.0),
        ];
        for (key, v, ok) in checks {
            if !(v.is_finite() && ok) {
                return Err(invalid(format!(
                    "actuator group '{}': {key} = {v} is out of range",
                    g.name
                )));
            }
        }
        for j in &g.joints {
            let d = lookup(j, &format!("actuator group '{}'", g.name))?;
            if let Some((_, other)) = &actuators[d] {
                return Err(invalid(format!(
                    "joint '{j}' is in actuator groups '{other}' and '{}'",
                    g.name
                )));
            }
            actuators[d] = Some((*p, g.name.clone()));
        }
    }
    let mut params = Vec::with_capacity(n);
    let mut groups = Vec::with_capacity(n);
    for (d, a) in actuators.into_iter().enumerate() {
        let (p, g) = a.ok_or_else(|| {
            invalid(format!(
                "joint '{}' is in no actuator group",
                model.dof_joint(d).name
            ))
        })?;
        params.push(p);
        groups.push(g);
    }

    if let LinkSpec::Can { nodes } = &file.link {
        let mut owner: Vec<Option<u8>> = vec![None; n];
        let mut ids = std::collections::BTreeSet::new();
        for node in nodes {
            if !(1..=63).contains(&node.id) || !ids.insert(node.id) {
                return Err(invalid(format!(
                    "CAN node '{}': id {} must be unique and within 1..=63",
                    node.name, node.id
                )));
            }
            if node.joints.is_empty() {
                return Err(invalid(format!("CAN node '{}' drives no joint", node.name)));
            }
            if node.joints.len() > crate::hardware::can::MAX_JOINTS_PER_NODE {
                return Err(invalid(format!(
                    "CAN node '{}' drives {} joints; at most {} fit its frames",
                    node.name,
                    node.joints.len(),
                    crate::hardware::can::MAX_JOINTS_PER_NODE
                )));
            }
            for j in &node.joints {
                let d = lookup(j, &format!("CAN node '{}'", node.name))?;
                if let Some(other) = owner[d] {
                    return Err(invalid(format!(
                        "joint '{j}' is driven by CAN nodes {other} and {}",
                        node.id
                    )));
                }
                owner[d] = Some(node.id);
            }
        }
        if let Some(d) = owner.iter().position(Option::is_none) {
            return Err(invalid(format!(
                "joint '{}' is driven by no CAN node",
                model.dof_joint(d).name
            )));
        }
    }

    let camera_link = model.link_by_name(&file.camera.frame).ok_or_else(|| {
        invalid(format!(
            "[camera] frame '{}' is not a link of the URDF",
            file.camera.frame
        ))
    })?;
    let c = &file.camera;
    let sides =
        (1..=MAX_CAMERA_SIDE).contains(&c.width) && (1..=MAX_CAMERA_SIDE).contains(&c.height);
    let focal = c.fx.is_finite() && c.fx > 0.0 && c.fy.is_finite() && c.fy > 0.0;
    if !(sides && focal && c.cx.is_finite() && c.cy.is_finite()) {
        return Err(invalid(format!(
            "[camera] {} x {} px, fx {}, fy {}: width and height 1 to {MAX_CAMERA_SIDE} px, fx \
             and fy positive and finite, cx and cy finite",
            c.width, c.height, c.fx, c.fy
        )));
    }
    let mut arms = Vec::new();
    for a in &file.arms {
        let dofs = a
            .joints
            .iter()
            .map(|j| lookup(j, &format!("arm '{}'", a.name)))
            .collect::<Result<Vec<_>, _>>()?;
        let tip = model.link_by_name(&a.tip).ok_or_else(|| {
            invalid(format!(
                "arm '{}': tip '{}' is not a link of the URDF",
                a.name, a.tip
            ))
        })?;
        if dofs.is_empty() || a.tip_offset.iter().any(|v| !v.is_finite()) {
            return Err(invalid(format!(
                "arm '{}' needs joints and a finite tip_offset",
                a.name
            )));
        }
        if a.opw.is_some() && dofs.len() != 6 {
            return Err(invalid(format!(
                "arm '{}': opw needs 6 joints, the arm has {}",
                a.name,
                dofs.len()
            )));
        }
        arms.push(ArmSpec {
            name: a.name.clone(),
            dofs,
            tip,
            tip_offset: a.tip_offset,
            opw: a.opw,
        });
    }
    let mut hands = Vec::new();
    for h in &file.hands {
        let dofs = h
            .joints
            .iter()
            .map(|j| lookup(j, &format!("hand '{}'", h.name)))
            .collect::<Result<Vec<_>, _>>()?;
        let palm = model.link_by_name(&h.palm).ok_or_else(|| {
            invalid(format!(
                "hand '{}': palm '{}' is not a link of the URDF",
                h.name, h.palm
            ))
        })?;
        if dofs.is_empty() || !(h.close_speed.is_finite() && h.close_speed > 0.0) {
            return Err(invalid(format!(
                "hand '{}' needs finger joints and a positive close_speed",
                h.name
            )));
        }
        if hands.iter().any(|o: &HandSpec| o.name == h.name) {
            return Err(invalid(format!("two hands are named '{}'", h.name)));
        }
        hands.push(HandSpec {
            name: h.name.clone(),
            dofs,
            palm,
            close_speed: h.close_speed,
        });
    }
    if let Some(m) = &file.microphone
        && !(8000..=96_000).contains(&m.sample_rate_hz)
    {
        return Err(invalid(format!(
            "[microphone] sample_rate_hz = {}: 8000 to 96000",
            m.sample_rate_hz
        )));
    }
    let b = file.base_pose;
    if b.iter().any(|v| !v.is_finite()) {
        return Err(invalid("base_pose must be finite".into()));
    }
    Ok(RobotSpec {
        name: file.name,
        description: file.description,
        model,
        urdf_path,
        default_fidelity: file.default_fidelity,
        base_pose: crate::model::isometry_from_xyz_rpy([b[0], b[1], b[2]], [b[3], b[4], b[5]]),
        home,
        link: file.link,
        camera: file.camera,
        camera_link,
        actuators: params,
        actuator_group: groups,
        arms,
        pipeline: file.pipeline,
        hands,
        microphone: file.microphone,
    })
}
