//! CRR's case study end to end (section 2.5, Figs. 2.2-2.7) in `robotd run --robot tx40 --task
//! crr-reach`, on one continuous simulation: the simulated experimenter presents the red ball
//! before the eye and says "wait" or "go" through the room; the auditory module hears it
//! (pocketsphinx), the cognitive module decides (the task MDP, Q-learning, episodic and
//! semantic memory), the visuomotor module servos the eye onto the ball, the gripper closes on
//! it, the arm drops it above a container, and the experimenter judges where it lies in the
//! physics and says "great" or "stop". What a run learned carries over to the next through the
//! state directory. The eye finds the containers by their colours: one moved between runs is
//! found where it stands, and one out of view stops the run.

mod common;

use robotd::config::Config;
use robotd::decision::experiment::practise;
use robotd::run::{RunOptions, run_task};

/// A data root whose crr-reach task is the shipped one changed by `edit`.
fn crr_task_with(name: &str, edit: impl FnOnce(&mut toml::Table)) -> std::path::PathBuf {
    common::task_edited(name, "crr-reach", edit)
}

/// `trials` trials and success judged after the first `after`.
fn trials(n: i64, after: i64) -> impl FnOnce(&mut toml::Table) {
    move |t| {
        t["experiment"]["trials"] = toml::Value::Integer(n);
        t["success"][0]["after_trials"] = toml::Value::Integer(after);
    }
}

/// A state directory holding what the model of the task (the same MDP, the experimenter's
/// rules, no body) learned in `n` trials: the Q-table and the episodic memory, as a run saves
/// them.
fn model_learned_state(name: &str, n: usize) -> std::path::PathBuf {
    let dir = common::scratch(name);
    let data = common::data();
    let mdp = robotd::decision::Mdp::load(&data.tasks().join("mdp/crr-reach.toml")).unwrap();
    let sem = robotd::memory::SemanticMemory::load(&data.tasks().join("memory/crr-stimuli.toml"))
        .unwrap();
    let w = practise(&mdp, &sem, &Config::builtin().decision, n, 7).unwrap();
    robotd::decision::store::save_q_table(&dir, &w.learned(), "crr-reach").unwrap();
    robotd::memory::store::save_episodic(&dir, &w.mind.episodic).unwrap();
    dir
}

