//! A free-flying camera servoed on a planar target: the tool to tune gains (`robotd servo
//! simulate`). The target's points are fixed in its frame; each iteration projects them at the
//! current camera pose, computes eq. (2.4), and moves the camera by the commanded velocity held
//! as a constant twist for `dt` (the exponential map of se(3)).

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3, Vector6};

use super::control::{InteractionScheme, ServoError, camera_velocity};
use super::features::project_points;

/// The displacement of a constant twist (v, w) held for `dt`: the pose of the new camera frame
/// in the old one.
pub fn twist_exp(v: &Vector6<f64>, dt: f64) -> Isometry3<f64> {
    let u = Vector3::new(v[0], v[1], v[2]) * dt;
    let w = Vector3::new(v[3], v[4], v[5]) * dt;
    let theta = w.norm();
    let wx = w.cross_matrix();
    let vmat = if theta < 1e-9 {
        Matrix3::identity() + wx * 0.5
    } else {
        Matrix3::identity()
            + wx * ((1.0 - theta.cos()) / (theta * theta))
            + wx * wx * ((theta - theta.sin()) / (theta * theta * theta))
    };
    Isometry3::from_parts(
        Translation3::from(vmat * u),
        UnitQuaternion::from_scaled_axis(w),
    )
}

/// A square of side `side` centred on the target's origin, in its z = 0 plane.
pub fn square(side: f64) -> Vec<Point3<f64>> {
    let h = side / 2.0;
    vec![
        Point3::new(-h, -h, 0.0),
        Point3::new(h, -h, 0.0),
        Point3::new(h, h, 0.0),
        Point3::new(-h, h, 0.0),
    ]
}

/// One logged iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct Iteration {
    /// Iteration number.
    pub iter: usize,
    /// Squared norm of the feature error.
    pub err_sq: f64,
    /// Commanded camera velocity.
    pub velocity: Vector6<f64>,
}

/// Like [`simulate`], but a feature lost mid-way (a point at or behind the camera) stops the run
/// safely: the log so far comes back with the reason. Only an unusable start or goal is an error.
pub fn simulate_logged(
    start: Isometry3<f64>,
    goal: Isometry3<f64>,
    points: &[Point3<f64>],
    lambda: f64,
    scheme: InteractionScheme,
    dt: f64,
    iterations: usize,
) -> Result<(Vec<Iteration>, Option<ServoError>), ServoError> {
    let desired = project_points(&goal, points)?;
    project_points(&start, points)?;
    let mut c_m_o = start;
    let mut out = Vec::with_capacity(iterations);
    for iter in 0..iterations {
        let step = project_points(&c_m_o, points)
            .and_then(|current| camera_velocity(&current, &desired, scheme, lambda));
        let step = match step {
            Ok(s) => s,
            Err(e) => return Ok((out, Some(e))),
        };
        out.push(Iteration {
            iter,
            err_sq: step.error.norm_squared(),
            velocity: step.velocity,
        });
        c_m_o = twist_exp(&step.velocity, dt).inverse() * c_m_o;
    }
    Ok((out, None))
}

/// Servos from `start` to `goal` (target poses in the camera frame) for `iterations` steps.
pub fn simulate(
    start: Isometry3<f64>,
    goal: Isometry3<f64>,
    points: &[Point3<f64>],
    lambda: f64,
    scheme: InteractionScheme,
    dt: f64,
    iterations: usize,
) -> Result<Vec<Iteration>, ServoError> {
    let desired = project_points(&goal, points)?;
    let mut c_m_o = start;
    let mut out = Vec::with_capacity(iterations);
    for iter in 0..iterations {
        let current = project_points(&c_m_o, points)?;
        let step = camera_velocity(&current, &desired, scheme, lambda)?;
        out.push(Iteration {
            iter,
            err_sq: step.error.norm_squared(),
            velocity: step.velocity,
        });
        // The camera moves by exp(v dt): the target seen from the new camera frame.
        c_m_o = twist_exp(&step.velocity, dt).inverse() * c_m_o;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_four_point_case_decreases_its_error_monotonically() {
        // Square of side 0.2 m; start 0.15 -0.1 1 with rotation (10, -10, 50) degrees as a
        // rotation vector; goal 0 0 0.75; lambda 0.5; dt 0.04.
        let r = Vector3::new(10.0f64, -10.0, 50.0).map(f64::to_radians);
        let start = Isometry3::new(Vector3::new(0.15, -0.1, 1.0), r);
        let goal = Isometry3::translation(0.0, 0.0, 0.75);
        let log = simulate(
            start,
            goal,
            &square(0.2),
            0.5,
            InteractionScheme::Current,
            0.04,
            400,
        )
        .unwrap();
        for w in log.windows(2) {
            assert!(
                w[1].err_sq < w[0].err_sq,
                "error rose at iteration {}",
                w[1].iter
            );
        }
        assert!(log.last().unwrap().err_sq < 1e-6 * log[0].err_sq);
    }

    #[test]
    fn with_an_exact_square_model_the_error_decays_exponentially() {
        // Three points make L_e square (6 x 6) and invertible: de/dt = -lambda e exactly.
        let pts = vec![
            Point3::new(-0.1, -0.1, 0.0),
            Point3::new(0.12, -0.08, 0.0),
            Point3::new(0.0, 0.11, 0.0),
        ];
        let start = Isometry3::new(
            Vector3::new(0.05, -0.03, 1.1),
            Vector3::new(0.05, -0.04, 0.1),
        );
        let goal = Isometry3::translation(0.0, 0.0, 1.0);
        let (lambda, dt) = (1.0, 0.001);
        let log = simulate(
            start,
            goal,
            &pts,
            lambda,
            InteractionScheme::Current,
            dt,
            500,
        )
        .unwrap();
        let want = (-lambda * dt).exp();
        for w in log.windows(2) {
            let ratio = (w[1].err_sq / w[0].err_sq).sqrt();
            assert!(
                (ratio - want).abs() < 2e-4,
                "ratio {ratio} at {}",
                w[1].iter
            );
        }
    }

    #[test]
    fn converges_from_50_seeded_starts_with_every_scheme() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(50);
        let goal = Isometry3::translation(0.0, 0.0, 0.75);
        for i in 0..50 {
            let t = Vector3::new(
                rng.random_range(-0.15..0.15),
                rng.random_range(-0.15..0.15),
                rng.random_range(0.8..1.3),
            );
            let r = Vector3::new(
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.8..0.8),
            );
            for scheme in [
                InteractionScheme::Current,
                InteractionScheme::Desired,
                InteractionScheme::Mean,
            ] {
                let log = simulate(
                    Isometry3::new(t, r),
                    goal,
                    &square(0.2),
                    0.5,
                    scheme,
                    0.04,
                    600,
                )
                .unwrap();
                let (first, last) = (log[0].err_sq, log.last().unwrap().err_sq);
                assert!(
                    last < 1e-4 * first,
                    "start {i} {scheme:?}: {first} -> {last}"
                );
            }
        }
    }

    #[test]
    fn the_exponential_map_of_a_pure_rotation_keeps_the_origin() {
        let d = twist_exp(&Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0), 0.5);
        assert!(d.translation.vector.norm() < 1e-12);
        assert!((d.rotation.angle() - 0.5).abs() < 1e-12);
        // A pure translation moves by v dt.
        let d = twist_exp(&Vector6::new(1.0, 2.0, 3.0, 0.0, 0.0, 0.0), 0.1);
        assert!((d.translation.vector - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-12);
    }
}
