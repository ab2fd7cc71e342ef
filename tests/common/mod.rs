//! Shared helpers for the scenario tests.
#![allow(dead_code)]

use robotd::clock::Schedule;
use robotd::config::Config;
use robotd::hardware::sim::{SimBuilder, SimHardware};
use robotd::hardware::{Hardware, JointTarget, SafetyLimits};
use robotd::paths::DataRoot;
use robotd::robot::{Fidelity, RobotSpec, load_robot};

/// The repository's data.
pub fn data() -> DataRoot {
    DataRoot::at(env!("CARGO_MANIFEST_DIR"))
}

/// A robot from `robots/`.
pub fn robot(name: &str) -> RobotSpec {
    load_robot(&data().robots(), name).expect("the shipped robots load")
}

/// Runs `spec` at `fidelity` for `duration_s`, asking `targets(t)` for targets at every link
/// cycle and calling `sample(t, hw)` after every tick.
pub fn simulate(
    spec: &RobotSpec,
    config: &Config,
    fidelity: Fidelity,
    duration_s: f64,
    mut targets: impl FnMut(f64) -> Vec<Option<JointTarget>>,
    mut sample: impl FnMut(f64, &SafetyLimits<SimHardware>),
) -> SafetyLimits<SimHardware> {
    let sim = SimBuilder::new(spec.clone(), config)
        .fidelity(fidelity)
        .build();
    let loops = sim.schedule_loops(config);
    let link = sim.link_loop();
    let mut hw = SafetyLimits::new(sim);
    let mut schedule = Schedule::new(config.schedule.dsp_period_us, &loops);
    let ticks = (duration_s * 1e6 / schedule.tick_us() as f64).round() as u64;
    for _ in 0..=ticks {
        let tick = schedule.next_tick();
        let t = tick.now.secs();
        if tick.fires(link) {
            hw.command(&targets(t)).expect("valid targets");
        }
        hw.step(&tick);
        sample(t, &hw);
    }
    hw
}

/// The robotd binary with `data` as its data root and `state` as its state directory, logging
/// errors only.
pub fn robotd(data: &std::path::Path, state: &std::path::Path) -> std::process::Command {
    let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_robotd"));
    c.env("ROBOTD_DATA", data)
        .env("ROBOTD_STATE", state)
        .env_remove("RUST_LOG")
        .args(["--log-level", "error"]);
    c
}

/// Runs robotd with `args`: (exit code, stdout, stderr).
pub fn run_robotd(
    data: &std::path::Path,
    state: &std::path::Path,
    args: &[&str],
) -> (i32, String, String) {
    let o = robotd(data, state)
        .args(args)
        .output()
        .expect("robotd runs");
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// An empty scratch directory for one test.
pub fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("robotd-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A data root of the test's own: a copy of the repository's robots, tasks, pipelines and
/// config (to edit), its models linked.
#[allow(dead_code)]
pub fn data_copy(name: &str) -> std::path::PathBuf {
    fn copy(from: &std::path::Path, to: &std::path::Path) {
        std::fs::create_dir_all(to).unwrap();
        for e in std::fs::read_dir(from).unwrap() {
            let e = e.unwrap();
            let target = to.join(e.file_name());
            if e.file_type().unwrap().is_dir() {
                copy(&e.path(), &target);
            } else {
                std::fs::copy(e.path(), target).unwrap();
            }
        }
    }
    let d = scratch(name);
    for dir in ["robots", "tasks", "pipelines", "config"] {
        copy(&repo().join(dir), &d.join(dir));
    }
    std::os::unix::fs::symlink(repo().join("models"), d.join("models")).unwrap();
    d
}

/// The repository (the data root of the shipped robots and tasks).
pub fn repo() -> &'static std::path::Path {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A state directory whose procedural memory has learned `tasks` from their demonstrations (as
/// `robotd learn` does), for runs whose task comes from memory.
#[allow(dead_code)]
pub fn learned_state(name: &str, tasks: &[&str]) -> std::path::PathBuf {
    use robotd::memory::demo::load_demonstration;
    use robotd::memory::store::{load_procedural, save_procedural};
    let dir = scratch(name);
    let config = robotd::config::Config::builtin();
    let mut memory = load_procedural(&dir, &config.memory.procedural).unwrap();
    for t in tasks {
        let task = robotd::task::load_task(&data().tasks(), t).unwrap();
        let demo = load_demonstration(&task.demonstration.unwrap()).unwrap();
        memory.learn(t, &demo).unwrap();
    }
    save_procedural(&dir, &memory).unwrap();
    dir
}

/// A data root whose task `task` is the shipped one changed by `edit` (the rest of the data
/// linked to the repository's).
pub fn task_edited(
    name: &str,
    task: &str,
    edit: impl FnOnce(&mut toml::Table),
) -> std::path::PathBuf {
    let dir = scratch(name);
    let repo = repo();
    for d in ["robots", "pipelines", "models", "config"] {
        std::os::unix::fs::symlink(repo.join(d), dir.join(d)).unwrap();
    }
    std::fs::create_dir_all(dir.join("tasks")).unwrap();
    for d in ["tasks/mdp", "tasks/memory"] {
        std::os::unix::fs::symlink(repo.join(d), dir.join(d)).unwrap();
    }
    let file = format!("tasks/{task}.toml");
    let text = std::fs::read_to_string(repo.join(&file)).unwrap();
    let mut t: toml::Table = toml::from_str(&text).unwrap();
    edit(&mut t);
    std::fs::write(dir.join(&file), toml::to_string(&t).unwrap()).unwrap();
    dir
}

/// The messages of `topic` (or the events named so) in a run's event log.
pub fn messages(log: &[u8], topic: &str) -> Vec<serde_json::Value> {
    let tag = format!("\"event\":\"{topic}\"");
    String::from_utf8_lossy(log)
        .lines()
        .filter(|l| l.contains(&tag))
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .collect()
}

/// The six iOA tasks, in the order `robotd learn` teaches them (toy-on-dish last).
#[allow(dead_code)]
pub const IOA_TASKS: [&str; 6] = [
    "pour",
    "toast",
    "water-flowers",
    "toy-in-box",
    "bread-on-dish",
    "toy-on-dish",
];
