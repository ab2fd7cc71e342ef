//! Tabular reinforcement learning (CRR section 2.5.4): Q-learning, or SARSA, over the MDP's
//! states (refined by context: the cue heard), with epsilon-greedy or Boltzmann exploration.
//!
//! Defaults follow Soar-RL, which CRR used: learning rate 0.3, discount 0.9, Q-values starting
//! at 0, epsilon-greedy with epsilon 0.1 at first. Where robotd departs from it, the epsilon
//! decays with the decisions made in each state (GLIE, "greedy in the limit with infinite
//! exploration", Singh et al. 2000): a fixed 0.1 explores at each of a trial's three choices and
//! caps a learned policy's success rate near 0.87, below CRR's "at least 90 %" once learned.

use rand::RngExt;
use serde::{Deserialize, Serialize};

/// The update rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    /// Off-policy: the target uses the best next action.
    QLearning,
    /// On-policy: the target uses the next action actually chosen.
    Sarsa,
}

/// How actions are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Policy {
    /// The best action, or a uniformly random one with probability epsilon.
    EpsilonGreedy { epsilon: f64 },
    /// GLIE: epsilon-greedy whose epsilon in a state (with its cue) decays with the decisions
    /// already made there, n: epsilon_n = epsilon * decay / (decay + n). It goes to 0, and its
    /// sum over n diverges, so every action is still tried infinitely often.
    DecayingEpsilonGreedy { epsilon: f64, decay: f64 },
    /// Softmax over Q / temperature.
    Boltzmann { temperature: f64 },
    /// Uniformly random (the baseline of Table 2.1).
    Random,
}

/// `[decision]` settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DecisionConfig {
    pub algorithm: Algorithm,
    /// Learning rate.
    pub learning_rate: f64,
    /// Discount.
    pub discount: f64,
    /// Exploration.
    pub policy: Policy,
}

impl DecisionConfig {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !unit(self.learning_rate) || !unit(self.discount) {
            return Err("learning_rate and discount must be in [0, 1]".into());
        }
        match self.policy {
            Policy::EpsilonGreedy { epsilon } | Policy::DecayingEpsilonGreedy { epsilon, .. }
                if !unit(epsilon) =>
            {
                Err("epsilon must be in [0, 1]".into())
            }
            Policy::DecayingEpsilonGreedy { decay, .. } if !(decay.is_finite() && decay > 0.0) => {
                Err(format!(
                    "decay = {decay}: the decisions in a state after which its epsilon has \
                     halved must be a positive number"
                ))
            }
            Policy::Boltzmann { temperature }
                if !(temperature.is_finite() && temperature > 0.0) =>
            {
                Err("temperature must be positive".into())
            }
            _ => Ok(()),
        }
    }
}

/// A Q-table agent over `states` x `actions`, with the number of decisions made in each state
/// (what a decaying exploration decays with).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Agent {
    q: Vec<Vec<f64>>,
    decisions: Vec<u64>,
    config: DecisionConfig,
}

impl Agent {
    /// An agent knowing nothing (all Q = 0, no decision made).
    pub fn new(states: usize, actions: usize, config: DecisionConfig) -> Self {
        Self {
            q: vec![vec![0.0; actions]; states],
            decisions: vec![0; states],
            config,
        }
    }

    /// An agent with the values `q` (rows of states, columns of actions: what
    /// [`Agent::table`] gave) and the decisions made in each state (what
    /// [`Agent::decisions`] gave).
    pub fn from_table(q: Vec<Vec<f64>>, decisions: Vec<u64>, config: DecisionConfig) -> Self {
        Self {
            q,
            decisions,
            config,
        }
    }

    /// How many decisions were made in each state.
    pub fn decisions(&self) -> &[u64] {
        &self.decisions
    }

    /// Counts one decision made in state `s`.
    pub fn decided(&mut self, s: usize) {
        self.decisions[s] = self.decisions[s].saturating_add(1);
    }

