//! The TX-40's joint-space visual servo law (CRR section 2.5.3): eq. (2.5) with the task
//! Jacobian J_e = L_e cVn nJ(q) of eq. (2.10), the joint-limit task of eqs. (2.13)-(2.15) in
//! the null space, and the depth of a colour camera's features estimated from the blob's area.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point3, Vector3};

use super::joint_limits::secondary_task;
use super::{InteractionScheme, PointFeature, feature_error, joint_velocity, scheme_interaction};
use crate::model::RobotModel;
use crate::robot::RobotSpec;

/// The servo's settings.
#[derive(Debug, Clone)]
pub struct ServoSettings {
    /// Gain lambda.
    pub lambda: f64,
    /// Where the interaction matrix is evaluated.
    pub scheme: InteractionScheme,
    /// Joint-limit avoidance (rho, beta), or none.
    pub joint_limits: Option<(f64, f64)>,
    /// Simulated duration (s).
    pub duration_s: f64,
}

/// The 6 x 6 twist transformation cVn for the pose `c_m_n` of frame n in the camera frame.
pub fn twist_transform(c_m_n: &Isometry3<f64>) -> DMatrix<f64> {
    let r = c_m_n.rotation.to_rotation_matrix().into_inner();
    let t: Matrix3<f64> = c_m_n.translation.vector.cross_matrix();
    let mut v = DMatrix::zeros(6, 6);
    v.view_mut((0, 0), (3, 3)).copy_from(&r);
    v.view_mut((0, 3), (3, 3)).copy_from(&(t * r));
    v.view_mut((3, 3), (3, 3)).copy_from(&r);
    v
}

/// Two feature points beside `centroid` on a line of -45 degrees in the image, `half` metres
/// from it, in the plane facing the camera at `camera` (CRR section 2.5.2).
pub fn feature_points(
    camera: &Isometry3<f64>,
    centroid: &Point3<f64>,
    half: f64,
) -> [Point3<f64>; 2] {
    // Image x right, y down: a -45 degree slope goes right and up, i.e. (+x, -y).
    let dir = camera.rotation * Vector3::new(1.0, -1.0, 0.0).normalize();
    [centroid + dir * half, centroid - dir * half]
}

/// The joint-space control law of one servo iteration, eq. (2.5) with J_e = L_e cVn nJ(q)
/// (eq. (2.10)) and the joint-limit task of eqs. (2.13)-(2.15) in the null space.
pub struct JointLaw {
    model: RobotModel,
    flange: crate::model::LinkId,
    c_v_n: DMatrix<f64>,
    limits: Vec<(f64, f64)>,
    /// Whether each DOF moves the flange (the arm's joints; a gripper's jaws do not).
    moves_flange: Vec<bool>,
}

impl JointLaw {
    /// The law for `spec`'s camera on its flange (the link named "flange", else the camera's).
    pub fn new(spec: &RobotSpec) -> Self {
        let flange = spec
            .model
            .link_by_name("flange")
            .unwrap_or(spec.camera_link);
        // The camera's pose on the flange, and the twist transform from flange to camera.
        let zero = vec![0.0; spec.dof_count()];
        let f_m_c = spec.model.link_pose(&zero, flange).inverse()
            * spec.model.link_pose(&zero, spec.camera_link);
        let j = spec.model.link_jacobian(&zero, flange);
        let moves_flange = (0..j.ncols())
            .map(|c| j.column(c).iter().any(|v| v.abs() > 1e-12))
            .collect();
        Self {
            model: spec.model.clone(),
            flange,
            c_v_n: twist_transform(&f_m_c.inverse()),
            limits: spec.model.position_limits(),
            moves_flange,
        }
    }

    /// Whether DOF `d` moves the camera's flange (the law commands only those).
    pub fn moves_flange(&self, d: usize) -> bool {
        self.moves_flange.get(d).copied().unwrap_or(false)
    }

    /// The joint velocities at `q` for `current` features towards `desired`; also the error e
    /// and the camera velocity cVn nJ qd.
    pub fn step(
        &self,
        q: &[f64],
        current: &[PointFeature],
        desired: &[PointFeature],
        settings: &ServoSettings,
    ) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        self.step_tracking(q, None, current, desired, settings)
    }

    /// [`JointLaw::step`] towards a target that may move: with `tracking` (the estimator, the
    /// time in s and the measured joint velocities), eq. (2.5)'s - J_e^+ de/dt feeds the
    /// target's estimated motion forward.
    pub fn step_tracking(
        &self,
        q: &[f64],
        tracking: Option<(&mut super::target_motion::TargetMotion, f64, &[f64])>,
        current: &[PointFeature],
        desired: &[PointFeature],
        settings: &ServoSettings,
    ) -> (DVector<f64>, DVector<f64>, DVector<f64>) {
        let l = scheme_interaction(settings.scheme, current, desired);
        let e = feature_error(current, desired);
        let n_j = self.model.link_jacobian(q, self.flange);
        // eq. (2.10)
        let j_e = &l * &self.c_v_n * &n_j;
        // eq. (2.5), static target; the joint-limit task moves against e_s.
        // The joint-limit task on the joints that move the camera: a gripper's jaws, which do
        // not, stay the gripper's.
        let g = settings.joint_limits.map(|(rho, beta)| {
            let mut g = -secondary_task(q, &self.limits, rho, beta);
            for (d, m) in self.moves_flange.iter().enumerate() {
                if !m {
                    g[d] = 0.0;
                }
            }
            g
        });
        let de_dt = tracking.and_then(|(m, t, qd_measured)| {
            (qd_measured.len() == j_e.ncols())
                .then(|| m.update(t, &e, &j_e, &DVector::from_column_slice(qd_measured)))
                .flatten()
        });
        let (qd, _) = joint_velocity(&j_e, &e, settings.lambda, de_dt.as_ref(), g.as_ref());
        let v_cam = &self.c_v_n * &n_j * &qd;
        (qd, e, v_cam)
    }
}

/// The depth of a blob's features from its area, for a colour camera that does not measure it:
/// Z = Z* sqrt(m00* / m00), with Z* and m00* taken from the image taught at the goal (the area
/// of a fronto-parallel patch falls with the square of its distance).
pub fn depth_from_area(z_star: f64, m00_star: f64, m00: f64) -> f64 {
    z_star * (m00_star / m00).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_from_area_scales_with_the_square_root() {
        assert_eq!(depth_from_area(0.15, 400.0, 400.0), 0.15);
        assert!((depth_from_area(0.15, 400.0, 100.0) - 0.30).abs() < 1e-12);
    }
}
