//! Running a task on a simulated robot: the robot's pipeline (`pipelines/<name>.toml`) is
//! loaded and checked, its nodes are built around the body, and an executor of
//! [`crate::runtime`] runs them (lockstep by default, real time with `--realtime`). After each
//! tick the task's success criteria are scored on the simulator's truth, which no node sees.
//! The result is the event log and the report.
//!
//! Until the cognitive pipelines are wired, the brain's part of a run is the task's scripted
//! joint trajectory (or holding the home posture), and a task that needs a part this build lacks
//! is reported as not done, with the parts it lacks named.

pub mod body_server;
pub mod brain;
pub mod builtin;
pub mod criteria;
mod events;
pub mod experimenter;
pub mod frames;
pub mod glance;
pub mod inference;
pub mod learning;
pub mod lessons;
pub mod nodes;
pub mod recording;
pub mod replay;
pub mod sessions;
pub mod stages;
pub mod task_figure;
pub mod timeline;
pub mod world;

use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;

pub use criteria::CriterionResult;
pub use events::EventLog;

use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::{LinkStats, SafetyLimits};
use crate::paths::DataRoot;
use crate::robot::{Fidelity, RobotError, load_robot};
use crate::runtime::realtime::NodeLateness;
use crate::runtime::signal::Interrupt;
use crate::runtime::{Graph, GraphError, Lockstep, Stop};
use crate::task::{TaskError, load_task};

/// What to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Robot name.
    pub robot: String,
    /// The task named (`--task`): its scene and criteria, unless `scene` gives the world.
    pub task: Option<String>,
    /// A scene to run instead of a task's (`--scene FILE`): with no task named, the robot
    /// infers the task from what it sees, and the run is judged by the inferred task's
    /// criteria.
    pub scene: Option<PathBuf>,
    /// Seed of every random draw.
    pub seed: u64,
    /// Pace to the wall clock and measure loop jitter.
    pub realtime: bool,
    /// Simulated duration (s); the task's own when `None`.
    pub duration_s: Option<f64>,
    /// Fidelity override (else the config's choice).
    pub fidelity: Option<Fidelity>,
    /// The pipeline to run (else the robot's).
    pub pipeline: Option<String>,
    /// The flag a signal sets to stop the run cleanly.
    pub interrupt: Interrupt,
    /// The state directory learned state is loaded from and saved to when the run stops
    /// (`None`: nothing learned is kept).
    pub state: Option<std::path::PathBuf>,
    /// Keep the head camera's view at the six moments of Fig. 8 ([`frames`]), when the
    /// pipeline has the iOA's perception.
    pub frames: bool,
    /// The body's process to run against (`--body`), instead of simulating the world here.
    pub body: Option<RemoteBody>,
    /// Record every message into this directory, for `robotd replay` ([`recording`]).
    pub record: Option<PathBuf>,
    /// Log the run for rerun's viewer ([`crate::viewer`]): to a file, or live.
    pub rerun: Option<crate::viewer::RerunSink>,
    /// The procedural memory to recall from instead of the state directory's
    /// ([`lessons::teach_if_untaught`]'s, when the state directory could not keep it).
    pub procedural: Option<crate::memory::ProceduralMemory>,
}

/// Where the body's process listens, and how to authenticate to it.
#[derive(Debug, Clone)]
pub struct RemoteBody {
    /// Its endpoint.
    pub endpoint: crate::net::Endpoint,
    /// The credentials to present.
    pub auth: Option<crate::net::LinkAuth>,
    /// Take over the world the body holds after a safe hold, at its time (`--resume`).
    pub resume: bool,
}

impl RunOptions {
    /// Options for `robot` in the scene of the file `scene`, no task named (the robot infers
    /// it), with every other choice at its default.
    pub fn in_scene(robot: &str, scene: &std::path::Path) -> Self {
        Self {
            task: None,
            scene: Some(scene.to_owned()),
            ..Self::new(robot, "")
        }
    }

    /// Options for `robot` and `task` with every other choice at its default.
    pub fn new(robot: &str, task: &str) -> Self {
        Self {
            robot: robot.into(),
            task: Some(task.into()),
            scene: None,
            seed: 0,
            realtime: false,
            duration_s: None,
            fidelity: None,
            pipeline: None,
            interrupt: Interrupt::never(),
            state: None,
            frames: false,
            body: None,
            record: None,
            rerun: None,
            procedural: None,
        }
    }
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The robot could not be loaded.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The task could not be loaded.
    #[error(transparent)]
    Task(#[from] TaskError),
    /// The task is not for this robot.
    #[error("task '{task}' is for {}, not '{robot}'", allowed.join(", "))]
    WrongRobot {
        task: String,
        robot: String,
        allowed: Vec<String>,
    },
    /// The task's script does not fit the robot.
    #[error("{path}: {message}")]
    Script { path: PathBuf, message: String },
    /// A duration that is not a positive number of seconds.
    #[error("--duration {0}: must be a positive number of seconds, at most 3600")]
    Duration(f64),
    /// `[faults]` that do not fit the robot's link.
    #[error("[faults] {0}")]
    Faults(String),
    /// A duration shorter than one of the robot's command cycles.
    #[error(
        "--duration {duration_s}: shorter than one of the robot's command cycles ({link_ms} ms), in which nothing would be commanded or measured"
    )]
    TooShort { duration_s: f64, link_ms: f64 },
    /// The pipeline file is not a runnable graph.
    #[error(transparent)]
    Graph(#[from] GraphError),
    /// A node could not be built, or the executor could not start.
    #[error("{0}")]
    Setup(String),
    /// A recording that cannot be made for this run, or written.
    #[error("--record: {0}")]
    Record(String),
    /// A rerun recording that cannot be made.
    #[error("{0}")]
    Rerun(String),
    /// Neither a task nor a scene to run, or a scene with what cannot take one.
    #[error("{0}")]
    Choice(String),
}

