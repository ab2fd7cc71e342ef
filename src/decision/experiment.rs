//! CRR's experiments (section 2.6.3): the simulated experimenter of section 2.5.1 and Fig. 2.3,
//! the cognitive cycle of Fig. 2.7, and the two experimental sets: ES1 (learn when to reach,
//! Table 2.1) and ES2 (learn where to release, Table 2.2).
//!
//! The cognitive cycle: the experimenter's spoken cue (the text itself, or with `--speech` what
//! pocketsphinx hears of its synthesised voice) is looked up in semantic memory for its valence;
//! a non-neutral valence is the reward and makes the agent "stop to think" (the decision is
//! learned); think-remember queries episodic memory for where the object was last released.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::agent::{Agent, DecisionConfig, Policy};
use super::mdp::Mdp;
use crate::memory::{Episode, EpisodicMemory, SemanticMemory, Valence};

/// A cue the experimenter speaks when presenting the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cue {
    Wait,
    Go,
}

/// Context refining an MDP state for the agent: what it heard.
const CONTEXTS: usize = 3;

fn key(state: usize, cue: Option<Cue>) -> usize {
    state * CONTEXTS
        + match cue {
            None => 0,
            Some(Cue::Wait) => 1,
            Some(Cue::Go) => 2,
        }
}

/// The five cue orders of ES1 (20 presentations each).
pub fn es1_cases(responses: usize, seed: u64) -> Vec<(String, Vec<Cue>)> {
    use rand::RngExt;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xE51);
    let alt = |k: usize| {
        if k.is_multiple_of(2) {
            Cue::Go
        } else {
            Cue::Wait
        }
    };
    vec![
        ("C1".into(), (0..responses).map(alt).collect()),
        (
            "C2".into(),
            (0..responses)
                .map(|k| if (k / 5) % 2 == 0 { Cue::Go } else { Cue::Wait })
                .collect(),
        ),
        (
            "C3".into(),
            (0..responses)
                .map(|k| {
                    if k < responses / 2 {
                        Cue::Wait
                    } else {
                        Cue::Go
                    }
                })
                .collect(),
        ),
        (
            "C4".into(),
            (0..responses)
                .map(|_| {
                    if rng.random::<bool>() {
                        Cue::Go
                    } else {
                        Cue::Wait
                    }
                })
                .collect(),
        ),
        (
            "C5".into(),
            (0..responses)
                .map(|k| if (k / 2) % 2 == 0 { Cue::Wait } else { Cue::Go })
                .collect(),
        ),
    ]
}

/// Whether the arm reaches the object (the decision layer alone says yes; `--embodied` asks the
/// visual servo).
pub type Reacher<'a> = dyn FnMut(u64) -> bool + 'a;

/// What the robot hears when the experimenter says a word: the word itself on the text-cue
/// path ([`text_ear`]), or what speech recognition makes of the experimenter's synthesised
/// voice; `None` when nothing was heard.
pub type Ear<'a> = dyn FnMut(&str) -> Option<String> + 'a;

/// The text-cue path: every word is heard as said.
pub fn text_ear(word: &str) -> Option<String> {
    Some(word.to_owned())
}

impl Cue {
    /// The spoken word.
    pub fn word(self) -> &'static str {
        match self {
            Cue::Wait => "wait",
            Cue::Go => "go",
        }
    }

    /// The cue a heard word names.
    pub fn from_word(w: &str) -> Option<Self> {
        match w {
            "wait" => Some(Cue::Wait),
            "go" => Some(Cue::Go),
            _ => None,
        }
    }
}

/// The agent in its world: MDP, memories, experimenter.
pub struct World<'a> {
    mdp: &'a Mdp,
    semantic: &'a SemanticMemory,
    /// Episodic memory of the run.
    pub episodic: EpisodicMemory,
    /// The learner.
    pub agent: Agent,
    rng: ChaCha8Rng,
    time: u64,
    /// Unknown words heard (logged, not fatal).
    pub unknown_words: Vec<String>,
    /// Words the experimenter said that were not heard at all.
    pub unheard: usize,
    /// Where the object really was last released (1 or 2).
    last_release: u8,
    ids: Ids,
}

#[derive(Debug, Clone, Copy)]
struct Ids {
    s0: usize,
    s1: usize,
    s2: usize,
    s3: usize,
    s5: usize,
    s6: usize,
    s8a: usize,
    s8b: usize,
    a0: usize,
    a1: usize,
    a2: usize,
    a3: usize,
    a5: usize,
    a6: usize,
    a7: usize,
}

