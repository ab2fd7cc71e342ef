//! Executing planned motions through the [`Hardware`] trait: a sequence of joint goals is
//! planned in turn, each anytime (see [`super::anytime`]); the committed edges are timed within
//! the joint limits and streamed as position targets every command cycle of the link, while the
//! planner improves the rest of the path a fixed number of iterations per cycle (so a lockstep
//! run stays deterministic).

use serde::Serialize;

use super::anytime::Anytime;
use super::post::Trajectory;
use super::rrt_star::RrtStarSettings;
use super::space::{Space, Validity};
use crate::clock::{LoopKind, Schedule};
use crate::hardware::{Hardware, JointTarget};

/// Settings of anytime execution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecSettings {
    /// The planner's settings.
    pub planner: RrtStarSettings,
    /// Iterations to find the first path to each goal before giving up.
    pub first_iterations: u64,
    /// Planner iterations per command cycle while the arm moves.
    pub iterations_per_cycle: u64,
    /// Fraction of each joint's speed limit used.
    pub speed_scale: f64,
    /// Joint acceleration limit (rad/s^2), every joint.
    pub acceleration: f64,
    /// Time held at each goal before measuring how close the arm came (s).
    pub settle_s: f64,
}

impl Default for ExecSettings {
    fn default() -> Self {
        Self {
            planner: RrtStarSettings::default(),
            first_iterations: 20_000,
            iterations_per_cycle: 20,
            speed_scale: 0.5,
            acceleration: 4.0,
            settle_s: 0.5,
        }
    }
}

/// What happened on the way to one goal.
#[derive(Debug, Clone, Serialize)]
pub struct GoalReport {
    /// Whether a path was found and driven to its end.
    pub reached: bool,
    /// Largest joint error from the goal after settling (rad).
    pub final_error: f64,
    /// The total planned cost (committed plus best remaining, rad) at each commit, with the
    /// simulated time (s); never increasing.
    pub cost_history: Vec<(f64, f64)>,
    /// Times the arm switched to a better path while moving.
    pub switches: usize,
    /// The states the arm was commanded through, start first.
    pub executed: Vec<Vec<f64>>,
    /// Simulated time when the goal was reached (s).
    pub arrived_at_s: f64,
}

/// Moves `dofs` of the robot behind `hw` through `goals` in order. `space` and `validity` are
/// over the arm's joints (in `dofs` order); `start` is where the arm stands (at rest).
#[allow(clippy::too_many_arguments)]
pub fn execute_goals<H: Hardware + ?Sized, V: Validity + ?Sized>(
    hw: &mut H,
    schedule: &mut Schedule,
    command_loop: LoopKind,
    dofs: &[usize],
    vmax: &[f64],
    space: &Space,
    validity: &V,
    start: &[f64],
    goals: &[Vec<f64>],
    settings: &ExecSettings,
    seed: u64,
) -> Vec<GoalReport> {
    let vmax: Vec<f64> = vmax.iter().map(|v| v * settings.speed_scale).collect();
    let amax = vec![settings.acceleration; dofs.len()];
    // Limits that cannot time a motion (zero, negative, NaN): nothing can be executed.
    if Trajectory::new(&[start.to_vec(), start.to_vec()], &vmax, &amax).is_err() {
        return goals
            .iter()
            .map(|_| GoalReport {
                reached: false,
                final_error: f64::NAN,
                cost_history: Vec::new(),
                switches: 0,
                executed: vec![start.to_vec()],
                arrived_at_s: f64::NAN,
            })
            .collect();
    }
    let mut reports = Vec::new();
    let mut here = start.to_vec();
    for (gi, goal) in goals.iter().enumerate() {
        let Some(mut plan) = Anytime::new(
            space,
            validity,
            &here,
            goal,
            settings.planner,
            seed.wrapping_add(gi as u64),
            settings.first_iterations,
        ) else {
            reports.push(GoalReport {
                reached: false,
                final_error: f64::NAN,
                cost_history: Vec::new(),
                switches: 0,
                executed: vec![here.clone()],
                arrived_at_s: f64::NAN,
            });
            // The rest of the sequence starts from where the arm is.
            continue;
        };
        let mut history = Vec::new();
        let mut executed = vec![here.clone()];
        let mut segment: Option<(Trajectory, f64)> = None;
        let mut arrived: Option<f64> = None;
        let mut cmd = here.clone();
        loop {
            let tick = schedule.next_tick();
            let now = tick.now.secs();
            if tick.fires(command_loop) {
                let done = segment
                    .as_ref()
                    .is_none_or(|(tr, t0)| now - t0 >= tr.duration());
                if done && arrived.is_none() {
                    if segment.is_some() {
                        here = cmd.clone();
                    }
                    history.push((now, plan.total_cost()));
                    match plan.commit_next() {
                        Some(next) => {
                            let tr = Trajectory::new(&[here.clone(), next.clone()], &vmax, &amax)
                                .expect("the limits were checked above");
                            executed.push(next);
                            segment = Some((tr, now));
                        }
                        None => arrived = Some(now),
                    }
                }
                if let Some((tr, t0)) = &segment {
                    cmd = tr.sample(now - t0).0;
                }
                let mut targets: Vec<Option<JointTarget>> = vec![None; hw.spec().dof_count()];
                for (&d, &q) in dofs.iter().zip(&cmd) {
                    targets[d] = Some(JointTarget::Position(q));
                }
                let _ = hw.command(&targets);
                if arrived.is_none() {
                    plan.improve(settings.iterations_per_cycle);
                }
            }
            hw.step(&tick);
            if arrived.is_some_and(|t| now - t >= settings.settle_s) {
                break;
            }
        }
        let q = &hw.sensors().joints;
        let final_error = dofs
            .iter()
            .zip(goal)
            .map(|(&d, g)| (q[d].position - g).abs())
            .fold(0.0, f64::max);
        reports.push(GoalReport {
            reached: true,
            final_error,
            cost_history: history,
            switches: plan.switches(),
            executed,
            arrived_at_s: arrived.unwrap_or(f64::NAN),
        });
    }
    reports
}
