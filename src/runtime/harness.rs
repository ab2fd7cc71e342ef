//! A node alone: feed it messages on its input ports, run it tick by tick, collect what it
//! publishes. For testing a node on recorded messages without the rest of its graph.

use std::sync::Arc;

use super::node::{Inbox, Io, Node, NodeError, NodeSpec};
use crate::clock::{Schedule, Tick};
use crate::msg::Msg;

/// Runs one node outside any graph.
pub struct Harness {
    node: Box<dyn Node>,
    spec: NodeSpec,
    inboxes: Vec<Inbox>,
    bound: Vec<bool>,
    schedule: Schedule,
    started: bool,
    last: Option<Tick>,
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

    fn call(&mut self, tick: Tick, phase: u8) -> Result<Vec<(String, Msg)>, NodeError> {
        let mut out = Vec::new();
        let mut stop = None;
        {
            let mut io = Io::new(tick, &mut self.inboxes, &self.bound, &mut out, &mut stop);
            match phase {
                0 => self.node.start(&mut io)?,
                1 => self.node.process(&mut io)?,
                _ => self.node.stop(&mut io)?,
            }
        }
        for b in &mut self.inboxes {
            b.fresh = false;
        }
        Ok(out
            .into_iter()
            .map(|(p, m)| (self.spec.outputs[p].name.to_owned(), m))
            .collect())
    }

    /// Starts the node (once), returning what it published.
    pub fn start(&mut self) -> Result<Vec<(String, Msg)>, NodeError> {
        self.started = true;
        let t = Tick::start();
        self.call(t, 0)
    }

    /// Stops the node at the last tick run, returning what it published.
    pub fn stop(&mut self) -> Result<Vec<(String, Msg)>, NodeError> {
        let t = self.last.unwrap_or_else(Tick::start);
        self.call(t, 2)
    }

    /// The index of the tick [`Harness::tick`] runs next.
    pub fn next_index(&self) -> u64 {
        self.last.map_or(0, |t| t.index + 1)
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
        out.extend(self.call(t, 1)?);
        Ok((t, out))
    }

    /// The next tick's time (us).
    pub fn next_us(&self) -> u64 {
        self.last
            .map_or(0, |t| t.now.us() + self.schedule.tick_us())
    }
}
