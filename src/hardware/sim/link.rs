//! The simulated link between brain and joint servos: Mybot-KSR's CAN bus with its DSP nodes,
//! or the TX-40's controller interface.

use crate::clock::{LoopKind, Tick};
use crate::config::BodyConfig;
use crate::hardware::can::{
    CanBus, CanMaster, Endpoint, MasterEvent, NodeLayout, SYNC_ID, WireTarget, decode_command,
    state_frames,
};
use crate::hardware::dsp::JointServo;
use crate::hardware::{
    Fault, FaultEvent, JointState, JointTarget, JointTargets, LinkStats, SensorFrame,
};
use crate::msg::BusLoad;
use crate::robot::{LinkSpec, RobotSpec};

#[derive(Debug, Clone)]
struct SimNode {
    id: u8,
    dofs: Vec<usize>,
    dead_from_us: Option<u64>,
}

impl SimNode {
    fn alive(&self, now_us: u64) -> bool {
        self.dead_from_us.is_none_or(|t| now_us < t)
    }
}

/// Mybot-KSR's bus: the master, the bus model and the DSP nodes' protocol side.
#[derive(Debug, Clone)]
pub struct CanLink {
    master: CanMaster,
    bus: CanBus,
    nodes: Vec<SimNode>,
    cycle_ns: u64,
    tick_ns: u64,
    stats: LinkStats,
    load_sum: f64,
    refusal_reported: bool,
}

/// The TX-40 controller interface: targets and states exchanged once per controller period.
#[derive(Debug, Clone)]
pub struct ControllerLink {
    pending: Vec<Option<JointTarget>>,
    stats: LinkStats,
}

/// Either link.
#[derive(Debug, Clone)]
pub enum SimLink {
    /// CAN bus to DSP nodes.
    Can(Box<CanLink>),
    /// Direct controller interface.
    Controller(ControllerLink),
}

impl SimLink {
    /// The link of `spec`, starting with the joints at `q0`.
    pub fn new(spec: &RobotSpec, config: &BodyConfig, seed: u64, q0: &[f64]) -> Self {
        match &spec.link {
            LinkSpec::Can { nodes } => {
                let layouts: Vec<NodeLayout> = nodes
                    .iter()
                    .map(|n| NodeLayout {
                        id: n.id,
                        name: n.name.clone(),
                        dofs: n
                            .joints
                            .iter()
                            .map(|j| spec.dof(j).expect("validated when the robot was loaded"))
                            .collect(),
                    })
                    .collect();
                let dead_from = (config.faults.dead_after_s * 1e6).round() as u64;
                let sim_nodes = layouts
                    .iter()
                    .map(|l| SimNode {
                        id: l.id,
                        dofs: l.dofs.clone(),
                        dead_from_us: config
                            .faults
                            .dead_nodes
                            .contains(&l.id)
                            .then_some(dead_from),
                    })
                    .collect();
                SimLink::Can(Box::new(CanLink {
                    master: CanMaster::new(layouts, config.can.deadline_cycles, q0.to_vec()),
                    bus: CanBus::new(
                        config.can.bitrate,
                        config.faults.drop_rate,
                        config.faults.delay_us * 1000,
                        seed,
                    ),
                    nodes: sim_nodes,
                    cycle_ns: config.schedule.can_cycle_us * 1000,
                    tick_ns: config.schedule.dsp_period_us * 1000,
                    stats: LinkStats {
                        kind: "can",
                        ..LinkStats::default()
                    },
                    load_sum: 0.0,
                    refusal_reported: false,
                }))
            }
            LinkSpec::Controller => SimLink::Controller(ControllerLink {
                pending: vec![None; q0.len()],
                stats: LinkStats {
                    kind: "controller",
                    ..LinkStats::default()
                },
            }),
        }
    }

    /// The loop on which the link exchanges targets and states.
    pub fn cycle_loop(&self) -> LoopKind {
        match self {
            SimLink::Can(_) => LoopKind::CanCycle,
            SimLink::Controller(_) => LoopKind::Controller,
        }
    }

    /// Takes the brain's targets; they leave at the next cycle.
    pub fn command(&mut self, targets: &JointTargets, now_us: u64, faults: &mut Vec<FaultEvent>) {
        match self {
            SimLink::Can(can) => {
                let mut refused = false;
                for (d, t) in targets.iter().enumerate() {
                    if let Some(t) = t {
                        let wire = match *t {
                            JointTarget::Position(p) => WireTarget::Position(p),
                            JointTarget::Velocity(v) => WireTarget::Velocity(v),
                        };
                        refused |= !can.master.set_target(d, wire);
                    }
                }
                if refused && !can.refusal_reported {
                    can.refusal_reported = true;
                    faults.push(FaultEvent {
                        t_us: now_us,
                        fault: Fault::CommandRefused {
                            reason: "the CAN master is in a safe hold".into(),
                        },
                    });
                }
            }
            SimLink::Controller(c) => {
                for (p, t) in c.pending.iter_mut().zip(targets) {
                    if t.is_some() {
                        *p = *t;
                    }
                }
            }
        }
    }

