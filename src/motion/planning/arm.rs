//! An arm of a robot as a planning problem: its chain, joint space and collision checker in a
//! scene; which arm to use for a target (iOA Fig. 4: the closer one); and the joint goal for a
//! Cartesian target by inverse kinematics.

use nalgebra::{Isometry3, Point3, Translation3};

use crate::motion::collision::scene::PlanningScene;
use crate::motion::collision::shapes::ShapeChecker;
use crate::motion::kinematics::chain::{Chain, IkError, IkSettings};
use crate::motion::kinematics::opw::OpwParams;
use crate::motion::planning::space::{Space, Validity};
use crate::robot::{ArmSpec, RobotSpec};

/// Motion checks every this fraction of the joint space's diagonal (as the benchmark).
pub const EDGE_RESOLUTION_FRACTION: f64 = 0.005;

/// The chain of `arm` of `spec` with its other joints at `q_full`: its base placed at the
/// robot's pose in the world, its tip at the arm's reaching point.
pub fn arm_chain(spec: &RobotSpec, arm: &ArmSpec, q_full: &[f64]) -> Result<Chain, String> {
    let m = &spec.model;
    let mut chain = Chain::from_model(m, m.root, arm.tip, Some(&arm.dofs), q_full)
        .ok_or_else(|| format!("arm '{}': its tip is not below the root", arm.name))?;
    if chain.dofs != arm.dofs {
        return Err(format!(
            "arm '{}': its joints must be listed base to tip along one chain",
            arm.name
        ));
    }
    chain.base = spec.base_pose * chain.base;
    let o = arm.tip_offset;
    chain.tip *= Translation3::new(o[0], o[1], o[2]);
    Ok(chain)
}

/// An arm ready to plan for: chain (in the world frame), space and checker.
pub struct ArmProblem {
    /// The arm.
    pub arm: ArmSpec,
    /// Its chain, base placed at the robot's pose in the world, tip at the reaching point.
    pub chain: Chain,
    /// Its joint space.
    pub space: Space,
    /// Its collision checker.
    pub checker: ShapeChecker,
}

impl ArmProblem {
    /// The arm `arm` of `spec`, other joints held at `q_full`, in `scene`.
    pub fn new(
        spec: &RobotSpec,
        arm: &ArmSpec,
        q_full: &[f64],
        scene: &PlanningScene,
    ) -> Result<Self, String> {
        let m = &spec.model;
        let chain = arm_chain(spec, arm, q_full)?;
        let (lower, upper) = chain.limits();
        // Continuous joints: plan within one turn each way.
        let lower = lower
            .iter()
            .map(|l| l.max(-std::f64::consts::TAU))
            .collect();
        let upper = upper.iter().map(|u| u.min(std::f64::consts::TAU)).collect();
        let space = Space::with_resolution_fraction(lower, upper, EDGE_RESOLUTION_FRACTION);
        let checker = ShapeChecker::new(m, spec.base_pose, &arm.dofs, q_full, scene)?;
        Ok(Self {
            arm: arm.clone(),
            chain,
            space,
            checker,
        })
    }

    /// The arm's joints taken out of a full configuration.
    pub fn arm_q(&self, q_full: &[f64]) -> Vec<f64> {
        self.arm.dofs.iter().map(|&d| q_full[d]).collect()
    }

    /// A collision-free joint goal reaching `target` (world frame). Position only for arms of
    /// fewer than 6 joints; for the TX-40 (`opw` given) every closed-form solution is tried,
    /// nearest to `q_start` first, then damped least squares.
    pub fn goal_for(
        &self,
        target: &Isometry3<f64>,
        q_start: &[f64],
        opw: Option<&OpwParams>,
        seed: u64,
    ) -> Result<Vec<f64>, GoalError> {
        if let Some(opw) = opw {
            let local = self.chain.base.inverse() * target;
            let mut sols: Vec<Vec<f64>> = opw
                .inverse(&local)
                .into_iter()
                .map(|s| s.to_vec())
                .collect();
            sols.sort_by(|a, b| {
                crate::motion::planning::space::distance(a, q_start)
                    .total_cmp(&crate::motion::planning::space::distance(b, q_start))
            });
            if let Some(s) = sols.iter().find(|s| self.checker.is_valid(s)) {
                return Ok(s.clone());
            }
            if let Some(s) = sols.first() {
                return Err(GoalError::Collides(self.checker.explain(s)));
            }
        }
        let settings = IkSettings {
            rotation_weight: if self.chain.dof() >= 6 { 0.3 } else { 0.0 },
            seed,
            ..IkSettings::default()
        };
        let mut last_invalid = None;
        // Several seeds: the first solution may collide where another does not.
        for k in 0..8u64 {
            let s = IkSettings {
                seed: seed.wrapping_add(k),
                ..settings
            };
            match self.chain.ik_dls(target, q_start, &s) {
                Ok(q) if self.checker.is_valid(&q) => return Ok(q),
                Ok(q) => last_invalid = Some(q),
                Err(e) => return Err(GoalError::Unreachable(e)),
            }
        }
        let q = last_invalid.expect("the loop ran");
        Err(GoalError::Collides(self.checker.explain(&q)))
    }
}

/// Why no joint goal was found for a target.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GoalError {
    /// Inverse kinematics found no configuration reaching it.
    #[error(transparent)]
    Unreachable(IkError),
    /// Every configuration found collides.
    #[error("every configuration reaching the goal collides: {}", .0.join("; "))]
    Collides(Vec<String>),
}

/// The arm of `spec` whose shoulder (its first joint) is closest to `target` (world frame) at
/// joint positions `q_full` (iOA Fig. 4: "the arm closer to the target").
pub fn closer_arm<'a>(
    spec: &'a RobotSpec,
    q_full: &[f64],
    target: &Point3<f64>,
) -> Option<&'a ArmSpec> {
    let poses = spec.model.link_poses(q_full);
    spec.arms.iter().min_by(|a, b| {
        let d = |arm: &ArmSpec| {
            let j = spec.model.dof_joint(arm.dofs[0]);
            let shoulder = spec.base_pose * poses[j.child];
            (shoulder.translation.vector - target.coords).norm()
        };
        d(a).total_cmp(&d(b))
    })
}
