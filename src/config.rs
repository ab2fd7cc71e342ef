//! Every tunable of robotd, as one serde struct tree, loaded in layers: `config/default.toml`
//! (compiled in, so robotd always has a complete configuration), then `--config FILE`, then each
//! `--set key=value`. Unknown keys, wrong types and values out of range are errors that name the
//! layer, the key, the value and what is allowed.

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::robot::Fidelity;

/// The built-in defaults: the text of `config/default.toml`.
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

/// Which simulation fidelity to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FidelityChoice {
    /// The robot's own default (`default_fidelity` in `robots/<name>.toml`).
    RobotDefault,
    /// The actuator model; see [`Fidelity::Actuator`].
    Actuator,
    /// Full multibody dynamics; see [`Fidelity::FullDynamics`].
    FullDynamics,
}

impl FidelityChoice {
    /// The fidelity to use for a robot whose default is `robot_default`.
    pub fn resolve(self, robot_default: Fidelity) -> Fidelity {
        match self {
            FidelityChoice::RobotDefault => robot_default,
            FidelityChoice::Actuator => Fidelity::Actuator,
            FidelityChoice::FullDynamics => Fidelity::FullDynamics,
        }
    }
}

/// `[sim]`: the simulated body.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    /// Joint simulation fidelity.
    pub fidelity: FidelityChoice,
    /// Step of the rapier contact world at actuator fidelity (us; a multiple of the DSP period,
    /// 500 to 2000). At full dynamics rapier steps at the DSP period.
    pub physics_step_us: u64,
    /// rapier solver iterations (substeps) per step of the contact world at actuator fidelity.
    pub solver_iterations: usize,
    /// The same at full dynamics, where rapier steps at the DSP period (0.5 ms).
    pub full_dynamics_solver_iterations: usize,
    /// How far apart two shapes may be and still get a predicted contact from rapier (m):
    /// rapier's `normalized_prediction_distance` at a length unit of 1 m.
    pub contact_prediction_m: f64,
    /// Gravitational acceleration (m/s^2).
    pub gravity: f64,
    /// Whether the actuator model feeds the links' inertial coupling (off-diagonal inverse
    /// dynamics terms from the previous step's accelerations) into each joint's load torque.
    pub inertial_coupling: bool,
}

/// `[schedule]`: the periods of the multi-rate schedule (DESIGN.md, "Time").
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleConfig {
    /// The DSP motor loop and the schedule's tick (us).
    pub dsp_period_us: u64,
    /// Mybot-KSR's CAN bus cycle (us).
    pub can_cycle_us: u64,
    /// The TX-40 joint controller period (us).
    pub controller_period_us: u64,
    /// The visual servo loop (us).
    pub servo_period_us: u64,
    /// Camera frames (us).
    pub camera_period_us: u64,
}

/// `[can]`: the CAN bus.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CanConfig {
    /// Bit rate (bit/s).
    pub bitrate: u32,
    /// A node whose state frames are missing for this many consecutive cycles is declared dead,
    /// and the master commands a safe hold.
    pub deadline_cycles: u32,
}

/// `[faults]`: fault injection on the CAN bus.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FaultConfig {
    /// Probability that a frame is lost on the bus.
    pub drop_rate: f64,
    /// Extra latency added to every frame's delivery (us).
    pub delay_us: u64,
    /// Nodes that stop answering (and stop accepting commands) at `dead_after_s`.
    pub dead_nodes: Vec<u8>,
    /// When the dead nodes die (s of simulated time).
    pub dead_after_s: f64,
}

/// `[run]`: what a run records.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Period of the joint-state samples in the event log (ms).
    pub state_sample_ms: u64,
    /// Period of the progress lines on stderr (s of simulated time).
    pub progress_every_s: f64,
    /// The robot's camera is read binned, `camera_binning` x `camera_binning` pixels per
    /// sample (1: the camera's full resolution).
    pub camera_binning: u32,
}

/// `[realtime]`: pacing with `--realtime`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// How long before each tick the pacer stops sleeping and spins (us).
    pub spin_us: u64,
    /// SCHED_FIFO priority of the run loop (1 to 99), 0 for the normal scheduler.
    pub fifo_priority: i32,
}

/// `[network]`: brain and body in two processes (`robotd body`, `robotd run --body`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    /// Link cycles of wall time (10 ms on Mybot-KSR's CAN bus, 4 ms on the TX-40's controller)
    /// a side may stay silent before the other counts it gone: the body then holds the robot
    /// on its own, the brain ends the run. Each side says it is alive every cycle.
    pub silence_cycles: u32,
    /// How long the brain waits to reach the body and be welcomed (s).
    pub connect_timeout_s: f64,
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub sim: SimConfig,
    pub schedule: ScheduleConfig,
    pub can: CanConfig,
    pub faults: FaultConfig,
    pub run: RunConfig,
    pub realtime: RealtimeConfig,
    /// Brain and body over the network.
    pub network: NetworkConfig,
    /// iOA's behaviour selection: degrees of consideration, partial evaluations, procedures.
    pub reasoning: crate::reasoning::DocMotConfig,
    /// iOA's gaze state machine and head control.
    pub attention: crate::reasoning::AttentionConfig,
    /// iOA's procedural memory.
    pub memory: MemoryConfig,
    /// CRR's decision layer.
    pub decision: crate::decision::DecisionConfig,
    /// Arm motion planning.
    pub motion: MotionConfig,
    /// Perception.
    pub perception: PerceptionConfig,
    /// CRR's visual servo on the TX-40.
    pub visuomotor: VisuomotorConfig,
    /// How CRR's cognitive module carries out its skills on the TX-40.
    pub crr: CrrConfig,
}

