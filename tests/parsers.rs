//! Every parser of what a user loads, fed random and mutated input (proptest): config, robot
//! TOML, URDF, task, MDP, demonstration CSV, WAV, PNG and the state files. None may panic;
//! each gives a value or an error (which the command line turns into exit 2, as the tests of
//! `tests/cli*.rs` and `tests/reliability.rs` show for each kind).

use std::path::{Path, PathBuf};

use proptest::prelude::*;
use proptest::sample::Index;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> Vec<u8> {
    std::fs::read(root().join(rel)).unwrap()
}

/// A scratch directory of its own for each call.
fn scratch(name: &str) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("robotd-parse-{name}-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Tokens that break numbers and shapes where a byte flip would not.
const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0.0",
    "1e308",
    "1e-320",
    "18446744073709551616",
    "[]",
    "{}",
    "\"\"",
    "[[",
    "=",
    ",",
    "\n",
    "\"",
    "<",
    "/>",
    "9.5",
];

/// One edit of a valid input.
#[derive(Debug, Clone)]
enum Edit {
    Flip(Index, u8),
    Delete(Index, usize),
    Insert(Index, usize),
    Truncate(Index),
}

fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        (any::<Index>(), any::<u8>()).prop_map(|(i, b)| Edit::Flip(i, b)),
        (any::<Index>(), 1usize..40).prop_map(|(i, n)| Edit::Delete(i, n)),
        (any::<Index>(), 0..TOKENS.len()).prop_map(|(i, t)| Edit::Insert(i, t)),
        any::<Index>().prop_map(Edit::Truncate),
    ];
    proptest::collection::vec(edit, 1..6)
}

