//! The rapier world: floor, table and objects from the task's scene, and the robot's links as
//! rigid bodies. Links joined by fixed joints share one body (a "group"); each movable joint
//! starts a new group. The robot's colliders touch the task's objects only: robot-table and
//! robot-robot contacts are not simulated (see docs/simulated.md).

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use super::convert::{from_pose, to_mat3, to_pose, to_vector};
use crate::model::{Geometry, JointId, JointKind, LinkId, RobotModel, ShapeInstance};
use crate::task::{Scene, ShapeSpec};

const ROBOT: Group = Group::GROUP_1;
const STATIC: Group = Group::GROUP_2;
const OBJECT: Group = Group::GROUP_3;

/// Links welded together by fixed joints, simulated as one rigid body.
#[derive(Debug, Clone)]
pub struct BodyGroup {
    /// The group's first link; its frame is the body frame.
    pub root_link: LinkId,
    /// The rapier body.
    pub body: RigidBodyHandle,
    /// The group holding the parent of `root_link` (`None` for the robot's base).
    pub parent_group: Option<usize>,
    /// The movable joint above `root_link` (`None` for the base).
    pub joint: Option<JointId>,
}

/// Whether the robot's links are posed from outside or simulated by rapier.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkBodies {
    /// Kinematic bodies posed from joint states computed elsewhere.
    Kinematic,
    /// Dynamic bodies (to be joined in a multibody).
    Dynamic,
}

/// The rapier world of one run.
pub struct SimWorld {
    /// rapier's world.
    pub physics: PhysicsWorld,
    /// The robot's body groups; `groups[0]` is the base.
    pub groups: Vec<BodyGroup>,
    /// Group of each link.
    pub link_group: Vec<usize>,
    /// Pose of each link in its group's body frame.
    pub link_in_group: Vec<Isometry3<f64>>,
    /// Where the robot's base stands.
    pub base_pose: Isometry3<f64>,
    objects: Vec<(String, RigidBodyHandle)>,
    particles: Vec<RigidBodyHandle>,
    /// The slotted objects' carriages, by object.
    carriages: Vec<(String, Carriage)>,
    /// The objects the experimenter holds in place (posed; the robot passes through them).
    in_place: Vec<RigidBodyHandle>,
}

impl std::fmt::Debug for SimWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimWorld")
            .field("groups", &self.groups.len())
            .field("objects", &self.objects)
            .finish()
    }
}

/// What a scene object (or a particle) collides with: everything.
fn object_groups() -> InteractionGroups {
    InteractionGroups::new(OBJECT, Group::ALL, InteractionTestMode::And)
}

/// How near a link must come to an object to touch it (m): a finger driven into an object
/// stops within the solver's slop of its surface, well inside this.
pub const TOUCH_DISTANCE_M: f64 = 0.001;

/// The walls and base of an open container: 24 slabs around the axis and a disc, in the
/// object's frame (its centre at the origin, z up).
fn container_parts(radius: f64, height: f64, wall: f64) -> Vec<(Pose, SharedShape)> {
    const SLABS: usize = 24;
    let half_side = radius * (std::f64::consts::PI / SLABS as f64).tan() + wall / 2.0;
    let mut parts: Vec<(Pose, SharedShape)> = (0..SLABS)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / SLABS as f64;
            let r = radius - wall / 2.0;
            let pose = Isometry3::from_parts(
                nalgebra::Translation3::new(r * a.cos(), r * a.sin(), 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a),
            );
            (
                to_pose(&pose),
                SharedShape::cuboid((wall / 2.0) as f32, half_side as f32, (height / 2.0) as f32),
            )
        })
        .collect();
    let base = Isometry3::from_parts(
        nalgebra::Translation3::new(0.0, 0.0, -height / 2.0 + wall / 2.0),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
    );
    parts.push((
        to_pose(&base),
        SharedShape::cylinder((wall / 2.0) as f32, (radius - wall) as f32),
    ));
    parts
}

