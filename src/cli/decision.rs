//! `robotd decision show`: the Q-table CRR's decision layer learned in the last experiment.

use std::path::Path;

use clap::{Args, Subcommand};

use super::{Context, Failure, bad_input, print_json};
use robotd::decision::store::{QTableFile, q_table_path};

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
    let table = QTableFile::load(&p).map_err(|e| {
        bad_input(format!(
            "{e} (run robotd experiment crr-es1 or crr-es2, or robotd run --task crr-reach, first)"
        ))
    })?;
    if json {
        print_json(&table)?;
        return Ok(0);
    }
    outln!("Q-table learned in {} ({}):", table.experiment, p.display());
    for e in &table.entries {
        outln!(
            "  {:<4} {:<5} {:<15} {:>9.4}",
            e.state,
            e.heard,
            e.action,
            e.q
        );
    }
    Ok(0)
}
