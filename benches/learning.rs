//! Motions learned from demonstration: fitting a GMM with K = 5 by EM on 1,000 samples of 7
//! dimensions (5 demonstrations of 200 steps: time plus 6 joints), Gaussian mixture regression
//! over 200 steps, morphing the pour, and one walking-pattern sample.
//!
//! cargo bench --bench learning

use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};

use robotd::motion::learned::LearnedMotion;
use robotd::motion::learned::gmm::{FitSettings, Gmm};
use robotd::motion::walking::{Gait, WalkingPattern};

/// Five demonstrations of a smooth 6-joint motion with seeded variation in timing and amplitude.
fn data() -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut rows = Vec::new();
    for _ in 0..5 {
        let amp: Vec<f64> = (0..6)
            .map(|_| 0.5 + rng.random_range(-0.05..0.05))
            .collect();
        let phase: f64 = rng.random_range(-0.1..0.1);
        for i in 0..200 {
            let t = i as f64 / 199.0 * 4.0;
            let mut r = vec![t];
            for (j, a) in amp.iter().enumerate() {
                let u = t / 4.0 + phase * 0.1;
                r.push(
                    a * (std::f64::consts::PI * u * (1.0 + j as f64 * 0.2)).sin()
                        + rng.random_range(-0.005..0.005),
                );
            }
            rows.push(r);
        }
    }
    rows
}

fn bench(c: &mut Criterion) {
    let rows = data();
    let s = FitSettings::default();
    let (g, rep) = Gmm::fit(&rows, 5, &s).unwrap();
    println!(
        "K = 5 on {} samples of 7 dimensions: {} EM iterations",
        rows.len(),
        rep.iterations
    );
    c.bench_function("gmm_fit_k5_1000x7", |b| {
        b.iter(|| Gmm::fit(&rows, 5, &s).unwrap().1.iterations)
    });
    let r = g.regressor(&[0], &[1, 2, 3, 4, 5, 6]).unwrap();
    c.bench_function("gmr_200_steps_6_outputs", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for i in 0..200 {
                acc += r.predict(&[i as f64 / 199.0 * 4.0]).0[0];
            }
            acc
        })
    });
    let demos = robotd::ioa::skill::load_demos(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tasks"),
        robotd::ioa::skill::Skill::Pour,
    )
    .unwrap();
    let m = LearnedMotion::learn(&demos, None, 200, 0).unwrap();
    let s0 = m.mean[0].clone();
    let g0 = m.mean.last().unwrap().clone();
    c.bench_function("pour_morph_200_steps", |b| {
        b.iter(|| {
            m.morph(&s0, &[g0[0] + 0.05, g0[1], g0[2], g0[3]], 0.0)
                .unwrap()
                .len()
        })
    });
    c.bench_function("walking_pattern_1_5m", |b| {
        b.iter(|| {
            let mut w = WalkingPattern::new(1.5, Gait::default(), 0.78, 0.01).unwrap();
            w.run().len()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
