//! Anytime execution (iOA Fig. 4) as a controller node over the body: for each joint goal in
//! turn the arm commits to the next edge of the best RRT* path ([`crate::motion::planning::anytime`]),
//! the edge is timed within the joint limits ([`crate::motion::planning::post::Trajectory`]) and streamed
//! as position targets every command cycle, while the planner improves the rest of the path a
//! fixed number of iterations per cycle (so a lockstep run stays deterministic).

use std::sync::{Arc, Mutex};

use crate::clock::LoopKind;
use crate::hardware::Hardware;
use crate::motion::planning::anytime::Anytime;
use crate::motion::planning::anytime::{ExecSettings, GoalReport};
use crate::motion::planning::post::Trajectory;
use crate::motion::planning::space::{Space, Validity};
use crate::msg::{JointCommand, JointStates, JointTarget};
use crate::runtime::drive::{drive, inputs, outputs};
use crate::runtime::{Io, Node, NodeError, SharedBody, Stop};

/// The goal being driven to.
struct Leg<'a, V: Validity + ?Sized> {
    plan: Anytime<'a, V>,
    history: Vec<(f64, f64)>,
    executed: Vec<Vec<f64>>,
    segment: Option<(Trajectory, f64)>,
    arrived: Option<f64>,
}

/// The anytime executor.
struct AnytimeExecutor<'a, V: Validity + ?Sized> {
    space: &'a Space,
    validity: &'a V,
    dofs: Vec<usize>,
    n: usize,
    vmax: Vec<f64>,
    amax: Vec<f64>,
    goals: Vec<Vec<f64>>,
    settings: ExecSettings,
    seed: u64,
    next_goal: usize,
    here: Vec<f64>,
    cmd: Vec<f64>,
    leg: Option<Leg<'a, V>>,
    reports: Arc<Mutex<Vec<GoalReport>>>,
}

impl<'a, V: Validity + ?Sized> AnytimeExecutor<'a, V> {
    fn report(&self, r: GoalReport) -> Result<(), NodeError> {
        self.reports
            .lock()
            .map_err(|_| NodeError("the execution's reports were poisoned".into()))?
            .push(r);
        Ok(())
    }

    /// Starts planning to the next goal; `false` when none is left.
    fn next_leg(&mut self) -> Result<bool, NodeError> {
        while self.next_goal < self.goals.len() {
            let gi = self.next_goal;
            self.next_goal += 1;
            match Anytime::new(
                self.space,
                self.validity,
                &self.here,
                &self.goals[gi],
                self.settings.planner,
                self.seed.wrapping_add(gi as u64),
                self.settings.first_iterations,
            ) {
                Some(plan) => {
                    self.leg = Some(Leg {
                        plan,
                        history: Vec::new(),
                        executed: vec![self.here.clone()],
                        segment: None,
                        arrived: None,
                    });
                    return Ok(true);
                }
                // No path: the rest of the sequence starts from where the arm is.
                None => self.report(GoalReport {
                    reached: false,
                    final_error: f64::NAN,
                    cost_history: Vec::new(),
                    switches: 0,
                    executed: vec![self.here.clone()],
                    arrived_at_s: f64::NAN,
                })?,
            }
        }
        Ok(false)
    }
}

