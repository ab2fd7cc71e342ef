//! A serial kinematic chain: forward kinematics, the geometric Jacobian and damped-least-squares
//! inverse kinematics within joint limits. Built from any URDF path (base link to tip link) or
//! from a benchmark problem's kinematics section.

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3,
};

use crate::model::{DofId, LinkId, RobotModel};

/// One revolute joint of a [`Chain`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// Joint name (for messages).
    pub name: String,
    /// Rotation of the joint frame in the previous joint's frame (after its rotation).
    pub origin_rot: Matrix3<f64>,
    /// Position of the joint frame in the previous joint's frame (m).
    pub origin_pos: Vector3<f64>,
    /// Rotation axis in the joint frame (unit).
    pub axis: Vector3<f64>,
    /// Lowest position (rad).
    pub lower: f64,
    /// Highest position (rad).
    pub upper: f64,
    /// Speed limit (rad/s).
    pub velocity: f64,
}

/// A serial chain of revolute joints with a tip frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// The joints, base to tip.
    pub joints: Vec<ChainJoint>,
    /// Pose of the chain's base in the robot's root frame.
    pub base: Isometry3<f64>,
    /// Pose of the tip frame in the last joint's frame.
    pub tip: Isometry3<f64>,
    /// The robot DOF each joint drives, when built from a robot model.
    pub dofs: Vec<DofId>,
}

/// Joint frames of a chain at some configuration: rotation and position of each joint frame
/// (after its own rotation) in the chain's base frame, then the tip.
#[derive(Debug, Clone, PartialEq)]
pub struct Frames {
    /// Rotation of joint frame i.
    pub rot: Vec<Matrix3<f64>>,
    /// Origin of joint frame i.
    pub pos: Vec<Vector3<f64>>,
    /// Tip pose.
    pub tip: Isometry3<f64>,
}

/// The rotation about a unit `axis` by `q` (Rodrigues), with fast paths for the principal axes.
#[inline]
pub fn axis_rotation(axis: &Vector3<f64>, q: f64) -> Matrix3<f64> {
    let (s, c) = q.sin_cos();
    if axis.x == 0.0 && axis.y == 0.0 {
        let s = s * axis.z.signum();
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    } else if axis.x == 0.0 && axis.z == 0.0 {
        let s = s * axis.y.signum();
        Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
    } else if axis.y == 0.0 && axis.z == 0.0 {
        let s = s * axis.x.signum();
        Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
    } else {
        let k = axis.cross_matrix();
        Matrix3::identity() + k * s + k * k * (1.0 - c)
    }
}

/// `r = r * R(axis, q)`, touching only the two columns that change for a principal axis.
#[inline]
pub fn rotate_about(r: &mut Matrix3<f64>, axis: &Vector3<f64>, q: f64) {
    let (s, c) = q.sin_cos();
    let (i, j, sign) = if axis.x == 0.0 && axis.y == 0.0 {
        (0, 1, axis.z.signum())
    } else if axis.x == 0.0 && axis.z == 0.0 {
        (2, 0, axis.y.signum())
    } else if axis.y == 0.0 && axis.z == 0.0 {
        (1, 2, axis.x.signum())
    } else {
        *r *= axis_rotation(axis, q);
        return;
    };
    // About the third axis k: column i' = c i + s j, column j' = -s i + c j.
    let s = s * sign;
    let ci = r.column(i).into_owned();
    let cj = r.column(j).into_owned();
    r.set_column(i, &(ci * c + cj * s));
    r.set_column(j, &(cj * c - ci * s));
}

/// Why inverse kinematics failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// No configuration within the limits reaches the target; the closest one found is this far.
    #[error(
        "the goal pose is unreachable: the closest configuration found stops {position_m:.4} m \
         and {rotation_rad:.4} rad from it"
    )]
    Unreachable {
        /// Position error of the best attempt (m).
        position_m: f64,
        /// Rotation error of the best attempt (rad).
        rotation_rad: f64,
        /// The best configuration found.
        best: Vec<f64>,
    },
}