/// `[crr]`: the times, speeds and distances of CRR's skills on the body (the paper names the
/// skills, section 2.5.4, but not how they move the arm: these are the choices made here).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CrrConfig {
    /// How long the feature error must stay within `visuomotor.tolerance_px` for a reach to be
    /// done (s).
    pub settle_s: f64,
    /// The pre-grasp pose's distance behind the object along the tool's axis (m).
    pub approach_m: f64,
    /// Time allowed to reach (s), to find the object (s), for the jaws to hold it (s).
    pub reach_timeout_s: f64,
    pub localize_timeout_s: f64,
    pub grip_timeout_s: f64,
    /// The arm's speed in its joint motions (rad/s of the joint that moves most), and the
    /// shortest motion (s).
    pub joint_speed: f64,
    pub min_move_s: f64,
    /// How long the module waits for the experimenter's word after a decided act (s), and for
    /// the cue in a listening state (s).
    pub feedback_s: f64,
    pub cue_s: f64,
    /// The eye's height above the floor when it centres over a container it saw (m), how near
    /// the image's centre the container's centroid must come (normalised image coordinates),
    /// and the most centring looks per container.
    pub centre_height_m: f64,
    pub centred_within: f64,
    pub centre_looks: u32,
}

/// The sections the simulated body reads, and no others: `[sim]`, `[schedule]`, `[can]` and
/// `[faults]`. The simulator is built from these, so it cannot depend on a brain's tunables.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyConfig {
    /// `[sim]`.
    pub sim: SimConfig,
    /// `[schedule]`.
    pub schedule: ScheduleConfig,
    /// `[can]`.
    pub can: CanConfig,
    /// `[faults]`.
    pub faults: FaultConfig,
}

impl From<&Config> for BodyConfig {
    fn from(c: &Config) -> Self {
        Self {
            sim: c.sim.clone(),
            schedule: c.schedule.clone(),
            can: c.can.clone(),
            faults: c.faults.clone(),
        }
    }
}

impl Config {
    /// The sections the simulated body reads.
    pub fn body(&self) -> BodyConfig {
        self.into()
    }
}

/// `[visuomotor]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct VisuomotorConfig {
    /// The reaching servo's gain lambda (eq. 2.4).
    pub lambda: f64,
    /// Joint-limit activation margin rho, eqs. (2.13)-(2.14), in (0, 0.5].
    pub rho: f64,
    /// Amplitude beta of the joint-limit task, eq. (2.15).
    pub beta: f64,
    /// The eye-in-hand camera is read binned: binning x binning pixels per sample.
    pub binning: u32,
    /// A reach is done when the features' RMS error is at most this (full-resolution px).
    pub tolerance_px: f64,
    /// Feed the moving target's estimated motion forward (eq. 2.5's de/dt term) in the run's
    /// visuomotor module.
    #[serde(default = "default_true")]
    pub moving_target: bool,
    /// The weight of the previous estimate of de/dt in its first-order filter, [0, 0.99].
    #[serde(default = "default_target_smoothing")]
    pub target_smoothing: f64,
}

fn default_true() -> bool {
    true
}

fn default_target_smoothing() -> f64 {
    0.8
}

/// `[perception]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    /// CRR's colour features.
    pub color: crate::perception::color::ColorConfig,
    /// iOA's object-recognition CNN.
    pub cnn: crate::perception::cnn::CnnConfig,
    /// CRR's spoken cues.
    pub speech: crate::perception::speech::SpeechConfig,
    /// iOA's object tracking across frames.
    #[serde(default)]
    pub tracking: crate::perception::tracking::TrackerSettings,
    /// The robot's own body filtered out of its depth images.
    #[serde(default)]
    pub self_filter: crate::perception::self_filter::SelfFilterSettings,
}

/// `[motion]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    /// The RRT* planner.
    pub rrt_star: crate::motion::planning::rrt_star::RrtStarSettings,
    /// The approach behaviour: where to stand, and the gait that walks there.
    pub approach: ApproachConfig,
    /// The grasp behaviour.
    pub grasp: GraspConfig,
    /// The move and put-down behaviours: carrying a held object upright.
    pub carry: CarryConfig,
    /// The tilt and pour behaviours: the learned pour.
    pub pour: PourConfig,
    /// The push-down behaviour: the closed hand pressing down on an object's top.
    #[serde(default)]
    pub push: PushConfig,
}

