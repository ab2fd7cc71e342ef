//! CRR's experimental sets embodied (section 2.6.3, Tables 2.1 and 2.2) in `robotd run --robot
//! tx40 --task crr-es1` and `--task crr-es2`: each session one continuous simulation, the
//! experimenter presenting the ball and speaking, the robot hearing through pocketsphinx,
//! reaching by visual servoing and, in ES2, grasping and dropping the ball into a container,
//! judged in the physics. And a ball presented out of the camera's view: the robot says so, and
//! the trial is neither judged nor learned from.

mod common;

use robotd::config::Config;
use robotd::run::criteria::{SessionTrials, trial_criterion};
use robotd::run::{RunOptions, run_task};
use robotd::task::{Criterion, SessionPolicy};

fn run(
    dir: &std::path::Path,
    task: &str,
    seed: u64,
    state: &std::path::Path,
) -> robotd::run::RunOutput {
    let opts = RunOptions {
        seed,
        state: Some(state.to_owned()),
        ..RunOptions::new("tx40", task)
    };
    run_task(&robotd::paths::DataRoot::at(dir), &Config::builtin(), &opts).unwrap()
}

/// ES2 embodied with `trials` responses, judged after the first `after`: the robot thinks
/// before it releases and alternates (the task's `alternates-after-thinking`), Table 2.2 says
/// so, and each release was judged where the ball lay.
fn es2_embodied(name: &str, trials: i64, after: i64) {
    let dir = common::task_edited(name, "crr-es2", |t| {
        t["experiment"]["trials"] = toml::Value::Integer(trials);
        t["success"][0]["after_trials"] = toml::Value::Integer(after);
    });
    let state = common::scratch(&format!("{name}-state"));
    let out = run(&dir, "crr-es2", 1, &state);
    let r = &out.report;
    let t = r.experiment.as_ref().unwrap();
    assert_eq!(t.trials as i64, trials, "{}", r.summary);
    let later = &t.trial_log[after as usize..];
    let thought = later.iter().filter(|v| v.thought_and_alternated()).count();
    println!(
        "ES2 embodied: {thought} of the {} after the first {after} thought and alternated; Table 2.2: {:#?}",
        later.len(),
        r.learned.as_ref().map(|l| &l.decisions)
    );
    assert!(r.success, "{}: {:#?}", r.summary, t.trial_log);
    // Table 2.2 from the cognitive module: think-Remember chosen more often than releasing
    // without thinking, and valued above it.
    let rows = &r.learned.as_ref().unwrap().decisions;
    let row = |name: &str| rows.iter().find(|d| d.action == name).unwrap();
    let think = row("think-Remember");
    assert!(
        think.frequency > row("release-loc-1").frequency + row("release-loc-2").frequency,
        "{rows:#?}"
    );
    assert!(
        think.q > row("release-loc-1").q.max(row("release-loc-2").q),
        "{rows:#?}"
    );
    // Each release judged was where the ball truly lay: in a container, the other one than the
    // last time it landed in one.
    let mut last = None;
    for v in &t.trial_log {
        if let Some(k) = v.landed {
            let alternated = k != 0 && last != Some(k);
            assert_eq!(v.success, alternated, "{v:?}");
            if k != 0 {
                last = Some(k);
            }
        }
    }
    // The criterion can fail: judged on the first responses, before it learned, it does.
    let early = SessionTrials {
        case: "go".into(),
        policy: SessionPolicy::Learned,
        verdicts: t.trial_log[..after as usize].to_vec(),
    };
    let c = Criterion::AlternatesAfterThinking {
        min_rate: 0.7,
        after_trials: 0,
    };
    let judged = trial_criterion(&c, &[early]).unwrap();
    assert!(!judged.passed, "{judged:?}");
}

#[test]
fn es2_embodied_after_20_responses_the_robot_thinks_before_it_releases_and_alternates() {
    // The shipped task: 20 responses, judged on the last 10 (12 responses judged on the last 6
    // are too few: 4 of those 6 thought and alternated, 0.67, below the 0.7 needed).
    es2_embodied("crr-es2", 20, 10);
}

