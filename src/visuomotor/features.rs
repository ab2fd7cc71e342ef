//! Point features in normalised image coordinates and their interaction matrix, eq. (2.11).

use nalgebra::{DMatrix, Isometry3, Point3};

use super::error::ServoError;

/// A point's image feature: normalised coordinates x = X/Z, y = Y/Z and its depth Z (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointFeature {
    /// x = X / Z.
    pub x: f64,
    /// y = Y / Z.
    pub y: f64,
    /// Depth Z (m), positive in front of the camera.
    pub z: f64,
}

impl PointFeature {
    /// Projects a point given in the camera frame; `None` at or behind the camera.
    pub fn project(p: &Point3<f64>) -> Option<Self> {
        (p.z > 1e-9).then(|| Self {
            x: p.x / p.z,
            y: p.y / p.z,
            z: p.z,
        })
    }

    /// The two rows of eq. (2.11) for this point.
    pub fn interaction_rows(&self) -> [[f64; 6]; 2] {
        let (x, y, z) = (self.x, self.y, self.z);
        [
            [-1.0 / z, 0.0, x / z, x * y, -(1.0 + x * x), y],
            [0.0, -1.0 / z, y / z, 1.0 + y * y, -x * y, -x],
        ]
    }
}

/// Projects points given in a frame o into the camera whose pose of o is `c_m_o` (for a world
/// frame, the inverse of the camera's pose); a point at or behind the camera is an error.
pub fn project_points(
    c_m_o: &Isometry3<f64>,
    points: &[Point3<f64>],
) -> Result<Vec<PointFeature>, ServoError> {
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let c = c_m_o * p;
            PointFeature::project(&c).ok_or(ServoError::BadFeature { index: i, z: c.z })
        })
        .collect()
}

/// The stacked interaction matrix L_e (2k x 6) of k point features.
pub fn interaction_matrix(points: &[PointFeature]) -> DMatrix<f64> {
    let mut l = DMatrix::zeros(2 * points.len(), 6);
    for (i, p) in points.iter().enumerate() {
        let rows = p.interaction_rows();
        for (r, row) in rows.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                l[(2 * i + r, c)] = *v;
            }
        }
    }
    l
}