/// `[motion.push]`: push down (the toast's lever, section 2.2's behaviours): the closed hand,
/// held as for a grasp, comes down over the object's top and presses it down.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PushConfig {
    /// How far the hand presses the object down (m).
    pub depth_m: f64,
    /// How far above the object's top the hand comes over it before it goes down (m).
    pub above_m: f64,
    /// How fast the hand moves (m/s).
    pub speed: f64,
}

impl Default for PushConfig {
    fn default() -> Self {
        Self {
            depth_m: 0.05,
            above_m: 0.06,
            speed: 0.1,
        }
    }
}

impl PushConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        let within = |v: f64, lo: f64, hi: f64| v.is_finite() && v > lo && v <= hi;
        if !(within(self.depth_m, 0.0, 0.3)
            && within(self.above_m, 0.0, 0.5)
            && within(self.speed, 0.0, 1.0))
        {
            return Err(format!(
                "depth_m = {}, above_m = {} and speed = {}: each must be positive, at most 0.3 m, 0.5 m and 1 m/s",
                self.depth_m, self.above_m, self.speed
            ));
        }
        Ok(())
    }
}

/// `[motion.carry]`: moving a held object upright (iOA Table 2's move, and the put down).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CarryConfig {
    /// How fast the held object's top moves along the path (m/s).
    pub speed: f64,
    /// How far the path rises above its start before it goes across, at that height or the
    /// goal's, whichever is higher (m).
    pub lift: f64,
    /// How far above the aimed object's top (as seen) the move brings the held object's bottom
    /// (m).
    pub clearance_m: f64,
    /// How far above where it was taken the put down sets the object's top (m): it settles the
    /// rest of the way when the hand opens.
    pub set_down_m: f64,
    /// How long the hand may take to let go when it opens (s).
    pub release_timeout_s: f64,
    /// How far the open hand draws back from the object it set down, and how long it takes (m, s).
    pub withdraw_m: f64,
    pub withdraw_s: f64,
}

/// `[motion.pour]`: the learned pour (iOA section 2.3.3).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PourConfig {
    /// The held object's tilt the pour procedure aims at (Table 1's s4 is measured from it), deg.
    pub tilt_deg: f64,
    /// Time each morphed phase is given beyond its learned length, to converge (s).
    pub settle_s: f64,
    /// How fast the pour is played, as a fraction of the demonstrations' pace (DMP temporal
    /// scaling: the same path, in 1/pace the time).
    pub pace: f64,
    /// How far beyond the mouth, the way the bottle tips, what it pours lands (m): the pour
    /// holds the mouth this far short of the bowl's centre, so that the stream, not the mouth,
    /// is aimed. `robotd demo run --skill pour` measures it on the demonstrations' pour.
    pub lead_m: f64,
}

/// `[motion.grasp]`: the grasp behaviour (iOA section 3.2, Fig. 4).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GraspConfig {
    /// How far back from the object the pre-grasp holds the open hand (m).
    pub standoff: f64,
    /// How far above the grasp the pre-grasp is (m).
    pub lift: f64,
    /// Where along the object's seen height the hand takes it (0 the table, 1 its top).
    pub height_fraction: f64,
    /// RRT* iterations to the pre-grasp before the arm starts (a count, not a time: a lockstep
    /// run stays reproducible).
    pub iterations: u64,
    /// RRT* iterations each link cycle while the arm moves, improving the path ahead of it
    /// (Fig. 4's anytime execution).
    pub iterations_per_cycle: u64,
    /// Fraction of the joints' speed limits the arm moves at.
    pub speed_scale: f64,
    /// How long the hand takes to move in from the pre-grasp (s).
    pub move_in_s: f64,
    /// How long the fingers may take to close before the grasp is judged failed (s).
    pub close_timeout_s: f64,
    /// The arm counts as arrived when every joint is this close to its goal (rad).
    pub arrived_rad: f64,
}

/// `[motion.approach]`: the approach behaviour (iOA section 3.2).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ApproachConfig {
    /// Where the target should be from the stance: ahead of the robot and to the side of the
    /// arm that grasps (m).
    pub reach: [f64; 2],
    /// Longest step (m).
    pub step_length: f64,
    /// Step period (s).
    pub period: f64,
    /// The most one step turns (rad).
    pub max_turn: f64,
    /// How far ahead of the stance the table must stay, within `body_half_width` to either
    /// side: the arms at the home posture reach this far (m).
    pub table_clearance: f64,
    /// Half the robot's width with its arms (m).
    pub body_half_width: f64,
    /// The grasping arm's posture while walking (joint name to rad), so that the hand comes to
    /// the table above its top: Mybot-KSR's hands at the home posture are below it.
    pub carry: std::collections::BTreeMap<String, f64>,
}

impl ApproachConfig {
    /// The gait that walks there.
    pub fn gait(&self) -> crate::motion::walking::Gait {
        crate::motion::walking::Gait {
            step_length: self.step_length,
            period: self.period,
            max_turn: self.max_turn,
            ..Default::default()
        }
    }
}

