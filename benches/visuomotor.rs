//! IBVS: one control-law iteration with 4 points (build the 8 x 6 interaction matrix, its
//! Moore-Penrose pseudo-inverse by SVD, and V_c = -lambda L^+ e).
//!
//! cargo bench --bench visuomotor

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use robotd::config::Config;
use robotd::crr::eye::FeatureSensor;
use robotd::crr::servo::{JointLaw, ServoSettings, reach_setup, run};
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

/// One servo iteration's perception and control: render the TX-40's eye-in-hand view (read
/// binned as [visuomotor] binning says), CRR's colour features by OpenCV, the depth estimate,
/// and the joint-space law of eq. (2.5) with J_e = L_e cVn nJ(q). Also 1 s of the whole loop
/// in simulation (66 iterations with 15 ms of full-dynamics physics each).
fn servo_iteration(c: &mut Criterion) {
    let data = DataRoot::at(env!("CARGO_MANIFEST_DIR"));
    let spec = load_robot(&data.robots(), "tx40").unwrap();
    let config = Config::builtin();
    let settings = ServoSettings {
        lambda: 1.0,
        scheme: InteractionScheme::Current,
        joint_limits: None,
        duration_s: 1.0,
    };
    let mut r = reach_setup(&spec, &config, 1, config.visuomotor.binning).unwrap();
    let camera = spec.base_pose * spec.model.link_pose(&r.q0, spec.camera_link);
    let law = JointLaw::new(&spec);
    let mut i = 0u64;
    c.bench_function("tx40_servo_iteration_render_perceive_control", |b| {
        b.iter(|| {
            i += 1;
            let current = r.eye.measure(&camera, i).unwrap();
            law.step(&r.q0, &current, &r.desired, &settings).0
        })
    });
    let mut g = c.benchmark_group("tx40_servo");
    g.sample_size(10);
    g.bench_function("one_second_66_iterations", |b| {
        b.iter(|| {
            let mut r = reach_setup(&spec, &config, 1, config.visuomotor.binning).unwrap();
            run(&spec, &config, &r.q0, &mut r.eye, &r.desired, &settings)
                .log
                .len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench, servo_iteration);
criterion_main!(benches);
