//! The real-time executor: the same graph, paced by the wall clock. The body (and any other
//! node at the 0.5 ms DSP rate) runs on the clock thread, which sleeps and then spins up to each
//! tick's due time; every other node is a task on a tokio runtime, woken by the clock when its
//! loop fires or by a publisher when an input arrives. Sensor topics hold the newest value (a
//! late reader skips what it missed), command topics queue.
//!
//! Each node's lateness is measured at every activation: how long after the tick's due time
//! its `process` started. A period whose wake-up found the node still busy with the one before
//! is a missed period. A real-time run is not reproducible: its event log has the same form
//! as a lockstep run's, in the order things happened.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde::Serialize;
use tokio::sync::watch;

use super::graph::Graph;
use super::node::{Inbox, Io, Node, Rate};
use super::tap::{Phase, Published, Tap};
use super::{Stop, Wiring};
use crate::clock::{LoopKind, Schedule, Tick};
use crate::msg::Msg;
use crate::run::EventLog;

/// One node's lateness in a real-time run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeLateness {
    /// The node.
    pub node: String,
    /// Its rate.
    pub rate: &'static str,
    /// Its period (us); 0 for on-input.
    pub period_us: u64,
    /// Times it ran.
    pub activations: u64,
    /// Median lateness (us).
    pub p50_us: f64,
    /// 99th percentile (us).
    pub p99_us: f64,
    /// Largest (us).
    pub max_us: f64,
    /// Periods it missed because it was still busy.
    pub missed: u64,
}

/// What a real-time run gives back.
#[derive(Debug)]
pub struct RealtimeOutcome {
    /// Why it ended.
    pub stop: Stop,
    /// Each node's lateness.
    pub lateness: Vec<NodeLateness>,
    /// The event log.
    pub log: EventLog,
    /// Messages per topic, by name.
    pub counts: Vec<(String, u64)>,
    /// Ticks run.
    pub ticks: u64,
}

#[derive(Clone, Copy)]
struct Wake {
    tick: Tick,
    due: Instant,
}

struct Shared {
    graph: Graph,
    inboxes: Vec<Mutex<Vec<Inbox>>>,
    bound_out: Vec<Vec<bool>>,
    subs: Vec<Vec<(usize, usize)>>,
    /// Wakers of on-input nodes (tasks), by node; emptied at the end, which ends those tasks.
    on_input: Mutex<Vec<Option<watch::Sender<Option<Wake>>>>>,
    log: Mutex<EventLog>,
    /// What sees every message routed ([`Tap`]).
    taps: Mutex<Vec<Box<dyn Tap>>>,
    counts: Vec<AtomicU64>,
    failure: Mutex<Option<Stop>>,
}

impl Shared {
    fn fail(&self, s: Stop) {
        if let Ok(mut f) = self.failure.lock()
            && f.is_none()
        {
            *f = Some(s);
        }
    }

    fn route(&self, node: usize, tick: Tick, phase: Phase, out: &mut Vec<(usize, Msg)>) {
        let def = &self.graph.nodes[node];
        for (port, msg) in out.drain(..) {
            let Some(t) = def.outputs.get(port).copied().flatten() else {
                continue;
            };
            let topic = &self.graph.topics[t];
            if let Some(e) = super::type_mismatch(&def.name, topic, &msg) {
                self.fail(e);
                continue;
            }
            self.counts[t].fetch_add(1, Ordering::Relaxed);
            if topic.log
                && let Ok(mut l) = self.log.lock()
            {
                l.push_msg(tick.now.us(), &topic.name, &msg);
            }
            if let Ok(mut taps) = self.taps.lock() {
                let p = Published {
                    phase,
                    tick,
                    node: &def.name,
                    topic: &topic.name,
                    msg: &msg,
                };
                if let Err(stop) = super::tap::publish_all(&mut taps, &p) {
                    self.fail(stop);
                }
            }
            let m = Arc::new(msg);
            for &(n, p) in &self.subs[t] {
                if let Ok(mut b) = self.inboxes[n].lock() {
                    b[p].deliver(m.clone());
                }
                if let Ok(wakers) = self.on_input.lock()
                    && let Some(w) = wakers.get(n).and_then(Option::as_ref)
                {
                    w.send_replace(Some(Wake {
                        tick,
                        due: Instant::now(),
                    }));
                }
            }
        }
    }

