//! One side's end of the brain/body link: its Zenoh session, one subscriber to the robot's keys
//! (so that what the peer sends arrives in the order it was sent), a heartbeat on its own
//! control stream every link cycle of wall time, and a bound on the peer's silence.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use zenoh::Wait;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::qos::CongestionControl;
use zenoh::sample::{Locality, Sample};

use super::keys::{KeyKind, Keys, Side};
use super::protocol::{Envelope, Payload};
use super::session::NetError;
use super::wire::{self, WireMsg};
use crate::msg::Msg;

/// Messages the subscriber holds before Zenoh waits for the reader.
const QUEUE: usize = 1 << 14;

/// What [`Link::recv`] got from the peer.
#[derive(Debug)]
pub enum Received {
    /// A control message (heartbeats are kept inside the link).
    Control { from: u64, payload: Payload },
    /// A message on a topic's key.
    Topic { from: u64, topic: String, msg: Msg },
    /// Bytes on one of the robot's keys that are no message of the protocol: dropped, and
    /// reported so that the caller can raise a fault.
    Garbage { key: String, why: String },
}

/// One side's end of the link.
pub struct Link {
    session: zenoh::Session,
    keys: Keys,
    side: Side,
    id: u64,
    sub: Subscriber<FifoChannelHandler<Sample>>,
    bound: Duration,
    heard: Instant,
    /// The peer whose messages count as it being alive, once known.
    peer: Option<u64>,
    beating: Arc<AtomicBool>,
    beat: Option<std::thread::JoinHandle<()>>,
}

impl Link {
    /// The link of `side` for `keys` over `session`, with a heartbeat every `beat` and the
    /// peer declared gone after `bound` of silence.
    pub fn new(
        session: zenoh::Session,
        keys: Keys,
        side: Side,
        beat: Duration,
        bound: Duration,
    ) -> Result<Self, NetError> {
        let sub = session
            .declare_subscriber(keys.all())
            // Room for seconds of the peer's heartbeats while this side is busy elsewhere.
            .with(zenoh::handlers::FifoChannel::new(QUEUE))
            .allowed_origin(Locality::Remote)
            .wait()
            .map_err(|e| NetError::Open {
                what: format!("cannot subscribe to {}", keys.all()),
                message: e.to_string(),
            })?;
        let id = process_id();
        let beating = Arc::new(AtomicBool::new(true));
        let thread = {
            let session = session.clone();
            let key = keys.control(side);
            let beating = beating.clone();
            let alive = wire::encode(&Envelope {
                from: id,
                payload: Payload::Alive,
            });
            std::thread::Builder::new()
                .name(format!("{}-heartbeat", side.name()))
                .spawn(move || {
                    while beating.load(Ordering::Relaxed) {
                        let _ = session.put(&key, alive.clone()).wait();
                        std::thread::sleep(beat);
                    }
                })
                .map_err(|e| NetError::Open {
                    what: "cannot start the heartbeat".into(),
                    message: e.to_string(),
                })?
        };
        Ok(Self {
            session,
            keys,
            side,
            id,
            sub,
            bound,
            heard: Instant::now(),
            peer: None,
            beating,
            beat: Some(thread),
        })
    }

    /// This process's id on the link.
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The robot's keys.
    pub fn keys(&self) -> &Keys {
        &self.keys
    }

    /// The bound on the peer's silence.
    pub fn bound(&self) -> Duration {
        self.bound
    }

    /// From now on only `id`'s messages count as the peer being alive (`None`: anyone's on the
    /// peer's control stream, before a conversation).
    pub fn set_peer(&mut self, id: Option<u64>) {
        self.peer = id;
    }

    /// Counts the peer as heard from now (when a conversation starts).
    pub fn reset_silence(&mut self) {
        self.heard = Instant::now();
    }

    fn put(&self, key: &str, payload: Payload) -> Result<(), NetError> {
        let bytes = wire::encode(&Envelope {
            from: self.id,
            payload,
        });
        self.session
            .put(key, bytes)
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(|e| NetError::Protocol(format!("cannot send on {key}: {e}")))
    }

    /// Sends `payload` on this side's control stream.
    pub fn send(&self, payload: Payload) -> Result<(), NetError> {
        self.put(&self.keys.control(self.side), payload)
    }

    /// Sends `msg` on topic `topic`'s key.
    pub fn publish(&self, topic: &str, msg: &Msg) -> Result<(), NetError> {
        self.put(&self.keys.topic(topic), Payload::Topic(WireMsg::from(msg)))
    }

