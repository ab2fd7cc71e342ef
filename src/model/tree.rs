//! The kinematic tree and its forward kinematics.

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

/// Index of a link in [`RobotModel::links`].
pub type LinkId = usize;
/// Index of a joint in [`RobotModel::joints`].
pub type JointId = usize;
/// Index of a degree of freedom: the position of a movable joint among the movable joints, in
/// URDF order. Joint states and targets are indexed by it.
pub type DofId = usize;

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotates about its axis between position limits.
    Revolute,
    /// Rotates about its axis without limits.
    Continuous,
    /// Slides along its axis between position limits (a gripper's jaw).
    Prismatic,
    /// Welds the child to the parent.
    Fixed,
}

/// Limits of a movable joint, in SI units: rad, rad/s and N m for a joint that rotates; m, m/s
/// and N for a prismatic one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// Lowest position (rad or m); `-inf` for a continuous joint.
    pub lower: f64,
    /// Highest position (rad or m); `+inf` for a continuous joint.
    pub upper: f64,
    /// Largest torque (N m) or force (N) the actuator delivers at the joint.
    pub effort: f64,
    /// Largest joint speed (rad/s or m/s).
    pub velocity: f64,
}

impl JointLimit {
    /// Whether `q` lies within the position limits (inclusive).
    pub fn contains(&self, q: f64) -> bool {
        q >= self.lower && q <= self.upper
    }

    /// `q` clamped into the position limits.
    pub fn clamp(&self, q: f64) -> f64 {
        q.clamp(self.lower, self.upper)
    }
}

/// Mass properties of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the link frame (m).
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, expressed in the link frame (kg m^2).
    pub inertia: Matrix3<f64>,
}

impl Inertial {
    /// A massless link (a frame such as a camera or tool tip).
    pub fn massless() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }
}

/// A primitive collision or visual shape, in the frame of its [`ShapeInstance`].
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A box given by its half extents along x, y, z.
    Box { half_extents: Vector3<f64> },
    /// A cylinder along the local z axis.
    Cylinder { radius: f64, length: f64 },
    /// A capsule along the local z axis (`length` between the cap centres).
    Capsule { radius: f64, length: f64 },
    /// A sphere.
    Sphere { radius: f64 },
}

/// A shape placed in a link frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeInstance {
    /// Pose of the shape in the link frame.
    pub origin: Isometry3<f64>,
    /// The shape.
    pub geometry: Geometry,
}

/// A rigid part of the robot.
#[derive(Debug, Clone)]
pub struct Link {
    /// URDF name.
    pub name: String,
    /// The joint that connects this link to its parent (`None` for the root).
    pub parent_joint: Option<JointId>,
    /// Joints whose parent is this link.
    pub child_joints: Vec<JointId>,
    /// Mass properties.
    pub inertial: Inertial,
    /// Collision shapes.
    pub collisions: Vec<ShapeInstance>,
}

/// A connection between a parent and a child link.
#[derive(Debug, Clone)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// Revolute, continuous, prismatic or fixed.
    pub kind: JointKind,
    /// The parent link.
    pub parent: LinkId,
    /// The child link.
    pub child: LinkId,
    /// Pose of the joint frame (and of the child link at zero position) in the parent link frame.
    pub origin: Isometry3<f64>,
    /// The axis it rotates about or slides along, in the joint frame (unit length).
    pub axis: Unit<Vector3<f64>>,
    /// Position, speed and torque limits (movable joints).
    pub limit: JointLimit,
    /// Viscous friction from the URDF `<dynamics damping>` (N m s/rad).
    pub damping: f64,
    /// Dry friction from the URDF `<dynamics friction>` (N m).
    pub friction: f64,
    /// The degree of freedom this joint provides (`None` for a fixed joint).
    pub dof: Option<DofId>,
}

/// A robot as a tree of links and joints.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// URDF robot name.
    pub name: String,
    /// All links; `links[root]` is the base.
    pub links: Vec<Link>,
    /// All joints.
    pub joints: Vec<Joint>,
    /// The base link.
    pub root: LinkId,
    /// Links in topological order (every parent before its children), root first.
    pub order: Vec<LinkId>,
    /// The movable joints, indexed by [`DofId`].
    pub dofs: Vec<JointId>,
}

impl RobotModel {
    /// Number of degrees of freedom (movable joints).
    pub fn dof_count(&self) -> usize {
        self.dofs.len()
    }