/// How closely the joints followed the script.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrackingSummary {
    /// Largest |q - q_script| over joints and time (rad).
    pub max_error_rad: f64,
    /// Root mean square over joints and time (rad).
    pub rms_error_rad: f64,
    /// The joint with the largest error.
    pub worst_joint: String,
    /// What the joints were compared with: "the task's script", or "the home posture" (held by
    /// a posture pipeline).
    pub reference: &'static str,
}

/// The result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// Whether the task was done: every criterion passed and no needed part is missing.
    pub success: bool,
    /// Robot name.
    pub robot: String,
    /// Task name: the task named, or in a scene the task memory inferred.
    pub task: String,
    /// The task memory inferred from what the robot saw (pipelines that recall from memory):
    /// the objects it was inferred from, its F3 values, and the runner-up.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inferred: Option<timeline::Inference>,
    /// Seed.
    pub seed: u64,
    /// Simulation fidelity.
    pub fidelity: &'static str,
    /// Simulated time (s): the world's time at the end.
    pub sim_time_s: f64,
    /// For a run that took over a held world (`--resume`): the world's time it started at (s).
    /// It simulated from there to `sim_time_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resumed_at_s: Option<f64>,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
    /// Simulated over wall-clock time.
    pub real_time_factor: f64,
    /// Parts the task needs that this build lacks.
    pub missing_parts: Vec<&'static str>,
    /// Each success criterion.
    pub criteria: Vec<CriterionResult>,
    /// Each diagnostic: measured and reported, not deciding success.
    pub diagnostics: Vec<CriterionResult>,
    /// Fault events during the run.
    pub faults: usize,
    /// Link traffic.
    pub link: LinkStats,
    /// Tracking of the scripted (or held) joint positions, on a pipeline that plays a joint
    /// script (a posture pipeline); none where no posture is commanded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tracking: Option<TrackingSummary>,
    /// The pipeline run.
    pub pipeline: String,
    /// Why the run ended (finished, a signal, a node's failure or request).
    pub stopped: Stop,
    /// The behaviours chosen and the tasks recalled, with times (from the event log).
    #[serde(skip_serializing_if = "timeline::Timeline::is_empty")]
    pub timeline: timeline::Timeline,
    /// The iOA paper's Fig. 7 of the run: the task retrieved, its procedures, the behaviours
    /// chosen for each and the objects they acted on (from the timeline).
    #[serde(rename = "fig7", skip_serializing_if = "Option::is_none")]
    pub task_figure: Option<task_figure::TaskFigure>,
    /// Where the wall time went, by stage (lockstep runs; measured, so not reproducible).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<stages::StageTime>,
    /// The link to the body's process, with `--body`: its round trips (measured).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub network: Option<brain::NetworkSummary>,
    /// Each node's lateness with `--realtime`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<Vec<NodeLateness>>,
    /// Scheduler and memory setup with `--realtime`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime_setup: Option<crate::clock::RealtimeSetup>,
    /// One sentence saying what happened.
    pub summary: String,
    /// CRR's trials, for a task the experimenter runs (with sessions: the learned policy's,
    /// pooled).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub experiment: Option<TrialsSummary>,
    /// Each session, for an experiment run as sessions.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub sessions: Vec<sessions::SessionSummary>,
    /// Table 2.1 from the sessions: each case's successes under the learned and the random
    /// policy.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub table_2_1: Vec<crate::decision::experiment::Es1Case>,
    /// What the cognitive module knew at the end (Table 2.2, the Q-table), for CRR's tasks
    /// (with sessions: the last learned session's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub learned: Option<crate::crr::cognitive::Learned>,
}

/// How many of the experimenter's trials ended with its reward (CRR, section 2.5.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrialsSummary {
    /// Trials judged (those in which the robot saw the ball).
    pub trials: usize,
    /// Those that ended with the reward.
    pub successes: usize,
    /// successes / trials.
    pub success_rate: f64,
    /// The success rate over the first [`EARLY_TRIALS`] trials judged: near the random
    /// policy's from no knowledge, near the learned rate when what an earlier run learned
    /// carried over.
    pub early_success_rate: f64,
    /// Trials in which the robot reported it could not see the ball (not judged, not counted).
    pub unseen: usize,
    /// Releases the robot remembered before this run (0: it started knowing nothing).
    pub remembered_releases: usize,
    /// Each trial.
    pub trial_log: Vec<experimenter::TrialVerdict>,
}

/// The trials [`TrialsSummary::early_success_rate`] counts.
pub const EARLY_TRIALS: usize = 5;

impl TrialsSummary {
    /// The summary of `trials`, the robot having remembered `prior` releases before.
    pub fn of(trials: &[experimenter::TrialVerdict], prior: Option<usize>) -> Self {
        let judged: Vec<&experimenter::TrialVerdict> =
            trials.iter().filter(|v| v.unseen.is_none()).collect();
        let rate = |t: &[&experimenter::TrialVerdict]| {
            if t.is_empty() {
                0.0
            } else {
                t.iter().filter(|v| v.success).count() as f64 / t.len() as f64
            }
        };
        Self {
            trials: judged.len(),
            successes: judged.iter().filter(|v| v.success).count(),
            success_rate: rate(&judged),
            early_success_rate: rate(&judged[..judged.len().min(EARLY_TRIALS)]),
            unseen: trials.len() - judged.len(),
            remembered_releases: prior.unwrap_or(0),
            trial_log: trials.to_vec(),
        }
    }
}

/// A finished run: the report and the event log.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The report.
    pub report: RunReport,
    /// The event log (JSON lines).
    pub events: EventLog,
    /// The head camera's view at the moments of Fig. 8, with [`RunOptions::frames`].
    pub snapshots: Vec<frames::Snapshot>,
    /// The experimenter's trials, for a task with an `[experiment]` (one session's).
    pub trials: Option<criteria::SessionTrials>,
}

