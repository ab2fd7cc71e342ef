//! The geometric Jacobian of a link frame: how joint velocities move the frame.

use nalgebra::{DMatrix, Vector3};

use super::tree::{LinkId, RobotModel};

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
                let lin = r_t * z.cross(&(p - o));
                let ang = r_t * z;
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
    fn jacobian_matches_finite_differences() {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/tx40.urdf"))
                .unwrap();
        let m = parse_urdf(&text, Path::new("tx40.urdf")).unwrap();
        let flange = m.link_by_name("flange").unwrap();
        let q = [0.3, 1.1, -0.7, 0.4, 0.9, -0.2];
        let j = m.link_jacobian(&q, flange);
        let f0 = m.link_pose(&q, flange);
        let h = 1e-7;
        for d in 0..6 {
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
