//! Demonstrated skills on the simulated Mybot-KSR (iOA section 2.3.3): a scripted demonstrator
//! that records demonstrations of pouring and shaking from the simulation, and the execution of
//! a learned, morphed skill through the Hardware trait with a bottle in the right hand.
//!
//! A skill's coordinates are the held bottle's mouth position relative to a reference point (the
//! bowl for pouring) and the bottle's tilt from upright (rad). The mouth, not the palm, is what
//! a pour places: tipping the bottle about its mouth keeps the stream falling on one spot. The
//! right arm's five joints realise both: mouth position (3) and the bottle's axis (2), by damped
//! least squares ([`Chain::ik_point_axis`]).

use std::sync::{Arc, Mutex};

use nalgebra::{Point3, Vector3};
use rand::{RngExt, SeedableRng};

use crate::clock::Schedule;
use crate::config::Config;
use crate::hardware::{SafetyLimits, SimBuilder, SimTruth};
use crate::motion::Chain;
use crate::motion::learned::profile::min_jerk;
use crate::motion::learned::{Demonstration, LearnError, LearnedMotion};
use crate::msg::{JointCommand, JointStates, JointTarget};
use crate::robot::{ArmSpec, RobotSpec};
use crate::runtime::drive::{drive, inputs, outputs};
use crate::runtime::{Io, Node, NodeError, Stop};
use crate::task::{Scene, SceneObject, ShapeSpec};

/// The skills the scripted demonstrator performs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skill {
    /// Carry the bottle over the bowl, tip it, hold, set it upright.
    Pour,
    /// Shake the bottle up and down in place.
    Shake,
}

impl Skill {
    /// Parses a skill name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "pour" => Some(Skill::Pour),
            "shake" => Some(Skill::Shake),
            _ => None,
        }
    }

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Skill::Pour => "pour",
            Skill::Shake => "shake",
        }
    }
}

/// Where the bowl stands for the demonstrations (world frame): on the pour task's 0.70 m table,
/// within the right arm's reach. (The pour task's bowl, at x = 0.45 m, is 0.55 m from the
/// shoulder, beyond the arm's 0.50 m: the approach behaviour walks the robot closer.)
pub const BOWL: [f64; 3] = [0.30, -0.12, 0.73];

/// How far the mouth comes down while the bottle tips over the bowl (m): the bottle is carried
/// upright with its base clear of the bowl's rim, and pours from closer.
const POUR_DIP: f64 = 0.18;

/// The demonstrator's script: (x, y, z, tilt) relative to the bowl at time t, with the seed's
/// natural variation (start, goal, timing and tilt amplitude), and its duration.
pub fn script(skill: Skill, start: [f64; 3], seed: u64) -> (impl Fn(f64) -> [f64; 4], f64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut jit = |a: f64| rng.random_range(-a..a);
    let start = [
        start[0] + jit(0.01),
        start[1] + jit(0.01),
        start[2] + jit(0.01),
    ];
    let (goal, t_move, t_tilt, t_hold, tilt, freq) = match skill {
        // Over the bowl, upright with the bottle's base 4 cm above its rim (the rim is 3 cm
        // above the bowl's centre, the mouth 22 cm above the base); tipped 125 degrees, past
        // the angle at which the last ball rolls out, while the mouth comes down to 8 cm above
        // the rim (POUR_DIP).
        Skill::Pour => (
            [jit(0.01), jit(0.01), 0.29 + jit(0.01)],
            1.6 + jit(0.15),
            0.9 + jit(0.1),
            1.6 + jit(0.1),
            125f64.to_radians() + jit(0.05),
            0.0,
        ),
        Skill::Shake => (start, 0.0, 0.0, 1.5 + jit(0.1), 0.0, 3.0 + jit(0.3)),
    };
    let amp = 0.03 + jit(0.005);
    // The pour ends with the bottle held upright for half a second, so that the measured
    // demonstration (the arm lags its commands) ends at rest and upright.
    let settle = if skill == Skill::Pour { 0.5 } else { 0.0 };
    let total = t_move + 2.0 * t_tilt + t_hold + settle;
    let f = move |t: f64| {
        match skill {
            Skill::Pour => {
                let s = min_jerk(t / t_move);
                let p: [f64; 3] = std::array::from_fn(|k| start[k] + (goal[k] - start[k]) * s);
                let up = min_jerk((t - t_move) / t_tilt);
                let down = min_jerk((t - t_move - t_tilt - t_hold) / t_tilt);
                [
                    p[0],
                    p[1],
                    p[2] - POUR_DIP * (up - down),
                    tilt * (up - down),
                ]
            }
            Skill::Shake => {
                // A smooth envelope so the shake starts and ends at rest.
                let env = (std::f64::consts::PI * t / t_hold).sin().powi(2);
                let dz = amp * env * (std::f64::consts::TAU * freq * t).sin();
                [start[0], start[1], start[2] + dz, 0.0]
            }
        }
    };
    (f, total)
}