fn ids(m: &Mdp) -> Result<Ids, String> {
    let s = |id: &str| {
        m.state(id)
            .ok_or_else(|| format!("the MDP has no state {id}"))
    };
    let a = |id: &str| {
        m.action(id)
            .ok_or_else(|| format!("the MDP has no action {id}"))
    };
    Ok(Ids {
        s0: s("S0")?,
        s1: s("S1")?,
        s2: s("S2")?,
        s3: s("S3")?,
        s5: s("S5")?,
        s6: s("S6")?,
        s8a: s("S8A")?,
        s8b: s("S8B")?,
        a0: a("a0")?,
        a1: a("a1")?,
        a2: a("a2")?,
        a3: a("a3")?,
        a5: a("a5")?,
        a6: a("a6")?,
        a7: a("a7")?,
    })
}

/// One ES1 response.
#[derive(Debug, Clone, Serialize)]
pub struct Es1Response {
    pub cue: Cue,
    pub action: String,
    pub success: bool,
}

/// One ES2 response.
#[derive(Debug, Clone, Serialize)]
pub struct Es2Response {
    /// Table 2.2's action name (think-Remember is counted separately).
    pub action: String,
    pub thought: bool,
    pub success: bool,
}

impl<'a> World<'a> {
    /// A world with an agent knowing nothing.
    pub fn new(
        mdp: &'a Mdp,
        semantic: &'a SemanticMemory,
        config: DecisionConfig,
        seed: u64,
    ) -> Result<Self, String> {
        let ids = ids(mdp)?;
        Ok(Self {
            agent: Agent::new(mdp.states.len() * CONTEXTS, mdp.actions.len(), config),
            mdp,
            semantic,
            episodic: EpisodicMemory::new(),
            rng: ChaCha8Rng::seed_from_u64(seed),
            time: 0,
            unknown_words: Vec::new(),
            unheard: 0,
            last_release: 1,
            ids,
        })
    }

    /// The cognitive cycle's reward for a word: its valence in semantic memory.
    fn feedback(&mut self, said: &str, ear: &mut Ear) -> f64 {
        let Some(word) = ear(said) else {
            tracing::warn!("the experimenter said '{said}' but nothing was heard");
            self.unheard += 1;
            return 0.0;
        };
        let word = word.as_str();
        match self.semantic.lookup(word).map(|s| s.valence) {
            Some(Valence::Positive) => self.mdp.reward_positive,
            Some(Valence::Negative) => self.mdp.reward_negative,
            Some(Valence::Neutral) => 0.0,
            None => {
                tracing::warn!("unknown word '{word}': no stimulus in semantic memory");
                self.unknown_words.push(word.to_owned());
                0.0
            }
        }
    }

    fn forced(&mut self, state: usize, action: usize) -> usize {
        self.mdp.step(state, action, &mut self.rng)
    }

    /// ES1: the object is presented with `cue`; the agent reaches or sleeps; the experimenter
    /// rewards ("great") or punishes ("stop").
    pub fn es1_response(&mut self, cue: Cue, reach: &mut Reacher, ear: &mut Ear) -> Es1Response {
        let i = self.ids;
        // Initialise and localise until the object is presented (process errors repeat them).
        let mut s = self.mdp.start;
        let mut guard = 0;
        while s != i.s6 && guard < 1000 {
            s = if s == i.s0 {
                self.forced(s, i.a0)
            } else if s == i.s1 {
                self.forced(s, i.a1)
            } else {
                i.s0
            };
            guard += 1;
        }
        // The agent's context is the cue it heard, which speech may get wrong.
        let heard = ear(cue.word()).as_deref().and_then(Cue::from_word);
        let k = key(i.s6, heard);
        let avail = [i.a2, i.a3];
        let a = self.agent.choose(k, &avail, &mut self.rng);
        let mut next = self.mdp.step(i.s6, a, &mut self.rng);
        if a == i.a2 && next == i.s2 {
            self.time += 1;
            if !reach(self.time) {
                next = i.s0;
            }
        }
        let word = match (a == i.a2, next, cue) {
            (true, n, Cue::Go) if n == i.s2 => "great",
            (false, n, Cue::Wait) if n == i.s5 => "great",
            (_, n, _) if n == i.s0 => "stop",
            _ => "stop",
        };
        let r = self.feedback(word, ear);
        self.agent.update(k, a, r, None);
        Es1Response {
            cue,
            action: self.mdp.actions[a].1.clone(),
            success: r > 0.0,
        }
    }