    /// Runs one phase of node `i`; `false` if the node failed.
    fn call(&self, i: usize, node: &mut dyn Node, tick: Tick, phase: Phase) -> bool {
        let mut out = Vec::new();
        let mut stop_req = None;
        // The node works on a snapshot of its inboxes, taken under the lock (the queues handed
        // over, the news marked seen): a publisher never waits for a slow node, and what arrives
        // meanwhile is there for its next activation.
        let mut inbox: Vec<Inbox> = {
            let Ok(mut shared) = self.inboxes[i].lock() else {
                return false;
            };
            shared
                .iter_mut()
                .map(|b| {
                    let snapshot = b.clone();
                    b.queue.clear();
                    b.fresh = false;
                    snapshot
                })
                .collect()
        };
        let r = {
            let mut io = Io::new(
                tick,
                &mut inbox,
                &self.bound_out[i],
                &mut out,
                &mut stop_req,
            );
            match phase {
                Phase::Start => node.start(&mut io),
                Phase::Process => node.process(&mut io),
                Phase::Stop => node.stop(&mut io),
            }
        };
        // Commands the node did not take stay queued, ahead of those that came meanwhile.
        if inbox.iter().any(|b| !b.queue.is_empty())
            && let Ok(mut shared) = self.inboxes[i].lock()
        {
            for (s, mut local) in shared.iter_mut().zip(inbox) {
                local.queue.append(&mut s.queue);
                s.queue = local.queue;
            }
        }
        let name = &self.graph.nodes[i].name;
        if let Err(e) = r {
            self.fail(Stop::NodeFailed {
                node: name.clone(),
                error: e.0,
            });
            return false;
        }
        self.route(i, tick, phase, &mut out);
        if let Some(r) = stop_req {
            self.fail(r.into_stop(name.clone()));
        }
        true
    }
}

#[derive(Default)]
struct Recorder {
    late_us: Vec<u32>,
    missed: u64,
}

impl Recorder {
    fn record(&mut self, due: Instant) {
        let late = Instant::now().saturating_duration_since(due).as_micros();
        self.late_us.push(u32::try_from(late).unwrap_or(u32::MAX));
    }

    fn report(mut self, node: &str, rate: Rate, period_us: u64) -> NodeLateness {
        self.late_us.sort_unstable();
        let s = &self.late_us;
        let pct = |p: f64| {
            if s.is_empty() {
                0.0
            } else {
                f64::from(s[((s.len() - 1) as f64 * p).round() as usize])
            }
        };
        NodeLateness {
            node: node.to_owned(),
            rate: rate.name(),
            period_us,
            activations: s.len() as u64,
            p50_us: pct(0.5),
            p99_us: pct(0.99),
            max_us: s.last().map_or(0.0, |&m| f64::from(m)),
            missed: self.missed,
        }
    }
}

