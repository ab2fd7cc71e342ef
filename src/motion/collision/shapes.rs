//! Exact collision checking with parry3d: the robot's URDF collision shapes against the
//! planning scene's obstacles and against each other (non-adjacent links only), for a chain of
//! active joints with every other joint held still.

use nalgebra::Isometry3;
use parry3d::math::{Pose, Rot3, Vector};
use parry3d::query::intersection_test;
use parry3d::shape::SharedShape;

use crate::model::{DofId, Geometry, LinkId, RobotModel};
use crate::motion::collision::scene::{ObstacleShape, PlanningScene};
use crate::motion::planning::space::Validity;

/// nalgebra isometry to parry pose (f32).
fn to_pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rot3::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

/// parry's cylinders and capsules stand along y; URDF's along z.
fn z_up() -> Isometry3<f64> {
    Isometry3::rotation(nalgebra::Vector3::x() * std::f64::consts::FRAC_PI_2)
}

/// Whether two placed shapes overlap. A pair parry cannot test counts as colliding (safe).
fn intersects(p1: &Pose, s1: &SharedShape, p2: &Pose, s2: &SharedShape) -> bool {
    intersection_test(p1, s1.as_ref(), p2, s2.as_ref()).map_or(true, |r| r.intersecting)
}

struct LinkShape {
    link: LinkId,
    origin: Isometry3<f64>,
    shape: SharedShape,
    moving: bool,
    /// Bounding sphere in the shape's frame: centre and radius (broad phase).
    bound: (nalgebra::Vector3<f64>, f64),
}

fn bounding(shape: &SharedShape) -> (nalgebra::Vector3<f64>, f64) {
    let b = shape.compute_local_bounding_sphere();
    let c = b.center();
    (
        nalgebra::Vector3::new(f64::from(c.x), f64::from(c.y), f64::from(c.z)),
        f64::from(b.radius()),
    )
}

/// An obstacle placed in the world, with its bounding sphere.
struct Placed {
    name: String,
    pose: Pose,
    center: nalgebra::Point3<f64>,
    radius: f64,
    shape: SharedShape,
}

/// A parry3d collision checker for one chain of active joints of a robot in a scene.
pub struct ShapeChecker {
    model: RobotModel,
    base_pose: Isometry3<f64>,
    active: Vec<DofId>,
    q_fixed: Vec<f64>,
    shapes: Vec<LinkShape>,
    obstacles: Vec<Placed>,
    self_pairs: Vec<(usize, usize)>,
    /// Per active joint, an upper bound on the distance from its axis of any point of a shape
    /// it moves (for the certified motion check).
    reach: Vec<f64>,
}

fn geometry_shape(g: &Geometry) -> (SharedShape, Isometry3<f64>) {
    match g {
        Geometry::Box { half_extents: h } => (
            SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
            Isometry3::identity(),
        ),
        Geometry::Sphere { radius } => (SharedShape::ball(*radius as f32), Isometry3::identity()),
        Geometry::Cylinder { radius, length } => (
            SharedShape::cylinder((*length / 2.0) as f32, *radius as f32),
            z_up(),
        ),
        Geometry::Capsule { radius, length } => (
            SharedShape::capsule_z((*length / 2.0) as f32, *radius as f32),
            Isometry3::identity(),
        ),
    }
}

