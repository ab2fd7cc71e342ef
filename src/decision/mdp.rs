//! A task MDP as data (CRR section 2.5.4, Fig. 2.4): states, actions, transition probabilities
//! and the feedback rewards, validated on load.
//!
//! The file says everything the cognitive module needs, so a new task needs no Rust: which
//! states listen for the experimenter's cue (their Q-values are kept per cue heard), what each
//! action makes the robot do (a [`Skill`]: the robot's abilities, as the paper's Fig. 2.4 names
//! them), which outcome of that skill each transition follows (`on`: "done", "failed", or for
//! the recall of episodic memory "recalled:<action id>" and "recalled:nothing"), the rewards
//! (rho, by state where a state's differ), and the paper's labels for table rows.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateEntry {
    id: String,
    name: String,
    /// The agent hears the experimenter's cue here; its values are kept per cue.
    #[serde(default)]
    listens: bool,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActionEntry {
    id: String,
    name: String,
    does: Skill,
    /// Where `release` lets go (a container's number).
    location: Option<u8>,
}

/// What an action makes the robot do (Fig. 2.4's action list).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Skill {
    /// a0: bring the modules up.
    Initialize,
    /// a1: find the presented object.
    Localize,
    /// a2: reach the object (the visuomotor module).
    Reach,
    /// a3: go to sleep (do not reach).
    Sleep,
    /// a4: close the gripper.
    Grasp,
    /// a5: explore past events (query episodic memory for the last release).
    Recall,
    /// a6, a7: let the object go above a container (`location`).
    Release,
    /// a8: back to the start.
    Restart,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Transition {
    from: String,
    action: String,
    to: String,
    p: f64,
    /// The skill's outcome this transition follows (default "done").
    on: Option<OneOrMany>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RewardEntry {
    state: String,
    positive: f64,
    negative: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct LabelEntry {
    state: String,
    action: String,
    label: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MdpFile {
    name: String,
    description: String,
    start: String,
    reward_positive: f64,
    reward_negative: f64,
    /// The cue words a listening state tells apart.
    #[serde(default)]
    cues: Vec<String>,
    states: Vec<StateEntry>,
    actions: Vec<ActionEntry>,
    transitions: Vec<Transition>,
    #[serde(default)]
    rewards: Vec<RewardEntry>,
    #[serde(default)]
    labels: Vec<LabelEntry>,
}

/// One transition: where `action` leads from a state when its skill ends with `on`.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The next state.
    pub to: usize,
    /// Its probability in the model (Fig. 2.4's alpha, or 1 - alpha for a process error).
    pub p: f64,
    /// The skill outcomes it follows ("done", "failed", "recalled:<action id>", ...).
    pub on: Vec<String>,
}

/// A validated MDP. States and actions are indices into `states` and `actions`.
#[derive(Debug, Clone)]
pub struct Mdp {
    /// Name.
    pub name: String,
    /// What it models.
    pub description: String,
    /// (id, name) of each state.
    pub states: Vec<(String, String)>,
    /// (id, name) of each action.
    pub actions: Vec<(String, String)>,
    /// The start state.
    pub start: usize,
    /// Reward of positive feedback.
    pub reward_positive: f64,
    /// Reward of negative feedback.
    pub reward_negative: f64,
    /// The cue words a listening state tells apart.
    pub cues: Vec<String>,
    /// Whether each state listens for the cue.
    pub listens: Vec<bool>,
    /// What each action does, and where (a release's location).
    pub skills: Vec<(Skill, Option<u8>)>,
    /// (positive, negative) reward by state.
    rewards: Vec<(f64, f64)>,
    /// The paper's labels of (state, action) pairs, in file order.
    pub labels: Vec<(usize, usize, String)>,
    /// outcomes[(state, action)]: its transitions.
    outcomes: BTreeMap<(usize, usize), Vec<Outcome>>,
    /// The actions available in each state.
    available: Vec<Vec<usize>>,
    /// The probability of a process error, per state and action (`s * actions + a`).
    failure: Vec<f64>,
}

/// The largest reward magnitude an MDP may give (Q-values stay within this over 1 - discount).
pub const MAX_REWARD: f64 = 1e6;

impl Mdp {
    /// Loads and validates an MDP file.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text =
            crate::persist::read_text(path).map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and validates MDP TOML; `source` names it in messages.
    pub fn parse(text: &str, source: &str) -> Result<Self, String> {
        let f: MdpFile = toml::from_str(text)
            .map_err(|e| format!("{source}: {}", crate::config::describe_toml_error(text, &e)))?;
        let state_ids: Vec<&str> = f.states.iter().map(|n| n.id.as_str()).collect();
        let action_ids: Vec<&str> = f.actions.iter().map(|n| n.id.as_str()).collect();
        let index = |list: &[&str], id: &str, what: &str| {
            list.iter()
                .position(|n| *n == id)
                .ok_or_else(|| format!("{source}: unknown {what} '{id}'"))
        };
        for (list, what) in [(&state_ids, "state"), (&action_ids, "action")] {
            let mut seen = std::collections::BTreeSet::new();
            for n in list.iter() {
                if !seen.insert(n) {
                    return Err(format!("{source}: {what} '{n}' is defined twice"));
                }
            }
        }
        for a in &f.actions {
            match (a.does, a.location) {
                (Skill::Release, None) => {
                    return Err(format!(
                        "{source}: action '{}' releases: it needs a location",
                        a.id
                    ));
                }
                (Skill::Release, Some(_)) | (_, None) => {}
                (_, Some(_)) => {
                    return Err(format!(
                        "{source}: action '{}': only a release takes a location",
                        a.id
                    ));
                }
            }
        }
        let mut outcomes: BTreeMap<(usize, usize), Vec<Outcome>> = BTreeMap::new();
        for t in &f.transitions {
            let s = index(&state_ids, &t.from, "state")?;
            let a = index(&action_ids, &t.action, "action")?;
            let to = index(&state_ids, &t.to, "state (transition target)")?;
            if !(t.p.is_finite() && t.p > 0.0 && t.p <= 1.0) {
                return Err(format!(
                    "{source}: {} --{}--> {}: probability {} must be in (0, 1]",
                    t.from, t.action, t.to, t.p
                ));
            }
            let on = match &t.on {
                None => vec!["done".to_string()],
                Some(OneOrMany::One(o)) => vec![o.clone()],
                Some(OneOrMany::Many(v)) => v.clone(),
            };
            for o in &on {
                let known = matches!(o.as_str(), "done" | "failed" | "recalled:nothing")
                    || o.strip_prefix("recalled:")
                        .is_some_and(|id| action_ids.contains(&id));
                if !known {
                    return Err(format!(
                        "{source}: {} --{}--> {}: on = '{o}': an outcome is done, failed, \
                         recalled:nothing or recalled:<action id>",
                        t.from, t.action, t.to
                    ));
                }
                let outs = outcomes.entry((s, a)).or_default();
                if outs.iter().any(|x| x.on.contains(o)) {
                    return Err(format!(
                        "{source}: {} --{}-->: two transitions follow the outcome '{o}'",
                        t.from, t.action
                    ));
                }
            }
            outcomes
                .entry((s, a))
                .or_default()
                .push(Outcome { to, p: t.p, on });
        }
        for ((s, a), outs) in &outcomes {
            let sum: f64 = outs.iter().map(|o| o.p).sum();
            if (sum - 1.0).abs() > 1e-9 {
                return Err(format!(
                    "{source}: the probabilities from {} under {} sum to {sum}, not 1",
                    f.states[*s].id, f.actions[*a].id
                ));
            }
        }
        for (i, a) in f.actions.iter().enumerate() {
            if !outcomes.keys().any(|(_, ai)| *ai == i) {
                return Err(format!("{source}: action '{}' has no transitions", a.id));
            }
        }
        if let Some(st) = f.states.iter().find(|s| s.listens)
            && f.cues.is_empty()
        {
            return Err(format!(
                "{source}: state '{}' listens, but the file names no cues (cues = [\"wait\", \"go\"])",
                st.id
            ));
        }
        let start = index(&state_ids, &f.start, "start state")?;
        for (key, r) in [
            ("reward_positive", f.reward_positive),
            ("reward_negative", f.reward_negative),
        ] {
            if !(r.is_finite() && r.abs() <= MAX_REWARD) {
                return Err(format!(
                    "{source}: {key} = {r}: a finite number within -{MAX_REWARD} to {MAX_REWARD}"
                ));
            }
        }
        let mut rewards = vec![(f.reward_positive, f.reward_negative); f.states.len()];
        for (k, r) in f.rewards.iter().enumerate() {
            let s = index(&state_ids, &r.state, &format!("state (rewards[{k}])"))?;
            for (key, v) in [("positive", r.positive), ("negative", r.negative)] {
                if !(v.is_finite() && v.abs() <= MAX_REWARD) {
                    return Err(format!(
                        "{source}: rewards[{k}].{key} = {v}: a finite number within -{MAX_REWARD} to {MAX_REWARD}"
                    ));
                }
            }
            rewards[s] = (r.positive, r.negative);
        }
        let mut labels = Vec::new();
        for (k, l) in f.labels.iter().enumerate() {
            let s = index(&state_ids, &l.state, &format!("state (labels[{k}])"))?;
            let a = index(&action_ids, &l.action, &format!("action (labels[{k}])"))?;
            if !outcomes.contains_key(&(s, a)) {
                return Err(format!(
                    "{source}: labels[{k}]: action '{}' is not available in state '{}'",
                    l.action, l.state
                ));
            }
            labels.push((s, a, l.label.clone()));
        }
        let (n_s, n_a) = (f.states.len(), f.actions.len());
        let mut available = vec![Vec::new(); n_s];
        let mut failure = vec![0.0; n_s * n_a];
        for ((s, a), outs) in &outcomes {
            available[*s].push(*a);
            failure[s * n_a + a] = outs
                .iter()
                .filter(|o| o.on.iter().any(|x| x == "failed"))
                .map(|o| o.p)
                .sum();
        }
        Ok(Self {
            name: f.name,
            description: f.description,
            listens: f.states.iter().map(|n| n.listens).collect(),
            states: f.states.into_iter().map(|n| (n.id, n.name)).collect(),
            skills: f.actions.iter().map(|a| (a.does, a.location)).collect(),
            actions: f.actions.into_iter().map(|n| (n.id, n.name)).collect(),
            start,
            reward_positive: f.reward_positive,
            reward_negative: f.reward_negative,
            cues: f.cues,
            rewards,
            labels,
            outcomes,
            available,
            failure,
        })
    }

    /// The state with id `id`.
    pub fn state(&self, id: &str) -> Option<usize> {
        self.states.iter().position(|(s, _)| s == id)
    }

    /// The action with id `id` or name `name`.
    pub fn action(&self, id_or_name: &str) -> Option<usize> {
        self.actions
            .iter()
            .position(|(i, n)| i == id_or_name || n == id_or_name)
    }

    /// Actions available in `state`, in id order.
    pub fn available(&self, state: usize) -> &[usize] {
        &self.available[state]
    }

    /// The transitions of taking `action` in `state`.
    pub fn transitions(&self, state: usize, action: usize) -> &[Outcome] {
        self.outcomes
            .get(&(state, action))
            .map_or(&[], Vec::as_slice)
    }

    /// Where `action` leads from `state` when its skill ends with `outcome`, if the model says.
    pub fn next(&self, state: usize, action: usize, outcome: &str) -> Option<usize> {
        self.transitions(state, action)
            .iter()
            .find(|o| o.on.iter().any(|x| x == outcome))
            .map(|o| o.to)
    }

    /// The model's probability that `action` fails in `state` (its "failed" transitions: Fig.
    /// 2.4's errors on the process).
    pub fn failure_probability(&self, state: usize, action: usize) -> f64 {
        self.failure[state * self.actions.len() + action]
    }

    /// rho: the reward of the experimenter's positive (`true`) or negative feedback in `state`.
    pub fn reward(&self, state: usize, positive: bool) -> f64 {
        let (p, n) = self.rewards[state];
        if positive { p } else { n }
    }

    /// The index of a heard cue word among [`Self::cues`].
    pub fn cue_index(&self, word: &str) -> Option<usize> {
        self.cues.iter().position(|c| c == word)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> String {
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tasks/mdp/crr-reach.toml"
        ))
        .unwrap()
    }

    #[test]
    fn the_shipped_mdp_loads() {
        let m = Mdp::parse(&shipped(), "crr-reach.toml").unwrap();
        assert_eq!(m.actions.len(), 9);
        let s6 = m.state("S6").unwrap();
        let mut avail = m.available(s6).to_vec();
        avail.sort();
        assert_eq!(
            avail,
            vec![m.action("a2").unwrap(), m.action("a3").unwrap()]
        );
    }

    #[test]
    fn bad_mdps_are_rejected() {
        let bad = shipped().replace("to = \"S1\", p = 0.98", "to = \"S1\", p = 0.90");
        assert!(Mdp::parse(&bad, "x").unwrap_err().contains("sum to"));
        let bad = shipped().replace("to = \"S1\", p = 0.98", "to = \"S99\", p = 0.98");
        assert!(
            Mdp::parse(&bad, "x")
                .unwrap_err()
                .contains("unknown state (transition target) 'S99'")
        );
        let bad = shipped().replace(
            "{ id = \"a8\", name = \"restart\", does = \"restart\" },",
            "{ id = \"a8\", name = \"restart\", does = \"restart\" }, { id = \"a9\", name = \"dance\", does = \"sleep\" },",
        );
        assert!(
            Mdp::parse(&bad, "x")
                .unwrap_err()
                .contains("'a9' has no transitions")
        );
        for (from, to) in [
            ("reward_positive = 2.0", "reward_positive = nan"),
            ("reward_negative = -4.0", "reward_negative = -1e30"),
        ] {
            let bad = shipped().replace(from, to);
            assert_ne!(bad, shipped());
            let e = Mdp::parse(&bad, "x.toml").unwrap_err();
            assert!(
                e.starts_with("x.toml: reward_") && e.contains("a finite number"),
                "{e}"
            );
        }
    }
}
