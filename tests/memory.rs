//! iOA's procedural memory learned from the shipped demonstrations, CRR's episodic and
//! semantic memory, and persistence.

mod common;

use robotd::config::Config;
use robotd::memory::demo::load_demonstration;
use robotd::memory::store::{load_procedural, procedural_path, save_procedural};
use robotd::memory::{ProceduralMemory, SemanticMemory, Valence};
use robotd::perception::cnn::Classifier;
use robotd::run::glance::glance;
use robotd::task::load_task;

const FIVE: [&str; 5] = [
    "pour",
    "toast",
    "water-flowers",
    "toy-in-box",
    "bread-on-dish",
];

fn learn(memory: &mut ProceduralMemory, task: &str) -> Vec<String> {
    let t = load_task(&common::data().tasks(), task).unwrap();
    let demo = load_demonstration(&t.demonstration.unwrap()).unwrap();
    memory.learn(task, &demo).unwrap();
    // The demonstrated order of actions.
    let mut actions: Vec<String> = Vec::new();
    for s in &demo {
        if actions.last() != Some(&s.action) {
            actions.push(s.action.clone());
        }
    }
    actions
}

/// The object classes of a task's scene, placed with `seed` (within the task's jitter), as
/// the head camera sees them from in front of the table and perception classifies them
/// (`robotd memory recall`'s glance).
fn perceived(task: &str, seed: u64, classifier: &mut Classifier) -> Vec<String> {
    let t = load_task(&common::data().tasks(), task).unwrap();
    let config = Config::builtin();
    let mut classes: Vec<String> = glance(&config, &common::data(), &t, seed, classifier)
        .unwrap()
        .into_iter()
        .map(|(c, _)| c)
        .collect();
    classes.sort_unstable();
    classes.dedup();
    classes
}

/// What the camera saw of each task's 50 seeded scenes, each scene perceived once however often
/// a memory is asked to recall from it (perception does not depend on the memory).
#[derive(Default)]
struct Seen(std::collections::HashMap<String, Vec<Vec<String>>>);

impl Seen {
    fn scenes(&mut self, task: &str) -> &[Vec<String>] {
        self.0.entry(task.to_string()).or_insert_with(|| {
            let config = Config::builtin();
            let model = config.perception.cnn.model_path(common::data().path());
            let mut classifier = Classifier::load(&model).unwrap();
            (0..50)
                .map(|seed| perceived(task, seed, &mut classifier))
                .collect()
        })
    }
}

fn check_recall(memory: &ProceduralMemory, task: &str, actions: &[String], seen: &mut Seen) {
    for (seed, p) in seen.scenes(task).iter().enumerate() {
        let classes: Vec<&str> = p.iter().map(String::as_str).collect();
        let r = memory
            .recall(&classes)
            .unwrap_or_else(|| panic!("{task}, seed {seed}: nothing recalled"));
        assert_eq!(r.task, task, "seed {seed}: perceived {classes:?}");
        let got: Vec<&str> = r.procedures.iter().map(|p| p.action).collect();
        assert_eq!(got, actions, "{task}: procedure order");
    }
}

#[test]
fn five_tasks_are_recalled_with_their_procedures_and_a_sixth_does_not_disturb_them() {
    let config = Config::builtin();
    let mut memory = ProceduralMemory::new(&config.memory.procedural).unwrap();
    let orders: Vec<Vec<String>> = FIVE.iter().map(|t| learn(&mut memory, t)).collect();
    assert_eq!(
        orders[0],
        ["grasp", "move", "pour", "put down"],
        "iOA Fig. 7"
    );
    let mut seen = Seen::default();
    for (t, a) in FIVE.iter().zip(&orders) {
        check_recall(&memory, t, a, &mut seen);
    }
    let before = memory.clone();
    let sixth = learn(&mut memory, "toy-on-dish");
    check_recall(&memory, "toy-on-dish", &sixth, &mut seen);
    for (t, a) in FIVE.iter().zip(&orders) {
        check_recall(&memory, t, a, &mut seen);
    }
    // Stability: the old nodes' weights did not move.
    for j in 0..before.f2().len() {
        assert_eq!(
            before.f2().node(j),
            memory.f2().node(j),
            "F2 node {j} changed"
        );
    }
    assert_eq!(&memory.tasks()[..5], before.tasks());
    // A scene with none of the learned pairs recalls nothing.
    assert!(memory.recall(&["mustard", "bowl", "toy"]).is_none());
}

