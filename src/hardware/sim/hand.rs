//! The simulated hands and grippers: fingers that close until they touch, and the grasp that a
//! touch earns.
//!
//! A hand command takes the hand's finger joints over from the joint commands (a hand's DSP
//! node runs its own grasp, as a gripper's controller does). Closing drives every finger
//! towards its upper joint limit at the hand's `close_speed`; a finger stops where its link
//! first touches a scene object (the contacts of rapier's narrow phase) or at its limit. When
//! every finger has stopped, an object that at least two fingers touch is held.
//!
//! **Simplification.** The hold is an attachment: from then on the object follows the palm
//! rigidly, at the pose it had when it was grasped; no friction or finger force holds it, so it
//! cannot slip. What the simulation decides is whether the grasp is earned: fingers that close
//! on air, or with one finger on the object, hold nothing. Opening releases the object.

use crate::hardware::JointTarget;
use crate::model::{DofId, LinkId, RobotModel};
use crate::msg::HandAction;
use crate::robot::HandSpec;

/// The least number of finger links touching an object for the hand to hold it.
pub const FINGERS_TO_HOLD: usize = 2;

/// One hand's controller.
#[derive(Debug, Clone)]
pub struct SimHand {
    spec: HandSpec,
    /// The link each finger joint moves.
    fingers: Vec<LinkId>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    action: Option<HandAction>,
    /// Where each finger stopped while closing (`None`: still moving).
    stopped: Vec<Option<f64>>,
}

/// What a hand asks of the simulation after a tick.
#[derive(Debug, Clone, PartialEq)]
pub enum HandEvent {
    /// Nothing changes.
    None,
    /// Every finger has stopped; hold this object (touched by enough fingers).
    Hold(String),
    /// The hand opened: release whatever it holds.
    Release,
}

impl SimHand {
    /// The controller of `spec`'s hand on `model`, open and idle.
    pub fn new(spec: &HandSpec, model: &RobotModel) -> Self {
        let joint = |d: DofId| model.dof_joint(d);
        Self {
            fingers: spec.dofs.iter().map(|&d| joint(d).child).collect(),
            lower: spec.dofs.iter().map(|&d| joint(d).limit.lower).collect(),
            upper: spec.dofs.iter().map(|&d| joint(d).limit.upper).collect(),
            stopped: vec![None; spec.dofs.len()],
            spec: spec.clone(),
            action: None,
        }
    }

    /// The hand's name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }

    /// The palm that holds a grasped object.
    pub fn palm(&self) -> LinkId {
        self.spec.palm
    }

    /// Starts opening or closing; returns [`HandEvent::Release`] when opening.
    pub fn command(&mut self, action: HandAction) -> HandEvent {
        self.action = Some(action);
        self.stopped.iter_mut().for_each(|s| *s = None);
        match action {
            HandAction::Open => HandEvent::Release,
            HandAction::Close => HandEvent::None,
        }
    }

    /// Whether the hand has been commanded (from then on it drives its fingers).
    pub fn active(&self) -> bool {
        self.action.is_some()
    }

    /// Whether the hand is closing and some finger still moves.
    pub fn closing(&self) -> bool {
        self.action == Some(HandAction::Close) && self.stopped.iter().any(Option::is_none)
    }

    /// One DSP tick: the finger targets, from the measured joint positions `q` and the links
    /// touching objects now, and what the simulation must do.
    pub fn tick(
        &mut self,
        q: &[f64],
        contacts: &[(LinkId, String)],
    ) -> (Vec<(DofId, JointTarget)>, HandEvent) {
        let Some(action) = self.action else {
            return (Vec::new(), HandEvent::None);
        };
        let mut targets = Vec::with_capacity(self.fingers.len());
        let was_closing = self.closing();
        for (i, &d) in self.spec.dofs.iter().enumerate() {
            let t = match action {
                HandAction::Open => JointTarget::Position(self.lower[i]),
                HandAction::Close => {
                    if self.stopped[i].is_none() {
                        let touching = contacts.iter().any(|(l, _)| *l == self.fingers[i]);
                        if touching || q[d] >= self.upper[i] - 1e-3 {
                            self.stopped[i] = Some(q[d].min(self.upper[i]));
                        }
                    }
                    // A stopped finger holds where it stopped.
                    match self.stopped[i] {
                        Some(at) => JointTarget::Position(at),
                        None => JointTarget::Velocity(self.spec.close_speed),
                    }
                }
            };
            targets.push((d, t));
        }
        let event = if was_closing && !self.closing() {
            self.touched_by_enough(contacts)
                .map_or(HandEvent::None, HandEvent::Hold)
        } else {
            HandEvent::None
        };
        (targets, event)
    }

