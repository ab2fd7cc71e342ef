//! Replay, in the way of rosbag and copper-rs's log replay: a recorded run's messages fed back to
//! the same graph. The nodes that made the world's side of the run (the body, the experimenter)
//! are each replaced by a [`ReplayNode`], which publishes what that node published, at the tick
//! and in the call it did; every other node runs as it ran. A [`Check`] tap compares each message
//! those nodes publish with the one recorded in its place, in order, and stops the run at the
//! first difference. In lockstep the same inputs give the same messages, so a brain that has not
//! changed replays with no difference; a change in a part, a config or a learned file shows as the
//! first message it changed.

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

/// A node of the recorded run's world, replayed: it publishes the recorded messages of the node
/// it stands for, at their ticks, on the ports bound to their topics, and reads nothing.
pub struct ReplayNode {
    name: String,
    /// Each output port's topic.
    ports: Vec<Option<String>>,
    queue: VecDeque<Recorded>,
    end: Option<(u64, RecordedEnd)>,
}

impl ReplayNode {
    /// The replay of node `def` of `graph` from `records` (its own, in order), ending the run
    /// as `end` says at that tick. A record on a topic none of the node's ports is bound to is
    /// an error that names it.
    pub fn new(
        def: &NodeDef,
        graph: &Graph,
        records: Vec<Recorded>,
        end: Option<(u64, RecordedEnd)>,
    ) -> Result<Self, String> {
        let ports: Vec<Option<String>> = def
            .outputs
            .iter()
            .map(|t| t.map(|t| graph.topics[t].name.clone()))
            .collect();
        if let Some(r) = records
            .iter()
            .find(|r| !ports.iter().flatten().any(|p| *p == r.topic))
        {
            return Err(format!(
                "the recording has node '{}' publish on topic '{}', which none of its outputs \
                 is bound to in pipeline '{}'",
                def.name, r.topic, graph.name
            ));
        }
        Ok(Self {
            name: def.name.clone(),
            ports,
            queue: records.into(),
            end,
        })
    }

    fn publish_due(&mut self, io: &mut Io<'_>, phase: Phase) -> Result<(), NodeError> {
        let now = io.tick().index;
        while let Some(r) = self.queue.front() {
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
            // Every record's topic is one of the ports' (checked in `new`).
            let port = self
                .ports
                .iter()
                .position(|p| p.as_deref() == Some(r.topic.as_str()));
            if let (Some(port), Some(r)) = (port, self.queue.pop_front()) {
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
#[derive(Debug, Default)]
pub struct CheckState {
    /// The brain's messages still to come, in the recorded order.
    expected: VecDeque<Recorded>,
    /// The messages found the same.
    pub checked: u64,
    /// The first difference.
    pub divergence: Option<Divergence>,
}

impl CheckState {
    /// The end of the replay: a recorded message that never came is the difference, if none
    /// was found before.
    pub fn finish(&mut self, tick_us: u64) {
        if self.divergence.is_none()
            && let Some(r) = self.expected.pop_front()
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
    /// A check that the brain's nodes publish `expected` (every recorded message of the nodes
    /// not in `replayed`, in order), on a schedule of `tick_us`.
    pub fn new(
        expected: Vec<Recorded>,
        replayed: Vec<String>,
        tick_us: u64,
    ) -> (Self, SharedCheck) {
        let state = Arc::new(Mutex::new(CheckState {
            expected: expected.into(),
            ..CheckState::default()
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
        let found = s.expected.pop_front();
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
