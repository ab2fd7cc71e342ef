//! The control laws: V_c = -lambda L_e^+ e, eq. (2.4), with L_e evaluated at the current
//! features, at the desired ones or as the mean of the two (the three schemes of Fig. 2.1,
//! Chaumette and Hutchinson 2006); and the joint-space law of eq. (2.5),
//! qdot = -lambda J_e^+ e + (I - J_e^+ J_e) g, with a secondary-task term g projected on the
//! primary task's null space.

use nalgebra::{DMatrix, DVector, Vector6};

use super::features::{PointFeature, interaction_matrix};

/// Where the interaction matrix is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InteractionScheme {
    /// L_e at the current features and depths.
    Current,
    /// L_e* at the desired features and depths.
    Desired,
    /// (L_e + L_e*) / 2.
    Mean,
}

pub use super::error::ServoError;

/// One control step's result.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoStep {
    /// Commanded camera velocity (vx vy vz wx wy wz), m/s and rad/s, camera frame.
    pub velocity: Vector6<f64>,
    /// The feature error e = s - s*, eq. (2.1) (2k values).
    pub error: DVector<f64>,
    /// Rank of the interaction matrix used (below min(2k, 6): rank-deficient, reported).
    pub rank: usize,
}

/// Moore-Penrose pseudo-inverse with its numerical rank. A well-conditioned matrix of full rank
/// takes the fast path, L^+ = (L^T L)^-1 L^T (or L^T (L L^T)^-1 when wide) by Cholesky, which is
/// the pseudo-inverse exactly in that case; anything else goes through the SVD (singular values
/// above 1e-10 times the largest count towards the rank).
pub fn pseudo_inverse(m: &DMatrix<f64>) -> (DMatrix<f64>, usize) {
    let (r, c) = m.shape();
    let tall = r >= c;
    let gram = if tall {
        m.transpose() * m
    } else {
        m * m.transpose()
    };
    if let Some(ch) = gram.clone().cholesky() {
        let d = ch.l_dirty().diagonal();
        let (lo, hi) = d.iter().fold((f64::MAX, 0.0f64), |(a, b), &v| {
            (a.min(v.abs()), b.max(v.abs()))
        });
        // cond(gram) = (hi / lo)^2 at most about; keep the fast path well inside 1e10.
        if lo > 0.0 && hi / lo < 1e4 {
            let inv = ch.inverse();
            let pinv = if tall {
                inv * m.transpose()
            } else {
                m.transpose() * inv
            };
            return (pinv, r.min(c));
        }
    }
    svd_pseudo_inverse(m)
}

fn svd_pseudo_inverse(m: &DMatrix<f64>) -> (DMatrix<f64>, usize) {
    let svd = m.clone().svd(true, true);
    let max = svd.singular_values.iter().cloned().fold(0.0, f64::max);
    let tol = max * 1e-10;
    let rank = svd.singular_values.iter().filter(|&&s| s > tol).count();
    let pinv = svd
        .pseudo_inverse(tol.max(f64::MIN_POSITIVE))
        .unwrap_or_else(|_| DMatrix::zeros(m.ncols(), m.nrows()));
    (pinv, rank)
}

fn check(points: &[PointFeature], offset: usize) -> Result<(), ServoError> {
    for (i, p) in points.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite() && p.z > 0.0) {
            return Err(ServoError::BadFeature {
                index: i + offset,
                z: p.z,
            });
        }
    }
    Ok(())
}

/// The interaction matrix L_e as `scheme` evaluates it (Fig. 2.1): at the current features, at
/// the desired ones, or the mean of the two.
pub fn scheme_interaction(
    scheme: InteractionScheme,
    current: &[PointFeature],
    desired: &[PointFeature],
) -> DMatrix<f64> {
    match scheme {
        InteractionScheme::Current => interaction_matrix(current),
        InteractionScheme::Desired => interaction_matrix(desired),
        InteractionScheme::Mean => {
            (interaction_matrix(current) + interaction_matrix(desired)) * 0.5
        }
    }
}

/// The feature error e = s - s* of eq. (2.12), stacked (x, y) per point.
pub fn feature_error(current: &[PointFeature], desired: &[PointFeature]) -> DVector<f64> {
    DVector::from_iterator(
        2 * current.len(),
        current
            .iter()
            .zip(desired)
            .flat_map(|(c, d)| [c.x - d.x, c.y - d.y]),
    )
}

/// eq. (2.4) for point features.
pub fn camera_velocity(
    current: &[PointFeature],
    desired: &[PointFeature],
    scheme: InteractionScheme,
    lambda: f64,
) -> Result<ServoStep, ServoError> {
    if !(lambda.is_finite() && lambda > 0.0) {
        return Err(ServoError::Gain(lambda));
    }
    if current.is_empty() || current.len() != desired.len() {
        return Err(ServoError::Count {
            current: current.len(),
            desired: desired.len(),
        });
    }
    check(current, 0)?;
    check(desired, 0)?;
    let l = scheme_interaction(scheme, current, desired);
    let error = feature_error(current, desired);
    let (pinv, rank) = pseudo_inverse(&l);
    if rank == 0 {
        return Err(ServoError::Singular);
    }
    let v = -(pinv * &error) * lambda;
    Ok(ServoStep {
        velocity: Vector6::from_iterator(v.iter().cloned()),
        error,
        rank,
    })
}

