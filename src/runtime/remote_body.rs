//! The body as a node of the brain's graph when the body is another process (`robotd body`):
//! the same ports as [`super::BodyNode`], carried over the network ([`crate::net`]). At each
//! tick it sends the commands the brain queued for the body, asks the body to step, and
//! publishes what the body's node published, at the tick it published it.
//!
//! To keep the network's round trips few without changing what the run computes, it asks for
//! a stretch of ticks when the executor says the rest of the graph stays quiet in them
//! ([`Io::quiet_ticks`]): the body steps them and stops after the first tick in which it
//! published a message that wakes a node (one an on-input node reads). The node publishes each
//! of the body's messages at the tick that made it, and a stretch ends before any tick in which
//! another node could run, so the brain sees every message when it would in one process.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

use super::node::{Io, Node, NodeError};
use crate::msg::{BasePose, Fault, FaultEvent, HandCommand, JointCommand, Msg};
use crate::net::{Link, NetError, Payload, Received, Stepped};

/// The link, shared between the node and the run that opened it (for the verdict at the end).
pub type SharedLink = Arc<Mutex<Link>>;

/// The world's reports the body sent with its steps, as (tick, bytes), oldest first.
pub type WorldReports = Arc<Mutex<VecDeque<(u64, Vec<u8>)>>>;

/// How the link's round trips went: each step's wall time from the request to the answer
/// (us), and the ticks it covered. Measured, so never in the event log.
#[derive(Debug, Clone, Default)]
pub struct RoundTrips {
    /// Each step's round trip (us): the network both ways and the body's stepping.
    pub step_us: Vec<u32>,
    /// Ticks stepped in all.
    pub ticks: u64,
}

/// The round trips, shared with the run that reports them.
pub type SharedRoundTrips = Arc<Mutex<RoundTrips>>;

const OUT_FAULTS: usize = 5;

/// How many of the link's silence bounds the body may take to answer a request while its
/// heartbeat goes on (5 s with `[network] silence_cycles = 50`).
const ANSWER_BOUNDS: u32 = 10;

/// Dropped messages logged one by one; after these, every thousandth.
const LOGGED_DROPS: u64 = 10;

/// What an exchange brought: the body's messages by output port, its answer, and the faults
/// to raise for what could not be read.
pub(super) type Exchanged = (Vec<(usize, Msg)>, Payload, Vec<FaultEvent>);

/// The brain's proxy of the body.
pub struct RemoteBodyNode {
    link: SharedLink,
    /// The topic bound to each input port, and to each output port.
    inputs: Vec<Option<String>>,
    outputs: Vec<Option<String>>,
    world: WorldReports,
    trips: SharedRoundTrips,
    /// The robot's joints: joint states of another count are dropped as faults.
    dofs: usize,
    /// The last tick the body has stepped.
    stepped: Option<u64>,
    /// Messages dropped so far (for the log's rate).
    drops: u64,
    /// The body's messages of the ticks still to come, by tick, soonest first.
    pending: VecDeque<(u64, Vec<(usize, Msg)>)>,
}

impl RemoteBodyNode {
    /// The proxy over `link`, its ports bound to `inputs` and `outputs` (topic names), putting
    /// the world's reports into `world` and its round trips into `trips`.
    pub fn new(
        link: SharedLink,
        inputs: Vec<Option<String>>,
        outputs: Vec<Option<String>>,
        world: WorldReports,
        trips: SharedRoundTrips,
        dofs: usize,
    ) -> Self {
        Self {
            dofs,
            link,
            inputs,
            outputs,
            world,
            trips,
            stepped: None,
            drops: 0,
            pending: VecDeque::new(),
        }
    }

