//! `robotd run`: run a task on a simulated robot, on the robot's pipeline, and report whether it
//! was done.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use robotd::robot::Fidelity;
use robotd::run::lessons::teach_if_untaught;
use robotd::run::{RunOptions, RunReport, frames, run_task, task_figure};
use robotd::runtime::Stop;
use robotd::runtime::signal::{self, Interrupt};

use super::{ConfigArgs, Context, EXIT_BAD_INPUT, EXIT_TASK_FAILED, Failure, bad_input};

/// The simulation's fidelity on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum FidelityArg {
    /// Actuator model per joint posing kinematic links.
    Actuator,
    /// Full multibody dynamics in rapier.
    FullDynamics,
}

/// Arguments of `robotd run`.
#[derive(Debug, Args)]
#[command(
    after_help = "The run is lockstep (as fast as the CPU allows) and deterministic: the \
    same seed, config and files give the same event log byte for byte. --realtime paces the \
    schedule to the wall clock (nodes as tokio tasks) and reports each node's lateness.\n\n\
    The nodes and topics come from the robot's pipeline (pipelines/<name>.toml; see `robotd \
    graph`). Ctrl-C, SIGTERM or SIGHUP stop the run cleanly: the nodes stop, the report and \
    event log are written, and robotd exits 130 (SIGINT), 143 (SIGTERM) or 129 (SIGHUP).\n\n\
    --body tcp/HOST:PORT runs the brain here and the body in `robotd body` there: the brain \
    drives the tick, and in lockstep the event log is the one a single process writes. \
    If the body falls silent for [network] silence_cycles link cycles, the run ends with a \
    report and exit 1. If the brain falls silent, the body holds every joint where it is; \
    `--body E --resume` takes that held world over at its time.\n\n\
    --record DIR keeps every message for `robotd replay DIR`, which runs the brain again on \
    what its world sent and says whether every decision came out the same.\n\n\
    Exit status: 0 the task was done, 1 it ran but was not done, 2 bad input."
)]
pub struct RunArgs {
    /// Robot name (see `robotd robots`).
    #[arg(long)]
    pub robot: String,
    /// Task name (see `robotd tasks`): its scene, and its criteria judge the run. With
    /// --scene, the task memory must infer in that scene.
    #[arg(long, required_unless_present = "scene")]
    pub task: Option<String>,
    /// A scene file to run instead of a task's ([scene], and [start], duration_s): with no
    /// --task, the robot infers the task from what it sees, and the run is judged by that
    /// task's criteria, bound to the scene's objects by class.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Seed of every random draw (object placement, frame losses).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Pace to the wall clock and report each node's lateness (p50, p99, max) and missed
    /// periods.
    #[arg(long)]
    pub realtime: bool,
    /// Simulated seconds to run (default: the task's duration).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Simulation fidelity (default: sim.fidelity in the config).
    #[arg(long, value_enum)]
    pub fidelity: Option<FidelityArg>,
    /// The pipeline to run (default: the robot's; see `robotd graph`).
    #[arg(long, value_name = "NAME")]
    pub pipeline: Option<String>,
    /// Write events.jsonl and report.json into this directory, with the figures: Fig. 7's
    /// timeline and the camera's views for the iOA's tasks, the learning curve (learning.png)
    /// for CRR's experiments.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Print the report as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Run the brain against the body of `robotd body` at this endpoint (tcp/HOST:PORT)
    /// instead of simulating the world here: same nodes, same event log, the body's topics on
    /// the network as robotd/<robot>/<topic>.
    #[arg(long, value_name = "ENDPOINT")]
    pub body: Option<String>,
    /// With --body: the credentials to present, a file whose first line is user:password.
    #[arg(long, value_name = "FILE", requires = "body")]
    pub auth: Option<PathBuf>,
    /// With --body: take over the world the body holds after a safe hold (its last brain
    /// fell silent), at the body's time, instead of starting a new one. Give the same task,
    /// seed and pipeline as the brain that fell silent; the run goes on to the task's end.
    #[arg(long, requires = "body")]
    pub resume: bool,
    /// Record every message of every topic into DIR/recording.cbor.gz (with the config and the
    /// learned state the brain's nodes loaded), for `robotd replay DIR`. Lockstep runs only.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Write a rerun recording of the run to FILE (.rrd; open it with `rerun FILE`): the robot,
    /// the camera with what was seen, the gaze, the behaviour chosen with every E(b), on the
    /// simulation's timeline. Needs a build with the feature `rerun`.
    #[arg(long, value_name = "FILE", conflicts_with = "rerun_connect")]
    pub rerun: Option<PathBuf>,
    /// Stream the same live to a rerun viewer listening at URL (rerun's default is
    /// rerun+http://127.0.0.1:9876/proxy). A viewer that does not answer is a warning.
    #[arg(long, value_name = "URL")]
    pub rerun_connect: Option<String>,
}