/// Settings of the damped-least-squares solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSettings {
    /// Damping lambda of J^T (J J^T + lambda^2 I)^-1.
    pub damping: f64,
    /// Weight of the rotation error against the position error (m per rad); 0 solves position
    /// only.
    pub rotation_weight: f64,
    /// Iterations per attempt.
    pub iterations: usize,
    /// Attempts from seeded random starts after the first from the given start.
    pub restarts: usize,
    /// Position tolerance (m).
    pub tol_position: f64,
    /// Rotation tolerance (rad).
    pub tol_rotation: f64,
    /// Seed of the restarts.
    pub seed: u64,
}

impl Default for IkSettings {
    fn default() -> Self {
        Self {
            damping: 0.05,
            rotation_weight: 0.3,
            iterations: 300,
            restarts: 20,
            tol_position: 1e-5,
            tol_rotation: 1e-4,
            seed: 0,
        }
    }
}

impl Chain {
    /// The chain of movable joints from `base` to `tip` in `model`. Joints on the path that are
    /// not in `active` are frozen at their position in `q_fixed` (indexed by robot DOF) and
    /// folded into the fixed transforms. Returns `None` if `tip` is not below `base`.
    pub fn from_model(
        model: &RobotModel,
        base: LinkId,
        tip: LinkId,
        active: Option<&[DofId]>,
        q_fixed: &[f64],
    ) -> Option<Chain> {
        let mut path = Vec::new();
        let mut l = tip;
        while l != base {
            let j = model.links[l].parent_joint?;
            path.push(j);
            l = model.joints[j].parent;
        }
        path.reverse();
        let mut joints = Vec::new();
        let mut dofs = Vec::new();
        // Fixed transform accumulated since the last active joint.
        let mut acc = Isometry3::identity();
        for &ji in &path {
            let joint = &model.joints[ji];
            let is_active = joint
                .dof
                .is_some_and(|d| active.is_none_or(|a| a.contains(&d)));
            if is_active {
                let d = joint.dof.expect("active joints move");
                let o = acc * joint.origin;
                joints.push(ChainJoint {
                    name: joint.name.clone(),
                    origin_rot: o.rotation.to_rotation_matrix().into_inner(),
                    origin_pos: o.translation.vector,
                    axis: joint.axis.into_inner(),
                    lower: joint.limit.lower,
                    upper: joint.limit.upper,
                    velocity: joint.limit.velocity,
                });
                dofs.push(d);
                acc = Isometry3::identity();
            } else {
                let q = joint.dof.map_or(0.0, |d| q_fixed[d]);
                acc *= model.joint_transform(joint, q);
            }
        }
        // With no joint at all, the base offset would be lost; keep it in `base` instead.
        Some(Chain {
            joints,
            base: Isometry3::identity(),
            tip: acc,
            dofs,
        })
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Where the first joint is (the shoulder of an arm), in the frame of `base`: it does not
    /// move with the chain's joints.
    pub fn root_point(&self) -> Vector3<f64> {
        let first = self
            .joints
            .first()
            .map_or(Vector3::zeros(), |j| j.origin_pos);
        (self.base * nalgebra::Point3::from(first)).coords
    }

    /// The farthest the tip can be from [`Chain::root_point`] (m): the links' lengths end to
    /// end, an upper bound of the reach.
    pub fn reach(&self) -> f64 {
        self.joints
            .iter()
            .skip(1)
            .map(|j| j.origin_pos.norm())
            .sum::<f64>()
            + self.tip.translation.vector.norm()
    }

    /// Lower and upper limits per joint.
    pub fn limits(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.joints.iter().map(|j| j.lower).collect(),
            self.joints.iter().map(|j| j.upper).collect(),
        )
    }

