//! iOA behaviour selection: one DoC-MoT selection over the 7 primitive behaviours and 4
//! situational inputs (eq. (4) for each behaviour, then the largest), and solving lambda.
//!
//! cargo bench --bench reasoning

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use robotd::config::Config;
use robotd::reasoning::{Behaviour, BehaviourSelector, LambdaMeasure, LinkMatrix};

fn bench(c: &mut Criterion) {
    let config = Config::builtin();
    let s = BehaviourSelector::new(&config.reasoning, LinkMatrix::new()).unwrap();
    let situations = [
        [2.0, 2.3, 0.5, 90.0],
        [0.4, 0.05, 0.5, 90.0],
        [5.0, 5.0, 0.4, 30.0],
        [0.5, 0.4, 0.05, 8.0],
    ];
    let mut i = 0;
    c.bench_function("doc_mot_select_7_behaviours_4_inputs", |b| {
        b.iter(|| {
            i = (i + 1) % situations.len();
            black_box(
                s.select(black_box(&situations[i]), &Behaviour::ALL)
                    .unwrap(),
            )
        })
    });
    c.bench_function("lambda_solve_4_densities", |b| {
        b.iter(|| {
            LambdaMeasure::new(black_box(&[0.35, 0.30, 0.20, 0.25]))
                .unwrap()
                .lambda()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
