//! `robotd replay DIR`: the brain of a recorded run ([`super::recording`]) run again on the
//! messages its world sent it. The graph is the run's pipeline, its brain's nodes built as
//! `robotd run` builds them from the recorded config, seed and learned state; the world's nodes
//! (the body, the experimenter) are [`ReplayNode`]s publishing what they published. The
//! [`Check`] tap compares every message the brain's nodes publish with the recorded one, and
//! the replay stops at the first that differs. Robots, tasks and pipelines are read from the
//! data root as they are now: a change there shows as a difference, as a change in a part does.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::recording::{RecordingError, RecordingStream, restore_state};
use super::{RunError, load_pipeline, nodes, world};
use crate::clock::Schedule;
use crate::config::Config;
use crate::paths::DataRoot;
use crate::robot::load_robot;
use crate::runtime::replay::{Check, Divergence, Feed, RecordedEnd, ReplayNode};
use crate::runtime::signal::Interrupt;
use crate::runtime::{Lockstep, Node, Phase, Stop};
use crate::task::load_task;

/// How to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Stop at this simulated time (s) instead of the recording's end.
    pub until_s: Option<f64>,
    /// The flag a signal sets to stop the replay.
    pub interrupt: Interrupt,
    /// Log the replay for rerun's viewer.
    pub rerun: Option<crate::viewer::RerunSink>,
}

/// What a replay found.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    /// Whether every message the brain's nodes published came out as recorded, and the run
    /// ended as it did.
    pub same: bool,
    /// The recording's file.
    pub recording: PathBuf,
    /// Robot name.
    pub robot: String,
    /// Task name.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// The pipeline.
    pub pipeline: String,
    /// The nodes replayed from the recording.
    pub replayed_nodes: Vec<String>,
    /// Where the recorded run ended (s).
    pub recorded_until_s: f64,
    /// Where the replay ended (s).
    pub replayed_until_s: f64,
    /// The recorded messages fed to the brain.
    pub fed: usize,
    /// The brain's messages found as recorded.
    pub checked: u64,
    /// The first difference.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub divergence: Option<Divergence>,
    /// Why the replay's run ended.
    pub stopped: Stop,
    /// Wall-clock time (s).
    pub wall_time_s: f64,
    /// Simulated over wall-clock time.
    pub real_time_factor: f64,
    /// One sentence saying what happened.
    pub summary: String,
}

