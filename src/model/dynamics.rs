//! Rigid-body dynamics of a fixed-base tree: inverse dynamics by the recursive Newton-Euler
//! algorithm, and the diagonal of the joint-space inertia matrix from composite rigid bodies.
//! Everything is computed in the base frame, which keeps the recursions short.

use nalgebra::{Isometry3, Matrix3, Vector3};

use super::tree::{JointKind, RobotModel};

/// Standard gravity (m/s^2).
pub const GRAVITY: f64 = 9.81;

/// Buffers for [`DynamicsWorkspace::compute`], sized for one model; reuse it every step.
#[derive(Debug, Clone)]
pub struct DynamicsWorkspace {
    poses: Vec<Isometry3<f64>>,
    axis: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
    alpha: Vec<Vector3<f64>>,
    acc: Vec<Vector3<f64>>,
    force: Vec<Vector3<f64>>,
    moment: Vec<Vector3<f64>>,
    mass: Vec<f64>,
    first: Vec<Vector3<f64>>,
    second: Vec<Matrix3<f64>>,
    /// Joint torques of the last [`Self::compute`], per DOF (N m).
    pub tau: Vec<f64>,
    /// Diagonal of the joint-space inertia matrix M(q), per DOF (kg m^2).
    pub diag: Vec<f64>,
}

impl DynamicsWorkspace {
    /// Buffers sized for `model`.
    pub fn new(model: &RobotModel) -> Self {
        let n = model.links.len();
        let z = Vector3::zeros();
        Self {
            poses: vec![Isometry3::identity(); n],
            axis: vec![z; n],
            omega: vec![z; n],
            alpha: vec![z; n],
            acc: vec![z; n],
            force: vec![z; n],
            moment: vec![z; n],
            mass: vec![0.0; n],
            first: vec![z; n],
            second: vec![Matrix3::zeros(); n],
            tau: vec![0.0; model.dof_count()],
            diag: vec![0.0; model.dof_count()],
        }
    }

    /// The link poses of the last [`Self::compute`], in the base frame.
    pub fn poses(&self) -> &[Isometry3<f64>] {
        &self.poses
    }

