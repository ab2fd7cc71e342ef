//! CRR's decision layer: ES1 and ES2 from no prior knowledge.

mod common;

use robotd::config::Config;
use robotd::decision::Mdp;
use robotd::decision::experiment::{es1, es2, text_ear};
use robotd::memory::SemanticMemory;

fn world() -> (Mdp, SemanticMemory, Config) {
    let d = common::data();
    (
        Mdp::load(&d.tasks().join("mdp/crr-reach.toml")).unwrap(),
        SemanticMemory::load(&d.tasks().join("memory/crr-stimuli.toml")).unwrap(),
        Config::builtin(),
    )
}

#[test]
fn es1_rl_learns_when_to_reach_and_random_does_not() {
    let (mdp, sem, c) = world();
    let (mut rl, mut random, mut n) = (0.0, 0.0, 0.0);
    for seed in 0..20 {
        for case in es1(
            &mdp,
            &sem,
            &c.decision,
            20,
            seed,
            &mut |_| true,
            &mut text_ear,
            &|| false,
        )
        .unwrap()
        .0
        {
            rl += case.rl_rate;
            random += case.random_rate;
            n += 1.0;
        }
    }
    let (rl, random) = (rl / n, random / n);
    println!("ES1 over 20 seeds x 5 cases: RL {rl:.3}, random {random:.3}");
    assert!(rl >= 0.85, "RL success {rl}");
    assert!((random - 0.5).abs() < 0.08, "random success {random}");
}

#[test]
fn es2_learns_to_remember_then_alternate() {
    let (mdp, sem, c) = world();
    let mut late_thinking = 0;
    let mut late_success = 0;
    let mut late_decided = 0usize;
    let seeds = 20usize;
    for seed in 0..seeds as u64 {
        let r = es2(
            &mdp,
            &sem,
            &c.decision,
            20,
            seed,
            &mut |_| true,
            &mut text_ear,
            &|| false,
        )
        .unwrap();
        // Responses that came to a decision (a process error of the model, 2 % a step, can end
        // a trial in the reach or the grasp, before the release is decided).
        let decided: Vec<_> = r.responses[10..]
            .iter()
            .filter(|x| x.action != "none" && x.action != "reach-failed")
            .collect();
        late_decided += decided.len();
        late_thinking += decided.iter().filter(|x| x.thought).count();
        late_success += decided.iter().filter(|x| x.success).count();
        if seed == 0 {
            for (name, f, q) in &r.rows {
                println!("{name:<24} {f:>3} {q:>8.4}");
            }
        }
    }
    assert!(
        late_decided >= 8 * seeds,
        "{late_decided} of {}",
        10 * seeds
    );
    let think_rate = late_thinking as f64 / late_decided as f64;
    let success_rate = late_success as f64 / late_decided as f64;
    println!("ES2 responses 11-20: thinking {think_rate:.2}, success {success_rate:.2}");
    assert!(
        think_rate >= 0.7,
        "think-release should dominate later responses: {think_rate}"
    );
    assert!(success_rate >= 0.8, "{success_rate}");
}

#[test]
fn es1_in_the_loop_fails_when_the_reach_fails() {
    let (mdp, sem, c) = world();
    // A body that never reaches: every reach is punished, so the agent learns to sleep on 'go'
    // too, and success stays at the 'wait' half.
    let (cases, _) = es1(
        &mdp,
        &sem,
        &c.decision,
        20,
        3,
        &mut |_| false,
        &mut text_ear,
        &|| false,
    )
    .unwrap();
    let rl: f64 = cases.iter().map(|c| c.rl_rate).sum::<f64>() / cases.len() as f64;
    assert!(rl < 0.6, "{rl}");
}

