//! A task MDP as data (CRR section 2.5.4, Fig. 2.4): states, actions, transition probabilities
//! and the feedback rewards, validated on load.

use std::collections::BTreeMap;
use std::path::Path;

use rand::RngExt;
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Named {
    id: String,
    name: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Transition {
    from: String,
    action: String,
    to: String,
    p: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct MdpFile {
    name: String,
    description: String,
    start: String,
    reward_positive: f64,
    reward_negative: f64,
    states: Vec<Named>,
    actions: Vec<Named>,
    transitions: Vec<Transition>,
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
    /// outcomes[(state, action)] = [(next state, probability)].
    outcomes: BTreeMap<(usize, usize), Vec<(usize, f64)>>,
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
        let index = |list: &[Named], id: &str, what: &str| {
            list.iter()
                .position(|n| n.id == id)
                .ok_or_else(|| format!("{source}: unknown {what} '{id}'"))
        };
        for (list, what) in [(&f.states, "state"), (&f.actions, "action")] {
            let mut seen = std::collections::BTreeSet::new();
            for n in list.iter() {
                if !seen.insert(&n.id) {
                    return Err(format!("{source}: {what} '{}' is defined twice", n.id));
                }
            }
        }
        let mut outcomes: BTreeMap<(usize, usize), Vec<(usize, f64)>> = BTreeMap::new();
        for t in &f.transitions {
            let s = index(&f.states, &t.from, "state")?;
            let a = index(&f.actions, &t.action, "action")?;
            let to = index(&f.states, &t.to, "state (transition target)")?;
            if !(t.p.is_finite() && t.p > 0.0 && t.p <= 1.0) {
                return Err(format!(
                    "{source}: {} --{}--> {}: probability {} must be in (0, 1]",
                    t.from, t.action, t.to, t.p
                ));
            }
            outcomes.entry((s, a)).or_default().push((to, t.p));
        }
        for ((s, a), outs) in &outcomes {
            let sum: f64 = outs.iter().map(|(_, p)| p).sum();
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
        let start = index(&f.states, &f.start, "start state")?;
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
        Ok(Self {
            name: f.name,
            description: f.description,
            states: f.states.into_iter().map(|n| (n.id, n.name)).collect(),
            actions: f.actions.into_iter().map(|n| (n.id, n.name)).collect(),
            start,
            reward_positive: f.reward_positive,
            reward_negative: f.reward_negative,
            outcomes,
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

    /// Actions available in `state`.
    pub fn available(&self, state: usize) -> Vec<usize> {
        self.outcomes
            .keys()
            .filter(|(s, _)| *s == state)
            .map(|(_, a)| *a)
            .collect()
    }

    /// The outcomes of taking `action` in `state`.
    pub fn outcomes(&self, state: usize, action: usize) -> &[(usize, f64)] {
        self.outcomes
            .get(&(state, action))
            .map_or(&[], Vec::as_slice)
    }

    /// Samples the next state.
    pub fn step(&self, state: usize, action: usize, rng: &mut impl rand::Rng) -> usize {
        let outs = self.outcomes(state, action);
        let mut u: f64 = rng.random();
        for &(to, p) in outs {
            if u < p {
                return to;
            }
            u -= p;
        }
        outs.last().map_or(self.start, |o| o.0)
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
        let mut avail = m.available(s6);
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
            "{ id = \"a8\", name = \"restart\" },",
            "{ id = \"a8\", name = \"restart\" }, { id = \"a9\", name = \"dance\" },",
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