    /// ES2: the object is grasped; the agent may think (remember the last release) and releases
    /// it in one of two locations; alternating is rewarded. With the body in the loop the object
    /// is first reached (`reach`); a failed reach is punished and ends the response.
    pub fn es2_response(&mut self, reach: &mut Reacher, ear: &mut Ear) -> Es2Response {
        let i = self.ids;
        self.time += 1;
        if !reach(self.time) {
            self.feedback("stop", ear);
            return Es2Response {
                action: "reach-failed".into(),
                thought: false,
                success: false,
            };
        }
        let k3 = key(i.s3, None);
        let avail3 = [i.a5, i.a6, i.a7];
        let a = self.agent.choose(k3, &avail3, &mut self.rng);
        let (release, thought, state_key, name) = if a == i.a5 {
            // think-remember: query episodic memory for the last release.
            let cue = BTreeMap::from([("phase".to_string(), "release".to_string())]);
            let recalled = self.episodic.query(&cue).map(|e| e.action.clone());
            let next = self.mdp.step(i.s3, a, &mut self.rng);
            if next == i.s0 {
                let r = self.feedback("stop", ear);
                self.agent.update(k3, a, r, None);
                return Es2Response {
                    action: "think-Remember".into(),
                    thought: true,
                    success: false,
                };
            }
            let s8 = match recalled.as_deref() {
                Some("release-loc-2") => i.s8a,
                _ => i.s8b,
            };
            let k8 = key(s8, None);
            let avail8 = [i.a6, i.a7];
            let a8 = self.agent.choose(k8, &avail8, &mut self.rng);
            self.agent.update(k3, a, 0.0, Some((k8, &avail8, a8)));
            let suffix = if s8 == i.s8a { "A" } else { "B" };
            let loc = if a8 == i.a6 { 1 } else { 2 };
            (a8, true, k8, format!("think-release-loc-{loc}-{suffix}"))
        } else {
            let loc = if a == i.a6 { 1 } else { 2 };
            (a, false, k3, format!("release-loc-{loc}"))
        };
        let state = if thought {
            if name.ends_with('A') { i.s8a } else { i.s8b }
        } else {
            i.s3
        };
        let next = self.mdp.step(state, release, &mut self.rng);
        let loc: u8 = if release == i.a6 { 1 } else { 2 };
        let success = next != i.s0 && loc != self.last_release;
        let r = self.feedback(if success { "great" } else { "stop" }, ear);
        self.agent.update(state_key, release, r, None);
        if next != i.s0 {
            self.last_release = loc;
            self.time += 1;
            self.episodic.record(Episode {
                time: self.time,
                state: BTreeMap::from([("phase".to_string(), "release".to_string())]),
                action: format!("release-loc-{loc}"),
                outcome: r,
            });
        }
        Es2Response {
            action: name,
            thought,
            success,
        }
    }

    /// The agent's table with readable keys: (state id, context, action name, Q) for every
    /// non-zero entry.
    pub fn q_entries(&self) -> Vec<QEntry> {
        let mut v = Vec::new();
        for (s, (sid, _)) in self.mdp.states.iter().enumerate() {
            for (c, ctx) in ["", "wait", "go"].iter().enumerate() {
                for (a, (_, aname)) in self.mdp.actions.iter().enumerate() {
                    let q = self.agent.q(s * CONTEXTS + c, a);
                    if q != 0.0 {
                        v.push((sid.clone(), *ctx, aname.clone(), q));
                    }
                }
            }
        }
        v
    }

    /// Table 2.2's actions with their Q-values.
    pub fn es2_q_values(&self) -> Vec<(String, f64)> {
        let i = self.ids;
        let q = |s: usize, a: usize| self.agent.q(key(s, None), a);
        vec![
            ("think-Remember".into(), q(i.s3, i.a5)),
            ("think-release-loc-2-A".into(), q(i.s8a, i.a7)),
            ("think-release-loc-2-B".into(), q(i.s8b, i.a7)),
            ("think-release-loc-1-A".into(), q(i.s8a, i.a6)),
            ("think-release-loc-1-B".into(), q(i.s8b, i.a6)),
            ("release-loc-2".into(), q(i.s3, i.a7)),
            ("release-loc-1".into(), q(i.s3, i.a6)),
        ]
    }