#[test]
fn an_unknown_cue_word_is_logged_not_fatal() {
    use robotd::decision::experiment::{Cue, World};
    let d = common::data();
    let mdp = Mdp::load(&d.tasks().join("mdp/crr-reach.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("robotd-stim-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("stimuli.toml");
    // A semantic memory that does not know "great".
    std::fs::write(
        &p,
        "[[stimuli]]\nname = \"stop\"\nmodality = \"auditory\"\nvalence = \"negative\"\n",
    )
    .unwrap();
    let sem = SemanticMemory::load(&p).unwrap();
    let mut w = World::new(&mdp, &sem, Config::builtin().decision, 1).unwrap();
    for _ in 0..10 {
        w.es1_response(Cue::Go, &mut |_| true, &mut text_ear);
    }
    assert!(w.unknown_words.iter().any(|u| u == "great"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sarsa_and_boltzmann_learn_es1_too() {
    let (mdp, sem, c) = world();
    let mut cfg = c.decision.clone();
    cfg.algorithm = robotd::decision::Algorithm::Sarsa;
    cfg.policy = robotd::decision::Policy::Boltzmann { temperature: 0.3 };
    let mut rl = 0.0;
    for seed in 0..10 {
        rl += es1(
            &mdp,
            &sem,
            &cfg,
            20,
            seed,
            &mut |_| true,
            &mut text_ear,
            &|| false,
        )
        .unwrap()
        .0
        .iter()
        .map(|c| c.rl_rate)
        .sum::<f64>()
            / 5.0;
    }
    assert!(rl / 10.0 >= 0.75, "{}", rl / 10.0);
}

#[test]
fn es2_runs_with_the_tx40_servo_in_the_loop() {
    use robotd::crr::servo::{ServoSettings, reach_setup, run};
    let (mdp, sem, c) = world();
    let spec = common::robot("tx40");
    let mut reaches = 0;
    let mut reacher = |t: u64| {
        reaches += 1;
        let r = reach_setup(&spec, &c, t, c.visuomotor.binning).unwrap();
        let s = ServoSettings {
            lambda: 1.0,
            scheme: robotd::visuomotor::InteractionScheme::Current,
            joint_limits: None,
            duration_s: 6.0,
        };
        let out = run(&spec, &c, &r.q0, &r.vision, &r.desired, &s).unwrap();
        out.reached(spec.camera.fx, c.visuomotor.tolerance_px)
    };
    let r = es2(
        &mdp,
        &sem,
        &c.decision,
        3,
        5,
        &mut reacher,
        &mut text_ear,
        &|| false,
    )
    .unwrap();
    assert_eq!(r.responses.len(), 3);
    assert!(r.responses.iter().all(|x| x.action != "reach-failed"));
    assert_eq!(reaches, 3);
}

/// The shipped MDP's text with `edit` applied, as a file of its own.
fn mdp_with(name: &str, edit: impl Fn(String) -> String) -> Mdp {
    let d = common::data();
    let text = std::fs::read_to_string(d.tasks().join("mdp/crr-reach.toml")).unwrap();
    let changed = edit(text.clone());
    assert_ne!(changed, text, "the edit changed nothing");
    Mdp::parse(&changed, &format!("{name}.toml")).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn an_mdp_with_a_third_container_runs_with_no_rust_change() {
    // One more state and one more action, in the file only: a release in location 3.
    let mdp = mdp_with("three-containers", |t| {
        t.replace(
            r#"  { id = "S10", name = "object released in location 2 after thinking" },"#,
            r#"  { id = "S10", name = "object released in location 2 after thinking" },
  { id = "S11", name = "object released in location 3" },"#,
        )
        .replace(
            r#"  { id = "a8", name = "restart", does = "restart" },"#,
            r#"  { id = "a8", name = "restart", does = "restart" },
  { id = "a9", name = "release-loc-3", does = "release", location = 3 },"#,
        )
        .replace(
            r#"  { from = "S10", action = "a8", to = "S0", p = 1.0 },"#,
            r#"  { from = "S10", action = "a8", to = "S0", p = 1.0 },
  { from = "S3", action = "a9", to = "S11", p = 0.98 }, { from = "S3", action = "a9", to = "S0", p = 0.02, on = "failed" },
  { from = "S11", action = "a8", to = "S0", p = 1.0 },"#,
        )
        // Thinking knows the third location too: recalling a release there is a thinking
        // state of its own, and every thinking state may release there.
        .replace(
            r#"  { id = "S11", name = "object released in location 3" },"#,
            r#"  { id = "S11", name = "object released in location 3" },
  { id = "S8C", name = "thinking: last released in location 3" },"#,
        )
        .replace(
            r#"{ from = "S3", action = "a5", to = "S8A", p = 0.49, on = "recalled:a7" },"#,
            r#"{ from = "S3", action = "a5", to = "S8A", p = 0.33, on = "recalled:a7" },
  { from = "S3", action = "a5", to = "S8C", p = 0.32, on = "recalled:a9" },
  { from = "S8C", action = "a6", to = "S9", p = 1.0 }, { from = "S8C", action = "a7", to = "S10", p = 1.0 },
  { from = "S8A", action = "a9", to = "S11", p = 1.0 }, { from = "S8B", action = "a9", to = "S11", p = 1.0 },"#,
        )
        .replace(
            r#"{ from = "S3", action = "a5", to = "S8B", p = 0.49,"#,
            r#"{ from = "S3", action = "a5", to = "S8B", p = 0.33,"#,
        )
    });
    let (_, sem, c) = world();
    let r = es2(
        &mdp,
        &sem,
        &c.decision,
        40,
        7,
        &mut |_| true,
        &mut text_ear,
        &|| false,
    )
    .unwrap();
    // The agent tried the new release and learned a value for it.
    assert!(
        r.learned
            .q
            .iter()
            .any(|(s, _, a, q)| s == "S3" && a == "release-loc-3" && *q != 0.0),
        "{:?}",
        r.learned
    );
    assert!(r.responses.iter().any(|x| x.action == "release-loc-3 @ S3"));
    // And it still learns to alternate: most of the last 20 releases are rewarded.
    let late = r.responses[20..].iter().filter(|x| x.success).count();
    assert!(late >= 14, "{late} of 20");
}

#[test]
fn one_replayed_trial_gives_the_q_values_worked_by_hand() {
    // Soar-RL's defaults (CRR used Soar 9.3's RL): learning rate 0.3, discount 0.9, Q from 0.
    // A whole trial of the task after "go": reach or sleep, then (after a reach) the release
    // decisions. Each decision is updated when the next is made (the target is the reward since
    // plus 0.9 times the best value of the next decision's state) and the last at the end.
    use robotd::decision::Skill;
    use robotd::decision::experiment::{Cue, Trial, World};
    let (mdp, sem, c) = world();
    let plan = Trial {
        cue: Cue::Go,
        given: Vec::new(),
        ends_after: vec![Skill::Release, Skill::Sleep],
    };
    let mut checked = 0;
    for seed in 0..40 {
        let mut w = World::new(&mdp, &sem, c.decision.clone(), seed).unwrap();
        let r = w.trial(&plan, &mut |_| true, &mut text_ear);
        if r.skills.iter().any(|(_, o)| o == "failed") {
            continue; // a process error: not the trial worked here
        }
        let q = |s: &str, heard: &str, a: &str| {
            w.q_entries()
                .iter()
                .find(|e| e.0 == s && e.1 == heard && e.2 == a)
                .map_or(0.0, |e| e.3)
        };
        let d: Vec<(&str, &str)> = r
            .decisions
            .iter()
            .map(|(s, a)| (s.as_str(), a.as_str()))
            .collect();
        match d.as_slice() {
            // Slept after "go": punished, -4, at once and terminal: 0.3 (-4) = -1.2.
            [("S6", "a3")] => {
                assert_eq!(r.words, ["stop"]);
                assert!((q("S6", "go", "sleep") + 1.2).abs() < 1e-12);
            }
            // Reached (+2), then released at once in location 2 (+2: the experimenter last saw
            // location 1): Q(S6|go, reach) = 0.3 (2 + 0.9 * 0) = 0.6 when the release is
            // chosen (Q(S3, .) all 0 then); Q(S3, release-loc-2) = 0.3 * 2 = 0.6.
            [("S6", "a2"), ("S3", "a7")] => {
                assert_eq!(r.words, ["great", "great"]);
                assert!((q("S6", "go", "reach") - 0.6).abs() < 1e-12);
                assert!((q("S3", "", "release-loc-2") - 0.6).abs() < 1e-12);
            }
            // ... or in location 1: punished, 0.3 (-4) = -1.2.
            [("S6", "a2"), ("S3", "a6")] => {
                assert_eq!(r.words, ["great", "stop"]);
                assert!((q("S6", "go", "reach") - 0.6).abs() < 1e-12);
                assert!((q("S3", "", "release-loc-1") + 1.2).abs() < 1e-12);
            }
            // Reached, thought first (nothing recalled: S8B), then released: think-remember
            // gets 0.3 (0 + 0.9 * 0) = 0; the release its reward.
            [("S6", "a2"), ("S3", "a5"), ("S8B", rel)] => {
                assert!((q("S6", "go", "reach") - 0.6).abs() < 1e-12);
                assert_eq!(q("S3", "", "think-remember"), 0.0);
                let (name, expect) = if *rel == "a7" {
                    ("release-loc-2", 0.6)
                } else {
                    ("release-loc-1", -1.2)
                };
                assert!((q("S8B", "", name) - expect).abs() < 1e-12, "{name}");
            }
            other => panic!("an unexpected trial: {other:?}"),
        }
        checked += 1;
    }
    assert!(checked >= 30, "{checked} clean trials");
}

#[test]
fn bad_mdps_name_the_file_and_key() {
    let d = common::data();
    let text = std::fs::read_to_string(d.tasks().join("mdp/crr-reach.toml")).unwrap();
    for (from, to, says) in [
        (
            r#"{ id = "a6", name = "release-loc-1", does = "release", location = 1 }"#,
            r#"{ id = "a6", name = "release-loc-1", does = "release" }"#,
            "action 'a6' releases: it needs a location",
        ),
        (
            r#"on = "recalled:a7""#,
            r#"on = "recalled:a99""#,
            "on = 'recalled:a99'",
        ),
        (
            r#"cues = ["wait", "go"]"#,
            r#"cues = []"#,
            "state 'S6' listens, but the file names no cues",
        ),
        (
            r#"{ state = "S3", action = "a5", label = "think-Remember" },"#,
            r#"{ state = "S3", action = "a5", label = "think-Remember" }, { state = "S4", action = "a5", label = "x" },"#,
            "action 'a5' is not available in state 'S4'",
        ),
        (
            r#"cues = ["wait", "go"]"#,
            "cues = [\"wait\", \"go\"]\nrewards = [{ state = \"S42\", positive = 1.0, negative = -1.0 }]",
            "unknown state (rewards[0]) 'S42'",
        ),
    ] {
        let bad = text.replace(from, to);
        assert_ne!(bad, text, "{from}");
        let e = Mdp::parse(&bad, "bad.toml").unwrap_err();
        assert!(e.starts_with("bad.toml: ") && e.contains(says), "{e}");
    }
}

/// #43: a run that starts from an earlier run's episodic memory recalls its own last release,
/// not the earlier run's. The episodes' clock went back to 1 in each run, so that until a run
/// had remembered as many releases as the one before it, "the most recent" was the earlier
/// run's, and the think-release decisions acted on a stale location.
#[test]
fn a_run_from_an_earlier_runs_memory_recalls_its_own_last_release() {
    use robotd::decision::Cognition;
    use robotd::memory::{Episode, EpisodicMemory};
    let (mdp, sem, c) = world();
    let mut mind = Cognition::new(mdp.clone(), sem, c.decision.clone(), 1);
    // The earlier run's memory: five releases, the last into location 2 (a7).
    let mut earlier = EpisodicMemory::new();
    for t in 1..=5 {
        earlier.record(Episode {
            time: t,
            state: std::collections::BTreeMap::from([("phase".into(), "release".into())]),
            action: if t % 2 == 0 { "a6" } else { "a7" }.into(),
            outcome: 2.0,
        });
    }
    mind.episodic = earlier;
    assert_eq!(mind.recall(), "recalled:a7");
    // This run reaches, grasps and releases into location 1 (a6), and is praised.
    mind.begin();
    for a in ["a0", "a1", "a2", "a4", "a6"] {
        mind.outcome(mdp.action(a).unwrap(), "done");
    }
    mind.feedback(Some("great"));
    assert_eq!(mind.recall(), "recalled:a6");
    let last = mind.episodic.episodes().last().unwrap();
    assert_eq!((last.action.as_str(), last.time), ("a6", 6));
}
