//! CRR's case study in `robotd run`: one full trial of `crr-reach` in lockstep (the
//! experimenter presents the ball and says "go", the robot hears it, decides, servos onto the
//! ball, grasps it, drops it into a container, hears "great" and goes back), on a state that
//! the model of the task taught (300 trials, as `tests/crr_loop.rs` does), so that the trial
//! carries out every skill. Prints the trial's simulated time once, for the real-time factor.
//!
//! cargo bench --bench crr

use criterion::{Criterion, criterion_group, criterion_main};

use robotd::config::Config;
use robotd::decision::experiment::practise;
use robotd::paths::DataRoot;
use robotd::run::{RunOptions, run_task};

/// A data root whose crr-reach is one trial, cue "go" (ES1's C1 starts with it).
fn one_trial_data() -> std::path::PathBuf {
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = std::env::temp_dir().join(format!("robotd-bench-crr-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("tasks")).unwrap();
    for d in [
        "robots",
        "pipelines",
        "models",
        "config",
        "tasks/mdp",
        "tasks/memory",
    ] {
        std::os::unix::fs::symlink(repo.join(d), dir.join(d)).unwrap();
    }
    let text = std::fs::read_to_string(repo.join("tasks/crr-reach.toml")).unwrap();
    let mut task: toml::Table = toml::from_str(&text).unwrap();
    task["experiment"]["trials"] = toml::Value::Integer(1);
    task["experiment"]["cues"] = toml::Value::String("C1".into());
    task["success"][0]["after_trials"] = toml::Value::Integer(0);
    std::fs::write(
        dir.join("tasks/crr-reach.toml"),
        toml::to_string(&task).unwrap(),
    )
    .unwrap();
    dir
}

/// A state directory with what the model learned in 300 trials.
fn taught_state(data: &DataRoot) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("robotd-bench-crr-state-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mdp = robotd::decision::Mdp::load(&data.tasks().join("mdp/crr-reach.toml")).unwrap();
    let sem = robotd::memory::SemanticMemory::load(&data.tasks().join("memory/crr-stimuli.toml"))
        .unwrap();
    let w = practise(&mdp, &sem, &Config::builtin().decision, 300, 7).unwrap();
    robotd::decision::store::save_q_table(&dir, &w.learned(), "crr-reach").unwrap();
    robotd::memory::store::save_episodic(&dir, &w.mind.episodic).unwrap();
    dir
}

/// A fresh copy of `taught` (each run saves what it learned into its state directory).
fn copy_of(taught: &std::path::Path) -> std::path::PathBuf {
    let dir = taught.with_extension("run");
    let _ = std::fs::remove_dir_all(&dir);
    for f in ["decision/q-table.json", "memory/episodic.json"] {
        std::fs::create_dir_all(dir.join(f).parent().unwrap()).unwrap();
        std::fs::copy(taught.join(f), dir.join(f)).unwrap();
    }
    dir
}

fn one_trial(c: &mut Criterion) {
    let data = DataRoot::at(one_trial_data());
    let config = Config::builtin();
    let taught = taught_state(&data);
    let run = || {
        let opts = RunOptions {
            seed: 1,
            state: Some(copy_of(&taught)),
            ..RunOptions::new("tx40", "crr-reach")
        };
        run_task(&data, &config, &opts).unwrap()
    };
    let out = run();
    let steps = String::from_utf8_lossy(out.events.bytes())
        .lines()
        .filter(|l| l.contains("\"event\":\"steps\""))
        .count();
    eprintln!(
        "crr-reach, one trial: {:.2} s simulated, {steps} acts, {:.1}x real time ({})",
        out.report.sim_time_s, out.report.real_time_factor, out.report.summary
    );
    let mut g = c.benchmark_group("crr_reach");
    g.sample_size(10);
    g.bench_function("one_trial_lockstep", |b| b.iter(|| run().report.sim_time_s));
    g.finish();
}

criterion_group!(benches, one_trial);
criterion_main!(benches);
