//! The brain's end of the bus: sends SYNC and every node's targets each cycle, decodes the
//! nodes' states, and watches each node's deadline. A node whose states have not all arrived by
//! the end of a cycle has missed its deadline; after `deadline_cycles` misses in a row it is
//! declared dead and the master latches a safe hold: every joint is commanded to stay where it
//! was last seen, and the brain's targets are refused until the run is restarted.

use serde::Serialize;

use super::codec::{JOINTS_PER_STATE_FRAME, SYNC_ID, WireTarget, command_frames, decode_states};
use super::frame::CanFrame;

/// Which joints (DOF indices) a node drives, in frame order.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeLayout {
    /// Node id (1..=63).
    pub id: u8,
    /// Readable name.
    pub name: String,
    /// DOF indices of its joints.
    pub dofs: Vec<usize>,
}

impl NodeLayout {
    /// Number of state frames the node sends each cycle.
    pub fn state_frame_count(&self) -> usize {
        self.dofs.len().div_ceil(JOINTS_PER_STATE_FRAME)
    }
}

/// Something the master noticed.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum MasterEvent {
    /// A node's states did not all arrive within a cycle.
    DeadlineMissed {
        node: u8,
        name: String,
        in_a_row: u32,
    },
    /// A node missed `deadline_cycles` deadlines in a row.
    NodeDead { node: u8, name: String, cycles: u32 },
    /// A dead node answers again (the hold stays latched).
    NodeRecovered { node: u8, name: String },
    /// The master now holds every joint at its last known position.
    SafeHold { reason: String },
}

/// The CAN master.
#[derive(Debug, Clone)]
pub struct CanMaster {
    nodes: Vec<NodeLayout>,
    deadline_cycles: u32,
    cycle: u64,
    received: Vec<u8>,
    missed: Vec<u32>,
    dead: Vec<bool>,
    hold: bool,
    targets: Vec<WireTarget>,
    positions: Vec<f64>,
    velocities: Vec<f64>,
}

impl CanMaster {
    /// A master for `nodes`, with `positions` as the initial (and first held) joint positions.
    pub fn new(nodes: Vec<NodeLayout>, deadline_cycles: u32, positions: Vec<f64>) -> Self {
        let n = nodes.len();
        Self {
            targets: positions.iter().map(|&p| WireTarget::Position(p)).collect(),
            velocities: vec![0.0; positions.len()],
            positions,
            nodes,
            deadline_cycles,
            cycle: 0,
            received: vec![0; n],
            missed: vec![0; n],
            dead: vec![false; n],
            hold: false,
        }
    }

    /// The node layouts.
    pub fn nodes(&self) -> &[NodeLayout] {
        &self.nodes
    }

    /// Whether the safe hold is latched.
    pub fn holding(&self) -> bool {
        self.hold
    }

    /// Sets the targets to send from the next cycle on. Refused (returns false) during a hold.
    pub fn set_target(&mut self, dof: usize, target: WireTarget) -> bool {
        if self.hold {
            return false;
        }
        self.targets[dof] = target;
        true
    }

    /// Joint positions as last received (rad).
    pub fn positions(&self) -> &[f64] {
        &self.positions
    }

    /// Joint velocities as last received (rad/s).
    pub fn velocities(&self) -> &[f64] {
        &self.velocities
    }

