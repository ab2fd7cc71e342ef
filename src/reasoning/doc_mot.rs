//! Behaviour selection by the degree of consideration-based mixture of techniques (DoC-MoT, iOA
//! section 2.3.1): every primitive behaviour b_i is evaluated by the Choquet integral, eq. (4),
//! of its partial evaluations h_ij over the situational information s_j, weighted by the link
//! strengths l_ij, against the lambda fuzzy measure of the degrees of consideration; the largest
//! evaluation wins.

use serde::{Deserialize, Serialize};

use super::fuzzy::{FuzzyError, LambdaMeasure, integrate};
use super::learning::LinkMatrix;

pub use super::behaviour::{Behaviour, SITUATION_INFO, SITUATIONS, Situation};

/// A piecewise-linear membership function over one situational input: (x, h) points with x
/// increasing; constant beyond the ends.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(transparent)]
pub struct Membership(pub Vec<[f64; 2]>);

impl Membership {
    /// h(x).
    pub fn eval(&self, x: f64) -> f64 {
        let p = &self.0;
        if p.is_empty() {
            return 0.0;
        }
        if x <= p[0][0] {
            return p[0][1];
        }
        for w in p.windows(2) {
            let ([x0, y0], [x1, y1]) = (w[0], w[1]);
            if x <= x1 {
                return if x1 > x0 {
                    y0 + (y1 - y0) * (x - x0) / (x1 - x0)
                } else {
                    y1
                };
            }
        }
        p[p.len() - 1][1]
    }

    fn validate(&self) -> Result<(), String> {
        let mut last = f64::NEG_INFINITY;
        for &[x, y] in &self.0 {
            if !(x.is_finite() && y.is_finite() && (0.0..=1.0).contains(&y) && x >= last) {
                return Err(format!(
                    "membership points need increasing finite x and h in [0, 1]: got ({x}, {y})"
                ));
            }
            last = x;
        }
        Ok(())
    }
}

/// One behaviour's partial evaluation functions, h_i1..h_i4 (an input not listed gives 0).
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartialEvaluations {
    #[serde(default)]
    pub s1: Membership,
    #[serde(default)]
    pub s2: Membership,
    #[serde(default)]
    pub s3: Membership,
    #[serde(default)]
    pub s4: Membership,
}

impl Default for Membership {
    fn default() -> Self {
        Membership(vec![[0.0, 0.0]])
    }
}

impl PartialEvaluations {
    fn get(&self, j: usize) -> &Membership {
        [&self.s1, &self.s2, &self.s3, &self.s4][j]
    }
}

/// `[reasoning]` in the config: degrees of consideration and partial evaluation functions.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DocMotConfig {
    /// Degrees of consideration g(s1)..g(s4).
    pub densities: [f64; SITUATIONS],
    /// Learning rate eta of eq. (5).
    pub eta: f64,
    /// Partial evaluation functions, per behaviour.
    pub behaviours: std::collections::BTreeMap<Behaviour, PartialEvaluations>,
    /// The procedures memory can recall, with the behaviours that serve each.
    pub procedures: Vec<super::sequencing::Procedure>,
}

impl DocMotConfig {
    /// Checks densities, eta and every membership; every behaviour must be present.
    pub fn validate(&self) -> Result<(), String> {
        LambdaMeasure::new(&self.densities).map_err(|e| format!("densities: {e}"))?;
        if !(self.eta.is_finite() && (0.0..=1.0).contains(&self.eta)) {
            return Err(format!("eta = {}: allowed 0 to 1", self.eta));
        }
        for (i, p) in self.procedures.iter().enumerate() {
            if p.candidates.is_empty() {
                return Err(format!(
                    "procedures[{i}] ({}): the behaviour set is empty",
                    p.action
                ));
            }
            if !p.candidates.contains(&p.completes_with) {
                return Err(format!(
                    "procedures[{i}] ({}): completes_with {} is not among its candidates",
                    p.action,
                    p.completes_with.name()
                ));
            }
        }
        for b in Behaviour::ALL {
            let h = self
                .behaviours
                .get(&b)
                .ok_or_else(|| format!("behaviours.{} is missing", b.name()))?;
            for j in 0..SITUATIONS {
                h.get(j)
                    .validate()
                    .map_err(|e| format!("behaviours.{}.s{}: {e}", b.name(), j + 1))?;
            }
        }
        Ok(())
    }
}

/// An input moved into its Table 1 range.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Clamped {
    /// "s1".."s4".
    pub input: &'static str,
    /// What was given.
    pub given: f64,
    /// What was used.
    pub used: f64,
}

