//! The world of a run: the simulated robot in its task's scene, and the referee that scores it
//! on the simulator's truth. In one process the run holds both; split across the network
//! (`robotd body`), the body's process does, and sends the brain the referee's samples and
//! verdict ([`StateSample`], [`WorldVerdict`]): the brain's nodes never see them.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::criteria::{self, CriterionResult, SessionTrials};
use super::experimenter::TrialVerdict;
use super::{RunError, TrackingSummary};
use crate::clock::Tick;
use crate::config::Config;
use crate::hardware::{Hardware, LinkStats, SimBuilder, SimHardware, SimTruth, SimWallTimes};
use crate::robot::{Fidelity, RobotSpec};
use crate::task::{ResolvedScript, TaskSpec};

/// A task made ready for a robot: the robot with its start pose drawn from the seed, and the
/// script its joints are scored against.
pub struct Prepared {
    /// The robot, at its drawn start pose.
    pub spec: RobotSpec,
    /// The task's script (or the home posture, held).
    pub script: ResolvedScript,
}

/// Checks `task` against `spec` and draws the start pose from `seed`.
pub fn prepare(
    mut spec: RobotSpec,
    task: &TaskSpec,
    config: &Config,
    seed: u64,
) -> Result<Prepared, RunError> {
    if !task.robots.iter().any(|r| r == &spec.name) {
        return Err(RunError::WrongRobot {
            task: task.name.clone(),
            robot: spec.name.clone(),
            allowed: task.robots.clone(),
        });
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
    super::check_faults(&spec, config)?;
    if let Some(start) = &task.start {
        spec.base_pose = start.draw(&spec.base_pose, seed);
    }
    Ok(Prepared { spec, script })
}

/// Gives each of the report's snapshots taken since the last tick its view from `camera`: the
/// robot at the table at that moment, rendered from the simulation (Fig. 8's top row).
pub fn witness(
    hw: &crate::hardware::SafetyLimits<SimHardware>,
    camera: &super::frames::WitnessCamera,
    snapshots: &super::frames::Snapshots,
    seed: u64,
) {
    let Ok(mut shots) = snapshots.lock() else {
        return;
    };
    for s in shots.iter_mut().filter(|s| s.witness.is_none()) {
        s.witness = Some(hw.inner().render_view(
            &camera.pose,
            &camera.intrinsics,
            &crate::hardware::CameraNoise::default(),
            seed,
        ));
    }
}

/// The simulation of `task`'s world for `spec` (already [`prepare`]d).
pub fn build_sim(
    spec: &RobotSpec,
    task: &TaskSpec,
    config: &Config,
    seed: u64,
    fidelity: Option<Fidelity>,
) -> SimHardware {
    let mut builder = SimBuilder::new(spec.clone(), config)
        .scene(&task.scene)
        .seed(seed)
        // CRR's eye is read as its visuomotor module reads it (and as its goal image was taught).
        .camera_binning(if task.experiment.is_some() {
            config.visuomotor.binning
        } else {
            config.run.camera_binning
        });
    if let Some(f) = fidelity {
        builder = builder.fidelity(f);
    }
    if task.experiment.is_some() {
        builder = builder.camera_noise(crate::crr::servo::eye_noise());
    }
    builder.build()
}

/// A sample of the world's truth in the event log (`"event":"state"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateSample {
    /// True joint positions (rad).
    pub q: Vec<f64>,
    /// Scene objects' positions (m), by name.
    pub objects: BTreeMap<String, [f64; 3]>,
    /// The walking base's true pose, x, y, z (m) and heading (rad), for a body that walks.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base: Option<[f64; 4]>,
}

/// How closely the joints followed the script, as the referee measured it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    pub max_error_rad: f64,
    pub rms_error_rad: f64,
    pub worst_joint: String,
}

/// [`LinkStats`] as the verdict carries them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinkTraffic {
    pub kind: String,
    pub cycles: u64,
    pub frames: u64,
    pub dropped: u64,
    pub bus_load_mean: f64,
    pub bus_load_max: f64,
    pub bits_max: u64,
}

impl LinkTraffic {
    /// The traffic of `s`.
    pub fn of(s: &LinkStats) -> Self {
        Self {
            kind: s.kind.to_owned(),
            cycles: s.cycles,
            frames: s.frames,
            dropped: s.dropped,
            bus_load_mean: s.bus_load_mean,
            bus_load_max: s.bus_load_max,
            bits_max: s.bits_max,
        }
    }

    /// The stats again (a kind no backend writes reads as "unknown").
    pub fn stats(&self) -> LinkStats {
        LinkStats {
            kind: ["can", "controller"]
                .into_iter()
                .find(|k| *k == self.kind)
                .unwrap_or("unknown"),
            cycles: self.cycles,
            frames: self.frames,
            dropped: self.dropped,
            bus_load_mean: self.bus_load_mean,
            bus_load_max: self.bus_load_max,
            bits_max: self.bits_max,
            last_cycle: None,
        }
    }
}