/// The right arm's chain to the held bottle's mouth (wrist included), with the other joints at
/// `q`.
fn arm_chain(spec: &RobotSpec, q: &[f64]) -> Result<(ArmSpec, Chain), String> {
    let arm = spec
        .arms
        .iter()
        .find(|a| a.name == "right")
        .ok_or("the robot has no right arm")?
        .clone();
    let m = &spec.model;
    let mut chain = Chain::from_model(m, m.root, arm.tip, Some(&arm.dofs), q)
        .ok_or("the right arm's tip is not below the root")?;
    chain.base = spec.base_pose * chain.base;
    let o = arm.tip_offset;
    chain.tip *= nalgebra::Translation3::new(o[0], o[1], o[2]);
    chain.tip *= nalgebra::Translation3::new(MOUTH[0], MOUTH[1], MOUTH[2]);
    Ok((arm, chain))
}

/// The held bottle's axis in the hand frame: along the fingers' flexion axis, as the hands are
/// built to close around a bottle (`tests/robots.rs`).
const GRASP_AXIS: Vector3<f64> = Vector3::new(1.0, 0.0, 0.0);
/// Half the held bottle's height (m).
const HALF_HEIGHT: f64 = 0.11;
/// The held bottle's mouth in the palm-point frame: the bottle's centre lies against the palm,
/// on the fingers' side (0, 0.0455, 0), and its mouth half its height along the bottle's axis.
const MOUTH: [f64; 3] = [HALF_HEIGHT, 0.0455, 0.0];

/// A bottle held upright in the right hand at `q_arm` (`chain` ends at its mouth).
fn bottle_in_hand(chain: &Chain, q_arm: &[f64]) -> SceneObject {
    let p = (chain.fk(q_arm) * Point3::new(-HALF_HEIGHT, 0.0, 0.0)).coords;
    SceneObject {
        name: "bottle".into(),
        class: "red bottle".into(),
        shape: ShapeSpec::Container {
            radius: 0.033,
            height: 0.22,
            wall: 0.004,
        },
        mass: 0.5,
        position: [p.x, p.y, p.z],
        rpy: [0.0; 3],
        color: [0.8, 0.1, 0.1],
        jitter: 0.0,
    }
}

/// The bottle's tilt from upright (rad).
pub fn tilt_of(axis: &Vector3<f64>) -> f64 {
    axis.z.clamp(-1.0, 1.0).acos()
}

/// The bottle axis direction for a tilt (rad) about the axis `h`: the forearm's direction, so
/// that the wrist alone does the tilting (the tilt from vertical equals it when the forearm is
/// horizontal, as at the pouring pose).
fn direction(tilt: f64, h: &nalgebra::Unit<Vector3<f64>>) -> Vector3<f64> {
    nalgebra::UnitQuaternion::from_axis_angle(h, tilt) * Vector3::z()
}

/// The tilt (rad) below which the bottle counts as nearly upright: the axis it will tip about
/// follows the forearm until then, and stays once it tips further. (A learned motion's tilt is
/// never exactly zero.)
const NEARLY_UPRIGHT: f64 = 0.15;

