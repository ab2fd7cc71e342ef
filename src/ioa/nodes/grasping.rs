//! The grasp behaviour as the behaviour generation carries it out, after iOA's Fig. 4: set the
//! target positions (a pre-grasp before the perceived object, then the grasp), plan to the
//! first with RRT* around the perceived table and the other objects, move each joint along the
//! timed path, check that the arm arrived (else plan again from where it is), move in along a
//! straight line, and close the hand until its fingers touch. The grasp is earned: it is done
//! only when the body reports that the hand holds something. A hand that closed on nothing
//! opens and draws back to the pre-grasp before the grasp fails, so that the next one is
//! planned from where the object is seen to be then.
//!
//! The path to the pre-grasp is driven the anytime way of Fig. 4 (Karaman et al. 2011,
//! [`crate::motion::planning::anytime`]): the arm commits to the next edge of the best RRT*
//! path and drives it while the planner improves the rest, a fixed number of iterations each
//! link cycle, switching to a better path ahead when it finds one. The first plan runs within
//! one link cycle; every budget is an iteration count (`[motion.grasp]`), so a lockstep run
//! stays reproducible; in real time the first cycle is late by the planning time.

use nalgebra::Vector3;

use crate::config::GraspConfig;
use crate::motion::carry::Held;
use crate::motion::collision::scene::PlanningScene;
use crate::motion::grasp::{GraspGeometry, GraspPoses};
use crate::motion::learned::profile::min_jerk;
use crate::motion::planning::anytime::{Anytime, DetachedAnytime};
use crate::motion::planning::arm::{ArmProblem, closer_arm};
use crate::motion::planning::post::Trajectory;
use crate::motion::planning::rrt_star::RrtStarSettings;
use crate::motion::{Chain, Validity};
use crate::msg::{GripState, TrackedObject};
use crate::robot::RobotSpec;

/// The held object's centre in the palm-point frame, its axis, and the side the fingers close
/// to: Mybot-KSR's hands close their fingers towards the palm's +y about axes along x
/// (`robots/mybot-ksr.urdf`; `tests/robots.rs` checks that they close around a 6.6 cm bottle
/// held so). The centre is 5.8 cm before the palm point: a 3.3 cm bottle then clears the open
/// thumb, whose link stands 2.2 cm proud of it, by 3 mm. (Held against the palm, at 4.55 cm,
/// the open thumb is inside the bottle: the hand moving in pushed it 6 cm and tipped it 16
/// degrees before the fingers closed, and the robot carried a bottle it thought upright.)
pub const MYBOT_GRASP: GraspGeometry = GraspGeometry {
    centre_in_palm: Vector3::new(0.0, 0.058, 0.0),
    axis_in_palm: Vector3::new(1.0, 0.0, 0.0),
    closing: Vector3::new(0.0, 1.0, 0.0),
    standoff: 0.08,
    lift: 0.03,
};

/// How far the table top's box reaches below the perceived plane (m).
const TABLE_THICKNESS: f64 = 0.04;
/// How much wider than seen the other objects are kept clear of (m).
const OBJECT_MARGIN: f64 = 0.015;
/// How far the hand is tried lifted out of the target's seen extent before planning (m).
const ESCAPE_LIFTS_M: [f64; 4] = [0.03, 0.06, 0.09, 0.12];
/// How long the arm holds the pre-grasp after its last edge before arrival is checked (s).
const ARRIVAL_WAIT_S: f64 = 0.3;
/// The most plans one grasp makes to its pre-grasp (Fig. 4's loop) before it fails.
const MAX_PLANS: usize = 3;
/// How long a hand drawn back from a missed grasp waits at the pre-grasp before the grasp is
/// reported failed (s): the tracker, which smooths what it sees, then has the object where it
/// now stands, seen with the hand out of the way.
const DRAWN_BACK_WAIT_S: f64 = 0.5;

/// Which of a grasp's planning problems a path to the pre-grasp keeps to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Keep {
    /// Clear of the table, the other objects and the target.
    Around,
    /// Clear of the table and the other objects only (the hand starts within the target's
    /// seen extent and no lift takes it out).
    OffTheRest,
}