/// Replays the recording in `dir`, with robots, tasks and pipelines from `data`.
pub fn replay(data: &DataRoot, dir: &Path, opts: &ReplayOptions) -> Result<ReplayReport, RunError> {
    let wall = Instant::now();
    let setup = |e: RecordingError| RunError::Setup(e.to_string());
    // Two passes over the file, neither holding it whole: the first checks every message and
    // finds how the run ended; the second feeds the replay.
    let mut scan = RecordingStream::open(dir).map_err(setup)?;
    let state_files = scan.header.state.take();
    let h = scan.header.clone();
    let h = &h;
    let path = scan.path.clone();
    let at = |m: String| RunError::Setup(format!("{}: {m}", path.display()));
    let config: Config = serde_json::from_str::<Config>(&h.config)
        .map_err(|e| at(format!("its config does not read: {e}")))?
        .checked(&format!("{}: the recording's config", path.display()))
        .map_err(|e| RunError::Setup(e.to_string()))?;
    let spec = load_robot(&data.robots(), &h.robot)?;
    let task = load_task(&data.tasks(), &h.task)?;
    let world::Prepared { spec, script } = world::prepare(spec, &task, &config, h.seed)?;
    let mut graph = load_pipeline(data, &h.pipeline)?;
    let (loops, link_loop) =
        super::brain::schedule_loops(&config, h.tick_us, &h.loops, &h.link_loop)
            .map_err(|m| at(format!("the recording {m}")))?;
    graph.check_rates(&loops, link_loop)?;
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let tick_us = schedule.tick_us();
    schedule.skip_to(h.first_tick);
    for n in &h.replayed {
        if !graph.nodes.iter().any(|d| d.name == *n) {
            return Err(at(format!(
                "the recording's node '{n}' is not in pipeline '{}' now",
                graph.name
            )));
        }
    }
    // The first pass: every message fits the robot, and a replayed node's are on its outputs.
    let outputs_of = |node: &str| -> Option<Vec<&str>> {
        let d = graph.nodes.iter().find(|d| d.name == node)?;
        Some(
            d.outputs
                .iter()
                .flatten()
                .map(|&t| graph.topics[t].name.as_str())
                .collect(),
        )
    };
    let replayed_outputs: Vec<(&str, Vec<&str>)> = h
        .replayed
        .iter()
        .filter_map(|n| Some((n.as_str(), outputs_of(n)?)))
        .collect();
    let mut fed = 0;
    let mut i = 0u64;
    while let Some(m) = scan.next_message().map_err(setup)? {
        i += 1;
        m.msg.check_dofs(spec.dof_count()).map_err(|why| {
            at(format!(
                "message {i} (node '{}' on '{}', t = {:.3} s): {why} (robot {})",
                m.node,
                m.topic,
                (m.tick * tick_us) as f64 * 1e-6,
                spec.name,
            ))
        })?;
        if let Some((_, outs)) = replayed_outputs.iter().find(|(n, _)| *n == m.node) {
            if !outs.contains(&m.topic.as_str()) {
                return Err(at(format!(
                    "the recording has node '{}' publish on topic '{}', which none of its \
                     outputs is bound to in pipeline '{}'",
                    m.node, m.topic, graph.name
                )));
            }
            fed += 1;
        }
    }
    let recorded_end = scan
        .end()
        .cloned()
        .ok_or_else(|| at("the recording has no end of its run".into()))?;
    drop(scan);
    let last = recorded_end.last_tick;
    let until = match opts.until_s {
        Some(s) if !(s.is_finite() && s >= 0.0) => {
            return Err(RunError::Setup(format!(
                "--until {s}: must be a time in seconds, at least 0"
            )));
        }
        Some(s) => Some(((s * 1e6) / tick_us as f64).floor() as u64),
        None => None,
    };
    let cut = until.filter(|&u| u < last);
    let end_tick = cut.unwrap_or(last);
    if end_tick < h.first_tick {
        return Err(RunError::Setup(format!(
            "--until {:.3}: before the recorded run began (t = {:.3} s)",
            opts.until_s.unwrap_or(0.0),
            (h.first_tick * tick_us) as f64 * 1e-6
        )));
    }
    // The learned state the run's nodes loaded, in a directory of the replay's own: what they
    // save as they stop goes there, never into the state the run learned into.
    let state = match &state_files {
        Some(files) => {
            let d = TempDir::new().map_err(|e| RunError::Setup(format!("replay: {e}")))?;
            restore_state(d.path(), files).map_err(at)?;
            Some(d)
        }
        None => None,
    };
    let state_dir = state.as_ref().map(|d| d.path().to_path_buf());
    let crr = nodes::crr_parts(data, &config, &spec, &task, state_dir.as_deref(), h.seed)
        .map_err(RunError::Setup)?;
    let parts: nodes::RunParts<crate::hardware::SafetyLimits<crate::hardware::SimHardware>> =
        nodes::RunParts {
            body: None,
            link: link_loop,
            script: script.clone(),
            dofs: spec.dof_count(),
            spec: spec.clone(),
            config: config.clone(),
            data: data.clone(),
            state: state_dir.clone(),
            procedural: None,
            seed: h.seed,
            crr,
        };

    // The second pass: the world's messages feed its replayed nodes; the brain's are what the
    // check expects.
    let replayed = |node: &str| h.replayed.iter().any(|n| n == node);
    let feed = Feed::new(
        Box::new(RecordingStream::open(dir).map_err(setup)?),
        h.replayed.clone(),
        Box::new(move |m| cut.is_none_or(|c| m.tick <= c && m.phase != Phase::Stop)),
    );
    // A replayed node that ended the run ends the replay at the same tick.
    let ended_by = match &recorded_end.stop {
        Stop::Requested { node, why } => Some((node.clone(), RecordedEnd::Requested(why.clone()))),
        Stop::Completed { node, why } => Some((node.clone(), RecordedEnd::Completed(why.clone()))),
        Stop::NodeFailed { node, error } => {
            Some((node.clone(), RecordedEnd::Failed(error.clone())))
        }
        Stop::Finished | Stop::Signal { .. } => None,
    }
    .filter(|(n, _)| replayed(n) && cut.is_none());
    let mut built: Vec<Box<dyn Node>> = Vec::new();
    for d in &graph.nodes {
        if replayed(&d.name) {
            let end = ended_by
                .as_ref()
                .filter(|(n, _)| *n == d.name)
                .map(|(_, e)| (last, e.clone()));
            built.push(Box::new(
                ReplayNode::new(d, &graph, feed.clone(), end).map_err(at)?,
            ));
        } else {
            built.push(nodes::build(d, &parts).map_err(RunError::Setup)?);
        }
    }
    let (check, found) = Check::new(feed, h.replayed.clone(), tick_us);
    let check = if cut.is_some() {
        check.ignoring_stop()
    } else {
        check
    };
    let mut exec = Lockstep::new(graph.clone(), schedule, built).with_tap(Box::new(check));
    let viewer = super::open_viewer(&opts.rerun, &graph, &spec, &task, parts.crr.as_ref())?;
    for tap in super::viewer_taps(&viewer) {
        exec = exec.with_tap(tap);
    }
    let interrupted = || opts.interrupt.signal();
    let stopped = exec.run(end_tick + 1 - h.first_tick, &interrupted, &mut |_, _| {});
    let ran_to = exec.last_tick().map_or(h.first_tick, |t| t.index);
    let mut found = found
        .lock()
        .map_err(|_| RunError::Setup("replay: the check's lock was poisoned".into()))?;
    let signalled = matches!(stopped, Stop::Signal { .. });
    if !signalled {
        found.finish(tick_us);
    }
    // The run must end as it did: at the same tick, for the same reason.
    let recorded_stop = match &recorded_end.stop {
        Stop::Signal { .. } => Stop::Finished,
        s => s.clone(),
    };
    if found.divergence.is_none() && !signalled && cut.is_none() && stopped != recorded_stop {
        found.divergence = Some(Divergence {
            tick: ran_to,
            t_s: (ran_to * tick_us) as f64 * 1e-6,
            phase: Phase::Process,
            node: match &stopped {
                Stop::Requested { node, .. }
                | Stop::Completed { node, .. }
                | Stop::NodeFailed { node, .. } => node.clone(),
                _ => "(the run)".into(),
            },
            topic: "(the run's end)".into(),
            recorded: Some(format!(
                "at t = {:.4} s: {}",
                (last * tick_us) as f64 * 1e-6,
                recorded_end.stop.describe()
            )),
            replayed: Some(stopped.describe()),
        });
    }
    let divergence = found.divergence.clone();
    let checked = found.checked;
    drop(found);
    drop(state);
    #[cfg(feature = "rerun")]
    if let Some(v) = &viewer
        && let Ok(v) = v.lock()
    {
        v.flush();
    }
    let wall_time_s = wall.elapsed().as_secs_f64();
    let replayed_until_s = (ran_to * tick_us) as f64 * 1e-6;
    let simulated = replayed_until_s - (h.first_tick * tick_us) as f64 * 1e-6;
    let same = divergence.is_none() && !signalled;
    let summary = match (&divergence, signalled) {
        (Some(d), _) => format!(
            "diverged at t = {:.4} s: node '{}' on '{}' is not what was recorded ({checked} messages matched before it)",
            d.t_s, d.node, d.topic
        ),
        (None, true) => format!(
            "interrupted at t = {replayed_until_s:.3} s ({}), {checked} messages matched so far",
            stopped.describe()
        ),
        (None, false) => format!(
            "same: all {checked} messages of the brain's nodes came out as recorded, to t = {replayed_until_s:.3} s{}",
            if cut.is_some() { " (--until)" } else { "" }
        ),
    };
    Ok(ReplayReport {
        same,
        recording: path.clone(),
        robot: h.robot.clone(),
        task: h.task.clone(),
        seed: h.seed,
        pipeline: graph.name.clone(),
        replayed_nodes: h.replayed.clone(),
        recorded_until_s: (last * tick_us) as f64 * 1e-6,
        replayed_until_s,
        fed,
        checked,
        divergence,
        stopped,
        wall_time_s,
        real_time_factor: if wall_time_s > 0.0 {
            simulated / wall_time_s
        } else {
            f64::INFINITY
        },
        summary,
    })
}

/// A directory of the replay's own, removed when it is dropped.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> std::io::Result<Self> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let p =
            std::env::temp_dir().join(format!("robotd-replay-{}-{nanos:09}", std::process::id()));
        std::fs::create_dir_all(&p)?;
        Ok(Self(p))
    }

    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