/// The forearm's direction (the hand frame's z axis, the wrist's axis) at `q_arm`.
fn tilt_axis(chain: &Chain, q_arm: &[f64]) -> nalgebra::Unit<Vector3<f64>> {
    nalgebra::Unit::new_normalize(chain.fk(q_arm).rotation * Vector3::z())
}

/// What one run of a skill did, sampled every link cycle.
#[derive(Debug, Clone, Default)]
pub struct SkillLog {
    /// Time (s).
    pub t: Vec<f64>,
    /// Commanded skill coordinates (x, y, z, tilt), bowl frame.
    pub commanded: Vec<[f64; 4]>,
    /// Measured skill coordinates from the joint states.
    pub measured: Vec<[f64; 4]>,
    /// The bottle's centre (world) and its tilt from upright (rad, unsigned).
    pub bottle: Vec<([f64; 3], f64)>,
    /// Commanded arm joints (rad).
    pub q: Vec<Vec<f64>>,
    /// Largest IK error of the commands (m).
    pub worst_ik_m: f64,
    /// At the end, the bottle's balls that lie in the bowl, and how many there are (when the
    /// scene has a bowl).
    pub in_bowl: Option<(usize, usize)>,
    /// Where the balls poured out landed, beyond the bottle's mouth along the way it was
    /// tipped (m): for each ball, its first sample below the bowl's rim (plus a ball's width),
    /// measured from the mouth then; the mean over the balls that came down there.
    pub stream_lead_m: Option<f64>,
}

/// The balls the demonstrator's bottle holds: what a pour pours.
pub const BALLS: u32 = 30;

/// The arm configuration that puts the bottle's mouth at `position` (world) with the bottle
/// upright, from the home posture; an error says how far it stays if it cannot.
pub fn arm_pose_for(spec: &RobotSpec, position: &Vector3<f64>) -> Result<Vec<f64>, String> {
    let (arm, chain) = arm_chain(spec, &spec.home)?;
    let q_home: Vec<f64> = arm.dofs.iter().map(|&d| spec.home[d]).collect();
    let (q, ep, ea) = chain.ik_point_axis(position, &GRASP_AXIS, &Vector3::z(), &q_home, 500, 0.02);
    if ep > 0.005 || ea > 0.02 {
        return Err(format!(
            "the right hand cannot hold the bottle upright at ({:.3}, {:.3}, {:.3}): the closest \
             pose stops {ep:.3} m and {ea:.3} rad from it",
            position.x, position.y, position.z
        ));
    }
    Ok(q)
}

/// A skill's trajectory: skill coordinates (x, y, z, tilt) relative to the reference at time t.
pub type SkillTrajectory = Box<dyn Fn(f64) -> [f64; 4] + Send>;

/// The skill controller: each link cycle, the trajectory's coordinates become the right arm's
/// joints by IK (mouth position and bottle axis), and the measured coordinates are logged from
/// the joint states the link delivers.
struct SkillPlayer {
    trajectory: SkillTrajectory,
    reference: Vector3<f64>,
    chain: Chain,
    arm_dofs: Vec<usize>,
    dofs: usize,
    q_cmd: Vec<f64>,
    h: nalgebra::Unit<Vector3<f64>>,
    log: Arc<Mutex<SkillLog>>,
}

