//! Tasks as data: `tasks/<name>.toml` names the robots that can do the task, the parts of the
//! brain it needs, the scene (a table and objects), an optional scripted joint trajectory and
//! the criteria that decide success. Adding a task needs no Rust change.

mod scene;
mod script;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use scene::{ParticleFill, Placement, Scene, SceneMove, SceneObject, ShapeSpec, Table};
pub use script::{ResolvedScript, Script, Waypoint};

/// A part of the brain, as named in the papers' architecture figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Part {
    /// The Hardware trait, both simulated robots, the schedule and the CAN bus.
    Hardware,
    /// Cameras, table plane, objects, CNN, colour features, speech.
    Perception,
    /// Fusion-ART procedural memory, episodic and semantic memory.
    Memory,
    /// DoC-MoT behaviour selection and the gaze state machine.
    Reasoning,
    /// Kinematics, RRT*, GMM/GMR, trajectory morphing, walking.
    Motion,
    /// Image-based visual servoing.
    Visuomotor,
    /// CRR's Q-learning decision layer.
    Decision,
    /// iOA's whole loop in `robotd run` (Fig. 1): perception feeding memory's recall, reasoning
    /// choosing behaviours, motion carrying them out on the robot.
    IoaPipeline,
}

impl Part {
    /// The parts this build of robotd has.
    pub const BUILT: &'static [Part] = &[
        Part::Hardware,
        Part::Perception,
        Part::Memory,
        Part::Reasoning,
        Part::Motion,
        Part::Visuomotor,
        Part::Decision,
        Part::IoaPipeline,
    ];

    /// Whether this build has the part.
    pub fn is_built(self) -> bool {
        Self::BUILT.contains(&self)
    }

    /// The part's name.
    pub fn name(self) -> &'static str {
        match self {
            Part::Hardware => "hardware",
            Part::Perception => "perception",
            Part::Memory => "memory",
            Part::Reasoning => "reasoning",
            Part::Motion => "motion",
            Part::Visuomotor => "visuomotor",
            Part::Decision => "decision",
            Part::IoaPipeline => "ioa-pipeline",
        }
    }
}

/// A criterion of success, judged on the simulated world's truth.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Criterion {
    /// Every joint follows the script (or holds its home posture) within `max_error_rad` from
    /// `after_s` on.
    Tracking {
        max_error_rad: f64,
        #[serde(default)]
        after_s: f64,
    },
    /// At the end every joint is within `tolerance_rad` of the script's last pose.
    FinalPose { tolerance_rad: f64 },
    /// At the end the object's centre is inside the box [min, max] (world frame, m).
    ObjectInRegion {
        object: String,
        min: [f64; 3],
        max: [f64; 3],
    },
    /// At some time the object is tilted at least `min_tilt_deg` while its centre is inside the
    /// box [min, max] (a pour over a bowl).
    ObjectTiltedInRegion {
        object: String,
        min_tilt_deg: f64,
        min: [f64; 3],
        max: [f64; 3],
    },
    /// At the end the object stands within `max_tilt_deg` of upright.
    ObjectUpright { object: String, max_tilt_deg: f64 },
    /// At the end at least `min_fraction` of the particles lie inside `container` (within its
    /// radius, between its base and its rim): a pour measured in the physics.
    ParticlesIn {
        container: String,
        min_fraction: f64,
    },
    /// At the end the object stands within `max_tilt_deg` of upright and within
    /// `max_distance_m` of where it stood at the start (put back).
    ObjectBackInPlace {
        object: String,
        max_distance_m: f64,
        max_tilt_deg: f64,
    },
    /// No object but those listed moved more than `max_move_m` from where it started, or fell
    /// over (tilted more than `max_tilt_deg`).
    OthersUndisturbed {
        #[serde(default)]
        except: Vec<String>,
        max_move_m: f64,
        max_tilt_deg: f64,
    },
    /// At the end the object's base (the middle of its bottom, along its own axis) lies inside
    /// the hollow of `container` (an open container, a tray, a slotted box's slot), wherever
    /// the container stands: a bottle in a box, or bread down in a toaster's slot, stands in it
    /// however far it reaches out of the top.
    ObjectInside { object: String, container: String },
    /// At the end the object rests on `support`: its bottom within `max_gap_m` above the
    /// support's top, its centre over the support, and it stands within `max_tilt_deg`.
    ObjectOn {
        object: String,
        support: String,
        #[serde(default = "default_gap")]
        max_gap_m: f64,
        #[serde(default = "default_tilt")]
        max_tilt_deg: f64,
    },
    /// At the end the carriage of the slotted `object` (a toaster's lever) is down at least
    /// `min_m`, measured on its slide.
    SlidDown { object: String, min_m: f64 },
    /// No fault event during the run.
    NoFaults,
    /// The experimenter's trials (`[experiment]`): at least `min_rate` of those after the first
    /// `after_trials` ended with its reward, measured in the physics (where the ball lies).
    TrialSuccessRate {
        min_rate: f64,
        #[serde(default)]
        after_trials: usize,
    },
    /// Table 2.1: the success rate of the sessions decided with `policy`, averaged over them
    /// (every trial counts; a run without `sessions` is one session of the `learned` policy),
    /// lies within [min_rate, max_rate].
    PolicySuccessRate {
        policy: SessionPolicy,
        min_rate: f64,
        #[serde(default = "one")]
        max_rate: f64,
    },
    /// ES2 learned (Table 2.2): of the trials after the first `after_trials`, at least
    /// `min_rate` had the robot think (decide to remember the last release) and then release the
    /// object into the other container than last time, as the experimenter judged in the
    /// physics.
    AlternatesAfterThinking { min_rate: f64, after_trials: usize },
}