impl Keep {
    /// The planning problem of the two (`around`, `off_the_rest`) that a path keeps to.
    fn of<'a>(self, around: &'a ArmProblem, off_the_rest: &'a ArmProblem) -> &'a ArmProblem {
        match self {
            Keep::Around => around,
            Keep::OffTheRest => off_the_rest,
        }
    }
}

/// The arm on its way to the pre-grasp, along an anytime plan.
struct Driving {
    /// The planner between cycles (taken out while it runs).
    plan: Option<DetachedAnytime>,
    keep: Keep,
    /// The edge being driven, timed, and when it began.
    segment: Trajectory,
    t0: f64,
    /// Where the edge ends.
    end: Vec<f64>,
    /// When the last edge ended (the plan is at the pre-grasp).
    ended: Option<f64>,
    /// The whole path's cost (committed plus best ahead, rad) when the arm set out.
    first_cost: f64,
}

/// Where a grasp is.
enum Phase {
    /// Driving the anytime plan to the pre-grasp.
    ToPregrasp(Box<Driving>),
    /// Moving in from the pre-grasp.
    MoveIn { t0: f64 },
    /// The hand closing.
    Closing { t0: f64 },
    /// The hand closed on nothing: opened, and drawn back out to the pre-grasp, `why`.
    DrawBack {
        t0: f64,
        from: Vector3<f64>,
        why: String,
    },
}

/// One grasp being carried out.
pub struct Grasp {
    /// The arm's robot DOFs.
    pub dofs: Vec<usize>,
    /// The hand that closes.
    pub hand: String,
    /// The object's class and radius, as seen (m).
    pub class: String,
    pub radius: f64,
    palm: Chain,
    geometry: GraspGeometry,
    poses: GraspPoses,
    centre: Vector3<f64>,
    /// The object's seen height below and above where the hand takes it (m).
    below: f64,
    above: f64,
    problem: ArmProblem,
    /// The arm among the table, the other objects and the target: the way to the pre-grasp.
    around: ArmProblem,
    phase: Phase,
    plans: usize,
    /// How the paths to the pre-grasp improved while the arm moved: each plan's cost when the
    /// arm set out and when it arrived (rad), and how often it switched to a better path ahead.
    improved: Vec<(f64, f64, usize)>,
    /// The arm's last command.
    pub q: Vec<f64>,
    /// The path to the pre-grasp as planned when it last changed, not yet taken.
    planned: Option<crate::msg::Trajectory>,
}