    /// ES1's Q-values: (cue, action, Q).
    pub fn es1_q_values(&self) -> Vec<(Cue, String, f64)> {
        let i = self.ids;
        let mut v = Vec::new();
        for cue in [Cue::Wait, Cue::Go] {
            for a in [i.a2, i.a3] {
                v.push((
                    cue,
                    self.mdp.actions[a].1.clone(),
                    self.agent.q(key(i.s6, Some(cue)), a),
                ));
            }
        }
        v
    }
}

/// One learned value with readable keys: state id, cue heard ("" for none), action name, Q.
pub type QEntry = (String, &'static str, String, f64);

/// One row of Table 2.1.
#[derive(Debug, Clone, Serialize)]
pub struct Es1Case {
    pub case: String,
    pub rl_successes: usize,
    pub rl_rate: f64,
    pub random_successes: usize,
    pub random_rate: f64,
}

/// ES1: each case under the RL policy and under a random one, each from no prior knowledge.
/// Returns Table 2.1's rows and what the RL agent of the last case learned; once `interrupted`
/// says so, the cases done so far.
#[allow(clippy::too_many_arguments)]
pub fn es1(
    mdp: &Mdp,
    semantic: &SemanticMemory,
    config: &DecisionConfig,
    responses: usize,
    seed: u64,
    reach: &mut Reacher,
    ear: &mut Ear,
    interrupted: &dyn Fn() -> bool,
) -> Result<(Vec<Es1Case>, Vec<QEntry>), String> {
    let mut out = Vec::new();
    let mut learned = Vec::new();
    for (ci, (case, cues)) in es1_cases(responses, seed).into_iter().enumerate() {
        if interrupted() {
            break;
        }
        let count = |policy: Option<Policy>,
                     salt: u64,
                     reach: &mut Reacher,
                     ear: &mut Ear|
         -> Result<(usize, Vec<QEntry>), String> {
            let mut c = config.clone();
            if let Some(p) = policy {
                c.policy = p;
            }
            let mut w = World::new(
                mdp,
                semantic,
                c,
                seed.wrapping_mul(31).wrapping_add(ci as u64 * 2 + salt),
            )?;
            let n = cues
                .iter()
                .filter(|&&cue| w.es1_response(cue, reach, ear).success)
                .count();
            Ok((n, w.q_entries()))
        };
        let (rl, q) = count(None, 0, reach, ear)?;
        learned = q;
        let (random, _) = count(Some(Policy::Random), 1, reach, ear)?;
        out.push(Es1Case {
            case,
            rl_successes: rl,
            rl_rate: rl as f64 / responses as f64,
            random_successes: random,
            random_rate: random as f64 / responses as f64,
        });
    }
    Ok((out, learned))
}

/// ES2's result: each action's frequency and Q-value (Table 2.2), and the responses.
#[derive(Debug, Clone, Serialize)]
pub struct Es2Result {
    pub rows: Vec<(String, usize, f64)>,
    pub responses: Vec<Es2Response>,
    /// The learned table.
    pub learned: Vec<QEntry>,
}

/// ES2 from no prior knowledge: `responses` releases (each after a reach by `reach`), or those
/// made before `interrupted` says so.
#[allow(clippy::too_many_arguments)]
pub fn es2(
    mdp: &Mdp,
    semantic: &SemanticMemory,
    config: &DecisionConfig,
    responses: usize,
    seed: u64,
    reach: &mut Reacher,
    ear: &mut Ear,
    interrupted: &dyn Fn() -> bool,
) -> Result<Es2Result, String> {
    let mut w = World::new(mdp, semantic, config.clone(), seed)?;
    let rs: Vec<Es2Response> = (0..responses)
        .map_while(|_| (!interrupted()).then(|| w.es2_response(reach, ear)))
        .collect();
    let rows = w
        .es2_q_values()
        .into_iter()
        .map(|(name, q)| {
            let freq = if name == "think-Remember" {
                rs.iter().filter(|r| r.thought).count()
            } else {
                rs.iter().filter(|r| r.action == name).count()
            };
            (name, freq, q)
        })
        .collect();
    Ok(Es2Result {
        rows,
        responses: rs,
        learned: w.q_entries(),
    })
}