/// The base and four walls of an open box of outer half extents `h`, walls `wall` thick, in the
/// object's frame.
fn tray_parts(h: [f64; 3], wall: f64) -> Vec<(Pose, SharedShape)> {
    let cuboid = |c: [f64; 3], half: [f64; 3]| {
        (
            to_pose(&Isometry3::translation(c[0], c[1], c[2])),
            SharedShape::cuboid(half[0] as f32, half[1] as f32, half[2] as f32),
        )
    };
    let w = wall / 2.0;
    vec![
        cuboid([0.0, 0.0, -h[2] + w], [h[0], h[1], w]),
        cuboid([h[0] - w, 0.0, 0.0], [w, h[1], h[2]]),
        cuboid([-h[0] + w, 0.0, 0.0], [w, h[1], h[2]]),
        cuboid([0.0, h[1] - w, 0.0], [h[0] - wall, w, h[2]]),
        cuboid([0.0, -h[1] + w, 0.0], [h[0] - wall, w, h[2]]),
    ]
}

/// A box of half extents `h` with a slot of half sizes `slot` cut into its top, `cut` deep: four
/// blocks round the slot and one under it, in the object's frame.
fn slotted_parts(h: [f64; 3], slot: [f64; 2], cut: f64) -> Vec<(Pose, SharedShape)> {
    let cuboid = |c: [f64; 3], half: [f64; 3]| {
        (
            to_pose(&Isometry3::translation(c[0], c[1], c[2])),
            SharedShape::cuboid(half[0] as f32, half[1] as f32, half[2] as f32),
        )
    };
    let (sx, sy) = (slot[0], slot[1]);
    let wx = (h[0] - sx) / 2.0;
    let wy = (h[1] - sy) / 2.0;
    let below = (2.0 * h[2] - cut) / 2.0;
    vec![
        cuboid([sx + wx, 0.0, 0.0], [wx, h[1], h[2]]),
        cuboid([-sx - wx, 0.0, 0.0], [wx, h[1], h[2]]),
        cuboid([0.0, sy + wy, 0.0], [sx, wy, h[2]]),
        cuboid([0.0, -sy - wy, 0.0], [sx, wy, h[2]]),
        cuboid([0.0, 0.0, -h[2] + below], [sx, sy, below]),
    ]
}

/// A slotted object's carriage: its body, its slide's joint and where it latches (m down).
#[derive(Debug, Clone, Copy)]
struct Carriage {
    body: RigidBodyHandle,
    joint: ImpulseJointHandle,
    /// The parent's body.
    parent: RigidBodyHandle,
    /// How far down it latches (0: never), and how far it can go.
    latch: f64,
    travel: f64,
    latched: bool,
}

/// The carriage's spring: stiffness (N/m) and damping (N s/m), as forces (rapier's
/// force-based motor model; its default scales them by the carriage's 50 g, which a slice of
/// bread dropped in pushed past the latch): it holds up a slice of bread (50 g sags it 1 mm)
/// and gives way to a hand, which latches it pressing about 18 N.
const CARRIAGE_STIFFNESS: f32 = 500.0;
const CARRIAGE_DAMPING: f32 = 20.0;
/// The carriage plate's thickness (m) and its clearance in the slot on each side (m).
const CARRIAGE_THICKNESS_M: f64 = 0.01;
const CARRIAGE_CLEARANCE_M: f64 = 0.002;

fn shape_collider(shape: &ShapeInstance, in_body: &Isometry3<f64>) -> ColliderBuilder {
    let pose = in_body * shape.origin;
    let (builder, pose) = match &shape.geometry {
        Geometry::Box { half_extents: h } => (
            ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32),
            pose,
        ),
        // parry's cylinders run along y; URDF's along z.
        Geometry::Cylinder { radius, length } => (
            ColliderBuilder::cylinder((*length / 2.0) as f32, *radius as f32),
            pose * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
        ),
        Geometry::Capsule { radius, length } => (
            ColliderBuilder::capsule_z((*length / 2.0) as f32, *radius as f32),
            pose,
        ),
        Geometry::Sphere { radius } => (ColliderBuilder::ball(*radius as f32), pose),
    };
    builder.position(to_pose(&pose))
}