    /// Runs the link's part of a tick: cycles, frame deliveries, servo targets and the
    /// brain's view of the joint states.
    pub fn on_tick(
        &mut self,
        tick: &Tick,
        servos: &mut [JointServo],
        q: &[f64],
        qd: &[f64],
        sensors: &mut SensorFrame,
        faults: &mut Vec<FaultEvent>,
    ) {
        let now_us = tick.now.us();
        match self {
            SimLink::Controller(c) => {
                if tick.fires(LoopKind::Controller) {
                    for (s, p) in servos.iter_mut().zip(c.pending.iter_mut()) {
                        if let Some(t) = p.take() {
                            s.set_target(t);
                        }
                    }
                    for (js, (&p, &v)) in sensors.joints.iter_mut().zip(q.iter().zip(qd)) {
                        *js = JointState {
                            position: p,
                            velocity: v,
                        };
                    }
                    sensors.stamp = tick.now;
                    c.stats.cycles += 1;
                }
            }
            SimLink::Can(can) => {
                let now_ns = now_us * 1000;
                if tick.fires(LoopKind::CanCycle) {
                    if can.stats.cycles > 0 {
                        let s = can.bus.end_cycle();
                        let load = (s.bits * can.bus.bit_ns()) as f64 / can.cycle_ns as f64;
                        can.stats.frames += u64::from(s.frames);
                        can.stats.dropped += u64::from(s.dropped);
                        can.stats.bits_max = can.stats.bits_max.max(s.bits);
                        can.stats.bus_load_max = can.stats.bus_load_max.max(load);
                        can.load_sum += load;
                        can.stats.bus_load_mean = can.load_sum / can.stats.cycles as f64;
                        can.stats.last_cycle = Some(BusLoad {
                            stamp_us: now_us,
                            frames: s.frames,
                            dropped: s.dropped,
                            bits: s.bits,
                            load,
                        });
                    }
                    if can.bus.backlog() > 0 {
                        faults.push(FaultEvent {
                            t_us: now_us,
                            fault: Fault::BusOverrun {
                                backlog: can.bus.backlog(),
                            },
                        });
                    }
                    let (frames, events) = can.master.begin_cycle();
                    for f in frames {
                        can.bus.queue(now_ns, Endpoint::Master, f);
                    }
                    for e in events {
                        faults.push(FaultEvent {
                            t_us: now_us,
                            fault: match e {
                                MasterEvent::DeadlineMissed {
                                    node,
                                    name,
                                    in_a_row,
                                } => Fault::DeadlineMissed {
                                    node,
                                    name,
                                    in_a_row,
                                },
                                MasterEvent::NodeDead { node, name, cycles } => {
                                    Fault::NodeDead { node, name, cycles }
                                }
                                MasterEvent::NodeRecovered { node, name } => {
                                    Fault::NodeRecovered { node, name }
                                }
                                MasterEvent::SafeHold { reason } => Fault::SafeHold { reason },
                            },
                        });
                    }
                    can.stats.cycles += 1;
                }
                let mut got_states = false;
                for d in can.bus.take_arrived(now_ns) {
                    if d.from != Endpoint::Master {
                        can.master.receive(&d.frame);
                        got_states = true;
                        continue;
                    }
                    for node in can.nodes.iter().filter(|n| n.alive(now_us)) {
                        if d.frame.id() == SYNC_ID {
                            // Each DSP samples its joints at SYNC and answers.
                            let states: Vec<(f64, f64)> =
                                node.dofs.iter().map(|&j| (q[j], qd[j])).collect();
                            for f in state_frames(node.id, &states) {
                                can.bus.queue(d.at_ns, Endpoint::Node(node.id), f);
                            }
                        } else if let Some((id, first, targets)) = decode_command(&d.frame) {
                            if id != node.id {
                                continue;
                            }
                            for (k, t) in targets.into_iter().enumerate() {
                                if let Some(&dof) = node.dofs.get(first + k) {
                                    servos[dof].set_target(match t {
                                        WireTarget::Position(p) => JointTarget::Position(p),
                                        WireTarget::Velocity(v) => JointTarget::Velocity(v),
                                    });
                                }
                            }
                        }
                    }
                }
                can.bus.advance(now_ns + can.tick_ns);
                if got_states {
                    let (p, v) = (can.master.positions(), can.master.velocities());
                    for (d, js) in sensors.joints.iter_mut().enumerate() {
                        *js = JointState {
                            position: p[d],
                            velocity: v[d],
                        };
                    }
                    sensors.stamp = tick.now;
                }
            }
        }
    }

    /// Traffic so far.
    pub fn stats(&self) -> LinkStats {
        match self {
            SimLink::Can(c) => c.stats.clone(),
            SimLink::Controller(c) => c.stats.clone(),
        }
    }
}