    /// The probability of exploring in state `s` now (0 for Boltzmann and random, which have
    /// none of their own).
    pub fn epsilon(&self, s: usize) -> f64 {
        match self.config.policy {
            Policy::EpsilonGreedy { epsilon } => epsilon,
            Policy::DecayingEpsilonGreedy { epsilon, decay } => {
                epsilon * decay / (decay + self.decisions[s] as f64)
            }
            Policy::Boltzmann { .. } | Policy::Random => 0.0,
        }
    }

    /// Q(s, a).
    pub fn q(&self, s: usize, a: usize) -> f64 {
        self.q[s][a]
    }

    /// The table.
    pub fn table(&self) -> &[Vec<f64>] {
        &self.q
    }

    /// The settings.
    pub fn config(&self) -> &DecisionConfig {
        &self.config
    }

    /// Chooses among `available` in state `s` (ties broken at random).
    pub fn choose(&self, s: usize, available: &[usize], rng: &mut impl rand::Rng) -> usize {
        let random = |rng: &mut dyn rand::Rng| available[rng.random_range(0..available.len())];
        match self.config.policy {
            Policy::Random => random(rng),
            Policy::EpsilonGreedy { .. } | Policy::DecayingEpsilonGreedy { .. } => {
                if rng.random::<f64>() < self.epsilon(s) {
                    return random(rng);
                }
                let best = available
                    .iter()
                    .map(|&a| self.q[s][a])
                    .fold(f64::MIN, f64::max);
                let ties: Vec<usize> = available
                    .iter()
                    .copied()
                    .filter(|&a| self.q[s][a] == best)
                    .collect();
                ties[rng.random_range(0..ties.len())]
            }
            Policy::Boltzmann { temperature } => {
                let max = available
                    .iter()
                    .map(|&a| self.q[s][a])
                    .fold(f64::MIN, f64::max);
                let w: Vec<f64> = available
                    .iter()
                    .map(|&a| ((self.q[s][a] - max) / temperature).exp())
                    .collect();
                let total: f64 = w.iter().sum();
                let mut u = rng.random::<f64>() * total;
                for (i, wi) in w.iter().enumerate() {
                    if u < *wi {
                        return available[i];
                    }
                    u -= wi;
                }
                *available.last().expect("at least one action")
            }
        }
    }