impl Node for SkillPlayer {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let t = io.now().secs();
        let c = (self.trajectory)(t);
        let target = self.reference + Vector3::new(c[0], c[1], c[2]);
        // The tilt axis follows the forearm while the bottle is nearly upright, then stays.
        if c[3].abs() < NEARLY_UPRIGHT {
            self.h = tilt_axis(&self.chain, &self.q_cmd);
        }
        let (q, ep, _) = self.chain.ik_point_axis(
            &target,
            &GRASP_AXIS,
            &direction(c[3], &self.h),
            &self.q_cmd,
            30,
            0.02,
        );
        self.q_cmd = q;
        let mut targets: Vec<Option<JointTarget>> = vec![None; self.dofs];
        for (&d, &v) in self.arm_dofs.iter().zip(&self.q_cmd) {
            targets[d] = Some(JointTarget::Position(v));
        }
        io.publish(outputs::COMMANDS, JointCommand { targets });
        let mut log = self
            .log
            .lock()
            .map_err(|_| NodeError("the skill's log was poisoned".into()))?;
        log.worst_ik_m = log.worst_ik_m.max(ep);
        log.q.push(self.q_cmd.clone());
        // Measured: from the joint states the link delivers.
        let Some(states) = io.latest::<JointStates>(inputs::STATES) else {
            return Err(NodeError("no joint states from the body".into()));
        };
        let qm: Vec<f64> = self.arm_dofs.iter().map(|&d| states.position[d]).collect();
        let tip = self.chain.fk(&qm);
        let p = tip.translation.vector - self.reference;
        let a = tip.rotation * GRASP_AXIS;
        log.t.push(t);
        log.commanded.push(c);
        log.measured.push([p.x, p.y, p.z, tilt_of(&a)]);
        Ok(())
    }
}

/// Runs `trajectory(t)` (skill coordinates relative to `reference`) for `duration` seconds on
/// the simulated Mybot-KSR holding a bottle in its right hand, in `scene` plus the bottle. The
/// arm starts at `trajectory(0)` with the bottle upright. The skill is a controller node over
/// the body; the bottle's pose is measured on the simulation.
pub fn run_skill(
    spec: &RobotSpec,
    config: &Config,
    scene: &Scene,
    reference: [f64; 3],
    trajectory: SkillTrajectory,
    duration: f64,
) -> Result<SkillLog, String> {
    let r = Vector3::from(reference);
    let c0 = trajectory(0.0);
    let q_arm0 = arm_pose_for(spec, &(r + Vector3::new(c0[0], c0[1], c0[2])))?;
    let (arm, chain) = arm_chain(spec, &spec.home)?;
    let mut q0 = spec.home.clone();
    for (&d, &v) in arm.dofs.iter().zip(&q_arm0) {
        q0[d] = v;
    }
    let mut scene = scene.clone();
    scene.objects.push(bottle_in_hand(&chain, &q_arm0));
    scene.particles.push(crate::task::ParticleFill {
        inside: "bottle".into(),
        count: BALLS,
        radius: 0.006,
        mass: 0.002,
    });
    let mut sim = SimBuilder::new(spec.clone(), config)
        .scene(&scene)
        .start(q0.clone())
        .build();
    // The demonstrator starts with the bottle in the hand: part of the scenario, set up on the
    // simulation before the run (the grasp is a rigid attachment; see docs/simulated.md).
    sim.grasp("bottle", &spec.model.links[arm.tip].name)?;
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let hw = Arc::new(Mutex::new(SafetyLimits::new(sim)));
    let tick_us = Schedule::new(config.schedule.dsp_period_us, &loops).tick_us();
    let ticks = (duration * 1e6 / tick_us as f64).round() as u64;
    let log = Arc::new(Mutex::new(SkillLog::default()));
    let player = SkillPlayer {
        trajectory,
        reference: r,
        h: tilt_axis(&chain, &q_arm0),
        chain,
        arm_dofs: arm.dofs.clone(),
        dofs: spec.dof_count(),
        q_cmd: q_arm0,
        log: log.clone(),
    };
    let (body, bottle_log) = (hw.clone(), log.clone());
    // The height below which a ball poured out has landed: the bowl's rim, and a ball's width.
    let landing_z = scene
        .objects
        .iter()
        .find(|o| o.name == "bowl")
        .map(|b| b.position[2] + b.shape.extent().1 / 2.0 + 0.012);
    let mut landed: Vec<Option<f64>> = vec![None; BALLS as usize];
    let mut observe = |tick: &crate::clock::Tick, _: &mut crate::run::EventLog| {
        if !tick.fires(link) {
            return;
        }
        let (Ok(hw), Ok(mut log)) = (body.lock(), bottle_log.lock()) else {
            return;
        };
        if let Some(b) = hw.object_pose("bottle") {
            let ax = b.rotation * Vector3::z();
            let bp = b.translation.vector;
            log.bottle
                .push(([bp.x, bp.y, bp.z], ax.z.clamp(-1.0, 1.0).acos()));
            // The stream: how far beyond the mouth, along the tipped axis, each ball lands.
            let along = Vector3::new(ax.x, ax.y, 0.0);
            if let (Some(z), Some(along)) = (landing_z, along.try_normalize(1e-3)) {
                let mouth = bp + ax * HALF_HEIGHT;
                for (l, p) in landed.iter_mut().zip(hw.particle_positions()) {
                    if l.is_none() && p.z < z {
                        *l = Some((p.coords - mouth).dot(&along));
                    }
                }
            }
        }
    };
    let (stop, _) = drive(
        hw,
        &loops,
        link,
        tick_us,
        Box::new(player),
        ticks + 1,
        &mut observe,
    )?;
    if stop != Stop::Finished {
        return Err(stop.describe());
    }
    let mut log = log
        .lock()
        .map_err(|_| "the skill's log was poisoned")?
        .clone();
    let leads: Vec<f64> = landed.iter().flatten().copied().collect();
    log.stream_lead_m = (!leads.is_empty()).then(|| leads.iter().sum::<f64>() / leads.len() as f64);
    let hw = body.lock().map_err(|_| "the body's lock was poisoned")?;
    if let (Some(bowl), Some(pose)) = (
        scene.objects.iter().find(|o| o.name == "bowl"),
        hw.object_pose("bowl"),
    ) {
        let balls = hw.particle_positions();
        log.in_bowl = Some((
            crate::run::criteria::particles_inside(&balls, &bowl.shape, &pose),
            balls.len(),
        ));
    }
    Ok(log)
}