    /// This hand's finger links that touch `object` in `contacts`.
    pub fn touching(&self, contacts: &[(LinkId, String)], object: &str) -> Vec<LinkId> {
        contacts
            .iter()
            .filter(|(l, o)| o == object && self.fingers.contains(l))
            .map(|(l, _)| *l)
            .collect()
    }

    /// The object at least [`FINGERS_TO_HOLD`] of this hand's fingers touch (the one most
    /// touch; ties by name).
    pub fn touched_by_enough(&self, contacts: &[(LinkId, String)]) -> Option<String> {
        let mut counts: std::collections::BTreeMap<&str, usize> = Default::default();
        for (l, o) in contacts {
            if self.fingers.contains(l) {
                *counts.entry(o.as_str()).or_default() += 1;
            }
        }
        counts
            .into_iter()
            .filter(|&(_, n)| n >= FINGERS_TO_HOLD)
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(a.0)))
            .map(|(o, _)| o.to_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::parse_urdf;
    use std::path::Path;

    fn hand() -> (SimHand, RobotModel) {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/robots/mybot-ksr.urdf"
        ))
        .unwrap();
        let m = parse_urdf(&text, Path::new("mybot-ksr.urdf")).unwrap();
        let dofs = ["r_thumb", "r_index", "r_middle"]
            .iter()
            .map(|j| m.dof_by_name(j).unwrap())
            .collect();
        let spec = HandSpec {
            name: "right".into(),
            dofs,
            palm: m.link_by_name("r_hand").unwrap(),
            close_speed: 1.0,
        };
        (SimHand::new(&spec, &m), m)
    }

    #[test]
    fn fingers_stop_where_they_touch_and_two_touches_hold() {
        let (mut h, m) = hand();
        let q = vec![0.2; m.dof_count()];
        let index = m.link_by_name("r_index_link").unwrap();
        let thumb = m.link_by_name("r_thumb_link").unwrap();
        h.command(HandAction::Close);
        // One finger on the bottle: it stops, the others close on.
        let c1 = vec![(index, "bottle".to_string())];
        let (t, e) = h.tick(&q, &c1);
        assert_eq!(e, HandEvent::None);
        assert!(matches!(t[1].1, JointTarget::Position(p) if p == 0.2));
        assert!(matches!(t[0].1, JointTarget::Velocity(v) if v == 1.0));
        // The thumb touches too, the middle finger reaches its limit: two fingers hold.
        let mut q2 = q.clone();
        let middle = m.dof_by_name("r_middle").unwrap();
        q2[middle] = m.dof_joint(middle).limit.upper;
        let c2 = vec![(index, "bottle".to_string()), (thumb, "bottle".to_string())];
        let (_, e) = h.tick(&q2, &c2);
        assert_eq!(e, HandEvent::Hold("bottle".into()));
        assert!(!h.closing());
        assert_eq!(h.command(HandAction::Open), HandEvent::Release);
    }

    #[test]
    fn one_finger_or_air_holds_nothing() {
        let (mut h, m) = hand();
        let index = m.link_by_name("r_index_link").unwrap();
        h.command(HandAction::Close);
        // Every finger closed to its limit (1.9 rad; the thumb's is 1.2), one touching: no hold.
        let q = vec![1.9; m.dof_count()];
        let (_, e) = h.tick(&q, &[(index, "bottle".to_string())]);
        assert_eq!(e, HandEvent::None);
        assert!(!h.closing());
    }
}
