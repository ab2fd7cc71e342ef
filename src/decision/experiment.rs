//! CRR's experiments (section 2.6.3): the simulated experimenter of section 2.5.1 and Fig. 2.3,
//! the cognitive cycle of Fig. 2.7, and the two experimental sets: ES1 (learn when to reach,
//! Table 2.1) and ES2 (learn where to release, Table 2.2).
//!
//! The cognitive cycle: the experimenter's spoken cue (the text itself, or with `--speech` what
//! pocketsphinx hears of its synthesised voice) is looked up in semantic memory for its valence;
//! a non-neutral valence is the reward and makes the agent "stop to think" (the decision is
//! learned); think-remember queries episodic memory for where the object was last released.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::agent::{DecisionConfig, Policy};
pub use super::cycle::QEntry;
use super::cycle::{Cognition, Feedback, LearnedTable};
use super::mdp::{Mdp, Skill};
use crate::memory::SemanticMemory;

/// A cue the experimenter speaks when presenting the object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Cue {
    Wait,
    Go,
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

/// The names [`cue_order`] knows: ES1's five cases, and ES2's plan (every trial "go"; "wait"
/// also names a constant order).
pub const CUE_ORDERS: [&str; 7] = ["C1", "C2", "C3", "C4", "C5", "go", "wait"];