fn one() -> f64 {
    1.0
}

fn default_gap() -> f64 {
    0.015
}

fn default_tilt() -> f64 {
    20.0
}

impl Criterion {
    /// The criterion with every scene object it names replaced by `map`'s object (another
    /// scene's object of the same class); `None` if `map` has none for one of them.
    pub fn rebind(&self, map: &dyn Fn(&str) -> Option<String>) -> Option<Criterion> {
        let mut c = self.clone();
        for o in c.objects_mut() {
            *o = map(o)?;
        }
        Some(c)
    }

    /// The scene objects the criterion names (by their `name`).
    pub fn objects(&self) -> Vec<String> {
        self.clone()
            .objects_mut()
            .into_iter()
            .map(|o| o.clone())
            .collect()
    }

    /// The scene objects the criterion names, to rename.
    fn objects_mut(&mut self) -> Vec<&mut String> {
        match self {
            Criterion::ObjectInRegion { object, .. }
            | Criterion::ObjectTiltedInRegion { object, .. }
            | Criterion::ObjectUpright { object, .. }
            | Criterion::ObjectBackInPlace { object, .. }
            | Criterion::SlidDown { object, .. }
            | Criterion::ParticlesIn {
                container: object, ..
            } => vec![object],
            Criterion::OthersUndisturbed { except, .. } => except.iter_mut().collect(),
            Criterion::ObjectInside { object, container } => vec![object, container],
            Criterion::ObjectOn {
                object, support, ..
            } => vec![object, support],
            _ => Vec::new(),
        }
    }
}

/// How a session of an experiment decides (Table 2.1's two columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SessionPolicy {
    /// The config's `[decision]` policy: Q-learning, epsilon-greedy with Soar-RL's defaults.
    Learned,
    /// Uniformly random choices (the baseline of Table 2.1).
    Random,
}

impl SessionPolicy {
    /// The name in task files and reports.
    pub fn name(self) -> &'static str {
        match self {
            SessionPolicy::Learned => "learned",
            SessionPolicy::Random => "random",
        }
    }
}

/// An experiment run as several sessions (ES1's Table 2.1): each cue order under each policy,
/// each session a continuous simulation of its own from no prior knowledge.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Sessions {
    /// The cue orders (ES1's cases C1-C5), in the order run.
    pub cases: Vec<String>,
    /// The policies each case runs under.
    pub policies: Vec<SessionPolicy>,
}

