//! Running a planner on a query within a budget, and what it reports: success, time to the
//! first solution, the cost over time, the path.

use std::time::Instant;

use serde::Serialize;

use crate::motion::planning::rrt_connect::RrtConnect;
use crate::motion::planning::rrt_star::{RrtStar, RrtStarSettings};
use crate::motion::planning::space::{Space, Validity, path_length};

/// Which planner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerKind {
    /// Asymptotically optimal, anytime.
    RrtStar,
    /// Fast first solution, not improved.
    RrtConnect,
}

impl PlannerKind {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PlannerKind::RrtStar => "rrt-star",
            PlannerKind::RrtConnect => "rrt-connect",
        }
    }
}

/// How long a planner may run: wall-clock time, iterations, or both (whichever ends first).
/// An iteration budget alone makes a run reproducible from its seed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Budget {
    /// Wall-clock seconds.
    pub time_s: f64,
    /// Iterations.
    pub iterations: Option<u64>,
}

/// Why planning could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// The start state collides or is outside the limits.
    #[error("the start is invalid: {}", .0.join("; "))]
    StartInvalid(Vec<String>),
    /// The goal state collides or is outside the limits.
    #[error("the goal is invalid: {}", .0.join("; "))]
    GoalInvalid(Vec<String>),
    /// Start or goal has the wrong number of joints.
    #[error("{what} has {got} joint values; the arm has {want}")]
    Dimension {
        what: &'static str,
        got: usize,
        want: usize,
    },
}

/// The result of one planning run.
#[derive(Debug, Clone, Serialize)]
pub struct PlanReport {
    /// Planner name.
    pub planner: &'static str,
    /// Whether a path was found.
    pub success: bool,
    /// Wall-clock time to the first solution (ms).
    pub time_to_first_solution_ms: Option<f64>,
    /// Best cost (joint-space length, rad) 0.1 s after the start.
    pub cost_at_0_1s: Option<f64>,
    /// Best cost 1 s after the start.
    pub cost_at_1s: Option<f64>,
    /// Best cost when the budget ran out.
    pub final_cost: Option<f64>,
    /// Every improvement: (ms since start, cost).
    pub improvements: Vec<(f64, f64)>,
    /// Iterations run.
    pub iterations: u64,
    /// Tree nodes at the end.
    pub nodes: usize,
    /// Wall-clock time used (ms).
    pub elapsed_ms: f64,
    /// Joint-space distance from the goal of the closest state the planner reached (0 when it
    /// succeeded): the best partial result.
    pub closest_to_goal: f64,
    /// The best path, start first.
    pub path: Option<Vec<Vec<f64>>>,
}

impl PlanReport {
    /// The best cost at `ms` milliseconds (`None` if the run ended before, or had no solution
    /// yet).
    pub fn cost_at(&self, ms: f64) -> Option<f64> {
        if self.elapsed_ms < ms && self.planner == PlannerKind::RrtStar.name() {
            return None;
        }
        self.improvements
            .iter()
            .take_while(|(t, _)| *t <= ms)
            .last()
            .map(|(_, c)| *c)
    }
}

/// Checks the query: dimensions, start and goal validity.
pub fn check_query<V: Validity + ?Sized>(
    v: &V,
    start: &[f64],
    goal: &[f64],
) -> Result<(), PlanError> {
    for (what, q) in [("the start", start), ("the goal", goal)] {
        if q.len() != v.dim() {
            return Err(PlanError::Dimension {
                what,
                got: q.len(),
                want: v.dim(),
            });
        }
    }
    if !v.is_valid(start) {
        return Err(PlanError::StartInvalid(v.explain(start)));
    }
    if !v.is_valid(goal) {
        return Err(PlanError::GoalInvalid(v.explain(goal)));
    }
    Ok(())
}

/// Plans from `start` to `goal` with `kind` within `budget`. RRT* runs until the budget ends,
/// improving its path; RRT-Connect stops at its first solution.
#[allow(clippy::too_many_arguments)]
pub fn plan<V: Validity + ?Sized>(
    space: &Space,
    v: &V,
    start: &[f64],
    goal: &[f64],
    kind: PlannerKind,
    settings: &RrtStarSettings,
    budget: Budget,
    seed: u64,
) -> Result<PlanReport, PlanError> {
    plan_until(space, v, start, goal, kind, settings, budget, seed, &|| {
        false
    })
}

/// [`plan`], ending early (with what it has) as soon as `stop` says so: a signal, a caller
/// that no longer needs the path. `stop` is asked every iteration.
#[allow(clippy::too_many_arguments)]
pub fn plan_until<V: Validity + ?Sized>(
    space: &Space,
    v: &V,
    start: &[f64],
    goal: &[f64],
    kind: PlannerKind,
    settings: &RrtStarSettings,
    budget: Budget,
    seed: u64,
    stop: &dyn Fn() -> bool,
) -> Result<PlanReport, PlanError> {
    check_query(v, start, goal)?;
    let t0 = Instant::now();
    let ms = |t0: Instant| t0.elapsed().as_secs_f64() * 1e3;
    let limit_ms = budget.time_s * 1e3;
    let max_it = budget.iterations.unwrap_or(u64::MAX);
    let mut improvements = Vec::new();
    let closest;
    let (path, iterations, nodes) = match kind {
        PlannerKind::RrtStar => {
            let mut t = RrtStar::new(space, v, start, goal, *settings, seed);
            if settings.connect_first {
                t.solve_first(seed ^ 0x5eed, |it| {
                    it >= max_it || ms(t0) >= limit_ms || stop()
                });
            }
            let mut last = f64::INFINITY;
            loop {
                if let Some(c) = t.best_cost()
                    && c < last - 1e-12
                {
                    last = c;
                    improvements.push((ms(t0), c));
                }
                if t.iterations() >= max_it || ms(t0) >= limit_ms || stop() {
                    break;
                }
                t.step();
            }
            closest = t.distance_to_goal();
            (t.best_path(), t.iterations(), t.len())
        }
        PlannerKind::RrtConnect => {
            let mut t = RrtConnect::new(space, v, start, goal, settings.range, seed);
            while t.solution().is_none() && t.iterations() < max_it && ms(t0) < limit_ms && !stop()
            {
                t.step();
            }
            if let Some(p) = t.solution() {
                improvements.push((ms(t0), path_length(p)));
            }
            closest = t.distance_to_goal();
            (t.solution().cloned(), t.iterations(), t.len())
        }
    };
    let elapsed_ms = ms(t0);
    let first = improvements.first().map(|x| x.0);
    let mut r = PlanReport {
        planner: kind.name(),
        success: path.is_some(),
        time_to_first_solution_ms: first,
        cost_at_0_1s: None,
        cost_at_1s: None,
        final_cost: path.as_deref().map(path_length),
        improvements,
        iterations,
        nodes,
        elapsed_ms,
        closest_to_goal: closest,
        path,
    };
    r.cost_at_0_1s = r.cost_at(100.0);
    r.cost_at_1s = r.cost_at(1000.0);
    Ok(r)
}