    /// Whether `q` lies within the joint limits.
    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.iter()
            .zip(&self.joints)
            .all(|(&v, j)| v >= j.lower && v <= j.upper)
    }

    /// Joint frame origins and rotations into `pos`/`rot` (one per joint), without allocating;
    /// returns the last joint frame's rotation and the tip position. The hot path of collision
    /// checking.
    #[inline]
    pub fn joint_origins_into(
        &self,
        q: &[f64],
        rot: &mut [Matrix3<f64>],
        pos: &mut [Vector3<f64>],
    ) -> (Matrix3<f64>, Vector3<f64>) {
        let b = &self.base;
        let mut r: Matrix3<f64> = if b.rotation == UnitQuaternion::identity() {
            Matrix3::identity()
        } else {
            b.rotation.to_rotation_matrix().into_inner()
        };
        let mut p = b.translation.vector;
        for (i, j) in self.joints.iter().enumerate() {
            p += r * j.origin_pos;
            if j.origin_rot != Matrix3::identity() {
                r *= j.origin_rot;
            }
            rotate_about(&mut r, &j.axis, q[i]);
            rot[i] = r;
            pos[i] = p;
        }
        (r, p + r * self.tip.translation.vector)
    }

    /// All joint frames and the tip pose at `q`.
    pub fn frames(&self, q: &[f64]) -> Frames {
        let n = self.dof();
        let mut rot = vec![Matrix3::identity(); n];
        let mut pos = vec![Vector3::zeros(); n];
        let (r, tp) = self.joint_origins_into(q, &mut rot, &mut pos);
        let tr = r * self.tip.rotation.to_rotation_matrix().into_inner();
        let tip = Isometry3::from_parts(
            Translation3::from(tp),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(tr)),
        );
        Frames { rot, pos, tip }
    }

    /// Forward kinematics: the tip pose at `q`.
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        self.frames(q).tip
    }

    /// The 6 x n geometric Jacobian of the tip at `q`, in the chain's base frame: rows 0-2 the
    /// tip's linear velocity, rows 3-5 its angular velocity.
    pub fn jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let f = self.frames(q);
        let p = f.tip.translation.vector;
        let mut jac = DMatrix::zeros(6, self.dof());
        for (i, j) in self.joints.iter().enumerate() {
            let z = f.rot[i] * j.axis;
            let lin = z.cross(&(p - f.pos[i]));
            for k in 0..3 {
                jac[(k, i)] = lin[k];
                jac[(k + 3, i)] = z[k];
            }
        }
        jac
    }

    /// Damped-least-squares IK (Wampler 1986; Buss 2004): `target` is the tip pose in the
    /// chain's base frame. Starts from `q0`, then from seeded random configurations; every
    /// iterate is clamped into the joint limits.
    pub fn ik_dls(
        &self,
        target: &Isometry3<f64>,
        q0: &[f64],
        settings: &IkSettings,
    ) -> Result<Vec<f64>, IkError> {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(settings.seed);
        let n = self.dof();
        let mut best = (f64::INFINITY, f64::INFINITY, q0.to_vec());
        let mut best_score = f64::INFINITY;
        for attempt in 0..=settings.restarts {
            let mut q: Vec<f64> = if attempt == 0 {
                q0.iter()
                    .zip(&self.joints)
                    .map(|(&v, j)| v.clamp(j.lower, j.upper))
                    .collect()
            } else {
                self.joints
                    .iter()
                    .map(|j| {
                        let (lo, hi) = (
                            j.lower.max(-std::f64::consts::PI),
                            j.upper.min(std::f64::consts::PI),
                        );
                        rng.random_range(lo..=hi)
                    })
                    .collect()
            };
            for _ in 0..settings.iterations {
                let (ep, er) = pose_error(&self.fk(&q), target);
                let (pn, rn) = (ep.norm(), er.norm());
                let score = pn + settings.rotation_weight * rn;
                if score < best_score {
                    best_score = score;
                    best = (pn, rn, q.clone());
                }
                let rot_ok = settings.rotation_weight == 0.0 || rn <= settings.tol_rotation;
                if pn <= settings.tol_position && rot_ok {
                    return Ok(q);
                }
                let jac = self.jacobian(&q);
                let (jm, e) = if settings.rotation_weight == 0.0 {
                    (
                        jac.rows(0, 3).into_owned(),
                        DVector::from_column_slice(ep.as_slice()),
                    )
                } else {
                    let mut jm = jac.clone();
                    for r in 3..6 {
                        for c in 0..n {
                            jm[(r, c)] *= settings.rotation_weight;
                        }
                    }
                    let w = settings.rotation_weight;
                    (
                        jm,
                        DVector::from_vec(vec![ep.x, ep.y, ep.z, w * er.x, w * er.y, w * er.z]),
                    )
                };
                let m = jm.nrows();
                let jjt = &jm * jm.transpose()
                    + DMatrix::identity(m, m) * (settings.damping * settings.damping);
                let Some(y) = jjt.cholesky().map(|c| c.solve(&e)) else {
                    break;
                };
                let mut dq = jm.transpose() * y;
                // Keep steps small so the linearisation holds.
                let norm = dq.norm();
                if norm > 0.5 {
                    dq *= 0.5 / norm;
                }
                for (i, j) in self.joints.iter().enumerate() {
                    q[i] = (q[i] + dq[i]).clamp(j.lower, j.upper);
                }
            }
        }
        Err(IkError::Unreachable {
            position_m: best.0,
            rotation_rad: best.1,
            best: best.2,
        })
    }
}