    /// Computes, for joint positions `q`, velocities `qd` and accelerations `qdd` (per DOF):
    /// the link poses, the joint torques `tau = M(q) qdd + C(q, qd) qd + g(q)` that produce that
    /// motion with the base fixed, and the diagonal of `M(q)`. `gravity` is the gravitational
    /// acceleration in the base frame, e.g. (0, 0, -9.81).
    pub fn compute(
        &mut self,
        model: &RobotModel,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        gravity: Vector3<f64>,
    ) {
        model.link_poses_into(q, &mut self.poses);
        let root = model.root;
        self.omega[root] = Vector3::zeros();
        self.alpha[root] = Vector3::zeros();
        // Gravity enters as an upward acceleration of the base (Luh, Walker and Paul 1980).
        self.acc[root] = -gravity;

        // Forward pass: velocities and accelerations, then each link's own inertial wrench.
        for &l in &model.order {
            let pose = self.poses[l];
            if let Some(j) = model.links[l].parent_joint {
                let joint = &model.joints[j];
                let p = joint.parent;
                let z = pose.rotation * joint.axis.into_inner();
                self.axis[l] = z;
                let (v, a) = match (joint.kind, joint.dof) {
                    (JointKind::Fixed, _) | (_, None) => (0.0, 0.0),
                    (_, Some(d)) => (qd[d], qdd[d]),
                };
                let (wp, ap) = (self.omega[p], self.alpha[p]);
                let r = pose.translation.vector - self.poses[p].translation.vector;
                self.acc[l] = self.acc[p] + ap.cross(&r) + wp.cross(&wp.cross(&r));
                if joint.kind == JointKind::Prismatic {
                    // The child slides along z: no relative rotation; the sliding's own
                    // acceleration and its Coriolis term move the child's origin.
                    self.omega[l] = wp;
                    self.alpha[l] = ap;
                    self.acc[l] += z * a + wp.cross(&(z * v)) * 2.0;
                } else {
                    self.omega[l] = wp + z * v;
                    self.alpha[l] = ap + z * a + wp.cross(&(z * v));
                }
            }
            let inertial = &model.links[l].inertial;
            let rot = pose.rotation.to_rotation_matrix();
            let i_w = rot.matrix() * inertial.inertia * rot.matrix().transpose();
            let c = pose * nalgebra::Point3::from(inertial.com);
            let rc = c.coords - pose.translation.vector;
            let (w, al) = (self.omega[l], self.alpha[l]);
            let a_c = self.acc[l] + al.cross(&rc) + w.cross(&w.cross(&rc));
            let f = a_c * inertial.mass;
            self.force[l] = f;
            self.moment[l] = i_w * al + w.cross(&(i_w * w)) + rc.cross(&f);
            // Composite-body moments for the inertia diagonal.
            let m = inertial.mass;
            self.mass[l] = m;
            self.first[l] = c.coords * m;
            self.second[l] = i_w
                + (Matrix3::identity() * c.coords.norm_squared() - c.coords * c.coords.transpose())
                    * m;
        }

        // Backward pass: wrenches flow from the leaves to the root.
        for &l in model.order.iter().rev() {
            let Some(j) = model.links[l].parent_joint else {
                continue;
            };
            let joint = &model.joints[j];
            let o = self.poses[l].translation.vector;
            let z = self.axis[l];
            if let Some(d) = joint.dof
                && joint.kind == JointKind::Prismatic
            {
                // A slide carries the subtree's force along its axis; its inertia is the
                // subtree's mass.
                self.tau[d] = z.dot(&self.force[l]);
                self.diag[d] = self.mass[l];
            } else if let Some(d) = joint.dof {
                self.tau[d] = z.dot(&self.moment[l]);
                let (m, h) = (self.mass[l], self.first[l]);
                // z' J_o z for the subtree about the axis through o (parallel-axis theorem).
                let zo = z.dot(&o);
                self.diag[d] = (z.transpose() * self.second[l] * z)[0] - 2.0 * h.dot(&o)
                    + m * o.norm_squared()
                    + 2.0 * z.dot(&h) * zo
                    - m * zo * zo;
            }
            let p = joint.parent;
            let po = self.poses[p].translation.vector;
            let f = self.force[l];
            self.force[p] += f;
            let m = self.moment[l] + (o - po).cross(&f);
            self.moment[p] += m;
            self.mass[p] += self.mass[l];
            let h = self.first[l];
            self.first[p] += h;
            let s = self.second[l];
            self.second[p] += s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::parse_urdf;
    use std::path::Path;

    /// A planar two-link arm about y: point masses at the link ends.
    const DOUBLE_PENDULUM: &str = r#"<robot name="dp">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0 0 0.5"/><mass value="2"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0 0 0.4"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"#;

    /// Textbook two-link dynamics with point masses (angles from the z axis, about y).
    fn reference(q: [f64; 2], qd: [f64; 2], qdd: [f64; 2]) -> ([f64; 2], [f64; 2]) {
        let (m1, m2, l1, lc1, lc2) = (2.0, 1.0, 0.5, 0.5, 0.4);
        let c2 = q[1].cos();
        let s2 = q[1].sin();
        let m11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2);
        let m12 = m2 * (lc2 * lc2 + l1 * lc2 * c2);
        let m22 = m2 * lc2 * lc2;
        let h = m2 * l1 * lc2 * s2;
        // With the arm pointing up (angle from +z, positive about +y tilts toward +x) gravity
        // pulls it further over: g_i = -d/dq (potential) with potential m g z.
        let g = GRAVITY;
        let g1 = -(m1 * lc1 + m2 * l1) * g * q[0].sin() - m2 * lc2 * g * (q[0] + q[1]).sin();
        let g2 = -m2 * lc2 * g * (q[0] + q[1]).sin();
        let t1 = m11 * qdd[0] + m12 * qdd[1] - h * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]) + g1;
        let t2 = m12 * qdd[0] + m22 * qdd[1] + h * qd[0] * qd[0] + g2;
        ([t1, t2], [m11, m22])
    }

    /// A turntable about z carrying a slide along its x axis, a point mass on the slide.
    const TURNTABLE_SLIDE: &str = r#"<robot name="ts">
  <link name="base"/>
  <link name="table"/>
  <link name="carriage"><inertial><origin xyz="0 0 0"/><mass value="1.5"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <joint name="turn" type="revolute"><parent link="base"/><child link="table"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="table"/><child link="carriage"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"#;

    #[test]
    fn rnea_matches_a_mass_sliding_on_a_turntable() {
        let m = parse_urdf(TURNTABLE_SLIDE, Path::new("ts.urdf")).unwrap();
        let mut ws = DynamicsWorkspace::new(&m);
        let mass = 1.5;
        for (q, qd, qdd) in [
            ([0.4, 0.3], [0.0, 0.0], [0.0, 0.0]),
            ([0.4, 0.3], [2.0, 0.5], [0.0, 0.0]),
            ([-1.0, -0.2], [1.5, -0.7], [0.8, 2.5]),
        ] {
            // Gravity along -x of the base, so that it loads both joints.
            ws.compute(&m, &q, &qd, &qdd, Vector3::new(-GRAVITY, 0.0, 0.0));
            // Polar coordinates: the slide's force and the turntable's torque.
            let (r, w) = (q[1], qd[0]);
            let force = mass * (qdd[1] - r * w * w) + mass * GRAVITY * q[0].cos();
            let torque = mass * r * r * qdd[0] + 2.0 * mass * r * qd[1] * w
                - mass * GRAVITY * r * q[0].sin();
            assert!((ws.tau[1] - force).abs() < 1e-9, "{} vs {force}", ws.tau[1]);
            assert!(
                (ws.tau[0] - torque).abs() < 1e-9,
                "{} vs {torque}",
                ws.tau[0]
            );
            assert!((ws.diag[1] - mass).abs() < 1e-12);
            assert!((ws.diag[0] - mass * r * r).abs() < 1e-9);
        }
    }

    #[test]
    fn rnea_matches_the_two_link_equations() {
        let m = parse_urdf(DOUBLE_PENDULUM, Path::new("dp.urdf")).unwrap();
        let mut ws = DynamicsWorkspace::new(&m);
        for (q, qd, qdd) in [
            ([0.3, -0.7], [0.0, 0.0], [0.0, 0.0]),
            ([0.3, -0.7], [1.2, -0.4], [0.0, 0.0]),
            ([-1.1, 0.9], [0.5, 2.0], [3.0, -1.5]),
        ] {
            ws.compute(&m, &q, &qd, &qdd, Vector3::new(0.0, 0.0, -GRAVITY));
            let (tau, diag) = reference(q, qd, qdd);
            for i in 0..2 {
                assert!(
                    (ws.tau[i] - tau[i]).abs() < 1e-9,
                    "tau{i}: {} vs {}",
                    ws.tau[i],
                    tau[i]
                );
                assert!(
                    (ws.diag[i] - diag[i]).abs() < 1e-9,
                    "M{i}{i}: {} vs {}",
                    ws.diag[i],
                    diag[i]
                );
            }
        }
    }
}
