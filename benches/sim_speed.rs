//! Simulation speed with the 0.5 ms DSP loop. One iteration simulates 20 ms (40 ticks) of a
//! robot holding its posture at the pour table (Mybot-KSR) or in free space (TX-40), every body
//! awake. Real-time factor = 20 ms / time per iteration.
//!
//! cargo bench --bench sim_speed

use criterion::{Criterion, criterion_group, criterion_main};

use robotd::clock::Schedule;
use robotd::config::Config;
use robotd::hardware::sim::{SimBuilder, SimHardware, SimTruth};
use robotd::hardware::{Hardware, JointTarget};
use robotd::paths::DataRoot;
use robotd::robot::{Fidelity, load_robot};
use robotd::task::load_task;

struct Rig {
    hw: SimHardware,
    schedule: Schedule,
    targets: Vec<Option<JointTarget>>,
}

fn rig(robot: &str, task: &str, fidelity: Fidelity) -> Rig {
    let data = DataRoot::at(env!("CARGO_MANIFEST_DIR"));
    let spec = load_robot(&data.robots(), robot).unwrap();
    let scene = load_task(&data.tasks(), task).unwrap().scene;
    let config = Config::builtin();
    let hw = SimBuilder::new(spec.clone(), &config)
        .scene(&scene)
        .fidelity(fidelity)
        .build();
    let schedule = Schedule::new(config.schedule.dsp_period_us, &hw.schedule_loops(&config));
    let targets = spec
        .home
        .iter()
        .map(|&q| Some(JointTarget::Position(q)))
        .collect();
    Rig {
        hw,
        schedule,
        targets,
    }
}

fn advance(r: &mut Rig, ticks: usize) {
    let link = r.hw.link_loop();
    for _ in 0..ticks {
        let t = r.schedule.next_tick();
        if t.fires(link) {
            r.hw.command(&r.targets).unwrap();
        }
        r.hw.step(&t);
    }
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_20ms");
    for (robot, task, fidelity, samples) in [
        ("mybot-ksr", "pour", Fidelity::Actuator, 50),
        ("tx40", "hold", Fidelity::FullDynamics, 50),
        ("tx40", "hold", Fidelity::Actuator, 50),
        ("mybot-ksr", "pour", Fidelity::FullDynamics, 10),
    ] {
        let mut r = rig(robot, task, fidelity);
        advance(&mut r, 200);
        assert!(r.hw.active_bodies() > 0, "bodies must be awake");
        g.sample_size(samples);
        g.bench_function(format!("{robot}/{}", fidelity.name()), |b| {
            b.iter(|| advance(&mut r, 40))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
