//! Fusion ART (Tan 2007), exactly as iOA eqs. (1)-(3): K input channels, each complement-coded
//! when asked; the choice function T_j = sum_k gamma_k |x^k ^ w^k_j| / (alpha_k + |w^k_j|), eq. (1);
//! the match M_k = |x^k ^ w^k_J| / |x^k| against the vigilance rho_k, eq. (2); and learning
//! w^k_J <- (1 - beta_k) w^k_J + beta_k min(x^k, w^k_J), eq. (3).
//!
//! Choices the paper leaves open, made here:
//! * Norm. [`Norm::Paper`] is the paper's: |p ^ q| = sqrt(sum_i min(p_i, q_i)^2), and |w| is the
//!   Euclidean norm of w (the same norm without the min). [`Norm::L1`] is standard fuzzy ART:
//!   |p ^ q| = sum_i min(p_i, q_i), |w| = sum_i w_i.
//! * Vigilance is non-strict: a channel resonates when M_k >= rho_k. A channel whose input has
//!   norm 0 (an all-zero cue without complement coding) matches trivially.
//! * Search: nodes by decreasing T_j, ties to the lowest index; a node failing vigilance in any
//!   channel is reset and the next tried; when none resonates a new node is committed with
//!   w = x (fast commit). No match tracking (that belongs to supervised ARTMAP; fusion ART as
//!   the paper uses it raises no vigilance).

use serde::{Deserialize, Serialize};

/// Which norm the choice and match functions use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Norm {
    /// iOA's: the Euclidean norm of the element-wise minimum.
    Paper,
    /// Standard fuzzy ART: the L1 norm.
    L1,
}

impl Norm {
    fn and(self, p: &[f64], q: &[f64]) -> f64 {
        match self {
            Norm::Paper => p
                .iter()
                .zip(q)
                .map(|(a, b)| a.min(*b).powi(2))
                .sum::<f64>()
                .sqrt(),
            Norm::L1 => p.iter().zip(q).map(|(a, b)| a.min(*b)).sum(),
        }
    }

    fn norm(self, p: &[f64]) -> f64 {
        match self {
            Norm::Paper => p.iter().map(|a| a * a).sum::<f64>().sqrt(),
            Norm::L1 => p.iter().sum(),
        }
    }
}

/// One input channel's parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelParams {
    /// Number of input values (before complement coding).
    pub size: usize,
    /// Complement-code the input: x = [z, 1 - z].
    pub complement: bool,
    /// Choice bias alpha_k >= 0.
    pub alpha: f64,
    /// Contribution gamma_k in [0, 1].
    pub gamma: f64,
    /// Vigilance rho_k in [0, 1].
    pub rho: f64,
    /// Learning rate beta_k in [0, 1].
    pub beta: f64,
}

impl ChannelParams {
    /// Length of the activity vector (twice the size when complement-coded).
    pub fn width(&self) -> usize {
        if self.complement {
            2 * self.size
        } else {
            self.size
        }
    }
}

/// Why an ART could not be built or fed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArtError {
    /// No channels.
    #[error("a fusion ART needs at least one channel")]
    NoChannels,
    /// A parameter out of range.
    #[error("channel {channel}: {what} = {value} is out of range ({allowed})")]
    Parameter {
        channel: usize,
        what: &'static str,
        value: f64,
        allowed: &'static str,
    },
    /// gamma values that do not sum to 1.
    #[error("the contributions gamma sum to {0}, not 1")]
    GammaSum(f64),
    /// An input of the wrong size.
    #[error("channel {channel}: {got} values, expected {expected}")]
    Size {
        channel: usize,
        got: usize,
        expected: usize,
    },
    /// An input value outside [0, 1].
    #[error("channel {channel}, value {index}: {value} is outside [0, 1]")]
    Value {
        channel: usize,
        index: usize,
        value: f64,
    },
    /// Weights of a loaded node that do not fit the channels.
    #[error("node {node}: its weights do not fit the channels")]
    Weights { node: usize },
}

/// What presenting an input did.
#[derive(Debug, Clone, PartialEq)]
pub struct Resonance {
    /// The node that resonated (or was committed).
    pub node: usize,
    /// Whether it was newly committed.
    pub committed: bool,
    /// Its choice value T_j (0 for a new node).
    pub choice: f64,
    /// Its match per channel.
    pub matches: Vec<f64>,
    /// Nodes reset by vigilance before it.
    pub resets: usize,
}

/// A fusion ART network: channels and committed category nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FusionArt {
    channels: Vec<ChannelParams>,
    norm: Norm,
    /// weights[node][channel][i]
    weights: Vec<Vec<Vec<f64>>>,
    /// |w| per node and channel, kept with the weights (recomputed by [`Self::check`]).
    #[serde(skip)]
    norms: Vec<Vec<f64>>,
}

