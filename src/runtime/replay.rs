//! Replay, in the way of rosbag and copper-rs's log replay: a recorded run's messages fed back to
//! the same graph. The nodes that made the world's side of the run (the body, the experimenter)
//! are each replaced by a [`ReplayNode`], which publishes what that node published, at the tick
//! and in the call it did; every other node runs as it ran. A [`Check`] tap compares each message
//! those nodes publish with the one recorded in its place, in order, and stops the run at the
//! first difference. In lockstep the same inputs give the same messages, so a brain that has not
//! changed replays with no difference; a change in a part, a config or a learned file shows as the
//! first message it changed.
//!
//! The records stream: a [`Feed`] deals them, in recorded order, to the replayed node each feeds
//! or to the check, as each asks for its next, so that only what lies between the slowest reader
//! and the fastest is held (a few ticks), never the whole recording.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use super::node::{Io, Node, NodeError};
use super::tap::{Phase, Published, Tap};
use super::{Graph, NodeDef};
use crate::msg::{CameraImage, Msg};

/// One message of a recording.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The call it came from.
    pub phase: Phase,
    /// The tick it was published at.
    pub tick: u64,
    /// The node that published it.
    pub node: String,
    /// The topic it was published on.
    pub topic: String,
    /// The message.
    pub msg: Msg,
}

/// How a replayed node ended the recorded run, at its last tick.
#[derive(Debug, Clone, PartialEq)]
pub enum RecordedEnd {
    /// It asked to end the run ([`Io::request_stop`]).
    Requested(String),
    /// It said the run's work was complete ([`Io::complete`]).
    Completed(String),
    /// It failed.
    Failed(String),
}

/// A recording's messages, in recorded order.
pub trait Records: Send {
    /// The next message; `None` at the end. An error says what in the recording is wrong.
    fn next_record(&mut self) -> Result<Option<Recorded>, String>;
}

impl Records for std::vec::IntoIter<Recorded> {
    fn next_record(&mut self) -> Result<Option<Recorded>, String> {
        Ok(self.next())
    }
}

/// Who a record is for: a replayed node (by its place in the feed's list), or the check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reader {
    /// The replayed node of this index.
    Node(usize),
    /// The check of the brain's messages.
    Check,
}

/// Deals a recording's messages to their readers as each asks for its next: the messages of a
/// replayed node to that node, those the check expects to the check, the rest dropped.
pub struct Feed {
    source: Box<dyn Records>,
    replayed: Vec<String>,
    queues: Vec<VecDeque<Recorded>>,
    expected: VecDeque<Recorded>,
    expects: Box<dyn Fn(&Recorded) -> bool + Send>,
    done: bool,
    /// Where the last record read lies: ([`order`] of its phase, its tick).
    last: Option<(u8, u64)>,
}

/// The order of the phases in a recording: the start, the ticks, the stop.
fn order(p: Phase) -> u8 {
    match p {
        Phase::Start => 0,
        Phase::Process => 1,
        Phase::Stop => 2,
    }
}

/// A feed shared by the replayed nodes and the check.
pub type SharedFeed = Arc<Mutex<Feed>>;

impl Feed {
    /// A feed of `source` to the nodes `replayed`; the check gets every other node's message
    /// that `expects` keeps.
    pub fn new(
        source: Box<dyn Records>,
        replayed: Vec<String>,
        expects: Box<dyn Fn(&Recorded) -> bool + Send>,
    ) -> SharedFeed {
        Arc::new(Mutex::new(Self {
            source,
            queues: vec![VecDeque::new(); replayed.len()],
            replayed,
            expected: VecDeque::new(),
            expects,
            done: false,
            last: None,
        }))
    }

    /// The reader that is node `name`, if it is replayed.
    pub fn reader(&self, name: &str) -> Option<Reader> {
        self.replayed
            .iter()
            .position(|n| n == name)
            .map(Reader::Node)
    }

