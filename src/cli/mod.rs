//! The command line's subcommands beyond `run` (which lives in main.rs).

pub mod decision;
pub mod demo;
pub mod memory;
pub mod perception;
pub mod plan;
pub mod reasoning;
pub mod servo;
pub mod walk;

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
