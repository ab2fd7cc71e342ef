//! The command line's subcommands, one file each with its own arguments.

pub mod decision;
pub mod demo;
pub mod graph;
pub mod memory;
pub mod perception;
pub mod plan;
pub mod reasoning;
pub mod run;
pub mod servo;
pub mod walk;

use std::path::PathBuf;

/// The configuration layers on top of config/default.toml.
#[derive(clap::Args, Debug)]
pub struct ConfigArgs {
    /// A TOML file with any subset of config/default.toml's keys.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one key, e.g. --set can.deadline_cycles=5 (repeatable; applied after --config).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

impl ConfigArgs {
    /// The configuration these layers give.
    pub fn load(&self) -> Result<robotd::config::Config, Failure> {
        robotd::config::Config::load(self.config.as_deref(), &self.sets)
            .map_err(|e| bad_input(format!("configuration: {e}")))
    }
}

/// A failure with its exit code; printed as `error: <what>: <why>`.
pub struct Failure {
    /// Exit code.
    pub code: u8,
    /// What went wrong.
    pub message: String,
}

/// Exit code for bad input (a wrong flag, file, name or value).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code for a task that ran but was not done.
pub const EXIT_TASK_FAILED: u8 = 1;

/// A bad-input failure.
pub fn bad_input(e: impl std::fmt::Display) -> Failure {
    Failure {
        code: EXIT_BAD_INPUT,
        message: e.to_string(),
    }
}
