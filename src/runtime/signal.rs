//! Stopping on a signal: SIGINT (Ctrl-C), SIGTERM and SIGHUP set a flag that the executors read
//! every tick, so that a run stops cleanly (the nodes stop, learned state is saved, the report
//! is written) and exits 128 + the signal (130 after SIGINT, 143 after SIGTERM).
//!
//! A second signal while stopping ends the process at once, when it comes
//! [`SECOND_SIGNAL_AFTER_MS`] or more after the first: a person pressing Ctrl-C again. Copies
//! that arrive together count as one: GNU `timeout`, for one, sends its signal both to its
//! child and to the child's process group, so robotd gets it twice within microseconds.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

/// The signals a run stops on.
pub const SIGNALS: [i32; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];

/// How long after the first signal a second one ends the process at once (ms); one sooner is
/// a copy of the first, delivered with it.
pub const SECOND_SIGNAL_AFTER_MS: u64 = 1000;

/// What a signal is, by when it came.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Received {
    /// The first: the run stops cleanly.
    First,
    /// A copy of the first, delivered with it (within [`SECOND_SIGNAL_AFTER_MS`]).
    Copy,
    /// A second, well after the first: a person wants out now.
    Again,
}

impl Received {
    /// A signal at `now` (ns), the first having come at `first` (ns), if one has.
    fn of(first: Option<u64>, now: u64) -> Self {
        match first {
            None => Self::First,
            Some(t) if now.saturating_sub(t) >= SECOND_SIGNAL_AFTER_MS * 1_000_000 => Self::Again,
            Some(_) => Self::Copy,
        }
    }
}

/// The flag the signal handlers set.
#[derive(Debug, Clone)]
pub struct Interrupt {
    last: Arc<AtomicUsize>,
}

/// The monotonic clock in nanoseconds, from the signal handler (`clock_gettime` is
/// async-signal-safe); never 0, which stands for "no signal yet".
fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given and is async-signal-safe.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64)
        .wrapping_mul(1_000_000_000)
        .wrapping_add(ts.tv_nsec as u64)
        .max(1)
}

impl Interrupt {
    /// Installs the handlers (once per process is enough; a second call adds nothing harmful).
    pub fn install() -> std::io::Result<Self> {
        let last = Arc::new(AtomicUsize::new(0));
        let first_at = Arc::new(AtomicU64::new(0));
        for sig in SIGNALS {
            let (last, first_at) = (last.clone(), first_at.clone());
            let handler = move || {
                let now = monotonic_ns();
                let first = first_at
                    .compare_exchange(0, now, Ordering::SeqCst, Ordering::SeqCst)
                    .err();
                match Received::of(first, now) {
                    Received::First => last.store(sig as usize, Ordering::SeqCst),
                    Received::Again => signal_hook::low_level::exit(128 + sig),
                    Received::Copy => {}
                }
            };
            // SAFETY: the handler only reads the clock, uses atomics and calls _exit, all
            // async-signal-safe.
            unsafe { signal_hook::low_level::register(sig, handler) }?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_that_come_together_are_one_and_a_signal_a_second_later_is_another() {
        let ms = 1_000_000;
        assert_eq!(Received::of(None, 5 * ms), Received::First);
        // timeout's two copies, microseconds apart; a burst within the window.
        assert_eq!(Received::of(Some(5 * ms), 5 * ms + 3_000), Received::Copy);
        assert_eq!(
            Received::of(Some(5 * ms), 5 * ms + 999 * ms),
            Received::Copy
        );
        // A person pressing Ctrl-C again.
        assert_eq!(
            Received::of(Some(5 * ms), 5 * ms + 1000 * ms),
            Received::Again
        );
        // A clock read before the first's (another thread's handler): a copy, not a wrap.
        assert_eq!(Received::of(Some(5 * ms), 4 * ms), Received::Copy);
    }
}
