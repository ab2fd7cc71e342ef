//! Full dynamics: the robot as one rapier multibody (reduced coordinates, Featherstone-style),
//! driven by the DSP torques. The drive train enters exactly as in the actuator model: the
//! reflected rotor inertia as the multibody's per-DOF armature, viscous friction as its joint
//! damping and dry friction as its joint friction.

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use super::convert::{to_pose, to_vector};
use super::world::SimWorld;
use crate::model::{JointKind, RobotModel};
use crate::robot::RobotSpec;

/// Joint handles and cached states of the multibody.
#[derive(Debug, Clone)]
pub struct MultibodyPlant {
    handles: Vec<MultibodyJointHandle>,
    child: Vec<RigidBodyHandle>,
    parent: Vec<RigidBodyHandle>,
    axis: Vec<Vector3<f64>>,
    /// Whether each DOF slides (prismatic) rather than turns.
    slides: Vec<bool>,
    q: Vec<f64>,
    qd: Vec<f64>,
}

/// The rotation taking the x axis onto `axis`.
fn x_onto(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        // axis = -x
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

impl MultibodyPlant {
    /// Joins the world's dynamic link bodies with multibody joints and sets them to `q0`.
    pub fn new(spec: &RobotSpec, world: &mut SimWorld, q0: &[f64]) -> Self {
        let model: &RobotModel = &spec.model;
        let n = model.dof_count();
        let mut handles = vec![MultibodyJointHandle::invalid(); n];
        let mut child = vec![RigidBodyHandle::invalid(); n];
        let mut parent = vec![RigidBodyHandle::invalid(); n];
        let mut axis = vec![Vector3::zeros(); n];
        let mut slides = vec![false; n];
        for g in &world.groups[1..] {
            let j = &model.joints[g.joint.expect("non-base group has a joint")];
            let pg = &world.groups[g.parent_group.expect("non-base group has a parent")];
            let frame = world.link_in_group[j.parent] * j.origin;
            let r = x_onto(&j.axis);
            let prismatic = j.kind == JointKind::Prismatic;
            let mask = if prismatic {
                JointAxesMask::LOCKED_PRISMATIC_AXES
            } else {
                JointAxesMask::LOCKED_REVOLUTE_AXES
            };
            let mut b = GenericJointBuilder::new(mask)
                .local_frame1(to_pose(&(frame * r)))
                .local_frame2(to_pose(&nalgebra::Isometry3::from_parts(
                    nalgebra::Translation3::identity(),
                    r,
                )))
                .contacts_enabled(false);
            let limits = [j.limit.lower as f32, j.limit.upper as f32];
            match j.kind {
                JointKind::Revolute => b = b.limits(JointAxis::AngX, limits),
                JointKind::Prismatic => b = b.limits(JointAxis::LinX, limits),
                JointKind::Continuous | JointKind::Fixed => {}
            }
            let h = world
                .physics
                .multibody_joints
                .insert(pg.body, g.body, b.build(), true)
                .expect("a tree of links makes a valid multibody");
            let d = j.dof.expect("movable joint");
            handles[d] = h;
            child[d] = g.body;
            parent[d] = pg.body;
            axis[d] = j.axis.into_inner();
            slides[d] = prismatic;
        }
        // Drive-train parameters and the initial posture.
        for d in 0..n {
            let a = &spec.actuators[d];
            let jnt = model.dof_joint(d);
            let (armature, damping, friction) = (
                a.reflected_inertia(),
                a.viscous + jnt.damping,
                a.coulomb + jnt.friction,
            );
            if let Some((mb, link_id)) = world.physics.multibody_joints.get_mut(handles[d]) {
                let dof = mb.link(link_id).map(|l| l.assembly_id());
                if let Some(i) = dof {
                    mb.armature_mut()[i] = armature as f32;
                    mb.damping_mut()[i] = damping as f32;
                    mb.frictions_mut()[i] = friction as f32;
                }
                if let Some(l) = mb.link_mut(link_id) {
                    l.joint.apply_displacement(&[q0[d] as f32]);
                }
            }
        }
        // Pose the bodies from the joint coordinates, once per multibody.
        let physics = &mut world.physics;
        let mut done: Vec<RigidBodyHandle> = Vec::new();
        for &h in &handles {
            if let Some((mb, _)) = physics.multibody_joints.get_mut(h) {
                let root = mb.root().rigid_body_handle();
                if !done.contains(&root) {
                    done.push(root);
                    mb.forward_kinematics(&physics.bodies, false);
                    mb.update_rigid_bodies(&mut physics.bodies, true);
                }
            }
        }
        let mut plant = Self {
            handles,
            child,
            parent,
            axis,
            slides,
            q: q0.to_vec(),
            qd: vec![0.0; n],
        };
        plant.read(world);
        plant
    }

    /// Joint positions (rad, or m for a slide).
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint velocities (rad/s, or m/s for a slide).
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// Applies joint torques `tau`, steps rapier once and reads the joint states back.
    pub fn step(&mut self, tau: &[f64], world: &mut SimWorld) {
        let bodies = &mut world.physics.bodies;
        for d in 0..self.handles.len() {
            if let Some(b) = bodies.get_mut(self.parent[d]) {
                b.reset_torques(false);
                b.reset_forces(false);
            }
            if let Some(b) = bodies.get_mut(self.child[d]) {
                b.reset_torques(false);
                b.reset_forces(false);
            }
        }
        for (d, &tau_d) in tau.iter().enumerate().take(self.handles.len()) {
            let Some(child) = bodies.get(self.child[d]) else {
                continue;
            };
            // The child's frame is the joint frame rotated about the axis: the axis is fixed in it.
            let r = child.rotation();
            let axis_w = *r * to_vector(&self.axis[d]);
            let effort = axis_w * tau_d as f32;
            let slides = self.slides[d];
            let at = child.center_of_mass();
            if let Some(b) = bodies.get_mut(self.child[d]) {
                if slides {
                    b.add_force(effort, true);
                } else {
                    b.add_torque(effort, true);
                }
            }
            if let Some(b) = bodies.get_mut(self.parent[d])
                && b.is_dynamic()
            {
                // The reaction on the parent: a slide's at the same point, so the pair
                // exerts no moment on the rest of the tree.
                if slides {
                    b.add_force_at_point(-effort, at, true);
                } else {
                    b.add_torque(-effort, true);
                }
            }
        }
        world.step();
        self.read(world);
    }

    fn read(&mut self, world: &SimWorld) {
        for (d, &h) in self.handles.iter().enumerate() {
            if let Some((mb, link_id)) = world.physics.multibody_joints.get(h)
                && let Some(link) = mb.link(link_id)
            {
                // Coordinates are linear (x, y, z) then angular: a slide's is x, a turn's
                // is the rotation about x.
                self.q[d] = f64::from(link.joint.coords()[if self.slides[d] { 0 } else { 3 }]);
                self.qd[d] = mb
                    .joint_velocity(link)
                    .get(0)
                    .map_or(0.0, |&v| f64::from(v));
            }
        }
    }
}