#[test]
fn the_robot_hears_the_cue_reaches_grasps_and_drops_the_ball_where_it_learned_to() {
    let dir = crr_task_with("crr-carry", trials(6, 0));
    let state = model_learned_state("crr-carry-state", 300);
    let config = Config::builtin();
    let opts = RunOptions {
        seed: 3,
        state: Some(state.clone()),
        ..RunOptions::new("tx40", "crr-reach")
    };
    let out = run_task(&robotd::paths::DataRoot::at(&dir), &config, &opts).unwrap();
    let r = &out.report;
    let t = r.experiment.as_ref().expect("the trials' summary");
    assert_eq!(t.trials, 6, "{:?}", r.summary);
    assert!(t.remembered_releases > 0);
    // What the model learned carries over: the first five trials already succeed.
    assert!(t.early_success_rate >= 0.8, "{:#?}", t.trial_log);
    assert!(r.success, "{}", r.summary);
    let log = out.events.bytes();
    // What the experimenter said reached the robot through the microphone and pocketsphinx:
    // each word heard is one it said, heard after it said it, and most were heard (a word
    // missed is a reward or a cue lost, as in a real room).
    let said = common::messages(log, "said");
    let heard = common::messages(log, "aus");
    // The cognitive module told the auditory module what to listen for (AUC), once, as it
    // started: its MDP's cues and the spoken stimuli of semantic memory. All heard is of them.
    let auc = common::messages(log, "auc");
    assert_eq!(auc.len(), 1, "{auc:?}");
    assert_eq!(auc[0]["t_us"], 0);
    assert_eq!(
        auc[0]["msg"]["words"],
        serde_json::json!(["wait", "go", "stop", "great"])
    );
    let cues: Vec<&str> = said
        .iter()
        .filter(|s| s["msg"]["about"] == "cue")
        .map(|s| s["msg"]["word"].as_str().unwrap())
        .collect();
    assert_eq!(cues.len(), 6);
    let mut next = 0;
    for h in &heard {
        let k = said[next..]
            .iter()
            .position(|s| {
                s["msg"]["word"] == h["msg"]["cue"] && s["t_us"].as_u64() < h["t_us"].as_u64()
            })
            .unwrap_or_else(|| panic!("{h} was not said before it was heard: {said:?}"));
        next += k + 1;
    }
    assert!(
        heard.len() * 10 >= said.len() * 8,
        "{} of {} heard",
        heard.len(),
        said.len()
    );
    // After "go": a reach by the servo, a grasp the grip state confirmed, a release; the ball
    // lies in the container the robot aimed at, in the physics.
    let steps = common::messages(log, "steps");
    let done = |skill: &str| {
        steps
            .iter()
            .filter(|s| s["msg"]["skill"] == skill && s["msg"]["outcome"] == "done")
            .count()
    };
    let go = cues.iter().filter(|c| **c == "go").count();
    assert!(go >= 1 && done("reach") >= go - 1 && done("grasp") >= 1 && done("release") >= 1);
    for v in &t.trial_log {
        if v.success && v.cue == "go" {
            let aimed = steps
                .iter()
                .rev()
                .find(|s| {
                    s["msg"]["trial"].as_u64() <= Some(v.trial as u64 + 1)
                        && s["msg"]["skill"] == "release"
                })
                .and_then(|s| s["msg"]["location"].as_u64());
            assert!(v.landed.is_some_and(|l| l > 0), "{v:?}");
            assert!(aimed.is_some(), "{v:?}");
        }
        if v.cue == "wait" && v.success {
            assert!(
                v.judged.iter().any(|(_, a)| a.starts_with("sleep")),
                "{v:?}"
            );
        }
    }
    // The state it saved holds what it learned, for the next run.
    let q =
        robotd::decision::store::QTableFile::load(&robotd::decision::store::q_table_path(&state))
            .unwrap();
    assert_eq!(q.experiment, "crr-reach");
}

/// The shipped crr-reach task with container 2 standing at `at` (x, y on the floor).
fn container_2_at(name: &str, n: i64, at: [f64; 2]) -> std::path::PathBuf {
    crr_task_with(name, |t| {
        trials(n, 0)(t);
        let objects = t["scene"]["objects"].as_array_mut().unwrap();
        let c2 = objects
            .iter_mut()
            .find(|o| o["name"].as_str() == Some("container_2"))
            .unwrap();
        c2["position"] = toml::Value::try_from([at[0], at[1], 0.05]).unwrap();
    })
}

#[test]
fn a_container_moved_between_two_runs_is_found_where_it_now_stands() {
    // The first run learns on the shipped layout; between the runs container 2 is moved 10 cm
    // (from y = -0.20 to -0.30). The second run's eye finds it there, and every release lands
    // in a container: none on the floor where container 2 stood.
    let state = common::scratch("crr-moved-state");
    let run = |dir: &std::path::Path, seed: u64| {
        let opts = RunOptions {
            seed,
            state: Some(state.clone()),
            ..RunOptions::new("tx40", "crr-reach")
        };
        run_task(&robotd::paths::DataRoot::at(dir), &Config::builtin(), &opts).unwrap()
    };
    let first = run(&container_2_at("crr-moved-before", 10, [0.30, -0.20]), 3);
    let seen = |out: &robotd::run::RunOutput, k: usize| {
        out.report.learned.as_ref().unwrap().containers_seen[k].unwrap()
    };
    assert!(
        (seen(&first, 1)[1] + 0.20).abs() < 0.01,
        "{:?}",
        seen(&first, 1)
    );
    let second = run(&container_2_at("crr-moved-after", 10, [0.30, -0.30]), 4);
    let c2 = seen(&second, 1);
    assert!(
        (c2[0] - 0.30).abs() < 0.01 && (c2[1] + 0.30).abs() < 0.01,
        "container 2 seen at {c2:?}, not where it stands"
    );
    let t = second.report.experiment.as_ref().unwrap();
    let landed: Vec<u8> = t.trial_log.iter().filter_map(|v| v.landed).collect();
    println!("second run: landed {landed:?}");
    assert!(landed.contains(&2), "{:#?}", t.trial_log);
    assert!(!landed.contains(&0), "a release missed: {:#?}", t.trial_log);
}

