//! A run seen in rerun, the field's viewer for robotics data: `robotd run --rerun FILE` writes
//! an `.rrd` recording, `--rerun-connect URL` streams the same to a viewer that is running. It
//! is built with the cargo feature `rerun` ([`rerun`]); without it the flags are refused with the
//! feature named.
//!
//! The recording is a tap on the executor ([`crate::runtime::Tap`]) and reads the referee's
//! samples of the world: it publishes nothing and decides nothing, so a run with it gives the
//! event log of a run without. Entity paths mirror the runtime's topics: what a topic carries
//! in the world frame is under `world/<topic>`, what is drawn on the camera's image under
//! `world/camera/<camera topic>/<topic>`, time series and text under `topics/<topic>`.

#[cfg(feature = "rerun")]
pub mod rerun;

use std::path::PathBuf;

/// Where a run's rerun recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunSink {
    /// An `.rrd` file.
    File(PathBuf),
    /// A viewer listening at this URL (`rerun+http://HOST:PORT/proxy`).
    Connect(String),
}

/// Whether this build can write rerun recordings.
pub const AVAILABLE: bool = cfg!(feature = "rerun");

/// The error for a `--rerun` flag given to a build without the feature.
pub fn unavailable() -> String {
    "this robotd was built without rerun; build it with `cargo build --release --features \
     rerun` (`./run.sh` does when its command asks for --rerun or --rerun-connect)"
        .into()
}