/// `[memory]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MemoryConfig {
    /// The F1 -> F2 -> F3 fusion ARTs.
    pub procedural: crate::memory::ProceduralConfig,
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A file is not valid TOML.
    #[error("{source_name}: {message}")]
    Syntax {
        source_name: String,
        message: String,
    },
    /// A `--set` argument is not `key=value`.
    #[error("--set {arg}: {why}")]
    BadSet { arg: String, why: String },
    /// A key is unknown or has the wrong type.
    #[error("{source_name}: key '{key}': {message}")]
    Schema {
        source_name: String,
        key: String,
        message: String,
    },
    /// A section is inconsistent.
    #[error("{source_name}: [{section}] {message}")]
    Invalid {
        source_name: String,
        section: String,
        message: String,
    },
    /// A value is out of its range.
    #[error("{source_name}: key '{key}' = {value}: {allowed}")]
    OutOfRange {
        source_name: String,
        key: String,
        value: String,
        allowed: String,
    },
}

/// Formats a TOML parse error as "line L, column C: message (in `the line`)".
pub fn describe_toml_error(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let start = span.start.min(text.len());
            let before = &text[..start];
            let line = before.matches('\n').count() + 1;
            let line_start = before.rfind('\n').map_or(0, |p| p + 1);
            let col = start - line_start + 1;
            let source_line = text[line_start..].lines().next().unwrap_or("").trim();
            format!(
                "line {line}, column {col}: {} (in `{source_line}`)",
                e.message().trim()
            )
        }
        None => e.message().trim().to_string(),
    }
}

/// Builds a configuration from layers and remembers which layer set each key.
#[derive(Debug, Clone)]
pub struct ConfigLoader {
    merged: toml::Table,
    /// The layers' names, in the order they were added.
    layers: Vec<String>,
    /// Which layer (an index into `layers`) last set each key.
    origin: BTreeMap<String, usize>,
}

impl Default for ConfigLoader {
    fn default() -> Self {
        Self::new()
    }
}

impl ConfigLoader {
    /// A loader holding the built-in defaults.
    pub fn new() -> Self {
        let mut l = Self {
            merged: toml::Table::new(),
            layers: Vec::new(),
            origin: BTreeMap::new(),
        };
        l.add_toml(DEFAULT_TOML, "config/default.toml (built in)")
            .expect("the built-in default config parses");
        l
    }

    /// Adds the TOML text of a layer named `source_name`.
    pub fn add_toml(&mut self, text: &str, source_name: &str) -> Result<(), ConfigError> {
        let table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| ConfigError::Syntax {
                    source_name: source_name.to_owned(),
                    message: describe_toml_error(text, &e),
                })?;
        self.layers.push(source_name.to_owned());
        let layer = self.layers.len() - 1;
        merge(&mut self.merged, table, "", layer, &mut self.origin);
        Ok(())
    }

    /// Adds a config file.
    pub fn add_file(&mut self, path: &Path) -> Result<(), ConfigError> {
        let text = crate::persist::read_text(path).map_err(|source| ConfigError::Io {
            path: path.display().to_string(),
            source,
        })?;
        self.add_toml(&text, &path.display().to_string())
    }

    /// Adds one `key=value` override; the value is read as TOML (`0.5`, `true`, `"text"`,
    /// `[1, 2]`), or taken as a string when it does not parse.
    pub fn add_set(&mut self, arg: &str) -> Result<(), ConfigError> {
        let (key, value) = arg.split_once('=').ok_or_else(|| ConfigError::BadSet {
            arg: arg.to_owned(),
            why: "expected key=value, for example --set can.deadline_cycles=5".into(),
        })?;
        let key = key.trim();
        if key.is_empty() || key.split('.').any(str::is_empty) {
            return Err(ConfigError::BadSet {
                arg: arg.to_owned(),
                why: "the key must be a dotted path such as sim.physics_step_us".into(),
            });
        }
        let value = value.trim();
        let parsed = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_owned()));
        // Build the nested table for the dotted key and merge it as its own layer.
        let mut layer = toml::Table::new();
        let parts: Vec<&str> = key.split('.').collect();
        let mut cursor = &mut layer;
        for p in &parts[..parts.len() - 1] {
            cursor = cursor
                .entry(p.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("just inserted a table");
        }
        cursor.insert(parts[parts.len() - 1].to_string(), parsed);
        self.layers.push(format!("--set {arg}"));
        let index = self.layers.len() - 1;
        merge(&mut self.merged, layer, "", index, &mut self.origin);
        Ok(())
    }

    /// The layer that last set `key`, a table above it or a key below it: for a section's
    /// check (`reasoning`), the last layer that set any of its keys; for a check of two keys
    /// together (`a.b/c`), their table's.
    fn source_of(&self, key: &str) -> String {
        // An element of an array (`faults.dead_nodes[0]`) was set with its array.
        let mut plain = String::with_capacity(key.len());
        let mut depth = 0usize;
        for c in key.chars() {
            match c {
                '[' => depth += 1,
                ']' => depth = depth.saturating_sub(1),
                c if depth == 0 => plain.push(c),
                _ => {}
            }
        }
        let key = plain.as_str();
        let key = match key.split_once('/') {
            Some((first, _)) => first.rsplit_once('.').map_or(first, |(table, _)| table),
            None => key,
        };
        let related = |o: &str| {
            o == key
                || key.strip_prefix(o).is_some_and(|r| r.starts_with('.'))
                || o.strip_prefix(key).is_some_and(|r| r.starts_with('.'))
        };
        self.origin
            .iter()
            .filter(|(o, _)| related(o))
            .map(|(_, &layer)| layer)
            .max()
            .map_or_else(|| "configuration".into(), |l| self.layers[l].clone())
    }

    /// Deserialises and validates the merged layers.
    pub fn build(&self) -> Result<Config, ConfigError> {
        let value = toml::Value::Table(self.merged.clone());
        let config: Config = serde_path_to_error::deserialize(value).map_err(|e| {
            let key = e.path().to_string();
            let inner = e.into_inner();
            let message = inner.message().trim().to_string();
            // For an unknown field serde's path stops at the parent table: name the key itself.
            let key = match message
                .strip_prefix("unknown field `")
                .and_then(|m| m.split('`').next())
            {
                Some(field) if key == "." || key.is_empty() => field.to_owned(),
                Some(field) if !key.ends_with(field) => format!("{key}.{field}"),
                _ => key,
            };
            ConfigError::Schema {
                source_name: self.source_of(&key),
                key,
                message,
            }
        })?;
        config.check(&|key| self.source_of(key))?;
        Ok(config)
    }
}