/// Runs `robotd run`.
pub fn run(ctx: &Context, a: &RunArgs) -> Result<u8, Failure> {
    let data = &ctx.data;
    let config = a.cfg.load()?;
    // One run writes a report directory at a time: a second is refused before it starts.
    let _report_held = match &a.report {
        Some(dir) => Some(
            robotd::persist::DirLock::hold(dir, robotd::persist::WhenHeld::Refuse)
                .map_err(|e| bad_input(format!("--report {}: {e}", dir.display())))?,
        ),
        None => None,
    };
    let interrupt = Interrupt::install()
        .map_err(|e| bad_input(format!("run: cannot install the signal handlers: {e}")))?;
    let body = match &a.body {
        Some(e) => Some(robotd::run::RemoteBody {
            endpoint: robotd::net::Endpoint::parse(e)
                .map_err(|e| bad_input(format!("--body: {e}")))?,
            auth: a
                .auth
                .as_deref()
                .map(robotd::net::LinkAuth::load)
                .transpose()
                .map_err(bad_input)?,
            resume: a.resume,
        }),
        None => None,
    };
    let mut opts = RunOptions {
        body,
        seed: a.seed,
        realtime: a.realtime,
        duration_s: a.duration,
        fidelity: a.fidelity.map(|f| match f {
            FidelityArg::Actuator => Fidelity::Actuator,
            FidelityArg::FullDynamics => Fidelity::FullDynamics,
        }),
        pipeline: a.pipeline.clone(),
        interrupt,
        state: Some(ctx.state.clone()),
        frames: a.report.is_some(),
        record: a.record.clone(),
        rerun: rerun_sink(a.rerun.as_ref(), a.rerun_connect.as_ref()),
        task: a.task.clone(),
        scene: a.scene.clone(),
        ..RunOptions::new(&a.robot, "")
    };
    // The robot arrives taught: on a state directory with no procedural memory, a run that
    // recalls its task from memory first learns every task's demonstration.
    let failed = |e: robotd::run::RunError| bad_input(format!("run: {e}"));
    if robotd::run::needs_procedural_memory(data, &opts).map_err(failed)?
        && let Some(first) = teach_if_untaught(data, &config.memory.procedural, &ctx.state)
            .map_err(|e| bad_input(format!("run: learning the tasks' demonstrations: {e}")))?
    {
        outln!("robotd run: {}", first.describe());
        if first.saved.is_err() {
            opts.procedural = Some(first.memory);
        }
    }
    tracing::info!(
        robot = %opts.robot,
        task = opts.task.as_deref().unwrap_or("(inferred from the scene)"),
        seed = opts.seed,
        "run starting"
    );
    let out = run_task(data, &config, &opts).map_err(|e| bad_input(format!("run: {e}")))?;
    let mut drawn = Vec::new();
    if let Some(dir) = &a.report {
        let write = |name: &str, bytes: &[u8]| {
            robotd::persist::write_atomic(&dir.join(name), bytes).map_err(|e| Failure {
                code: EXIT_BAD_INPUT,
                message: format!("--report {}: cannot write {name}: {e}", dir.display()),
            })
        };
        write("events.jsonl", out.events.bytes())?;
        let json = serde_json::to_vec_pretty(&out.report).map_err(bad_input)?;
        write("report.json", &json)?;
        let figures = |e: String| Failure {
            code: EXIT_BAD_INPUT,
            message: format!("--report {}: cannot draw the figures: {e}", dir.display()),
        };
        if let Some(f) = &out.report.task_figure {
            task_figure::write_task_figure(&dir.join("fig7.png"), f).map_err(figures)?;
            drawn.push("fig7.png".to_string());
        }
        for f in frames::write_frames(dir, &out.snapshots).map_err(figures)? {
            drawn.extend(f.file_name().map(|n| n.to_string_lossy().into_owned()));
        }
        if learning_curve(&dir.join("learning.png"), &out.report).map_err(figures)? {
            drawn.push("learning.png".to_string());
        }
        drawn.extend(crr_learning(dir, &out.report).map_err(figures)?);
    }
    print_report(&out.report)?;
    if let (Some(dir), false) = (&a.report, drawn.is_empty()) {
        outln!("  figures in {}: {}", dir.display(), drawn.join(", "));
    }
    if let Some(dir) = &a.record {
        outln!(
            "  recorded in {}: `robotd replay {}` runs the brain again on it",
            dir.join(robotd::run::recording::FILE).display(),
            dir.display()
        );
    }
    if a.json {
        outln!("{}", serde_json::to_string(&out.report).map_err(bad_input)?);
    }
    Ok(match out.report.stopped {
        Stop::Signal { signal: sig } => signal::exit_code(sig),
        _ if out.report.success => 0,
        _ => EXIT_TASK_FAILED,
    })
}