/// CRR's experiment on the TX-40 (section 2.5.1, Fig. 2.3): what the simulated experimenter
/// does, trial after trial, and what the robot was taught (its postures, and each container's
/// colour). The robot sees where the containers stand, and learns everything else.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Experiment {
    /// How many trials the experimenter runs; the run ends after the last.
    pub trials: usize,
    /// The order of its cues: one of ES1's cases C1-C5 (`decision::experiment::es1_cases`),
    /// or "go" (or "wait") at every trial (ES2's plan).
    pub cues: String,
    /// Run as sessions instead: each of these cue orders under each policy, from no prior
    /// knowledge (Table 2.1); `cues` is then unused.
    #[serde(default)]
    pub sessions: Option<Sessions>,
    /// The object it presents (a scene object), and the containers that are the locations 1,
    /// 2, ... (scene objects of shape `container`).
    pub object: String,
    pub containers: Vec<String>,
    /// Where it holds the object: in the frame of the robot's camera in its ready posture, each coordinate
    /// drawn uniformly between `present_min` and `present_max` (m).
    pub present_min: [f64; 3],
    pub present_max: [f64; 3],
    /// How the experimenter moves the ball once presented, until the robot has reached it (m/s,
    /// in the same eye frame; none by default).
    #[serde(default)]
    pub drift_m_s: [f64; 3],
    /// The skill after whose judgement a trial ends (besides a punishment): `release`, `sleep`
    /// and `reach`, as the experiment's plan has it.
    pub ends_after: Vec<String>,
    /// The MDP (`tasks/mdp/<name>.toml`) and the semantic stimuli (`tasks/memory/<name>.toml`)
    /// the cognitive module knows.
    pub mdp: String,
    pub stimuli: String,
    /// Skills the robot takes without choosing (ES2: `reach`).
    #[serde(default)]
    pub given: Vec<String>,
    /// What the robot knows of the containers, locations 1, 2, ...: each one's colour. Where
    /// each stands, its eye finds at the start of a run whose trials release.
    pub container_colors: Vec<crate::perception::color::HsvRange>,
    /// Taught to the robot: where its eye looks over the table from, looking down (world, m).
    pub look_from: [f64; 3],
    /// Taught to the robot: the grasp point's height when it lets go above a container (m).
    pub release_height: f64,
    /// Older task files typed the release locations in; they are refused with the way out.
    #[serde(default, skip_serializing)]
    pub release: Option<toml::Value>,
    /// Taught to the robot: the posture it waits in for the object, its eye on where the
    /// experimenter presents it (joint name to position; the rest at home).
    pub ready: std::collections::BTreeMap<String, f64>,
    /// Taught to the robot: its sleep posture (joint name to position; the rest at home).
    pub sleep: std::collections::BTreeMap<String, f64>,
}

/// Where the robot starts on the floor, drawn from the run's seed: its base at `position`
/// turned `yaw_deg` about the vertical, each shifted uniformly by up to its jitter (iOA section
/// 3.2: about 1.5 m from the table, turned away from it).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RobotStart {
    /// x, y of the base (m, world).
    pub position: [f64; 2],
    /// Heading about world z (degrees; 0 faces +x).
    pub yaw_deg: f64,
    /// Half-width of the uniform shift of x and y (m).
    #[serde(default)]
    pub position_jitter_m: f64,
    /// Half-width of the uniform shift of the heading (degrees).
    #[serde(default)]
    pub yaw_jitter_deg: f64,
}

impl RobotStart {
    /// The base pose for `seed`: `base`'s height, roll and pitch, this start's x, y and heading.
    pub fn draw(&self, base: &nalgebra::Isometry3<f64>, seed: u64) -> nalgebra::Isometry3<f64> {
        use rand::{RngExt, SeedableRng};
        // A stream of its own, so that the start does not shift the objects' placements.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5354_4152_5421);
        let mut shift = |h: f64| {
            if h > 0.0 {
                rng.random_range(-h..=h)
            } else {
                0.0
            }
        };
        let (dx, dy) = (shift(self.position_jitter_m), shift(self.position_jitter_m));
        let yaw = (self.yaw_deg + shift(self.yaw_jitter_deg)).to_radians();
        let (roll, pitch, _) = base.rotation.euler_angles();
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(
                self.position[0] + dx,
                self.position[1] + dy,
                base.translation.vector.z,
            ),
            nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    }

