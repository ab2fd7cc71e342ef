//! A node alone: feed it messages on its input ports, run it tick by tick, collect what it
//! publishes. For testing a node on recorded messages without the rest of its graph.

use std::sync::Arc;

use super::node::{Inbox, Io, Node, NodeError, NodeSpec, StopRequest};
use crate::clock::{Schedule, Tick};
use crate::msg::Msg;

/// Which of a node's calls to make.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Call {
    Start,
    Process,
    Stop,
}

/// Runs one node outside any graph.
pub struct Harness {
    node: Box<dyn Node>,
    spec: NodeSpec,
    inboxes: Vec<Inbox>,
    bound: Vec<bool>,
    schedule: Schedule,
    started: bool,
    last: Option<Tick>,
    /// The node's request to end the run, not taken yet.
    stop_request: Option<StopRequest>,
}

impl Harness {
    /// `node` of kind `spec` on `schedule`; `queued[i]` says whether input `i` is bound to a
    /// command topic (every message kept) or a sensor topic (the newest). Every output counts
    /// as bound.
    pub fn new(node: Box<dyn Node>, spec: NodeSpec, schedule: Schedule, queued: &[bool]) -> Self {
        Self {
            inboxes: (0..spec.inputs.len())
                .map(|i| Inbox::bound(queued.get(i).copied().unwrap_or(false)))
                .collect(),
            bound: vec![true; spec.outputs.len()],
            node,
            spec,
            schedule,
            started: false,
            last: None,
            stop_request: None,
        }
    }

    /// Binds only the outputs `bound[i]` says are bound (a node may skip the work of an
    /// unbound one, such as rendering a camera frame nobody reads).
    pub fn with_bound(mut self, bound: Vec<bool>) -> Self {
        self.bound = bound;
        self.bound.resize(self.spec.outputs.len(), false);
        self
    }

    /// Delivers `msg` on input `port` (by name); an error if the port does not exist or takes
    /// another type.
    pub fn feed(&mut self, port: &str, msg: Msg) -> Result<(), String> {
        let i = self
            .spec
            .inputs
            .iter()
            .position(|p| p.name == port)
            .ok_or_else(|| format!("kind '{}' has no input '{port}'", self.spec.kind))?;
        if self.spec.inputs[i].ty != msg.ty() {
            return Err(format!(
                "input '{port}' takes {}, not {}",
                self.spec.inputs[i].ty,
                msg.ty()
            ));
        }
        self.inboxes[i].deliver(Arc::new(msg));
        Ok(())
    }

    fn call(&mut self, tick: Tick, call: Call) -> Result<Vec<(String, Msg)>, NodeError> {
        let mut out = Vec::new();
        let mut stop = None;
        {
            let mut io = Io::new(tick, &mut self.inboxes, &self.bound, &mut out, &mut stop);
            match call {
                Call::Start => self.node.start(&mut io)?,
                Call::Process => self.node.process(&mut io)?,
                Call::Stop => self.node.stop(&mut io)?,
            }
        }
        for b in &mut self.inboxes {
            b.fresh = false;
        }
        if self.stop_request.is_none() {
            self.stop_request = stop;
        }
        Ok(out
            .into_iter()
            .map(|(p, m)| (self.spec.outputs[p].name.to_owned(), m))
            .collect())
    }

    /// Starts the node, returning what it published: at time zero, or at the tick its clock
    /// was moved on to ([`Harness::skip_to`]).
    pub fn start(&mut self) -> Result<Vec<(String, Msg)>, NodeError> {
        self.started = true;
        let t = self.schedule.start_tick();
        self.call(t, Call::Start)
    }

    /// Stops the node at the last tick run, returning what it published.
    pub fn stop(&mut self) -> Result<Vec<(String, Msg)>, NodeError> {
        let t = self.last.unwrap_or_else(|| self.schedule.start_tick());
        self.call(t, Call::Stop)
    }

    /// The node's request to end the run ([`Io::request_stop`], [`Io::complete`]), the first it
    /// made, taken.
    pub fn take_stop_request(&mut self) -> Option<StopRequest> {
        self.stop_request.take()
    }