    /// Opens a cycle: judges the previous cycle's deadlines, then returns the frames to send
    /// (SYNC first, then each node's commands) and what it noticed.
    pub fn begin_cycle(&mut self) -> (Vec<CanFrame>, Vec<MasterEvent>) {
        let mut events = Vec::new();
        if self.cycle > 0 {
            for (i, node) in self.nodes.iter().enumerate() {
                let want = node.state_frame_count();
                let complete = usize::from(self.received[i].count_ones() as u8) >= want;
                if complete {
                    if self.dead[i] {
                        self.dead[i] = false;
                        events.push(MasterEvent::NodeRecovered {
                            node: node.id,
                            name: node.name.clone(),
                        });
                    }
                    self.missed[i] = 0;
                } else {
                    self.missed[i] += 1;
                    if self.missed[i] == self.deadline_cycles {
                        self.dead[i] = true;
                        events.push(MasterEvent::NodeDead {
                            node: node.id,
                            name: node.name.clone(),
                            cycles: self.missed[i],
                        });
                        if !self.hold {
                            self.hold = true;
                            for (t, &p) in self.targets.iter_mut().zip(&self.positions) {
                                *t = WireTarget::Position(p);
                            }
                            events.push(MasterEvent::SafeHold {
                                reason: format!(
                                    "CAN node {} ({}) missed {} deadlines in a row",
                                    node.id, node.name, self.missed[i]
                                ),
                            });
                        }
                    } else if self.missed[i] < self.deadline_cycles {
                        events.push(MasterEvent::DeadlineMissed {
                            node: node.id,
                            name: node.name.clone(),
                            in_a_row: self.missed[i],
                        });
                    }
                }
            }
        }
        self.received.iter_mut().for_each(|r| *r = 0);
        let mut frames = vec![
            CanFrame::new(SYNC_ID, &[(self.cycle % 256) as u8]).expect("SYNC is a valid frame"),
        ];
        for node in &self.nodes {
            let t: Vec<WireTarget> = node.dofs.iter().map(|&d| self.targets[d]).collect();
            frames.extend(command_frames(node.id, &t));
        }
        self.cycle += 1;
        (frames, events)
    }

    /// Takes a frame seen on the bus; state frames of known nodes update the joint states.
    pub fn receive(&mut self, frame: &CanFrame) {
        let Some((node, first, states)) = decode_states(frame) else {
            return;
        };
        let Some(i) = self.nodes.iter().position(|n| n.id == node) else {
            return;
        };
        let layout = &self.nodes[i];
        for (k, (p, v)) in states.into_iter().enumerate() {
            if let Some(&d) = layout.dofs.get(first + k) {
                self.positions[d] = p;
                self.velocities[d] = v;
            }
        }
        let frame_index = first / JOINTS_PER_STATE_FRAME;
        if frame_index < 8 {
            self.received[i] |= 1 << frame_index;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hardware::can::codec::state_frames;

    fn master() -> CanMaster {
        let nodes = vec![
            NodeLayout {
                id: 1,
                name: "a".into(),
                dofs: vec![0, 1, 2],
            },
            NodeLayout {
                id: 2,
                name: "b".into(),
                dofs: vec![3],
            },
        ];
        CanMaster::new(nodes, 3, vec![0.0; 4])
    }

    fn answer(m: &mut CanMaster, node: u8, dofs: usize) {
        for f in state_frames(node, &vec![(0.1, 0.0); dofs]) {
            m.receive(&f);
        }
    }

    #[test]
    fn silent_node_is_declared_dead_after_the_configured_cycles() {
        let mut m = master();
        let (frames, ev) = m.begin_cycle();
        assert!(ev.is_empty());
        assert_eq!(frames[0].id(), SYNC_ID);
        assert_eq!(frames.len(), 1 + 1 + 1);
        let mut dead_at = None;
        for cycle in 1..10 {
            answer(&mut m, 1, 3); // node 2 never answers
            let (_, ev) = m.begin_cycle();
            if ev
                .iter()
                .any(|e| matches!(e, MasterEvent::NodeDead { node: 2, .. }))
            {
                dead_at = Some(cycle);
                assert!(ev.iter().any(|e| matches!(e, MasterEvent::SafeHold { .. })));
            }
        }
        assert_eq!(dead_at, Some(3));
        assert!(m.holding());
        assert!(!m.set_target(0, WireTarget::Position(1.0)));
    }

    #[test]
    fn a_single_miss_is_not_a_death() {
        let mut m = master();
        m.begin_cycle();
        answer(&mut m, 1, 3);
        let (_, ev) = m.begin_cycle(); // node 2 missed once
        assert!(matches!(
            ev[0],
            MasterEvent::DeadlineMissed {
                node: 2,
                in_a_row: 1,
                ..
            }
        ));
        answer(&mut m, 1, 3);
        answer(&mut m, 2, 1);
        let (_, ev) = m.begin_cycle();
        assert!(ev.is_empty());
        assert!(!m.holding());
        assert!((m.positions()[3] - 0.1).abs() < 1e-3);
    }
}