/// The experimenter's cues for `trials` trials in the order `name` names: one of ES1's cases
/// C1-C5 ([`es1_cases`], seeded by `seed`), or one word said at every trial ("go": ES2's plan,
/// which assumes ES1 learned).
pub fn cue_order(name: &str, trials: usize, seed: u64) -> Result<Vec<Cue>, String> {
    if let Some(c) = Cue::from_word(name) {
        return Ok(vec![c; trials]);
    }
    es1_cases(trials, seed)
        .into_iter()
        .find(|(c, _)| c == name)
        .map(|(_, cues)| cues)
        .ok_or_else(|| format!("no cue order '{name}': one of {}", CUE_ORDERS.join(", ")))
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

/// How a trial goes: the experimenter's plan for it (section 2.5.1).
#[derive(Debug, Clone)]
pub struct Trial {
    /// The cue the experimenter says when presenting the object.
    pub cue: Cue,
    /// Skills taken without choosing wherever they are available (ES2 assumes ES1 learned: the
    /// robot reaches).
    pub given: Vec<Skill>,
    /// The trial ends once one of these skills has been judged (ES1 ends at the reach or the
    /// sleep); it ends at the first punishment in any case.
    pub ends_after: Vec<Skill>,
}

impl Trial {
    /// An ES1 trial: the cue, and the decision to reach or sleep judged.
    pub fn es1(cue: Cue) -> Self {
        Self {
            cue,
            given: Vec::new(),
            ends_after: vec![Skill::Reach, Skill::Sleep],
        }
    }

    /// An ES2 trial: "go", the reach given, the release judged.
    pub fn es2() -> Self {
        Self {
            cue: Cue::Go,
            given: vec![Skill::Reach],
            ends_after: vec![Skill::Release, Skill::Sleep],
        }
    }
}

/// What happened in one trial.
#[derive(Debug, Clone, Serialize)]
pub struct TrialRecord {
    /// The cue said.
    pub cue: Cue,
    /// The decisions the agent made: (state id, action id).
    pub decisions: Vec<(String, String)>,
    /// Every skill that ran, in order, with its outcome.
    pub skills: Vec<(Skill, String)>,
    /// The experimenter's words, in order.
    pub words: Vec<String>,
    /// Whether the last judgement was a reward.
    pub success: bool,
}

/// The agent in its world: the cognitive cycle ([`Cognition`]) over the MDP, and the
/// experimenter. Everything about the task comes from the MDP: which states listen, what each
/// action does, where each outcome leads.
pub struct World<'a> {
    mdp: &'a Mdp,
    /// The cognitive cycle: learner and memories.
    pub mind: Cognition,
    /// Reaches carried out so far.
    reaches: u64,
    /// Unknown words heard (logged, not fatal).
    pub unknown_words: Vec<String>,
    /// Words the experimenter said that were not heard at all.
    pub unheard: usize,
    /// Where the experimenter saw the object last released (the first release is expected
    /// in any other location than 1).
    last_release: u8,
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
        Ok(Self {
            mind: Cognition::new(mdp.clone(), semantic.clone(), config, seed),
            mdp,
            reaches: 0,
            unknown_words: Vec::new(),
            unheard: 0,
            last_release: 1,
        })
    }

    /// The experimenter's word heard through `ear`, given to the cognitive cycle as feedback.
    fn feedback(&mut self, said: &str, ear: &mut Ear) {
        let heard = ear(said);
        if heard.is_none() {
            tracing::warn!("the experimenter said '{said}' but nothing was heard");
            self.unheard += 1;
        }
        if self.mind.feedback(heard.as_deref()) == Feedback::Unknown
            && let Some(w) = heard
        {
            tracing::warn!("unknown word '{w}': no stimulus in semantic memory");
            self.unknown_words.push(w);
        }
    }

    /// Carries out `skill` (the action `action`'s) and says how it ended: "done", "failed",
    /// or what recall found.
    fn act(&mut self, action: usize, reach: &mut Reacher) -> String {
        match self.mdp.skills[action].0 {
            Skill::Reach => {
                self.reaches += 1;
                if reach(self.reaches) {
                    "done"
                } else {
                    "failed"
                }
                .into()
            }
            Skill::Recall => self.mind.recall(),
            _ => "done".into(),
        }
    }

    /// What the experimenter says after `skill` ended with `outcome` (section 2.5.1), if
    /// anything: a punishment for a failed act once the object is presented, a reward for
    /// reaching after "go" or sleeping after "wait", and for releasing it somewhere else
    /// than last time.
    fn judge(&mut self, skill: Skill, location: Option<u8>, ok: bool, cue: Cue) -> Option<bool> {
        match skill {
            Skill::Initialize | Skill::Localize | Skill::Restart => None,
            _ if !ok => Some(false),
            Skill::Reach => Some(cue == Cue::Go),
            Skill::Sleep => Some(cue == Cue::Wait),
            Skill::Release => {
                let at = location.unwrap_or(0);
                let alternated = at != self.last_release;
                self.last_release = at;
                Some(alternated)
            }
            Skill::Grasp | Skill::Recall => None,
        }
    }

    /// One trial (Fig. 2.3): from the start state, the agent decides wherever it has a choice
    /// (a listening state's values kept per cue heard), each action's skill runs, the MDP's
    /// transition for its outcome is followed (a process error drawn with the model's
    /// probability), and the experimenter's feedback is the reward; each decision is updated
    /// when the next one is made (Q-learning or SARSA) or when the trial ends.
    pub fn trial(&mut self, plan: &Trial, reach: &mut Reacher, ear: &mut Ear) -> TrialRecord {
        let mdp = self.mdp;
        let mut record = TrialRecord {
            cue: plan.cue,
            decisions: Vec::new(),
            skills: Vec::new(),
            words: Vec::new(),
            success: false,
        };
        self.mind.begin();
        for _ in 0..1000 {
            let s = self.mind.state();
            if self.mind.wants_cue() {
                let heard = ear(plan.cue.word());
                self.mind.hear_cue(heard.as_deref());
            }
            let Some(a) = self.mind.decide(&plan.given) else {
                break;
            };
            if mdp.available(s).len() > 1 && !plan.given.contains(&mdp.skills[a].0) {
                record
                    .decisions
                    .push((mdp.states[s].0.clone(), mdp.actions[a].0.clone()));
            }
            // Act: a process error with the model's probability, else the skill itself.
            let (skill, location) = mdp.skills[a];
            let outcome = if self.mind.process_error(a) {
                "failed".to_string()
            } else {
                self.act(a, reach)
            };
            let ok = outcome != "failed";
            record.skills.push((skill, outcome.clone()));
            self.mind.outcome(a, &outcome);
            // The experimenter watches, and may speak.
            if let Some(good) = self.judge(skill, location, ok, plan.cue) {
                let word = if good { "great" } else { "stop" };
                record.words.push(word.into());
                record.success = good;
                self.feedback(word, ear);
                if !good || plan.ends_after.contains(&skill) {
                    break;
                }
            }
            if skill == Skill::Restart {
                break;
            }
        }
        self.mind.end();
        record
    }

    /// ES1: the object is presented with `cue`; the agent reaches or sleeps; the experimenter
    /// rewards ("great") or punishes ("stop").
    pub fn es1_response(&mut self, cue: Cue, reach: &mut Reacher, ear: &mut Ear) -> Es1Response {
        let r = self.trial(&Trial::es1(cue), reach, ear);
        let action = r
            .decisions
            .last()
            .and_then(|(_, a)| self.mdp.action(a))
            .map_or_else(|| "none".to_string(), |a| self.mdp.actions[a].1.clone());
        Es1Response {
            cue,
            action,
            success: r.success,
        }
    }

    /// ES2: the object is reached (by `reach`) and grasped; the agent may think (remember the
    /// last release) and releases it in one of two locations; alternating is rewarded. A
    /// failed reach is punished and ends the response.
    pub fn es2_response(&mut self, reach: &mut Reacher, ear: &mut Ear) -> Es2Response {
        let r = self.trial(&Trial::es2(), reach, ear);
        let reach_failed = r
            .skills
            .iter()
            .any(|(s, o)| *s == Skill::Reach && o == "failed");
        let thought = r.decisions.iter().any(|(_, a)| {
            self.mdp
                .action(a)
                .is_some_and(|a| self.mdp.skills[a].0 == Skill::Recall)
        });
        let action = if reach_failed {
            "reach-failed".to_string()
        } else {
            r.decisions
                .last()
                .map_or_else(|| "none".to_string(), |(s, a)| self.label(s, a))
        };
        Es2Response {
            action,
            thought,
            success: r.success,
        }
    }

    /// The paper's label of deciding `action` in `state` (ids), or "action @ state".
    fn label(&self, state: &str, action: &str) -> String {
        let (Some(s), Some(a)) = (self.mdp.state(state), self.mdp.action(action)) else {
            return format!("{action} @ {state}");
        };
        self.mdp
            .labels
            .iter()
            .find(|(ls, la, _)| (*ls, *la) == (s, a))
            .map_or_else(
                || format!("{} @ {}", self.mdp.actions[a].1, self.mdp.states[s].0),
                |(_, _, l)| l.clone(),
            )
    }

    /// The agent's table with readable keys: (state id, cue heard ("" for none), action name,
    /// Q) for every non-zero entry.
    pub fn q_entries(&self) -> Vec<QEntry> {
        self.mind.q_entries()
    }

    /// What the agent learned: its values and the decisions made in each state.
    pub fn learned(&self) -> LearnedTable {
        self.mind.learned()
    }

    /// Table 2.2: each labelled decision (the MDP's `labels`), how often it was made, and its
    /// Q-value.
    pub fn labelled_decisions(&self) -> Vec<(String, usize, f64)> {
        self.mind.labelled_decisions()
    }
}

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
) -> Result<(Vec<Es1Case>, LearnedTable), String> {
    let mut out = Vec::new();
    let mut learned = LearnedTable::default();
    for (ci, (case, cues)) in es1_cases(responses, seed).into_iter().enumerate() {
        if interrupted() {
            break;
        }
        let count = |policy: Option<Policy>,
                     salt: u64,
                     reach: &mut Reacher,
                     ear: &mut Ear|
         -> Result<(usize, LearnedTable), String> {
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
            Ok((n, w.learned()))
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
    /// What was learned.
    pub learned: LearnedTable,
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
    let rows = w.labelled_decisions();
    Ok(Es2Result {
        rows,
        responses: rs,
        learned: w.learned(),
    })
}

/// What the model of a whole task learns from no knowledge in `trials` trials: the cues in ES1's
/// case C4 order (seeded random), each trial judged to its release or sleep, every skill
/// succeeding but for the model's process errors. A state to start an embodied run from
/// (`robotd run --task crr-reach` loads the Q-table and episodic memory it gives).
pub fn practise<'a>(
    mdp: &'a Mdp,
    semantic: &'a SemanticMemory,
    config: &DecisionConfig,
    trials: usize,
    seed: u64,
) -> Result<World<'a>, String> {
    let mut w = World::new(mdp, semantic, config.clone(), seed)?;
    let cues = es1_cases(trials, seed)
        .into_iter()
        .nth(3)
        .map(|(_, c)| c)
        .unwrap_or_default();
    for cue in cues {
        let plan = Trial {
            cue,
            given: Vec::new(),
            ends_after: vec![Skill::Release, Skill::Sleep],
        };
        w.trial(&plan, &mut |_| true, &mut text_ear);
    }
    Ok(w)
}
