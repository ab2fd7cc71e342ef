//! `doc-mot`: behaviour selection (section 2.3.2). Each new situation s1..s4 gets every
//! candidate behaviour of its procedure evaluated by the Choquet integral over the lambda fuzzy
//! measure (eq. 4), and the winner published. A person's recommendations update the link
//! strengths (eq. 5) while the robot runs; they are saved atomically to the state directory
//! when the node stops, Ctrl-C included, where `robotd teach` keeps them too.

use std::path::PathBuf;

use crate::msg::{
    BehaviourState, BehaviourStatus, ChosenBehaviour, MsgType, Recommendation, Situation,
};
use crate::reasoning::{Behaviour, BehaviourSelector, DocMotConfig, LinkMatrix, links_path};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The behaviour selector's ports.
pub const DOC_MOT_SPEC: NodeSpec = NodeSpec {
    kind: "doc-mot",
    about: "iOA's behaviour selection: the Choquet integral of each candidate's partial \
            evaluations over the lambda fuzzy measure (eq. 4), link strengths learned from \
            recommendations (eq. 5) and saved on stop",
    inputs: &[
        Port::new("situation", MsgType::Situation),
        Port::new("recommendations", MsgType::Recommendation),
        Port::new("status", MsgType::BehaviourStatus),
    ],
    outputs: &[Port::new("behaviour", MsgType::ChosenBehaviour)],
};

const IN_SITUATION: usize = 0;
const IN_RECOMMENDATIONS: usize = 1;
const IN_STATUS: usize = 2;

/// How far the situation must change from where a behaviour failed (s1..s3 in m, s4 in deg)
/// before that behaviour is a candidate again.
const CHANGED: [f64; 4] = [0.05, 0.05, 0.05, 10.0];
const OUT_BEHAVIOUR: usize = 0;

/// DoC-MoT as a node.
pub struct DocMotNode {
    config: DocMotConfig,
    selector: BehaviourSelector,
    /// The state directory the link strengths are saved in (`None`: learned in memory only).
    state: Option<PathBuf>,
    /// The recommendations learned in this run, in order: replayed on stop onto the link
    /// strengths saved by then, which another robotd may have changed since this run began.
    lessons: Vec<([f64; 4], Behaviour)>,
    /// The behaviours that could not be done from where the robot stood, for the procedure
    /// served, with the situation they failed in: left out until the situation changes.
    failed: Vec<(String, Behaviour, [f64; 4])>,
}

impl DocMotNode {
    /// A selector with `config`, starting from the link strengths saved in `state` (or fresh
    /// ones), saving what it learns there when it stops.
    pub fn new(config: &DocMotConfig, state: Option<&std::path::Path>) -> Result<Self, String> {
        let (links, _) = match state {
            Some(dir) => LinkMatrix::load_or_new(&links_path(dir)).map_err(|e| e.to_string())?,
            None => (LinkMatrix::new(), 0),
        };
        Ok(Self {
            selector: BehaviourSelector::new(config, links).map_err(|e| e.to_string())?,
            config: config.clone(),
            state: state.map(PathBuf::from),
            lessons: Vec::new(),
            failed: Vec::new(),
        })
    }

    /// The selector, with what it has learned.
    pub fn selector(&self) -> &BehaviourSelector {
        &self.selector
    }

    fn learn(&mut self, r: &Recommendation) {
        let Some(b) = Behaviour::parse(&r.behaviour) else {
            tracing::warn!(
                "doc-mot: recommendation of unknown behaviour '{}' ignored",
                r.behaviour
            );
            return;
        };
        match self.selector.recommend(&r.s, b) {
            Ok(()) => self.lessons.push((r.s, b)),
            Err(e) => tracing::warn!("doc-mot: recommendation {:?} ignored: {e}", r.s),
        }
    }
}

