//! The actuator model against full multibody dynamics on the same joint trajectory. The figures
//! these tests print are the ones docs/simulated.md states.

mod common;

use robotd::config::Config;
use robotd::hardware::JointTarget;
use robotd::hardware::sim::SimTruth;
use robotd::paths::DataRoot;
use robotd::robot::{Fidelity, RobotSpec};
use robotd::task::{ResolvedScript, load_task};

fn trajectory(
    spec: &RobotSpec,
    fidelity: Fidelity,
    script: &ResolvedScript,
    duration: f64,
) -> Vec<Vec<f64>> {
    let config = Config::builtin();
    let mut out = Vec::new();
    let mut q = vec![0.0; spec.dof_count()];
    let mut tick = 0u64;
    common::simulate(
        spec,
        &config,
        fidelity,
        duration,
        |t| {
            script.at(t, &mut q);
            q.iter().map(|&v| Some(JointTarget::Position(v))).collect()
        },
        |_, hw| {
            // Every 5 ms.
            if tick.is_multiple_of(10) {
                out.push(hw.true_positions().to_vec());
            }
            tick += 1;
        },
    );
    out
}

/// Largest joint difference (rad) and the joint, and the largest excursion from home.
fn compare(robot: &str, task: &str, duration: f64) -> (f64, String, f64) {
    let spec = common::robot(robot);
    let data: DataRoot = common::data();
    let t = load_task(&data.tasks(), task).unwrap();
    let script = t.script.unwrap().resolve(&spec.model, &spec.home).unwrap();
    let a = trajectory(&spec, Fidelity::Actuator, &script, duration);
    let b = trajectory(&spec, Fidelity::FullDynamics, &script, duration);
    assert_eq!(a.len(), b.len());
    let mut worst = (0.0, 0);
    let mut excursion = 0.0f64;
    for (qa, qb) in a.iter().zip(&b) {
        for d in 0..qa.len() {
            let e = (qa[d] - qb[d]).abs();
            if e > worst.0 {
                worst = (e, d);
            }
            excursion = excursion.max((qb[d] - spec.home[d]).abs());
        }
    }
    let name = spec.model.dof_joint(worst.1).name.clone();
    println!(
        "{robot} {task} ({duration} s): actuator vs full dynamics differ by at most {:.5} rad ({name}); largest excursion {:.3} rad",
        worst.0, excursion
    );
    (worst.0, name, excursion)
}

#[test]
fn tx40_actuator_model_matches_full_dynamics_on_the_sweep() {
    let (diff, _, excursion) = compare("tx40", "tx40-sweep", 6.0);
    assert!(excursion > 1.0, "the sweep moves the arm");
    assert!(diff < 0.001, "difference {diff} rad");
}

#[test]
fn mybot_actuator_model_matches_full_dynamics_while_raising_the_arm() {
    // Full dynamics of 50 joints runs at about a tenth of real time: 1.6 s of the wave.
    let (diff, _, excursion) = compare("mybot-ksr", "wave", 1.6);
    assert!(excursion > 1.5, "the arm goes up");
    assert!(diff < 0.002, "difference {diff} rad");
}
