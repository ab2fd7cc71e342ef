//! IBVS: one control-law iteration with 4 points (build the 8 x 6 interaction matrix, its
//! Moore-Penrose pseudo-inverse by SVD, and V_c = -lambda L^+ e).
//!
//! cargo bench --bench visuomotor

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use robotd::config::Config;
use robotd::crr::servo::{JointLaw, ServoSettings, Vision, reach_setup, run};
use robotd::hardware::sim::camera::{CameraNoise, RenderScene};
use robotd::msg::Intrinsics;
use robotd::paths::DataRoot;
use robotd::perception::color::features;
use robotd::robot::load_robot;
use robotd::visuomotor::joint_space::depth_from_area;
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
    let r = reach_setup(&spec, &config, 1, config.visuomotor.binning).unwrap();
    let Vision::Eye {
        scene,
        z_star,
        m00_star,
        ..
    } = &r.vision
    else {
        panic!("the reach sees with the eye")
    };
    // What the simulated body does to deliver the eye's frame, then the two modules' work.
    let rs = RenderScene::from_scene(scene, &|_| None);
    let k = Intrinsics::of(&spec.camera).binned(config.visuomotor.binning);
    let noise = CameraNoise {
        light_variation: 0.0,
        ..CameraNoise::default()
    };
    let camera = spec.base_pose * spec.model.link_pose(&r.q0, spec.camera_link);
    let law = JointLaw::new(&spec);
    let mut i = 0u64;
    c.bench_function("tx40_servo_iteration_render_perceive_control", |b| {
        b.iter(|| {
            i += 1;
            let frame = rs.render(&camera, &k, &noise, i);
            let f = features(&frame.rgb, &k, &config.perception.color).unwrap();
            let z = depth_from_area(*z_star, *m00_star, f.m00);
            let current: Vec<PointFeature> = f
                .points
                .iter()
                .map(|p| PointFeature {
                    x: p[0],
                    y: p[1],
                    z,
                })
                .collect();
            law.step(&r.q0, &current, &r.desired, &settings).0
        })
    });
    let mut g = c.benchmark_group("tx40_servo");
    g.sample_size(10);
    g.bench_function("one_second_66_iterations", |b| {
        b.iter(|| {
            let r = reach_setup(&spec, &config, 1, config.visuomotor.binning).unwrap();
            run(&spec, &config, &r.q0, &r.vision, &r.desired, &settings)
                .unwrap()
                .log
                .len()
        })
    });
    g.finish();
}

criterion_group!(benches, bench, servo_iteration);
criterion_main!(benches);