/// Every behaviour's evaluation in one situation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// The situation used (after clamping).
    pub situation: Situation,
    /// Inputs that were outside their range.
    pub clamped: Vec<Clamped>,
    /// (behaviour, partial evaluations h_i1..h_i4, E(b_i)) for each candidate.
    pub scores: Vec<(Behaviour, [f64; SITUATIONS], f64)>,
    /// The winner (largest E; ties go to the lower b index).
    pub winner: Behaviour,
}

/// Why a selection could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SelectError {
    /// No candidate behaviours.
    #[error("the behaviour set is empty")]
    NoCandidates,
    /// A situational input is NaN.
    #[error("situational input s{index} is not a number")]
    NotANumber { index: usize },
    /// The fuzzy measure could not be built or integrated.
    #[error(transparent)]
    Fuzzy(#[from] FuzzyError),
}

impl DocMotConfig {
    /// The procedure for a memory action ("grasp", "pour", ...; "put down" is `put-down`).
    pub fn procedure(&self, action: &str) -> Option<&super::sequencing::Procedure> {
        super::sequencing::find_procedure(&self.procedures, action)
    }
}

/// The behaviour selection module.
#[derive(Debug, Clone)]
pub struct BehaviourSelector {
    measure: LambdaMeasure,
    h: Vec<PartialEvaluations>,
    links: LinkMatrix,
    eta: f64,
}

impl BehaviourSelector {
    /// A selector from validated config and link strengths.
    pub fn new(config: &DocMotConfig, links: LinkMatrix) -> Result<Self, SelectError> {
        let measure = LambdaMeasure::new(&config.densities)?;
        let h = Behaviour::ALL
            .iter()
            .map(|b| config.behaviours.get(b).cloned().unwrap_or_default())
            .collect();
        Ok(Self {
            measure,
            h,
            links,
            eta: config.eta,
        })
    }

    /// The link strengths.
    pub fn links(&self) -> &LinkMatrix {
        &self.links
    }

    /// The lambda measure of the degrees of consideration.
    pub fn measure(&self) -> &LambdaMeasure {
        &self.measure
    }

    /// The partial evaluations h_i1..h_i4 of `b` in `s` (already clamped).
    pub fn partial(&self, b: Behaviour, s: &Situation) -> [f64; SITUATIONS] {
        let h = &self.h[b.index()];
        std::array::from_fn(|j| h.get(j).eval(s[j]))
    }

    /// Clamps `s` into Table 1's ranges, reporting what moved.
    pub fn clamp(s: &Situation) -> Result<(Situation, Vec<Clamped>), SelectError> {
        let mut out = *s;
        let mut clamped = Vec::new();
        for (j, v) in out.iter_mut().enumerate() {
            if v.is_nan() {
                return Err(SelectError::NotANumber { index: j + 1 });
            }
            let (name, _, _, lo, hi) = SITUATION_INFO[j];
            let c = v.clamp(lo, hi);
            if c != *v {
                clamped.push(Clamped {
                    input: name,
                    given: *v,
                    used: c,
                });
                *v = c;
            }
        }
        Ok((out, clamped))
    }

    /// Evaluates `candidates` in situation `s` by eq. (4) and picks the largest.
    pub fn evaluate(
        &self,
        s: &Situation,
        candidates: &[Behaviour],
    ) -> Result<Evaluation, SelectError> {
        if candidates.is_empty() {
            return Err(SelectError::NoCandidates);
        }
        let (situation, clamped) = Self::clamp(s)?;
        let mut scores = Vec::with_capacity(candidates.len());
        let mut best: Option<(Behaviour, f64)> = None;
        for &b in candidates {
            let h = self.partial(b, &situation);
            let l = self.links.row(b);
            // eq. (4): the Choquet integral of l_ij * h_ij over the DoC measure.
            let weighted: [f64; SITUATIONS] = std::array::from_fn(|j| l[j] * h[j]);
            let e = integrate(&self.measure, &weighted)?.choquet;
            let better = match best {
                None => true,
                Some((bb, be)) => e > be || (e == be && b.index() < bb.index()),
            };
            if better {
                best = Some((b, e));
            }
            scores.push((b, h, e));
        }
        Ok(Evaluation {
            situation,
            clamped,
            scores,
            winner: best.expect("at least one candidate").0,
        })
    }

    /// The winner among `candidates` in `s`.
    pub fn select(
        &self,
        s: &Situation,
        candidates: &[Behaviour],
    ) -> Result<Behaviour, SelectError> {
        Ok(self.evaluate(s, candidates)?.winner)
    }

    /// Learns from a recommended behaviour in situation `s`, eq. (5).
    pub fn recommend(&mut self, s: &Situation, recommended: Behaviour) -> Result<(), SelectError> {
        let (situation, _) = Self::clamp(s)?;
        let h = self.partial(recommended, &situation);
        self.links.learn(recommended, &h, self.eta);
        Ok(())
    }
}
