//! The grasp behaviour as the behaviour generation carries it out, after iOA's Fig. 4: set the
//! target positions (a pre-grasp before the perceived object, then the grasp), plan to the
//! first with RRT* around the perceived table and the other objects, move each joint along the
//! timed path, check that the arm arrived (else plan again from where it is), move in along a
//! straight line, and close the hand until its fingers touch. The grasp is earned: it is done
//! only when the body reports that the hand holds something.
//!
//! Planning runs within one link cycle with a fixed iteration budget (`[motion.grasp]`), so a
//! lockstep run stays reproducible; in real time that cycle is late by the planning time.

use nalgebra::Vector3;

use crate::config::GraspConfig;
use crate::motion::collision::scene::PlanningScene;
use crate::motion::grasp::{GraspGeometry, GraspPoses};
use crate::motion::learned::profile::min_jerk;
use crate::motion::planning::arm::{ArmProblem, closer_arm};
use crate::motion::planning::planner::{Budget, PlannerKind, plan};
use crate::motion::planning::post::{Trajectory, shortcut};
use crate::motion::planning::rrt_star::RrtStarSettings;
use crate::motion::{Chain, Validity};
use crate::msg::{GripState, TrackedObject};
use crate::robot::RobotSpec;

/// The held object's centre in the palm-point frame, its axis, and the side the fingers close
/// to: Mybot-KSR's hands close their fingers towards the palm's +y about axes along x
/// (`robots/mybot-ksr.urdf`; `tests/robots.rs` checks that they close around a 6.6 cm bottle
/// held so).
pub const MYBOT_GRASP: GraspGeometry = GraspGeometry {
    centre_in_palm: Vector3::new(0.0, 0.0455, 0.0),
    axis_in_palm: Vector3::new(1.0, 0.0, 0.0),
    closing: Vector3::new(0.0, 1.0, 0.0),
    standoff: 0.08,
    lift: 0.03,
};

/// How far the table top's box reaches below the perceived plane (m).
const TABLE_THICKNESS: f64 = 0.04;
/// How much wider than seen the other objects are kept clear of (m).
const OBJECT_MARGIN: f64 = 0.015;
/// The most plans one grasp makes to its pre-grasp (Fig. 4's loop) before it fails.
const MAX_PLANS: usize = 3;

/// Where a grasp is.
enum Phase {
    /// Following the planned path to the pre-grasp.
    ToPregrasp { traj: Trajectory, t0: f64 },
    /// Moving in from the pre-grasp.
    MoveIn { t0: f64 },
    /// The hand closing.
    Closing { t0: f64 },
}

/// One grasp being carried out.
pub struct Grasp {
    /// The arm's robot DOFs.
    pub dofs: Vec<usize>,
    /// The hand that closes.
    pub hand: String,
    palm: Chain,
    geometry: GraspGeometry,
    poses: GraspPoses,
    centre: Vector3<f64>,
    problem: ArmProblem,
    phase: Phase,
    plans: usize,
    /// The arm's last command.
    pub q: Vec<f64>,
}

/// What a grasp does this cycle.
pub enum Step {
    /// Command the arm to these joint positions.
    Arm(Vec<f64>),
    /// Close the hand (and hold the arm).
    Close,
    /// The hand holds the object.
    Held,
    /// It failed, and why.
    Failed(String),
}

/// Everything a grasp is planned from.
pub struct GraspInput<'a> {
    /// The robot, with its base pose where the body measures it.
    pub spec: &'a RobotSpec,
    /// The measured joints.
    pub q: &'a [f64],
    /// The object to grasp, as tracked.
    pub target: &'a TrackedObject,
    /// The other tracked objects (obstacles).
    pub others: Vec<&'a TrackedObject>,
    /// Points on the perceived table top (world).
    pub table: &'a [[f64; 3]],
}

impl Grasp {
    /// Plans a grasp of `input.target` with the arm closer to it.
    pub fn begin(
        input: &GraspInput<'_>,
        config: &GraspConfig,
        rrt: &RrtStarSettings,
        t: f64,
        seed: u64,
    ) -> Result<Self, String> {
        let spec = input.spec;
        // The object stands on the table, its seen height above the table top; the hand takes it
        // at `height_fraction` of that height (the centroid of the points seen is no guide: it
        // lies where the camera sees most, near the top).
        let p = input.target.position;
        let top = if input.table.is_empty() {
            p[2] - input.target.half_extents[0]
        } else {
            input.table.iter().map(|q| q[2]).sum::<f64>() / input.table.len() as f64
        };
        // Perception keeps an object's points from `above_m` over the table (the run's
        // perception node uses the default settings): its seen height starts there.
        let above = crate::perception::SegmentSettings::default().above_m;
        let height = 2.0 * input.target.half_extents[0] + above;
        let centre = Vector3::new(p[0], p[1], top + config.height_fraction * height);
        let arm = closer_arm(spec, input.q, &centre.into()).ok_or("the robot has no arm")?;
        let hand = spec
            .hands
            .iter()
            .find(|h| h.palm == arm.tip)
            .ok_or_else(|| format!("arm '{}' has no hand at its tip", arm.name))?
            .name
            .clone();
        let others: Vec<(String, [f64; 3], [f64; 3])> = input
            .others
            .iter()
            .map(|o| (o.class.clone(), o.position, o.half_extents))
            .collect();
        let scene =
            PlanningScene::from_perceived(input.table, TABLE_THICKNESS, &others, OBJECT_MARGIN);
        let problem = ArmProblem::new(spec, arm, input.q, &scene)?;
        let q0 = problem.arm_q(input.q);
        let geometry = GraspGeometry {
            standoff: config.standoff,
            lift: config.lift,
            ..MYBOT_GRASP
        };
        // Where the hand comes from: the robot, towards the object.
        let b = spec.base_pose.translation.vector;
        let approach = Vector3::new(centre.x - b.x, centre.y - b.y, 0.0).normalize();
        let valid = |q: &[f64]| problem.checker.is_valid(q);
        let poses = geometry
            .poses(&problem.chain, &centre, &q0, &approach, &valid)
            .map_err(|e| format!("{} arm: {e}", arm.name))?;
        let mut g = Self {
            dofs: arm.dofs.clone(),
            hand,
            palm: problem.chain.clone(),
            geometry,
            poses,
            centre,
            problem,
            phase: Phase::MoveIn { t0: t },
            plans: 0,
            q: q0.clone(),
        };
        g.plan_to_pregrasp(&q0, config, rrt, t, seed)?;
        Ok(g)
    }