impl ShapeChecker {
    /// A checker for `active` DOFs of `model` (root at `base_pose` in the world), the other
    /// DOFs held at `q_fixed`, among `scene`'s obstacles. Link pairs that touch at `q_fixed`
    /// are never checked against each other (an allowed-collision matrix, as MoveIt's setup
    /// assistant computes from a default posture), nor are adjacent links or links whose
    /// relative pose no active joint changes.
    pub fn new(
        model: &RobotModel,
        base_pose: Isometry3<f64>,
        active: &[DofId],
        q_fixed: &[f64],
        scene: &PlanningScene,
    ) -> Result<Self, String> {
        // Which links move: the subtrees of the active joints.
        let mut moving = vec![false; model.links.len()];
        for &d in active {
            for l in model.subtree(model.dof_joint(d).child) {
                moving[l] = true;
            }
        }
        let mut shapes = Vec::new();
        for (li, link) in model.links.iter().enumerate() {
            for c in &link.collisions {
                let (shape, fix) = geometry_shape(&c.geometry);
                shapes.push(LinkShape {
                    link: li,
                    origin: c.origin * fix,
                    bound: bounding(&shape),
                    shape,
                    moving: moving[li],
                });
            }
        }
        let mut obstacles = Vec::new();
        for o in &scene.obstacles {
            let (shape, fix) = match &o.shape {
                ObstacleShape::Box { half_extents: h } => (
                    SharedShape::cuboid(h[0] as f32, h[1] as f32, h[2] as f32),
                    Isometry3::identity(),
                ),
                ObstacleShape::Sphere { radius } => {
                    (SharedShape::ball(*radius as f32), Isometry3::identity())
                }
                ObstacleShape::Cylinder { radius, height } => (
                    SharedShape::cylinder((*height / 2.0) as f32, *radius as f32),
                    z_up(),
                ),
                ObstacleShape::ConvexHull { points } => {
                    let v: Vec<_> = points
                        .iter()
                        .map(|p| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
                        .collect();
                    let hull = SharedShape::convex_hull(&v).ok_or_else(|| {
                        format!("obstacle '{}': its points span no volume", o.name)
                    })?;
                    (hull, Isometry3::identity())
                }
                ObstacleShape::Mesh {
                    vertices,
                    triangles,
                } => {
                    let v = vertices
                        .iter()
                        .map(|p| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
                        .collect();
                    let mesh = SharedShape::trimesh(v, triangles.clone())
                        .map_err(|e| format!("obstacle '{}': {e}", o.name))?;
                    (mesh, Isometry3::identity())
                }
            };
            let iso = o.pose() * fix;
            let (c, r) = bounding(&shape);
            obstacles.push(Placed {
                name: o.name.clone(),
                pose: to_pose(&iso),
                center: iso * nalgebra::Point3::from(c),
                radius: r,
                shape,
            });
        }
        // The active joints between a link and the root.
        let chain_of = |mut l: LinkId| {
            let mut out = Vec::new();
            while let Some(j) = model.links[l].parent_joint {
                if let Some(d) = model.joints[j].dof
                    && active.contains(&d)
                {
                    out.push(d);
                }
                l = model.joints[j].parent;
            }
            out
        };
        let adjacent = |a: LinkId, b: LinkId| {
            let pa = model.links[a].parent_joint.map(|j| model.joints[j].parent);
            let pb = model.links[b].parent_joint.map(|j| model.joints[j].parent);
            pa == Some(b) || pb == Some(a) || (pa.is_some() && pa == pb)
        };
        let mut checker = Self {
            model: model.clone(),
            base_pose,
            active: active.to_vec(),
            q_fixed: q_fixed.to_vec(),
            shapes,
            obstacles,
            self_pairs: Vec::new(),
            reach: vec![0.0; active.len()],
        };
        for sh in checker.shapes.iter().filter(|s| s.moving) {
            let mut acc = (sh.origin * nalgebra::Point3::from(sh.bound.0))
                .coords
                .norm()
                + sh.bound.1;
            let mut l = sh.link;
            while let Some(j) = model.links[l].parent_joint {
                let joint = &model.joints[j];
                if let Some(k) = joint.dof.and_then(|d| active.iter().position(|&a| a == d)) {
                    checker.reach[k] = checker.reach[k].max(acc);
                }
                acc += joint.origin.translation.vector.norm();
                l = joint.parent;
            }
        }
        let poses = checker.poses_full(q_fixed);
        for i in 0..checker.shapes.len() {
            for j in i + 1..checker.shapes.len() {
                let (a, b) = (&checker.shapes[i], &checker.shapes[j]);
                if a.link == b.link || !(a.moving || b.moving) || adjacent(a.link, b.link) {
                    continue;
                }
                if chain_of(a.link) == chain_of(b.link) {
                    continue;
                }
                let touching = intersects(&poses[i], &a.shape, &poses[j], &b.shape);
                if !touching {
                    checker.self_pairs.push((i, j));
                }
            }
        }
        Ok(checker)
    }

    /// Number of link pairs checked for self-collision.
    pub fn self_pair_count(&self) -> usize {
        self.self_pairs.len()
    }

    fn full_q(&self, q: &[f64]) -> Vec<f64> {
        let mut full = self.q_fixed.clone();
        for (&d, &v) in self.active.iter().zip(q) {
            full[d] = v;
        }
        full
    }

    fn poses_full(&self, q_full: &[f64]) -> Vec<Pose> {
        self.placed(q_full).into_iter().map(|(p, _)| p).collect()
    }

    /// Each shape's pose and bounding-sphere centre in the world.
    fn placed(&self, q_full: &[f64]) -> Vec<(Pose, nalgebra::Point3<f64>)> {
        let links = self.model.link_poses(q_full);
        self.shapes
            .iter()
            .map(|s| {
                let iso = self.base_pose * links[s.link] * s.origin;
                (to_pose(&iso), iso * nalgebra::Point3::from(s.bound.0))
            })
            .collect()
    }

    fn collisions(&self, q: &[f64], first_only: bool) -> Vec<String> {
        let placed = self.placed(&self.full_q(q));
        let mut out = Vec::new();
        let hit = intersects;
        let apart = |c1: &nalgebra::Point3<f64>, r1: f64, c2: &nalgebra::Point3<f64>, r2: f64| {
            (c1 - c2).norm_squared() > (r1 + r2) * (r1 + r2)
        };
        for (i, s) in self.shapes.iter().enumerate() {
            if !s.moving {
                continue;
            }
            for o in &self.obstacles {
                if apart(&placed[i].1, s.bound.1, &o.center, o.radius) {
                    continue;
                }
                if hit(&placed[i].0, &s.shape, &o.pose, &o.shape) {
                    out.push(format!(
                        "link '{}' collides with obstacle '{}'",
                        self.model.links[s.link].name, o.name
                    ));
                    if first_only {
                        return out;
                    }
                }
            }
        }
        for &(i, j) in &self.self_pairs {
            let (a, b) = (&self.shapes[i], &self.shapes[j]);
            if apart(&placed[i].1, a.bound.1, &placed[j].1, b.bound.1) {
                continue;
            }
            if hit(&placed[i].0, &a.shape, &placed[j].0, &b.shape) {
                out.push(format!(
                    "link '{}' collides with link '{}'",
                    self.model.links[a.link].name, self.model.links[b.link].name
                ));
                if first_only {
                    return out;
                }
            }
        }
        out
    }
}

impl Validity for ShapeChecker {
    fn dim(&self) -> usize {
        self.active.len()
    }

    fn is_valid(&self, q: &[f64]) -> bool {
        self.active.iter().zip(q).all(|(&d, &v)| {
            let l = self.model.dof_joint(d).limit;
            v >= l.lower && v <= l.upper
        }) && self.collisions(q, true).is_empty()
    }

    fn clearance(&self, q: &[f64]) -> Option<f64> {
        let placed = self.placed(&self.full_q(q));
        let mut best = f64::INFINITY;
        let dist = |p1: &Pose, s1: &SharedShape, p2: &Pose, s2: &SharedShape| {
            // Less a micrometre for the f32 rounding of poses.
            parry3d::query::distance(p1, s1.as_ref(), p2, s2.as_ref())
                .map_or(0.0, |d| f64::from(d.distance) - 1e-6)
        };
        for (i, s) in self.shapes.iter().enumerate() {
            if !s.moving {
                continue;
            }
            for o in &self.obstacles {
                // The bounding spheres' gap is a lower bound; compute exactly only if it matters.
                let lower = (placed[i].1 - o.center).norm() - s.bound.1 - o.radius;
                if lower >= best {
                    continue;
                }
                best = best.min(lower.max(dist(&placed[i].0, &s.shape, &o.pose, &o.shape)));
            }
        }
        for &(i, j) in &self.self_pairs {
            let (a, b) = (&self.shapes[i], &self.shapes[j]);
            let lower = ((placed[i].1 - placed[j].1).norm() - a.bound.1 - b.bound.1) / 2.0;
            if lower >= best {
                continue;
            }
            let d = dist(&placed[i].0, &a.shape, &placed[j].0, &b.shape) / 2.0;
            best = best.min(lower.max(d));
        }
        Some(best)
    }

    fn sweep_bound(&self, dq: &[f64]) -> Option<f64> {
        Some(dq.iter().zip(&self.reach).map(|(d, r)| d.abs() * r).sum())
    }

    fn explain(&self, q: &[f64]) -> Vec<String> {
        let mut out: Vec<String> = self
            .active
            .iter()
            .zip(q)
            .filter_map(|(&d, &v)| {
                let j = self.model.dof_joint(d);
                (!j.limit.contains(v)).then(|| {
                    format!(
                        "{} at {v:.4} rad is outside its limits [{:.4}, {:.4}]",
                        j.name, j.limit.lower, j.limit.upper
                    )
                })
            })
            .collect();
        out.extend(self.collisions(q, false));
        out
    }
}