#[derive(Serialize)]
struct StartEvent<'a> {
    robot: &'a str,
    task: &'a str,
    seed: u64,
    fidelity: &'a str,
    dofs: usize,
    pipeline: &'a str,
    /// For a run that took over a held world (`--resume`): when (us).
    #[serde(skip_serializing_if = "Option::is_none")]
    resumed_at_us: Option<u64>,
}

/// Loads the pipeline `name` (`pipelines/<name>.toml` under `data`) and checks it against the
/// node kinds of [`nodes`]: a plain name, a regular file whose `name` is its stem, one body.
/// The names of the pipelines built into the binary ([`builtin`]) are not data files'.
pub fn load_pipeline(data: &DataRoot, name: &str) -> Result<Graph, GraphError> {
    let dir = data.pipelines();
    let path = dir.join(format!("{name}.toml"));
    let listing = || {
        let have = crate::paths::toml_stems(&dir);
        format!(
            "the pipelines in {} are {}",
            dir.display(),
            if have.is_empty() {
                "none".to_string()
            } else {
                have.join(", ")
            }
        )
    };
    if !crate::paths::is_plain_name(name) {
        return Err(GraphError::Io {
            path,
            message: format!(
                "'{name}' is not a pipeline's name: a name is a file's stem in {}, with no \
                 '/' and no leading '.'; {}",
                dir.display(),
                listing()
            ),
        });
    }
    if let Some(b) = builtin::find(name) {
        return Err(GraphError::Io {
            path,
            message: format!(
                "'{name}' is a pipeline built into robotd, run by {} (`robotd graph --pipeline \
                 {name}` shows it); a task runs the pipelines of the data directory: {}",
                b.run_by,
                listing()
            ),
        });
    }
    if std::fs::symlink_metadata(&path).is_err() {
        return Err(GraphError::Io {
            path,
            message: format!("no such pipeline '{name}'; {}", listing()),
        });
    }
    let g = Graph::load(&path, &nodes::spec_of, &nodes::kind_names())?;
    g.require_one("body", "the robot the run drives")?;
    Ok(g)
}

/// Checks that `graph` can carry out `task`: a task with an `[experiment]` needs the
/// experimenter who presents the object and speaks the cues.
fn check_pipeline_for(graph: &Graph, task: &crate::task::TaskSpec) -> Result<(), GraphError> {
    if task.experiment.is_some() && !graph.nodes.iter().any(|n| n.spec.kind == "experimenter") {
        return Err(GraphError::Rule {
            path: graph.path.clone(),
            message: format!(
                "task '{}' is an experiment, and this pipeline has no node of kind \
                 'experimenter' to present the object and speak the cues: no trial would run",
                task.name
            ),
        });
    }
    Ok(())
}

/// The pipeline a run of `task` on `spec` runs: `--pipeline`, else the task's, else the
/// robot's.
fn pipeline_of(
    opts: &RunOptions,
    task: &crate::task::TaskSpec,
    spec: &crate::robot::RobotSpec,
) -> String {
    opts.pipeline
        .clone()
        .or_else(|| task.pipeline.clone())
        .unwrap_or_else(|| spec.pipeline.clone())
}

/// Whether the run `opts` asks for recalls its task from procedural memory (its pipeline has a
/// `procedural-memory` node), and so needs a memory that has learned its tasks.
pub fn needs_procedural_memory(data: &DataRoot, opts: &RunOptions) -> Result<bool, RunError> {
    let (task, _) = what_to_run(data, opts)?;
    let spec = load_robot(&data.robots(), &opts.robot)?;
    let graph = load_pipeline(data, &pipeline_of(opts, &task, &spec))?;
    Ok(graph
        .nodes
        .iter()
        .any(|d| d.spec.kind == "procedural-memory"))
}

/// Runs `opts` with `config`, finding robots, tasks and pipelines under `data`. An experiment
/// with `sessions` runs each session in turn, each a continuous simulation of its own
/// ([`sessions::run_sessions`]).
pub fn run_task(
    data: &DataRoot,
    config: &Config,
    opts: &RunOptions,
) -> Result<RunOutput, RunError> {
    let (task, judging) = what_to_run(data, opts)?;
    let sessions = task
        .experiment
        .as_ref()
        .is_some_and(|e| e.sessions.is_some());
    if opts.rerun.is_some() && sessions {
        return Err(RunError::Rerun(format!(
            "--rerun: task '{}' runs as sessions, each a simulation of its own; look at one \
             trial's run instead (task crr-reach)",
            task.name
        )));
    }
    if opts.record.is_some() {
        if opts.realtime {
            return Err(RunError::Record(
                "a run in real time cannot be replayed message for message (its nodes' timing \
                 is the wall clock's); record it in lockstep, without --realtime"
                    .into(),
            ));
        }
        if sessions {
            return Err(RunError::Record(format!(
                "task '{}' runs as sessions, each a simulation of its own; record one trial's \
                 run instead (task crr-reach)",
                task.name
            )));
        }
    }
    match task.experiment.as_ref().and_then(|e| e.sessions.clone()) {
        Some(plan) => sessions::run_sessions(data, config, opts, task, &plan),
        None => run_session(data, config, opts, task, judging, None),
    }
}

/// Whose criteria judge a run, when they are not its world's own: the tasks a robot that
/// infers its task from a scene may be judged as.
#[derive(Debug, Clone, Default)]
pub struct Judging {
    /// Whether the world is a scene file's, not a task's own.
    pub scene: bool,
    /// The task named, if one was, with a scene not its own.
    pub named: Option<String>,
    /// The tasks the run may be judged as, each with its criteria on the run's scene
    /// ([`TaskSpec::in_scene`]): the named one, or every learned task whose objects are all on
    /// the table.
    pub candidates: Vec<crate::task::TaskSpec>,
    /// Why the named task cannot be judged in this scene (its objects are not on the table).
    pub not_on_table: Option<String>,
}

