//! Perception: rendering Mybot-KSR's 640 x 480 RGB-D view of a table with 4 objects (one core),
//! and the RANSAC table plane plus object clustering on that frame.
//!
//! cargo bench --bench perception

use criterion::{Criterion, criterion_group, criterion_main};

use robotd::hardware::sim::camera::{CameraNoise, Intrinsics, RenderScene};
use robotd::perception::synthetic::random_scene;
use robotd::perception::{SegmentSettings, perceive_table};

fn bench(c: &mut Criterion) {
    let spec = robotd::robot::load_robot(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots"),
        "mybot-ksr",
    )
    .unwrap();
    let mut q = spec.home.clone();
    q[spec.dof("neck_pitch").unwrap()] = 0.9;
    let cam = spec.base_pose * spec.model.link_pose(&q, spec.camera_link);
    let k = Intrinsics::of(&spec.camera);
    let scene = random_scene(4, 3);
    let rs = RenderScene::from_scene(&scene, &|_| None);
    let noise = CameraNoise::default();
    c.bench_function("camera_render_640x480_table_4_objects", |b| {
        b.iter(|| rs.render(&cam, &k, &noise, 1).depth_mm.len())
    });
    let frame = rs.render(&cam, &k, &noise, 1);
    let s = SegmentSettings::default();
    c.bench_function("plane_and_clusters_640x480", |b| {
        b.iter(|| perceive_table(&frame, &s).unwrap().objects.len())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
