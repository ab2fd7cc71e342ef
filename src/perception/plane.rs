//! The table plane: RANSAC (Fischler and Bolles 1981) over the depth cloud, refined by least
//! squares on its inliers. Each hypothesis is scored on a fixed random subset of the cloud, as
//! many hypotheses as the best one's inlier ratio calls for at the confidence asked (at most
//! `iterations`), and a hypothesis stops being scored once it can no longer beat the best.

use nalgebra::{Matrix3, Point3, Vector3};
use rand::{RngExt, SeedableRng};

/// A plane n . p + d = 0 with unit normal n pointing towards the camera (d > 0).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Plane {
    /// Unit normal, optical frame.
    pub normal: [f64; 3],
    /// Offset (m): the camera's distance from the plane.
    pub d: f64,
}

impl Plane {
    /// The floor the robot stands on (world z = 0) in the optical frame of a camera at `camera`
    /// (world from optical): n . p + d = 0 with n = R^T z and d the camera's height.
    pub fn floor_seen_from(camera: &nalgebra::Isometry3<f64>) -> Self {
        let up = camera.rotation.inverse() * Vector3::z();
        Self {
            normal: [up.x, up.y, up.z],
            d: camera.translation.z,
        }
    }

    /// Signed distance of `p` from the plane, positive on the camera's side.
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        self.normal[0] * p.x + self.normal[1] * p.y + self.normal[2] * p.z + self.d
    }

    /// The normal as a vector.
    pub fn n(&self) -> Vector3<f64> {
        Vector3::from(self.normal)
    }
}

/// RANSAC settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneSettings {
    /// Hypotheses drawn at most.
    pub iterations: usize,
    /// Probability that at least one hypothesis drawn is all inliers: drawing stops once
    /// the best inlier fraction w found so far makes log(1 - p) / log(1 - w^3) hypotheses
    /// enough (the adaptive stopping of Hartley and Zisserman, "Multiple View Geometry", 2nd
    /// ed., algorithm 4.5). 1 draws all `iterations`.
    pub confidence: f64,
    /// Inlier distance (m).
    pub threshold_m: f64,
    /// Points each hypothesis is scored on (a random subset).
    pub score_points: usize,
    /// Seed of the draws.
    pub seed: u64,
}

impl Default for PlaneSettings {
    fn default() -> Self {
        Self {
            iterations: 200,
            confidence: 0.999,
            threshold_m: 0.01,
            score_points: 2000,
            seed: 0,
        }
    }
}

/// The plane through `pts` by least squares (the eigenvector of the smallest eigenvalue of
/// their covariance), oriented towards the origin.
pub fn least_squares_plane(pts: &[Point3<f64>]) -> Option<Plane> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as f64;
    let c = pts.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let mut cov = Matrix3::zeros();
    for p in pts {
        let d = p.coords - c;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let i = eig.eigenvalues.imin();
    let mut normal: Vector3<f64> = eig.eigenvectors.column(i).into_owned();
    let mut d = -normal.dot(&c);
    if d < 0.0 {
        normal = -normal;
        d = -d;
    }
    Some(Plane {
        normal: [normal.x, normal.y, normal.z],
        d,
    })
}

/// Hypotheses of three points that make one all-inlier draw `confidence` likely when a
/// fraction `w` of the points are inliers: log(1 - p) / log(1 - w^3) (H&Z eq. 4.18).
fn hypotheses_needed(w: f64, confidence: f64) -> usize {
    let all_in = w.clamp(0.0, 1.0).powi(3);
    if confidence >= 1.0 || all_in <= 0.0 {
        return usize::MAX;
    }
    if all_in >= 1.0 {
        return 1;
    }
    let n = (1.0 - confidence).ln() / (1.0 - all_in).ln();
    if n.is_finite() {
        n.ceil().max(1.0) as usize
    } else {
        usize::MAX
    }
}