/// The world a run simulates (a task, or a scene file made a task with no criteria of its
/// own), and how it is judged.
pub fn what_to_run(
    data: &DataRoot,
    opts: &RunOptions,
) -> Result<(crate::task::TaskSpec, Judging), RunError> {
    use crate::task::{Part, TaskSpec, load_scene};
    let Some(path) = &opts.scene else {
        let Some(name) = &opts.task else {
            return Err(RunError::Choice(
                "name a task (--task T, see `robotd tasks`) or a scene (--scene FILE)".into(),
            ));
        };
        return Ok((load_task(&data.tasks(), name)?, Judging::default()));
    };
    if opts.body.is_some() {
        return Err(RunError::Choice(
            "--scene runs its world in this process; with --body, name the task (--task T)".into(),
        ));
    }
    let scene = load_scene(path)?;
    let stem = path
        .file_stem()
        .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    let world = TaskSpec {
        name: format!("scene {stem}"),
        description: scene.description.clone(),
        robots: vec![opts.robot.clone()],
        needs: vec![
            Part::Perception,
            Part::Memory,
            Part::Reasoning,
            Part::Motion,
            Part::IoaPipeline,
        ],
        pipeline: None,
        duration_s: scene.duration_s,
        scene: scene.scene.clone(),
        start: scene.start.clone(),
        script: None,
        success: Vec::new(),
        diagnostics: Vec::new(),
        demonstration: None,
        path: path.clone(),
        experiment: None,
        known_gap: None,
    };
    let mut judging = Judging {
        scene: true,
        named: opts.task.clone(),
        ..Judging::default()
    };
    match &opts.task {
        Some(name) => match load_task(&data.tasks(), name)?.in_scene(&scene) {
            Ok(t) => judging.candidates.push(t),
            Err(why) => judging.not_on_table = Some(format!("task '{name}' is named, and {why}")),
        },
        None => {
            for name in crate::task::available_tasks(&data.tasks()) {
                let t = load_task(&data.tasks(), &name)?;
                if t.demonstration.is_none() || !t.robots.contains(&opts.robot) {
                    continue;
                }
                if let Ok(t) = t.in_scene(&scene) {
                    judging.candidates.push(t);
                }
            }
        }
    }
    Ok((world, judging))
}

/// One session of an experiment: its cue order and how the robot decides.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    /// The cue order (ES1's case).
    pub case: String,
    /// The policy.
    pub policy: crate::task::SessionPolicy,
}

