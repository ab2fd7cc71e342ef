//! `robotd decision show`: the Q-table CRR's decision layer learned in the last experiment.

use std::path::Path;

use clap::{Args, Subcommand};

use super::state::{Q_TABLE_FORMAT, q_table_path};
use super::{Context, Failure, bad_input};

/// Arguments of `robotd decision`.
#[derive(Debug, Args)]
pub struct DecisionArgs {
    #[command(subcommand)]
    pub command: DecisionCommand,
}

/// The subcommands of `robotd decision`.
#[derive(Debug, Subcommand)]
pub enum DecisionCommand {
    /// Print the Q-table the last experiment learned.
    Show {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `robotd decision`.
pub fn run(ctx: &Context, a: &DecisionArgs) -> Result<u8, Failure> {
    match &a.command {
        DecisionCommand::Show { json } => show(&ctx.state, *json),
    }
}

/// `robotd decision show`.
fn show(state: &Path, json: bool) -> Result<u8, Failure> {
    let p = q_table_path(state);
    let bytes = robotd::persist::read_bytes(&p).map_err(|e| {
        bad_input(format!(
            "{}: {e} (run robotd experiment crr-es1 or crr-es2 first)",
            p.display()
        ))
    })?;
    let v: serde_json::Value =
        serde_json::from_slice(&bytes).map_err(|e| bad_input(format!("{}: {e}", p.display())))?;
    if v["format"] != Q_TABLE_FORMAT {
        return Err(bad_input(format!("{}: not a Q-table file", p.display())));
    }
    if json {
        outln!("{v}");
        return Ok(0);
    }
    outln!(
        "Q-table learned in {} ({}):",
        v["experiment"].as_str().unwrap_or("?"),
        p.display()
    );
    for e in v["entries"].as_array().into_iter().flatten() {
        outln!(
            "  {:<4} {:<5} {:<15} {:>9.4}",
            e["state"].as_str().unwrap_or(""),
            e["heard"].as_str().unwrap_or(""),
            e["action"].as_str().unwrap_or(""),
            e["q"].as_f64().unwrap_or(f64::NAN)
        );
    }
    Ok(0)
}