/// The dominant plane of `pts` and its inliers (indices), or `None` if no hypothesis has at
/// least 3 inliers.
pub fn fit_plane(pts: &[Point3<f64>], s: &PlaneSettings) -> Option<(Plane, Vec<usize>)> {
    if pts.len() < 3 {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s.seed);
    let m = s.score_points.min(pts.len());
    let subset: Vec<usize> = (0..m).map(|_| rng.random_range(0..pts.len())).collect();
    let mut best: Option<(usize, Vector3<f64>, f64)> = None;
    let mut needed = s.iterations;
    let mut drawn = 0;
    while drawn < needed {
        drawn += 1;
        let (a, b, c) = (
            pts[rng.random_range(0..pts.len())],
            pts[rng.random_range(0..pts.len())],
            pts[rng.random_range(0..pts.len())],
        );
        let n = (b - a).cross(&(c - a));
        let len = n.norm();
        if len < 1e-9 {
            continue;
        }
        let n = n / len;
        let d = -n.dot(&a.coords);
        // Scored in blocks, and dropped once it can no longer beat the best so far (kept only
        // when strictly better): the result is the one scoring every point gives.
        let mut score = 0;
        let mut unscored = m;
        for block in subset.chunks(64) {
            score += block
                .iter()
                .filter(|&&i| (n.dot(&pts[i].coords) + d).abs() < s.threshold_m)
                .count();
            unscored -= block.len();
            if best.as_ref().is_some_and(|b| score + unscored <= b.0) {
                break;
            }
        }
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, n, d));
            needed = needed.min(hypotheses_needed(score as f64 / m as f64, s.confidence));
        }
    }
    let (_, n, d) = best?;
    let inliers: Vec<usize> = (0..pts.len())
        .filter(|&i| (n.dot(&pts[i].coords) + d).abs() < s.threshold_m)
        .collect();
    if inliers.len() < 3 {
        return None;
    }
    let inlier_pts: Vec<Point3<f64>> = inliers.iter().map(|&i| pts[i]).collect();
    let plane = least_squares_plane(&inlier_pts)?;
    // Inliers of the refined plane.
    let inliers = (0..pts.len())
        .filter(|&i| plane.distance(&pts[i]).abs() < s.threshold_m)
        .collect();
    Some((plane, inliers))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn adaptive_stopping_draws_as_many_hypotheses_as_the_inlier_fraction_needs() {
        // log(0.01) / log(1 - 0.5^3) = 34.5.
        assert_eq!(hypotheses_needed(0.5, 0.99), 35);
        assert_eq!(hypotheses_needed(1.0, 0.99), 1);
        assert_eq!(hypotheses_needed(0.0, 0.99), usize::MAX);
        assert_eq!(hypotheses_needed(0.5, 1.0), usize::MAX);
        // Fewer inliers need more draws.
        assert!(hypotheses_needed(0.2, 0.999) > hypotheses_needed(0.4, 0.999));
    }

    #[test]
    fn a_plane_with_half_the_points_as_outliers_is_found_with_or_without_stopping_early() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut pts = Vec::new();
        for _ in 0..3000 {
            // z = 0.7 + 0.1 x, and as many points scattered in a 1 m cube.
            let (x, y) = (rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5));
            pts.push(Point3::new(
                x,
                y,
                0.7 + 0.1 * x + rng.random_range(-0.002..0.002),
            ));
            pts.push(Point3::new(
                rng.random_range(-0.5..0.5),
                rng.random_range(-0.5..0.5),
                rng.random_range(0.2..1.2),
            ));
        }
        for confidence in [0.999, 1.0] {
            let s = PlaneSettings {
                confidence,
                ..Default::default()
            };
            let (plane, inliers) = fit_plane(&pts, &s).expect("a plane");
            let n = Vector3::new(-0.1, 0.0, 1.0).normalize();
            assert!(
                plane.n().angle(&n).min(plane.n().angle(&-n)) < 0.02,
                "{:?}",
                plane.n()
            );
            assert!(inliers.len() >= 3000, "{} inliers", inliers.len());
        }
    }
}