    fn queue(&mut self, r: Reader) -> &mut VecDeque<Recorded> {
        match r {
            Reader::Node(i) => &mut self.queues[i],
            Reader::Check => &mut self.expected,
        }
    }

    /// The next record for `reader`, read from the source as far as needed.
    pub fn front(&mut self, reader: Reader) -> Result<Option<&Recorded>, String> {
        self.front_until(reader, None)
    }

    /// The next record for `reader` if one comes at or before `phase` and `tick`: the source
    /// is read no further than its first record after them (records come in phase and tick
    /// order), so that a node that publishes seldom holds nothing of the ticks between.
    pub fn front_until(
        &mut self,
        reader: Reader,
        until: Option<(Phase, u64)>,
    ) -> Result<Option<&Recorded>, String> {
        let limit = until.map(|(p, t)| (order(p), t));
        while self.queue(reader).is_empty()
            && !self.done
            && !matches!((self.last, limit), (Some(l), Some(u)) if l > u)
        {
            let Some(m) = self.source.next_record()? else {
                self.done = true;
                break;
            };
            self.last = Some((order(m.phase), m.tick));
            match self.reader(&m.node) {
                Some(r) => self.queue(r).push_back(m),
                None if (self.expects)(&m) => self.expected.push_back(m),
                None => {}
            }
        }
        Ok(self.queue(reader).front())
    }

    /// Takes the next record for `reader`.
    pub fn pop(&mut self, reader: Reader) -> Result<Option<Recorded>, String> {
        self.front(reader)?;
        Ok(self.queue(reader).pop_front())
    }
}

/// A node of the recorded run's world, replayed: it publishes the recorded messages of the node
/// it stands for, at their ticks, on the ports bound to their topics, and reads nothing.
pub struct ReplayNode {
    name: String,
    /// Each output port's topic.
    ports: Vec<Option<String>>,
    feed: SharedFeed,
    reader: Reader,
    end: Option<(u64, RecordedEnd)>,
}

impl ReplayNode {
    /// The replay of node `def` of `graph` from `feed`, ending the run as `end` says at that
    /// tick. A record on a topic none of the node's ports is bound to is an error that names it.
    pub fn new(
        def: &NodeDef,
        graph: &Graph,
        feed: SharedFeed,
        end: Option<(u64, RecordedEnd)>,
    ) -> Result<Self, String> {
        let ports: Vec<Option<String>> = def
            .outputs
            .iter()
            .map(|t| t.map(|t| graph.topics[t].name.clone()))
            .collect();
        let reader = feed
            .lock()
            .map_err(|_| "the replay's feed was poisoned by a panic".to_string())?
            .reader(&def.name)
            .ok_or_else(|| format!("node '{}' is not replayed from the recording", def.name))?;
        Ok(Self {
            name: def.name.clone(),
            ports,
            feed,
            reader,
            end,
        })
    }

    fn publish_due(&mut self, io: &mut Io<'_>, phase: Phase) -> Result<(), NodeError> {
        let now = io.tick().index;
        let mut feed = self
            .feed
            .lock()
            .map_err(|_| NodeError("the replay's feed was poisoned by a panic".into()))?;
        while let Some(r) = feed
            .front_until(self.reader, Some((phase, now)))
            .map_err(NodeError)?
        {
            let due = match (phase, r.phase) {
                (Phase::Start, Phase::Start) => true,
                (Phase::Process, Phase::Process) => r.tick == now,
                (Phase::Stop, Phase::Stop) => true,
                _ => false,
            };
            if !due {
                if phase == Phase::Process && r.phase == Phase::Process && r.tick < now {
                    return Err(NodeError(format!(
                        "the recording has '{}' publish on '{}' at tick {}, when it did not run",
                        self.name, r.topic, r.tick
                    )));
                }
                break;
            }
            let Some(port) = self
                .ports
                .iter()
                .position(|p| p.as_deref() == Some(r.topic.as_str()))
            else {
                return Err(NodeError(format!(
                    "the recording has node '{}' publish on topic '{}', which none of its \
                     outputs is bound to",
                    self.name, r.topic
                )));
            };
            if let Some(r) = feed.pop(self.reader).map_err(NodeError)? {
                io.publish(port, r.msg);
            }
        }
        Ok(())
    }
}