/// The carriage of the slotted object `parent` (at `pose`, outer half extents `h`, slot `slot`):
/// a plate `depth` below the top on a vertical slide of `travel`, sprung up, latching at
/// `latch`.
#[allow(clippy::too_many_arguments)]
fn add_carriage(
    physics: &mut PhysicsWorld,
    parent: RigidBodyHandle,
    pose: &Isometry3<f64>,
    h: [f64; 3],
    slot: [f64; 2],
    depth: f64,
    travel: f64,
    latch: f64,
) -> Carriage {
    let at = h[2] - depth - CARRIAGE_THICKNESS_M / 2.0;
    let body = physics.bodies.insert(
        RigidBodyBuilder::dynamic().pose(to_pose(&(pose * Isometry3::translation(0.0, 0.0, at)))),
    );
    let c = ColliderBuilder::cuboid(
        (slot[0] - CARRIAGE_CLEARANCE_M) as f32,
        (slot[1] - CARRIAGE_CLEARANCE_M) as f32,
        (CARRIAGE_THICKNESS_M / 2.0) as f32,
    )
    .mass(0.05)
    .friction(0.8)
    .collision_groups(object_groups());
    physics
        .colliders
        .insert_with_parent(c, body, &mut physics.bodies);
    // The slide's axis is the parent's -z: the joint's coordinate is how far it went down.
    let joint = PrismaticJointBuilder::new(-Vector::Z)
        .local_anchor1(Vector::new(0.0, 0.0, at as f32))
        .local_anchor2(Vector::ZERO)
        .limits([0.0, travel as f32])
        .motor_position(0.0, CARRIAGE_STIFFNESS, CARRIAGE_DAMPING)
        .motor_model(MotorModel::ForceBased)
        .contacts_enabled(false);
    let joint = physics.impulse_joints.insert(parent, body, joint, true);
    Carriage {
        body,
        joint,
        parent,
        latch,
        travel,
        latched: false,
    }
}

impl SimWorld {
    /// Builds the world: gravity, the solver settings, the scene (objects shifted by up to their
    /// `jitter`, drawn from `rng`) and the robot at `q0`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        model: &RobotModel,
        base_pose: Isometry3<f64>,
        q0: &[f64],
        scene: &Scene,
        bodies: LinkBodies,
        gravity: f64,
        dt: f64,
        solver_iterations: usize,
        contact_prediction_m: f64,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let mut physics = PhysicsWorld::new();
        physics.gravity = rapier3d::math::Vector::new(0.0, 0.0, -gravity as f32);
        physics.integration_parameters.dt = dt as f32;
        physics.integration_parameters.num_solver_iterations = solver_iterations;
        // At rapier's length unit of 1 m, the prediction distance is in metres.
        physics
            .integration_parameters
            .normalized_prediction_distance = contact_prediction_m as f32;