/// What a grasp does this cycle.
pub enum Step {
    /// Command the arm to these joint positions.
    Arm(Vec<f64>),
    /// Close the hand (and hold the arm).
    Close,
    /// Open the hand (and hold the arm).
    Open,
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
        let scene = perceived_scene(input.table, &input.others);
        let problem = ArmProblem::new(spec, arm, input.q, &scene)?;
        // The way to the pre-grasp goes around the target too: only the move in may touch it.
        // (The target as seen, without the others' margin: the open hand's pre-grasp is near.)
        let mut target = input.target.clone();
        for h in &mut target.half_extents[1..] {
            *h = (*h - OBJECT_MARGIN).max(0.005);
        }
        let mut all = input.others.clone();
        all.push(&target);
        let around = ArmProblem::new(spec, arm, input.q, &perceived_scene(input.table, &all))?;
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
        let clear = |q: &[f64]| around.checker.is_valid(q);
        let poses = geometry
            .poses(&problem.chain, &centre, &q0, &approach, (&valid, &clear))
            .map_err(|e| format!("{} arm: {e}", arm.name))?;
        let mut g = Self {
            dofs: arm.dofs.clone(),
            hand,
            class: input.target.class.clone(),
            radius: input.target.half_extents[1].max(input.target.half_extents[2]),
            palm: problem.chain.clone(),
            geometry,
            poses,
            centre,
            below: config.height_fraction * height,
            above: (1.0 - config.height_fraction) * height,
            problem,
            around,
            phase: Phase::MoveIn { t0: t },
            plans: 0,
            improved: Vec::new(),
            q: q0.clone(),
            planned: None,
        };
        g.plan_to_pregrasp(&q0, config, rrt, t, seed)?;
        Ok(g)
    }

    /// How the hand holds the object once it has closed on it, and where the object's top was
    /// seen before it was taken (world): where it is put back.
    pub fn held(&self) -> (Held, Vector3<f64>) {
        let held = Held {
            geometry: self.geometry,
            below: self.below,
            above: self.above,
        };
        (held, self.centre + Vector3::z() * self.above)
    }

    /// The arm that grasps.
    pub fn arm(&self) -> &crate::robot::ArmSpec {
        &self.problem.arm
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
        // Around the target too. An arm that starts within the target's seen extent (the hand
        // carried just over it) is first lifted straight up out of it; if no lift clears it,
        // the path keeps off the rest of the scene only.
        let mut start = from.to_vec();
        let mut lifted = None;
        if !self.around.checker.is_valid(from) {
            let tip = self.palm.fk(from);
            let axis = tip.rotation * self.geometry.axis_in_palm;
            for up in ESCAPE_LIFTS_M {
                let p = tip.translation.vector + Vector3::z() * up;
                let (q, miss, _) =
                    self.palm
                        .ik_point_axis(&p, &self.geometry.axis_in_palm, &axis, from, 60, 0.02);
                if miss < 0.005
                    && self.around.checker.is_valid(&q)
                    && self.problem.checker.is_valid(&q)
                {
                    lifted = Some(q);
                    break;
                }
            }
        }
        let keep = match &lifted {
            Some(q) => {
                start = q.clone();
                Keep::Around
            }
            None if self.around.checker.is_valid(from) => Keep::Around,
            None => Keep::OffTheRest,
        };
        let p = keep.of(&self.around, &self.problem);
        let mut plan = Anytime::new(
            &p.space,
            &p.checker,
            &start,
            &self.poses.pregrasp,
            *rrt,
            seed,
            config.iterations,
        )
        .ok_or_else(|| {
            format!(
                "RRT* found no path to the pre-grasp in {} iterations",
                config.iterations
            )
        })?;
        plan.improve(config.iterations.saturating_sub(plan.iterations()));
        let first_cost = plan.total_cost();
        // The first edge: the lift out of the target, if one was needed, else the plan's.
        let end = match lifted {
            Some(q) => q,
            None => plan.commit_next().unwrap_or_else(|| start.clone()),
        };
        let segment = timed(
            &self.palm,
            &[from.to_vec(), end.clone()],
            config.speed_scale,
        )?;
        self.planned = Some(planned_path(
            &self.palm,
            &self.dofs,
            from,
            plan.remaining_path(),
            config.speed_scale,
        )?);
        self.phase = Phase::ToPregrasp(Box::new(Driving {
            plan: Some(plan.detach()),
            keep,
            segment,
            t0: t,
            end,
            ended: None,
            first_cost,
        }));
        Ok(())
    }

    /// The RRT* path to the pre-grasp, timed, if it changed since this was last asked: when
    /// the arm sets out, and at each edge it commits to (the best path ahead then, which the
    /// planner may have improved), from the start of the edge being driven.
    pub fn take_planned(&mut self) -> Option<crate::msg::Trajectory> {
        self.planned.take()
    }

    /// How the paths to the pre-grasp improved while the arm moved: for each plan, its cost
    /// when the arm set out and when it arrived (rad), and how often the arm switched to a
    /// better path ahead.
    pub fn improvements(&self) -> &[(f64, f64, usize)] {
        &self.improved
    }

    /// One link cycle of driving the anytime plan at time `t`: the planner improves the path
    /// ahead, and when the edge being driven ends, the arm commits to the next. Returns the
    /// arm's command, or `None` once the last edge has been held for a moment.
    fn drive(&mut self, t: f64, config: &GraspConfig) -> Result<Option<Vec<f64>>, String> {
        let Phase::ToPregrasp(d) = &mut self.phase else {
            return Err("not driving to the pre-grasp".into());
        };
        let p = d.keep.of(&self.around, &self.problem);
        let state = d.plan.take().ok_or("the grasp's planner was lost")?;
        let mut plan = Anytime::attach(&p.space, &p.checker, state)
            .ok_or("the grasp's planner does not fit its arm")?;
        if d.ended.is_none() {
            plan.improve(config.iterations_per_cycle);
            if t - d.t0 >= d.segment.duration() {
                match plan.commit_next() {
                    Some(next) => {
                        d.segment = timed(
                            &self.palm,
                            &[d.end.clone(), next.clone()],
                            config.speed_scale,
                        )?;
                        self.planned = Some(planned_path(
                            &self.palm,
                            &self.dofs,
                            &d.end,
                            plan.remaining_path(),
                            config.speed_scale,
                        )?);
                        d.t0 = t;
                        d.end = next;
                    }
                    None => {
                        d.ended = Some(t);
                        self.improved
                            .push((d.first_cost, plan.total_cost(), plan.switches()));
                    }
                }
            }
        }
        d.plan = Some(plan.detach());
        if d.ended.is_some_and(|e| t - e >= ARRIVAL_WAIT_S) {
            return Ok(None);
        }
        Ok(Some(d.segment.sample(t - d.t0).0))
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
            Phase::ToPregrasp(_) => {
                match self.drive(t, config) {
                    Ok(Some(q)) => {
                        self.q = q.clone();
                        return Step::Arm(q);
                    }
                    Ok(None) => {}
                    Err(e) => return Step::Failed(e),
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
                    // A missed grasp (the object is not where it was seen): the hand opens and
                    // draws back the way it came, out of the camera's view of the object, and
                    // waits for perception to see it again before the grasp fails, so the one
                    // tried next is planned from where the object now is, with the hand clear.
                    self.phase = Phase::DrawBack {
                        t0: t,
                        from: self.centre,
                        why: format!(
                            "the {} hand closed and holds nothing: its fingers did not close on \
                             the object",
                            self.hand
                        ),
                    };
                    Step::Open
                } else {
                    Step::Arm(self.q.clone())
                }
            }
            Phase::DrawBack { t0, from, why } => {
                let u = min_jerk((t - t0) / config.move_in_s);
                let c = from + (self.poses.pregrasp_centre - from) * u;
                let why = why.clone();
                if t - t0 > config.move_in_s + DRAWN_BACK_WAIT_S {
                    return Step::Failed(format!(
                        "{why}; the hand was opened and drawn back to the pre-grasp"
                    ));
                }
                let chain = self.geometry.held_chain(&self.palm);
                let (q, _, _) = chain.ik_point_axis(
                    &c,
                    &self.geometry.axis_in_palm,
                    &Vector3::z(),
                    &self.q,
                    30,
                    0.02,
                );
                self.q = q.clone();
                Step::Arm(q)
            }
        }
    }
}