#[test]
fn a_container_the_eye_cannot_find_stops_the_run_naming_it_and_where_it_looked() {
    // Container 2 stands far out of the eye's view: the run stops before any trial, saying which
    // container and from where the eye looked, and fails. No release is made.
    let dir = container_2_at("crr-unseen-container", 4, [0.30, -0.90]);
    let out = run_task(
        &robotd::paths::DataRoot::at(&dir),
        &Config::builtin(),
        &RunOptions::new("tx40", "crr-reach"),
    )
    .unwrap();
    let r = &out.report;
    assert!(!r.success);
    assert!(
        r.summary.contains("container 2")
            && r.summary.contains("looked down from (0.25, 0.00, 0.55) m"),
        "{}",
        r.summary
    );
    let steps = common::messages(out.events.bytes(), "steps");
    assert!(
        steps.iter().all(|s| s["msg"]["skill"] != "release"),
        "{steps:?}"
    );
}

#[test]
fn a_task_with_typed_release_locations_is_refused_with_the_way_out() {
    let dir = crr_task_with("crr-typed-release", |t| {
        t["experiment"].as_table_mut().unwrap().insert(
            "release".into(),
            toml::Value::try_from(vec![[0.30, 0.20, 0.30], [0.30, -0.2, 0.3]]).unwrap(),
        );
    });
    let e = run_task(
        &robotd::paths::DataRoot::at(&dir),
        &Config::builtin(),
        &RunOptions::new("tx40", "crr-reach"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("container_colors") && e.contains("no longer typed"),
        "{e}"
    );
}

#[test]
fn two_runs_with_one_seed_give_the_same_event_log() {
    let dir = crr_task_with("crr-determinism", trials(2, 0));
    let run = || {
        let opts = RunOptions {
            seed: 5,
            ..RunOptions::new("tx40", "crr-reach")
        };
        run_task(
            &robotd::paths::DataRoot::at(&dir),
            &Config::builtin(),
            &opts,
        )
        .unwrap()
    };
    let (a, b) = (run(), run());
    assert!(!common::messages(a.events.bytes(), "steps").is_empty());
    assert_eq!(a.events.bytes(), b.events.bytes());
}

/// The first trial's reach, with the experimenter moving the ball across the eye's view at
/// 1.5 cm/s until the robot has reached it, and eq. (2.5)'s moving-target term on or off.
fn reach_of_a_drifting_ball(name: &str, moving_target: bool) -> serde_json::Value {
    let dir = crr_task_with(name, |t| {
        trials(1, 0)(t);
        t["experiment"]["cues"] = toml::Value::String("C1".into());
        t["experiment"].as_table_mut().unwrap().insert(
            "drift_m_s".into(),
            toml::Value::try_from([0.015, 0.0, 0.0]).unwrap(),
        );
        t["experiment"]["ends_after"] = toml::Value::try_from(["reach"]).unwrap();
    });
    let state = model_learned_state(&format!("{name}-state"), 300);
    let mut config = Config::builtin();
    config.visuomotor.moving_target = moving_target;
    let opts = RunOptions {
        seed: 2,
        state: Some(state),
        ..RunOptions::new("tx40", "crr-reach")
    };
    let out = run_task(&robotd::paths::DataRoot::at(&dir), &config, &opts).unwrap();
    common::messages(out.events.bytes(), "steps")
        .into_iter()
        .find(|s| s["msg"]["skill"] == "reach")
        .unwrap_or_else(|| panic!("no reach: {}", out.report.summary))
}

#[test]
fn the_moving_target_term_keeps_the_reach_on_a_ball_the_experimenter_moves() {
    let with = reach_of_a_drifting_ball("crr-drift-on", true);
    let without = reach_of_a_drifting_ball("crr-drift-off", false);
    // With de/dt fed forward the servo keeps up and converges; without it the error lags behind
    // the moving ball by about its speed over lambda, above the tolerance, until time runs out.
    assert_eq!(with["msg"]["outcome"], "done", "{with}");
    assert_eq!(without["msg"]["outcome"], "failed", "{without}");
    let why = without["msg"]["why"].as_str().unwrap();
    assert!(why.contains("did not converge"), "{why}");
    println!("with de/dt: reached at {} us; without: {why}", with["t_us"]);
}

#[test]
fn a_sleep_with_the_eye_still_on_the_ball_is_judged_not_asleep() {
    // The sleep posture taught as the ready one: the arm "sleeps" with its eye on the ball. The
    // experimenter looks, and punishes it whatever the cue; the shipped sleep posture (the eye
    // turned away) is rewarded after "wait" in the same trials.
    let verdicts = |name: &str, sleep_is_ready: bool| {
        let dir = crr_task_with(name, |t| {
            trials(4, 0)(t);
            t["experiment"]["cues"] = toml::Value::String("C1".into());
            if sleep_is_ready {
                t["experiment"]["sleep"] = t["experiment"]["ready"].clone();
            }
        });
        let state = model_learned_state(&format!("{name}-state"), 300);
        let opts = RunOptions {
            seed: 3,
            state: Some(state),
            ..RunOptions::new("tx40", "crr-reach")
        };
        let out = run_task(
            &robotd::paths::DataRoot::at(&dir),
            &Config::builtin(),
            &opts,
        )
        .unwrap();
        out.report.experiment.unwrap().trial_log
    };
    let sleeps = |log: &[robotd::run::experimenter::TrialVerdict]| -> Vec<(bool, String)> {
        log.iter()
            .filter(|v| v.cue == "wait")
            .filter_map(|v| {
                v.judged
                    .iter()
                    .find(|(_, a)| a.starts_with("sleep"))
                    .map(|(w, a)| (w == "great", a.clone()))
            })
            .collect()
    };
    let shipped = sleeps(&verdicts("crr-sleep-away", false));
    assert!(
        !shipped.is_empty() && shipped.iter().all(|(ok, _)| *ok),
        "{shipped:?}"
    );
    let staring = sleeps(&verdicts("crr-sleep-staring", true));
    assert!(!staring.is_empty(), "{staring:?}");
    for (ok, why) in &staring {
        assert!(
            !ok && why.contains("not asleep: the eye still looks at the ball"),
            "{why}"
        );
    }
}

#[test]
fn a_q_table_of_an_older_format_or_another_mdp_is_refused_naming_the_file() {
    let state = model_learned_state("crr-foreign-state", 40);
    let path = robotd::decision::store::q_table_path(&state);
    let text = std::fs::read_to_string(&path).unwrap();
    let run = || {
        run_task(
            &common::data(),
            &Config::builtin(),
            &RunOptions {
                state: Some(state.clone()),
                ..RunOptions::new("tx40", "crr-reach")
            },
        )
        .map(|_| ())
        .unwrap_err()
        .to_string()
    };
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["mdp"] = "crr-es1".into();
    std::fs::write(&path, v.to_string()).unwrap();
    let e = run();
    assert!(
        e.contains(&path.display().to_string()) && e.contains("learned on MDP 'crr-es1'"),
        "{e}"
    );
    // The format before the decision counts: version 1, no MDP, no counts.
    let mut old: serde_json::Value = serde_json::from_str(&text).unwrap();
    old["version"] = 1.into();
    let o = old.as_object_mut().unwrap();
    o.remove("mdp");
    o.remove("decisions");
    std::fs::write(&path, old.to_string()).unwrap();
    let e = run();
    assert!(
        e.contains(&path.display().to_string()) && e.contains("version 1") && e.contains("older"),
        "{e}"
    );
}
