//! `robotd tasks`: the tasks in the data root, and which parts each needs.

use clap::Args;
use robotd::task::{available_tasks, load_task};

use super::{Context, Failure, bad_input, print_json};

/// Arguments of `robotd tasks`.
#[derive(Debug, Args)]
pub struct TasksArgs {
    /// Print JSON: an array of tasks on one line.
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd tasks`.
pub fn run(ctx: &Context, a: &TasksArgs) -> Result<u8, Failure> {
    let data = &ctx.data;
    let mut rows = Vec::new();
    for name in available_tasks(&data.tasks()) {
        let t = load_task(&data.tasks(), &name).map_err(bad_input)?;
        let missing: Vec<&str> = t.missing_parts().iter().map(|p| p.name()).collect();
        rows.push(serde_json::json!({
            "name": t.name,
            "robots": t.robots,
            "needs": t.needs.iter().map(|p| p.name()).collect::<Vec<_>>(),
            "not_built": missing,
            "runnable_to_success": missing.is_empty() && t.known_gap.is_none(),
            "known_gap": t.known_gap,
            "duration_s": t.duration_s,
            "description": t.description,
        }));
    }
    if rows.is_empty() {
        return Err(bad_input(format!(
            "no tasks in {} (set --data or ROBOTD_DATA)",
            data.tasks().display()
        )));
    }
    if a.json {
        print_json(&rows)?;
    } else {
        outln!(
            "{:<14} {:<18} {:<14} description",
            "task",
            "robots",
            "end to end"
        );
        for r in rows {
            let robots: Vec<&str> = r["robots"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_str())
                .collect();
            let not_built: Vec<&str> = r["not_built"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_str())
                .collect();
            let gap = r["known_gap"].as_str();
            outln!(
                "{:<14} {:<18} {:<14} {}",
                r["name"].as_str().unwrap_or(""),
                robots.join(","),
                match (not_built.is_empty(), gap) {
                    (true, None) => "yes",
                    (true, Some(_)) => "not yet",
                    (false, _) => "not built",
                },
                r["description"].as_str().unwrap_or("")
            );
            if !not_built.is_empty() {
                outln!(
                    "{:<33} needs what is not built yet: {}",
                    "",
                    not_built.join(", ")
                );
            }
            if let Some(g) = gap {
                outln!("{:<33} not yet: {g}", "");
            }
        }
    }
    Ok(0)
}