    fn plan_to_pregrasp(
        &mut self,
        from: &[f64],
        config: &GraspConfig,
        rrt: &RrtStarSettings,
        t: f64,
        seed: u64,
    ) -> Result<(), String> {
        self.plans += 1;
        let p = &self.problem;
        let report = plan(
            &p.space,
            &p.checker,
            from,
            &self.poses.pregrasp,
            PlannerKind::RrtStar,
            rrt,
            Budget {
                time_s: f64::INFINITY,
                iterations: Some(config.iterations),
            },
            seed,
        )
        .map_err(|e| format!("no path to the pre-grasp: {e}"))?;
        let path = report.path.ok_or_else(|| {
            format!(
                "RRT* found no path to the pre-grasp in {} iterations (closest {:.2} rad)",
                report.iterations, report.closest_to_goal
            )
        })?;
        let path = shortcut(&p.space, &p.checker, &path, 50, seed);
        let traj = timed(&self.palm, &path, config.speed_scale)?;
        self.phase = Phase::ToPregrasp { traj, t0: t };
        Ok(())
    }

    /// The next step at time `t`, from the measured arm joints `q_arm` and grip state.
    pub fn step(
        &mut self,
        t: f64,
        q_arm: &[f64],
        grip: Option<&GripState>,
        config: &GraspConfig,
        rrt: &RrtStarSettings,
        seed: u64,
    ) -> Step {
        match &self.phase {
            Phase::ToPregrasp { traj, t0 } => {
                let (q, _) = traj.sample(t - t0);
                if t - t0 < traj.duration() + 0.3 {
                    self.q = q.clone();
                    return Step::Arm(q);
                }
                let off = q_arm
                    .iter()
                    .zip(&self.poses.pregrasp)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                if off <= config.arrived_rad {
                    self.phase = Phase::MoveIn { t0: t };
                    return Step::Arm(self.q.clone());
                }
                // Not arrived (Fig. 4): plan again from where the arm is.
                if self.plans >= MAX_PLANS {
                    return Step::Failed(format!(
                        "the arm did not reach the pre-grasp after {} plans ({off:.3} rad off)",
                        self.plans
                    ));
                }
                let here = q_arm.to_vec();
                match self.plan_to_pregrasp(&here, config, rrt, t, seed + self.plans as u64) {
                    Ok(()) => Step::Arm(self.q.clone()),
                    Err(e) => Step::Failed(e),
                }
            }
            Phase::MoveIn { t0 } => {
                let u = min_jerk((t - t0) / config.move_in_s);
                let c = self.poses.pregrasp_centre + (self.centre - self.poses.pregrasp_centre) * u;
                let geometry = self.geometry;
                let chain = geometry.held_chain(&self.palm);
                let (q, _, _) = chain.ik_point_axis(
                    &c,
                    &geometry.axis_in_palm,
                    &Vector3::z(),
                    &self.q,
                    30,
                    0.02,
                );
                self.q = q.clone();
                if u >= 1.0 {
                    self.phase = Phase::Closing { t0: t };
                    return Step::Close;
                }
                Step::Arm(q)
            }
            Phase::Closing { t0 } => {
                let held = grip.is_some_and(|g| g.holding.iter().any(|(h, _)| *h == self.hand));
                if held {
                    Step::Held
                } else if t - t0 > config.close_timeout_s {
                    Step::Failed(format!(
                        "the {} hand closed and holds nothing: its fingers did not close on the \
                         object",
                        self.hand
                    ))
                } else {
                    Step::Arm(self.q.clone())
                }
            }
        }
    }
}

/// `path` timed within `speed_scale` of the joints' speed limits.
fn timed(chain: &Chain, path: &[Vec<f64>], speed_scale: f64) -> Result<Trajectory, String> {
    let vmax: Vec<f64> = chain
        .joints
        .iter()
        .map(|j| j.velocity * speed_scale)
        .collect();
    let amax = vec![2.0; vmax.len()];
    Trajectory::new(path, &vmax, &amax).map_err(|e| e.to_string())
}