/// The rerun recording `--rerun FILE` or `--rerun-connect URL` asks for.
pub fn rerun_sink(
    file: Option<&PathBuf>,
    url: Option<&String>,
) -> Option<robotd::viewer::RerunSink> {
    use robotd::viewer::RerunSink;
    file.map(|f| RerunSink::File(f.clone()))
        .or_else(|| url.map(|u| RerunSink::Connect(u.clone())))
}

/// Draws the learning curve of a run with the experimenter's trials; `false` for a run
/// without.
fn learning_curve(path: &std::path::Path, r: &RunReport) -> Result<bool, String> {
    let learned = robotd::task::SessionPolicy::Learned;
    let sessions: Vec<(
        robotd::task::SessionPolicy,
        &[robotd::run::experimenter::TrialVerdict],
    )> = if r.sessions.is_empty() {
        r.experiment
            .iter()
            .map(|e| (learned, e.trial_log.as_slice()))
            .collect()
    } else {
        r.sessions
            .iter()
            .map(|s| (s.policy, s.trials.trial_log.as_slice()))
            .collect()
    };
    if sessions
        .iter()
        .all(|(_, t)| t.iter().all(|v| v.unseen.is_some()))
    {
        return Ok(false);
    }
    robotd::run::sessions::write_learning_curve(
        path,
        &format!("{} on {}: the experimenter's trials", r.task, r.robot),
        &sessions,
    )?;
    Ok(true)
}

/// How a CRR run learned, into `dir`: the trials as CSV, the release decisions' Q-values over
/// the trials, Tables 2.1 and 2.2 beside the paper's. The files written.
fn crr_learning(dir: &std::path::Path, r: &RunReport) -> Result<Vec<String>, String> {
    use robotd::run::learning;
    let mut written = Vec::new();
    if let Some(e) = r.experiment.as_ref().filter(|e| !e.trial_log.is_empty()) {
        learning::write_trials_csv(&dir.join("learning.csv"), &e.trial_log)?;
        written.push("learning.csv".to_string());
    }
    if let Some(l) = r.learned.as_ref().filter(|l| !l.q_by_trial.is_empty()) {
        learning::write_release_q(&dir.join("release-q.csv"), &dir.join("release-q.png"), l)?;
        written.extend(["release-q.csv".to_string(), "release-q.png".to_string()]);
    }
    let tables = learning::tables_beside_paper(&r.table_2_1, r.learned.as_ref());
    if !tables.is_empty() {
        let p = dir.join("tables.md");
        std::fs::write(&p, tables).map_err(|e| format!("{}: {e}", p.display()))?;
        written.push("tables.md".to_string());
    }
    Ok(written)
}

