//! Every joint of both robots tracks a step target within the settling specification stated in
//! docs/simulated.md ("What is simulated, and how faithfully"):
//!
//! * step: 0.1 rad (less where the joint's range is smaller), commanded at t0 = 0.1 s;
//! * overshoot at most 10 % of the step;
//! * inside +-2 % of the step (at least +-0.5 mrad) from t0 + 0.30 s on;
//! * error at t0 + 1 s at most 0.5 mrad.

mod common;

use robotd::config::Config;
use robotd::hardware::JointTarget;
use robotd::hardware::sim::SimTruth;
use robotd::robot::{Fidelity, RobotSpec};

const T0: f64 = 0.1;

struct Step {
    joint: String,
    step: f64,
    overshoot: f64,
    settle_s: f64,
    final_error: f64,
}

fn step_response(spec: &RobotSpec, fidelity: Fidelity, dof: usize) -> Step {
    let config = Config::builtin();
    let joint = spec.model.dof_joint(dof);
    let lim = joint.limit;
    let home = spec.home[dof];
    // A 0.1 rad step of a joint that turns; 10 mm of one that slides (a gripper's jaw).
    let size = if joint.kind == robotd::model::JointKind::Prismatic {
        0.01
    } else {
        0.1
    };
    let up = (lim.upper - home).min(size);
    let down = (home - lim.lower).min(size);
    let step = if up >= down {
        up * 0.999
    } else {
        -down * 0.999
    };
    let goal = home + step;
    let band = (0.02 * step.abs()).max(5e-4);
    let mut overshoot = 0.0f64;
    let mut last_outside = T0;
    let mut final_error = f64::NAN;
    common::simulate(
        spec,
        &config,
        fidelity,
        T0 + 1.0,
        |t| {
            let mut q = spec.home.clone();
            if t >= T0 {
                q[dof] = goal;
            }
            q.into_iter()
                .map(|v| Some(JointTarget::Position(v)))
                .collect::<Vec<_>>()
        },
        |t, hw| {
            if t < T0 {
                return;
            }
            let q = hw.true_positions()[dof];
            let beyond = (q - goal) * step.signum();
            overshoot = overshoot.max(beyond);
            if (q - goal).abs() > band {
                last_outside = t;
            }
            final_error = (q - goal).abs();
        },
    );
    Step {
        joint: spec.model.dof_joint(dof).name.clone(),
        step,
        overshoot: overshoot / step.abs(),
        settle_s: last_outside - T0,
        final_error,
    }
}

fn check_all(robot: &str, fidelity: Fidelity) {
    let spec = common::robot(robot);
    let mut failures = Vec::new();
    let mut worst_settle = 0.0f64;
    let mut worst_overshoot = 0.0f64;
    for d in 0..spec.dof_count() {
        let s = step_response(&spec, fidelity, d);
        worst_settle = worst_settle.max(s.settle_s);
        worst_overshoot = worst_overshoot.max(s.overshoot);
        if s.overshoot > 0.10 || s.settle_s > 0.30 || s.final_error.is_nan() || s.final_error > 5e-4
        {
            failures.push(format!(
                "{}: step {:.3} (rad or m), overshoot {:.1} %, settled after {:.3} s, final error {:.2e}",
                s.joint,
                s.step,
                100.0 * s.overshoot,
                s.settle_s,
                s.final_error
            ));
        }
    }
    println!(
        "{robot} at {}: worst settling {:.3} s, worst overshoot {:.1} %",
        fidelity.name(),
        worst_settle,
        100.0 * worst_overshoot
    );
    assert!(
        failures.is_empty(),
        "outside the settling specification:\n{}",
        failures.join("\n")
    );
}

#[test]
fn mybot_ksr_joints_settle_at_actuator_fidelity() {
    check_all("mybot-ksr", Fidelity::Actuator);
}

#[test]
fn tx40_joints_settle_at_full_dynamics() {
    check_all("tx40", Fidelity::FullDynamics);
}

#[test]
fn tx40_joints_settle_at_actuator_fidelity() {
    check_all("tx40", Fidelity::Actuator);
}