impl Config {
    /// Checks a configuration that was not built from layers (a recording's), as a config file
    /// named `source_name` would be: every range, every section.
    pub fn checked(self, source_name: &str) -> Result<Self, ConfigError> {
        self.check(&|_| source_name.to_owned())?;
        Ok(self)
    }

    /// Checks every range and every section; `source_of` names the layer that set a key.
    fn check(&self, source_of: &dyn Fn(&str) -> String) -> Result<(), ConfigError> {
        let config = self;
        config
            .validate()
            .map_err(|(key, value, allowed)| ConfigError::OutOfRange {
                source_name: source_of(key),
                key: key.to_owned(),
                value,
                allowed,
            })?;
        for (section, check) in [
            ("reasoning", config.reasoning.validate()),
            ("attention", config.attention.validate()),
            ("perception.tracking", config.perception.tracking.validate()),
            (
                "perception.self_filter",
                config.perception.self_filter.validate(),
            ),
            ("motion.push", config.motion.push.validate()),
            ("decision", config.decision.validate()),
            (
                "memory.procedural",
                crate::memory::ProceduralMemory::new(&config.memory.procedural)
                    .map(|_| ())
                    .map_err(|e| e.to_string()),
            ),
        ] {
            check.map_err(|message| ConfigError::Invalid {
                source_name: source_of(section),
                section: section.to_owned(),
                message,
            })?;
        }
        Ok(())
    }
}

fn merge(
    into: &mut toml::Table,
    from: toml::Table,
    prefix: &str,
    source: usize,
    origin: &mut BTreeMap<String, usize>,
) {
    for (k, v) in from {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(dst)), toml::Value::Table(src)) => {
                merge(dst, src, &path, source, origin);
            }
            (_, v) => {
                origin.insert(path, source);
                into.insert(k, v);
            }
        }
    }
}

impl Config {
    /// The built-in defaults.
    pub fn builtin() -> Self {
        ConfigLoader::new()
            .build()
            .expect("the built-in defaults are valid")
    }

    /// Loads defaults, then `file`, then the `sets`.
    pub fn load(file: Option<&Path>, sets: &[String]) -> Result<Self, ConfigError> {
        let mut loader = ConfigLoader::new();
        if let Some(f) = file {
            loader.add_file(f)?;
        }
        for s in sets {
            loader.add_set(s)?;
        }
        loader.build()
    }

