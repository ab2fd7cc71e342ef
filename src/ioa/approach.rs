//! The approach behaviour on the simulated Mybot-KSR (iOA section 3.2): the walking pattern
//! generator plans footsteps and the centre of mass ([`crate::motion::walking`]); each link
//! cycle the pelvis is placed under the planned centre of mass, both legs' joints come from
//! damped-least-squares IK to the planned ankle poses, and they go to the DSPs through the
//! Hardware trait.
//!
//! Simplification, said plainly: the floating base is kinematic. The pelvis follows the planned
//! centre of mass (offset by the whole-body CoM's place in the pelvis frame at the walking
//! posture); balance is the pattern's (the ZMP of the cart-table model stays in the support
//! polygon), not the simulation's: rapier does not push the robot over, nor do the feet's
//! contacts carry it.

use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::{Hardware, SafetyLimits, SimBuilder, SimTruth};
use crate::model::DofId;
use crate::motion::Chain;
use crate::motion::kinematics::chain::IkSettings;
use crate::motion::walking::{Gait, WalkSample, WalkingPattern};
use crate::msg::{BasePose, JointCommand, JointTarget, Pose};
use crate::robot::{Fidelity, RobotSpec};
use crate::runtime::drive::{drive, outputs};
use crate::runtime::{Io, Node, NodeError, Stop};

/// The ankle's height above the floor when the sole is on it (m).
pub const ANKLE_HEIGHT: f64 = 0.04;
/// The pelvis's height while walking (m): knees slightly bent.
pub const PELVIS_HEIGHT: f64 = 0.72;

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

fn leg(spec: &RobotSpec, side: &str) -> Result<(Chain, Vec<DofId>), String> {
    let m = &spec.model;
    let names = [
        "hip_yaw",
        "hip_roll",
        "hip_pitch",
        "knee",
        "ankle_pitch",
        "ankle_roll",
    ];
    let dofs: Vec<DofId> = names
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
    Ok((chain, dofs))
}

/// The walking controller: each link cycle, the pattern's next sample places the pelvis under
/// the planned centre of mass (a base command) and both legs' joints come from DLS IK to the
/// planned ankle poses. It ends the run when the pattern ends.
struct Walker {
    legs: [(Chain, Vec<DofId>); 2],
    q_legs: [Vec<f64>; 2],
    pattern: WalkingPattern,
    change: Option<(f64, Gait)>,
    com: Vector3<f64>,
    floor: Isometry3<f64>,
    dofs: usize,
    ik: IkSettings,
    log: Arc<Mutex<ApproachLog>>,
}

impl Node for Walker {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let t = io.now().secs();
        if let Some((tc, g)) = self.change {
            if t >= tc {
                self.pattern
                    .set_gait(g)
                    .map_err(|e| NodeError(e.to_string()))?;
                self.change = None;
            }
        }
        let Some(s) = self.pattern.step() else {
            io.request_stop("the walk is done");
            return Ok(());
        };
        let com = self.com;
        // The pelvis under the planned CoM, in the robot's starting frame.
        let pelvis_local = Isometry3::from_parts(
            Translation3::new(s.com[0] - com.x, s.com[1] - com.y, PELVIS_HEIGHT),
            nalgebra::UnitQuaternion::identity(),
        );
        let pelvis = self.floor * pelvis_local;
        io.publish(
            outputs::BASE,
            BasePose {
                stamp_us: io.now().us(),
                pose: Pose::from(&pelvis),
            },
        );
        let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
        let mut log = self
            .log
            .lock()
            .map_err(|_| NodeError("the walk's log was poisoned".into()))?;
        for (fi, (chain, dofs)) in self.legs.iter().enumerate() {
            let f = s.feet[fi];
            let ankle_world = Vector3::new(f[0], f[1], ANKLE_HEIGHT + f[2]);
            let target = Isometry3::from_parts(
                Translation3::from(ankle_world - pelvis_local.translation.vector),
                nalgebra::UnitQuaternion::identity(),
            );
            let q = match chain.ik_dls(&target, &self.q_legs[fi], &self.ik) {
                Ok(q) => q,
                Err(crate::motion::IkError::Unreachable {
                    position_m, best, ..
                }) => {
                    log.worst_ik_m = log.worst_ik_m.max(position_m);
                    best
                }
            };
            for (&d, &v) in dofs.iter().zip(&q) {
                targets[d] = Some(JointTarget::Position(v));
            }
            self.q_legs[fi] = q;
        }
        io.publish(outputs::COMMANDS, JointCommand { targets });
        log.samples.push(s);
        log.pelvis.push([
            pelvis_local.translation.x,
            pelvis_local.translation.y,
            PELVIS_HEIGHT,
        ]);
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
    let (lchain, ldofs) = leg(spec, "l")?;
    let (rchain, rdofs) = leg(spec, "r")?;
    let com = spec.model.center_of_mass(&spec.home);
    let zc = PELVIS_HEIGHT + com.z;
    let dt = config.schedule.can_cycle_us as f64 * 1e-6;
    let pattern = WalkingPattern::new(distance, gait, zc, dt).map_err(|e| e.to_string())?;
    let start = spec.base_pose;
    let sim = SimBuilder::new(spec.clone(), config)
        .fidelity(Fidelity::Actuator)
        .build();
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let hw = Arc::new(Mutex::new(SafetyLimits::new(sim)));
    let q_legs = [
        ldofs.iter().map(|&d| spec.home[d]).collect::<Vec<_>>(),
        rdofs.iter().map(|&d| spec.home[d]).collect::<Vec<_>>(),
    ];
    let log = Arc::new(Mutex::new(ApproachLog::default()));
    let walker = Walker {
        legs: [
            (lchain.clone(), ldofs.clone()),
            (rchain.clone(), rdofs.clone()),
        ],
        q_legs,
        pattern,
        change,
        com,
        // The pattern's frame: the robot's start on the floor.
        floor: Isometry3::from_parts(
            Translation3::new(start.translation.x, start.translation.y, 0.0),
            start.rotation,
        ),
        dofs: spec.dof_count(),
        ik: IkSettings {
            restarts: 0,
            iterations: 50,
            tol_position: 1e-5,
            tol_rotation: 1e-4,
            rotation_weight: 0.3,
            ..IkSettings::default()
        },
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
        for (fi, (chain, dofs)) in [(&lchain, &ldofs), (&rchain, &rdofs)]
            .into_iter()
            .enumerate()
        {
            let ql: Vec<f64> = dofs.iter().map(|&d| qm[d]).collect();
            let a = pelvis_local * chain.fk(&ql);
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
        Stop::Requested { .. } | Stop::Finished => {}
        other => return Err(other.describe()),
    }
    let log = log
        .lock()
        .map_err(|_| "the walk's log was poisoned")?
        .clone();
    Ok(log)
}
