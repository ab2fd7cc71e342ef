//! Episodic memory (CRR section 2.5.4, "remembrance of events"): episodes of (state, action,
//! outcome, time), and cue-based retrieval as Soar's epmem does it: the episode matching the most
//! cue attributes wins, the most recent among equals.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One remembered event.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// When (decision cycle or simulated time; larger is more recent).
    pub time: u64,
    /// The working-memory state as attribute-value pairs.
    pub state: BTreeMap<String, String>,
    /// The action taken.
    pub action: String,
    /// The outcome (reward).
    pub outcome: f64,
}

/// A store of episodes in the order they happened.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct EpisodicMemory {
    episodes: Vec<Episode>,
}

impl EpisodicMemory {
    /// An empty memory.
    pub fn new() -> Self {
        Self::default()
    }

    /// Records an episode.
    pub fn record(&mut self, e: Episode) {
        self.episodes.push(e);
    }

    /// All episodes, oldest first.
    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }

    /// The best match for `cue` (attribute-value pairs; the attribute "action" matches the
    /// episode's action): most attributes matching first, then the most recent (largest time,
    /// then latest recorded). `None` when no episode matches any attribute.
    pub fn query(&self, cue: &BTreeMap<String, String>) -> Option<&Episode> {
        let score = |e: &Episode| {
            cue.iter()
                .filter(|(k, v)| {
                    if k.as_str() == "action" {
                        e.action == **v
                    } else {
                        e.state.get(*k) == Some(*v)
                    }
                })
                .count()
        };
        self.episodes
            .iter()
            .enumerate()
            .map(|(i, e)| (score(e), e.time, i, e))
            .filter(|(s, ..)| *s > 0)
            .max_by(|a, b| (a.0, a.1, a.2).cmp(&(b.0, b.1, b.2)))
            .map(|(.., e)| e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ep(time: u64, phase: &str, action: &str) -> Episode {
        Episode {
            time,
            state: BTreeMap::from([("phase".to_string(), phase.to_string())]),
            action: action.into(),
            outcome: 0.0,
        }
    }

    #[test]
    fn best_match_first_then_most_recent() {
        let mut m = EpisodicMemory::new();
        m.record(ep(1, "release", "release-left"));
        m.record(ep(2, "reach", "reach"));
        m.record(ep(3, "release", "release-right"));
        m.record(ep(4, "reach", "wait"));
        let cue = BTreeMap::from([("phase".to_string(), "release".to_string())]);
        // Where did it last release the object?
        assert_eq!(m.query(&cue).unwrap().action, "release-right");
        // A better match beats a more recent one.
        let cue2 = BTreeMap::from([
            ("phase".to_string(), "release".to_string()),
            ("action".to_string(), "release-left".to_string()),
        ]);
        assert_eq!(m.query(&cue2).unwrap().time, 1);
        let none = BTreeMap::from([("phase".to_string(), "sleep".to_string())]);
        assert!(m.query(&none).is_none());
    }
}
