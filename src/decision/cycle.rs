//! CRR's cognitive cycle (Fig. 2.7), one step at a time: the MDP walked from its start, a
//! decision wherever a state offers a choice (a listening state's values kept per cue heard),
//! the transition for each skill's outcome followed, the experimenter's word looked up in
//! semantic memory for its valence and summed onto the last decision as the reward, each
//! decision updated when the next one is made (Q-learning or SARSA) or when the trial ends, and
//! each judged release remembered in episodic memory (what think-remember recalls).
//!
//! The cycle does not act and does not wait: whoever drives it carries out each action's skill
//! and reports how it ended. The model's experiments ([`super::experiment::World`]) drive it in
//! one loop, drawing the process errors; the cognitive module on the TX-40 (`crr/cognitive.rs`)
//! drives it over the simulated time, with what the body did as the outcome.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::agent::{Agent, DecisionConfig};
use super::mdp::{Mdp, Skill};
use crate::memory::{Episode, EpisodicMemory, SemanticMemory, Valence};

/// One learned value with readable keys: state id, cue heard ("" for none), action name, Q.
pub type QEntry = (String, String, String, f64);

/// How many decisions were made in a state with readable keys: state id, cue heard ("" for
/// none), count (what a decaying exploration decays with).
pub type DecisionCount = (String, String, u64);

/// What the learner knows, with readable keys: what a state directory keeps between runs
/// (`decision/q-table.json`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct LearnedTable {
    /// The MDP it was learned on.
    pub mdp: String,
    /// Every non-zero Q-value.
    pub q: Vec<QEntry>,
    /// The decisions made in each state decided in.
    pub decisions: Vec<DecisionCount>,
}

/// A decision waiting for its update: its key, action and the reward since.
#[derive(Debug, Clone)]
struct Pending {
    key: usize,
    action: usize,
    reward: f64,
}

/// What a word heard after an act was worth.
#[derive(Debug, Clone, PartialEq)]
pub enum Feedback {
    /// rho of its valence (Fig. 2.7): the reward summed onto the last decision.
    Reward(f64),
    /// A neutral word: no reward.
    Neutral,
    /// A word semantic memory does not know: logged, no reward.
    Unknown,
}

/// The cognitive cycle over one MDP, its learner and its memories.
#[derive(Debug, Clone)]
pub struct Cognition {
    mdp: Mdp,
    semantic: SemanticMemory,
    /// Episodic memory: the releases judged so far.
    pub episodic: EpisodicMemory,
    /// The learner.
    pub agent: Agent,
    rng: ChaCha8Rng,
    /// How many times each (state, action) was decided.
    chosen: BTreeMap<(usize, usize), usize>,
    /// The current state.
    state: usize,
    /// The cue heard in this trial (`Some(None)`: listened, heard no cue the MDP names).
    heard: Option<Option<usize>>,
    pending: Option<Pending>,
    /// The action carried out last, and whether its skill failed.
    last: Option<(usize, bool)>,
    /// Whether the last act's release was remembered already.
    remembered: bool,
}

impl Cognition {
    /// A cycle knowing nothing, its exploration seeded by `seed`.
    pub fn new(mdp: Mdp, semantic: SemanticMemory, config: DecisionConfig, seed: u64) -> Self {
        let start = mdp.start;
        Self {
            agent: Agent::new(
                mdp.states.len() * (1 + mdp.cues.len()),
                mdp.actions.len(),
                config,
            ),
            mdp,
            semantic,
            episodic: EpisodicMemory::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            chosen: BTreeMap::new(),
            state: start,
            heard: None,
            pending: None,
            last: None,
            remembered: false,
        }
    }

    /// The MDP.
    pub fn mdp(&self) -> &Mdp {
        &self.mdp
    }

    /// The words this cycle can use when heard, what the auditory module is to listen for
    /// (CRR's AUC): the MDP's cues, then the auditory stimuli semantic memory knows, each once.
    pub fn heard_words(&self) -> Vec<String> {
        let mut words: Vec<String> = Vec::new();
        let stimuli = self
            .semantic
            .stimuli()
            .iter()
            .filter(|s| s.modality == crate::memory::Modality::Auditory)
            .map(|s| &s.name);
        for w in self.mdp.cues.iter().chain(stimuli) {
            if !words.contains(w) {
                words.push(w.clone());
            }
        }
        words
    }

    /// The current state.
    pub fn state(&self) -> usize {
        self.state
    }

    /// Starts a trial at the MDP's start state (the last one's decision updated first).
    pub fn begin(&mut self) {
        self.end();
        self.state = self.mdp.start;
        self.heard = None;
        self.last = None;
    }