/// The widest channel a network may have (a loaded file's sizes are allocated as given).
pub const MAX_CHANNEL_SIZE: usize = 100_000;

/// Checks channel parameters: alpha >= 0, gamma, rho and beta in [0, 1], sizes at least 1 (and
/// at most [`MAX_CHANNEL_SIZE`]), gamma summing to 1 (within 1e-9).
fn check_channels(channels: &[ChannelParams]) -> Result<(), ArtError> {
    if channels.is_empty() {
        return Err(ArtError::NoChannels);
    }
    for (k, c) in channels.iter().enumerate() {
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        for (what, v, ok, allowed) in [
            (
                "alpha",
                c.alpha,
                c.alpha.is_finite() && c.alpha >= 0.0,
                ">= 0",
            ),
            ("gamma", c.gamma, unit(c.gamma), "0 to 1"),
            ("rho", c.rho, unit(c.rho), "0 to 1"),
            ("beta", c.beta, unit(c.beta), "0 to 1"),
            (
                "size",
                c.size as f64,
                (1..=MAX_CHANNEL_SIZE).contains(&c.size),
                "1 to 100000",
            ),
        ] {
            if !ok {
                return Err(ArtError::Parameter {
                    channel: k,
                    what,
                    value: v,
                    allowed,
                });
            }
        }
    }
    let sum: f64 = channels.iter().map(|c| c.gamma).sum();
    if (sum - 1.0).abs() > 1e-9 {
        return Err(ArtError::GammaSum(sum));
    }
    Ok(())
}

impl FusionArt {
    /// A network with no nodes. Gamma must sum to 1 (within 1e-9).
    pub fn new(channels: Vec<ChannelParams>, norm: Norm) -> Result<Self, ArtError> {
        check_channels(&channels)?;
        Ok(Self {
            channels,
            norm,
            weights: Vec::new(),
            norms: Vec::new(),
        })
    }

    /// The channels.
    pub fn channels(&self) -> &[ChannelParams] {
        &self.channels
    }

    /// The norm.
    pub fn norm(&self) -> Norm {
        self.norm
    }

    /// Number of committed nodes.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Whether no node is committed.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// Weights of node `j`, per channel.
    pub fn node(&self, j: usize) -> &[Vec<f64>] {
        &self.weights[j]
    }

