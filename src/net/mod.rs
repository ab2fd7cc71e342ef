//! The runtime's topics over the network: brain and body in two processes, as the iOA's two
//! PCs (iOA section 3.1: one PC runs the iOA, the other controls the posture through the DSPs).
//!
//! The transport is Zenoh ([`session`]: TCP, peer to peer, user/password authentication). Every
//! topic that crosses the brain/body seam is a key expression (`robotd/<robot>/<topic>`,
//! [`keys`]), and every message is CBOR behind a four-byte header carrying the format version
//! ([`wire`]). Brain and body speak the protocol of [`protocol`]: a hello and a welcome, then in
//! lockstep one step request per stretch of ticks the rest of the brain leaves to the body, the
//! body's messages of those ticks, and at the end the world's verdict. Each side says it is
//! alive every link cycle ([`link`]), so that either notices within a bound when the other is
//! gone. `docs/network.md` is the written schema.

pub mod keys;
pub mod link;
pub mod protocol;
pub mod session;
pub mod wire;

pub use keys::Keys;
pub use link::{Link, Received};
pub use protocol::{Hello, NodeCall, Payload, SessionHello, Stepped, StopAsk, Welcome, WorldNode};
pub use session::{Endpoint, LinkAuth, NetError};
pub use wire::{FORMAT_VERSION, WireError};
