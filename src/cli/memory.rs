//! `robotd memory show|recall`: the procedural memory, and recall from a perceived scene.

use std::path::Path;

use clap::{Args, Subcommand};
use robotd::config::Config;
use robotd::memory::procedural::bind_object;
use robotd::memory::store::load_procedural;
use robotd::paths::DataRoot;
use robotd::task::load_task;

use super::{ConfigArgs, Context, Failure, bad_input};

/// Arguments of `robotd memory`.
#[derive(Debug, Args)]
pub struct MemoryArgs {
    #[command(subcommand)]
    pub command: MemoryCommand,
}

/// The subcommands of `robotd memory`.
#[derive(Debug, Subcommand)]
pub enum MemoryCommand {
    /// Print the procedural memory: F2 procedures with their weights, F3 tasks with their order.
    Show {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Perceive a task's scene and recall the most adequate task and its procedures.
    Recall {
        /// The task whose scene is perceived.
        #[arg(long)]
        task: String,
        /// Seed of the objects' placement.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `robotd memory`.
pub fn run(ctx: &Context, a: &MemoryArgs) -> Result<u8, Failure> {
    match &a.command {
        MemoryCommand::Show { cfg, json } => show(&cfg.load()?, &ctx.state, *json),
        MemoryCommand::Recall {
            task,
            seed,
            cfg,
            json,
        } => recall(&cfg.load()?, &ctx.data, &ctx.state, task, *seed, *json),
    }
}

/// `robotd memory show`.
fn show(config: &Config, state: &Path, json: bool) -> Result<u8, Failure> {
    let memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    if json {
        let procs: Vec<_> = (0..memory.f2().len())
            .map(|j| serde_json::json!({ "procedure": memory.procedure(j), "weights": memory.f2().node(j) }))
            .collect();
        outln!(
            "{}",
            serde_json::json!({ "procedures": procs, "tasks": memory.tasks() })
        );
        return Ok(0);
    }
    outln!("F2 procedures ({}):", memory.f2().len());
    for j in 0..memory.f2().len() {
        let p = memory.procedure(j);
        let w = memory.f2().node(j);
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        outln!("  F2 {j:>3}: {} {} -> {}", p.action, p.moving, p.aimed);
        outln!("          relative position w = [{}]", fmt(&w[2]));
        outln!("          inclination w       = [{}]", fmt(&w[3]));
    }
    outln!("F3 tasks ({}):", memory.tasks().len());
    for (i, t) in memory.tasks().iter().enumerate() {
        let seq: Vec<String> = t
            .sequence
            .iter()
            .map(|&j| format!("{} ({j})", memory.procedure(j).action))
            .collect();
        outln!("  F3 {i}: {} : {}", t.names.join(", "), seq.join(" -> "));
    }
    Ok(0)
}

/// `robotd memory recall --task T`: the task's scene (objects placed with the seed) seen
/// through Mybot-KSR's head camera from in front of the table, perceived (table plane, objects,
/// CNN classes), and the most adequate task recalled from the classes seen.
fn recall(
    config: &Config,
    data: &DataRoot,
    state: &Path,
    task: &str,
    seed: u64,
    json: bool,
) -> Result<u8, Failure> {
    let memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    if memory.tasks().is_empty() {
        return Err(Failure {
            code: super::EXIT_TASK_FAILED,
            message: format!(
                "the procedural memory in {} holds no task, so nothing can be recalled; \
                 `robotd learn` teaches it the tasks' demonstrations",
                state.display()
            ),
        });
    }
    let t = load_task(&data.tasks(), task).map_err(bad_input)?;
    let perceived = perceive(config, data, &t, seed)?;
    let mut classes: Vec<&str> = perceived.iter().map(|(c, _)| c.as_str()).collect();
    classes.sort_unstable();
    classes.dedup();
    let r = memory.recall(&classes);
    if json {
        outln!(
            "{}",
            serde_json::json!({ "perceived": perceived, "recall": r })
        );
    } else {
        outln!(
            "perceived through the head camera: {}",
            if classes.is_empty() {
                "nothing".to_string()
            } else {
                classes.join(", ")
            }
        );
        match &r {
            Some(r) => {
                outln!(
                    "recalled task: {} (F3 {}, T = {:.3})",
                    r.task,
                    r.task_node,
                    r.choice
                );
                for (i, p) in r.procedures.iter().enumerate() {
                    let om = bind_object(p.moving, &r.instances, &classes)
                        .unwrap_or_else(|e| format!("{} ({e})", p.moving));
                    outln!(
                        "  {}. {} the {} ({} the {})",
                        i + 1,
                        p.action,
                        om,
                        if p.action == "grasp" { "for" } else { "toward" },
                        p.aimed
                    );
                }
            }
            None => outln!("no task in memory fits what is perceived"),
        }
    }
    Ok(if r.is_some() {
        0
    } else {
        super::EXIT_TASK_FAILED
    })
}

/// [`robotd::run::glance::glance`], with the configured CNN.
fn perceive(
    config: &Config,
    data: &DataRoot,
    task: &robotd::task::TaskSpec,
    seed: u64,
) -> Result<Vec<(String, [f64; 3])>, Failure> {
    use robotd::run::glance::{GlanceError, glance};
    let model = config.perception.cnn.model_path(data.path());
    let mut classifier = robotd::perception::cnn::Classifier::load(&model).map_err(bad_input)?;
    glance(config, data, task, seed, &mut classifier).map_err(|e| match e {
        GlanceError::Input(why) => bad_input(why),
        e @ GlanceError::NoTable(_) => super::task_failed(e.to_string()),
    })
}