    /// Ends the trial: its last decision is updated with no future.
    pub fn end(&mut self) {
        if let Some(p) = self.pending.take() {
            self.agent.update(p.key, p.action, p.reward, None);
        }
    }

    /// The Q-table row of `state` with the cue heard (`None`: no cue, or a word the MDP's cues
    /// do not name).
    fn key(&self, state: usize, heard: Option<usize>) -> usize {
        state * (1 + self.mdp.cues.len()) + heard.map_or(0, |c| c + 1)
    }

    /// Whether the current state is one where the agent would choose and listens for the cue,
    /// and no cue has been heard in this trial.
    pub fn wants_cue(&self) -> bool {
        self.mdp.listens[self.state]
            && self.mdp.available(self.state).len() > 1
            && self.heard.is_none()
    }

    /// The cue heard in this trial (a word the MDP's `cues` do not name counts as none).
    pub fn hear_cue(&mut self, word: Option<&str>) {
        self.heard = Some(word.and_then(|w| self.mdp.cue_index(w)));
    }

    /// The next action from the current state: the only one there is, one whose skill is in
    /// `given` (taken without choosing), or the agent's decision; `None` when the state offers
    /// none (the trial is over). A decision updates the one before it.
    pub fn decide(&mut self, given: &[Skill]) -> Option<usize> {
        let s = self.state;
        let avail = self.mdp.available(s).to_vec();
        if avail.is_empty() {
            return None;
        }
        if avail.len() == 1 {
            return Some(avail[0]);
        }
        if let Some(a) = avail
            .iter()
            .copied()
            .find(|&a| given.contains(&self.mdp.skills[a].0))
        {
            return Some(a);
        }
        let context = if self.mdp.listens[s] {
            self.heard.flatten()
        } else {
            None
        };
        let k = self.key(s, context);
        let a = self.agent.choose(k, &avail, &mut self.rng);
        self.agent.decided(k);
        if let Some(p) = self.pending.take() {
            self.agent
                .update(p.key, p.action, p.reward, Some((k, &avail, a)));
        }
        self.pending = Some(Pending {
            key: k,
            action: a,
            reward: 0.0,
        });
        *self.chosen.entry((s, a)).or_default() += 1;
        Some(a)
    }

    /// The outcome of recalling: what episodic memory returns for the last release
    /// (`recalled:<action id>`, or `recalled:nothing`).
    pub fn recall(&self) -> String {
        let cue = BTreeMap::from([("phase".to_string(), "release".to_string())]);
        match self.episodic.query(&cue) {
            Some(e) => format!("recalled:{}", e.action),
            None => "recalled:nothing".into(),
        }
    }

    /// Follows `action`'s transition for its skill's `outcome` (a process error's when the model
    /// has none for it; the start state when it has neither), and returns the new state.
    pub fn outcome(&mut self, action: usize, outcome: &str) -> usize {
        let s = self.state;
        self.state = self
            .mdp
            .next(s, action, outcome)
            .or_else(|| self.mdp.next(s, action, "failed"))
            .unwrap_or(self.mdp.start);
        self.last = Some((action, outcome == "failed"));
        self.remembered = false;
        self.state
    }

    /// A word of the experimenter's after the last act (`None`: it was said but not heard):
    /// its valence's reward in the current state is summed onto the last decision; a judged
    /// release (not failed) is remembered with it, once.
    pub fn feedback(&mut self, word: Option<&str>) -> Feedback {
        let fb = match word.map(|w| self.semantic.lookup(w).map(|s| s.valence)) {
            None => Feedback::Neutral,
            Some(Some(Valence::Positive)) => Feedback::Reward(self.mdp.reward(self.state, true)),
            Some(Some(Valence::Negative)) => Feedback::Reward(self.mdp.reward(self.state, false)),
            Some(Some(Valence::Neutral)) => Feedback::Neutral,
            Some(None) => Feedback::Unknown,
        };
        let r = match fb {
            Feedback::Reward(r) => Some(r),
            _ => None,
        };
        if let (Some(p), Some(r)) = (self.pending.as_mut(), r) {
            p.reward += r;
        }
        if let Some((a, false)) = self.last
            && self.mdp.skills[a].0 == Skill::Release
            && !self.remembered
        {
            // The episodes' clock goes on from the memory's latest, which may be an earlier
            // run's: one tick per remembered release.
            let time = self.episodic.latest_time().map_or(1, |t| t + 1);
            self.episodic.record(Episode {
                time,
                state: BTreeMap::from([("phase".to_string(), "release".to_string())]),
                action: self.mdp.actions[a].0.clone(),
                outcome: r.unwrap_or(0.0),
            });
            self.remembered = true;
        }
        fb
    }

