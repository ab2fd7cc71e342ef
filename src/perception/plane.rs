//! The table plane: RANSAC (Fischler and Bolles 1981) over the depth cloud, refined by least
//! squares on its inliers.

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
    /// Hypotheses drawn.
    pub iterations: usize,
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
    for _ in 0..s.iterations {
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
        let score = subset
            .iter()
            .filter(|&&i| (n.dot(&pts[i].coords) + d).abs() < s.threshold_m)
            .count();
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, n, d));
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