#[test]
fn a_ball_out_of_view_is_reported_and_the_trial_is_not_counted_or_learned_from() {
    // The experimenter holds the ball 30 cm to the side of the eye's axis, out of its view.
    let dir = common::task_edited("crr-unseen", "crr-reach", |t| {
        t["experiment"]["trials"] = toml::Value::Integer(2);
        t["success"][0]["after_trials"] = toml::Value::Integer(0);
        t["experiment"]["present_min"] = toml::Value::try_from([0.30, 0.0, 0.19]).unwrap();
        t["experiment"]["present_max"] = toml::Value::try_from([0.30, 0.0, 0.19]).unwrap();
    });
    let state = common::scratch("crr-unseen-state");
    let out = run(&dir, "crr-reach", 4, &state);
    let r = &out.report;
    let t = r.experiment.as_ref().unwrap();
    assert_eq!((t.unseen, t.trials), (2, 0), "{:#?}", t.trial_log);
    for v in &t.trial_log {
        let why = v.unseen.as_deref().unwrap();
        assert!(why.contains("not seen"), "{why}");
        assert!(v.judged.is_empty(), "{v:?}");
    }
    // Nothing was decided, so nothing was learned, and the run is not a success.
    let learned = r.learned.as_ref().unwrap();
    assert!(learned.q_table.is_empty(), "{:?}", learned.q_table);
    assert!(!r.success);
    assert!(
        r.criteria[0].detail.contains("out of view"),
        "{:?}",
        r.criteria
    );
    // The robot said so, on its steps.
    let steps = common::messages(out.events.bytes(), "steps");
    assert!(
        steps
            .iter()
            .any(|s| { s["msg"]["skill"] == "localize" && s["msg"]["outcome"] == "failed" })
    );
}

/// ES1 embodied over 20 seeds (Table 2.1): each seed's case C4 (its own random cue order), 20
/// responses under each policy, each session a simulation of its own from no knowledge. The
/// seeds run on every core.
#[test]
fn es1_embodied_over_20_seeds_the_learned_policy_succeeds_in_at_least_0_85_and_random_in_0_35_to_0_65()
 {
    let dir = common::task_edited("crr-es1-seeds", "crr-es1", |t| {
        t["experiment"]["sessions"]["cases"] = toml::Value::try_from(["C4"]).unwrap();
    });
    let seeds: Vec<u64> = (1..=20).collect();
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get());
    let rows = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for w in 0..workers {
            let (dir, seeds, rows) = (&dir, &seeds, &rows);
            scope.spawn(move || {
                for &seed in seeds.iter().skip(w).step_by(workers) {
                    let state = common::scratch(&format!("crr-es1-seeds-{seed}"));
                    let r = run(dir, "crr-es1", seed, &state).report;
                    println!("seed {seed}: {:?}", r.table_2_1[0]);
                    if seed == 1 {
                        one_seed_is_judged_in_the_physics_and_kept(&r, &state);
                    }
                    rows.lock().unwrap().push(r.table_2_1[0].clone());
                }
            });
        }
    });
    let rows = rows.into_inner().unwrap();
    assert_eq!(rows.len(), 20);
    let mean = |f: fn(&robotd::decision::experiment::Es1Case) -> f64| {
        rows.iter().map(f).sum::<f64>() / rows.len() as f64
    };
    let (rl, random) = (mean(|r| r.rl_rate), mean(|r| r.random_rate));
    println!("over 20 seeds: learned {rl:.3}, random {random:.3}");
    assert!(rl >= 0.85, "{rl}: {rows:#?}");
    assert!((0.35..=0.65).contains(&random), "{random}: {rows:#?}");
}

/// One seed's ES1 run in detail: both sessions had their 20 responses; the acts rewarded were
/// the physical ones; the criterion fails on the random policy's trials; the Q-table is kept.
fn one_seed_is_judged_in_the_physics_and_kept(r: &robotd::run::RunReport, state: &std::path::Path) {
    assert_eq!(r.sessions.len(), 2, "{}", r.summary);
    assert!(
        r.sessions.iter().all(|s| s.trials.trials == 20),
        "{:#?}",
        r.sessions
    );
    // The acts judged are the physical ones: a reach rewarded after "go" reached the ball in
    // the physics, a sleep after "wait".
    for s in &r.sessions {
        for v in s.trials.trial_log.iter().filter(|v| v.success) {
            let act = &v.judged.last().unwrap().1;
            match v.cue.as_str() {
                "go" => assert!(act.starts_with("reach: reached after 'go'"), "{v:?}"),
                _ => assert!(act.starts_with("sleep"), "{v:?}"),
            }
        }
    }
    // The criterion can fail: the random policy's trials do not meet it.
    let random: Vec<SessionTrials> = r
        .sessions
        .iter()
        .filter(|s| s.policy == SessionPolicy::Random)
        .map(|s| SessionTrials {
            case: s.case.clone(),
            policy: SessionPolicy::Learned,
            verdicts: s.trials.trial_log.clone(),
        })
        .collect();
    let c = Criterion::PolicySuccessRate {
        policy: SessionPolicy::Learned,
        min_rate: 0.85,
        max_rate: 1.0,
    };
    let judged = trial_criterion(&c, &random).unwrap();
    assert!(!judged.passed, "{judged:?}");
    // What the learned session learned is kept for the next run.
    let q =
        robotd::decision::store::QTableFile::load(&robotd::decision::store::q_table_path(state))
            .unwrap();
    assert_eq!(q.experiment, "crr-es1");
}