    /// The index of the tick [`Harness::tick`] runs next.
    pub fn next_index(&self) -> u64 {
        self.schedule.next_index()
    }

    /// Runs the node at the next tick, returning the tick and what it published (by port
    /// name), starting it first if nobody did.
    pub fn tick(&mut self) -> Result<(Tick, Vec<(String, Msg)>), NodeError> {
        let mut out = if self.started {
            Vec::new()
        } else {
            self.start()?
        };
        let t = self.schedule.next_tick();
        self.last = Some(t);
        out.extend(self.call(t, Call::Process)?);
        Ok((t, out))
    }

    /// Runs the node at tick `index` and not at the ticks before it that it has not run (a
    /// node on a slower loop than the tick, run only when its loop fires), starting it first
    /// if nobody did; an error for a tick it has already run.
    pub fn tick_at(&mut self, index: u64) -> Result<(Tick, Vec<(String, Msg)>), NodeError> {
        if index < self.next_index() {
            return Err(NodeError(format!(
                "node '{}' was asked to run tick {index}, after tick {}",
                self.spec.kind,
                self.next_index().saturating_sub(1)
            )));
        }
        self.schedule.skip_to(index);
        self.tick()
    }

    /// Moves the node's clock on to tick `index` without running it: a node taking over a
    /// world at that time (a run resumed mid-way).
    pub fn skip_to(&mut self, index: u64) {
        self.schedule.skip_to(index);
    }

    /// The next tick's time (us).
    pub fn next_us(&self) -> u64 {
        self.last
            .map_or(0, |t| t.now.us() + self.schedule.tick_us())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::LoopKind;
    use crate::msg::{MsgType, Said};
    use crate::runtime::node::Port;

    /// Says each tick it runs at, and asks to end the run at tick 7.
    struct Teller;

    const TELLER: NodeSpec = NodeSpec {
        kind: "teller",
        about: "says when it runs",
        inputs: &[Port::new("in", MsgType::Said)],
        outputs: &[Port::new("out", MsgType::Said)],
    };

    impl Node for Teller {
        fn start(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
            self.process(io)
        }
        fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
            let news = io.take_news(0).len() as u32;
            io.publish(
                0,
                Said {
                    stamp_us: io.now().us(),
                    trial: news,
                    word: io.tick().index.to_string(),
                    about: String::new(),
                },
            );
            if io.tick().index == 7 {
                io.complete("seven");
            }
            Ok(())
        }
    }

    fn said(out: &[(String, Msg)]) -> Vec<(u64, u32)> {
        out.iter()
            .filter_map(|(_, m)| match m {
                Msg::Said(s) => Some((s.stamp_us, s.trial)),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_node_run_only_at_the_ticks_asked_sees_those_ticks_and_its_news() {
        let schedule = Schedule::new(500, &[(LoopKind::Dsp, 500)]);
        let mut h = Harness::new(Box::new(Teller), TELLER, schedule, &[true]);
        h.skip_to(3);
        assert_eq!(
            said(&h.start().unwrap()),
            vec![(1500, 0)],
            "started at tick 3"
        );
        let said_before = Msg::from(Said {
            stamp_us: 0,
            trial: 0,
            word: "x".into(),
            about: String::new(),
        });
        h.feed("in", said_before.clone()).unwrap();
        h.feed("in", said_before).unwrap();
        let (t, out) = h.tick_at(5).unwrap();
        assert_eq!(t.index, 5);
        assert_eq!(said(&out), vec![(2500, 2)], "two queued messages passed on");
        assert!(h.take_stop_request().is_none());
        assert!(h.tick_at(5).is_err(), "a tick already run");
        let (_, out) = h.tick_at(7).unwrap();
        assert_eq!(said(&out), vec![(3500, 0)]);
        let stop = h.take_stop_request().expect("asked to end");
        assert!(stop.complete && stop.why == "seven");
        assert!(h.take_stop_request().is_none(), "taken once");
    }
}