impl Chain {
    /// Damped-least-squares IK for a 5-DOF task: the tip at `position` with the tip-frame
    /// direction `axis` pointing along the base-frame direction `direction` (rotation about that
    /// direction is free: the error and Jacobian rows are projected on the plane normal to the
    /// current direction). Starts from `q0` only (for tracking a moving target); returns the
    /// configuration and the remaining position and direction errors (m, rad).
    pub fn ik_point_axis(
        &self,
        position: &Vector3<f64>,
        axis: &Vector3<f64>,
        direction: &Vector3<f64>,
        q0: &[f64],
        iterations: usize,
        damping: f64,
    ) -> (Vec<f64>, f64, f64) {
        let n = self.dof();
        let dir = direction.normalize();
        let mut q: Vec<f64> = q0
            .iter()
            .zip(&self.joints)
            .map(|(&v, j)| v.clamp(j.lower, j.upper))
            .collect();
        let errors = |q: &[f64]| {
            let tip = self.fk(q);
            let a = tip.rotation * axis.normalize();
            (tip.translation.vector, a)
        };
        for _ in 0..iterations {
            let (p, a) = errors(&q);
            let ep = position - p;
            let er = a.cross(&dir);
            if ep.norm() < 1e-6 && er.norm() < 1e-6 {
                break;
            }
            // Two directions normal to the current axis.
            let helper = if a.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            let u = a.cross(&helper).normalize();
            let v = a.cross(&u);
            let jac = self.jacobian(&q);
            let mut jm = DMatrix::zeros(5, n);
            for c in 0..n {
                for r in 0..3 {
                    jm[(r, c)] = jac[(r, c)];
                }
                let w = Vector3::new(jac[(3, c)], jac[(4, c)], jac[(5, c)]);
                jm[(3, c)] = 0.3 * u.dot(&w);
                jm[(4, c)] = 0.3 * v.dot(&w);
            }
            let e = DVector::from_vec(vec![ep.x, ep.y, ep.z, 0.3 * u.dot(&er), 0.3 * v.dot(&er)]);
            let jjt = &jm * jm.transpose() + DMatrix::identity(5, 5) * (damping * damping);
            let Some(y) = jjt.cholesky().map(|c| c.solve(&e)) else {
                break;
            };
            let mut dq = jm.transpose() * y;
            let norm = dq.norm();
            if norm > 0.3 {
                dq *= 0.3 / norm;
            }
            for (i, j) in self.joints.iter().enumerate() {
                q[i] = (q[i] + dq[i]).clamp(j.lower, j.upper);
            }
        }
        let (p, a) = errors(&q);
        let ang = a.dot(&dir).clamp(-1.0, 1.0).acos();
        (q, (position - p).norm(), ang)
    }
}

