//! Sugeno's lambda fuzzy measure and the fuzzy integrals over it (iOA section 2.3.1, eq. (4)).
//!
//! The degrees of consideration (DoC) of m criteria are singleton densities g_i in [0, 1]. The
//! lambda measure extends them to every subset: g(A u B) = g(A) + g(B) + lambda g(A) g(B) for
//! disjoint A and B, with lambda the unique root in (-1, inf) of
//! prod_i (1 + lambda g_i) = 1 + lambda that makes g(whole set) = 1 (Sugeno 1974; Tahani and
//! Keller 1990). lambda > 0 when the densities sum below 1, lambda < 0 above 1, lambda = 0 at 1.

/// Why a measure or integral could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FuzzyError {
    /// No criteria.
    #[error("at least one density is needed")]
    Empty,
    /// A density outside [0, 1] or not a number.
    #[error("density {index} = {value}: densities must be numbers in [0, 1]")]
    BadDensity { index: usize, value: f64 },
    /// All densities zero: no measure reaches 1 on the whole set.
    #[error("all densities are 0: no lambda measure gives the whole set measure 1")]
    AllZero,
    /// One positive density below 1, the rest 0: prod(1 + lambda g) = 1 + lambda has no root
    /// other than 0, so no lambda measure gives the whole set measure 1.
    #[error(
        "only density {index} is positive and it is {value} < 1: no lambda measure exists (raise it to 1 or give another criterion a positive density)"
    )]
    SinglePositive { index: usize, value: f64 },
    /// Values and densities differ in number.
    #[error("{values} values for {densities} densities")]
    Mismatch { values: usize, densities: usize },
    /// A value that is not a partial evaluation.
    #[error("value {index} = {value:?}: partial evaluations are numbers in [0, 1]")]
    BadValue { index: usize, value: f64 },
}

/// A Sugeno lambda fuzzy measure over m criteria.
#[derive(Debug, Clone, PartialEq)]
pub struct LambdaMeasure {
    densities: Vec<f64>,
    lambda: f64,
}

impl LambdaMeasure {
    /// The measure with singleton densities `g`.
    ///
    /// Cases: sum(g) = 1 gives lambda = 0 (additive); a density equal to 1 with any other
    /// positive density gives lambda = -1 (the root at the boundary: the product vanishes there);
    /// a single criterion is the whole set, so its measure is 1 and lambda is taken as 0;
    /// otherwise the root is bracketed and found by bisection to machine precision.
    pub fn new(g: &[f64]) -> Result<Self, FuzzyError> {
        if g.is_empty() {
            return Err(FuzzyError::Empty);
        }
        for (index, &value) in g.iter().enumerate() {
            if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
                return Err(FuzzyError::BadDensity { index, value });
            }
        }
        if g.iter().all(|&v| v == 0.0) {
            return Err(FuzzyError::AllZero);
        }
        let positive: Vec<usize> = (0..g.len()).filter(|&i| g[i] > 0.0).collect();
        if g.len() > 1 && positive.len() == 1 && g[positive[0]] < 1.0 {
            return Err(FuzzyError::SinglePositive {
                index: positive[0],
                value: g[positive[0]],
            });
        }
        let lambda = solve_lambda(g);
        Ok(Self {
            densities: g.to_vec(),
            lambda,
        })
    }

    /// lambda.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }

    /// The singleton densities.
    pub fn densities(&self) -> &[f64] {
        &self.densities
    }

    /// Number of criteria.
    pub fn len(&self) -> usize {
        self.densities.len()
    }

    /// Whether there are no criteria (never: construction needs one).
    pub fn is_empty(&self) -> bool {
        self.densities.is_empty()
    }

    /// g(A ∪ {i}) from g(A), for i not in A.
    fn add(&self, g_a: f64, i: usize) -> f64 {
        let gi = self.densities[i];
        (g_a + gi + self.lambda * g_a * gi).clamp(0.0, 1.0)
    }

    /// The measure of the subset whose members are `members` (indices into the densities).
    /// The whole set has measure 1.
    pub fn measure(&self, members: &[usize]) -> f64 {
        let mut seen = vec![false; self.len()];
        let mut distinct = 0;
        let mut g = 0.0;
        for &i in members {
            if i < self.len() && !seen[i] {
                seen[i] = true;
                distinct += 1;
                g = self.add(g, i);
            }
        }
        if distinct == self.len() { 1.0 } else { g }
    }
}

