//! Perception: rendering Mybot-KSR's 640 x 480 RGB-D view of a table with 4 objects (one core),
//! the RANSAC table plane plus object clustering on that frame, and the CNN on its objects.
//!
//! cargo bench --bench perception

use criterion::{Criterion, criterion_group, criterion_main};

use robotd::hardware::sim::camera::{CameraNoise, Intrinsics, RenderScene};
use robotd::perception::cnn::{Classifier, crop_input};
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
    // The CNN on one object: the crop (mask, resize) and one forward pass; and a batch of all
    // the frame's objects.
    let found = perceive_table(&frame, &s).unwrap();
    let model = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("models/object-cnn.onnx");
    let mut cnn = Classifier::load(&model).unwrap();
    let obj = &found.objects[0];
    c.bench_function("cnn_crop_and_classify_1_object", |b| {
        b.iter(|| cnn.classify(&[crop_input(&frame, obj).unwrap()]).unwrap()[0].index)
    });
    let crops: Vec<Vec<f32>> = found
        .objects
        .iter()
        .map(|o| crop_input(&frame, o).unwrap())
        .collect();
    let n = crops.len();
    c.bench_function(&format!("cnn_classify_batch_of_{n}"), |b| {
        b.iter(|| cnn.classify(&crops).unwrap().len())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