    fn validate(&self) -> Result<(), String> {
        let ok = self.position.iter().all(|v| v.is_finite())
            && self.yaw_deg.is_finite()
            && (0.0..1.0).contains(&self.position_jitter_m)
            && (0.0..180.0).contains(&self.yaw_jitter_deg);
        if ok {
            Ok(())
        } else {
            Err(
                "[start] needs a finite position and yaw_deg, position_jitter_m within [0, 1) \
                 and yaw_jitter_deg within [0, 180)"
                    .into(),
            )
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    name: String,
    description: String,
    robots: Vec<String>,
    #[serde(default)]
    needs: Vec<Part>,
    duration_s: f64,
    #[serde(default)]
    scene: Scene,
    #[serde(default)]
    start: Option<RobotStart>,
    #[serde(default)]
    script: Option<Script>,
    #[serde(default)]
    demonstration: Option<String>,
    #[serde(default)]
    pipeline: Option<String>,
    success: Vec<Criterion>,
    #[serde(default)]
    diagnostics: Vec<Criterion>,
    #[serde(default)]
    experiment: Option<Experiment>,
    #[serde(default)]
    known_gap: Option<String>,
}

/// A loaded task.
#[derive(Debug, Clone)]
pub struct TaskSpec {
    /// Task name (the file stem).
    pub name: String,
    /// What the task is.
    pub description: String,
    /// Robots that can run it.
    pub robots: Vec<String>,
    /// Parts of the brain it needs beyond the hardware.
    pub needs: Vec<Part>,
    /// The pipeline it runs on (`pipelines/<name>.toml`), when not the robot's: a scripted task
    /// runs on a graph that plays its script.
    pub pipeline: Option<String>,
    /// Default duration (s of simulated time).
    pub duration_s: f64,
    /// The world.
    pub scene: Scene,
    /// Where the robot starts, if not at its robot file's `base_pose`.
    pub start: Option<RobotStart>,
    /// A scripted joint trajectory, if the task has one.
    pub script: Option<Script>,
    /// How success is judged.
    pub success: Vec<Criterion>,
    /// Criteria measured and reported that do not decide success.
    pub diagnostics: Vec<Criterion>,
    /// A demonstration of the task for the procedural memory (a CSV file, resolved against the
    /// task file's directory).
    pub demonstration: Option<PathBuf>,
    /// Where it was loaded from.
    pub path: PathBuf,
    /// CRR's experiment, for a task the experimenter runs.
    pub experiment: Option<Experiment>,
    /// What keeps the task from running to success today, when something does (the task
    /// file's `known_gap`, in words): `robotd tasks` shows it.
    pub known_gap: Option<String>,
}

impl TaskSpec {
    /// Parts the task needs that this build does not have.
    pub fn missing_parts(&self) -> Vec<Part> {
        self.needs
            .iter()
            .copied()
            .filter(|p| !p.is_built())
            .collect()
    }
}

/// Why a task could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// No such task.
    #[error("unknown task '{name}'; {}", if available.is_empty() { format!("{} holds no task (no *.toml): is --data or ROBOTD_DATA right?", dir.display()) } else { format!("available tasks: {}", available.join(", ")) })]
    Unknown {
        name: String,
        dir: PathBuf,
        available: Vec<String>,
    },
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Not valid TOML, or not the task schema.
    #[error("{path}: {message}")]
    Toml { path: PathBuf, message: String },
    /// Valid TOML that makes no sense.
    #[error("{path}: {message}")]
    Invalid { path: PathBuf, message: String },
}

/// A scene to run with no task named (`robotd run --scene FILE`): the table and the objects
/// on it, and where the robot starts. The robot infers the task from what it sees.
#[derive(Debug, Clone)]
pub struct SceneSpec {
    /// What the scene is.
    pub description: String,
    /// The world.
    pub scene: Scene,
    /// Where the robot starts, if not at its robot file's `base_pose`.
    pub start: Option<RobotStart>,
    /// How long the run may take at most (s of simulated time).
    pub duration_s: f64,
    /// Where it was loaded from.
    pub path: PathBuf,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    description: String,
    #[serde(default = "default_scene_duration")]
    duration_s: f64,
    #[serde(default)]
    start: Option<RobotStart>,
    scene: Scene,
}

fn default_scene_duration() -> f64 {
    120.0
}

/// A task's or a scene's `duration_s`: finite, within (0, 3600] s.
fn check_duration(duration_s: f64) -> Result<(), String> {
    if duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0 {
        Ok(())
    } else {
        Err(format!(
            "duration_s = {duration_s} must be within (0, 3600]"
        ))
    }
}

/// Loads a scene file (`[scene]`, and `[start]`, `duration_s` and `description` if given).
pub fn load_scene(path: &Path) -> Result<SceneSpec, TaskError> {
    let text = crate::persist::read_text(path).map_err(|source| TaskError::Io {
        path: path.to_owned(),
        source,
    })?;
    let file: SceneFile = toml::from_str(&text).map_err(|e| TaskError::Toml {
        path: path.to_owned(),
        message: crate::config::describe_toml_error(&text, &e),
    })?;
    let invalid = |message: String| TaskError::Invalid {
        path: path.to_owned(),
        message,
    };
    check_duration(file.duration_s).map_err(&invalid)?;
    file.scene.validate().map_err(&invalid)?;
    if let Some(st) = &file.start {
        st.validate().map_err(&invalid)?;
    }
    if file.scene.objects.is_empty() {
        return Err(invalid(
            "the scene has no [[scene.objects]]: there is nothing to infer a task from".into(),
        ));
    }
    Ok(SceneSpec {
        description: file.description,
        scene: file.scene,
        start: file.start,
        duration_s: file.duration_s,
        path: path.to_owned(),
    })
}

impl TaskSpec {
    /// This task in `scene` instead of its own: its criteria on the scene's objects, each object
    /// they name bound to the scene's object of the same class; the scene's start, if it has
    /// one, and the longer of the two durations. The error names the classes the scene lacks.
    pub fn in_scene(&self, scene: &SceneSpec) -> Result<TaskSpec, String> {
        let class_of = |name: &str| {
            self.scene
                .objects
                .iter()
                .find(|o| o.name == name)
                .map(|o| o.class.clone())
        };
        let missing = std::cell::RefCell::new(Vec::<String>::new());
        let map = |name: &str| -> Option<String> {
            let class = class_of(name)?;
            let found = scene
                .scene
                .objects
                .iter()
                .find(|o| o.class == class)
                .map(|o| o.name.clone());
            if found.is_none() && !missing.borrow().contains(&class) {
                missing.borrow_mut().push(class);
            }
            found
        };
        let bind = |list: &[Criterion]| -> Vec<Option<Criterion>> {
            list.iter().map(|c| c.rebind(&map)).collect()
        };
        let success = bind(&self.success);
        let diagnostics = bind(&self.diagnostics);
        let missing = missing.into_inner();
        if !missing.is_empty() {
            return Err(format!(
                "its objects are not all on the table: no {} in {}",
                missing.join(", no "),
                scene.path.display()
            ));
        }
        Ok(TaskSpec {
            scene: scene.scene.clone(),
            start: scene.start.clone().or_else(|| self.start.clone()),
            duration_s: self.duration_s.max(scene.duration_s),
            success: success.into_iter().flatten().collect(),
            diagnostics: diagnostics.into_iter().flatten().collect(),
            ..self.clone()
        })
    }
}

/// Names of the tasks in `tasks_dir` (every `*.toml`), sorted.
pub fn available_tasks(tasks_dir: &Path) -> Vec<String> {
    crate::paths::toml_stems(tasks_dir)
}

/// Loads task `name` from `tasks_dir/<name>.toml`.
pub fn load_task(tasks_dir: &Path, name: &str) -> Result<TaskSpec, TaskError> {
    let available = available_tasks(tasks_dir);
    if !available.iter().any(|a| a == name) {
        return Err(TaskError::Unknown {
            name: name.to_owned(),
            dir: tasks_dir.to_owned(),
            available,
        });
    }
    let path = tasks_dir.join(format!("{name}.toml"));
    let text = crate::persist::read_text(&path).map_err(|source| TaskError::Io {
        path: path.clone(),
        source,
    })?;
    let task = parse_task(&text, &path)?;
    if task.name != name {
        return Err(TaskError::Invalid {
            path,
            message: format!(
                "the file says name = \"{}\", but a task's name is its file's: write name = \
                 \"{name}\", or rename the file to {}.toml",
                task.name, task.name
            ),
        });
    }
    Ok(task)
}

/// Parses task TOML; `path` is used in messages and as the task's name.
pub fn parse_task(text: &str, path: &Path) -> Result<TaskSpec, TaskError> {
    let file: TaskFile = toml::from_str(text).map_err(|e| TaskError::Toml {
        path: path.to_owned(),
        message: crate::config::describe_toml_error(text, &e),
    })?;
    let invalid = |message: String| TaskError::Invalid {
        path: path.to_owned(),
        message,
    };
    check_duration(file.duration_s).map_err(&invalid)?;
    if file.robots.is_empty() {
        return Err(invalid("robots must name at least one robot".into()));
    }
    file.scene.validate().map_err(&invalid)?;
    if let Some(st) = &file.start {
        st.validate().map_err(&invalid)?;
    }
    if let Some(s) = &file.script {
        s.validate().map_err(&invalid)?;
        if let Some(w) = s.waypoints.iter().find(|w| w.t_s > file.duration_s) {
            return Err(invalid(format!(
                "a script waypoint at t_s = {} comes after the task's end (duration_s = {}): \
                 the robot would never reach it",
                w.t_s, file.duration_s
            )));
        }
    }
    let in_scene = |name: &str| file.scene.objects.iter().any(|o| o.name == name);
    for c in file.success.iter().chain(&file.diagnostics) {
        if let Some(o) = c.objects().into_iter().find(|o| !in_scene(o)) {
            return Err(invalid(format!(
                "a success criterion names object '{o}', which is not in the scene"
            )));
        }
        match c {
            Criterion::ObjectInside { container, .. }
                if file
                    .scene
                    .objects
                    .iter()
                    .any(|o| &o.name == container && o.shape.hollow().is_none()) =>
            {
                return Err(invalid(format!(
                    "object-inside: '{container}' is solid; an object can be inside a \
                     container, a tray or a slotted box"
                )));
            }
            Criterion::SlidDown { object, min_m }
                if !file.scene.objects.iter().any(|o| {
                    &o.name == object
                        && matches!(o.shape, ShapeSpec::Slotted { travel, .. } if min_m.is_finite() && *min_m > 0.0 && *min_m <= travel)
                }) =>
            {
                return Err(invalid(format!(
                    "slid-down: '{object}' must be a slotted scene object, and min_m = {min_m} \
                     within (0, its travel]"
                )));
            }
            Criterion::ParticlesIn { min_fraction, .. } if !(0.0..=1.0).contains(min_fraction) => {
                return Err(invalid(format!(
                    "particles-in min_fraction = {min_fraction} must be within [0, 1]"
                )));
            }
            Criterion::ParticlesIn { container, .. } if file.scene.particles.is_empty() => {
                return Err(invalid(format!(
                    "particles-in '{container}': the scene has no [[scene.particles]]"
                )));
            }
            Criterion::Tracking { max_error_rad, .. }
                if max_error_rad.is_nan() || *max_error_rad <= 0.0 =>
            {
                return Err(invalid("tracking max_error_rad must be positive".into()));
            }
            Criterion::FinalPose { .. } if file.script.is_none() => {
                return Err(invalid("final-pose needs a [script]".into()));
            }
            Criterion::TrialSuccessRate { .. }
            | Criterion::PolicySuccessRate { .. }
            | Criterion::AlternatesAfterThinking { .. }
                if file.experiment.is_none() =>
            {
                let kind = match c {
                    Criterion::TrialSuccessRate { .. } => "trial-success-rate",
                    Criterion::PolicySuccessRate { .. } => "policy-success-rate",
                    _ => "alternates-after-thinking",
                };
                return Err(invalid(format!("{kind} needs an [experiment]")));
            }
            Criterion::PolicySuccessRate {
                min_rate, max_rate, ..
            } if !(0.0..=1.0).contains(min_rate)
                || !(0.0..=1.0).contains(max_rate)
                || min_rate > max_rate =>
            {
                return Err(invalid(format!(
                    "policy-success-rate: min_rate = {min_rate} and max_rate = {max_rate} must \
                     be within [0, 1], min_rate at most max_rate"
                )));
            }
            Criterion::PolicySuccessRate { policy, .. }
                if file.experiment.as_ref().is_some_and(|e| {
                    e.sessions
                        .as_ref()
                        .map_or(*policy != SessionPolicy::Learned, |s| {
                            !s.policies.contains(policy)
                        })
                }) =>
            {
                return Err(invalid(format!(
                    "policy-success-rate: no session of the experiment decides with the \
                     '{}' policy",
                    policy.name()
                )));
            }
            Criterion::AlternatesAfterThinking {
                min_rate,
                after_trials,
            } if !(0.0..=1.0).contains(min_rate)
                || file
                    .experiment
                    .as_ref()
                    .is_some_and(|e| *after_trials >= e.trials) =>
            {
                return Err(invalid(format!(
                    "alternates-after-thinking: min_rate = {min_rate} must be within [0, 1] \
                     and after_trials = {after_trials} fewer than the experiment's trials"
                )));
            }
            Criterion::TrialSuccessRate {
                min_rate,
                after_trials,
            } if !(0.0..=1.0).contains(min_rate)
                || file
                    .experiment
                    .as_ref()
                    .is_some_and(|e| *after_trials >= e.trials) =>
            {
                return Err(invalid(format!(
                    "trial-success-rate: min_rate = {min_rate} must be within [0, 1] and \
                     after_trials = {after_trials} fewer than the experiment's trials"
                )));
            }
            _ => {}
        }
    }
    if let Some(e) = &file.experiment {
        e.validate(&file.scene)
            .map_err(|m| invalid(format!("[experiment] {m}")))?;
    }
    Ok(TaskSpec {
        name: file.name,
        description: file.description,
        robots: file.robots,
        needs: file.needs,
        pipeline: file.pipeline,
        duration_s: file.duration_s,
        scene: file.scene,
        start: file.start,
        script: file.script,
        success: file.success,
        diagnostics: file.diagnostics,
        demonstration: file
            .demonstration
            .map(|d| path.parent().unwrap_or(Path::new(".")).join(d)),
        path: path.to_owned(),
        experiment: file.experiment,
        known_gap: file.known_gap,
    })
}

impl Experiment {
    fn validate(&self, scene: &Scene) -> Result<(), String> {
        let object = |name: &str| scene.objects.iter().find(|o| o.name == name);
        if !(1..=10_000).contains(&self.trials) {
            return Err(format!("trials = {}: 1 to 10000", self.trials));
        }
        let orders = crate::decision::experiment::CUE_ORDERS;
        if !orders.contains(&self.cues.as_str()) {
            return Err(format!(
                "cues = '{}': one of {}",
                self.cues,
                orders.join(", ")
            ));
        }
        if let Some(s) = &self.sessions {
            if s.cases.is_empty() || s.policies.is_empty() {
                return Err("sessions: at least one case and one policy".into());
            }
            if let Some(c) = s.cases.iter().find(|c| !orders.contains(&c.as_str())) {
                return Err(format!(
                    "sessions: case '{c}' is not a cue order; one of {}",
                    orders.join(", ")
                ));
            }
        }
        if object(&self.object).is_none() {
            return Err(format!("object '{}' is not in the scene", self.object));
        }
        if self.release.is_some() {
            return Err(
                "release: the release locations are no longer typed in; the robot's \
                        eye finds each container by its colour: give container_colors (one HSV \
                        range per container), look_from and release_height (see \
                        tasks/crr-reach.toml)"
                    .into(),
            );
        }
        if self.containers.is_empty() || self.containers.len() != self.container_colors.len() {
            return Err(format!(
                "{} containers and {} container_colors: as many of each, at least one",
                self.containers.len(),
                self.container_colors.len()
            ));
        }
        for (i, c) in self.container_colors.iter().enumerate() {
            if c.lower[0] > 180 || c.upper[0] > 180 {
                return Err(format!(
                    "container_colors[{i}]: a hue is at most 180 (OpenCV's scale), got {c}"
                ));
            }
            if c.lower[1] > c.upper[1] || c.lower[2] > c.upper[2] {
                return Err(format!(
                    "container_colors[{i}]: {c}: each lower saturation and value at most the upper"
                ));
            }
        }
        if !(self.release_height.is_finite() && self.release_height > 0.0) {
            return Err(format!(
                "release_height = {}: a height above the floor (m)",
                self.release_height
            ));
        }
        for c in &self.containers {
            match object(c).map(|o| &o.shape) {
                Some(ShapeSpec::Container { .. }) => {}
                Some(_) => return Err(format!("'{c}' is not of shape \"container\"")),
                None => return Err(format!("container '{c}' is not in the scene")),
            }
        }
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite() && x.abs() <= 100.0);
        if !self
            .drift_m_s
            .iter()
            .all(|v| v.is_finite() && v.abs() <= 0.2)
        {
            return Err("drift_m_s: each within 0.2 m/s".into());
        }
        if !(finite(&self.present_min) && finite(&self.present_max))
            || (0..3).any(|i| self.present_min[i] > self.present_max[i])
        {
            return Err("present_min and present_max: finite, min <= max on each axis".into());
        }
        if self.present_min[2] <= 0.0 {
            return Err("present_min's z must be positive: in front of the camera".into());
        }
        if !finite(&self.look_from)
            || !self
                .sleep
                .values()
                .chain(self.ready.values())
                .all(|v| v.is_finite())
        {
            return Err("look_from, ready and sleep must be finite numbers".into());
        }
        let skills = [
            "initialize",
            "localize",
            "reach",
            "sleep",
            "grasp",
            "recall",
            "release",
            "restart",
        ];
        for s in self.ends_after.iter().chain(&self.given) {
            if !skills.contains(&s.as_str()) {
                return Err(format!(
                    "'{s}' is not a skill; the skills are {}",
                    skills.join(", ")
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name = "t"
description = "test"
robots = ["tx40"]
duration_s = 1.0
[[success]]
kind = "no-faults"
"#;

    #[test]
    fn minimal_task_parses() {
        let t = parse_task(MINIMAL, Path::new("t.toml")).unwrap();
        assert_eq!(t.success, vec![Criterion::NoFaults]);
        assert!(t.missing_parts().is_empty());
    }

    #[test]
    fn a_criterion_naming_an_object_not_in_the_scene_is_refused_and_rebinding_renames_all() {
        let on = Criterion::ObjectOn {
            object: "bread".into(),
            support: "dish".into(),
            max_gap_m: 0.015,
            max_tilt_deg: 30.0,
        };
        assert_eq!(on.objects(), ["bread", "dish"]);
        let renamed = on.rebind(&|n| Some(format!("{n}_2"))).unwrap();
        assert_eq!(renamed.objects(), ["bread_2", "dish_2"]);
        assert!(
            on.rebind(&|n| (n == "bread").then(|| n.to_string()))
                .is_none()
        );
        let bad = MINIMAL.replace(
            "kind = \"no-faults\"",
            "kind = \"object-on\"\nobject = \"bread\"\nsupport = \"dish\"",
        );
        let msg = parse_task(&bad, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("names object 'bread', which is not in the scene"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_key_is_reported_with_its_line() {
        let bad = MINIMAL.replace("duration_s", "duraton_s");
        let msg = parse_task(&bad, Path::new("t.toml"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("line 5") && msg.contains("duraton_s"), "{msg}");
    }

    #[test]
    fn missing_parts_are_listed() {
        let t = parse_task(
            &MINIMAL.replace(
                "duration_s",
                "needs = [\"perception\", \"motion\"]\nduration_s",
            ),
            Path::new("t.toml"),
        )
        .unwrap();
        assert!(t.missing_parts().is_empty());
        let t = parse_task(
            &MINIMAL.replace(
                "duration_s",
                "needs = [\"perception\", \"ioa-pipeline\"]\nduration_s",
            ),
            Path::new("t.toml"),
        )
        .unwrap();
        // Every part is built: the pour's loop too.
        assert!(t.missing_parts().is_empty());
        assert!(Part::IoaPipeline.is_built());
    }
}
