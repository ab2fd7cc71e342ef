//! Commands that would be unsafe are rejected or clamped and reported, never applied silently.

mod common;

use robotd::clock::Schedule;
use robotd::config::Config;
use robotd::hardware::sim::{SimBuilder, SimTruth};
use robotd::hardware::{Fault, Hardware, HardwareError, JointTarget, SafetyLimits};

#[test]
fn nan_targets_are_rejected_whole() {
    let spec = common::robot("tx40");
    let config = Config::builtin();
    let mut hw = SafetyLimits::new(SimBuilder::new(spec.clone(), &config).build());
    let mut t = vec![Some(JointTarget::Position(0.1)); 6];
    t.extend([Some(JointTarget::Position(0.0)); 2]); // the gripper's jaws
    t[3] = Some(JointTarget::Velocity(f64::NAN));
    let e = hw.command(&t).unwrap_err();
    assert!(
        matches!(e, HardwareError::NonFinite { ref joint, .. } if joint == "joint_4"),
        "{e}"
    );
    let f = hw.drain_faults();
    assert!(matches!(f[0].fault, Fault::NonFiniteTarget { ref joint } if joint == "joint_4"));
    let e = hw.command(&[None; 3]).unwrap_err();
    assert_eq!(
        e,
        HardwareError::WrongLength {
            expected: 8,
            got: 3
        }
    );
}

#[test]
fn out_of_limit_targets_are_clamped_and_reported() {
    let spec = common::robot("tx40");
    let config = Config::builtin();
    let sim = SimBuilder::new(spec.clone(), &config).build();
    let loops = sim.schedule_loops(&config);
    let mut hw = SafetyLimits::new(sim);
    let mut targets = vec![None; 8];
    targets[5] = Some(JointTarget::Position(10.0)); // joint_6 allows +-270 degrees
    targets[0] = Some(JointTarget::Velocity(-100.0));
    hw.command(&targets).unwrap();
    let faults = hw.drain_faults();
    let upper = spec.model.dof_joint(5).limit.upper;
    assert!(faults.iter().any(|f| matches!(f.fault,
        Fault::TargetClamped { ref joint, requested, applied } if joint == "joint_6" && requested == 10.0 && applied == upper)));
    assert!(faults.iter().any(
        |f| matches!(f.fault, Fault::VelocityClamped { ref joint, .. } if joint == "joint_1")
    ));
    let mut s = Schedule::new(config.schedule.dsp_period_us, &loops);
    for _ in 0..4000 {
        let tick = s.next_tick();
        hw.step(&tick);
    }
    let q = hw.true_positions();
    assert!(q[5] <= upper + 1e-3, "joint_6 at {} beyond {upper}", q[5]);
    assert!(
        q[5] > upper - 0.5,
        "joint_6 went toward its limit: {}",
        q[5]
    );
    assert!(q[0] >= -std::f64::consts::PI - 1e-3);
}