    /// Learns from (s, a, r, next): `next` is None at the end of an episode, else the next
    /// state, its available actions and (for SARSA) the action that will be taken there.
    pub fn update(&mut self, s: usize, a: usize, r: f64, next: Option<(usize, &[usize], usize)>) {
        let future = match next {
            None => 0.0,
            Some((s2, avail, a2)) => match self.config.algorithm {
                Algorithm::QLearning => avail
                    .iter()
                    .map(|&b| self.q[s2][b])
                    .fold(f64::MIN, f64::max)
                    .max(f64::MIN),
                Algorithm::Sarsa => self.q[s2][a2],
            },
        };
        let future = if future == f64::MIN { 0.0 } else { future };
        let target = r + self.config.discount * future;
        let q = &mut self.q[s][a];
        *q += self.config.learning_rate * (target - *q);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(algorithm: Algorithm) -> DecisionConfig {
        DecisionConfig {
            algorithm,
            learning_rate: 0.3,
            discount: 0.9,
            policy: Policy::EpsilonGreedy { epsilon: 0.1 },
        }
    }

    #[test]
    fn q_learning_and_sarsa_updates_by_hand() {
        let mut a = Agent::new(3, 2, cfg(Algorithm::QLearning));
        a.q[1] = vec![1.0, 3.0];
        // Q(0,0) = 0 + 0.3 (2 + 0.9 * max(1, 3) - 0) = 0.3 * 4.7 = 1.41
        a.update(0, 0, 2.0, Some((1, &[0, 1], 0)));
        assert!((a.q(0, 0) - 1.41).abs() < 1e-12);
        let mut b = Agent::new(3, 2, cfg(Algorithm::Sarsa));
        b.q[1] = vec![1.0, 3.0];
        // SARSA takes the chosen next action 0: 0.3 (2 + 0.9 * 1) = 0.87
        b.update(0, 0, 2.0, Some((1, &[0, 1], 0)));
        assert!((b.q(0, 0) - 0.87).abs() < 1e-12);
        // Terminal: Q += 0.3 (-4 - Q).
        b.update(2, 1, -4.0, None);
        assert!((b.q(2, 1) + 1.2).abs() < 1e-12);
    }

    /// The Q-value of one terminal decision judged `judgements` times in order (true: rewarded
    /// with `reward`, false: punished with `punishment`), from 0, at Soar-RL's learning rate.
    fn judged(judgements: &[bool], reward: f64, punishment: f64) -> f64 {
        let mut a = Agent::new(1, 1, cfg(Algorithm::QLearning));
        for &good in judgements {
            a.update(0, 0, if good { reward } else { punishment }, None);
        }
        a.q(0, 0)
    }

    #[test]
    fn table_2_2s_release_values_are_a_learning_rate_of_0_3_on_judgements_worth_7_6() {
        // CRR's Table 2.2 gives four release rows whose values follow exactly from Q-learning at
        // 0.3 with each judgement a terminal target of +7.6 or -7.6 (to the table's 4 decimals):
        let paper = |judgements: &[bool]| judged(judgements, 7.6, -7.6);
        // think-release-loc-2-B (and -1-A), rewarded 7 times: 7.6 (1 - 0.7^7) = 6.9741.
        assert!((paper(&[true; 7]) - 6.9741).abs() < 5e-5);
        // think-release-loc-2-A, punished once: -2.2800.
        assert!((paper(&[false]) + 2.28).abs() < 5e-5);
        // release-loc-2, twice: punished, then rewarded: 0.6840.
        assert!((paper(&[false, true]) - 0.684).abs() < 5e-5);
        // release-loc-1, three times: rewarded twice, then punished: 0.4332.
        assert!((paper(&[true, true, false]) - 0.4332).abs() < 5e-5);
        // The rewards its Fig. 2.4 states, +2 and -4, which robotd's MDP file carries, give
        // other values for the same judgements: no one scale maps them onto the table, since
        // the table's punishment weighs as much as its reward.
        let stated = |judgements: &[bool]| judged(judgements, 2.0, -4.0);
        assert!((stated(&[true; 7]) - 1.8353).abs() < 5e-5);
        assert!((stated(&[false]) + 1.2).abs() < 5e-5);
        assert!((stated(&[false, true]) + 0.24).abs() < 5e-5);
        assert!((stated(&[true, true, false]) + 0.486).abs() < 5e-5);
    }

    #[test]
    fn decaying_epsilon_halves_after_decay_decisions_in_that_state_only() {
        let policy = Policy::DecayingEpsilonGreedy {
            epsilon: 0.1,
            decay: 4.0,
        };
        let mut a = Agent::new(
            2,
            2,
            DecisionConfig {
                policy,
                ..cfg(Algorithm::QLearning)
            },
        );
        assert_eq!(a.epsilon(0), 0.1);
        for _ in 0..4 {
            a.decided(0);
        }
        assert!((a.epsilon(0) - 0.05).abs() < 1e-15);
        assert_eq!(a.epsilon(1), 0.1, "state 1 was never decided in");
        // Measured over draws: with Q(0, 1) best, state 0 explores (takes action 0) at half the
        // rate of the fresh state 1, epsilon / 2 of the time.
        a.q[0][1] = 1.0;
        a.q[1][1] = 1.0;
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(7);
        let n = 200_000;
        let rate = |a: &Agent, s: usize, rng: &mut rand_chacha::ChaCha8Rng| {
            (0..n).filter(|_| a.choose(s, &[0, 1], rng) == 0).count() as f64 / n as f64
        };
        assert!((rate(&a, 0, &mut rng) - 0.025).abs() < 0.002);
        assert!((rate(&a, 1, &mut rng) - 0.05).abs() < 0.002);
        let bad = DecisionConfig {
            policy: Policy::DecayingEpsilonGreedy {
                epsilon: 0.1,
                decay: 0.0,
            },
            ..cfg(Algorithm::QLearning)
        };
        assert!(bad.validate().unwrap_err().contains("decay = 0"));
    }
}
