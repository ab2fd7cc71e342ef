//! What recording a run costs, and how fast it replays: 4 s of crr-reach on the TX-40 (the
//! eye-in-hand camera at 66 Hz, the auditory, visual, cognitive and visuomotor modules), run
//! plainly, with `--record`, with `--rerun` (the feature `rerun`), and replayed from its
//! recording. One iteration is one whole run.
//!
//! `cargo bench --bench replay --features rerun`

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use robotd::config::Config;
use robotd::paths::DataRoot;
use robotd::run::replay::{ReplayOptions, replay};
use robotd::run::{RunOptions, run_task};
use robotd::runtime::signal::Interrupt;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robotd-bench-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// From no learned state, and keeping none: every iteration the same run.
fn options() -> RunOptions {
    RunOptions {
        seed: 0,
        duration_s: Some(4.0),
        ..RunOptions::new("tx40", "crr-reach")
    }
}

fn bench(c: &mut Criterion) {
    let data = DataRoot::at(env!("CARGO_MANIFEST_DIR"));
    let config = Config::builtin();
    let dir = scratch("replay");
    let mut g = c.benchmark_group("crr_reach_4s");
    g.sample_size(10);
    g.bench_function("run", |b| {
        b.iter(|| run_task(&data, &config, &options()).unwrap())
    });
    g.bench_function("run_record", |b| {
        b.iter(|| {
            let opts = RunOptions {
                record: Some(dir.join("rec")),
                ..options()
            };
            run_task(&data, &config, &opts).unwrap()
        })
    });
    #[cfg(feature = "rerun")]
    g.bench_function("run_rerun", |b| {
        b.iter(|| {
            let opts = RunOptions {
                rerun: Some(robotd::viewer::RerunSink::File(dir.join("run.rrd"))),
                ..options()
            };
            run_task(&data, &config, &opts).unwrap()
        })
    });
    g.bench_function("replay", |b| {
        let opts = ReplayOptions {
            until_s: None,
            interrupt: Interrupt::never(),
            rerun: None,
        };
        b.iter(|| {
            let r = replay(&data, &dir.join("rec"), &opts).unwrap();
            assert!(r.same, "{}", r.summary);
            r
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