/// Position and rotation error (rotation vector) taking `current` to `target`, in the base
/// frame.
pub fn pose_error(
    current: &Isometry3<f64>,
    target: &Isometry3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let ep = target.translation.vector - current.translation.vector;
    let er = (target.rotation * current.rotation.inverse()).scaled_axis();
    (ep, er)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::parse_urdf;
    use std::path::Path;

    fn tx40() -> RobotModel {
        let text =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/robots/tx40.urdf"))
                .unwrap();
        parse_urdf(&text, Path::new("tx40.urdf")).unwrap()
    }

    #[test]
    fn chain_fk_matches_the_model() {
        let m = tx40();
        let tip = m.link_by_name("tool_tip").unwrap();
        let chain = Chain::from_model(&m, m.root, tip, None, &[0.0; 6]).unwrap();
        assert_eq!(chain.dof(), 6);
        let q = [0.3, 1.1, -0.7, 0.4, 0.9, -0.2];
        let a = chain.fk(&q);
        let b = m.link_pose(&q, tip);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
    }

    /// No configuration puts the tip farther from the first joint than the reach, and some
    /// come near it.
    #[test]
    fn the_tip_stays_within_the_reach_of_the_first_joint() {
        use rand::{RngExt, SeedableRng};
        let m = tx40();
        let tip = m.link_by_name("tool_tip").unwrap();
        let chain = Chain::from_model(&m, m.root, tip, None, &[0.0; 6]).unwrap();
        let (root, reach) = (chain.root_point(), chain.reach());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (lo, hi) = chain.limits();
        let mut farthest: f64 = 0.0;
        for _ in 0..2000 {
            let q: Vec<f64> = lo
                .iter()
                .zip(&hi)
                .map(|(l, h)| rng.random_range(*l..=*h))
                .collect();
            let d = (chain.fk(&q).translation.vector - root).norm();
            assert!(d <= reach + 1e-9, "{d} > {reach}");
            farthest = farthest.max(d);
        }
        assert!(farthest > 0.8 * reach, "{farthest} of {reach}");
    }

    #[test]
    fn rotating_about_an_axis_in_place_matches_the_matrix_product() {
        let r0 = *Rotation3::from_euler_angles(0.3, -0.7, 1.1).matrix();
        for axis in [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            -Vector3::y(),
            Vector3::new(0.6, 0.0, 0.8),
        ] {
            let mut r = r0;
            rotate_about(&mut r, &axis, 0.9);
            let want =
                r0 * Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 0.9).matrix();
            assert!((r - want).norm() < 1e-12, "{axis}");
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = tx40();
        let tip = m.link_by_name("tool_tip").unwrap();
        let chain = Chain::from_model(&m, m.root, tip, None, &[0.0; 6]).unwrap();
        let q = [0.3, 1.1, -0.7, 0.4, 0.9, -0.2];
        let j = chain.jacobian(&q);
        let h = 1e-7;
        let f0 = chain.fk(&q);
        for d in 0..6 {
            let mut q1 = q;
            q1[d] += h;
            let (ep, er) = pose_error(&f0, &chain.fk(&q1));
            for k in 0..3 {
                assert!((j[(k, d)] - ep[k] / h).abs() < 1e-5);
                assert!((j[(k + 3, d)] - er[k] / h).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn frozen_joints_fold_into_the_chain() {
        let m = tx40();
        let tip = m.link_by_name("tool_tip").unwrap();
        let q = [0.3, 1.1, -0.7, 0.4, 0.9, -0.2];
        let chain = Chain::from_model(&m, m.root, tip, Some(&[1, 2, 4]), &q).unwrap();
        assert_eq!(chain.dofs, vec![1, 2, 4]);
        let a = chain.fk(&[1.1, -0.7, 0.9]);
        let b = m.link_pose(&q, tip);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn dls_ik_round_trips() {
        let m = tx40();
        let tip = m.link_by_name("tool_tip").unwrap();
        let chain = Chain::from_model(&m, m.root, tip, None, &[0.0; 6]).unwrap();
        let q = [0.3, 1.1, -0.7, 0.4, 0.9, -0.2];
        let target = chain.fk(&q);
        let sol = chain
            .ik_dls(
                &target,
                &[0.0, 0.5, 0.5, 0.0, 0.5, 0.0],
                &IkSettings::default(),
            )
            .unwrap();
        let (ep, er) = pose_error(&chain.fk(&sol), &target);
        assert!(ep.norm() < 1e-5 && er.norm() < 1e-4, "{ep} {er}");
        assert!(chain.within_limits(&sol));
    }

    #[test]
    fn an_unreachable_target_says_how_far() {
        let m = tx40();
        let tip = m.link_by_name("tool_tip").unwrap();
        let chain = Chain::from_model(&m, m.root, tip, None, &[0.0; 6]).unwrap();
        let target = Isometry3::translation(2.0, 0.0, 0.3);
        let s = IkSettings {
            restarts: 3,
            rotation_weight: 0.0,
            ..IkSettings::default()
        };
        match chain.ik_dls(&target, &[0.0; 6], &s) {
            Err(IkError::Unreachable { position_m, .. }) => {
                // Shoulder to tool tip stretched is 0.615 m; the shoulder is about 2.0 m away (it
                // swings with q1, so not exactly).
                let want = (2.0f64.powi(2) + 0.035f64.powi(2) + 0.02f64.powi(2)).sqrt() - 0.615;
                assert!((position_m - want).abs() < 5e-3, "{position_m} vs {want}");
            }
            Ok(q) => panic!("reached {q:?}"),
        }
    }
}
