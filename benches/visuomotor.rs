//! IBVS: one control-law iteration with 4 points (build the 8 x 6 interaction matrix, its
//! Moore-Penrose pseudo-inverse by SVD, and V_c = -lambda L^+ e).
//!
//! cargo bench --bench visuomotor

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use robotd::config::Config;
use robotd::crr::servo::{ServoSettings, reach_setup, run};
use robotd::paths::DataRoot;
use robotd::robot::load_robot;
use robotd::visuomotor::{InteractionScheme, PointFeature, camera_velocity};

fn bench(c: &mut Criterion) {
    let current: Vec<PointFeature> = [
        (0.12, -0.05, 0.9),
        (0.31, 0.02, 0.95),
        (0.25, 0.2, 1.05),
        (0.05, 0.13, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| PointFeature { x, y, z })
    .collect();
    let desired: Vec<PointFeature> = [
        (-0.133, -0.133, 0.75),
        (0.133, -0.133, 0.75),
        (0.133, 0.133, 0.75),
        (-0.133, 0.133, 0.75),
    ]
    .iter()
    .map(|&(x, y, z)| PointFeature { x, y, z })
    .collect();
    c.bench_function("ibvs_control_law_4_points", |b| {
        b.iter(|| {
            camera_velocity(
                black_box(&current),
                black_box(&desired),
                InteractionScheme::Current,
                0.5,
            )
            .unwrap()
            .velocity
        })
    });
}

/// One servo iteration in simulation: 15 ms of the TX-40 at full dynamics (30 DSP ticks, the
/// controller link), the feature projection and the joint-space law. Rendering and perceiving a
/// camera frame are not in it: they come with the perception part.
fn servo_iteration(c: &mut Criterion) {
    let data = DataRoot::at(env!("CARGO_MANIFEST_DIR"));
    let spec = load_robot(&data.robots(), "tx40").unwrap();
    let config = Config::builtin();
    let (q0, points, desired) = reach_setup(&spec, 1);
    let mut g = c.benchmark_group("tx40_servo");
    g.sample_size(10);
    // 1 s of servoing is 66 iterations; report per iteration by dividing.
    g.bench_function("one_second_66_iterations", |b| {
        let settings = ServoSettings {
            lambda: 1.0,
            scheme: InteractionScheme::Current,
            joint_limits: None,
            duration_s: 1.0,
        };
        b.iter(|| {
            run(&spec, &config, &q0, &points, &desired, &settings)
                .log
                .len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench, servo_iteration);
criterion_main!(benches);
