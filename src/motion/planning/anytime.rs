//! Anytime planning for execution (iOA Fig. 4: the arm starts on the first trajectory and
//! switches to better ones while it moves), after Karaman, Walter, Perez, Frazzoli and Teller,
//! "Anytime motion planning using the RRT*" (2011): the arm commits to the next edge of the best
//! path, the tree is re-rooted at that edge's end (keeping only its subtree), and the planner
//! improves the rest of the path while the arm moves along the committed edge.

use serde::Serialize;

use crate::motion::Space;
use crate::motion::planning::rrt_star::{DetachedTree, RrtStar, RrtStarSettings};
use crate::motion::planning::space::{Validity, distance};

/// How much longer than the straight line to the goal (the lower bound on any path's length)
/// a path ahead may be for the planner to stop improving it: 2 %. An open choice: Karaman et
/// al. improve until the time runs out; a bounded suboptimality spares a lockstep run the
/// iterations that could shorten the path by less than that.
pub const NEAR_OPTIMAL: f64 = 0.02;

/// An anytime planner between a start and a goal, consumed edge by edge.
pub struct Anytime<'a, V: Validity + ?Sized> {
    tree: RrtStar<'a, V>,
    committed_cost: f64,
    switches: usize,
    last_next: Option<Vec<f64>>,
}

/// An [`Anytime`] planner without its space and checker, kept between control cycles by a
/// behaviour that owns the problem ([`Anytime::detach`], [`Anytime::attach`]).
pub struct DetachedAnytime {
    tree: DetachedTree,
    committed_cost: f64,
    switches: usize,
    last_next: Option<Vec<f64>>,
}

impl<'a, V: Validity + ?Sized> Anytime<'a, V> {
    /// The planner's state alone, to be continued by [`Anytime::attach`].
    pub fn detach(self) -> DetachedAnytime {
        DetachedAnytime {
            tree: self.tree.detach(),
            committed_cost: self.committed_cost,
            switches: self.switches,
            last_next: self.last_next,
        }
    }

    /// A detached planner continued in `space` with `validity`, the ones it was planning in
    /// ([`RrtStar::attach`]); `None` if the space's dimension is not its.
    pub fn attach(space: &'a Space, validity: &'a V, state: DetachedAnytime) -> Option<Self> {
        Some(Self {
            tree: RrtStar::attach(space, validity, state.tree)?,
            committed_cost: state.committed_cost,
            switches: state.switches,
            last_next: state.last_next,
        })
    }

    /// Plans until a first solution exists, trying at most `max_iterations`; `None` if none was
    /// found.
    pub fn new(
        space: &'a Space,
        validity: &'a V,
        start: &[f64],
        goal: &[f64],
        settings: RrtStarSettings,
        seed: u64,
        max_iterations: u64,
    ) -> Option<Self> {
        let mut tree = RrtStar::new(space, validity, start, goal, settings, seed);
        if !tree.solve_first(seed ^ 0x5eed, |it| it >= max_iterations) {
            return None;
        }
        Some(Self {
            tree,
            committed_cost: 0.0,
            switches: 0,
            last_next: None,
        })
    }

    /// RRT* iterations run so far (the first solution's search included).
    pub fn iterations(&self) -> u64 {
        self.tree.iterations()
    }

    /// Whether the best path ahead is within [`NEAR_OPTIMAL`] of the straight line from the
    /// last committed state to the goal, the path length's lower bound in joint space: no
    /// path can then be more than that shorter.
    pub fn is_optimal(&self) -> bool {
        let straight = distance(self.tree.root(), self.tree.goal());
        self.tree
            .best_cost()
            .is_some_and(|c| c <= straight * (1.0 + NEAR_OPTIMAL) + 1e-15)
    }

    /// Runs up to `iterations` more RRT* iterations on the uncommitted part, stopping as soon
    /// as the path ahead is [`Anytime::is_optimal`].
    pub fn improve(&mut self, iterations: u64) {
        for _ in 0..iterations {
            if self.is_optimal() {
                return;
            }
            self.tree.step();
        }
    }

    /// Cost of the whole motion: the edges committed so far plus the best remaining path.
    pub fn total_cost(&self) -> f64 {
        self.committed_cost + self.tree.best_cost().unwrap_or(f64::INFINITY)
    }

    /// The best remaining path, from the last committed state to the goal.
    pub fn remaining_path(&self) -> Vec<Vec<f64>> {
        self.tree.best_path().unwrap_or_default()
    }

    /// Whether the last committed state is the goal.
    pub fn at_goal(&self) -> bool {
        self.tree.best_cost() == Some(0.0)
    }

    /// How many times the path ahead changed between commits (the arm switched to a better one).
    pub fn switches(&self) -> usize {
        self.switches
    }

    /// Commits to the next edge of the best path and returns its end state (`None` at the goal).
    pub fn commit_next(&mut self) -> Option<Vec<f64>> {
        if self.at_goal() {
            return None;
        }
        let next = self.tree.next_on_best_path()?;
        let path = self.remaining_path();
        // A switch: the state we head for now is not the one the best path had after the
        // previous commit.
        if let Some(prev) = &self.last_next
            && distance(prev, &next) > 1e-12
        {
            self.switches += 1;
        }
        self.last_next = path.get(2).cloned();
        self.committed_cost += distance(self.tree.root(), &next);
        let ok = self.tree.reroot(&next);
        debug_assert!(ok, "the next state is a node");
        Some(next)
    }
}

// The settings and reports of anytime execution; the executor itself is a node over the
// body, `ioa::anytime`.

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