    fn lock(&self) -> Result<std::sync::MutexGuard<'_, Link>, NodeError> {
        self.link
            .lock()
            .map_err(|_| NodeError("the link's lock was poisoned by a panic".into()))
    }

    /// Sends what the brain queued for the body on its input ports (`only_commands`: just the
    /// `commands` port, as the body's `stop` takes).
    fn send_inputs(&self, io: &mut Io<'_>, only_commands: bool) -> Result<(), NodeError> {
        let mut out: Vec<(usize, Msg)> = Vec::new();
        while let Some(c) = io.pop::<JointCommand>(0) {
            out.push((0, c.into()));
        }
        if !only_commands {
            while let Some(c) = io.pop::<HandCommand>(1) {
                out.push((1, c.into()));
            }
            while let Some(c) = io.pop::<BasePose>(2) {
                out.push((2, c.into()));
            }
            while let Some(c) = io.pop::<JointCommand>(3) {
                out.push((3, c.into()));
            }
        }
        if out.is_empty() {
            return Ok(());
        }
        if self.stepped.is_some_and(|s| s >= io.tick().index) && !only_commands {
            return Err(NodeError(format!(
                "a command reached the remote body at tick {}, which the body had already stepped",
                io.tick().index
            )));
        }
        let link = self.lock()?;
        for (port, msg) in out {
            if let Some(topic) = &self.inputs[port] {
                link.publish(topic, &msg).map_err(net)?;
            }
        }
        Ok(())
    }

    fn publish_all(
        &mut self,
        io: &mut Io<'_>,
        msgs: Vec<(usize, Msg)>,
        mut faults: Vec<FaultEvent>,
    ) {
        for (port, m) in msgs {
            match m.check_dofs(self.dofs) {
                Ok(()) => io.publish(port, m),
                Err(why) => faults.push(dropped(
                    io.now().us(),
                    self.outputs[port].as_deref().unwrap_or("?"),
                    &why,
                )),
            }
        }
        for f in faults {
            self.drops += 1;
            if self.drops <= LOGGED_DROPS || self.drops.is_multiple_of(1000) {
                tracing::warn!(fault = ?f.fault, dropped = self.drops, "dropped a message from the network");
            }
            io.publish(OUT_FAULTS, f);
        }
    }
}

/// Sends `ask` over `link` and gathers the body's messages until its answer: the messages on
/// `outputs` (topic names) by port, the answer, and the faults to raise for what could not be
/// read (a message on a topic that is neither an output nor one of `inputs`, the brain's own).
pub(super) fn exchange(
    link: &SharedLink,
    inputs: &[Option<String>],
    outputs: &[Option<String>],
    ask: Payload,
    t_us: u64,
) -> Result<Exchanged, NodeError> {
    let mut link = link
        .lock()
        .map_err(|_| NodeError("the link's lock was poisoned by a panic".into()))?;
    link.send(ask).map_err(net)?;
    // The body steps a stretch of ticks in far less; longer, and it is stuck.
    let within = link.bound() * ANSWER_BOUNDS;
    let mut msgs = Vec::new();
    let mut faults = Vec::new();
    loop {
        match link.recv_answer(within).map_err(net)? {
            Received::Topic { topic, msg, .. } => {
                match outputs.iter().position(|o| o.as_deref() == Some(&topic)) {
                    Some(port) => msgs.push((port, msg)),
                    // The brain's own topics echo nothing: this is another publisher's.
                    None if inputs.iter().any(|i| i.as_deref() == Some(&topic)) => {}
                    None => faults.push(dropped(t_us, &topic, "not a topic the body publishes")),
                }
            }
            Received::Garbage { key, why } => faults.push(dropped(t_us, &key, &why)),
            Received::Control {
                payload: Payload::Refused { to, why },
                ..
            } => {
                if to == link.id() {
                    return Err(NodeError(format!("the body refused: {why}")));
                }
            }
            // A welcome again: the body's answer to a hello said again before the first was
            // answered (the brain says it every 250 ms until welcomed, and a body building a
            // large world may take longer); it answers nothing asked since.
            Received::Control {
                payload: Payload::Welcome(_),
                ..
            } => {}
            Received::Control { payload, .. } => return Ok((msgs, payload, faults)),
        }
    }
}

