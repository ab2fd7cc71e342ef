//! `robotd learn`: tasks learned from their demonstrations into the procedural memory (iOA's
//! fusion ART, F1-F2-F3), persisted in the state directory.

use clap::Args;
use robotd::memory::store::{load_procedural, save_procedural};
use robotd::run::lessons::{learn_demonstrations, tasks_with_demonstrations};

use super::{ConfigArgs, Context, Failure, bad_input};

/// Arguments of `robotd learn`.
#[derive(Debug, Args)]
pub struct LearnArgs {
    /// The task to learn (default: every task that has a demonstration).
    #[arg(long)]
    pub task: Option<String>,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd learn --task T` (or every task with a demonstration).
pub fn run(ctx: &Context, a: &LearnArgs) -> Result<u8, Failure> {
    let config = &a.cfg.load()?;
    let (data, state, json) = (&ctx.data, &ctx.state, a.json);
    let _held = ctx.hold_state()?;
    let names: Vec<String> = match &a.task {
        Some(t) => vec![t.clone()],
        None => tasks_with_demonstrations(data).map_err(bad_input)?,
    };
    let mut memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    let lessons = learn_demonstrations(data, &names, &mut memory).map_err(bad_input)?;
    for l in &lessons {
        tracing::info!(
            "learned '{}': {} situations, task node {}",
            l.task,
            l.report.situations,
            l.report.task_node
        );
    }
    let reports: Vec<(String, robotd::memory::procedural::LearnReport)> =
        lessons.into_iter().map(|l| (l.task, l.report)).collect();
    let saved = save_procedural(state, &memory).map_err(|e| Failure {
        code: super::EXIT_BAD_INPUT,
        message: e,
    })?;
    if json {
        let v: Vec<_> = reports
            .iter()
            .map(|(n, r)| {
                serde_json::json!({
                    "task": n,
                    "task_node": r.task_node,
                    "new_task": r.new_task,
                    "sequence": r.sequence.iter().map(|&j| memory.procedure(j)).collect::<Vec<_>>(),
                    "new_procedures": r.new_procedures,
                    "situations": r.situations,
                })
            })
            .collect();
        outln!(
            "{}",
            serde_json::json!({ "learned": v, "procedures": memory.f2().len(), "tasks": memory.tasks().len(), "saved": saved })
        );
    } else {
        for (n, r) in &reports {
            let seq: Vec<String> = r
                .sequence
                .iter()
                .map(|&j| {
                    let p = memory.procedure(j);
                    format!("{} {} -> {} (F2 {j})", p.action, p.moving, p.aimed)
                })
                .collect();
            outln!(
                "{n}: {} situations -> task node F3 {}{}; {} new procedures; sequence: {}",
                r.situations,
                r.task_node,
                if r.new_task { " (new)" } else { "" },
                r.new_procedures,
                seq.join(", ")
            );
        }
        outln!(
            "memory: {} procedures, {} tasks; saved to {}",
            memory.f2().len(),
            memory.tasks().len(),
            saved.display()
        );
    }
    Ok(0)
}