    /// The joint providing degree of freedom `dof`.
    pub fn dof_joint(&self, dof: DofId) -> &Joint {
        &self.joints[self.dofs[dof]]
    }

    /// Names of the degrees of freedom, in order.
    pub fn dof_names(&self) -> impl Iterator<Item = &str> {
        self.dofs.iter().map(|&j| self.joints[j].name.as_str())
    }

    /// The degree of freedom of the movable joint named `name`.
    pub fn dof_by_name(&self, name: &str) -> Option<DofId> {
        self.dofs.iter().position(|&j| self.joints[j].name == name)
    }

    /// The link named `name`.
    pub fn link_by_name(&self, name: &str) -> Option<LinkId> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.links.iter().map(|l| l.inertial.mass).sum()
    }

    /// The whole body's centre of mass in the root frame at joint positions `q` (the
    /// mass-weighted mean of the links' centres of mass).
    pub fn center_of_mass(&self, q: &[f64]) -> nalgebra::Vector3<f64> {
        let poses = self.link_poses(q);
        let mut m = 0.0;
        let mut c = nalgebra::Vector3::zeros();
        for (l, link) in self.links.iter().enumerate() {
            let i = &link.inertial;
            m += i.mass;
            c += (poses[l] * nalgebra::Point3::from(i.com)).coords * i.mass;
        }
        if m > 0.0 { c / m } else { c }
    }

    /// Pose of the child link of `joint` relative to its parent link at joint position `q`.
    pub fn joint_transform(&self, joint: &Joint, q: f64) -> Isometry3<f64> {
        match joint.kind {
            JointKind::Fixed => joint.origin,
            JointKind::Revolute | JointKind::Continuous => {
                joint.origin * UnitQuaternion::from_axis_angle(&joint.axis, q)
            }
            JointKind::Prismatic => joint.origin * Translation3::from(joint.axis.into_inner() * q),
        }
    }

    /// Forward kinematics: the pose of every link in the base frame, for joint positions `q`
    /// indexed by [`DofId`]. `out` must have one entry per link.
    ///
    /// # Panics
    /// If `q` or `out` have the wrong length (a programming error, not user input).
    pub fn link_poses_into(&self, q: &[f64], out: &mut [Isometry3<f64>]) {
        assert_eq!(q.len(), self.dofs.len(), "one joint position per DOF");
        assert_eq!(out.len(), self.links.len(), "one pose per link");
        out[self.root] = Isometry3::identity();
        for &l in &self.order[1..] {
            let j = &self.joints[self.links[l].parent_joint.expect("non-root has a parent")];
            let qj = j.dof.map_or(0.0, |d| q[d]);
            out[l] = out[j.parent] * self.joint_transform(j, qj);
        }
    }

    /// Forward kinematics, allocating the result; see [`Self::link_poses_into`].
    pub fn link_poses(&self, q: &[f64]) -> Vec<Isometry3<f64>> {
        let mut out = vec![Isometry3::identity(); self.links.len()];
        self.link_poses_into(q, &mut out);
        out
    }

    /// The pose of one link in the base frame.
    pub fn link_pose(&self, q: &[f64], link: LinkId) -> Isometry3<f64> {
        // Walk up to the root, then compose downwards.
        let mut chain = Vec::new();
        let mut l = link;
        while let Some(j) = self.links[l].parent_joint {
            chain.push(j);
            l = self.joints[j].parent;
        }
        chain.iter().rev().fold(Isometry3::identity(), |acc, &j| {
            let joint = &self.joints[j];
            acc * self.joint_transform(joint, joint.dof.map_or(0.0, |d| q[d]))
        })
    }

    /// The links in the subtree rooted at `link` (itself included).
    pub fn subtree(&self, link: LinkId) -> Vec<LinkId> {
        let mut out = vec![link];
        let mut i = 0;
        while i < out.len() {
            for &j in &self.links[out[i]].child_joints {
                out.push(self.joints[j].child);
            }
            i += 1;
        }
        out
    }

    /// Lower and upper position limits per DOF.
    pub fn position_limits(&self) -> Vec<(f64, f64)> {
        self.dofs
            .iter()
            .map(|&j| (self.joints[j].limit.lower, self.joints[j].limit.upper))
            .collect()
    }
}

/// A translation as an isometry (small helper for building origins).
pub fn isometry(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}