/// The experimenter's trials: each session's, Table 2.1, Table 2.2.
fn print_trials(r: &RunReport) -> Result<(), Failure> {
    if let Some(e) = &r.experiment {
        outln!(
            "  trials: {} of {} rewarded ({:.2}), {:.2} in the first {}{}{}",
            e.successes,
            e.trials,
            e.success_rate,
            e.early_success_rate,
            robotd::run::EARLY_TRIALS,
            if e.unseen > 0 {
                format!("; {} with the ball out of view, not counted", e.unseen)
            } else {
                String::new()
            },
            if r.sessions.is_empty() {
                ""
            } else {
                " (the learned policy's sessions)"
            }
        );
        for v in e.trial_log.iter().filter(|v| v.unseen.is_some()) {
            outln!(
                "    trial {}: not counted, the robot reports: {}",
                v.trial,
                v.unseen.as_deref().unwrap_or_default()
            );
        }
    }
    for s in &r.sessions {
        outln!(
            "  session {} / {}: {} of {} rewarded ({:.2}), simulated {:.1} s",
            s.case,
            s.policy.name(),
            s.trials.successes,
            s.trials.trials,
            s.trials.success_rate,
            s.sim_time_s
        );
    }
    if !r.table_2_1.is_empty() {
        outln!("  Table 2.1 (embodied; the paper's in brackets):");
        outln!("    Test   RL-S         RL-C          R-S          R-C");
        for c in &r.table_2_1 {
            let p = robotd::run::learning::PAPER_TABLE_2_1
                .iter()
                .find(|p| p.0 == c.case);
            let paper = |f: &dyn Fn(&robotd::run::learning::Es1Row) -> String| {
                p.map_or_else(|| "(-)".to_string(), |p| format!("({})", f(p)))
            };
            outln!(
                "    {:<6} {:>4} {:<6} {:>6.2} {:<6} {:>5} {:<6} {:>6.2} {:<6}",
                c.case,
                c.rl_successes,
                paper(&|p| p.1.to_string()),
                c.rl_rate,
                paper(&|p| format!("{:.2}", p.2)),
                c.random_successes,
                paper(&|p| p.3.to_string()),
                c.random_rate,
                paper(&|p| format!("{:.2}", p.4)),
            );
        }
    }
    if let Some(l) = &r.learned {
        for (k, p) in l.containers_seen.iter().enumerate() {
            if let Some([x, y, _]) = p {
                outln!(
                    "  container {} seen by the eye at ({x:.3}, {y:.3}) m",
                    k + 1
                );
            }
        }
    }
    // Table 2.2 once a labelled decision was made (ES2's release decisions).
    if let Some(l) = r
        .learned
        .as_ref()
        .filter(|l| l.decisions.iter().any(|d| d.frequency > 0))
    {
        outln!("  Table 2.2 (embodied; the paper's in brackets, on its own reward scale):");
        outln!(
            "    {:<24} {:>14}  {:>20}",
            "Action",
            "Frequency",
            "Q-value"
        );
        for d in &l.decisions {
            let p = robotd::run::learning::PAPER_TABLE_2_2
                .iter()
                .find(|p| p.0 == d.action);
            let (pf, pq) = p.map_or(("-".to_string(), "-".to_string()), |p| {
                (p.1.to_string(), format!("{:.4}", p.2))
            });
            outln!(
                "    {:<24} {:>9} ({pf:>2})  {:>9.4} ({pq:>7})",
                d.action,
                d.frequency,
                d.q
            );
        }
    }
    Ok(())
}