        let statics = InteractionGroups::new(STATIC, OBJECT, InteractionTestMode::And);
        let floor = physics.bodies.insert(
            RigidBodyBuilder::fixed().translation(rapier3d::math::Vector::new(0.0, 0.0, -0.05)),
        );
        let c = ColliderBuilder::cuboid(10.0, 10.0, 0.05)
            .collision_groups(statics)
            .friction(0.8);
        physics
            .colliders
            .insert_with_parent(c, floor, &mut physics.bodies);
        if let Some(t) = &scene.table {
            let body = physics.bodies.insert(RigidBodyBuilder::fixed().translation(
                rapier3d::math::Vector::new(
                    t.center[0] as f32,
                    t.center[1] as f32,
                    t.center[2] as f32,
                ),
            ));
            let h = t.half_extents;
            let c = ColliderBuilder::cuboid(h[0] as f32, h[1] as f32, h[2] as f32)
                .collision_groups(statics)
                .friction(0.7);
            physics
                .colliders
                .insert_with_parent(c, body, &mut physics.bodies);
        }
        let mut objects = Vec::new();
        let mut carriages = Vec::new();
        // With a placement, every object anywhere in its area, apart (the scene was validated;
        // a placement that finds no room leaves the objects where they stand).
        let placed: Option<Vec<[f64; 2]>> = scene.placement.as_ref().and_then(|p| {
            let names: Vec<&str> = scene.objects.iter().map(|o| o.name.as_str()).collect();
            let radii: Vec<f64> = scene.objects.iter().map(|o| o.footprint_radius()).collect();
            p.draw(&names, &radii, scene.table.as_ref(), rng)
                .map_err(|e| tracing::warn!("{e}"))
                .ok()
        });
        for (i, o) in scene.objects.iter().enumerate() {
            let p = o.position;
            let (x, y) = match &placed {
                Some(at) => (at[i][0], at[i][1]),
                None if o.jitter > 0.0 => (
                    p[0] + rng.random_range(-o.jitter..=o.jitter),
                    p[1] + rng.random_range(-o.jitter..=o.jitter),
                ),
                None => (p[0], p[1]),
            };
            let pose = crate::model::isometry_from_xyz_rpy([x, y, p[2]], o.rpy);
            // Objects and particles may sleep (rapier's default: an island at rest for 2 s): a
            // hand, a held object or the experimenter moving one wakes what it touches, so a
            // table at rest costs nothing while the robot walks.
            let body = physics
                .bodies
                .insert(RigidBodyBuilder::dynamic().pose(to_pose(&pose)));
            let builder = match &o.shape {
                ShapeSpec::Box { half_extents: h } => {
                    ColliderBuilder::cuboid(h[0] as f32, h[1] as f32, h[2] as f32)
                }
                ShapeSpec::Cylinder { radius, height } => {
                    ColliderBuilder::cylinder((*height / 2.0) as f32, *radius as f32).rotation(
                        rapier3d::math::Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0),
                    )
                }
                ShapeSpec::Sphere { radius } => ColliderBuilder::ball(*radius as f32),
                ShapeSpec::Container {
                    radius,
                    height,
                    wall,
                } => ColliderBuilder::compound(container_parts(*radius, *height, *wall)),
                ShapeSpec::Tray { half_extents, wall } => {
                    ColliderBuilder::compound(tray_parts(*half_extents, *wall))
                }
                ShapeSpec::Slotted {
                    half_extents,
                    slot,
                    depth,
                    travel,
                    ..
                } => ColliderBuilder::compound(slotted_parts(
                    *half_extents,
                    *slot,
                    depth + travel + CARRIAGE_THICKNESS_M,
                )),
            };
            let c = builder
                .mass(o.mass as f32)
                .friction(0.8)
                .collision_groups(object_groups());
            physics
                .colliders
                .insert_with_parent(c, body, &mut physics.bodies);
            objects.push((o.name.clone(), body));
            if let ShapeSpec::Slotted {
                half_extents: h,
                slot,
                depth,
                travel,
                latch,
            } = &o.shape
            {
                carriages.push((
                    o.name.clone(),
                    add_carriage(
                        &mut physics,
                        body,
                        &pose,
                        *h,
                        *slot,
                        *depth,
                        *travel,
                        *latch,
                    ),
                ));
            }
        }
        // Particles where their container stands.
        let mut particles = Vec::new();
        for f in &scene.particles {
            // The scene was validated: every fill is in a container it fits.
            let Some((_, h)) = objects.iter().find(|(n, _)| *n == f.inside) else {
                continue;
            };
            let container = from_pose(physics.bodies[*h].position());
            for p in f.start_in(scene).unwrap_or_default() {
                let at = container * nalgebra::Point3::from(p);
                let body = physics.bodies.insert(
                    RigidBodyBuilder::dynamic()
                        .translation(to_vector(&at.coords))
                        .ccd_enabled(true),
                );
                let c = ColliderBuilder::ball(f.radius as f32)
                    .mass(f.mass as f32)
                    .friction(0.3)
                    .collision_groups(object_groups());
                physics
                    .colliders
                    .insert_with_parent(c, body, &mut physics.bodies);
                particles.push(body);
            }
        }

        // The robot: one body per group of welded links.
        let n = model.links.len();
        let mut link_group = vec![usize::MAX; n];
        let mut link_in_group = vec![Isometry3::identity(); n];
        let mut groups: Vec<BodyGroup> = Vec::new();
        let poses = model.link_poses(q0);
        let robot_groups = InteractionGroups::new(ROBOT, OBJECT, InteractionTestMode::And);
        for &l in &model.order {
            let parent_joint = model.links[l].parent_joint;
            let starts_group = match parent_joint {
                None => true,
                Some(j) => model.joints[j].kind != JointKind::Fixed,
            };
            if starts_group {
                let world = base_pose * poses[l];
                let builder = if parent_joint.is_none() {
                    match bodies {
                        // Kinematic, so that a walking pelvis can be moved (`set_base_pose`).
                        LinkBodies::Kinematic => RigidBodyBuilder::kinematic_position_based(),
                        LinkBodies::Dynamic => RigidBodyBuilder::fixed(),
                    }
                } else {
                    match bodies {
                        LinkBodies::Kinematic => RigidBodyBuilder::kinematic_position_based(),
                        LinkBodies::Dynamic => RigidBodyBuilder::dynamic(),
                    }
                }
                .pose(to_pose(&world))
                .can_sleep(false);
                let body = physics.bodies.insert(builder);
                let parent_group = parent_joint.map(|j| link_group[model.joints[j].parent]);
                link_group[l] = groups.len();
                groups.push(BodyGroup {
                    root_link: l,
                    body,
                    parent_group,
                    joint: parent_joint,
                });
            } else {
                let j = &model.joints[parent_joint.expect("not the root")];
                link_group[l] = link_group[j.parent];
                link_in_group[l] = link_in_group[j.parent] * j.origin;
            }
        }
        // Colliders and mass properties per group.
        for (gi, g) in groups.iter().enumerate() {
            let mut mprops = MassProperties::default();
            for (l, link) in model.links.iter().enumerate() {
                if link_group[l] != gi {
                    continue;
                }
                let in_group = link_in_group[l];
                for s in &link.collisions {
                    let c = shape_collider(s, &in_group)
                        .density(0.0)
                        .friction(1.0)
                        .collision_groups(robot_groups)
                        .user_data(l as u128 + 1);
                    physics
                        .colliders
                        .insert_with_parent(c, g.body, &mut physics.bodies);
                }
                let i = &link.inertial;
                if i.mass > 0.0 {
                    mprops += MassProperties::with_inertia_matrix(
                        to_vector(&i.com),
                        i.mass as f32,
                        to_mat3(&i.inertia),
                    )
                    .transform_by(&to_pose(&in_group));
                }
            }
            if bodies == LinkBodies::Dynamic && g.parent_group.is_some() {
                if mprops.mass() < 1e-6 {
                    // A massless moving group would make the multibody singular.
                    mprops = MassProperties::new(
                        rapier3d::math::Vector::ZERO,
                        1e-4,
                        rapier3d::math::Vector::splat(1e-8),
                    );
                }
                if let Some(b) = physics.bodies.get_mut(g.body) {
                    b.set_additional_mass_properties(mprops, true);
                }
            }
        }
        Self {
            physics,
            groups,
            link_group,
            link_in_group,
            base_pose,
            objects,
            particles,
            carriages,
            in_place: Vec::new(),
        }
    }

    /// How far each slotted object's carriage has slid down (m, 0 raised), by object.
    pub fn slide(&self, name: &str) -> Option<f64> {
        let (_, c) = self.carriages.iter().find(|(n, _)| n == name)?;
        let parent = from_pose(self.physics.bodies.get(c.parent)?.position());
        let at = from_pose(self.physics.bodies.get(c.body)?.position());
        let raised = self
            .physics
            .impulse_joints
            .get(c.joint)?
            .data
            .local_anchor1();
        let rel = parent.inverse() * at;
        Some((f64::from(raised.z) - rel.translation.vector.z).max(0.0))
    }

    /// Latches each carriage pushed down past its latch: its spring then holds it down.
    fn latch_carriages(&mut self) {
        let pushed: Vec<usize> = (0..self.carriages.len())
            .filter(|&i| {
                let (name, c) = &self.carriages[i];
                !c.latched && c.latch > 0.0 && self.slide(name).is_some_and(|d| d >= c.latch)
            })
            .collect();
        for i in pushed {
            let c = &mut self.carriages[i].1;
            c.latched = true;
            if let Some(j) = self.physics.impulse_joints.get_mut(c.joint, true) {
                j.data.set_motor_position(
                    JointAxis::LinX,
                    c.travel as f32,
                    CARRIAGE_STIFFNESS,
                    CARRIAGE_DAMPING,
                );
            }
        }
    }

    /// Where every particle is (world frame).
    pub fn particle_positions(&self) -> Vec<nalgebra::Point3<f64>> {
        self.particles
            .iter()
            .filter_map(|h| self.physics.bodies.get(*h))
            .map(|b| nalgebra::Point3::from(from_pose(b.position()).translation.vector))
            .collect()
    }

    /// Moves the robot's base (its root link) for the next step: a kinematic pelvis.
    pub fn set_base_pose(&mut self, pose: Isometry3<f64>) {
        self.base_pose = pose;
        if let Some(b) = self.physics.bodies.get_mut(self.groups[0].body) {
            b.set_next_kinematic_position(to_pose(&pose));
        }
    }

    /// Poses the kinematic link bodies for the next step from link poses in the base frame.
    pub fn pose_kinematic_links(&mut self, link_poses: &[Isometry3<f64>]) {
        for g in &self.groups[1..] {
            let world = self.base_pose * link_poses[g.root_link];
            if let Some(b) = self.physics.bodies.get_mut(g.body) {
                b.set_next_kinematic_position(to_pose(&world));
            }
        }
    }

    /// Steps rapier once.
    pub fn step(&mut self) {
        self.physics.step();
        if !self.carriages.is_empty() {
            self.latch_carriages();
        }
    }

    /// The pose of a scene object in the world.
    pub fn object_pose(&self, name: &str) -> Option<Isometry3<f64>> {
        let (_, h) = self.objects.iter().find(|(n, _)| n == name)?;
        self.physics.bodies.get(*h).map(|b| from_pose(b.position()))
    }

    /// Shifts the scene object `name` by `by` (world frame), with the particles inside the
    /// upright cylinder of `radius` and `height` around it, and wakes them: the experimenter's
    /// move. `None` if there is no such object.
    pub fn shift_object(
        &mut self,
        name: &str,
        by: &Vector3<f64>,
        (radius, height): (f64, f64),
    ) -> Option<()> {
        let (_, h) = self.objects.iter().find(|(n, _)| n == name)?;
        let pose = from_pose(self.physics.bodies.get(*h)?.position());
        let inv = pose.inverse();
        let inside: Vec<RigidBodyHandle> = self
            .particles
            .iter()
            .copied()
            .filter(|p| {
                let at = from_pose(self.physics.bodies[*p].position())
                    .translation
                    .vector;
                let l = inv * nalgebra::Point3::from(at);
                l.x.hypot(l.y) <= radius && l.z.abs() <= height / 2.0 + 0.01
            })
            .collect();
        for b in std::iter::once(*h).chain(inside) {
            let body = self.physics.bodies.get_mut(b)?;
            let t = from_pose(body.position()).translation.vector + by;
            body.set_translation(to_vector(&t), true);
        }
        Some(())
    }

    /// Makes a scene object kinematic (held: posed from outside) or dynamic again (released,
    /// at rest). `None` if there is no such object.
    pub fn set_object_held(&mut self, name: &str, held: bool) -> Option<()> {
        let (_, h) = self.objects.iter().find(|(n, _)| n == name)?;
        let b = self.physics.bodies.get_mut(*h)?;
        if held {
            b.set_body_type(RigidBodyType::KinematicPositionBased, true);
        } else {
            b.set_body_type(RigidBodyType::Dynamic, true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
        Some(())
    }

    /// Holds `name` in place for the experimenter (`true`: kinematic and posed, and the robot's
    /// links pass through it, a touch still measured by distance in [`Self::link_contacts`]),
    /// or gives it back to the simulation (`false`). `None` if there is no such object.
    ///
    /// **Simplification.** The experimenter's hand holds the object rigidly where it is put
    /// and gives way to the robot: the robot cannot push it, and nothing the robot does moves
    /// it until a hand grasps it or it is let go. (The contact solver is kept out of it:
    /// rapier does not refresh the contact of a posed body with a link of the robot's
    /// multibody, whose stale contact stopped the jaws short of the ball.)
    pub fn set_held_in_place(&mut self, name: &str, held: bool) -> Option<()> {
        let (_, h) = self.objects.iter().find(|(n, _)| n == name)?;
        let h = *h;
        self.set_object_held(name, held)?;
        let groups = if held {
            InteractionGroups::new(
                OBJECT,
                Group::ALL.difference(ROBOT),
                InteractionTestMode::And,
            )
        } else {
            object_groups()
        };
        let colliders: Vec<_> = self.physics.bodies.get(h)?.colliders().to_vec();
        for c in colliders {
            if let Some(c) = self.physics.colliders.get_mut(c) {
                c.set_collision_groups(groups);
            }
        }
        self.in_place.retain(|&x| x != h);
        if held {
            self.in_place.push(h);
        }
        Some(())
    }

    /// Puts a held (kinematic) object at `pose` at once, as a hand carries it between two
    /// steps: it does not sweep through what lies between (a posed move of the next step would
    /// give it the velocity to get there, and fling what it meets).
    pub fn place_held_object(&mut self, name: &str, pose: &Isometry3<f64>) {
        if let Some((_, h)) = self.objects.iter().find(|(n, _)| n == name)
            && let Some(b) = self.physics.bodies.get_mut(*h)
        {
            b.set_position(to_pose(pose), true);
            b.set_next_kinematic_position(to_pose(pose));
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
    }

    /// Poses a held (kinematic) object for the next step.
    pub fn pose_held_object(&mut self, name: &str, pose: &Isometry3<f64>) {
        if let Some((_, h)) = self.objects.iter().find(|(n, _)| n == name)
            && let Some(b) = self.physics.bodies.get_mut(*h)
        {
            b.set_next_kinematic_position(to_pose(pose));
        }
    }

    /// The robot's links touching scene objects now (no more than [`TOUCH_DISTANCE_M`] apart
    /// after the last step), as (link, object) pairs, sorted. An object a hand holds is posed,
    /// not simulated against the hand, so its contacts with the hand do not show here; one the
    /// experimenter holds in place does, measured against every link.
    pub fn link_contacts(&self) -> Vec<(LinkId, String)> {
        let c = &self.physics.colliders;
        let mut out: Vec<(LinkId, String)> = Vec::new();
        for pair in self.physics.narrow_phase.contact_pairs() {
            let (Some(a), Some(b)) = (c.get(pair.collider1), c.get(pair.collider2)) else {
                continue;
            };
            let (link, other) = match (a.user_data, b.user_data) {
                (0, 0) => continue,
                (l, 0) => (l, b),
                (0, l) => (l, a),
                _ => continue,
            };
            let Some(body) = other.parent() else { continue };
            let Some((name, _)) = self.objects.iter().find(|(_, h)| *h == body) else {
                continue;
            };
            // The narrow phase keeps pairs within its prediction distance (2 cm) and may
            // recycle their contact points while they move little, so a touch is measured
            // afresh: the shapes' distance at their current poses.
            let touching =
                rapier3d::parry::query::distance(a.position(), a.shape(), b.position(), b.shape())
                    .is_ok_and(|d| f64::from(d.distance) <= TOUCH_DISTANCE_M);
            if touching {
                out.push(((link - 1) as LinkId, name.clone()));
            }
        }
        // The objects held in place have no contacts with the robot: their touches measured
        // against every link near them.
        for &h in &self.in_place {
            let (Some(body), Some((name, _))) = (
                self.physics.bodies.get(h),
                self.objects.iter().find(|(_, o)| *o == h),
            ) else {
                continue;
            };
            for &oc in body.colliders() {
                let Some(o) = c.get(oc) else { continue };
                for (_, l) in c.iter().filter(|(_, l)| l.user_data != 0) {
                    let near = rapier3d::parry::query::distance(
                        o.position(),
                        o.shape(),
                        l.position(),
                        l.shape(),
                    )
                    .is_ok_and(|d| f64::from(d.distance) <= TOUCH_DISTANCE_M);
                    if near {
                        out.push(((l.user_data - 1) as LinkId, name.clone()));
                    }
                }
            }
        }
        out.sort();
        out.dedup();
        out
    }

    /// The scene objects' names.
    pub fn object_names(&self) -> impl Iterator<Item = &str> {
        self.objects.iter().map(|(n, _)| n.as_str())
    }

    /// Number of bodies rapier simulates actively (not asleep).
    pub fn active_bodies(&self) -> usize {
        self.physics.islands.active_bodies().count()
    }
}