fn solve_lambda(g: &[f64]) -> f64 {
    let n = g.len();
    if n == 1 {
        return 0.0;
    }
    let sum: f64 = g.iter().sum();
    if (sum - 1.0).abs() <= 1e-12 {
        return 0.0;
    }
    let positive = g.iter().filter(|&&v| v > 0.0).count();
    if g.contains(&1.0) && positive >= 2 {
        return -1.0;
    }
    if positive == 1 {
        // The one positive density is 1 (the constructor refuses anything else): additive.
        return 0.0;
    }
    // f(l) = prod(1 + l g_i) - (1 + l), f(0) = 0, f'(0) = sum - 1.
    let f = |l: f64| g.iter().fold(1.0, |p, &gi| p * (1.0 + l * gi)) - (1.0 + l);
    let (mut lo, mut hi) = if sum < 1.0 {
        // Root above 0: f < 0 just above 0, f -> +inf.
        let mut hi = 1.0;
        while f(hi) <= 0.0 && hi < 1e300 {
            hi *= 2.0;
        }
        (0.0, hi)
    } else {
        // Root in (-1, 0): f > 0 just below 0, f(-1) = prod(1 - g_i) >= 0 ... the sign change
        // is strictly inside; bisect between -1 and 0.
        (-1.0, 0.0)
    };
    // Keep f(lo) and f(hi) on opposite sides, excluding the trivial root at 0.
    for _ in 0..2000 {
        let mid = 0.5 * (lo + hi);
        if mid == lo || mid == hi {
            break;
        }
        let fm = f(mid);
        let go_low = if sum < 1.0 { fm > 0.0 } else { fm < 0.0 };
        if go_low {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The result of integrating values over a measure.
#[derive(Debug, Clone, PartialEq)]
pub struct Integrals {
    /// Criteria indices by increasing value (the order of eq. (4)).
    pub order: Vec<usize>,
    /// g(S_j) for S_j = {s_(j), ..., s_(m)}, j = 1..m, in that order.
    pub nested: Vec<f64>,
    /// The Choquet integral: sum_j (f_(j) - f_(j-1)) g(S_j), f_(0) = 0.
    pub choquet: f64,
    /// The Sugeno integral: max_j min(f_(j), g(S_j)).
    pub sugeno: f64,
}

/// Integrates `values` (one per criterion) over `measure`. Values are partial evaluations in
/// [0, 1] (already weighted by link strengths in eq. (4)), so both integrals are in [0, 1] too;
/// anything else is refused (differences of huge finite values would overflow to infinity).
pub fn integrate(measure: &LambdaMeasure, values: &[f64]) -> Result<Integrals, FuzzyError> {
    let m = measure.len();
    if values.len() != m {
        return Err(FuzzyError::Mismatch {
            values: values.len(),
            densities: m,
        });
    }
    for (index, &value) in values.iter().enumerate() {
        if !(value.is_finite() && (0.0..=1.0).contains(&value)) {
            return Err(FuzzyError::BadValue { index, value });
        }
    }
    let mut order: Vec<usize> = (0..m).collect();
    // Ties keep the criteria's own order (stable), so results do not depend on sorting details.
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    // g(S_j) from the top down: S_m = {s_(m)}, S_j = S_(j+1) ∪ {s_(j)}.
    let mut nested = vec![0.0; m];
    let mut g = 0.0;
    for j in (0..m).rev() {
        g = if j == 0 {
            1.0
        } else {
            measure.add(g, order[j])
        };
        nested[j] = g;
    }
    let mut choquet = 0.0;
    let mut sugeno = 0.0f64;
    let mut prev = 0.0;
    for j in 0..m {
        let v = values[order[j]];
        choquet += (v - prev) * nested[j];
        sugeno = sugeno.max(v.min(nested[j]));
        prev = v;
    }
    Ok(Integrals {
        order,
        nested,
        choquet,
        sugeno,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn residual(g: &[f64], l: f64) -> f64 {
        g.iter().fold(1.0, |p, &gi| p * (1.0 + l * gi)) - (1.0 + l)
    }

    #[test]
    fn lambda_for_densities_below_one() {
        // Three criteria, sum 0.7: lambda solves 0.06 l^2 + 0.31 l - 0.3 = ... checked by residual
        // and against the closed form of the quadratic 0.006 l^2 + 0.11 l - 0.3 = 0.
        let g = [0.2, 0.3, 0.2];
        let m = LambdaMeasure::new(&g).unwrap();
        let l = m.lambda();
        assert!(l > 0.0);
        // prod(1 + l g) = 1 + l  <=>  0.012 l^2 + 0.16 l + 0.7 - 1 = 0 after dividing by l:
        // (1+0.2l)(1+0.3l)(1+0.2l) = 1 + 0.7 l + 0.16 l^2 + 0.012 l^3.
        let closed = (-0.16 + (0.16f64 * 0.16 + 4.0 * 0.012 * 0.3).sqrt()) / (2.0 * 0.012);
        assert!((l - closed).abs() < 1e-9, "{l} vs {closed}");
        assert!(residual(&g, l).abs() < 1e-12);
        assert!((m.measure(&[0, 1, 2]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lambda_for_densities_above_one_is_negative() {
        let g = [0.5, 0.4, 0.3, 0.6, 0.2];
        let m = LambdaMeasure::new(&g).unwrap();
        assert!(m.lambda() > -1.0 && m.lambda() < 0.0);
        assert!(residual(&g, m.lambda()).abs() < 1e-12);
        // Building the whole set by unions reaches 1.
        let mut acc = 0.0;
        for i in 0..5 {
            acc = m.add(acc, i);
        }
        assert!((acc - 1.0).abs() < 1e-9, "{acc}");
    }

    #[test]
    fn additive_and_edge_cases() {
        assert_eq!(
            LambdaMeasure::new(&[0.25, 0.25, 0.5]).unwrap().lambda(),
            0.0
        );
        assert_eq!(LambdaMeasure::new(&[1.0, 0.3]).unwrap().lambda(), -1.0);
        assert_eq!(LambdaMeasure::new(&[0.4]).unwrap().lambda(), 0.0);
        assert_eq!(LambdaMeasure::new(&[0.4]).unwrap().measure(&[0]), 1.0);
        assert!(matches!(
            LambdaMeasure::new(&[0.0, 0.6, 0.0]),
            Err(FuzzyError::SinglePositive { index: 1, .. })
        ));
        let one = LambdaMeasure::new(&[0.0, 1.0, 0.0]).unwrap();
        assert_eq!(one.lambda(), 0.0);
        assert_eq!(one.measure(&[1]), 1.0);
        assert_eq!(LambdaMeasure::new(&[]), Err(FuzzyError::Empty));
        assert_eq!(LambdaMeasure::new(&[0.0, 0.0]), Err(FuzzyError::AllZero));
        assert!(matches!(
            LambdaMeasure::new(&[0.5, 1.5]),
            Err(FuzzyError::BadDensity { index: 1, .. })
        ));
        assert!(matches!(
            LambdaMeasure::new(&[f64::NAN]),
            Err(FuzzyError::BadDensity { .. })
        ));
    }

    #[test]
    fn choquet_and_sugeno_by_hand() {
        // Additive measure: Choquet is the weighted mean, here 0.25*0.2 + 0.25*0.9 + 0.5*0.5.
        let m = LambdaMeasure::new(&[0.25, 0.25, 0.5]).unwrap();
        let r = integrate(&m, &[0.2, 0.9, 0.5]).unwrap();
        assert_eq!(r.order, vec![0, 2, 1]);
        assert!((r.choquet - (0.05 + 0.225 + 0.25)).abs() < 1e-12);
        // Sugeno: nested g = 1, 0.75, 0.25 -> max(min(.2,1), min(.5,.75), min(.9,.25)) = 0.5.
        assert!((r.sugeno - 0.5).abs() < 1e-12);
        assert!(matches!(
            integrate(&m, &[0.1]),
            Err(FuzzyError::Mismatch { .. })
        ));
    }
}