impl Node for ReplayNode {
    fn start(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.publish_due(io, Phase::Start)
    }

    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.publish_due(io, Phase::Process)?;
        if let Some((tick, _)) = &self.end
            && *tick == io.tick().index
        {
            match self.end.take().map(|e| e.1) {
                Some(RecordedEnd::Requested(why)) => io.request_stop(why),
                Some(RecordedEnd::Completed(why)) => io.complete(why),
                Some(RecordedEnd::Failed(e)) => return Err(NodeError(e)),
                None => {}
            }
        }
        Ok(())
    }

    fn stop(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.publish_due(io, Phase::Stop)
    }
}

/// The first message that came out differently, or did not come out at all.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Divergence {
    /// The tick.
    pub tick: u64,
    /// Its time (s).
    pub t_s: f64,
    /// The call it came from.
    pub phase: Phase,
    /// The node that published it (in the replay, or else in the recording).
    pub node: String,
    /// Its topic.
    pub topic: String,
    /// The recorded message (as JSON), or `None` where the recording has none.
    pub recorded: Option<String>,
    /// The replayed message (as JSON), or `None` where the replay published none.
    pub replayed: Option<String>,
}

/// What a replay's check found.
pub struct CheckState {
    /// The brain's messages still to come, in the recorded order.
    feed: SharedFeed,
    /// The messages found the same.
    pub checked: u64,
    /// The first difference.
    pub divergence: Option<Divergence>,
}

impl CheckState {
    /// The end of the replay: a recorded message that never came is the difference, if none
    /// was found before.
    pub fn finish(&mut self, tick_us: u64) {
        let next = self
            .feed
            .lock()
            .map_err(|_| "the replay's feed was poisoned by a panic".to_string())
            .and_then(|mut f| f.pop(Reader::Check));
        let next = match next {
            Ok(n) => n,
            Err(e) => {
                self.divergence.get_or_insert(Divergence {
                    tick: 0,
                    t_s: 0.0,
                    phase: Phase::Stop,
                    node: "(the recording)".into(),
                    topic: "(the recording)".into(),
                    recorded: Some(e),
                    replayed: None,
                });
                return;
            }
        };
        if self.divergence.is_none()
            && let Some(r) = next
        {
            self.divergence = Some(Divergence {
                tick: r.tick,
                t_s: (r.tick * tick_us) as f64 * 1e-6,
                phase: r.phase,
                node: r.node,
                topic: r.topic,
                recorded: Some(describe(&r.msg)),
                replayed: None,
            });
        }
    }
}

/// A replay's check, shared between the tap and whoever reads it after the run.
pub type SharedCheck = Arc<Mutex<CheckState>>;

/// The tap that compares each message the brain's nodes publish with the recorded one.
pub struct Check {
    state: SharedCheck,
    /// The replayed nodes (their messages are the recording's own).
    replayed: Vec<String>,
    tick_us: u64,
    ignore_stop: bool,
}

impl Check {
    /// A check that the brain's nodes publish what `feed` expects of them (every recorded
    /// message of the nodes not in `replayed`, in order), on a schedule of `tick_us`.
    pub fn new(feed: SharedFeed, replayed: Vec<String>, tick_us: u64) -> (Self, SharedCheck) {
        let state = Arc::new(Mutex::new(CheckState {
            feed,
            checked: 0,
            divergence: None,
        }));
        (
            Self {
                state: state.clone(),
                replayed,
                tick_us,
                ignore_stop: false,
            },
            state,
        )
    }