/// Runs `graph` (rates checked) on `schedule` in real time for `ticks` ticks, or until a signal
/// (`interrupted`), a node failure or a node's request; `observe` sees every tick on the clock
/// thread after the inline nodes ran. `spin` is how long before each due time the clock stops
/// sleeping and spins. `taps` see every message routed, from whichever thread routes it.
#[allow(clippy::too_many_arguments)]
pub fn run(
    graph: Graph,
    schedule: Schedule,
    nodes: Vec<Box<dyn Node>>,
    ticks: u64,
    spin: Duration,
    interrupted: &dyn Fn() -> Option<i32>,
    observe: &mut dyn FnMut(&Tick, &mut EventLog),
    taps: Vec<Box<dyn Tap>>,
) -> Result<RealtimeOutcome, std::io::Error> {
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get().max(1));
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(workers)
        .thread_name("robotd-node")
        .enable_time()
        .build()?;
    let w = Wiring::of(&graph);
    let periods: Vec<(LoopKind, u64)> = schedule.loops().to_vec();
    let period_of = |r: Rate| match r {
        Rate::Loop(k) => periods.iter().find(|(l, _)| *l == k).map_or(0, |p| p.1),
        _ => 0,
    };
    let inline: Vec<bool> = graph
        .nodes
        .iter()
        .map(|n| n.rate == Rate::Loop(LoopKind::Dsp))
        .collect();
    let mut wakers: Vec<Option<watch::Sender<Option<Wake>>>> = Vec::new();
    let mut receivers = Vec::new();
    for &is_inline in &inline {
        if is_inline {
            wakers.push(None);
            receivers.push(None);
        } else {
            let (tx, rx) = watch::channel(None);
            wakers.push(Some(tx));
            receivers.push(Some(rx));
        }
    }
    let on_input = graph
        .nodes
        .iter()
        .zip(wakers.iter_mut())
        .map(|(n, w)| {
            if n.rate == Rate::OnInput {
                w.take()
            } else {
                None
            }
        })
        .collect();
    let shared = Arc::new(Shared {
        counts: (0..graph.topics.len()).map(|_| AtomicU64::new(0)).collect(),
        inboxes: w.inboxes.into_iter().map(Mutex::new).collect(),
        bound_out: w.bound_out,
        subs: w.subs,
        on_input: Mutex::new(on_input),
        log: Mutex::new(EventLog::default()),
        taps: Mutex::new(taps),
        failure: Mutex::new(None),
        graph,
    });
    let tick_us = schedule.tick_us();
    let zero = schedule.start_tick();

    // Start every node in order, on this thread.
    let mut nodes: Vec<Option<Box<dyn Node>>> = nodes.into_iter().map(Some).collect();
    for &i in &shared.graph.order {
        if let Some(n) = nodes[i].as_mut() {
            shared.call(i, n.as_mut(), zero, Phase::Start);
        }
    }

    // Tasks for the nodes off the clock thread.
    let mut handles = Vec::new();
    for (i, slot) in nodes.iter_mut().enumerate() {
        if inline[i] {
            continue;
        }
        let (Some(mut node), Some(mut rx)) = (slot.take(), receivers[i].take()) else {
            continue;
        };
        let sh = shared.clone();
        let def = &shared.graph.nodes[i];
        let period_ticks = (period_of(def.rate) / tick_us).max(1);
        let rate = def.rate;
        handles.push(rt.spawn(async move {
            let mut rec = Recorder::default();
            let mut last: Option<u64> = None;
            let mut tick = zero;
            while rx.changed().await.is_ok() {
                let Some(w) = *rx.borrow_and_update() else {
                    continue;
                };
                if let (Rate::Loop(_), Some(l)) = (rate, last) {
                    let gap = w.tick.index.saturating_sub(l) / period_ticks;
                    rec.missed += gap.saturating_sub(1);
                }
                last = Some(w.tick.index);
                tick = w.tick;
                rec.record(w.due);
                if !sh.call(i, node.as_mut(), w.tick, Phase::Process) {
                    break;
                }
            }
            sh.call(i, node.as_mut(), tick, Phase::Stop);
            (i, rec)
        }));
    }

    // The clock.
    let mut schedule = schedule;
    let start = Instant::now();
    let mut inline_rec: Vec<Recorder> = (0..nodes.len()).map(|_| Recorder::default()).collect();
    let mut ran = 0;
    let mut last_tick = zero;
    let mut stop = Stop::Finished;
    for _ in 0..ticks {
        if let Some(sig) = interrupted() {
            stop = Stop::Signal { signal: sig };
            break;
        }
        if let Some(f) = shared.failure.lock().ok().and_then(|f| f.clone()) {
            stop = f;
            break;
        }
        let tick = schedule.next_tick();
        let due = start + Duration::from_micros(tick.now.us() - zero.now.us());
        wait_until(due, spin);
        for &i in &shared.graph.order {
            let def = &shared.graph.nodes[i];
            let fires = match def.rate {
                Rate::Loop(k) => tick.fires(k),
                _ => false,
            };
            if !fires {
                continue;
            }
            if let Some(n) = nodes[i].as_mut() {
                inline_rec[i].record(due);
                shared.call(i, n.as_mut(), tick, Phase::Process);
            } else if let Some(w) = &wakers[i] {
                w.send_replace(Some(Wake { tick, due }));
            }
        }
        if let Ok(mut l) = shared.log.lock() {
            observe(&tick, &mut l);
        }
        ran += 1;
        last_tick = tick;
    }
    if stop == Stop::Finished
        && let Some(f) = shared.failure.lock().ok().and_then(|f| f.clone())
    {
        stop = f;
    }
    // Closing the wakers ends the tasks, which stop their nodes.
    drop(wakers);
    if let Ok(mut w) = shared.on_input.lock() {
        w.iter_mut().for_each(|w| *w = None);
    }
    let mut recs: Vec<Option<Recorder>> = inline_rec.into_iter().map(Some).collect();
    let done = rt.block_on(async {
        let mut out = Vec::new();
        for h in handles {
            if let Ok(r) = h.await {
                out.push(r);
            }
        }
        out
    });
    for (i, r) in done {
        recs[i] = Some(r);
    }
    for &i in &shared.graph.order {
        if let Some(n) = nodes[i].as_mut() {
            shared.call(i, n.as_mut(), last_tick, Phase::Stop);
        }
    }
    let g = &shared.graph;
    let lateness = g
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            recs[i]
                .take()
                .unwrap_or_default()
                .report(&n.name, n.rate, period_of(n.rate))
        })
        .collect();
    let counts = g
        .topics
        .iter()
        .zip(&shared.counts)
        .map(|(t, c)| (t.name.clone(), c.load(Ordering::Relaxed)))
        .collect();
    let log = shared.log.lock().map(|l| l.clone()).unwrap_or_default();
    Ok(RealtimeOutcome {
        stop,
        lateness,
        log,
        counts,
        ticks: ran,
    })
}

/// Sleeps until `spin` before `due`, then spins to it.
fn wait_until(due: Instant, spin: Duration) {
    loop {
        let now = Instant::now();
        if now >= due {
            return;
        }
        let left = due - now;
        if left > spin {
            std::thread::sleep(left - spin);
        } else {
            std::hint::spin_loop();
        }
    }
}
