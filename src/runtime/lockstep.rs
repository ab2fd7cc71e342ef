//! The lockstep executor: one tick of the schedule after another, as fast as the CPU allows.
//! Within a tick the nodes run in the graph's order, each only if its rate fires (or, for
//! `on-input`, if an input has news); a message is delivered to its readers as soon as it is
//! published, or at the end of the tick on a delayed topic. Nothing depends on the wall clock,
//! so the same graph, seed and inputs give the same event log byte for byte.

use std::sync::Arc;

use super::graph::Graph;
use super::node::{Inbox, Io, Node, Rate};
use super::tap::{Phase, Published, Tap};
use super::{Stop, Wiring};
use crate::clock::{Schedule, Tick};
use crate::msg::Msg;
use crate::run::EventLog;

/// Runs a graph in lockstep.
pub struct Lockstep<'a> {
    graph: Graph,
    schedule: Schedule,
    nodes: Vec<Box<dyn Node + 'a>>,
    inboxes: Vec<Vec<Inbox>>,
    bound_out: Vec<Vec<bool>>,
    subs: Vec<Vec<(usize, usize)>>,
    deferred: Vec<(usize, Arc<Msg>)>,
    counts: Vec<u64>,
    log: EventLog,
    out: Vec<(usize, Msg)>,
    last: Option<Tick>,
    /// Wall time each node has spent in its calls (s): for the report, never in the log.
    wall: Vec<f64>,
    /// The index of the last tick [`Lockstep::run`] will run.
    last_index: Option<u64>,
    /// Each loop's period in ticks.
    loop_ticks: Vec<(crate::clock::LoopKind, u64)>,
    /// What sees every message routed.
    taps: Vec<Box<dyn Tap + 'a>>,
}

impl<'a> Lockstep<'a> {
    /// An executor for `graph` (its rates checked) on `schedule`, with `nodes` built for
    /// `graph.nodes` in the same order (a node may borrow what outlives the executor).
    pub fn new(graph: Graph, schedule: Schedule, nodes: Vec<Box<dyn Node + 'a>>) -> Self {
        let w = Wiring::of(&graph);
        let loop_ticks = schedule
            .loops()
            .iter()
            .map(|&(k, p)| (k, (p / schedule.tick_us()).max(1)))
            .collect();
        Self {
            inboxes: w.inboxes,
            bound_out: w.bound_out,
            subs: w.subs,
            counts: vec![0; graph.topics.len()],
            graph,
            schedule,
            nodes,
            deferred: Vec::new(),
            log: EventLog::default(),
            out: Vec::new(),
            last: None,
            wall: Vec::new(),
            last_index: None,
            loop_ticks,
            taps: Vec::new(),
        }
    }

    /// The executor, with `tap` seeing every message it routes ([`Tap`]).
    pub fn with_tap(mut self, tap: Box<dyn Tap + 'a>) -> Self {
        self.taps.push(tap);
        self
    }

    /// The lookahead of node `i` at `tick` ([`Io::quiet_ticks`]): 1 if another node runs in
    /// this tick (its loop fires, an on-input node has news, or news waits on a delayed topic), else the
    /// ticks until another node's loop fires next, within the run's last tick.
    fn quiet_ticks(&self, i: usize, tick: &Tick) -> u64 {
        if !self.deferred.is_empty() {
            return 1;
        }
        let mut quiet = u64::MAX;
        for (j, n) in self.graph.nodes.iter().enumerate() {
            if j == i {
                continue;
            }
            match n.rate {
                Rate::Loop(l) => {
                    if tick.fires(l) {
                        return 1;
                    }
                    if let Some(&(_, p)) = self.loop_ticks.iter().find(|(k, _)| *k == l) {
                        let next = p * (tick.index / p + 1);
                        quiet = quiet.min(next - tick.index);
                    }
                }
                // News wakes an on-input node; a node on a loop reads it when the loop fires.
                Rate::OnInput => {
                    if self.inboxes[j].iter().any(|b| b.fresh) {
                        return 1;
                    }
                }
                Rate::Link => {}
            }
        }
        if let Some(last) = self.last_index {
            quiet = quiet.min(last.saturating_sub(tick.index) + 1);
        }
        quiet.max(1)
    }

    /// Wall time each node has spent in its `start`, `process` and `stop` calls so far (s), in
    /// the graph's node order. Measured, so it differs from run to run; it is never logged.
    pub fn node_wall_s(&self) -> Vec<f64> {
        let mut w = self.wall.clone();
        w.resize(self.nodes.len(), 0.0);
        w
    }

    /// The graph.
    pub fn graph(&self) -> &Graph {
        &self.graph
    }

    /// The event log so far (the executor's messages and whatever the caller added).
    pub fn log(&self) -> &EventLog {
        &self.log
    }

    /// The event log, to add the caller's own events.
    pub fn log_mut(&mut self) -> &mut EventLog {
        &mut self.log
    }

    /// Messages published on topic `name` so far.
    pub fn count(&self, name: &str) -> u64 {
        self.graph.topic(name).map_or(0, |t| self.counts[t])
    }

    /// The last tick run.
    pub fn last_tick(&self) -> Option<Tick> {
        self.last
    }