fn mutate(valid: &[u8], edits: &[Edit]) -> Vec<u8> {
    let mut v = valid.to_vec();
    for e in edits {
        if v.is_empty() {
            break;
        }
        match e {
            Edit::Flip(i, b) => {
                let i = i.index(v.len());
                v[i] = *b;
            }
            Edit::Delete(i, n) => {
                let i = i.index(v.len());
                let end = (i + n).min(v.len());
                v.drain(i..end);
            }
            Edit::Insert(i, t) => {
                let i = i.index(v.len());
                v.splice(i..i, TOKENS[*t].bytes());
            }
            Edit::Truncate(i) => {
                let i = i.index(v.len());
                v.truncate(i);
            }
        }
    }
    v
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: 256,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// A state directory with a procedural memory (the pour learned), link strengths and an
/// episodic memory in it.
fn learned_state() -> PathBuf {
    use robotd::memory::store;
    let state = scratch("state");
    let c = robotd::config::Config::builtin();
    let mut m = store::load_procedural(&state, &c.memory.procedural).unwrap();
    let demo =
        robotd::memory::demo::load_demonstration(&root().join("tasks/demos/pour.csv")).unwrap();
    m.learn("pour", &demo).unwrap();
    store::save_procedural(&state, &m).unwrap();
    let links = robotd::reasoning::LinkMatrix::new();
    links
        .save(&robotd::reasoning::links_path(&state), 3)
        .unwrap();
    let mut e = robotd::memory::EpisodicMemory::new();
    for t in 0..5 {
        e.record(robotd::memory::Episode {
            time: t,
            state: [("phase".to_string(), "release".to_string())].into(),
            action: "release-loc-1".into(),
            outcome: 1.0,
        });
    }
    store::save_episodic(&state, &e).unwrap();
    state
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn random_bytes_to_every_text_parser(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let t = text(&bytes);
        let mut l = robotd::config::ConfigLoader::new();
        if l.add_toml(&t, "random.toml").is_ok() {
            let _ = l.build();
        }
        let _ = robotd::model::parse_urdf(&t, Path::new("random.urdf"));
        let _ = robotd::task::parse_task(&t, &root().join("tasks/random.toml"));
        let _ = robotd::decision::Mdp::parse(&t, "random.toml");
        let dir = scratch("random");
        for name in ["demo.csv", "cue.wav"] {
            std::fs::write(dir.join(name), &bytes).unwrap();
        }
        let _ = robotd::memory::demo::load_demonstration(&dir.join("demo.csv"));
        let _ = robotd::perception::speech::read_wav(&dir.join("cue.wav"));
        std::fs::create_dir_all(dir.join("memory")).unwrap();
        std::fs::write(robotd::memory::store::procedural_path(&dir), &bytes).unwrap();
        let c = robotd::config::Config::builtin();
        let _ = robotd::memory::store::load_procedural(&dir, &c.memory.procedural);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn config_layers_and_sets(e in edits(), set in "[a-z_.]{0,30}=[-0-9a-z.\\[\\],\"]{0,12}") {
        let valid = read("config/default.toml");
        let mut l = robotd::config::ConfigLoader::new();
        if l.add_toml(&text(&mutate(&valid, &e)), "mutated.toml").is_ok() {
            let _ = l.build();
        }
        let mut l = robotd::config::ConfigLoader::new();
        if l.add_set(&set).is_ok() {
            let _ = l.build();
        }
    }

    #[test]
    fn urdf(e in edits(), robot in prop_oneof![Just("tx40"), Just("mybot-ksr")]) {
        let valid = read(&format!("robots/{robot}.urdf"));
        let _ = robotd::model::parse_urdf(&text(&mutate(&valid, &e)), Path::new("m.urdf"));
    }

    #[test]
    fn robot_toml(e in edits()) {
        let dir = scratch("robot");
        std::fs::copy(root().join("robots/tx40.urdf"), dir.join("tx40.urdf")).unwrap();
        std::fs::write(dir.join("tx40.toml"), mutate(&read("robots/tx40.toml"), &e)).unwrap();
        let _ = robotd::robot::load_robot(&dir, "tx40");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn task(e in edits(), name in prop_oneof![Just("pour"), Just("tx40-sweep"), Just("wave")]) {
        let valid = read(&format!("tasks/{name}.toml"));
        let _ = robotd::task::parse_task(
            &text(&mutate(&valid, &e)),
            &root().join("tasks").join(format!("{name}.toml")),
        );
    }

    #[test]
    fn mdp(e in edits()) {
        let valid = read("tasks/mdp/crr-reach.toml");
        let _ = robotd::decision::Mdp::parse(&text(&mutate(&valid, &e)), "m.toml");
    }

    #[test]
    fn demonstration_csv(e in edits()) {
        let dir = scratch("csv");
        let p = dir.join("demo.csv");
        std::fs::write(&p, mutate(&read("tasks/demos/pour.csv"), &e)).unwrap();
        let _ = robotd::memory::demo::load_demonstration(&p);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn wav(e in edits()) {
        let dir = scratch("wav");
        let p = dir.join("cue.wav");
        let spec = hound::WavSpec {
            channels: 1,
            sample_rate: 16_000,
            bits_per_sample: 16,
            sample_format: hound::SampleFormat::Int,
        };
        let mut w = hound::WavWriter::create(&p, spec).unwrap();
        for i in 0..800 {
            w.write_sample(((i as f64 * 0.1).sin() * 8000.0) as i16).unwrap();
        }
        w.finalize().unwrap();
        let valid = std::fs::read(&p).unwrap();
        std::fs::write(&p, mutate(&valid, &e)).unwrap();
        let _ = robotd::perception::speech::read_wav(&p);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn png_frames(e in edits(), which in 0..2usize) {
        use robotd::msg::Intrinsics;
        let dir = scratch("png");
        let (rgb, depth) = (dir.join("rgb.png"), dir.join("depth.png"));
        let k = Intrinsics { width: 16, height: 12, fx: 20.0, fy: 20.0, cx: 8.0, cy: 6.0 };
        let frame = robotd::msg::RgbdFrame {
            intrinsics: k,
            rgb: (0..16 * 12 * 3).map(|i| (i % 251) as u8).collect(),
            depth_mm: (0..16 * 12).map(|i| 500 + i as u16).collect(),
        };
        robotd::perception::frame_io::save_frame(&frame, &rgb, &depth).unwrap();
        let target = if which == 0 { &rgb } else { &depth };
        let valid = std::fs::read(target).unwrap();
        std::fs::write(target, mutate(&valid, &e)).unwrap();
        let _ = robotd::perception::frame_io::load_frame(&rgb, &depth, [20.0, 20.0, 8.0, 6.0]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn state_files(e in edits(), which in 0..3usize) {
        use robotd::memory::store;
        let state = learned_state();
        let c = robotd::config::Config::builtin();
        let path = match which {
            0 => store::procedural_path(&state),
            1 => robotd::reasoning::links_path(&state),
            _ => store::episodic_path(&state),
        };
        let valid = std::fs::read(&path).unwrap();
        std::fs::write(&path, mutate(&valid, &e)).unwrap();
        match which {
            0 => {
                // A memory that loads must also recall without a panic.
                if let Ok(m) = store::load_procedural(&state, &c.memory.procedural) {
                    let _ = m.recall(&["red bottle", "bowl"]);
                }
            }
            1 => {
                let _ = robotd::reasoning::LinkMatrix::load_or_new(&path);
            }
            _ => {
                if let Ok(m) = store::load_episodic(&state) {
                    let _ = m.query(&[("phase".to_string(), "release".to_string())].into());
                }
            }
        }
        std::fs::remove_dir_all(&state).unwrap();
    }
}
