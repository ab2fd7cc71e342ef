//! A scripted joint trajectory: waypoints in time, joined by smooth (cubic, zero-velocity)
//! segments. A waypoint lists only the joints it moves; the others keep their previous value.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::model::RobotModel;

/// One waypoint.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// When the joints reach these positions (s from the start).
    pub t_s: f64,
    /// Joint name to position (rad).
    pub joints: BTreeMap<String, f64>,
}

/// A scripted trajectory.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Script {
    /// Waypoints in increasing time.
    pub waypoints: Vec<Waypoint>,
}

/// A script resolved against a robot: full joint vectors per waypoint.
#[derive(Debug, Clone)]
pub struct ResolvedScript {
    times: Vec<f64>,
    poses: Vec<Vec<f64>>,
}

impl Script {
    /// Checks times.
    pub fn validate(&self) -> Result<(), String> {
        if self.waypoints.is_empty() {
            return Err("[script] needs at least one waypoint".into());
        }
        let mut last = 0.0;
        for w in &self.waypoints {
            if !(w.t_s.is_finite() && w.t_s > last) {
                return Err(format!(
                    "script waypoint times must increase from 0: {} after {last}",
                    w.t_s
                ));
            }
            last = w.t_s;
        }
        Ok(())
    }

    /// Resolves joint names against `model`, starting from `home` at t = 0.
    pub fn resolve(&self, model: &RobotModel, home: &[f64]) -> Result<ResolvedScript, String> {
        let mut times = vec![0.0];
        let mut poses = vec![home.to_vec()];
        for w in &self.waypoints {
            let mut pose = poses.last().expect("starts with home").clone();
            for (name, &q) in &w.joints {
                let d = model.dof_by_name(name).ok_or_else(|| {
                    format!(
                        "script waypoint at {} s names joint '{name}', which robot '{}' does not have",
                        w.t_s, model.name
                    )
                })?;
                pose[d] = q;
            }
            times.push(w.t_s);
            poses.push(pose);
        }
        Ok(ResolvedScript { times, poses })
    }
}

impl ResolvedScript {
    /// A script that holds `pose` forever.
    pub fn hold(pose: &[f64]) -> Self {
        Self {
            times: vec![0.0],
            poses: vec![pose.to_vec()],
        }
    }

    /// The scripted joint positions at time `t` (s).
    pub fn at(&self, t: f64, out: &mut [f64]) {
        let k = self.times.partition_point(|&ti| ti <= t);
        if k >= self.times.len() {
            out.copy_from_slice(self.poses.last().expect("non-empty"));
            return;
        }
        let (t0, t1) = (self.times[k - 1], self.times[k]);
        let s = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let s = s * s * (3.0 - 2.0 * s);
        let (a, b) = (&self.poses[k - 1], &self.poses[k]);
        for (o, (x, y)) in out.iter_mut().zip(a.iter().zip(b)) {
            *o = x + (y - x) * s;
        }
    }

    /// The last pose.
    pub fn final_pose(&self) -> &[f64] {
        self.poses.last().expect("non-empty")
    }
}