    /// Draws whether `action` fails by a process error in the current state, with the model's
    /// probability (for the model's experiments; with a body the outcome is what happened).
    pub fn process_error(&mut self, action: usize) -> bool {
        use rand::RngExt;
        self.rng.random::<f64>() < self.mdp.failure_probability(self.state, action)
    }

    /// How many times `action` was decided in `state`.
    pub fn times_chosen(&self, state: usize, action: usize) -> usize {
        self.chosen.get(&(state, action)).copied().unwrap_or(0)
    }

    /// Table 2.2: each labelled decision (the MDP's `labels`), how often it was made, and its
    /// Q-value.
    pub fn labelled_decisions(&self) -> Vec<(String, usize, f64)> {
        self.mdp
            .labels
            .iter()
            .map(|(s, a, l)| (l.clone(), self.times_chosen(*s, *a), self.q_uncued(*s, *a)))
            .collect()
    }

    /// Q of `action` in `state` with no cue heard.
    pub fn q_uncued(&self, state: usize, action: usize) -> f64 {
        self.agent.q(self.key(state, None), action)
    }

    /// The readable keys of every Q-table row: (row, state id, cue heard ("" for none)).
    fn rows(&self) -> Vec<(usize, &str, &str)> {
        let contexts: Vec<&str> = std::iter::once("")
            .chain(self.mdp.cues.iter().map(String::as_str))
            .collect();
        let mut v = Vec::new();
        for (s, (sid, _)) in self.mdp.states.iter().enumerate() {
            for (c, ctx) in contexts.iter().enumerate() {
                v.push((s * contexts.len() + c, sid.as_str(), *ctx));
            }
        }
        v
    }

    /// The agent's table with readable keys: (state id, cue heard ("" for none), action name,
    /// Q) for every non-zero entry.
    pub fn q_entries(&self) -> Vec<QEntry> {
        let mut v = Vec::new();
        for (row, sid, ctx) in self.rows() {
            for (a, (_, aname)) in self.mdp.actions.iter().enumerate() {
                let q = self.agent.q(row, a);
                if q != 0.0 {
                    v.push((sid.to_string(), ctx.to_string(), aname.clone(), q));
                }
            }
        }
        v
    }

    /// The decisions made in each state with readable keys, for every state decided in.
    pub fn decision_counts(&self) -> Vec<DecisionCount> {
        let n = self.agent.decisions();
        self.rows()
            .into_iter()
            .filter(|(row, ..)| n[*row] > 0)
            .map(|(row, sid, ctx)| (sid.to_string(), ctx.to_string(), n[row]))
            .collect()
    }

    /// What the learner knows: the Q-values and the decision counts.
    pub fn learned(&self) -> LearnedTable {
        LearnedTable {
            mdp: self.mdp.name.clone(),
            q: self.q_entries(),
            decisions: self.decision_counts(),
        }
    }

    /// The Q-table row of state id `s` with cue `c` ("" for none); an error names what this MDP
    /// lacks.
    fn row_of(&self, s: &str, c: &str) -> Result<usize, String> {
        let si = self
            .mdp
            .state(s)
            .ok_or_else(|| format!("state '{s}' is not in MDP '{}'", self.mdp.name))?;
        let ci = if c.is_empty() {
            0
        } else {
            1 + self
                .mdp
                .cue_index(c)
                .ok_or_else(|| format!("cue '{c}' is not among MDP '{}''s cues", self.mdp.name))?
        };
        Ok(si * (1 + self.mdp.cues.len()) + ci)
    }

    /// Sets what an earlier run learned (as [`Self::learned`] gave it). A table learned on
    /// another MDP, or an entry naming a state, cue or action this MDP lacks, is an error naming
    /// it.
    pub fn load_q(&mut self, learned: &LearnedTable) -> Result<(), String> {
        if learned.mdp != self.mdp.name {
            return Err(format!(
                "learned on MDP '{}', not on this task's MDP '{}'",
                learned.mdp, self.mdp.name
            ));
        }
        let mut table = self.agent.table().to_vec();
        let mut decisions = self.agent.decisions().to_vec();
        for (s, c, a, q) in &learned.q {
            let row = self.row_of(s, c)?;
            let ai = self
                .mdp
                .actions
                .iter()
                .position(|(_, n)| n == a)
                .ok_or_else(|| format!("action '{a}' is not in MDP '{}'", self.mdp.name))?;
            if !q.is_finite() {
                return Err(format!("Q({s}, {c}, {a}) = {q}: not a finite number"));
            }
            table[row][ai] = *q;
        }
        for (s, c, n) in &learned.decisions {
            decisions[self.row_of(s, c)?] = *n;
        }
        self.agent = Agent::from_table(table, decisions, self.agent.config().clone());
        Ok(())
    }
}
