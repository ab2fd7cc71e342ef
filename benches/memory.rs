//! iOA procedural memory: one retrieval among 1,000 committed F2 nodes (eq. (1) for each node,
//! then vigilance, eq. (2), on the best); a recall from a perceived scene, the CNN naming the
//! objects the table-top perception found; and learning 10,000 samples of the five channels.
//!
//! cargo bench --bench memory

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

use robotd::config::Config;
use robotd::hardware::sim::camera::{CameraNoise, Intrinsics, RenderScene};
use robotd::memory::procedural::{ACTIONS, AIMED, MOVING};
use robotd::memory::{ChannelParams, FusionArt, ProceduralConfig, ProceduralMemory, Situation};
use robotd::perception::cnn::{Classifier, crop_input};
use robotd::perception::{SegmentSettings, perceive_table};

fn situation(rng: &mut ChaCha8Rng) -> Situation {
    Situation {
        moving: MOVING[rng.random_range(0..MOVING.len())].into(),
        aimed: AIMED[rng.random_range(0..AIMED.len())].into(),
        relative: [
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(0.0..0.4),
        ],
        inclination: [
            rng.random_range(-2.0..2.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-3.0..3.0),
        ],
        action: ACTIONS[rng.random_range(0..ACTIONS.len())].into(),
    }
}

fn f2(config: &Config, rho: [f64; 5]) -> FusionArt {
    let c = &config.memory.procedural;
    let sizes = [4, 5, 3, 3, 6];
    FusionArt::new(
        (0..5)
            .map(|k| ChannelParams {
                size: sizes[k],
                complement: c.complement,
                alpha: c.alpha[k],
                gamma: c.gamma[k],
                rho: rho[k],
                beta: c.beta[k],
            })
            .collect(),
        c.norm,
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let config = Config::builtin();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // 1,000 distinct procedures: vigilance 1 commits a node for every new input.
    let mut art = f2(&config, [1.0; 5]);
    while art.len() < 1000 {
        art.learn(&situation(&mut rng).encode().unwrap()).unwrap();
    }
    // The ART search itself: a cue on the two object channels, as perception gives it.
    let cues: Vec<Vec<Vec<f64>>> = (0..64)
        .map(|_| situation(&mut rng).encode().unwrap())
        .collect();
    let objects = [true, true, false, false, false];
    let mut i = 0;
    c.bench_function("f2_art_recall_objects_1000_nodes", |b| {
        b.iter(|| {
            i = (i + 1) % cues.len();
            black_box(art.recall(&cues[i], &objects).unwrap())
        })
    });
    // One retrieval of the procedural memory: perceived objects -> task and its procedures,
    // with 1,000 committed F2 nodes (five demonstrations of 200 procedures each).
    let pc = ProceduralConfig {
        max_procedures: 1024,
        rho: [1.0; 5],
        ..config.memory.procedural.clone()
    };
    let mut memory = ProceduralMemory::new(&pc).unwrap();
    let pairs = [
        ("bottle", "bowl"),
        ("bread", "toaster"),
        ("watering pot", "flowerpot"),
        ("toy", "box"),
        ("bread", "dish"),
    ];
    for (t, (m, a)) in pairs.iter().enumerate() {
        let demo: Vec<Situation> = (0..200)
            .map(|k| Situation {
                moving: m.to_string(),
                aimed: a.to_string(),
                relative: [0.01 * k as f64, -0.002 * k as f64, 0.1],
                inclination: [0.0, 0.0, 0.01 * k as f64],
                action: ACTIONS[k % ACTIONS.len()].into(),
            })
            .collect();
        memory.learn(&format!("task{t}"), &demo).unwrap();
    }
    assert_eq!(memory.f2().len(), 1000);
    let scene = ["red bottle", "bowl", "mustard", "yellow bottle"];
    c.bench_function("procedural_recall_1000_f2_nodes", |b| {
        b.iter(|| black_box(memory.recall(black_box(&scene)).unwrap().procedures.len()))
    });
    // From a perceived scene: the pour's table seen by the head camera, its objects found by
    // the table-top perception (outside the timing: `plane_and_clusters_640x480` in the
    // perception bench), then each object cropped and named by the CNN, and the task recalled
    // from the names, with the same 1,000 F2 nodes.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let spec = robotd::robot::load_robot(&root.join("robots"), "mybot-ksr").unwrap();
    let task = robotd::task::load_task(&root.join("tasks"), "pour").unwrap();
    let mut q = spec.home.clone();
    q[spec.dof("neck_pitch").unwrap()] = 0.9;
    let cam = spec.base_pose * spec.model.link_pose(&q, spec.camera_link);
    let k = Intrinsics::of(&spec.camera);
    let frame = RenderScene::from_scene(&task.scene, &|_| None).render(
        &cam,
        &k,
        &CameraNoise::default(),
        1,
    );
    let found = perceive_table(&frame, &SegmentSettings::default()).unwrap();
    let mut cnn = Classifier::load(&root.join("models/object-cnn.onnx")).unwrap();
    let recall_seen = |cnn: &mut Classifier| {
        let crops: Vec<Vec<f32>> = found
            .objects
            .iter()
            .map(|o| crop_input(&frame, o).unwrap())
            .collect();
        let named = cnn.classify(&crops).unwrap();
        let classes: Vec<&str> = named
            .iter()
            .map(|r| cnn.classes[r.index].as_str())
            .collect();
        memory.recall(&classes).map(|r| r.task)
    };
    assert_eq!(
        recall_seen(&mut cnn).as_deref(),
        Some("task0"),
        "the pour's table recalls the bottle-bowl task"
    );
    c.bench_function("recall_from_perceived_scene_cnn_1000_f2_nodes", |b| {
        b.iter(|| black_box(recall_seen(&mut cnn)))
    });
    // 10,000 samples from 40 procedures with noise, into a fresh memory with the default vigilance.
    let protos: Vec<Situation> = (0..40).map(|_| situation(&mut rng)).collect();
    let samples: Vec<Vec<Vec<f64>>> = (0..10_000)
        .map(|k| {
            let mut s = protos[k % protos.len()].clone();
            for v in s.relative.iter_mut().chain(s.inclination.iter_mut()) {
                *v += rng.random_range(-0.02..0.02);
            }
            s.encode().unwrap()
        })
        .collect();
    let mut g = c.benchmark_group("f2_learn");
    g.sample_size(20);
    g.bench_function("10000_samples_5_channels", |b| {
        b.iter(|| {
            let mut a = f2(&config, config.memory.procedural.rho);
            for s in &samples {
                a.learn(s).unwrap();
            }
            black_box(a.len())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