#[test]
fn relearning_a_task_refines_rather_than_duplicates() {
    let config = Config::builtin();
    let mut memory = ProceduralMemory::new(&config.memory.procedural).unwrap();
    learn(&mut memory, "pour");
    let n = memory.f2().len();
    learn(&mut memory, "pour");
    assert_eq!(memory.f2().len(), n);
    assert_eq!(memory.tasks().len(), 1);
}

#[test]
fn persistence_round_trips_and_survives_an_interrupted_write() {
    let config = Config::builtin();
    let state = std::env::temp_dir().join(format!("robotd-mem-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&state);
    let mut memory = ProceduralMemory::new(&config.memory.procedural).unwrap();
    learn(&mut memory, "pour");
    save_procedural(&state, &memory).unwrap();
    let back = load_procedural(&state, &config.memory.procedural).unwrap();
    assert_eq!(back, memory);
    // A crash in the middle of the next save leaves a half-written temporary file beside the
    // state; the previous state is still what loads.
    let path = procedural_path(&state);
    let mut next = memory.clone();
    learn(&mut next, "toast");
    let bytes = serde_json::to_vec(&next).unwrap();
    let tmp = path.with_file_name(".procedural.json.tmp-99999");
    std::fs::write(&tmp, &bytes[..bytes.len() / 2]).unwrap();
    let after_crash = load_procedural(&state, &config.memory.procedural).unwrap();
    assert_eq!(after_crash, memory);
    // A corrupt state file is an error, not a panic and not a silent reset.
    std::fs::write(&path, &bytes[..bytes.len() / 3]).unwrap();
    let e = load_procedural(&state, &config.memory.procedural).unwrap_err();
    assert!(e.contains("not a procedural memory file"), "{e}");
    std::fs::remove_dir_all(&state).unwrap();
}

#[test]
fn episodic_memory_persists() {
    use robotd::memory::store::{load_episodic, save_episodic};
    use robotd::memory::{Episode, EpisodicMemory};
    use std::collections::BTreeMap;
    let state = std::env::temp_dir().join(format!("robotd-epi-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&state);
    assert!(load_episodic(&state).unwrap().episodes().is_empty());
    let mut m = EpisodicMemory::new();
    for (t, side) in [(1, "left"), (2, "right")] {
        m.record(Episode {
            time: t,
            state: BTreeMap::from([("phase".into(), "release".into())]),
            action: format!("release-{side}"),
            outcome: 2.0,
        });
    }
    save_episodic(&state, &m).unwrap();
    let back = load_episodic(&state).unwrap();
    assert_eq!(back, m);
    let cue = BTreeMap::from([("phase".to_string(), "release".to_string())]);
    assert_eq!(back.query(&cue).unwrap().action, "release-right");
    std::fs::remove_dir_all(&state).unwrap();
}

#[test]
fn crr_stimuli_have_their_valences() {
    let path = common::data().tasks().join("memory/crr-stimuli.toml");
    let m = SemanticMemory::load(&path).unwrap();
    assert_eq!(m.lookup("great").unwrap().valence, Valence::Positive);
    assert_eq!(m.lookup("stop").unwrap().valence, Valence::Negative);
    assert_eq!(m.lookup("go").unwrap().valence, Valence::Neutral);
    assert!(m.lookup("hello").is_none());
}
