//! `robotd learn`: tasks learned from their demonstrations into the procedural memory (iOA's
//! fusion ART, F1-F2-F3), persisted in the state directory.

use clap::Args;
use robotd::memory::demo::load_demonstration;
use robotd::memory::store::{load_procedural, save_procedural};
use robotd::task::{available_tasks, load_task};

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
    let (data, state, task, json) = (&ctx.data, &ctx.state, a.task.as_deref(), a.json);
    let _held = ctx.hold_state()?;
    let names: Vec<String> = match task {
        Some(t) => vec![t.to_owned()],
        // Every task file is read: one that does not load is an error naming it, not a task
        // quietly left out.
        None => {
            let mut with_demo = Vec::new();
            for n in available_tasks(&data.tasks()) {
                let t = load_task(&data.tasks(), &n).map_err(bad_input)?;
                if t.demonstration.is_some() {
                    with_demo.push(n);
                }
            }
            with_demo
        }
    };
    let mut memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    let mut reports = Vec::new();
    for name in &names {
        let t = load_task(&data.tasks(), name).map_err(bad_input)?;
        let path = t.demonstration.ok_or_else(|| {
            bad_input(format!(
                "task '{name}' has no demonstration (add demonstration = \"demos/{name}.csv\")"
            ))
        })?;
        let demo = load_demonstration(&path).map_err(bad_input)?;
        let r = memory
            .learn(name, &demo)
            .map_err(|e| bad_input(format!("{name}: {e}")))?;
        tracing::info!(
            "learned '{name}': {} situations, task node {}",
            r.situations,
            r.task_node
        );
        reports.push((name.clone(), r));
    }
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