    /// Checks a loaded network (its channels' parameters, its weights against them) and
    /// recomputes the cached norms.
    pub fn check(&mut self) -> Result<(), ArtError> {
        check_channels(&self.channels)?;
        for (node, w) in self.weights.iter().enumerate() {
            let fits = w.len() == self.channels.len()
                && w.iter().zip(&self.channels).all(|(wk, c)| {
                    wk.len() == c.width()
                        && wk.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v))
                });
            if !fits {
                return Err(ArtError::Weights { node });
            }
        }
        self.norms = self
            .weights
            .iter()
            .map(|w| w.iter().map(|wk| self.norm.norm(wk)).collect())
            .collect();
        Ok(())
    }

    /// Turns raw channel inputs into activity vectors (complement coding), checking them.
    pub fn activity(&self, input: &[Vec<f64>]) -> Result<Vec<Vec<f64>>, ArtError> {
        if input.len() != self.channels.len() {
            return Err(ArtError::Size {
                channel: input.len(),
                got: input.len(),
                expected: self.channels.len(),
            });
        }
        input
            .iter()
            .zip(&self.channels)
            .enumerate()
            .map(|(k, (z, c))| {
                if z.len() != c.size {
                    return Err(ArtError::Size {
                        channel: k,
                        got: z.len(),
                        expected: c.size,
                    });
                }
                for (i, &v) in z.iter().enumerate() {
                    if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                        return Err(ArtError::Value {
                            channel: k,
                            index: i,
                            value: v,
                        });
                    }
                }
                let mut x = z.clone();
                if c.complement {
                    x.extend(z.iter().map(|v| 1.0 - v));
                }
                Ok(x)
            })
            .collect()
    }

    /// eq. (1): T_j for activity `x`, with per-channel contributions `gamma` (the network's own
    /// unless overridden, e.g. 0 for channels a cue does not carry).
    pub fn choice(&self, x: &[Vec<f64>], j: usize, gamma: &[f64]) -> f64 {
        self.weights[j]
            .iter()
            .zip(&self.norms[j])
            .zip(x)
            .zip(&self.channels)
            .zip(gamma)
            .filter(|(_, g)| **g > 0.0)
            .map(|((((w, nw), xk), c), g)| g * self.norm.and(xk, w) / (c.alpha + nw))
            .sum()
    }

    /// eq. (2): M_k of node `j` for activity `x`, per channel.
    pub fn matches(&self, x: &[Vec<f64>], j: usize) -> Vec<f64> {
        self.weights[j]
            .iter()
            .zip(x)
            .map(|(w, xk)| {
                let nx = self.norm.norm(xk);
                if nx == 0.0 {
                    1.0
                } else {
                    self.norm.and(xk, w) / nx
                }
            })
            .collect()
    }

    /// Nodes by decreasing choice value, ties to the lowest index. The best comes from one
    /// pass (the search usually stops there); the rest are sorted only if it is reset.
    fn ranked(&self, x: &[Vec<f64>], gamma: &[f64]) -> impl Iterator<Item = (usize, f64)> {
        let t: Vec<f64> = (0..self.len()).map(|j| self.choice(x, j, gamma)).collect();
        let best = t
            .iter()
            .enumerate()
            .fold(None, |b: Option<(usize, f64)>, (j, &v)| match b {
                Some((_, bv)) if bv >= v => b,
                _ => Some((j, v)),
            });
        let mut rest: Option<Vec<(usize, f64)>> = None;
        let mut first = best;
        let mut k = 0;
        std::iter::from_fn(move || {
            if let Some(f) = first.take() {
                return Some(f);
            }
            let b = best?;
            let r = rest.get_or_insert_with(|| {
                let mut r: Vec<(usize, f64)> = t
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|&(j, _)| j != b.0)
                    .collect();
                r.sort_by(|a, c| c.1.total_cmp(&a.1).then(a.0.cmp(&c.0)));
                r
            });
            let item = r.get(k).copied();
            k += 1;
            item
        })
    }

    /// Presents `input` (raw, per channel) and learns: resonance search, eq. (3) on the winner,
    /// or a new node when none resonates.
    pub fn learn(&mut self, input: &[Vec<f64>]) -> Result<Resonance, ArtError> {
        let x = self.activity(input)?;
        let gamma: Vec<f64> = self.channels.iter().map(|c| c.gamma).collect();
        let mut resets = 0;
        let mut winner = None;
        for (j, t) in self.ranked(&x, &gamma) {
            let m = self.matches(&x, j);
            if m.iter().zip(&self.channels).all(|(mk, c)| *mk >= c.rho) {
                winner = Some((j, t, m));
                break;
            }
            resets += 1;
        }
        if let Some((j, t, m)) = winner {
            for (k, ((w, xk), c)) in self.weights[j]
                .iter_mut()
                .zip(&x)
                .zip(&self.channels)
                .enumerate()
            {
                for (wi, xi) in w.iter_mut().zip(xk) {
                    *wi = (1.0 - c.beta) * *wi + c.beta * xi.min(*wi);
                }
                self.norms[j][k] = self.norm.norm(w);
            }
            return Ok(Resonance {
                node: j,
                committed: false,
                choice: t,
                matches: m,
                resets,
            });
        }
        self.norms
            .push(x.iter().map(|xk| self.norm.norm(xk)).collect());
        self.weights.push(x);
        let node = self.weights.len() - 1;
        Ok(Resonance {
            node,
            committed: true,
            choice: 0.0,
            matches: vec![1.0; self.channels.len()],
            resets,
        })
    }

    /// Finds, without learning, the best node that resonates with `input` in the channels whose
    /// `use_channel` is true (the others neither count in the choice nor in vigilance).
    pub fn recall(
        &self,
        input: &[Vec<f64>],
        use_channel: &[bool],
    ) -> Result<Option<(usize, f64)>, ArtError> {
        let x = self.activity(input)?;
        Ok(self.recall_activity(&x, use_channel, true))
    }

    /// [`Self::recall`] on an activity vector; without `vigilance` the best choice value wins.
    pub fn recall_activity(
        &self,
        x: &[Vec<f64>],
        use_channel: &[bool],
        vigilance: bool,
    ) -> Option<(usize, f64)> {
        let gamma: Vec<f64> = self
            .channels
            .iter()
            .zip(use_channel)
            .map(|(c, &u)| if u { c.gamma } else { 0.0 })
            .collect();
        for (j, t) in self.ranked(x, &gamma) {
            if !vigilance {
                return Some((j, t));
            }
            let m = self.matches(x, j);
            let ok = m
                .iter()
                .zip(&self.channels)
                .zip(use_channel)
                .all(|((mk, c), &u)| !u || *mk >= c.rho);
            if ok {
                return Some((j, t));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(rho: f64, beta: f64, complement: bool, norm: Norm) -> FusionArt {
        FusionArt::new(
            vec![ChannelParams {
                size: 2,
                complement,
                alpha: 0.1,
                gamma: 1.0,
                rho,
                beta,
            }],
            norm,
        )
        .unwrap()
    }

    #[test]
    fn choice_and_match_by_hand_in_both_norms() {
        // One committed node w = x0 = (0.2, 0.8) (no complement coding); input x = (0.6, 0.4).
        for (norm, and, nw, nx) in [
            // min = (0.2, 0.4)
            (Norm::L1, 0.6, 1.0, 1.0),
            (
                Norm::Paper,
                (0.04f64 + 0.16).sqrt(),
                (0.04f64 + 0.64).sqrt(),
                (0.36f64 + 0.16).sqrt(),
            ),
        ] {
            let mut a = one(0.0, 1.0, false, norm);
            a.learn(&[vec![0.2, 0.8]]).unwrap();
            let x = a.activity(&[vec![0.6, 0.4]]).unwrap();
            let t = a.choice(&x, 0, &[1.0]);
            assert!((t - and / (0.1 + nw)).abs() < 1e-12, "{norm:?} T = {t}");
            let m = a.matches(&x, 0)[0];
            assert!((m - and / nx).abs() < 1e-12, "{norm:?} M = {m}");
        }
    }

    #[test]
    fn learning_follows_eq3_and_vigilance_commits() {
        let mut a = one(0.5, 0.5, true, Norm::L1);
        let r = a.learn(&[vec![0.2, 0.8]]).unwrap();
        assert!(r.committed);
        for (got, want) in a.node(0)[0].iter().zip([0.2, 0.8, 0.8, 0.2]) {
            assert!((got - want).abs() < 1e-12);
        }
        // x = (0.3, 0.7, 0.7, 0.3): min with w = (0.2, 0.7, 0.7, 0.2); M = 1.8 / 2 = 0.9 >= 0.5.
        let r = a.learn(&[vec![0.3, 0.7]]).unwrap();
        assert_eq!((r.node, r.committed), (0, false));
        assert!((r.matches[0] - 0.9).abs() < 1e-12);
        let w = &a.node(0)[0];
        for (got, want) in w.iter().zip([0.2, 0.75, 0.75, 0.2]) {
            assert!((got - want).abs() < 1e-12, "{w:?}");
        }
        // Far input fails vigilance: x = (.9, .05, .1, .95), M = (.2 + .05 + .1 + .2) / 2 = 0.275.
        let r = a.learn(&[vec![0.9, 0.05]]).unwrap();
        assert!(r.committed && r.node == 1 && r.resets == 1);
    }

    #[test]
    fn vigilance_and_learning_differ_by_norm() {
        // w = (0.2, 0.8), x = (0.6, 0.4): M = sqrt(0.2) / sqrt(0.52) = 0.620 (paper), 0.6 (L1).
        for (norm, resonates) in [(Norm::Paper, true), (Norm::L1, false)] {
            let mut a = one(0.61, 0.5, false, norm);
            a.learn(&[vec![0.2, 0.8]]).unwrap();
            let r = a.learn(&[vec![0.6, 0.4]]).unwrap();
            assert_eq!(!r.committed, resonates, "{norm:?}");
            if resonates {
                // eq. (3) with beta 0.5: 0.5 (0.2, 0.8) + 0.5 min((0.6, 0.4), (0.2, 0.8)).
                let w = &a.node(0)[0];
                assert!(
                    (w[0] - 0.2).abs() < 1e-12 && (w[1] - 0.6).abs() < 1e-12,
                    "{w:?}"
                );
            }
        }
    }

    #[test]
    fn ties_go_to_the_lowest_index() {
        let mut a = one(1.0, 0.0, false, Norm::L1);
        a.learn(&[vec![0.5, 0.5]]).unwrap();
        // A second, identical node cannot be created by learning; build one by hand.
        a.weights.push(a.weights[0].clone());
        a.check().unwrap();
        let r = a.learn(&[vec![0.5, 0.5]]).unwrap();
        assert_eq!(r.node, 0);
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let c = |gamma: f64, rho: f64| ChannelParams {
            size: 1,
            complement: true,
            alpha: 0.1,
            gamma,
            rho,
            beta: 1.0,
        };
        assert!(matches!(
            FusionArt::new(vec![c(0.5, 0.5), c(0.4, 0.5)], Norm::L1),
            Err(ArtError::GammaSum(_))
        ));
        assert!(matches!(
            FusionArt::new(vec![c(1.0, 1.5)], Norm::L1),
            Err(ArtError::Parameter { what: "rho", .. })
        ));
        let a = FusionArt::new(vec![c(1.0, 0.5)], Norm::L1).unwrap();
        assert!(matches!(
            a.activity(&[vec![1.2]]),
            Err(ArtError::Value { .. })
        ));
        assert!(matches!(
            a.activity(&[vec![0.2, 0.1]]),
            Err(ArtError::Size { .. })
        ));
    }
}
