//! Stopping on a signal: SIGINT (Ctrl-C), SIGTERM and SIGHUP set a flag that the executors read
//! every tick, so that a run stops cleanly (the nodes stop, learned state is saved, the report
//! is written) and exits 128 + the signal (130 after SIGINT, 143 after SIGTERM). A second
//! signal while stopping ends the process at once.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The signals a run stops on.
pub const SIGNALS: [i32; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// The flag the signal handlers set.
#[derive(Debug, Clone)]
pub struct Interrupt {
    last: Arc<AtomicUsize>,
}

impl Interrupt {
    /// Installs the handlers (once per process is enough; a second call adds nothing harmful).
    pub fn install() -> std::io::Result<Self> {
        let last = Arc::new(AtomicUsize::new(0));
        let twice = Arc::new(AtomicBool::new(false));
        for sig in SIGNALS {
            // A second signal: exit now with the signal's code.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, twice.clone())?;
            signal_hook::flag::register(sig, twice.clone())?;
            signal_hook::flag::register_usize(sig, last.clone(), sig as usize)?;
        }
        Ok(Self { last })
    }

    /// A flag no signal sets (for tests and library callers).
    pub fn never() -> Self {
        Self {
            last: Arc::new(AtomicUsize::new(0)),
        }
    }

    /// The signal received, if any.
    pub fn signal(&self) -> Option<i32> {
        match self.last.load(Ordering::Relaxed) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

/// The exit code after `sig`: 128 + its number.
pub fn exit_code(sig: i32) -> u8 {
    u8::try_from(128 + sig).unwrap_or(u8::MAX)
}

/// The signal's name.
pub fn name(sig: i32) -> &'static str {
    match sig {
        libc::SIGINT => "SIGINT",
        libc::SIGTERM => "SIGTERM",
        libc::SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}
