//! The settings and reports of anytime execution (iOA Fig. 4); the executor itself is a node over
//! the body, `ioa::anytime`.

use serde::Serialize;

use super::rrt_star::RrtStarSettings;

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
