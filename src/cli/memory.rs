//! `robotd memory show|recall`: the procedural memory, and recall from a perceived scene.

use std::path::Path;

use clap::{Args, Subcommand};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robotd::config::Config;
use robotd::memory::procedural::memory_object;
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
        println!(
            "{}",
            serde_json::json!({ "procedures": procs, "tasks": memory.tasks() })
        );
        return Ok(0);
    }
    println!("F2 procedures ({}):", memory.f2().len());
    for j in 0..memory.f2().len() {
        let p = memory.procedure(j);
        let w = memory.f2().node(j);
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        println!("  F2 {j:>3}: {} {} -> {}", p.action, p.moving, p.aimed);
        println!("          relative position w = [{}]", fmt(&w[2]));
        println!("          inclination w       = [{}]", fmt(&w[3]));
    }
    println!("F3 tasks ({}):", memory.tasks().len());
    for (i, t) in memory.tasks().iter().enumerate() {
        let seq: Vec<String> = t
            .sequence
            .iter()
            .map(|&j| format!("{} ({j})", memory.procedure(j).action))
            .collect();
        println!("  F3 {i}: {} : {}", t.names.join(", "), seq.join(" -> "));
    }
    Ok(0)
}

/// `robotd memory recall --task T`: perceives the task's scene (objects placed with the seed)
/// and recalls the most adequate task and its procedures.
fn recall(
    config: &Config,
    data: &DataRoot,
    state: &Path,
    task: &str,
    seed: u64,
    json: bool,
) -> Result<u8, Failure> {
    let memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    let t = load_task(&data.tasks(), task).map_err(bad_input)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // Until perception exists, the scene's objects are what is perceived (placement drawn from
    // the seed as the simulation places them).
    let perceived: Vec<(String, [f64; 3])> = t
        .scene
        .objects
        .iter()
        .map(|o| {
            let j = o.jitter;
            let (dx, dy) = if j > 0.0 {
                (rng.random_range(-j..=j), rng.random_range(-j..=j))
            } else {
                (0.0, 0.0)
            };
            (
                o.class.clone(),
                [o.position[0] + dx, o.position[1] + dy, o.position[2]],
            )
        })
        .collect();
    let classes: Vec<&str> = perceived.iter().map(|(c, _)| c.as_str()).collect();
    let r = memory.recall(&classes);
    if json {
        println!(
            "{}",
            serde_json::json!({ "perceived": perceived, "recall": r })
        );
    } else {
        let objs: Vec<String> = classes
            .iter()
            .map(|c| memory_object(c).to_string())
            .collect();
        println!("perceived: {}", objs.join(", "));
        match &r {
            Some(r) => {
                println!(
                    "recalled task: {} (F3 {}, T = {:.3})",
                    r.task, r.task_node, r.choice
                );
                for (i, p) in r.procedures.iter().enumerate() {
                    println!(
                        "  {}. {} the {} ({} the {})",
                        i + 1,
                        p.action,
                        p.moving,
                        if p.action == "grasp" { "for" } else { "toward" },
                        p.aimed
                    );
                }
            }
            None => println!("no task in memory fits what is perceived"),
        }
    }
    Ok(if r.is_some() {
        0
    } else {
        super::EXIT_TASK_FAILED
    })
}
