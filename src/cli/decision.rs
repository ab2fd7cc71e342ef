//! `robotd experiment crr-es1|crr-es2` and `robotd decision show`.

use std::path::{Path, PathBuf};

use robotd::config::Config;
use robotd::decision::Mdp;
use robotd::decision::experiment::{Ear, QEntry, es1, es2, text_ear};
use robotd::hardware::{Voice, speak};
use robotd::memory::SemanticMemory;
use robotd::paths::DataRoot;
use robotd::perception::speech::Recognizer;

use super::{Failure, bad_input};

/// Decides whether the reach numbered by its argument reached the object.
type BoxedReacher = Box<dyn FnMut(u64) -> bool>;

const FORMAT: &str = "robotd-q-table";

fn q_path(state: &Path) -> PathBuf {
    state.join("decision").join("q-table.json")
}

/// What both experiments need: the MDP, the stimuli and how a reach is decided.
fn prepare(
    data: &DataRoot,
    config: &Config,
    seed: u64,
    responses: usize,
    embodied: bool,
) -> Result<(Mdp, SemanticMemory, BoxedReacher), Failure> {
    if responses == 0 {
        return Err(bad_input("--responses: at least 1"));
    }
    let (mdp, sem) = load(data)?;
    Ok((mdp, sem, reacher(data, config, seed, embodied)?))
}

fn load(data: &DataRoot) -> Result<(Mdp, SemanticMemory), Failure> {
    let mdp = Mdp::load(&data.tasks().join("mdp/crr-reach.toml")).map_err(bad_input)?;
    let sem =
        SemanticMemory::load(&data.tasks().join("memory/crr-stimuli.toml")).map_err(bad_input)?;
    Ok((mdp, sem))
}

fn save(state: &Path, learned: &[QEntry], experiment: &str) -> Result<PathBuf, Failure> {
    let entries: Vec<_> = learned
        .iter()
        .map(|(s, c, a, q)| serde_json::json!({ "state": s, "heard": c, "action": a, "q": q }))
        .collect();
    let v = serde_json::json!({ "format": FORMAT, "version": 1, "experiment": experiment, "entries": entries });
    let p = q_path(state);
    robotd::persist::write_atomic(&p, serde_json::to_vec_pretty(&v).expect("json").as_slice())
        .map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
    Ok(p)
}

/// How a reach is decided: the decision layer alone (always reached), or the TX-40's visual
/// servo reaching an object placed by the seed.
fn reacher(
    data: &DataRoot,
    config: &Config,
    seed: u64,
    embodied: bool,
) -> Result<BoxedReacher, Failure> {
    if !embodied {
        return Ok(Box::new(|_| true));
    }
    Ok(Box::new(embodied_reacher(data, config, seed)?))
}

/// A reacher that asks the TX-40's visual servo to reach an object placed by the seed.
fn embodied_reacher(
    data: &DataRoot,
    config: &Config,
    seed: u64,
) -> Result<impl FnMut(u64) -> bool + 'static, Failure> {
    use robotd::crr::servo::{ServoSettings, reach_setup, run};
    let spec = robotd::robot::load_robot(&data.robots(), "tx40").map_err(bad_input)?;
    let config = config.clone();
    Ok(move |t: u64| {
        let Ok(r) = reach_setup(
            &spec,
            &config,
            seed.wrapping_mul(1000).wrapping_add(t),
            config.visuomotor.binning,
        ) else {
            return false;
        };
        let settings = ServoSettings {
            lambda: 1.0,
            scheme: robotd::visuomotor::InteractionScheme::Current,
            joint_limits: None,
            duration_s: 6.0,
        };
        run(&spec, &config, &r.q0, &r.vision, &r.desired, &settings)
            .is_ok_and(|out| out.reached(spec.camera.fx, config.visuomotor.tolerance_px))
    })
}

/// `robotd experiment crr-es1`.
pub fn crr_es1(
    data: &DataRoot,
    config: &Config,
    state: &Path,
    o: &EsOptions,
) -> Result<u8, Failure> {
    let EsOptions {
        seed,
        responses,
        embodied,
        speech,
        json,
    } = *o;
    let (mdp, sem, mut reach) = prepare(data, config, seed, responses, embodied)?;
    let mut ear = ear(config, speech)?;
    let (cases, learned) = es1(
        &mdp,
        &sem,
        &config.decision,
        responses,
        seed,
        &mut *reach,
        &mut *ear,
    )
    .map_err(bad_input)?;
    save(state, &learned, "crr-es1")?;
    if json {
        println!(
            "{}",
            serde_json::json!({ "experiment": "crr-es1", "embodied": embodied, "responses": responses, "cases": cases })
        );
    } else {
        println!(
            "ES1 (Table 2.1), {responses} responses per case, no prior knowledge{}:",
            if embodied { ", TX-40 in the loop" } else { "" }
        );
        println!(
            "{:<5} {:>5} {:>6} {:>5} {:>6}",
            "Test", "RL-S", "RL-C", "R-S", "R-C"
        );
        for c in &cases {
            println!(
                "{:<5} {:>5} {:>6.2} {:>5} {:>6.2}",
                c.case, c.rl_successes, c.rl_rate, c.random_successes, c.random_rate
            );
        }
    }
    Ok(0)
}