pub(super) fn net(e: NetError) -> NodeError {
    NodeError(format!("the body's link: {e}"))
}

fn dropped(t_us: u64, key: &str, why: &str) -> FaultEvent {
    FaultEvent {
        t_us,
        fault: Fault::MessageDropped {
            key: key.to_owned(),
            reason: why.to_owned(),
        },
    }
}

pub(super) fn expect_sent(what: &str, sent: u32, got: usize) -> Result<(), NodeError> {
    if sent as usize != got {
        return Err(NodeError(format!(
            "the body sent {sent} messages with its {what}, {got} arrived: the link lost or reordered some"
        )));
    }
    Ok(())
}

impl Node for RemoteBodyNode {
    fn start(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let (msgs, answer, faults) =
            exchange(&self.link, &self.inputs, &self.outputs, Payload::Start, 0)?;
        match answer {
            Payload::Started { sent } => expect_sent("start", sent, msgs.len())?,
            other => return Err(unexpected("started", &other)),
        }
        self.publish_all(io, msgs, faults);
        Ok(())
    }

    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        let t = io.tick().index;
        self.send_inputs(io, false)?;
        if self.stepped.is_none_or(|s| s < t) {
            let ticks = io.quiet_ticks();
            let asked = std::time::Instant::now();
            let (msgs, answer, faults) = exchange(
                &self.link,
                &self.inputs,
                &self.outputs,
                Payload::Step {
                    from_tick: t,
                    ticks,
                },
                io.now().us(),
            )?;
            let Payload::Stepped(Stepped {
                from_tick,
                last_tick,
                sent,
                world,
            }) = answer
            else {
                return Err(unexpected("stepped", &answer));
            };
            if from_tick != t || last_tick < t || last_tick - t >= ticks {
                return Err(NodeError(format!(
                    "asked the body to step ticks {t} to {}, it stepped {from_tick} to {last_tick}",
                    t + ticks - 1
                )));
            }
            let total: usize = sent.iter().map(|(_, n)| *n as usize).sum();
            expect_sent("step", total as u32, msgs.len())?;
            if sent.iter().any(|(k, _)| *k < t || *k > last_tick) {
                return Err(NodeError(format!(
                    "the body sent messages for ticks outside {t} to {last_tick}"
                )));
            }
            if let Ok(mut w) = self.world.lock() {
                w.extend(world.into_iter().map(|(k, b)| (k, b.into_vec())));
            }
            self.stepped = Some(last_tick);
            if let Ok(mut r) = self.trips.lock() {
                r.step_us
                    .push(asked.elapsed().as_micros().min(u128::from(u32::MAX)) as u32);
                r.ticks += last_tick - t + 1;
            }
            // Faults about what could not be read are this tick's; the body's messages belong
            // to the ticks that made them.
            self.publish_all(io, Vec::new(), faults);
            let mut msgs = msgs.into_iter();
            for (k, n) in sent {
                self.pending
                    .push_back((k, msgs.by_ref().take(n as usize).collect()));
            }
        }
        while self.pending.front().is_some_and(|(k, _)| *k <= t) {
            if let Some((_, msgs)) = self.pending.pop_front() {
                self.publish_all(io, msgs, Vec::new());
            }
        }
        Ok(())
    }

    fn stop(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.send_inputs(io, true)?;
        let (msgs, answer, faults) = exchange(
            &self.link,
            &self.inputs,
            &self.outputs,
            Payload::Stop,
            io.now().us(),
        )?;
        match answer {
            Payload::Stopped { sent } => expect_sent("stop", sent, msgs.len())?,
            other => return Err(unexpected("stopped", &other)),
        }
        self.publish_all(io, msgs, faults);
        Ok(())
    }

    fn wants_lookahead(&self) -> bool {
        true
    }
}

pub(super) fn unexpected(wanted: &str, got: &Payload) -> NodeError {
    NodeError(format!(
        "the body answered '{}' where '{wanted}' was due",
        got.name()
    ))
}