/// The referee's verdict at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldVerdict {
    /// Each success criterion.
    pub criteria: Vec<CriterionResult>,
    /// Each diagnostic.
    pub diagnostics: Vec<CriterionResult>,
    /// The joints' tracking.
    pub tracking: Tracking,
    /// The body's link traffic.
    pub link: LinkTraffic,
    /// The joint whose true position is not a finite number, if the simulation diverged.
    pub diverged: Option<String>,
    /// The simulator's wall time (render, physics).
    pub sim_wall: SimWallTimes,
    /// The experimenter's trials (CRR), in order.
    #[serde(default)]
    pub trials: Vec<TrialVerdict>,
}

impl WorldVerdict {
    /// The verdict of a run whose world was lost (the body's process gone): one failed
    /// criterion saying why, and nothing measured.
    pub fn lost(why: &str) -> Self {
        Self {
            criteria: vec![CriterionResult {
                kind: "body-reachable".into(),
                passed: false,
                detail: format!("the body was lost: {why}"),
            }],
            diagnostics: Vec::new(),
            tracking: Tracking {
                max_error_rad: f64::NAN,
                rms_error_rad: f64::NAN,
                worst_joint: String::new(),
            },
            link: LinkTraffic::of(&LinkStats::default()),
            diverged: None,
            sim_wall: SimWallTimes::default(),
            trials: Vec::new(),
        }
    }

    /// The tracking summary of the report, compared with `reference`.
    pub fn tracking_summary(&self, reference: &'static str) -> TrackingSummary {
        TrackingSummary {
            max_error_rad: self.tracking.max_error_rad,
            rms_error_rad: self.tracking.rms_error_rad,
            worst_joint: self.tracking.worst_joint.clone(),
            reference,
        }
    }
}

/// Scores a run on the simulator's truth, tick after tick, and samples it for the event log.
pub struct Referee<'a> {
    scorer: criteria::Scorer<'a>,
    diagnostics: criteria::Scorer<'a>,
    task: &'a TaskSpec,
    spec: &'a RobotSpec,
    sample_every_us: u64,
}

impl<'a> Referee<'a> {
    /// The referee of `task` for `spec` following `script`.
    pub fn new(
        task: &'a TaskSpec,
        spec: &'a RobotSpec,
        script: &'a ResolvedScript,
        config: &Config,
    ) -> Self {
        Self {
            scorer: criteria::Scorer::new(&task.success, spec, script, &task.scene),
            diagnostics: criteria::Scorer::new(&task.diagnostics, spec, script, &task.scene),
            task,
            spec,
            sample_every_us: config.run.state_sample_ms * 1000,
        }
    }

    /// Observes the world after `tick`; the state sample due at this tick, if one is.
    pub fn observe<H: Hardware + SimTruth>(&mut self, tick: &Tick, hw: &H) -> Option<StateSample> {
        self.scorer.observe(tick, hw);
        self.diagnostics.observe(tick, hw);
        if self.sample_every_us == 0 || !tick.now.us().is_multiple_of(self.sample_every_us) {
            return None;
        }
        let objects = self
            .task
            .scene
            .objects
            .iter()
            .filter_map(|o| {
                let p = hw.object_pose(&o.name)?.translation.vector;
                Some((o.name.clone(), [p.x, p.y, p.z]))
            })
            .collect();
        Some(StateSample {
            q: hw.true_positions().to_vec(),
            objects,
            base: hw.base_pose().map(|b| {
                let t = b.translation.vector;
                [t.x, t.y, t.z, b.rotation.euler_angles().2]
            }),
        })
    }

    /// The verdict after the run, with `faults` fault events counted and the experimenter's
    /// `sessions` (CRR) for the trial criteria.
    pub fn finish<H: Hardware + SimTruth>(
        &mut self,
        hw: &H,
        faults: usize,
        sessions: Vec<SessionTrials>,
    ) -> WorldVerdict {
        let trials = sessions.iter().flat_map(|s| s.verdicts.clone()).collect();
        self.scorer.set_sessions(sessions.clone());
        self.diagnostics.set_sessions(sessions);
        let (criteria, tracking) = self.scorer.finish(hw, faults);
        let (diagnostics, _) = self.diagnostics.finish(hw, faults);
        WorldVerdict {
            criteria,
            diagnostics,
            tracking: Tracking {
                max_error_rad: tracking.max_error_rad,
                rms_error_rad: tracking.rms_error_rad,
                worst_joint: tracking.worst_joint,
            },
            link: LinkTraffic::of(&hw.link_stats()),
            diverged: hw
                .true_positions()
                .iter()
                .position(|q| !q.is_finite())
                .map(|d| self.spec.model.dof_joint(d).name.clone()),
            sim_wall: hw.wall_times(),
            trials,
        }
    }
}