fn print_report(r: &RunReport) -> Result<(), Failure> {
    outln!(
        "robotd run: {} / {} (seed {}, {} fidelity, pipeline {})",
        r.robot,
        r.task,
        r.seed,
        r.fidelity,
        r.pipeline
    );
    match r.resumed_at_s {
        Some(from) => outln!(
            "  resumed the body's held world at t = {:.2} s; simulated to {:.2} s in {:.2} s ({:.1}x real time)",
            from,
            r.sim_time_s,
            r.wall_time_s,
            r.real_time_factor
        ),
        None => outln!(
            "  simulated {:.2} s in {:.2} s ({:.1}x real time)",
            r.sim_time_s,
            r.wall_time_s,
            r.real_time_factor
        ),
    }
    if let Some(t) = &r.tracking {
        outln!(
            "  tracking of {}: largest error {:.4} rad ({}), rms {:.5} rad",
            t.reference,
            t.max_error_rad,
            t.worst_joint,
            t.rms_error_rad
        );
    }
    if let Some(i) = &r.inferred {
        outln!(
            "  inferred task: {} from {} (F3 T = {:.3}, M = {:.2}, at {:.2} s){}",
            i.task,
            i.seen.join(", "),
            i.choice,
            i.matched,
            i.t_s,
            i.runner_up.as_ref().map_or(String::new(), |u| format!(
                "; runner-up {} (T = {:.3}, M = {:.2})",
                u.task, u.choice, u.matched
            ))
        );
    }
    for c in &r.timeline.recalls {
        match &c.cannot {
            Some(why) => outln!("  memory at {:.2} s: {why}", c.t_s),
            None => outln!(
                "  memory at {:.2} s recalled {}: {}",
                c.t_s,
                c.task,
                c.procedures.join(", ")
            ),
        }
    }
    if !r.timeline.behaviours.is_empty() {
        let spans: Vec<String> = r
            .timeline
            .behaviours
            .iter()
            .map(|b| format!("{} {:.2} s ({})", b.behaviour, b.t_s, b.procedure))
            .collect();
        outln!("  behaviours chosen: {}", spans.join(", "));
    }
    for e in &r.timeline.executed {
        let state = match e.state {
            robotd::msg::BehaviourState::Running => "began",
            robotd::msg::BehaviourState::Done => "done",
            robotd::msg::BehaviourState::Failed => "FAILED",
        };
        outln!(
            "  {:>6.2} s {} ({}) {state}: {}",
            e.t_s,
            e.behaviour,
            e.procedure,
            e.detail
        );
    }
    let l = &r.link;
    if l.kind == "can" {
        outln!(
            "  CAN: {} cycles, bus load mean {:.1} % / max {:.1} %, {} frames, {} lost",
            l.cycles,
            100.0 * l.bus_load_mean,
            100.0 * l.bus_load_max,
            l.frames,
            l.dropped
        );
    } else {
        outln!("  controller link: {} cycles", l.cycles);
    }
    if let Some(n) = &r.network {
        outln!(
            "  body at {}: {} round trips for {} ticks ({:.1} ticks each), round trip p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            n.body,
            n.round_trips,
            n.ticks,
            n.ticks as f64 / n.round_trips.max(1) as f64,
            n.p50_ms,
            n.p99_ms,
            n.max_ms
        );
    }
    if let Some(s) = &r.realtime_setup {
        outln!(
            "  realtime: SCHED_FIFO priority {}, memory {}",
            s.fifo_priority,
            if s.memory_locked {
                "locked"
            } else {
                "not locked"
            }
        );
    }
    if let Some(j) = &r.realtime {
        outln!("  node lateness (us):");
        for x in j {
            outln!(
                "    {:<12} {:<10} p50 {:>6.0}  p99 {:>6.0}  max {:>6.0}  missed {} of {}",
                x.node,
                x.rate,
                x.p50_us,
                x.p99_us,
                x.max_us,
                x.missed,
                x.activations
            );
        }
    }
    if !r.stages.is_empty() {
        let parts: Vec<String> = r
            .stages
            .iter()
            .filter(|s| s.share >= 0.005)
            .map(|s| format!("{} {:.0} %", s.stage, 100.0 * s.share))
            .collect();
        outln!("  wall time by stage: {}", parts.join(", "));
    }
    print_trials(r)?;
    outln!("  faults: {}", r.faults);
    let verdicts =
        |title: &str, list: &[robotd::run::criteria::CriterionResult], marks: [&str; 2]| {
            outln!("  {title}:");
            for c in list {
                let mark = if c.passed { marks[0] } else { marks[1] };
                outln!("    {mark} {:<24} {}", c.kind, c.detail);
            }
            Ok::<(), Failure>(())
        };
    verdicts("criteria", &r.criteria, ["PASS", "FAIL"])?;
    if !r.diagnostics.is_empty() {
        verdicts(
            "diagnostics (reported, not deciding)",
            &r.diagnostics,
            ["yes ", "no  "],
        )?;
    }
    outln!("  {}", r.summary);
    Ok(())
}
