//! Episodic memory (CRR section 2.5.4, "remembrance of events"): episodes of (state, action,
//! outcome, time), and cue-based retrieval as Soar's epmem does it: the episode matching the most
//! cue attributes wins, the most recent among equals. As in Soar's epmem, the search goes
//! backwards in time and a perfect match (every cue attribute) ends it, so a query costs the
//! episodes newer than its answer, not the whole memory, when episodes are recorded in time order
//! (they are in every experiment; out of order, the whole memory is searched).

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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "EpisodeLog", into = "EpisodeLog")]
pub struct EpisodicMemory {
    episodes: Vec<Episode>,
    /// Whether every episode's time is at least its predecessor's (the backwards search may
    /// then stop at the first perfect match).
    in_time_order: bool,
    /// The largest time of any episode (`None`: no episode).
    latest: Option<u64>,
}

/// The memory as it is stored: its episodes, oldest first.
#[derive(Clone, Serialize, Deserialize)]
struct EpisodeLog {
    episodes: Vec<Episode>,
}

impl From<EpisodeLog> for EpisodicMemory {
    fn from(log: EpisodeLog) -> Self {
        let in_time_order = log.episodes.windows(2).all(|w| w[0].time <= w[1].time);
        let latest = log.episodes.iter().map(|e| e.time).max();
        Self {
            episodes: log.episodes,
            in_time_order,
            latest,
        }
    }
}

impl From<EpisodicMemory> for EpisodeLog {
    fn from(m: EpisodicMemory) -> Self {
        Self {
            episodes: m.episodes,
        }
    }
}

/// How many of `cue`'s attributes `e` matches (the attribute "action" matches its action).
fn matching(e: &Episode, cue: &BTreeMap<String, String>) -> usize {
    cue.iter()
        .filter(|(k, v)| {
            if k.as_str() == "action" {
                e.action == **v
            } else {
                e.state.get(*k) == Some(*v)
            }
        })
        .count()
}

impl Default for EpisodicMemory {
    fn default() -> Self {
        Self::new()
    }
}

impl EpisodicMemory {
    /// An empty memory.
    pub fn new() -> Self {
        Self {
            episodes: Vec::new(),
            in_time_order: true,
            latest: None,
        }
    }

    /// The time of the most recent episode (`None`: none yet). An episode recorded after a
    /// memory loaded from an earlier run must come later than all of that run's, or a query
    /// for the most recent would answer with the earlier run's.
    pub fn latest_time(&self) -> Option<u64> {
        self.latest
    }

    /// Records an episode.
    pub fn record(&mut self, e: Episode) {
        if self.episodes.last().is_some_and(|last| last.time > e.time) {
            self.in_time_order = false;
        }
        self.latest = Some(self.latest.map_or(e.time, |t| t.max(e.time)));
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
        let score = |e: &Episode| matching(e, cue);
        let perfect = cue.len();
        let mut best: Option<(usize, u64, usize)> = None;
        for (i, e) in self.episodes.iter().enumerate().rev() {
            let s = score(e);
            if s > 0 && best.is_none_or(|b| (s, e.time, i) > b) {
                best = Some((s, e.time, i));
                if s == perfect && self.in_time_order {
                    // Every older episode is at most as recent: none can beat this one.
                    break;
                }
            }
        }
        best.map(|(.., i)| &self.episodes[i])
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

    /// The query as defined: the largest (matching attributes, time, record order).
    fn brute_force<'a>(
        m: &'a EpisodicMemory,
        cue: &BTreeMap<String, String>,
    ) -> Option<&'a Episode> {
        let score = |e: &Episode| matching(e, cue);
        m.episodes()
            .iter()
            .enumerate()
            .filter(|(_, e)| score(e) > 0)
            .max_by_key(|(i, e)| (score(e), e.time, *i))
            .map(|(_, e)| e)
    }

    #[test]
    fn the_backwards_search_answers_as_the_whole_search_in_and_out_of_time_order() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for ordered in [true, false] {
            let mut m = EpisodicMemory::new();
            for t in 0..300u64 {
                let time = if ordered {
                    t / 3
                } else {
                    rng.random_range(0..100)
                };
                let phase = ["reach", "release", "sleep"][rng.random_range(0..3)];
                let action = ["a", "b", "c", "d"][rng.random_range(0..4)];
                m.record(ep(time, phase, action));
            }
            assert_eq!(m.in_time_order, ordered);
            // Through a file, as the state directory keeps it.
            let m: EpisodicMemory =
                serde_json::from_str(&serde_json::to_string(&m).unwrap()).unwrap();
            assert_eq!(m.in_time_order, ordered);
            for phase in ["reach", "release", "sleep", "none"] {
                for action in [None, Some("a"), Some("d"), Some("z")] {
                    let mut cue = BTreeMap::from([("phase".to_string(), phase.to_string())]);
                    if let Some(a) = action {
                        cue.insert("action".into(), a.into());
                    }
                    assert_eq!(m.query(&cue), brute_force(&m, &cue), "{cue:?}");
                }
            }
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
