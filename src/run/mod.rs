//! Running a task on a simulated robot: the loop that wires the schedule, the body and (as they
//! are built) the brain's parts; the scoring of the task's success criteria on the simulator's
//! truth; the event log and the report.
//!
//! Until the cognitive pipelines exist, the brain's part of a run is the task's scripted joint
//! trajectory (or holding the home posture), and a task that needs a part this build lacks is
//! reported as not done, with the parts it lacks named.

mod criteria;
mod events;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::Serialize;

pub use criteria::CriterionResult;
pub use events::EventLog;

use crate::clock::{JitterReport, LoopKind, Pacer, Schedule};
use crate::config::Config;
use crate::hardware::sim::{SimBuilder, SimTruth};
use crate::hardware::{Hardware, JointTarget, LinkStats, SafetyLimits};
use crate::paths::DataRoot;
use crate::robot::{Fidelity, RobotError, load_robot};
use crate::task::{ResolvedScript, TaskError, load_task};

/// What to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Robot name.
    pub robot: String,
    /// Task name.
    pub task: String,
    /// Seed of every random draw.
    pub seed: u64,
    /// Pace to the wall clock and measure loop jitter.
    pub realtime: bool,
    /// Simulated duration (s); the task's own when `None`.
    pub duration_s: Option<f64>,
    /// Fidelity override (else the config's choice).
    pub fidelity: Option<Fidelity>,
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
}

/// The result of a run.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// Whether the task was done: every criterion passed and no needed part is missing.
    pub success: bool,
    /// Robot name.
    pub robot: String,
    /// Task name.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// Simulation fidelity.
    pub fidelity: &'static str,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
    /// Simulated over wall-clock time.
    pub real_time_factor: f64,
    /// Parts the task needs that this build lacks.
    pub missing_parts: Vec<&'static str>,
    /// Each success criterion.
    pub criteria: Vec<CriterionResult>,
    /// Fault events during the run.
    pub faults: usize,
    /// Link traffic.
    pub link: LinkStats,
    /// Tracking of the scripted (or held) joint positions.
    pub tracking: TrackingSummary,
    /// Loop jitter with `--realtime`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime: Option<Vec<JitterReport>>,
    /// Scheduler and memory setup with `--realtime`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub realtime_setup: Option<crate::clock::RealtimeSetup>,
    /// One sentence saying what happened.
    pub summary: String,
}

/// A finished run: the report and the event log.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The report.
    pub report: RunReport,
    /// The event log (JSON lines).
    pub events: EventLog,
}

#[derive(Serialize)]
struct StartEvent<'a> {
    robot: &'a str,
    task: &'a str,
    seed: u64,
    fidelity: &'a str,
    dofs: usize,
}

#[derive(Serialize)]
struct StateEvent<'a> {
    /// True joint positions (rad).
    q: &'a [f64],
    /// Scene objects' positions (m), by name.
    objects: std::collections::BTreeMap<&'a str, [f64; 3]>,
}

