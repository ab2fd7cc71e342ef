//! The approach behaviour on the simulated Mybot-KSR (iOA section 3.2): the walking pattern
//! generator plans footsteps and the centre of mass ([`crate::motion::walking`]); each link
//! cycle the legs follow it ([`crate::motion::legs`]: the pelvis under the planned centre of
//! mass, both legs by IK to the planned ankle poses), through the Hardware trait.
//!
//! Simplification, said plainly: the floating base is kinematic (see [`crate::motion::legs`]);
//! rapier does not push the robot over, nor do the feet's contacts carry it.

use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Translation3};

use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::{Hardware, SafetyLimits, SimBuilder, SimTruth};
use crate::motion::Chain;
use crate::motion::legs::{Leg, Legs};
use crate::motion::walking::{Gait, WalkSample, WalkingPattern};
use crate::msg::{BasePose, JointCommand, JointTarget, Pose};
use crate::robot::{Fidelity, RobotSpec};
use crate::runtime::drive::{drive, outputs};
use crate::runtime::{Io, Node, NodeError, Stop};

pub use crate::motion::legs::{ANKLE_HEIGHT, PELVIS_HEIGHT};

/// What a simulated walk did.
#[derive(Debug, Clone, Default)]
pub struct ApproachLog {
    /// The pattern's samples.
    pub samples: Vec<WalkSample>,
    /// Pelvis position (world) per sample.
    pub pelvis: Vec<[f64; 3]>,
    /// Measured ankle positions (world, from the joint states) per sample: left, right.
    pub feet: Vec<[[f64; 3]; 2]>,
    /// Largest IK error of the leg commands (m).
    pub worst_ik_m: f64,
}

fn leg(spec: &RobotSpec, side: &str) -> Result<Leg, String> {
    let m = &spec.model;
    let names = [
        "hip_yaw",
        "hip_roll",
        "hip_pitch",
        "knee",
        "ankle_pitch",
        "ankle_roll",
    ];
    let dofs: Vec<_> = names
        .iter()
        .map(|n| {
            spec.dof(&format!("{side}_{n}"))
                .ok_or_else(|| format!("the robot has no joint {side}_{n}"))
        })
        .collect::<Result<_, _>>()?;
    let foot = m
        .link_by_name(&format!("{side}_foot"))
        .ok_or_else(|| format!("the robot has no link {side}_foot"))?;
    let chain = Chain::from_model(m, m.root, foot, Some(&dofs), &spec.home)
        .ok_or("the foot is not below the pelvis")?;
    Ok(Leg { chain, dofs })
}

/// Mybot-KSR's legs (`l_*` and `r_*` joints down to `l_foot` and `r_foot`), starting from the
/// joint positions `q`; an error names a missing joint or link.
pub fn legs(spec: &RobotSpec, q: &[f64]) -> Result<Legs, String> {
    let com = spec.model.center_of_mass(&spec.home);
    Ok(Legs::new(leg(spec, "l")?, leg(spec, "r")?, q, com))
}

/// The walking controller: each link cycle, the pattern's next sample places the pelvis under
/// the planned centre of mass (a base command) and both legs' joints follow. It ends the run
/// when the pattern ends.
struct Walker {
    legs: Legs,
    pattern: WalkingPattern,
    change: Option<(f64, Gait)>,
    floor: Isometry3<f64>,
    dofs: usize,
    log: Arc<Mutex<ApproachLog>>,
}

impl Node for Walker {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let t = io.now().secs();
        if let Some((tc, g)) = self.change
            && t >= tc
        {
            self.pattern
                .set_gait(g)
                .map_err(|e| NodeError(e.to_string()))?;
            self.change = None;
        }
        let Some(s) = self.pattern.step() else {
            io.request_stop("the walk is done");
            return Ok(());
        };
        let pose = self.legs.pose(&s);
        io.publish(
            outputs::BASE,
            BasePose {
                stamp_us: io.now().us(),
                pose: Pose::from(&(self.floor * pose.pelvis)),
            },
        );
        let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
        for &(d, v) in &pose.joints {
            targets[d] = Some(JointTarget::Position(v));
        }
        io.publish(outputs::COMMANDS, JointCommand { targets });
        let mut log = self
            .log
            .lock()
            .map_err(|_| NodeError("the walk's log was poisoned".into()))?;
        log.worst_ik_m = log.worst_ik_m.max(pose.ik_error_m);
        log.samples.push(s);
        let p = pose.pelvis.translation;
        log.pelvis.push([p.x, p.y, p.z]);
        Ok(())
    }
}

/// Walks Mybot-KSR `distance` metres forward (along its x) in the simulation with `gait`;
/// `change` switches to another gait at a time (s) while walking. The walker is a node over the
/// body on the controller pipeline; where the feet truly are is measured on the simulation.
pub fn walk(
    spec: &RobotSpec,
    config: &Config,
    distance: f64,
    gait: Gait,
    change: Option<(f64, Gait)>,
) -> Result<ApproachLog, String> {
    let legs = legs(spec, &spec.home)?;
    let dt = config.schedule.can_cycle_us as f64 * 1e-6;
    let pattern =
        WalkingPattern::new(distance, gait, legs.com_height(), dt).map_err(|e| e.to_string())?;
    let start = spec.base_pose;
    let sim = SimBuilder::new(spec.clone(), config)
        .fidelity(Fidelity::Actuator)
        .build();
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let hw = Arc::new(Mutex::new(SafetyLimits::new(sim)));
    let log = Arc::new(Mutex::new(ApproachLog::default()));
    let measured = legs.legs().clone();
    let walker = Walker {
        legs,
        pattern,
        change,
        // The pattern's frame: the robot's start on the floor.
        floor: Isometry3::from_parts(
            Translation3::new(start.translation.x, start.translation.y, 0.0),
            start.rotation,
        ),
        dofs: spec.dof_count(),
        log: log.clone(),
    };
    // Where the ankles truly are, each link cycle (the simulated joints, not the link's delayed
    // states), in the walk's starting frame.
    let floor_inv = walker.floor.inverse();
    let feet_log = log.clone();
    let body = hw.clone();
    let mut observe = |tick: &crate::clock::Tick, _: &mut crate::run::EventLog| {
        if !tick.fires(link) {
            return;
        }
        let (Ok(hw), Ok(mut log)) = (body.lock(), feet_log.lock()) else {
            return;
        };
        if log.feet.len() >= log.samples.len() {
            return;
        }
        let pelvis_local = floor_inv * hw.base_pose().unwrap_or(start);
        let qm = hw.true_positions();
        let mut feet = [[0.0; 3]; 2];
        for (fi, leg) in measured.iter().enumerate() {
            let ql: Vec<f64> = leg.dofs.iter().map(|&d| qm[d]).collect();
            let a = pelvis_local * leg.chain.fk(&ql);
            feet[fi] = [a.translation.x, a.translation.y, a.translation.z];
        }
        log.feet.push(feet);
    };
    let tick_us = Schedule::new(config.schedule.dsp_period_us, &loops).tick_us();
    let (stop, _) = drive(
        hw.clone(),
        &loops,
        link,
        tick_us,
        Box::new(walker),
        u64::MAX,
        &mut observe,
    )?;
    match stop {
        Stop::Requested { .. } | Stop::Completed { .. } | Stop::Finished => {}
        other => return Err(other.describe()),
    }
    let log = log
        .lock()
        .map_err(|_| "the walk's log was poisoned")?
        .clone();
    Ok(log)
}