    /// The check, not comparing what the nodes publish as they stop (a replay cut short with
    /// `--until` stops them at another time than the recording did).
    pub fn ignoring_stop(mut self) -> Self {
        self.ignore_stop = true;
        self
    }
}

impl Tap for Check {
    fn name(&self) -> &str {
        "replay"
    }

    fn publish(&mut self, p: &Published<'_>) -> Result<(), String> {
        if self.replayed.iter().any(|n| n == p.node) || (self.ignore_stop && p.phase == Phase::Stop)
        {
            return Ok(());
        }
        let mut s = self
            .state
            .lock()
            .map_err(|_| "the check's lock was poisoned")?;
        if s.divergence.is_some() {
            return Err("diverged".into());
        }
        let found = s
            .feed
            .lock()
            .map_err(|_| "the replay's feed was poisoned by a panic".to_string())?
            .pop(Reader::Check)?;
        let same = found.as_ref().is_some_and(|r| {
            r.phase == p.phase
                && r.tick == p.tick.index
                && r.node == p.node
                && r.topic == p.topic
                && r.msg == *p.msg
        });
        if same {
            s.checked += 1;
            return Ok(());
        }
        // At the same place, the values differ; elsewhere, the replay published what the
        // recording has not (yet).
        let at_place = found.as_ref().is_some_and(|r| {
            r.phase == p.phase && r.tick == p.tick.index && r.node == p.node && r.topic == p.topic
        });
        let d = Divergence {
            tick: p.tick.index,
            t_s: (p.tick.index * self.tick_us) as f64 * 1e-6,
            phase: p.phase,
            node: p.node.to_owned(),
            topic: p.topic.to_owned(),
            recorded: match (&found, at_place) {
                (Some(r), true) => Some(describe(&r.msg)),
                (Some(r), false) => Some(format!(
                    "nothing here; next recorded is '{}' on '{}' at t = {:.4} s: {}",
                    r.node,
                    r.topic,
                    (r.tick * self.tick_us) as f64 * 1e-6,
                    describe(&r.msg)
                )),
                (None, _) => None,
            },
            replayed: Some(describe(p.msg)),
        };
        let why = format!(
            "'{}' on '{}' at t = {:.4} s differs from the recording",
            d.node, d.topic, d.t_s
        );
        s.divergence = Some(d);
        Err(why)
    }
}

/// The longest description of a message a divergence shows.
const MAX_SHOWN: usize = 600;

/// A message as a person reads it: its JSON, cut at [`MAX_SHOWN`] characters; a camera frame
/// by its size and sequence number, with a checksum of its pixels.
pub fn describe(msg: &Msg) -> String {
    if let Msg::CameraFrame(f) = msg {
        let (kind, i, bytes): (&str, _, Vec<u8>) = match &f.image {
            CameraImage::Rgbd(i) => (
                "RGB-D",
                i.intrinsics,
                i.rgb
                    .iter()
                    .copied()
                    .chain(i.depth_mm.iter().flat_map(|d| d.to_le_bytes()))
                    .collect(),
            ),
            CameraImage::Color(i) => ("colour", i.intrinsics, i.rgb.clone()),
        };
        // FNV-1a over the pixels: enough to tell two frames apart in a message.
        let sum = bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
            (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
        });
        return format!(
            "{{\"frame\":\"{}x{} {kind}\",\"seq\":{},\"stamp_us\":{},\"fnv1a\":\"{sum:016x}\"}}",
            i.width, i.height, f.seq, f.stamp_us
        );
    }
    let mut b = Vec::new();
    if msg.write_body(&mut b).is_err() {
        return format!("a {} that cannot be shown", msg.ty().name());
    }
    let s = String::from_utf8_lossy(&b);
    if s.chars().count() > MAX_SHOWN {
        let cut: String = s.chars().take(MAX_SHOWN).collect();
        format!("{cut}... ({} bytes)", s.len())
    } else {
        s.into_owned()
    }
}