impl Node for DocMotNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        while let Some(r) = io.pop::<Recommendation>(IN_RECOMMENDATIONS) {
            self.learn(&r);
        }
        // A behaviour that cannot be done from where the robot stands is left out until the
        // situation changes; one done clears them all.
        let mut news = io.fresh(IN_SITUATION);
        if io.fresh(IN_STATUS)
            && let Some(st) = io.latest::<BehaviourStatus>(IN_STATUS)
        {
            match st.state {
                BehaviourState::Failed if st.from_here => {
                    if let (Some(b), Some(s)) = (
                        Behaviour::parse(&st.behaviour),
                        io.latest::<Situation>(IN_SITUATION),
                    ) {
                        self.failed.push((st.procedure.clone(), b, s.s));
                        news = true;
                    }
                }
                BehaviourState::Done => self.failed.clear(),
                _ => {}
            }
        }
        if !news {
            return Ok(());
        }
        let Some(s) = io.latest::<Situation>(IN_SITUATION).cloned() else {
            return Ok(());
        };
        let candidates = match self.config.procedure(&s.procedure) {
            Some(p) => p.candidates.clone(),
            None => {
                return Err(NodeError(format!(
                    "doc-mot: unknown procedure '{}'",
                    s.procedure
                )));
            }
        };
        self.failed.retain(|(p, _, at)| {
            *p == s.procedure
                && at
                    .iter()
                    .zip(&s.s)
                    .zip(CHANGED)
                    .all(|((a, b), c)| (a - b).abs() <= c)
        });
        let left: Vec<Behaviour> = candidates
            .iter()
            .copied()
            .filter(|b| !self.failed.iter().any(|(_, f, _)| f == b))
            .collect();
        let left = if left.is_empty() { candidates } else { left };
        let e = self
            .selector
            .evaluate(&s.s, &left)
            .map_err(|e| NodeError(format!("doc-mot: situation {:?}: {e}", s.s)))?;
        // When what could be done here failed and nothing left is worth anything here (every
        // E(b) is 0), the robot moves: approach, where it is a candidate. (An open choice:
        // Table 1's situation does not say what the arm cannot reach from here.)
        let winner = if !self.failed.is_empty()
            && e.scores.iter().all(|(_, _, v)| *v <= 0.0)
            && left.contains(&Behaviour::Approach)
        {
            Behaviour::Approach
        } else {
            e.winner
        };
        io.publish(
            OUT_BEHAVIOUR,
            ChosenBehaviour {
                procedure: s.procedure,
                behaviour: winner.name().to_owned(),
                situation: e.situation,
                evaluations: e
                    .scores
                    .iter()
                    .map(|(b, _, v)| (b.name().to_owned(), *v))
                    .collect(),
            },
        );
        Ok(())
    }

    /// Saves the link strengths learned in this run, atomically, holding the state directory:
    /// the saved strengths are read again and this run's recommendations learned on top of
    /// them, so that a `robotd teach` (or another run) that saved since is not lost.
    fn stop(&mut self, _io: &mut Io<'_>) -> Result<(), NodeError> {
        let (Some(dir), false) = (&self.state, self.lessons.is_empty()) else {
            return Ok(());
        };
        let fail = |e: String| NodeError(format!("doc-mot: cannot save the link strengths: {e}"));
        let _held = crate::persist::DirLock::hold(dir, crate::persist::WhenHeld::Wait)
            .map_err(|e| fail(format!("{}: {e}", dir.display())))?;
        let path = &links_path(dir);
        let (links, before) = LinkMatrix::load_or_new(path).map_err(|e| fail(e.to_string()))?;
        let mut selector =
            BehaviourSelector::new(&self.config, links).map_err(|e| fail(e.to_string()))?;
        for (s, b) in &self.lessons {
            selector.recommend(s, *b).map_err(|e| fail(e.to_string()))?;
        }
        selector
            .links()
            .save(path, before + self.lessons.len() as u64)
            .map_err(|e| fail(e.to_string()))
    }
}
