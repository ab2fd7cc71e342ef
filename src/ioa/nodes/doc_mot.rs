//! `doc-mot`: behaviour selection (section 2.3.2). Each new situation s1..s4 gets every
//! candidate behaviour of its procedure evaluated by the Choquet integral over the lambda fuzzy
//! measure (eq. 4), and the winner published. A person's recommendations update the link
//! strengths (eq. 5) while the robot runs; they are saved atomically to the state directory
//! when the node stops, Ctrl-C included, where `robotd teach` keeps them too.

use std::path::PathBuf;

use crate::msg::{ChosenBehaviour, MsgType, Recommendation, Situation};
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
    ],
    outputs: &[Port::new("behaviour", MsgType::ChosenBehaviour)],
};

const IN_SITUATION: usize = 0;
const IN_RECOMMENDATIONS: usize = 1;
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
        if !io.fresh(IN_SITUATION) {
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
        let e = self
            .selector
            .evaluate(&s.s, &candidates)
            .map_err(|e| NodeError(format!("doc-mot: situation {:?}: {e}", s.s)))?;
        io.publish(
            OUT_BEHAVIOUR,
            ChosenBehaviour {
                procedure: s.procedure,
                behaviour: e.winner.name().to_owned(),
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