/// The options both CRR experiments take.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct EsOptions {
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Responses (ES1: per case).
    #[arg(long, default_value_t = 20)]
    pub responses: usize,
    /// Reach with the TX-40's visual servo in the loop, on its rendered camera (ES2: before
    /// each release); a failed reach is punished.
    #[arg(long)]
    pub embodied: bool,
    /// The experimenter speaks (espeak-ng) and the robot listens (pocketsphinx) instead of
    /// passing words as text.
    #[arg(long)]
    pub speech: bool,
    /// Print JSON (ES1: key `cases`).
    #[arg(long)]
    pub json: bool,
}

/// How the robot hears the experimenter: the words themselves, or (`speech`) each word spoken
/// by the simulated experimenter's voice (espeak-ng) and recognised by pocketsphinx (once per
/// word: the voice is deterministic).
fn ear(config: &Config, speech: bool) -> Result<Box<Ear<'static>>, Failure> {
    if !speech {
        return Ok(Box::new(text_ear));
    }
    let rec = Recognizer::new(&config.perception.speech).map_err(bad_input)?;
    let voice = Voice::default();
    // The voice must work before the experiment starts; a failure later is a word unheard.
    speak("go", &voice).map_err(bad_input)?;
    let mut heard: std::collections::HashMap<String, Option<String>> = Default::default();
    Ok(Box::new(move |w: &str| {
        heard
            .entry(w.to_owned())
            .or_insert_with(|| {
                let h = speak(w, &voice)
                    .map_err(|e| e.to_string())
                    .and_then(|s| rec.recognize(&s).map_err(|e| e.to_string()));
                match h {
                    Ok(Some(h)) if h.cue == w => Some(h.cue),
                    Ok(h) => {
                        let h = h.map(|h| h.cue);
                        tracing::warn!("the experimenter said '{w}'; the robot heard {h:?}");
                        h
                    }
                    Err(e) => {
                        tracing::warn!("the experimenter said '{w}' but it was not heard: {e}");
                        None
                    }
                }
            })
            .clone()
    }))
}

/// `robotd experiment crr-es2`.
pub fn crr_es2(
    data: &DataRoot,
    config: &Config,
    state: &Path,
    o: &EsOptions,
) -> Result<u8, Failure> {
    let EsOptions {
        seed,
        responses,
        embodied,
        speech,
        json,
    } = *o;
    let (mdp, sem, mut reach) = prepare(data, config, seed, responses, embodied)?;
    let mut ear = ear(config, speech)?;
    let r = es2(
        &mdp,
        &sem,
        &config.decision,
        responses,
        seed,
        &mut *reach,
        &mut *ear,
    )
    .map_err(bad_input)?;
    save(state, &r.learned, "crr-es2")?;
    if json {
        let rows: Vec<_> = r
            .rows
            .iter()
            .map(|(a, f, q)| serde_json::json!({ "action": a, "frequency": f, "q": q }))
            .collect();
        println!(
            "{}",
            serde_json::json!({ "experiment": "crr-es2", "embodied": embodied, "responses": responses, "actions": rows })
        );
    } else {
        println!(
            "ES2 (Table 2.2), {responses} responses, no prior knowledge{}:",
            if embodied {
                ", TX-40 reaching in the loop"
            } else {
                ""
            }
        );
        println!("{:<24} {:>9} {:>9}", "Action", "Frequency", "Q-value");
        for (a, f, q) in &r.rows {
            println!("{a:<24} {f:>9} {q:>9.4}");
        }
    }
    Ok(0)
}

/// `robotd decision show`.
pub fn show(state: &Path, json: bool) -> Result<u8, Failure> {
    let p = q_path(state);
    let bytes = std::fs::read(&p).map_err(|e| {
        bad_input(format!(
            "{}: {e} (run robotd experiment crr-es1 or crr-es2 first)",
            p.display()
        ))
    })?;
    let v: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
    if v["format"] != FORMAT {
        return Err(bad_input(format!("{}: not a Q-table file", p.display())));
    }
    if json {
        println!("{v}");
        return Ok(0);
    }
    println!(
        "Q-table learned in {} ({}):",
        v["experiment"].as_str().unwrap_or("?"),
        p.display()
    );
    for e in v["entries"].as_array().into_iter().flatten() {
        println!(
            "  {:<4} {:<5} {:<15} {:>9.4}",
            e["state"].as_str().unwrap_or(""),
            e["heard"].as_str().unwrap_or(""),
            e["action"].as_str().unwrap_or(""),
            e["q"].as_f64().unwrap_or(f64::NAN)
        );
    }
    Ok(0)
}
