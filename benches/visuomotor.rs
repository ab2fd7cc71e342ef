//! IBVS: one control-law iteration with 4 points (build the 8 x 6 interaction matrix, its
//! Moore-Penrose pseudo-inverse by SVD, and V_c = -lambda L^+ e).
//!
//! cargo bench --bench visuomotor

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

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

criterion_group!(benches, bench);
criterion_main!(benches);
