//! Taps: what sees every message the lockstep executor routes, beside the nodes that read it. A
//! run's recording for replay (`run/recording.rs`), a replay's check of what the brain publishes
//! (`runtime/replay.rs`) and a viewer's log are taps. A tap reads; it never publishes, so a run
//! with one gives the event log of a run without.

use crate::clock::Tick;
use crate::msg::Msg;

/// The call of a node's lifecycle in which a message was published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// [`super::Node::start`].
    Start,
    /// [`super::Node::process`].
    Process,
    /// [`super::Node::stop`].
    Stop,
}

/// One message as the executor routed it.
#[derive(Debug, Clone, Copy)]
pub struct Published<'m> {
    /// The call it came from.
    pub phase: Phase,
    /// The tick it was published at.
    pub tick: Tick,
    /// The node that published it.
    pub node: &'m str,
    /// The topic it was published on.
    pub topic: &'m str,
    /// The message.
    pub msg: &'m Msg,
}

/// What sees every message routed, in the order the executor routes them.
pub trait Tap: Send {
    /// Its name, in the run's stop when it ends the run.
    fn name(&self) -> &str;
    /// Sees `p`. An error ends the run after this message (`Stop::Requested`, the tap named):
    /// a recording that cannot be written, or a replay that diverged.
    fn publish(&mut self, p: &Published<'_>) -> Result<(), String>;
}

/// Shows `p` to every tap in turn; the first error ends the run as a request named after the
/// tap that gave it (the later taps do not see `p`).
pub(crate) fn publish_all<'t>(
    taps: &mut [Box<dyn Tap + 't>],
    p: &Published<'_>,
) -> Result<(), super::Stop> {
    for tap in taps {
        tap.publish(p).map_err(|why| super::Stop::Requested {
            node: tap.name().to_owned(),
            why,
        })?;
    }
    Ok(())
}
