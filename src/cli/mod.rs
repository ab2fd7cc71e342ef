//! The command line's subcommands, one file each with its own arguments and its `run`.
//!
//! Every subcommand's `run` takes the [`Context`] (where the data and the learned state live)
//! and its own `Args`, and returns the exit code or a [`Failure`]. `--json` prints one JSON
//! object (or array) on the last line of stdout, in every command.
//!
//! Nothing is printed with `println!`, which panics when stdout cannot be written: [`outln!`]
//! and [`out!`] write through [`write_out`], so a closed pipe (`robotd tasks | head -1`) ends
//! the command quietly and a full disk is an error that says so.

/// Writes a line to stdout, returning a [`Failure`] from the enclosing function when it cannot.
macro_rules! outln {
    () => { $crate::cli::write_out(format_args!("\n"))? };
    ($($t:tt)*) => { $crate::cli::write_out(format_args!("{}\n", format_args!($($t)*)))? };
}

/// Writes to stdout with no newline, as [`outln!`].
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::write_out(format_args!($($t)*))? };
}

pub mod art;
pub mod behaviors;
pub mod body;
pub mod dataset;
pub mod decision;
pub mod demo;
pub mod doc_mot;
pub mod experiment;
pub mod graph;
pub mod hear;
pub mod learn;
pub mod memory;
pub mod perceive;
pub mod plan;
pub mod replay;
pub mod robots;
pub mod run;
pub mod servo;
pub mod state;
pub mod tasks;
pub mod teach;
pub mod walk;

use std::path::PathBuf;

use robotd::paths::DataRoot;
use robotd::robot::{Architecture, RobotSpec, find_robot};

/// What every subcommand may read: the data root and the learned-state directory.
pub struct Context {
    /// Where robots/, tasks/, pipelines/ and config/ are.
    pub data: DataRoot,
    /// Where learned state is kept (link strengths, procedural memory, Q-table).
    pub state: PathBuf,
}

impl Context {
    /// Holds the state directory for a command that reads, changes and writes back what is
    /// learned there: a second robotd on it waits until this one is done.
    pub fn hold_state(&self) -> Result<robotd::persist::DirLock, Failure> {
        robotd::persist::DirLock::hold(&self.state, robotd::persist::WhenHeld::Wait)
            .map_err(|e| bad_input(format!("state directory {}: {e}", self.state.display())))
    }

    /// The robot named by `--robot`, or else the one robot in the data root that runs
    /// `architecture`'s pipeline.
    pub fn robot(
        &self,
        name: Option<&str>,
        architecture: Architecture,
    ) -> Result<RobotSpec, Failure> {
        find_robot(&self.data.robots(), name, architecture).map_err(bad_input)
    }
}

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

/// Installs the handlers by which Ctrl-C, SIGTERM and SIGHUP stop a long command cleanly (it
/// polls the flag between units of its work).
pub fn interrupt() -> Result<robotd::runtime::signal::Interrupt, Failure> {
    robotd::runtime::signal::Interrupt::install()
        .map_err(|e| bad_input(format!("cannot install the signal handlers: {e}")))
}

/// Says on stderr that `command` was stopped by `sig` (`robotd COMMAND: stopped by SIGINT
/// WHAT`) and gives its exit code, 128 + the signal.
pub fn stopped_by(command: &str, sig: i32, what: &str) -> u8 {
    eprintln!(
        "robotd {command}: stopped by {} {what}",
        robotd::runtime::signal::name(sig)
    );
    robotd::runtime::signal::exit_code(sig)
}

/// A bad-input failure.
pub fn bad_input(e: impl std::fmt::Display) -> Failure {
    Failure {
        code: EXIT_BAD_INPUT,
        message: e.to_string(),
    }
}

/// A failed-task failure (exit 1).
pub fn task_failed(e: impl std::fmt::Display) -> Failure {
    Failure {
        code: EXIT_TASK_FAILED,
        message: e.to_string(),
    }
}

/// A finite number, for clap's list arguments (`value_delimiter`): NaN and infinities are bad
/// input.
pub fn finite(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("'{s}' is not a finite number")),
        Err(_) => Err(format!("'{s}' is not a number")),
    }
}

/// Prints a `--json` answer: one compact line on stdout.
pub fn print_json(v: &impl serde::Serialize) -> Result<(), Failure> {
    let s = serde_json::to_string(v)
        .map_err(|e| task_failed(format!("the JSON answer does not serialise: {e}")))?;
    write_out(format_args!("{s}\n"))
}

/// Writes to stdout. A closed pipe is a quiet [`Failure`] with exit code 0 (the reader has all
/// it wanted); any other error (a full disk: `robotd robots > /dev/full`) is exit 1, naming it.
pub fn write_out(args: std::fmt::Arguments<'_>) -> Result<(), Failure> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    out.write_fmt(args)
        .and_then(|()| out.flush())
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::BrokenPipe => Failure {
                code: 0,
                message: String::new(),
            },
            _ => task_failed(format!("writing to standard output: {e}")),
        })
}
