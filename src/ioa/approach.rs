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

use nalgebra::{Isometry3, Translation3, Vector3};

use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::sim::{SimBuilder, SimHardware};
use crate::hardware::{Hardware, JointTarget, SafetyLimits};
use crate::model::DofId;
use crate::motion::Chain;
use crate::motion::chain::IkSettings;
use crate::motion::walking::{Gait, WalkSample, WalkingPattern};
use crate::robot::{Fidelity, RobotSpec};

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

/// The whole-body centre of mass in the root frame at joint positions `q`.
pub fn com_in_root(spec: &RobotSpec, q: &[f64]) -> Vector3<f64> {
    let poses = spec.model.link_poses(q);
    let mut m = 0.0;
    let mut c = Vector3::zeros();
    for (l, link) in spec.model.links.iter().enumerate() {
        let i = &link.inertial;
        m += i.mass;
        c += (poses[l] * nalgebra::Point3::from(i.com)).coords * i.mass;
    }
    c / m
}

/// Walks Mybot-KSR `distance` metres forward (along its x) in the simulation with `gait`;
/// `change` switches to another gait at a time (s) while walking.
pub fn walk(
    spec: &RobotSpec,
    config: &Config,
    distance: f64,
    gait: Gait,
    change: Option<(f64, Gait)>,
) -> Result<ApproachLog, String> {
    let (lchain, ldofs) = leg(spec, "l")?;
    let (rchain, rdofs) = leg(spec, "r")?;
    let com = com_in_root(spec, &spec.home);
    let zc = PELVIS_HEIGHT + com.z;
    let dt = config.schedule.can_cycle_us as f64 * 1e-6;
    let mut pattern = WalkingPattern::new(distance, gait, zc, dt).map_err(|e| e.to_string())?;
    let start = spec.base_pose;
    let sim: SimHardware = SimBuilder::new(spec.clone(), config)
        .fidelity(Fidelity::Actuator)
        .build();
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let mut hw = SafetyLimits::new(sim);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let mut q_legs = [
        ldofs.iter().map(|&d| spec.home[d]).collect::<Vec<_>>(),
        rdofs.iter().map(|&d| spec.home[d]).collect::<Vec<_>>(),
    ];
    let ik = IkSettings {
        restarts: 0,
        iterations: 50,
        tol_position: 1e-5,
        tol_rotation: 1e-4,
        rotation_weight: 0.3,
        ..IkSettings::default()
    };
    let mut log = ApproachLog::default();
    let mut changed = false;
    loop {
        let tick = schedule.next_tick();
        if tick.fires(link) {
            let t = tick.now.secs();
            if let Some((tc, g)) = change {
                if !changed && t >= tc {
                    pattern.set_gait(g).map_err(|e| e.to_string())?;
                    changed = true;
                }
            }
            let Some(s) = pattern.step() else { break };
            // The pelvis under the planned CoM, in the robot's starting frame.
            let pelvis_local = Isometry3::from_parts(
                Translation3::new(s.com[0] - com.x, s.com[1] - com.y, PELVIS_HEIGHT),
                nalgebra::UnitQuaternion::identity(),
            );
            // The pattern's frame: the robot's start on the floor.
            let floor = Isometry3::from_parts(
                Translation3::new(start.translation.x, start.translation.y, 0.0),
                start.rotation,
            );
            let pelvis = floor * pelvis_local;
            hw.inner_mut().set_base_pose(pelvis)?;
            let mut targets: Vec<Option<JointTarget>> = vec![None; spec.dof_count()];
            for (fi, (chain, dofs)) in [(&lchain, &ldofs), (&rchain, &rdofs)]
                .into_iter()
                .enumerate()
            {
                let f = s.feet[fi];
                let ankle_world = Vector3::new(f[0], f[1], ANKLE_HEIGHT + f[2]);
                let target = Isometry3::from_parts(
                    Translation3::from(ankle_world - pelvis_local.translation.vector),
                    nalgebra::UnitQuaternion::identity(),
                );
                let q = match chain.ik_dls(&target, &q_legs[fi], &ik) {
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
                q_legs[fi] = q;
            }
            hw.command(&targets).map_err(|e| e.to_string())?;
            // Where the ankles truly are (the simulated joints, not the link's delayed states).
            let qm: Vec<f64> = crate::hardware::sim::SimTruth::true_positions(hw.inner()).to_vec();
            let mut feet = [[0.0; 3]; 2];
            for (fi, (chain, dofs)) in [(&lchain, &ldofs), (&rchain, &rdofs)]
                .into_iter()
                .enumerate()
            {
                let ql: Vec<f64> = dofs.iter().map(|&d| qm[d]).collect();
                let a = pelvis_local * chain.fk(&ql);
                feet[fi] = [a.translation.x, a.translation.y, a.translation.z];
            }
            log.samples.push(s);
            log.pelvis.push([
                pelvis_local.translation.x,
                pelvis_local.translation.y,
                PELVIS_HEIGHT,
            ]);
            log.feet.push(feet);
        }
        hw.step(&tick);
    }
    Ok(log)
}