/// Runs `task` once: a whole run, or with `session` one session of its experiment (its cue
/// order; its policy; from no prior knowledge, saving what it learned only when the learned
/// policy decides).
fn run_session(
    data: &DataRoot,
    config: &Config,
    opts: &RunOptions,
    mut task: crate::task::TaskSpec,
    judging: Judging,
    session: Option<&Session>,
) -> Result<RunOutput, RunError> {
    let spec = load_robot(&data.robots(), &opts.robot)?;
    let mut config = config.clone();
    let config = &mut config;
    let policy = session.map_or(crate::task::SessionPolicy::Learned, |s| s.policy);
    if let Some(s) = session {
        if let Some(e) = task.experiment.as_mut() {
            e.cues = s.case.clone();
        }
        if s.policy == crate::task::SessionPolicy::Random {
            config.decision.policy = crate::decision::Policy::Random;
        }
    }
    let config = &*config;
    // A session starts from no prior knowledge (the paper's protocol); it keeps what the
    // learned policy learned.
    let load_state = if session.is_some() {
        None
    } else {
        opts.state.clone()
    };
    let save_state = match session {
        Some(s) if s.policy != crate::task::SessionPolicy::Learned => None,
        _ => opts.state.clone(),
    };
    let duration_s = opts.duration_s.unwrap_or(task.duration_s);
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0) {
        return Err(RunError::Duration(duration_s));
    }
    let world::Prepared { spec, script } = world::prepare(spec, &task, config, opts.seed)?;
    let missing: Vec<&'static str> = task.missing_parts().iter().map(|p| p.name()).collect();
    let pipeline = pipeline_of(opts, &task, &spec);
    let mut graph = load_pipeline(data, &pipeline)?;
    check_pipeline_for(&graph, &task)?;

    // The world: simulated here, or by the body's process at the other end of a link (which
    // may hand over a world it held, at its time).
    let mut resumes_at: Option<u64> = None;
    let (world, fidelity, loops, link_loop) = match &opts.body {
        None => {
            let sim = world::build_sim(&spec, &task, config, opts.seed, opts.fidelity);
            let fidelity = sim.fidelity();
            let loops = sim.schedule_loops(config);
            let link_loop = sim.link_loop();
            (
                World::Local(Arc::new(Mutex::new(SafetyLimits::new(sim)))),
                fidelity,
                loops,
                link_loop,
            )
        }
        Some(remote) => {
            let session = task.experiment.as_ref().map(|e| crate::net::SessionHello {
                cues: e.cues.clone(),
                policy: policy.name().to_owned(),
            });
            let c = brain::connect(remote, config, &spec, &task, opts, &graph, session)?;
            resumes_at = c.resumes_at;
            (
                World::Remote(
                    c.link,
                    c.reports,
                    Default::default(),
                    remote.endpoint.clone(),
                ),
                c.fidelity,
                c.loops,
                c.link_loop,
            )
        }
    };
    graph.check_rates(&loops, link_loop)?;
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let tick_us = schedule.tick_us();
    let ticks = ((duration_s * 1e6) / tick_us as f64).round() as u64;
    let first = resumes_at.unwrap_or(0);
    if first > ticks {
        return Err(RunError::Setup(format!(
            "--resume: the held world is at t = {:.2} s, past the run's {duration_s:.2} s",
            (first * tick_us) as f64 * 1e-6
        )));
    }
    schedule.skip_to(first);
    // A run shorter than one command cycle commands nothing, and would pass a task by standing
    // still for no time at all.
    let link_us = loops
        .iter()
        .find(|(l, _)| *l == link_loop)
        .map_or(tick_us, |&(_, p)| p);
    if duration_s * 1e6 < link_us as f64 {
        return Err(RunError::TooShort {
            duration_s,
            link_ms: link_us as f64 / 1000.0,
        });
    }
    let n = spec.dof_count();
    // The recording starts with what the brain's nodes are built from, the learned state they
    // load read before they load it.
    let recorder = match &opts.record {
        Some(dir) => Some(Arc::new(Mutex::new(
            recording::RecordingWriter::create(
                dir,
                recording::Header {
                    format: recording::FORMAT,
                    robotd: env!("CARGO_PKG_VERSION").into(),
                    robot: spec.name.clone(),
                    task: task.name.clone(),
                    seed: opts.seed,
                    pipeline: pipeline.clone(),
                    duration_s,
                    config: serde_json::to_string(config)
                        .map_err(|e| RunError::Record(format!("the config: {e}")))?,
                    tick_us,
                    loops: loops
                        .iter()
                        .map(|&(k, p)| (k.name().to_owned(), p))
                        .collect(),
                    link_loop: link_loop.name().to_owned(),
                    first_tick: first,
                    ticks: ticks + 1 - first,
                    replayed: graph
                        .nodes
                        .iter()
                        .filter(|d| {
                            d.spec.kind == "body" || brain::WORLD_KINDS.contains(&d.spec.kind)
                        })
                        .map(|d| d.name.clone())
                        .collect(),
                    state: load_state
                        .as_deref()
                        .map(|dir| recording::snapshot_state(dir, opts.procedural.as_ref()))
                        .transpose()
                        .map_err(|e| RunError::Record(e.to_string()))?,
                },
            )
            .map_err(|e| RunError::Record(e.to_string()))?,
        ))),
        None => None,
    };
    let crr = nodes::crr_parts(data, config, &spec, &task, load_state.as_deref(), opts.seed)
        .map_err(RunError::Setup)?;
    let viewer = open_viewer(&opts.rerun, &graph, &spec, &task, crr.as_ref())?;
    let prior_releases = crr.as_ref().map(|c| c.prior_releases);
    let learned_slot = crr.as_ref().map(|c| c.learned.clone());
    let verdicts = experimenter::Verdicts::default();
    let parts = nodes::RunParts {
        body: world.local().cloned(),
        link: link_loop,
        script: script.clone(),
        dofs: n,
        spec: spec.clone(),
        config: config.clone(),
        data: data.clone(),
        state: save_state,
        procedural: opts.procedural.clone(),
        seed: opts.seed,
        crr,
    };
    let mut built = graph
        .nodes
        .iter()
        .map(|d| match (d.spec.kind, &world) {
            // The experimenter is part of the world: it needs the simulation itself.
            ("experimenter", World::Local(hw)) => {
                let plan = task.experiment.clone().ok_or_else(|| {
                    format!(
                        "node '{}': an experimenter needs a task with an [experiment]",
                        d.name
                    )
                })?;
                // The posture the cognitive module waits in, which the experimenter watches for.
                let ready = match &parts.crr {
                    Some(c) => c.skills.home.clone(),
                    None => nodes::posture(&spec, &task, &plan.ready, "ready")?,
                };
                experimenter::ExperimenterNode::new(
                    hw.clone(),
                    &spec,
                    plan,
                    ready,
                    opts.seed,
                    verdicts.clone(),
                )
                .map(|e| Box::new(e) as Box<dyn crate::runtime::Node>)
                .map_err(|e| format!("node '{}': {e}", d.name))
            }
            // ... and with a remote body, the body's process runs it.
            (kind, World::Remote(link, ..)) if brain::WORLD_KINDS.contains(&kind) => {
                let (inputs, outputs) = brain::body_topics(&graph, d);
                Ok(Box::new(crate::runtime::RemoteWorldNode::new(
                    d.name.clone(),
                    link.clone(),
                    inputs,
                    outputs,
                )) as Box<dyn crate::runtime::Node>)
            }
            ("body", World::Remote(link, reports, trips, _)) => {
                let (inputs, outputs) = brain::body_topics(&graph, d);
                Ok(Box::new(crate::runtime::RemoteBodyNode::new(
                    link.clone(),
                    inputs,
                    outputs,
                    reports.clone(),
                    trips.clone(),
                    spec.dof_count(),
                )) as Box<dyn crate::runtime::Node>)
            }
            _ => nodes::build(d, &parts),
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(RunError::Setup)?;
    let snapshots = frames::Snapshots::default();
    // Fig. 8's top row: the robot at the table, from beside them, at each of the moments.
    let mut witness = None;
    if opts.frames && frames::attach(&mut graph).is_some() {
        built.push(Box::new(frames::FramesNode::new(
            spec.model.clone(),
            spec.camera_link,
            spec.base_pose,
            snapshots.clone(),
        )));
        witness = task.scene.table.as_ref().map(|t| {
            let start = spec.base_pose.translation.vector;
            frames::WitnessCamera::framing(
                [start.x, start.y],
                t.center,
                crate::msg::Intrinsics::of(&spec.camera).binned(config.run.camera_binning),
            )
        });
    }
    let faults_topic = graph
        .nodes
        .iter()
        .find(|d| d.spec.kind == "body")
        .and_then(|d| {
            let port = d.spec.outputs.iter().position(|p| p.name == "faults")?;
            d.outputs[port]
        })
        .map(|t| graph.topics[t].name.clone());

    let mut start_log = EventLog::default();
    start_log.push(
        first * tick_us,
        "run-start",
        StartEvent {
            robot: &spec.name,
            task: &task.name,
            seed: opts.seed,
            fidelity: fidelity.name(),
            dofs: n,
            pipeline: &graph.name,
            resumed_at_us: resumes_at.map(|k| k * tick_us),
        },
    );
    // The world's referee (its samples, the link, tracking; the task's criteria), and one for
    // each task a scene's run may be judged as.
    let mut referee = world::Referee::new(&task, &spec, &script, config);
    let mut judges: Vec<world::Referee> = judging
        .candidates
        .iter()
        .map(|t| world::Referee::new(t, &spec, &script, config))
        .collect();
    let progress_every = (config.run.progress_every_s * 1e6) as u64;
    let wall = Instant::now();
    let mut observe = |tick: &crate::clock::Tick, log: &mut EventLog| {
        let sample = match &world {
            World::Local(hw) => {
                let Ok(hw) = hw.lock() else { return };
                if let Some(camera) = &witness {
                    world::witness(&hw, camera, &snapshots, opts.seed);
                }
                for j in &mut judges {
                    j.observe(tick, &*hw);
                }
                referee.observe(tick, &*hw)
            }
            World::Remote(_, reports, ..) => brain::sample_at(reports, tick.index),
        };
        if let Some(sample) = sample {
            #[cfg(feature = "rerun")]
            if let Some(v) = &viewer
                && let Ok(mut v) = v.lock()
            {
                v.world(tick.now.secs(), &sample.objects);
            }
            log.push(tick.now.us(), "state", sample);
        }
        if progress_every > 0 && tick.now.us() > 0 && tick.now.us().is_multiple_of(progress_every) {
            let w = wall.elapsed().as_secs_f64();
            let t = tick.now.secs();
            tracing::info!(
                "t = {:.1} s of {:.1} s ({:.1}x real time)",
                t,
                duration_s,
                if w > 0.0 { t / w } else { f64::INFINITY }
            );
        }
    };
    let interrupted = || opts.interrupt.signal();
    let mut node_wall_s = Vec::new();
    let (stopped, events, faults, ticks_run, realtime, realtime_setup) = if opts.realtime {
        let setup = crate::clock::elevate_for_realtime(config.realtime.fifo_priority);
        for n in &setup.notes {
            tracing::warn!("realtime: {n}");
        }
        let out = crate::runtime::realtime::run(
            graph.clone(),
            schedule,
            built,
            ticks + 1 - first,
            Duration::from_micros(config.realtime.spin_us),
            &interrupted,
            &mut observe,
            viewer_taps(&viewer),
        )
        .map_err(|e| RunError::Setup(format!("the real-time executor cannot start: {e}")))?;
        let faults = faults_topic
            .as_ref()
            .and_then(|f| out.counts.iter().find(|(t, _)| t == f))
            .map_or(0, |c| c.1);
        let mut log = start_log;
        log.append(&out.log);
        (
            out.stop,
            log,
            faults,
            first + out.ticks,
            Some(out.lateness),
            Some(setup),
        )
    } else {
        let mut exec = Lockstep::new(graph.clone(), schedule, built);
        if let Some(w) = &recorder {
            exec = exec.with_tap(Box::new(recording::RecordingTap(w.clone())));
        }
        for tap in viewer_taps(&viewer) {
            exec = exec.with_tap(tap);
        }
        *exec.log_mut() = start_log;
        let stopped = exec.run(ticks + 1 - first, &interrupted, &mut observe);
        if let Some(w) = &recorder {
            let last = exec.last_tick().map_or(first, |t| t.index);
            w.lock()
                .map_err(|_| RunError::Record("the recording's lock was poisoned".into()))?
                .finish(last, stopped.clone())
                .map_err(|e| RunError::Record(e.to_string()))?;
        }
        let faults = faults_topic.as_ref().map_or(0, |f| exec.count(f));
        let ran = exec.last_tick().map_or(0, |t| t.index + 1);
        node_wall_s = exec.node_wall_s();
        (stopped, exec.log().clone(), faults, ran, None, None)
    };
    #[cfg(feature = "rerun")]
    if let Some(v) = &viewer
        && let Ok(v) = v.lock()
    {
        v.flush();
    }
    let faults = faults as usize;
    let mut log = events;
    let sim_time_s = ticks_run.saturating_sub(1) as f64 * tick_us as f64 * 1e-6;
    let (verdict, judged, stopped) = match &world {
        World::Local(hw) => {
            let sessions: Vec<criteria::SessionTrials> = task
                .experiment
                .as_ref()
                .map(|e| criteria::SessionTrials {
                    case: e.cues.clone(),
                    policy,
                    verdicts: verdicts.lock().map(|v| v.clone()).unwrap_or_default(),
                })
                .into_iter()
                .collect();
            let hw = hw
                .lock()
                .map_err(|_| RunError::Setup("the body's lock was poisoned by a panic".into()))?;
            let judged: Vec<world::WorldVerdict> = judges
                .iter_mut()
                .map(|j| j.finish(&*hw, faults, Vec::new()))
                .collect();
            (referee.finish(&*hw, faults, sessions), judged, stopped)
        }
        World::Remote(link, ..) => {
            let (v, s) = brain::finish(link, faults, stopped)?;
            (v, Vec::new(), s)
        }
    };
    // The experimenter's trials, as the referee has them (from this process or the body's).
    let trials = verdict.trials.clone();
    let session_trials = task.experiment.as_ref().map(|e| criteria::SessionTrials {
        case: e.cues.clone(),
        policy,
        verdicts: trials.clone(),
    });
    let wall_time_s = wall.elapsed().as_secs_f64();
    let stages = if node_wall_s.is_empty() {
        Vec::new()
    } else {
        stages::stages(
            &graph,
            &node_wall_s,
            verdict.sim_wall,
            wall_time_s,
            matches!(world, World::Remote(..)),
        )
    };
    // Judged by the run's own task's criteria, or, in a scene, by those of the task memory
    // inferred (the named one, which it must have inferred).
    let timeline = timeline::timeline(&graph, &log);
    let recalls = graph
        .nodes
        .iter()
        .any(|d| d.spec.kind == "procedural-memory");
    let inferred = recalls.then(|| timeline.inferred()).flatten();
    let judged_as = judge(
        &task, &judging, &judged, &verdict, recalls, &inferred, &timeline,
    );
    let results = judged_as.criteria;
    // Tracking is of a posture commanded: a pipeline that plays no joint script commands none.
    let tracking = graph
        .nodes
        .iter()
        .any(|d| d.spec.kind == "joint-script")
        .then(|| {
            verdict.tracking_summary(if task.script.is_some() {
                "the task's script"
            } else {
                "the home posture"
            })
        });
    let diagnosed = judged_as.diagnostics;
    let all_passed = results.iter().all(|r| r.passed);
    let finished = stopped.is_finished();
    // A simulation gone to NaN or infinity can pass no task, whatever its criteria compute.
    let diverged = verdict.diverged.clone();
    let success = all_passed && missing.is_empty() && finished && diverged.is_none();
    let summary = if let Some(joint) = &diverged {
        format!(
            "failed: the simulation diverged (joint '{joint}' is not a finite number at t = {sim_time_s:.2} s)"
        )
    } else if !finished {
        format!("stopped at t = {sim_time_s:.2} s: {}", stopped.describe())
    } else if !missing.is_empty() {
        format!(
            "not done: task '{}' needs {}, which this build of robotd does not have yet; the robot {} for {:.1} s",
            task.name,
            missing.join(", "),
            if !graph.nodes.iter().any(|d| d.spec.kind == "joint-script") {
                format!("ran pipeline '{}'", graph.name)
            } else if task.script.is_some() {
                "followed the task's script".to_string()
            } else {
                "held its home posture".to_string()
            },
            sim_time_s
        )
    } else if success {
        format!(
            "done: all {} criteria of task '{}' passed",
            results.len(),
            judged_as.task
        )
    } else {
        let failed: Vec<&str> = results
            .iter()
            .filter(|r| !r.passed)
            .map(|r| r.kind.as_str())
            .collect();
        format!("failed: criteria not met: {}", failed.join(", "))
    };
    log.push(
        ticks_run.saturating_sub(1) * tick_us,
        "run-end",
        serde_json::json!({ "success": success, "faults": faults, "stopped": &stopped }),
    );
    let task_figure = task_figure::TaskFigure::of(&timeline);
    let experiment = task
        .experiment
        .as_ref()
        .map(|_| TrialsSummary::of(&trials, prior_releases));
    let learned = learned_slot.and_then(|l| l.lock().ok().and_then(|mut l| l.take()));
    let network = match &world {
        World::Remote(_, _, trips, endpoint) => trips
            .lock()
            .ok()
            .map(|t| brain::NetworkSummary::of(endpoint, &t)),
        World::Local(_) => None,
    };
    let report = RunReport {
        network,
        experiment,
        sessions: Vec::new(),
        table_2_1: Vec::new(),
        learned,
        success,
        robot: spec.name.clone(),
        task: judged_as.task,
        inferred,
        seed: opts.seed,
        fidelity: fidelity.name(),
        sim_time_s,
        resumed_at_s: resumes_at.map(|k| (k * tick_us) as f64 * 1e-6),
        wall_time_s,
        real_time_factor: if wall_time_s > 0.0 {
            (sim_time_s - (first * tick_us) as f64 * 1e-6) / wall_time_s
        } else {
            f64::INFINITY
        },
        missing_parts: missing,
        criteria: results,
        diagnostics: diagnosed,
        faults,
        link: verdict.link.stats(),
        tracking,
        pipeline: graph.name.clone(),
        stopped,
        timeline,
        task_figure,
        stages,
        realtime,
        realtime_setup,
        summary,
    };
    let snapshots = snapshots
        .lock()
        .map(|mut v| std::mem::take(&mut *v))
        .unwrap_or_default();
    Ok(RunOutput {
        report,
        events: log,
        snapshots,
        trials: session_trials,
    })
}

/// How a run was judged: the task whose criteria decided, and their verdicts.
struct Judged {
    task: String,
    criteria: Vec<CriterionResult>,
    diagnostics: Vec<CriterionResult>,
}

/// The criteria that decide a run of `task` judged as `judging` says, from the world's
/// `verdict` and the candidates' (`judged`, in `judging.candidates`' order); on a pipeline that
/// `recalls` its task from memory, with a criterion that memory inferred the task judged.
fn judge(
    task: &crate::task::TaskSpec,
    judging: &Judging,
    judged: &[world::WorldVerdict],
    verdict: &world::WorldVerdict,
    recalls: bool,
    inferred: &Option<timeline::Inference>,
    timeline: &timeline::Timeline,
) -> Judged {
    let is_scene = judging.scene;
    let inferred_name = inferred.as_ref().map(|i| i.task.as_str());
    let describe = |i: &timeline::Inference| {
        let next = i.runner_up.as_ref().map_or(String::new(), |r| {
            format!(
                "; runner-up '{}' (T {:.3}, M {:.2})",
                r.task, r.choice, r.matched
            )
        });
        format!(
            "memory inferred '{}' from {} (T {:.3}, M {:.2}) at {:.2} s{next}",
            i.task,
            i.seen.join(", "),
            i.choice,
            i.matched,
            i.t_s
        )
    };
    let none_inferred = || {
        timeline.last_cannot().map_or_else(
            || "memory inferred no task: it saw nothing it knows a task for".to_string(),
            |c| format!("memory inferred no task: {c}"),
        )
    };
    // The task the run is judged as, and whether memory inferred it.
    let (name, mut criteria, diagnostics) = if !is_scene {
        (
            task.name.clone(),
            verdict.criteria.clone(),
            verdict.diagnostics.clone(),
        )
    } else if let Some(why) = &judging.not_on_table {
        let named = judging.named.clone().unwrap_or_default();
        let c = CriterionResult {
            kind: "named-task-on-table".into(),
            passed: false,
            detail: why.clone(),
        };
        (named, vec![c], Vec::new())
    } else {
        let wanted = judging.named.as_deref().or(inferred_name);
        match wanted.and_then(|w| {
            judging
                .candidates
                .iter()
                .position(|c| c.name == w)
                .map(|i| (w, i))
        }) {
            Some((w, i)) => (
                w.to_string(),
                judged[i].criteria.clone(),
                judged[i].diagnostics.clone(),
            ),
            None => {
                let detail = match inferred {
                    Some(i) => format!(
                        "{}, whose objects are not all on the table to judge it by",
                        describe(i)
                    ),
                    None => none_inferred(),
                };
                let c = CriterionResult {
                    kind: "task-inferred".into(),
                    passed: false,
                    detail,
                };
                (
                    inferred_name.unwrap_or(&task.name).to_string(),
                    vec![c],
                    Vec::new(),
                )
            }
        }
    };
    if recalls && !criteria.iter().any(|c| c.kind == "task-inferred") {
        let c = match inferred {
            Some(i) if i.task == name => CriterionResult {
                kind: "task-inferred".into(),
                passed: true,
                detail: describe(i),
            },
            Some(i) => CriterionResult {
                kind: "task-inferred".into(),
                passed: false,
                detail: format!("{}, not the task '{name}'", describe(i)),
            },
            None => CriterionResult {
                kind: "task-inferred".into(),
                passed: false,
                detail: none_inferred(),
            },
        };
        criteria.insert(0, c);
    }
    Judged {
        task: name,
        criteria,
        diagnostics,
    }
}

/// The run's rerun recording, shared by its tap and the referee's samples.
#[cfg(feature = "rerun")]
type SharedViewer = Option<Arc<Mutex<crate::viewer::rerun::Viewer>>>;
/// Without the feature, nothing (`--rerun` was refused).
#[cfg(not(feature = "rerun"))]
type SharedViewer = Option<std::convert::Infallible>;

/// Opens the rerun recording `sink` (`None` when it asks for none, or when the viewer
/// it names does not answer).
fn open_viewer(
    sink: &Option<crate::viewer::RerunSink>,
    graph: &Graph,
    spec: &crate::robot::RobotSpec,
    task: &crate::task::TaskSpec,
    crr: Option<&nodes::CrrParts>,
) -> Result<SharedViewer, RunError> {
    let Some(sink) = sink else {
        return Ok(None);
    };
    #[cfg(feature = "rerun")]
    {
        let body: Vec<String> = graph
            .nodes
            .iter()
            .filter(|d| d.spec.kind == "body")
            .map(|d| d.name.clone())
            .collect();
        let setup = crate::viewer::rerun::ViewerSetup {
            scene: task.scene.clone(),
            desired_features: crr.map(|c| c.desired.iter().map(|f| [f.x, f.y]).collect()),
            ..crate::viewer::rerun::ViewerSetup::for_robot(spec, &body)
        };
        Ok(crate::viewer::rerun::Viewer::open(sink, setup)
            .map_err(RunError::Rerun)?
            .map(|v| Arc::new(Mutex::new(v))))
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = (sink, graph, spec, task, crr);
        Err(RunError::Rerun(crate::viewer::unavailable()))
    }
}

/// The taps of the run's rerun recording.
fn viewer_taps(viewer: &SharedViewer) -> Vec<Box<dyn crate::runtime::Tap>> {
    #[cfg(feature = "rerun")]
    {
        viewer
            .iter()
            .map(|v| {
                Box::new(crate::viewer::rerun::ViewerTap(v.clone())) as Box<dyn crate::runtime::Tap>
            })
            .collect()
    }
    #[cfg(not(feature = "rerun"))]
    {
        let _ = viewer;
        Vec::new()
    }
}

/// Where a run's world is: simulated in this process, or at the other end of a link.
enum World {
    /// The simulation, shared by the body's node, the experimenter and the referee.
    Local(crate::runtime::SharedBody<SafetyLimits<crate::hardware::SimHardware>>),
    /// The body's process, with the referee's samples it sent, the link's round trips and
    /// the body's endpoint.
    Remote(
        crate::runtime::SharedLink,
        crate::runtime::WorldReports,
        crate::runtime::SharedRoundTrips,
        crate::net::Endpoint,
    ),
}

impl World {
    fn local(
        &self,
    ) -> Option<&crate::runtime::SharedBody<SafetyLimits<crate::hardware::SimHardware>>> {
        match self {
            World::Local(hw) => Some(hw),
            World::Remote(..) => None,
        }
    }
}

/// Checks `[faults]` against the robot's link: CAN faults need a CAN bus, and a dead node must
/// be one of the bus's nodes (else the setting would be ignored without a word).
fn check_faults(spec: &crate::robot::RobotSpec, config: &Config) -> Result<(), RunError> {
    let f = &config.faults;
    match &spec.link {
        crate::robot::LinkSpec::Controller => {
            if !f.dead_nodes.is_empty() || f.drop_rate > 0.0 || f.delay_us > 0 {
                return Err(RunError::Faults(format!(
                    "dead_nodes, drop_rate and delay_us are faults of a CAN bus, and {} has \
                     none (its controller takes joint targets directly)",
                    spec.name
                )));
            }
        }
        crate::robot::LinkSpec::Can { nodes } => {
            let missing: Vec<String> = f
                .dead_nodes
                .iter()
                .filter(|id| !nodes.iter().any(|n| n.id == **id))
                .map(u8::to_string)
                .collect();
            if !missing.is_empty() {
                let ids: Vec<String> = nodes.iter().map(|n| n.id.to_string()).collect();
                return Err(RunError::Faults(format!(
                    "dead_nodes: {} not on {}'s bus, whose nodes are {}",
                    missing.join(", "),
                    spec.name,
                    ids.join(", ")
                )));
            }
        }
    }
    Ok(())
}