impl<'a, V: Validity + ?Sized + Sync> Node for AnytimeExecutor<'a, V> {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let now = io.now().secs();
        if self.leg.is_none() && !self.next_leg()? {
            io.request_stop("every goal was driven to");
            return Ok(());
        }
        let Some(leg) = self.leg.as_mut() else {
            return Ok(());
        };
        // Settled at the goal: measure how close the arm came, on the delivered joint states.
        if let Some(t) = leg.arrived
            && now - t >= self.settings.settle_s
        {
            let q = io
                .latest::<JointStates>(inputs::STATES)
                .ok_or_else(|| NodeError("no joint states from the body".into()))?;
            let goal = &self.goals[self.next_goal - 1];
            let final_error = self
                .dofs
                .iter()
                .zip(goal)
                .map(|(&d, g)| (q.position[d] - g).abs())
                .fold(0.0, f64::max);
            let Some(leg) = self.leg.take() else {
                return Ok(());
            };
            self.report(GoalReport {
                reached: true,
                final_error,
                cost_history: leg.history,
                switches: leg.plan.switches(),
                executed: leg.executed,
                arrived_at_s: t,
            })?;
            if !self.next_leg()? {
                io.request_stop("every goal was driven to");
                return Ok(());
            }
        }
        let Some(leg) = self.leg.as_mut() else {
            return Ok(());
        };
        let done = leg
            .segment
            .as_ref()
            .is_none_or(|(tr, t0)| now - t0 >= tr.duration());
        if done && leg.arrived.is_none() {
            if leg.segment.is_some() {
                self.here = self.cmd.clone();
            }
            leg.history.push((now, leg.plan.total_cost()));
            match leg.plan.commit_next() {
                Some(next) => {
                    let tr =
                        Trajectory::new(&[self.here.clone(), next.clone()], &self.vmax, &self.amax)
                            .map_err(|e| {
                                NodeError(format!("the limits cannot time an edge: {e}"))
                            })?;
                    leg.executed.push(next);
                    leg.segment = Some((tr, now));
                }
                None => leg.arrived = Some(now),
            }
        }
        if let Some((tr, t0)) = &leg.segment {
            self.cmd = tr.sample(now - t0).0;
        }
        let mut targets: Vec<Option<JointTarget>> = vec![None; self.n];
        for (&d, &q) in self.dofs.iter().zip(&self.cmd) {
            targets[d] = Some(JointTarget::Position(q));
        }
        io.publish(outputs::COMMANDS, JointCommand { targets });
        if leg.arrived.is_none() {
            leg.plan.improve(self.settings.iterations_per_cycle);
        }
        Ok(())
    }
}

/// Moves `dofs` of the robot in `body` (its schedule `loops`, commands on `link`) through
/// `goals` in order, anytime. `space` and `validity` are over the arm's joints (in `dofs`
/// order); `start` is where the arm stands (at rest); `vmax` its joints' speed limits.
#[allow(clippy::too_many_arguments)]
pub fn execute_goals<H: Hardware + Send + 'static, V: Validity + ?Sized + Sync>(
    body: SharedBody<H>,
    loops: &[(LoopKind, u64)],
    link: LoopKind,
    dofs: &[usize],
    vmax: &[f64],
    space: &Space,
    validity: &V,
    start: &[f64],
    goals: &[Vec<f64>],
    settings: &ExecSettings,
    seed: u64,
) -> Result<Vec<GoalReport>, String> {
    let vmax: Vec<f64> = vmax.iter().map(|v| v * settings.speed_scale).collect();
    let amax = vec![settings.acceleration; dofs.len()];
    // Limits that cannot time a motion (zero, negative, NaN): nothing can be executed.
    if Trajectory::new(&[start.to_vec(), start.to_vec()], &vmax, &amax).is_err() {
        return Ok(goals
            .iter()
            .map(|_| GoalReport {
                reached: false,
                final_error: f64::NAN,
                cost_history: Vec::new(),
                switches: 0,
                executed: vec![start.to_vec()],
                arrived_at_s: f64::NAN,
            })
            .collect());
    }
    let n = body
        .lock()
        .map_err(|_| "the body's lock was poisoned")?
        .spec()
        .dof_count();
    let reports = Arc::new(Mutex::new(Vec::new()));
    let exec = AnytimeExecutor {
        space,
        validity,
        dofs: dofs.to_vec(),
        n,
        vmax,
        amax,
        goals: goals.to_vec(),
        settings: *settings,
        seed,
        next_goal: 0,
        here: start.to_vec(),
        cmd: start.to_vec(),
        leg: None,
        reports: reports.clone(),
    };
    // The schedule ticks at its shortest loop (the DSP's).
    let tick_us = loops
        .iter()
        .map(|l| l.1)
        .min()
        .ok_or("the body has no schedule")?;
    let (stop, _) = drive(
        body,
        loops,
        link,
        tick_us,
        Box::new(exec),
        u64::MAX,
        &mut |_, _| {},
    )?;
    match stop {
        Stop::Requested { .. } | Stop::Completed { .. } | Stop::Finished => {}
        other => return Err(other.describe()),
    }
    let r = reports
        .lock()
        .map_err(|_| "the execution's reports were poisoned")?;
    Ok(r.clone())
}