    /// Checks every range; on failure returns (key, value, what is allowed).
    fn validate(&self) -> Result<(), (&'static str, String, String)> {
        fn check(
            ok: bool,
            key: &'static str,
            value: impl std::fmt::Display,
            allowed: &str,
        ) -> Result<(), (&'static str, String, String)> {
            if ok {
                Ok(())
            } else {
                Err((key, value.to_string(), allowed.to_owned()))
            }
        }
        let pc = &self.perception.color;
        check(
            pc.spread.is_finite() && pc.spread > 0.0 && pc.spread < 2.0,
            "perception.color.spread",
            pc.spread,
            "allowed: (0, 2)",
        )?;
        check(
            pc.lower[0] <= 180 && pc.upper[0] <= 180,
            "perception.color.lower/upper",
            format!("{:?}/{:?}", pc.lower, pc.upper),
            "allowed: hue 0 to 180 (OpenCV's scale)",
        )?;
        let v = &self.visuomotor;
        check(
            v.lambda.is_finite() && v.lambda > 0.0,
            "visuomotor.lambda",
            v.lambda,
            "allowed: > 0",
        )?;
        check(
            v.rho > 0.0 && v.rho <= 0.5,
            "visuomotor.rho",
            v.rho,
            "allowed: (0, 0.5]",
        )?;
        check(
            v.beta.is_finite() && v.beta > 0.0,
            "visuomotor.beta",
            v.beta,
            "allowed: > 0",
        )?;
        check(
            v.tolerance_px.is_finite() && v.tolerance_px > 0.0,
            "visuomotor.tolerance_px",
            v.tolerance_px,
            "allowed: > 0 px",
        )?;
        check(
            (0.0..=0.99).contains(&v.target_smoothing),
            "visuomotor.target_smoothing",
            v.target_smoothing,
            "allowed: 0 to 0.99",
        )?;
        check(
            (1..=16).contains(&v.binning),
            "visuomotor.binning",
            v.binning,
            "allowed: 1 to 16",
        )?;
        let c = &self.crr;
        for (key, v, lo, hi) in [
            ("crr.settle_s", c.settle_s, 0.0, 10.0),
            ("crr.approach_m", c.approach_m, 0.0, 0.3),
            ("crr.reach_timeout_s", c.reach_timeout_s, 0.1, 120.0),
            ("crr.localize_timeout_s", c.localize_timeout_s, 0.1, 120.0),
            ("crr.grip_timeout_s", c.grip_timeout_s, 0.1, 60.0),
            ("crr.joint_speed", c.joint_speed, 0.01, 5.0),
            ("crr.min_move_s", c.min_move_s, 0.05, 30.0),
            ("crr.feedback_s", c.feedback_s, 0.1, 60.0),
            ("crr.cue_s", c.cue_s, 0.1, 60.0),
            ("crr.centre_height_m", c.centre_height_m, 0.15, 2.0),
            ("crr.centred_within", c.centred_within, 0.001, 0.3),
            ("crr.centre_looks", f64::from(c.centre_looks), 1.0, 20.0),
        ] {
            check(
                (lo..=hi).contains(&v),
                key,
                v,
                &format!("allowed: {lo} to {hi}"),
            )?;
        }
        let a = &self.motion.approach;
        check(
            (0.1..=0.6).contains(&a.reach[0]) && (0.0..=0.4).contains(&a.reach[1]),
            "motion.approach.reach",
            format!("{:?}", a.reach),
            "allowed: ahead 0.1 to 0.6 m, to the side 0 to 0.4 m",
        )?;
        check(
            a.step_length > 0.0 && a.step_length <= 0.4,
            "motion.approach.step_length",
            a.step_length,
            "allowed: (0, 0.4] m",
        )?;
        check(
            (0.4..=2.0).contains(&a.period),
            "motion.approach.period",
            a.period,
            "allowed: 0.4 to 2 s",
        )?;
        check(
            (0.0..=1.0).contains(&a.table_clearance) && (0.1..=1.0).contains(&a.body_half_width),
            "motion.approach.table_clearance/body_half_width",
            format!("{}/{}", a.table_clearance, a.body_half_width),
            "allowed: clearance 0 to 1 m, half width 0.1 to 1 m",
        )?;
        check(
            a.max_turn > 0.0 && a.max_turn <= 0.6,
            "motion.approach.max_turn",
            a.max_turn,
            "allowed: (0, 0.6] rad",
        )?;
        let g = &self.motion.grasp;
        check(
            (0.02..=0.3).contains(&g.standoff) && (0.0..=0.2).contains(&g.lift),
            "motion.grasp.standoff/lift",
            format!("{}/{}", g.standoff, g.lift),
            "allowed: standoff 0.02 to 0.3 m, lift 0 to 0.2 m",
        )?;
        check(
            (0.2..=0.9).contains(&g.height_fraction),
            "motion.grasp.height_fraction",
            g.height_fraction,
            "allowed: 0.2 to 0.9",
        )?;
        check(
            (100..=1_000_000).contains(&g.iterations),
            "motion.grasp.iterations",
            g.iterations,
            "allowed: 100 to 1000000",
        )?;
        check(
            g.iterations_per_cycle <= 10_000,
            "motion.grasp.iterations_per_cycle",
            g.iterations_per_cycle,
            "allowed: 0 to 10000",
        )?;
        check(
            g.speed_scale > 0.0 && g.speed_scale <= 1.0,
            "motion.grasp.speed_scale",
            g.speed_scale,
            "allowed: (0, 1]",
        )?;
        check(
            (0.1..=10.0).contains(&g.move_in_s) && (0.1..=10.0).contains(&g.close_timeout_s),
            "motion.grasp.move_in_s/close_timeout_s",
            format!("{}/{}", g.move_in_s, g.close_timeout_s),
            "allowed: 0.1 to 10 s",
        )?;
        check(
            g.arrived_rad > 0.0 && g.arrived_rad <= 0.5,
            "motion.grasp.arrived_rad",
            g.arrived_rad,
            "allowed: (0, 0.5] rad",
        )?;
        let c = &self.motion.carry;
        check(
            c.speed > 0.0 && c.speed <= 1.0,
            "motion.carry.speed",
            c.speed,
            "allowed: (0, 1] m/s",
        )?;
        check(
            (0.0..=0.3).contains(&c.lift)
                && (0.0..=0.6).contains(&c.clearance_m)
                && (0.0..=0.05).contains(&c.set_down_m)
                && (0.0..=0.3).contains(&c.withdraw_m),
            "motion.carry.lift/clearance_m/set_down_m/withdraw_m",
            format!(
                "{}/{}/{}/{}",
                c.lift, c.clearance_m, c.set_down_m, c.withdraw_m
            ),
            "allowed: lift 0 to 0.3 m, clearance_m 0 to 0.6 m, set_down_m 0 to 0.05 m, \
             withdraw_m 0 to 0.3 m",
        )?;
        check(
            (0.1..=10.0).contains(&c.release_timeout_s) && (0.1..=10.0).contains(&c.withdraw_s),
            "motion.carry.release_timeout_s/withdraw_s",
            format!("{}/{}", c.release_timeout_s, c.withdraw_s),
            "allowed: 0.1 to 10 s",
        )?;
        let p = &self.motion.pour;
        check(
            (10.0..=180.0).contains(&p.tilt_deg)
                && (0.0..=5.0).contains(&p.settle_s)
                && (0.1..=2.0).contains(&p.pace)
                && (0.0..=0.3).contains(&p.lead_m),
            "motion.pour.tilt_deg/settle_s/pace/lead_m",
            format!("{}/{}/{}/{}", p.tilt_deg, p.settle_s, p.pace, p.lead_m),
            "allowed: tilt 10 to 180 deg, settle 0 to 5 s, pace 0.1 to 2, lead 0 to 0.3 m",
        )?;
        let m = &self.motion.rrt_star;
        check(
            m.range.is_finite() && m.range > 0.0,
            "motion.rrt_star.range",
            m.range,
            "allowed: > 0 rad",
        )?;
        check(
            (0.0..=1.0).contains(&m.goal_bias),
            "motion.rrt_star.goal_bias",
            m.goal_bias,
            "allowed: 0 to 1",
        )?;
        check(
            m.rewire_factor.is_finite() && m.rewire_factor >= 1.0,
            "motion.rrt_star.rewire_factor",
            m.rewire_factor,
            "allowed: >= 1 (below 1 RRT* loses asymptotic optimality)",
        )?;
        let s = &self.schedule;
        check(
            s.dsp_period_us > 0 && s.dsp_period_us <= 1000,
            "schedule.dsp_period_us",
            s.dsp_period_us,
            "allowed: 1 to 1000 us (the iOA paper's DSPs run every 500 us)",
        )?;
        let tick = s.dsp_period_us;
        for (key, v) in [
            ("schedule.can_cycle_us", s.can_cycle_us),
            ("schedule.controller_period_us", s.controller_period_us),
            ("schedule.servo_period_us", s.servo_period_us),
            ("schedule.camera_period_us", s.camera_period_us),
        ] {
            check(
                v >= tick && v % tick == 0 && v <= 1_000_000,
                key,
                v,
                &format!("allowed: a multiple of schedule.dsp_period_us ({tick} us), at most 1 s"),
            )?;
        }
        let sim = &self.sim;
        check(
            sim.physics_step_us >= tick
                && sim.physics_step_us.is_multiple_of(tick)
                && sim.physics_step_us <= 2000,
            "sim.physics_step_us",
            sim.physics_step_us,
            &format!("allowed: a multiple of schedule.dsp_period_us ({tick} us) up to 2000 us"),
        )?;
        for (key, n) in [
            ("sim.solver_iterations", sim.solver_iterations),
            (
                "sim.full_dynamics_solver_iterations",
                sim.full_dynamics_solver_iterations,
            ),
        ] {
            check((1..=50).contains(&n), key, n, "allowed: 1 to 50")?;
        }
        check(
            sim.contact_prediction_m.is_finite()
                && (0.001..=0.05).contains(&sim.contact_prediction_m),
            "sim.contact_prediction_m",
            sim.contact_prediction_m,
            "allowed: 0.001 to 0.05 m",
        )?;
        check(
            sim.gravity.is_finite() && (0.0..=20.0).contains(&sim.gravity),
            "sim.gravity",
            sim.gravity,
            "allowed: 0 to 20 m/s^2",
        )?;
        let c = &self.can;
        check(
            (10_000..=1_000_000).contains(&c.bitrate),
            "can.bitrate",
            c.bitrate,
            "allowed: 10000 to 1000000 bit/s (CAN 2.0)",
        )?;
        check(
            (1..=100).contains(&c.deadline_cycles),
            "can.deadline_cycles",
            c.deadline_cycles,
            "allowed: 1 to 100 cycles",
        )?;
        let f = &self.faults;
        check(
            f.drop_rate.is_finite() && (0.0..=1.0).contains(&f.drop_rate),
            "faults.drop_rate",
            f.drop_rate,
            "allowed: a probability from 0 to 1",
        )?;
        check(
            f.delay_us <= 1_000_000,
            "faults.delay_us",
            f.delay_us,
            "allowed: 0 to 1000000 us",
        )?;
        for &n in &f.dead_nodes {
            check(
                (1..=63).contains(&n),
                "faults.dead_nodes",
                n,
                "allowed: CAN node ids 1 to 63",
            )?;
        }
        check(
            f.dead_after_s.is_finite() && f.dead_after_s >= 0.0,
            "faults.dead_after_s",
            f.dead_after_s,
            "allowed: a time >= 0 s",
        )?;
        check(
            self.run.state_sample_ms >= 1,
            "run.state_sample_ms",
            self.run.state_sample_ms,
            "allowed: at least 1 ms",
        )?;
        check(
            self.run.progress_every_s.is_finite() && self.run.progress_every_s > 0.0,
            "run.progress_every_s",
            self.run.progress_every_s,
            "allowed: more than 0 s",
        )?;
        check(
            (1..=8).contains(&self.run.camera_binning),
            "run.camera_binning",
            self.run.camera_binning,
            "allowed: 1 to 8",
        )?;
        check(
            (0..=99).contains(&self.realtime.fifo_priority),
            "realtime.fifo_priority",
            self.realtime.fifo_priority,
            "allowed: 0 (normal scheduler) or 1 to 99",
        )?;
        check(
            self.realtime.spin_us <= 5000,
            "realtime.spin_us",
            self.realtime.spin_us,
            "allowed: 0 to 5000 us",
        )?;
        check(
            (2..=100_000).contains(&self.network.silence_cycles),
            "network.silence_cycles",
            self.network.silence_cycles,
            "allowed: 2 to 100000 link cycles",
        )?;
        check(
            self.network.connect_timeout_s.is_finite()
                && (0.1..=600.0).contains(&self.network.connect_timeout_s),
            "network.connect_timeout_s",
            self.network.connect_timeout_s,
            "allowed: 0.1 to 600 s",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_defaults_match_the_design_schedule() {
        let c = Config::builtin();
        assert_eq!(c.schedule.dsp_period_us, 500);
        assert_eq!(c.schedule.can_cycle_us, 10_000);
        assert_eq!(c.schedule.controller_period_us, 4_000);
        assert_eq!(c.schedule.servo_period_us, 15_000);
        // The sensor's 30 Hz is 33 ms; robotd reads every third frame by default.
        assert_eq!(c.schedule.camera_period_us, 3 * 33_000);
    }

    #[test]
    fn set_overrides_and_types_are_checked() {
        let c = Config::load(None, &["can.deadline_cycles=7".into()]).unwrap();
        assert_eq!(c.can.deadline_cycles, 7);
        let e = Config::load(None, &["can.deadline_cycles=\"many\"".into()]).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("--set can.deadline_cycles") && msg.contains("deadline_cycles"),
            "{msg}"
        );
    }

    #[test]
    fn unknown_key_names_key_and_source() {
        let mut l = ConfigLoader::new();
        l.add_toml("[can]\ndeadline_cycle = 3\n", "my.toml")
            .unwrap();
        let msg = l.build().unwrap_err().to_string();
        assert!(
            msg.starts_with("my.toml: key 'can.deadline_cycle'"),
            "{msg}"
        );
        assert!(msg.contains("unknown field"), "{msg}");
    }

    #[test]
    fn out_of_range_names_value_and_allowed() {
        let msg = Config::load(None, &["faults.drop_rate=1.5".into()])
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("faults.drop_rate' = 1.5") && msg.contains("probability"),
            "{msg}"
        );
        let msg = Config::load(None, &["sim.physics_step_us=700".into()])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("multiple of"), "{msg}");
        let msg = Config::load(None, &["sim.contact_prediction_m=0".into()])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("0.001 to 0.05 m"), "{msg}");
        let msg = Config::load(None, &["sim.full_dynamics_solver_iterations=0".into()])
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("sim.full_dynamics_solver_iterations' = 0") && msg.contains("1 to 50"),
            "{msg}"
        );
        let msg = Config::load(None, &["motion.pour.lead_m=0.5".into()])
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("lead_m") && msg.contains("lead 0 to 0.3 m"),
            "{msg}"
        );
    }

    #[test]
    fn syntax_error_names_line() {
        let mut l = ConfigLoader::new();
        let e = l
            .add_toml("[can]\nbitrate = = 5\n", "bad.toml")
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("bad.toml: line 2"), "{msg}");
    }

    #[test]
    fn malformed_set_is_rejected() {
        let e = Config::load(None, &["nokey".into()]).unwrap_err();
        assert!(matches!(e, ConfigError::BadSet { .. }));
    }
}
