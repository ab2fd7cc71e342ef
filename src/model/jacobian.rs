//! The geometric Jacobian of a link frame: how joint velocities move the frame.

use nalgebra::{DMatrix, Vector3};

use super::tree::{JointKind, LinkId, RobotModel};

impl RobotModel {
    /// The 6 x n geometric Jacobian of `link`'s frame at joint positions `q`, expressed in that
    /// frame: rows 0-2 the linear velocity of its origin, rows 3-5 its angular velocity, one
    /// column per DOF (zero for joints not between the root and `link`).
    pub fn link_jacobian(&self, q: &[f64], link: LinkId) -> DMatrix<f64> {
        let poses = self.link_poses(q);
        let target = poses[link];
        let p = target.translation.vector;
        let r_t = target.rotation.inverse();
        let mut j = DMatrix::zeros(6, self.dof_count());
        let mut l = link;
        while let Some(ji) = self.links[l].parent_joint {
            let joint = &self.joints[ji];
            if let Some(d) = joint.dof {
                // The child link's frame is the joint frame: the axis is fixed in it.
                let frame = poses[joint.child];
                let z: Vector3<f64> = frame.rotation * joint.axis.into_inner();
                let o = frame.translation.vector;
                let (lin, ang) = if joint.kind == JointKind::Prismatic {
                    // Sliding moves the frame along the axis and turns nothing.
                    (r_t * z, Vector3::zeros())
                } else {
                    (r_t * z.cross(&(p - o)), r_t * z)
                };
                for k in 0..3 {
                    j[(k, d)] = lin[k];
                    j[(k + 3, d)] = ang[k];
                }
            }
            l = joint.parent;
        }
        j
    }
}

#[cfg(test)]
mod tests {
    use crate::model::parse_urdf;
    use std::path::Path;

    #[test]
    fn a_slide_moves_the_frame_along_its_axis_and_turns_nothing() {
        let urdf = r#"<robot name="s">
  <link name="base"/><link name="arm"/><link name="jaw"/><link name="tip"/>
  <joint name="turn" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="slide" type="prismatic"><parent link="arm"/><child link="jaw"/>
    <origin xyz="0.3 0 0.1" rpy="0.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.05" effort="10" velocity="0.1"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="jaw"/><child link="tip"/>
    <origin xyz="0 0 0.04"/></joint>
</robot>"#;
        let m = parse_urdf(urdf, Path::new("s.urdf")).unwrap();
        let tip = m.link_by_name("tip").unwrap();
        let q = [0.7, 0.02];
        let j = m.link_jacobian(&q, tip);
        let f0 = m.link_pose(&q, tip);
        let h = 1e-7;
        for d in 0..2 {
            let mut q1 = q;
            q1[d] += h;
            let rel = f0.inverse() * m.link_pose(&q1, tip);
            let (lin, ang) = (rel.translation.vector / h, rel.rotation.scaled_axis() / h);
            for k in 0..3 {
                assert!((j[(k, d)] - lin[k]).abs() < 1e-5, "lin {k},{d}");
                assert!((j[(k + 3, d)] - ang[k]).abs() < 1e-5, "ang {k},{d}");
            }
        }
        // The slide's column: unit length along its axis, no rotation.
        assert!((j.fixed_view::<3, 1>(0, 1).norm() - 1.0).abs() < 1e-12);
        assert_eq!(j.fixed_view::<3, 1>(3, 1).norm(), 0.0);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/tx40.urdf"))
                .unwrap();
        let m = parse_urdf(&text, Path::new("tx40.urdf")).unwrap();
        let flange = m.link_by_name("flange").unwrap();
        // The arm's six joints, the gripper's jaws half closed.
        let q = [0.3, 1.1, -0.7, 0.4, 0.9, -0.2, 0.01, 0.02];
        let j = m.link_jacobian(&q, flange);
        let f0 = m.link_pose(&q, flange);
        let h = 1e-7;
        for d in 0..q.len() {
            let mut q1 = q;
            q1[d] += h;
            let f1 = m.link_pose(&q1, flange);
            // Displacement of the frame expressed in the frame itself.
            let rel = f0.inverse() * f1;
            let lin = rel.translation.vector / h;
            let ang = rel.rotation.scaled_axis() / h;
            for k in 0..3 {
                assert!((j[(k, d)] - lin[k]).abs() < 1e-5, "lin {k},{d}");
                assert!((j[(k + 3, d)] - ang[k]).abs() < 1e-5, "ang {k},{d}");
            }
        }
    }
}
