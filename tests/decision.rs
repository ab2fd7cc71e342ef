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
    let seeds = 20;
    for seed in 0..seeds {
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
        late_thinking += r.responses[10..].iter().filter(|x| x.thought).count();
        late_success += r.responses[10..].iter().filter(|x| x.success).count();
        if seed == 0 {
            for (name, f, q) in &r.rows {
                println!("{name:<24} {f:>3} {q:>8.4}");
            }
        }
    }
    let think_rate = late_thinking as f64 / (10 * seeds) as f64;
    let success_rate = late_success as f64 / (10 * seeds) as f64;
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