    fn call(&mut self, i: usize, tick: Tick, phase: Phase) -> Result<(), Stop> {
        let mut stop_req = None;
        let quiet = if matches!(phase, Phase::Process) && self.nodes[i].wants_lookahead() {
            self.quiet_ticks(i, &tick)
        } else {
            1
        };
        let r = {
            let mut io = Io::new(
                tick,
                &mut self.inboxes[i],
                &self.bound_out[i],
                &mut self.out,
                &mut stop_req,
            )
            .with_quiet_ticks(quiet);
            let node = &mut self.nodes[i];
            let t0 = std::time::Instant::now();
            let r = match phase {
                Phase::Start => node.start(&mut io),
                Phase::Process => node.process(&mut io),
                Phase::Stop => node.stop(&mut io),
            };
            if self.wall.len() <= i {
                self.wall.resize(i + 1, 0.0);
            }
            self.wall[i] += t0.elapsed().as_secs_f64();
            r
        };
        for b in &mut self.inboxes[i] {
            b.fresh = false;
        }
        let name = &self.graph.nodes[i].name;
        r.map_err(|e| Stop::NodeFailed {
            node: name.clone(),
            error: e.0,
        })?;
        self.route(i, tick, phase)?;
        match stop_req {
            Some(r) => Err(r.into_stop(self.graph.nodes[i].name.clone())),
            None => Ok(()),
        }
    }

    fn route(&mut self, i: usize, tick: Tick, phase: Phase) -> Result<(), Stop> {
        let def = &self.graph.nodes[i];
        let mut tapped = Ok(());
        for (port, msg) in self.out.drain(..) {
            let Some(t) = def.outputs.get(port).copied().flatten() else {
                continue;
            };
            let topic = &self.graph.topics[t];
            if let Some(e) = super::type_mismatch(&def.name, topic, &msg) {
                return Err(e);
            }
            self.counts[t] += 1;
            if topic.log {
                self.log.push_msg(tick.now.us(), &topic.name, &msg);
            }
            if tapped.is_ok() {
                let p = Published {
                    phase,
                    tick,
                    node: &def.name,
                    topic: &topic.name,
                    msg: &msg,
                };
                tapped = super::tap::publish_all(&mut self.taps, &p);
            }
            let m = Arc::new(msg);
            if topic.delay {
                self.deferred.push((t, m));
            } else {
                for &(n, p) in &self.subs[t] {
                    self.inboxes[n][p].deliver(m.clone());
                }
            }
        }
        tapped
    }

    /// Starts every node, in order, at the schedule's start ([`Schedule::start_tick`]: time
    /// zero, or the tick a resumed run takes over at).
    pub fn start(&mut self) -> Result<(), Stop> {
        let tick = self.schedule.start_tick();
        for k in 0..self.graph.order.len() {
            let i = self.graph.order[k];
            self.call(i, tick, Phase::Start)?;
        }
        self.flush_deferred();
        Ok(())
    }

    fn flush_deferred(&mut self) {
        for (t, m) in self.deferred.drain(..) {
            for &(n, p) in &self.subs[t] {
                self.inboxes[n][p].deliver(m.clone());
            }
        }
    }

    /// Runs the next tick of the schedule.
    pub fn tick(&mut self) -> Result<Tick, Stop> {
        let tick = self.schedule.next_tick();
        self.last = Some(tick);
        for k in 0..self.graph.order.len() {
            let i = self.graph.order[k];
            let fires = match self.graph.nodes[i].rate {
                Rate::Loop(l) => tick.fires(l),
                Rate::OnInput => self.inboxes[i].iter().any(|b| b.fresh),
                // Resolved by Graph::check_rates; a graph that skipped it runs the node never.
                Rate::Link => false,
            };
            if fires {
                self.call(i, tick, Phase::Process)?;
            }
        }
        self.flush_deferred();
        Ok(tick)
    }

    /// Runs `ticks` ticks, or until `interrupted` names a signal, a node fails or asks to stop;
    /// `observe` sees every tick after the nodes ran. The nodes are stopped in every case.
    pub fn run(
        &mut self,
        ticks: u64,
        interrupted: &dyn Fn() -> Option<i32>,
        observe: &mut dyn FnMut(&Tick, &mut EventLog),
    ) -> Stop {
        let first = self.schedule.next_index();
        self.last_index = Some((first + ticks).saturating_sub(1));
        let mut why = self.start().err();
        if why.is_none() {
            for _ in 0..ticks {
                if let Some(sig) = interrupted() {
                    why = Some(Stop::Signal { signal: sig });
                    break;
                }
                match self.tick() {
                    Ok(t) => observe(&t, &mut self.log),
                    Err(e) => {
                        why = Some(e);
                        break;
                    }
                }
            }
        }
        let stopped = self.stop_nodes();
        why.or(stopped).unwrap_or(Stop::Finished)
    }

    /// Stops every node (in order, at the last tick's time), after delivering what the last
    /// tick left on delayed topics (a last command reaches its reader's `stop`); the first
    /// failure, if any.
    pub fn stop_nodes(&mut self) -> Option<Stop> {
        self.flush_deferred();
        let tick = self.last.unwrap_or_else(|| self.schedule.start_tick());
        let mut first = None;
        for k in 0..self.graph.order.len() {
            let i = self.graph.order[k];
            if let Err(e) = self.call(i, tick, Phase::Stop)
                && first.is_none()
                && !matches!(e, Stop::Requested { .. } | Stop::Completed { .. })
            {
                first = Some(e);
            }
        }
        self.flush_deferred();
        first
    }
}
