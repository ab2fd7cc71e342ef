//! `robotd experiment crr-es1|crr-es2`: CRR's experiments, ES1 (when to reach, Table 2.1) and
//! ES2 (where to release, Table 2.2); the Q-table learned goes to the state directory.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use robotd::config::Config;
use robotd::decision::LearnedTable;
use robotd::decision::Mdp;
use robotd::decision::experiment::{Ear, es1, es2, text_ear};
use robotd::hardware::{Voice, speak};
use robotd::memory::SemanticMemory;
use robotd::paths::DataRoot;
use robotd::perception::speech::Recognizer;
use robotd::robot::{Architecture, RobotSpec};
use robotd::runtime::signal::Interrupt;

use super::{ConfigArgs, Context, Failure, bad_input};

/// Arguments of `robotd experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    #[command(subcommand)]
    pub command: ExperimentCommand,
}

/// The subcommands of `robotd experiment`.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// ES1: five cue orders C1-C5, each under the RL policy and a random one, from no prior
    /// knowledge; prints Table 2.1.
    #[command(name = "crr-es1")]
    CrrEs1 {
        #[command(flatten)]
        opts: EsOptions,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// ES2: the object grasped, learn where to release it; prints Table 2.2.
    #[command(name = "crr-es2")]
    CrrEs2 {
        #[command(flatten)]
        opts: EsOptions,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
}

/// Runs `robotd experiment`.
pub fn run(ctx: &Context, a: &ExperimentArgs) -> Result<u8, Failure> {
    match &a.command {
        ExperimentCommand::CrrEs1 { opts, cfg } => crr_es1(ctx, &cfg.load()?, opts),
        ExperimentCommand::CrrEs2 { opts, cfg } => crr_es2(ctx, &cfg.load()?, opts),
    }
}

/// Decides whether the reach numbered by its argument reached the object.
type BoxedReacher = Box<dyn FnMut(u64) -> bool>;

/// What both experiments need: the MDP, the stimuli and how a reach is decided.
fn prepare(
    ctx: &Context,
    config: &Config,
    o: &EsOptions,
    interrupt: &Interrupt,
) -> Result<(Mdp, SemanticMemory, BoxedReacher), Failure> {
    if o.responses == 0 {
        return Err(bad_input("--responses: at least 1"));
    }
    let (mdp, sem) = load(&ctx.data)?;
    Ok((mdp, sem, reacher(ctx, config, o, interrupt)?))
}

fn load(data: &DataRoot) -> Result<(Mdp, SemanticMemory), Failure> {
    let mdp = Mdp::load(&data.tasks().join("mdp/crr-reach.toml")).map_err(bad_input)?;
    let sem =
        SemanticMemory::load(&data.tasks().join("memory/crr-stimuli.toml")).map_err(bad_input)?;
    Ok((mdp, sem))
}

/// Exit 0, or 128 + the signal that stopped `experiment` (after the response of ES2 or the case
/// of ES1 under way) after `done`, saying so.
fn stopped(interrupt: &Interrupt, experiment: &str, done: &str) -> Result<u8, Failure> {
    Ok(interrupt.signal().map_or(0, |sig| {
        super::stopped_by(
            &format!("experiment {experiment}"),
            sig,
            &format!("after {done}; what it learned is saved"),
        )
    }))
}

fn save(state: &Path, learned: &LearnedTable, experiment: &str) -> Result<PathBuf, Failure> {
    robotd::decision::store::save_q_table(state, learned, experiment).map_err(bad_input)
}

/// How a reach is decided: the decision layer alone (always reached), or the TX-40's visual
/// servo reaching an object placed by the seed.
fn reacher(
    ctx: &Context,
    config: &Config,
    o: &EsOptions,
    interrupt: &Interrupt,
) -> Result<BoxedReacher, Failure> {
    if !o.embodied {
        return Ok(Box::new(|_| true));
    }
    let spec = ctx.robot(o.robot.as_deref(), Architecture::Crr)?;
    Ok(Box::new(embodied_reacher(
        spec,
        config,
        o.seed,
        interrupt.clone(),
    )))
}

/// A reacher that asks the TX-40's visual servo to reach an object placed by the seed. A signal
/// ends the reach under way at once (it counts as not reached, and the experiment stops after
/// that response).
fn embodied_reacher(
    spec: RobotSpec,
    config: &Config,
    seed: u64,
    interrupt: Interrupt,
) -> impl FnMut(u64) -> bool + 'static {
    use robotd::crr::servo::{ServoSettings, reach_setup, run_until};
    robotd::run::builtin::announce("experiment --embodied", "reach");
    let config = config.clone();
    move |t: u64| {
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
        run_until(
            &spec, &config, &r.q0, &r.vision, &r.desired, &settings, &interrupt,
        )
        .is_ok_and(|out| out.reached(spec.camera.fx, config.visuomotor.tolerance_px))
    }
}