/// eq. (2.5): qdot = -lambda J_e^+ e - J_e^+ de/dt + (I - J_e^+ J_e) g, from the task Jacobian
/// `j_e` (k x n), the error `e`, the gain, an optional estimate of the error's change due to
/// the target's own motion `de_dt` (k; none for a static target) and an optional secondary-task
/// velocity `g` (n) projected on the null space of `j_e`. Returns the joint velocities and the
/// rank of `j_e`.
pub fn joint_velocity(
    j_e: &DMatrix<f64>,
    e: &DVector<f64>,
    lambda: f64,
    de_dt: Option<&DVector<f64>>,
    g: Option<&DVector<f64>>,
) -> (DVector<f64>, usize) {
    let (pinv, rank) = pseudo_inverse(j_e);
    let mut qd = -(&pinv * e) * lambda;
    if let Some(d) = de_dt {
        qd -= &pinv * d;
    }
    if let Some(g) = g {
        let n = j_e.ncols();
        let p = DMatrix::identity(n, n) - &pinv * j_e;
        qd += p * g;
    }
    (qd, rank)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(v: &[(f64, f64, f64)]) -> Vec<PointFeature> {
        v.iter()
            .map(|&(x, y, z)| PointFeature { x, y, z })
            .collect()
    }

    #[test]
    fn interaction_rows_match_eq_2_11() {
        let p = PointFeature {
            x: 0.1,
            y: -0.2,
            z: 2.0,
        };
        let r = p.interaction_rows();
        let want = [
            [-0.5, 0.0, 0.05, -0.02, -1.01, -0.2],
            [0.0, -0.5, -0.1, 1.04, 0.02, -0.1],
        ];
        for (row, w) in r.iter().zip(&want) {
            for (a, b) in row.iter().zip(w) {
                assert!((a - b).abs() < 1e-15, "{r:?}");
            }
        }
    }

    #[test]
    fn the_fast_pseudo_inverse_agrees_with_the_svd() {
        for l in [
            interaction_matrix(&pts(&[
                (0.1, 0.0, 1.0),
                (-0.1, 0.05, 1.2),
                (0.0, -0.1, 0.9),
                (0.2, 0.2, 1.1),
            ])),
            interaction_matrix(&pts(&[(0.1, 0.0, 1.0), (-0.1, 0.05, 1.2)])),
        ] {
            let (fast, rf) = pseudo_inverse(&l);
            let (slow, rs) = svd_pseudo_inverse(&l);
            assert_eq!(rf, rs);
            assert!((fast - slow).norm() < 1e-9);
        }
    }

    #[test]
    fn bad_inputs_are_reported() {
        let a = pts(&[(0.0, 0.0, 1.0)]);
        assert_eq!(
            camera_velocity(&a, &a, InteractionScheme::Current, 0.0),
            Err(ServoError::Gain(0.0))
        );
        assert!(matches!(
            camera_velocity(&a, &[], InteractionScheme::Current, 1.0),
            Err(ServoError::Count { .. })
        ));
        let behind = pts(&[(0.0, 0.0, -1.0)]);
        assert!(matches!(
            camera_velocity(&behind, &a, InteractionScheme::Current, 1.0),
            Err(ServoError::BadFeature { .. })
        ));
        // Two identical points: rank 2 of a possible 4, reported but usable.
        let twice = pts(&[(0.1, 0.1, 1.0), (0.1, 0.1, 1.0)]);
        let s = camera_velocity(
            &twice,
            &pts(&[(0.0, 0.0, 1.0), (0.0, 0.0, 1.0)]),
            InteractionScheme::Current,
            1.0,
        )
        .unwrap();
        assert_eq!(s.rank, 2);
    }

    #[test]
    fn the_null_space_term_does_not_disturb_the_task() {
        let l = interaction_matrix(&pts(&[(0.1, 0.0, 1.0), (-0.1, 0.05, 1.2)]));
        let e = DVector::from_vec(vec![0.01, -0.02, 0.03, 0.0]);
        let g = DVector::from_vec(vec![1.0, -2.0, 0.5, 0.3, 0.0, 1.0]);
        let (with, _) = joint_velocity(&l, &e, 0.5, None, Some(&g));
        let (without, rank) = joint_velocity(&l, &e, 0.5, None, None);
        assert_eq!(rank, 4);
        assert!((&l * &with - &l * &without).norm() < 1e-12);
        assert!((&with - &without).norm() > 0.1);
    }
}
