//! Sequencing (iOA section 2.3.1): for each procedure recalled from memory, the behaviour
//! selector yields, step by step, the primitive behaviours that accomplish it in the current
//! situation, re-evaluating every time the situation changes.

use serde::{Deserialize, Serialize};

use super::doc_mot::{Behaviour, BehaviourSelector, SelectError, Situation};

/// A procedure: the behaviours that may serve it and the one that completes it.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Procedure {
    /// The procedure's action, as memory names it ("grasp", "move", "pour", ...).
    pub action: String,
    /// Behaviours the selector chooses among for it.
    pub candidates: Vec<Behaviour>,
    /// The behaviour whose completion completes the procedure.
    pub completes_with: Behaviour,
}

/// The procedure among `procedures` for a memory action ("grasp", "pour"; "put down" is
/// `put-down`).
pub fn find_procedure<'a>(procedures: &'a [Procedure], action: &str) -> Option<&'a Procedure> {
    let action = action.replace(' ', "-");
    procedures.iter().find(|p| p.action == action)
}

/// Steps one procedure through its behaviours.
#[derive(Debug, Clone)]
pub struct Sequencer {
    procedure: Procedure,
    last: Option<Situation>,
    current: Option<Behaviour>,
    history: Vec<Behaviour>,
}

impl Sequencer {
    /// A sequencer for `procedure`.
    pub fn new(procedure: Procedure) -> Self {
        Self {
            procedure,
            last: None,
            current: None,
            history: Vec::new(),
        }
    }

    /// The procedure.
    pub fn procedure(&self) -> &Procedure {
        &self.procedure
    }

    /// Gives the selector the current situation; returns the behaviour to run now. The choice
    /// is re-evaluated only when the situation changed since the last call.
    pub fn update(
        &mut self,
        selector: &BehaviourSelector,
        situation: &Situation,
    ) -> Result<Behaviour, SelectError> {
        if self.last.as_ref() != Some(situation) || self.current.is_none() {
            let b = selector.select(situation, &self.procedure.candidates)?;
            if self.current != Some(b) {
                self.history.push(b);
            }
            self.current = Some(b);
            self.last = Some(*situation);
        }
        Ok(self.current.expect("set above"))
    }

    /// Whether the procedure is complete: its completing behaviour is the current one and the
    /// caller reports that behaviour finished.
    pub fn is_complete(&self, behaviour_finished: bool) -> bool {
        behaviour_finished && self.current == Some(self.procedure.completes_with)
    }

    /// The distinct behaviours chosen so far, in order.
    pub fn history(&self) -> &[Behaviour] {
        &self.history
    }
}