/// `robotd experiment crr-es1`.
fn crr_es1(ctx: &Context, config: &Config, o: &EsOptions) -> Result<u8, Failure> {
    let state = &ctx.state;
    let _held = ctx.hold_state()?;
    let (seed, responses, embodied, speech, json) =
        (o.seed, o.responses, o.embodied, o.speech, o.json);
    let interrupt = super::interrupt()?;
    let (mdp, sem, mut reach) = prepare(ctx, config, o, &interrupt)?;
    let mut ear = ear(config, speech)?;
    let (cases, learned) = es1(
        &mdp,
        &sem,
        &config.decision,
        responses,
        seed,
        &mut *reach,
        &mut *ear,
        &|| interrupt.signal().is_some(),
    )
    .map_err(bad_input)?;
    // What was learned before a signal is saved as well.
    save(state, &learned, "crr-es1")?;
    if json {
        outln!(
            "{}",
            serde_json::json!({ "experiment": "crr-es1", "embodied": embodied, "responses": responses, "cases": cases })
        );
    } else {
        outln!(
            "ES1 (Table 2.1), {responses} responses per case, no prior knowledge{}:",
            if embodied { ", TX-40 in the loop" } else { "" }
        );
        outln!(
            "{:<5} {:>5} {:>6} {:>5} {:>6}",
            "Test",
            "RL-S",
            "RL-C",
            "R-S",
            "R-C"
        );
        for c in &cases {
            outln!(
                "{:<5} {:>5} {:>6.2} {:>5} {:>6.2}",
                c.case,
                c.rl_successes,
                c.rl_rate,
                c.random_successes,
                c.random_rate
            );
        }
    }
    stopped(
        &interrupt,
        "crr-es1",
        &format!("{} of 5 cases", cases.len()),
    )
}

/// The options both CRR experiments take.
#[derive(Debug, Clone, clap::Args)]
pub struct EsOptions {
    /// The arm that reaches with --embodied (default: the robot of the crr pipeline).
    #[arg(long)]
    pub robot: Option<String>,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Responses (ES1: per case), 1 to 1,000,000.
    #[arg(long, default_value_t = 20, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1_000_000))]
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
fn crr_es2(ctx: &Context, config: &Config, o: &EsOptions) -> Result<u8, Failure> {
    let state = &ctx.state;
    let _held = ctx.hold_state()?;
    let (seed, responses, embodied, speech, json) =
        (o.seed, o.responses, o.embodied, o.speech, o.json);
    let interrupt = super::interrupt()?;
    let (mdp, sem, mut reach) = prepare(ctx, config, o, &interrupt)?;
    let mut ear = ear(config, speech)?;
    let r = es2(
        &mdp,
        &sem,
        &config.decision,
        responses,
        seed,
        &mut *reach,
        &mut *ear,
        &|| interrupt.signal().is_some(),
    )
    .map_err(bad_input)?;
    save(state, &r.learned, "crr-es2")?;
    let responses = r.responses.len();
    if json {
        let rows: Vec<_> = r
            .rows
            .iter()
            .map(|(a, f, q)| serde_json::json!({ "action": a, "frequency": f, "q": q }))
            .collect();
        outln!(
            "{}",
            serde_json::json!({ "experiment": "crr-es2", "embodied": embodied, "responses": responses, "actions": rows })
        );
    } else {
        outln!(
            "ES2 (Table 2.2), {responses} responses, no prior knowledge{}:",
            if embodied {
                ", TX-40 reaching in the loop"
            } else {
                ""
            }
        );
        outln!("{:<24} {:>9} {:>9}", "Action", "Frequency", "Q-value");
        for (a, f, q) in &r.rows {
            outln!("{a:<24} {f:>9} {q:>9.4}");
        }
    }
    stopped(&interrupt, "crr-es2", &format!("{responses} responses"))
}