/// Where the demonstrations start, relative to the bowl: the bottle's mouth, with the bottle
/// held upright beside the robot's right hip, just above the table top.
pub const START: [f64; 3] = [-0.10, -0.18, 0.33];

/// Records one demonstration of `skill` by running the scripted demonstrator (seeded
/// variation) on the simulation; the rows are measured, not commanded.
pub fn record(
    spec: &RobotSpec,
    config: &Config,
    skill: Skill,
    seed: u64,
) -> Result<Demonstration, String> {
    let (f, duration) = script(skill, START, seed);
    let scene = Scene::default();
    let log = run_skill(spec, config, &scene, BOWL, Box::new(f), duration)?;
    Ok(Demonstration {
        columns: ["x", "y", "z", "tilt"].map(String::from).to_vec(),
        t: log.t.clone(),
        rows: log.measured.iter().map(|m| m.to_vec()).collect(),
    })
}

/// The bowl as a scene object at `position`.
pub fn bowl_at(position: Point3<f64>) -> SceneObject {
    SceneObject {
        name: "bowl".into(),
        class: "bowl".into(),
        shape: ShapeSpec::Container {
            radius: 0.075,
            height: 0.06,
            wall: 0.004,
        },
        mass: 0.3,
        position: [position.x, position.y, position.z],
        rpy: [0.0; 3],
        color: [0.85, 0.85, 0.9],
        jitter: 0.0,
    }
}