/// The planning scene as perception sees it: the table top (`table`, points on it) and the
/// `objects` as upright cylinders a little wider than seen.
pub fn perceived_scene(table: &[[f64; 3]], objects: &[&TrackedObject]) -> PlanningScene {
    let objects: Vec<(String, [f64; 3], [f64; 3])> = objects
        .iter()
        .map(|o| (o.class.clone(), o.position, o.half_extents))
        .collect();
    PlanningScene::from_perceived(table, TABLE_THICKNESS, &objects, OBJECT_MARGIN)
}

/// The path of the arm's `dofs` from `from` through the waypoints `ahead`, each edge timed as
/// the arm drives it (from rest to rest, [`timed`]).
fn planned_path(
    chain: &Chain,
    dofs: &[usize],
    from: &[f64],
    ahead: Vec<Vec<f64>>,
    speed_scale: f64,
) -> Result<crate::msg::Trajectory, String> {
    let path: Vec<Vec<f64>> = std::iter::once(from.to_vec()).chain(ahead).collect();
    let mut times = vec![0.0];
    for w in path.windows(2) {
        let edge = timed(chain, w, speed_scale)?;
        times.push(times.last().copied().unwrap_or(0.0) + edge.duration());
    }
    Ok(crate::msg::Trajectory {
        dofs: dofs.to_vec(),
        times,
        points: path,
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn tracked(class: &str, position: [f64; 3], half_extents: [f64; 3]) -> TrackedObject {
        TrackedObject {
            id: 0,
            class: class.into(),
            score: 1.0,
            color: [0.5; 3],
            position,
            half_extents,
            first_seen_us: 0,
            last_seen_us: 0,
            sightings: 10,
            visible: true,
            touching: None,
            missed_us: 0,
        }
    }

    /// How a path improved (first and last cost, switches), the last command, the pre-grasp.
    type Driven = ((f64, f64, usize), Vec<f64>, Vec<f64>);

    /// Drives a grasp of a bottle ahead and to the right, with perfect joint tracking, until the
    /// arm has reached the pre-grasp; returns how its path improved, the arm's last command and
    /// the pre-grasp.
    fn drive_to_pregrasp(
        obstacle: Option<TrackedObject>,
        iterations: u64,
    ) -> Result<Driven, String> {
        let data = crate::paths::DataRoot::at(env!("CARGO_MANIFEST_DIR"));
        let spec = crate::robot::load_robot(&data.robots(), "mybot-ksr").unwrap();
        let mut config = Config::builtin();
        config.motion.grasp.iterations = iterations;
        let mut q = spec.home.clone();
        for (joint, v) in &config.motion.approach.carry {
            q[spec.dof(joint).unwrap()] = *v;
        }
        let table: Vec<[f64; 3]> = (0..5)
            .flat_map(|i| (0..5).map(move |j| [0.3 + 0.1 * i as f64, -0.4 + 0.2 * j as f64, 0.70]))
            .collect();
        let bottle = tracked("red bottle", [0.30, -0.25, 0.81], [0.11, 0.033, 0.033]);
        let input = GraspInput {
            spec: &spec,
            q: &q,
            target: &bottle,
            others: obstacle.iter().collect(),
            table: &table,
        };
        let (g_config, rrt) = (&config.motion.grasp, &config.motion.rrt_star);
        let mut g = Grasp::begin(&input, g_config, rrt, 0.0, 1)?;
        let mut t = 0.0;
        while g.improvements().is_empty() && t < 60.0 {
            t += 0.01;
            let q_arm = g.q.clone();
            if let Step::Failed(e) = g.step(t, &q_arm, None, g_config, rrt, 1) {
                return Err(e);
            }
        }
        let improved = g.improvements().first().copied().ok_or("never arrived")?;
        Ok((improved, g.q.clone(), g.poses.pregrasp.clone()))
    }

    #[test]
    fn the_arm_drives_its_anytime_plan_edge_by_edge_to_the_pregrasp() {
        // With the first plan's budget at its least (100 iterations) and the default, with and
        // without a can beside the way: the arm, driven edge by edge while the planner works
        // on the rest, ends on the pre-grasp, and the path never got longer. (Here, as in the
        // pour, the first path is already within 2 % of the straight line, the lower bound,
        // so the planner has nothing left to shorten: `tests/motion.rs` shows it shortening.)
        for iterations in [100, 1500] {
            for can in [None, Some([0.22, -0.2])] {
                let o = can.map(|c| tracked("can", [c[0], c[1], 0.80], [0.10, 0.03, 0.03]));
                let ((first, last, _), q, pregrasp) = drive_to_pregrasp(o, iterations).unwrap();
                assert!(last <= first + 1e-12, "{first} -> {last}");
                assert!(first < 1.0, "{first} rad");
                let off = q
                    .iter()
                    .zip(&pregrasp)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    off < 1e-9,
                    "the last command is {off} rad off the pre-grasp"
                );
            }
        }
    }
}