/// Runs `opts` with `config`, finding robots and tasks under `data`.
pub fn run_task(
    data: &DataRoot,
    config: &Config,
    opts: &RunOptions,
) -> Result<RunOutput, RunError> {
    let spec = load_robot(&data.robots(), &opts.robot)?;
    let task = load_task(&data.tasks(), &opts.task)?;
    if !task.robots.iter().any(|r| r == &spec.name) {
        return Err(RunError::WrongRobot {
            task: task.name.clone(),
            robot: spec.name.clone(),
            allowed: task.robots.clone(),
        });
    }
    let duration_s = opts.duration_s.unwrap_or(task.duration_s);
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0) {
        return Err(RunError::Duration(duration_s));
    }
    let script = match &task.script {
        Some(s) => s
            .resolve(&spec.model, &spec.home)
            .map_err(|message| RunError::Script {
                path: task.path.clone(),
                message,
            })?,
        None => ResolvedScript::hold(&spec.home),
    };
    let missing: Vec<&'static str> = task.missing_parts().iter().map(|p| p.name()).collect();

    let mut builder = SimBuilder::new(spec.clone(), config)
        .scene(&task.scene)
        .seed(opts.seed);
    if let Some(f) = opts.fidelity {
        builder = builder.fidelity(f);
    }
    let sim = builder.build();
    let fidelity = sim.fidelity();
    let loops = sim.schedule_loops(config);
    let link_loop = sim.link_loop();
    let mut hw = SafetyLimits::new(sim);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let tick_us = schedule.tick_us();
    let ticks = ((duration_s * 1e6) / tick_us as f64).round() as u64;
    let realtime_setup = opts.realtime.then(|| {
        let s = crate::clock::elevate_for_realtime(config.realtime.fifo_priority);
        for n in &s.notes {
            tracing::warn!("realtime: {n}");
        }
        s
    });
    let mut pacer = opts
        .realtime
        .then(|| Pacer::new(Duration::from_micros(config.realtime.spin_us), &loops));

    let n = spec.dof_count();
    let mut log = EventLog::default();
    log.push(
        0,
        "run-start",
        StartEvent {
            robot: &spec.name,
            task: &task.name,
            seed: opts.seed,
            fidelity: fidelity.name(),
            dofs: n,
        },
    );
    let mut scorer = criteria::Scorer::new(&task.success, &spec, &script);
    let mut reference = vec![0.0; n];
    let mut targets = vec![None; n];
    let sample_every = config.run.state_sample_ms * 1000;
    let progress_every = (config.run.progress_every_s * 1e6) as u64;
    let mut faults = 0usize;
    let wall = Instant::now();

    for _ in 0..=ticks {
        let tick = schedule.next_tick();
        if let Some(p) = pacer.as_mut() {
            p.wait(&tick);
        }
        let t = tick.now.secs();
        if tick.fires(link_loop) {
            script.at(t, &mut reference);
            for (tg, &r) in targets.iter_mut().zip(&reference) {
                *tg = Some(JointTarget::Position(r));
            }
            if let Err(e) = hw.command(&targets) {
                log.push(
                    tick.now.us(),
                    "command-rejected",
                    serde_json::json!({ "why": e.to_string() }),
                );
            }
        }
        hw.step(&tick);
        if tick.fires(link_loop) || tick.fires(LoopKind::Camera) {
            for f in hw.drain_faults() {
                faults += 1;
                tracing::warn!(t_s = f.t_us as f64 * 1e-6, fault = ?f.fault, "fault");
                log.push(f.t_us, "fault", &f.fault);
            }
        }
        scorer.observe(&tick, &hw);
        if tick.now.us() % sample_every == 0 {
            let objects = task
                .scene
                .objects
                .iter()
                .filter_map(|o| {
                    let p = hw.object_pose(&o.name)?.translation.vector;
                    Some((o.name.as_str(), [p.x, p.y, p.z]))
                })
                .collect();
            log.push(
                tick.now.us(),
                "state",
                StateEvent {
                    q: hw.true_positions(),
                    objects,
                },
            );
        }
        if progress_every > 0 && tick.now.us() > 0 && tick.now.us() % progress_every == 0 {
            let w = wall.elapsed().as_secs_f64();
            tracing::info!(
                "t = {:.1} s of {:.1} s ({:.1}x real time)",
                t,
                duration_s,
                if w > 0.0 { t / w } else { f64::INFINITY }
            );
        }
    }
    for f in hw.drain_faults() {
        faults += 1;
        log.push(f.t_us, "fault", &f.fault);
    }
    let sim_time_s = ticks as f64 * tick_us as f64 * 1e-6;
    let wall_time_s = wall.elapsed().as_secs_f64();
    let (results, tracking) = scorer.finish(&hw, faults);
    let all_passed = results.iter().all(|r| r.passed);
    let success = all_passed && missing.is_empty();
    let summary = if !missing.is_empty() {
        format!(
            "not done: task '{}' needs {}, which this build of robotd does not have yet; the robot {} for {:.1} s",
            task.name,
            missing.join(", "),
            if task.script.is_some() {
                "followed the task's script"
            } else {
                "held its home posture"
            },
            sim_time_s
        )
    } else if success {
        format!(
            "done: all {} criteria of task '{}' passed",
            results.len(),
            task.name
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
        ticks * tick_us,
        "run-end",
        serde_json::json!({ "success": success, "faults": faults }),
    );
    let report = RunReport {
        success,
        robot: spec.name.clone(),
        task: task.name.clone(),
        seed: opts.seed,
        fidelity: fidelity.name(),
        sim_time_s,
        wall_time_s,
        real_time_factor: if wall_time_s > 0.0 {
            sim_time_s / wall_time_s
        } else {
            f64::INFINITY
        },
        missing_parts: missing,
        criteria: results,
        faults,
        link: hw.link_stats(),
        tracking,
        realtime: pacer.map(|p| p.report()),
        realtime_setup,
        summary,
    };
    Ok(RunOutput {
        report,
        events: log,
    })
}