    /// Sends raw bytes on `key` (tests: what a stranger could send).
    pub fn put_raw(&self, key: &str, bytes: Vec<u8>) -> Result<(), NetError> {
        self.session
            .put(key, bytes)
            .wait()
            .map_err(|e| NetError::Protocol(format!("cannot send on {key}: {e}")))
    }

    /// The next thing the peer sent, waiting at most until the peer has been silent for the
    /// bound (then [`NetError::Silent`]).
    pub fn recv(&mut self) -> Result<Received, NetError> {
        self.recv_within(None)
    }

    /// As [`Link::recv`], but an answer must come within `within` even while the peer's
    /// heartbeat says it is alive (a peer that lives but does not answer is stuck).
    pub fn recv_answer(&mut self, within: Duration) -> Result<Received, NetError> {
        match self.recv_within(Some(Instant::now() + within)) {
            Err(NetError::Protocol(m)) if m.is_empty() => Err(NetError::Stuck {
                peer: self.side.peer().name(),
                waited_ms: within.as_millis() as u64,
            }),
            r => r,
        }
    }

    /// As [`Link::recv`], but giving up after `wait` with `Ok(None)` when that comes first.
    pub fn try_recv_for(&mut self, wait: Duration) -> Result<Option<Received>, NetError> {
        match self.recv_within(Some(Instant::now() + wait)) {
            Ok(r) => Ok(Some(r)),
            Err(NetError::Protocol(m)) if m.is_empty() => Ok(None),
            Err(e) => Err(e),
        }
    }

    fn recv_within(&mut self, until: Option<Instant>) -> Result<Received, NetError> {
        let peer = self.side.peer();
        let peer_id = self.peer;
        loop {
            // What is queued is read before any silence is declared: a side busy elsewhere
            // (building its nodes) finds the peer's heartbeats waiting.
            let now = Instant::now();
            let mut wait = (self.heard + self.bound).saturating_duration_since(now);
            if let Some(u) = until {
                wait = wait.min(u.saturating_duration_since(now));
            }
            let sample = match self.sub.recv_timeout(wait) {
                Ok(Some(s)) => s,
                Ok(None) => {
                    let now = Instant::now();
                    if now >= self.heard + self.bound {
                        return Err(NetError::Silent {
                            peer: peer.name(),
                            silent_ms: self.bound.as_millis() as u64,
                        });
                    }
                    if until.is_some_and(|u| now >= u) {
                        return Err(NetError::Protocol(String::new()));
                    }
                    continue;
                }
                Err(e) => return Err(NetError::Protocol(format!("the link closed: {e}"))),
            };
            let key = sample.key_expr().as_str().to_owned();
            let bytes = sample.payload().to_bytes();
            let kind = self.keys.classify(&key);
            let is_peer_control = kind == KeyKind::Control(peer);
            let is_topic = matches!(kind, KeyKind::Topic(_));
            if !is_peer_control && !is_topic {
                // Our own side's stream from another process (a second brain), or a key
                // robotd does not use: the caller decides about the first.
                if kind != KeyKind::Control(self.side) {
                    continue;
                }
            }
            let env: Envelope = match wire::decode(&bytes) {
                Ok(e) => e,
                Err(e) => {
                    return Ok(Received::Garbage {
                        key,
                        why: e.to_string(),
                    });
                }
            };
            let from_peer = is_peer_control && peer_id.is_none_or(|p| p == env.from);
            match (kind, env.payload) {
                (KeyKind::Control(_), Payload::Alive) => {
                    if from_peer {
                        self.heard = Instant::now();
                    }
                }
                (KeyKind::Control(_), payload) => {
                    if from_peer {
                        self.heard = Instant::now();
                    }
                    return Ok(Received::Control {
                        from: env.from,
                        payload,
                    });
                }
                (KeyKind::Topic(t), Payload::Topic(wm)) => {
                    return Ok(match wm.into_msg() {
                        Ok(msg) => Received::Topic {
                            from: env.from,
                            topic: t.to_owned(),
                            msg,
                        },
                        Err(e) => Received::Garbage {
                            key,
                            why: e.to_string(),
                        },
                    });
                }
                (_, other) => {
                    return Ok(Received::Garbage {
                        key,
                        why: format!("a {} where a topic's message belongs", other.name()),
                    });
                }
            }
        }
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        self.beating.store(false, Ordering::Relaxed);
        if let Some(t) = self.beat.take() {
            let _ = t.join();
        }
        let _ = self.session.close().wait();
    }
}

/// A random id for this process's end of a link (the time and the pid, mixed).
fn process_id() -> u64 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let mut x = t ^ (u64::from(std::process::id()) << 32) ^ 0x9e37_79b9_7f4a_7c15;
    // splitmix64's finaliser.
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}
