//! Shared helpers for the scenario tests.
#![allow(dead_code)]

use robotd::clock::Schedule;
use robotd::config::Config;
use robotd::hardware::sim::{SimBuilder, SimHardware};
use robotd::hardware::{Hardware, JointTarget, SafetyLimits};
use robotd::paths::DataRoot;
use robotd::robot::{Fidelity, RobotSpec, load_robot};

/// The repository's data.
pub fn data() -> DataRoot {
    DataRoot::at(env!("CARGO_MANIFEST_DIR"))
}

/// A robot from `robots/`.
pub fn robot(name: &str) -> RobotSpec {
    load_robot(&data().robots(), name).expect("the shipped robots load")
}

/// Runs `spec` at `fidelity` for `duration_s`, asking `targets(t)` for targets at every link
/// cycle and calling `sample(t, hw)` after every tick.
pub fn simulate(
    spec: &RobotSpec,
    config: &Config,
    fidelity: Fidelity,
    duration_s: f64,
    mut targets: impl FnMut(f64) -> Vec<Option<JointTarget>>,
    mut sample: impl FnMut(f64, &SafetyLimits<SimHardware>),
) -> SafetyLimits<SimHardware> {
    let sim = SimBuilder::new(spec.clone(), config)
        .fidelity(fidelity)
        .build();
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let mut hw = SafetyLimits::new(sim);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let ticks = (duration_s * 1e6 / schedule.tick_us() as f64).round() as u64;
    for _ in 0..=ticks {
        let tick = schedule.next_tick();
        let t = tick.now.secs();
        if tick.fires(link) {
            hw.command(&targets(t)).expect("valid targets");
        }
        hw.step(&tick);
        sample(t, &hw);
    }
    hw
}
