//! Joint-limit avoidance by activation thresholds (CRR eqs. (2.13)-(2.15), Marchand and
//! Chaumette): the secondary task acts only on joints near a limit.

use nalgebra::DVector;

/// eq. (2.15): the secondary-task vector e_s for joint positions `q` with limits `(lo, hi)`,
/// activation margin `rho` in (0, 1/2) (eqs. (2.13)-(2.14)) and amplitude `beta`.
pub fn secondary_task(q: &[f64], limits: &[(f64, f64)], rho: f64, beta: f64) -> DVector<f64> {
    DVector::from_iterator(
        q.len(),
        q.iter().zip(limits).map(|(&qi, &(lo, hi))| {
            let range = hi - lo;
            let q_min = lo + rho * range; // (2.13)
            let q_max = hi - rho * range; // (2.14)
            if qi > q_max {
                beta * (qi - q_max) / range
            } else if qi < q_min {
                beta * (qi - q_min) / range
            } else {
                0.0
            }
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn active_only_near_the_limits() {
        let lim = [(-1.0, 1.0); 3];
        // rho 0.25: thresholds at -0.5 and 0.5; beta 2.
        let e = secondary_task(&[0.0, 0.75, -0.9], &lim, 0.25, 2.0);
        assert_eq!(e[0], 0.0);
        assert!((e[1] - 2.0 * 0.25 / 2.0).abs() < 1e-12);
        assert!((e[2] - 2.0 * (-0.4) / 2.0).abs() < 1e-12);
    }
}