/// Checks kinematically that the right arm can follow `traj` (rows of skill coordinates every
/// `dt`, relative to `reference`) from its first row; the error names the worst miss.
pub fn check_reach(spec: &RobotSpec, traj: &[Vec<f64>], reference: [f64; 3]) -> Result<(), String> {
    let r = Vector3::from(reference);
    let first = traj.first().ok_or("the motion is empty")?;
    let mut q = arm_pose_for(spec, &(r + Vector3::new(first[0], first[1], first[2])))?;
    let (_, chain) = arm_chain(spec, &spec.home)?;
    let mut h = tilt_axis(&chain, &q);
    let mut worst = (0.0, 0usize);
    for (i, c) in traj.iter().enumerate() {
        if c[3].abs() < NEARLY_UPRIGHT {
            h = tilt_axis(&chain, &q);
        }
        let target = r + Vector3::new(c[0], c[1], c[2]);
        let (qn, ep, _) =
            chain.ik_point_axis(&target, &GRASP_AXIS, &direction(c[3], &h), &q, 60, 0.02);
        q = qn;
        if ep > worst.0 {
            worst = (ep, i);
        }
    }
    // The tracking IK (60 iterations a step, from the last step's solution) misses by up to
    // 1.5 cm while carrying the bottle upright near the wrist's limit; more is out of reach.
    if worst.0 > 0.02 {
        let c = &traj[worst.1];
        return Err(format!(
            "the morphed motion is out of the right arm's reach: at step {} the bottle's mouth should be at \
             ({:.3}, {:.3}, {:.3}) and stops {:.3} m from it",
            worst.1,
            r.x + c[0],
            r.y + c[1],
            r.z + c[2],
            worst.0
        ));
    }
    Ok(())
}

/// Loads the shipped demonstrations of `skill` (`tasks/motions/<skill>/*.csv`, sorted).
pub fn load_demos(
    tasks_dir: &std::path::Path,
    skill: Skill,
) -> Result<Vec<Demonstration>, LearnError> {
    let dir = tasks_dir.join("motions").join(skill.name());
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .map_err(|e| LearnError::File {
            path: dir.display().to_string(),
            message: format!("cannot list: {e}"),
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(LearnError::File {
            path: dir.display().to_string(),
            message: format!(
                "no demonstration here (no *.csv); `robotd demo record --skill {} --out {}/NAME.csv` \
                 records one",
                skill.name(),
                dir.display()
            ),
        });
    }
    files.iter().map(|f| Demonstration::load(f)).collect()
}

/// A learned skill morphed to a new bowl (and a new height of the mouth over it) and run on the
/// simulated robot from the demonstrations' start.
#[derive(Debug, Clone)]
pub struct SkillRun {
    /// The morphed motion, one row every `dt`, relative to the new bowl.
    pub morphed: Vec<Vec<f64>>,
    /// Its step (s).
    pub dt: f64,
    /// What the robot did.
    pub log: SkillLog,
}

/// Morphs `motion` so that it starts where the demonstrations start (in the world) and ends
/// over a bowl at `bowl`, `raise` metres higher than learned (a taller bottle), then runs it.
pub fn run_learned(
    spec: &RobotSpec,
    config: &Config,
    motion: &LearnedMotion,
    bowl: [f64; 3],
    raise: f64,
) -> Result<SkillRun, String> {
    let start_world = Vector3::from(BOWL) + Vector3::from(START);
    let rel = start_world - Vector3::from(bowl);
    let end = motion.mean.last().ok_or("the motion is empty")?;
    let start = [rel.x, rel.y, rel.z, motion.mean[0][3]];
    let goal = [end[0], end[1], end[2] + raise, end[3]];
    let morphed = motion
        .morph(&start, &goal, 1.5)
        .map_err(|e| e.to_string())?;
    check_reach(spec, &morphed, bowl)?;
    let dt = motion.dt;
    let rows = morphed.clone();
    let f = move |t: f64| {
        let i = ((t / dt).floor() as usize).min(rows.len() - 1);
        let j = (i + 1).min(rows.len() - 1);
        let u = (t / dt - i as f64).clamp(0.0, 1.0);
        std::array::from_fn(|k| rows[i][k] + (rows[j][k] - rows[i][k]) * u)
    };
    let duration = dt * (morphed.len() - 1) as f64;
    let scene = Scene {
        particles: Vec::new(),
        moves: Vec::new(),
        placement: None,
        table: Some(crate::task::Table {
            center: [0.45, 0.0, bowl[2] - 0.05],
            half_extents: [0.30, 0.45, 0.02],
        }),
        objects: vec![bowl_at(Point3::from(bowl))],
    };
    let log = run_skill(spec, config, &scene, bowl, Box::new(f), duration)?;
    Ok(SkillRun { morphed, dt, log })
}
