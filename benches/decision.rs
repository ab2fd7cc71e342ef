//! CRR's decision layer: 10,000 decision cycles (the experimenter's cue, the valence looked up
//! in semantic memory, the action selected, the Q-update), and ES2 at 10,000 and 100,000
//! responses (its episodic memory grows with every release; the time grows linearly).
//!
//! cargo bench --bench decision

use criterion::{Criterion, criterion_group, criterion_main};

use robotd::config::Config;
use robotd::decision::Mdp;
use robotd::decision::experiment::{Cue, World, es2, text_ear};
use robotd::memory::SemanticMemory;
use robotd::paths::DataRoot;

fn bench(c: &mut Criterion) {
    let d = DataRoot::at(env!("CARGO_MANIFEST_DIR"));
    let mdp = Mdp::load(&d.tasks().join("mdp/crr-reach.toml")).unwrap();
    let sem = SemanticMemory::load(&d.tasks().join("memory/crr-stimuli.toml")).unwrap();
    let config = Config::builtin();
    c.bench_function("decision_10000_cycles", |b| {
        b.iter(|| {
            let mut w = World::new(&mdp, &sem, config.decision.clone(), 1).unwrap();
            let mut ok = 0;
            for k in 0..10_000 {
                let cue = if k % 3 == 0 { Cue::Wait } else { Cue::Go };
                ok += usize::from(w.es1_response(cue, &mut |_| true, &mut text_ear).success);
            }
            ok
        })
    });
    let mut group = c.benchmark_group("es2");
    group.sample_size(10);
    for responses in [10_000, 100_000] {
        group.bench_function(format!("{responses}_responses"), |b| {
            b.iter(|| {
                es2(
                    &mdp,
                    &sem,
                    &config.decision,
                    responses,
                    1,
                    &mut |_| true,
                    &mut text_ear,
                    &|| false,
                )
                .unwrap()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
