//! The simulated RGB-D camera: colour and depth by ray casting the scene's shapes (analytic
//! ray-box, ray-cylinder and ray-sphere intersections in each shape's frame) through a pinhole, with the depth noise of a structured-light sensor and variation in
//! lighting and colour. A pixel tests only the items whose bounding sphere it may see: on each
//! row, the columns whose rays lie in the cone from the camera's centre around an item's
//! bounding sphere (widened by two pixels' angle) are worked out once. A pixel outside every
//! item's span but the floor's sees the floor or nothing; the floor, flat, has one shade, so its
//! values under each of the noise table's entries are worked out once a frame too.
//!
//! Depth noise (Khoshelham and Elberink, "Accuracy and resolution of Kinect depth data", 2012):
//! a standard deviation growing with the square of the depth, sigma(z) = k z^2 (k = 1.425e-3
//! per metre by default), quantised to millimetres; no return where the surface is seen at a
//! grazing angle (incidence beyond `max_incidence_deg`) or at a depth edge (a jump of more than
//! `edge_jump_m` to a neighbour: the projector's shadow). Colour: each shape's colour, shaded
//! Lambertian under one directional light plus ambient, with a seeded gain and per-pixel noise.

use nalgebra::{Isometry3, Vector3};
use parry3d::math::Vector;
use rand::{RngExt, SeedableRng};

use crate::task::{Scene, ShapeSpec};

pub use crate::msg::{Intrinsics, RgbdFrame};

/// Noise and lighting settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraNoise {
    /// k in sigma(z) = k z^2 (1/m).
    pub depth_k: f64,
    /// Incidence beyond which there is no return (deg).
    pub max_incidence_deg: f64,
    /// Neighbour depth jump that shadows a pixel (m).
    pub edge_jump_m: f64,
    /// Colour noise, standard deviation per channel (0-255 scale).
    pub color_sigma: f64,
    /// Light gain drawn in [1 - v, 1 + v].
    pub light_variation: f64,
}

impl Default for CameraNoise {
    fn default() -> Self {
        Self {
            depth_k: 1.425e-3,
            max_incidence_deg: 80.0,
            edge_jump_m: 0.05,
            color_sigma: 3.0,
            light_variation: 0.15,
        }
    }
}

impl CameraNoise {
    /// No noise at all (for exact geometry checks).
    pub fn none() -> Self {
        Self {
            depth_k: 0.0,
            max_incidence_deg: 90.0,
            edge_jump_m: f64::INFINITY,
            color_sigma: 0.0,
            light_variation: 0.0,
        }
    }
}

/// How a ray meets an item, analytically: the floor plane, or a primitive in its local frame
/// (the ray is moved into it by `to_local`).
#[derive(Clone, Copy)]
enum Hit {
    /// The plane z = 0, seen from above.
    Floor,
    /// A box with these half extents.
    Box([f32; 3]),
    /// A cylinder along the local z axis: radius, half height.
    Cylinder(f32, f32),
    /// A sphere of this radius.
    Sphere(f32),
    /// A capsule along the local z axis: radius, half the distance between its caps' centres.
    Capsule(f32, f32),
}

impl Hit {
    /// Whether the local point `p` lies within the shape grown by `margin`.
    fn contains(&self, p: [f32; 3], margin: f32) -> bool {
        let sq = |v: f32| v * v;
        match *self {
            Hit::Floor => p[2] <= margin,
            Hit::Box(he) => (0..3).all(|k| p[k].abs() <= he[k] + margin),
            Hit::Sphere(r) => sq(p[0]) + sq(p[1]) + sq(p[2]) <= sq(r + margin),
            Hit::Cylinder(r, hh) => {
                sq(p[0]) + sq(p[1]) <= sq(r + margin) && p[2].abs() <= hh + margin
            }
            Hit::Capsule(r, hh) => {
                let z = p[2].clamp(-hh, hh);
                sq(p[0]) + sq(p[1]) + sq(p[2] - z) <= sq(r + margin)
            }
        }
    }
}

/// The first hit (time along `d`, point / `r` as the normal) of a ray from outside with the
/// sphere of radius `r` centred at `c`.
#[inline]
fn ray_sphere(o: [f32; 3], d: [f32; 3], c: [f32; 3], r: f32) -> Option<(f32, [f32; 3])> {
    let oc: [f32; 3] = std::array::from_fn(|k| o[k] - c[k]);
    let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
    let a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
    let disc = b * b - a * cc;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    (t > 0.0).then(|| (t, std::array::from_fn(|k| (oc[k] + d[k] * t) / r)))
}

/// A rigid transform in f32: rotation rows and translation (world to local).
#[derive(Clone, Copy)]
struct Frame32 {
    r: [[f32; 3]; 3],
    t: [f32; 3],
}

impl Frame32 {
    fn world_to_local(iso: &Isometry3<f64>) -> Self {
        let inv = iso.inverse();
        let m = inv.rotation.to_rotation_matrix().into_inner();
        Self {
            r: std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)] as f32)),
            t: std::array::from_fn(|i| inv.translation.vector[i] as f32),
        }
    }
    #[inline]
    fn point(&self, p: [f32; 3]) -> [f32; 3] {
        std::array::from_fn(|i| {
            self.r[i][0] * p[0] + self.r[i][1] * p[1] + self.r[i][2] * p[2] + self.t[i]
        })
    }
    #[inline]
    fn vector(&self, v: [f32; 3]) -> [f32; 3] {
        std::array::from_fn(|i| self.r[i][0] * v[0] + self.r[i][1] * v[1] + self.r[i][2] * v[2])
    }
    /// A local vector back in the world (the transpose of the rotation).
    #[inline]
    fn vector_to_world(&self, v: [f32; 3]) -> [f32; 3] {
        std::array::from_fn(|i| self.r[0][i] * v[0] + self.r[1][i] * v[1] + self.r[2][i] * v[2])
    }
}

/// First hit (time along `d`, local normal) of a ray with a primitive, from outside.
#[inline]
fn hit_local(h: &Hit, o: [f32; 3], d: [f32; 3]) -> Option<(f32, [f32; 3])> {
    match *h {
        Hit::Floor => None,
        Hit::Box(he) => ray_box(o, d, he),
        Hit::Sphere(r) => {
            let b = o[0] * d[0] + o[1] * d[1] + o[2] * d[2];
            let a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let c = o[0] * o[0] + o[1] * o[1] + o[2] * o[2] - r * r;
            let disc = b * b - a * c;
            if disc < 0.0 {
                return None;
            }
            let t = (-b - disc.sqrt()) / a;
            (t > 0.0).then(|| {
                let p: [f32; 3] = std::array::from_fn(|k| (o[k] + d[k] * t) / r);
                (t, p)
            })
        }
        Hit::Capsule(r, hh) => {
            // The side, where it meets the ray between the caps' centres; else the nearer cap.
            let a = d[0] * d[0] + d[1] * d[1];
            if a > 1e-12 {
                let b = o[0] * d[0] + o[1] * d[1];
                let c = o[0] * o[0] + o[1] * o[1] - r * r;
                let disc = b * b - a * c;
                if disc < 0.0 {
                    return None;
                }
                let t = (-b - disc.sqrt()) / a;
                let z = o[2] + d[2] * t;
                if t > 0.0 && z.abs() <= hh {
                    return Some((t, [(o[0] + d[0] * t) / r, (o[1] + d[1] * t) / r, 0.0]));
                }
            }
            let caps = [
                ray_sphere(o, d, [0.0, 0.0, hh], r),
                ray_sphere(o, d, [0.0, 0.0, -hh], r),
            ];
            caps.into_iter()
                .flatten()
                .min_by(|x, y| x.0.total_cmp(&y.0))
        }
        Hit::Cylinder(r, hh) => {
            let mut best: Option<(f32, [f32; 3])> = None;
            // The side.
            let a = d[0] * d[0] + d[1] * d[1];
            if a > 1e-12 {
                let b = o[0] * d[0] + o[1] * d[1];
                let c = o[0] * o[0] + o[1] * o[1] - r * r;
                let disc = b * b - a * c;
                if disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / a;
                    let z = o[2] + d[2] * t;
                    if t > 0.0 && z.abs() <= hh {
                        best = Some((t, [(o[0] + d[0] * t) / r, (o[1] + d[1] * t) / r, 0.0]));
                    }
                }
            }
            // The caps.
            if d[2].abs() > 1e-12 {
                for (zc, nz) in [(hh, 1.0f32), (-hh, -1.0)] {
                    let t = (zc - o[2]) / d[2];
                    if t > 0.0 && best.is_none_or(|b| t < b.0) {
                        let (x, y) = (o[0] + d[0] * t, o[1] + d[1] * t);
                        if x * x + y * y <= r * r && (o[2] - zc) * nz > 0.0 {
                            best = Some((t, [0.0, 0.0, nz]));
                        }
                    }
                }
            }
            best
        }
    }
}

/// A shape the camera can see.
pub struct RenderItem {
    hit: Hit,
    to_local: Frame32,
    /// Name (the scene object's, "table" or "floor").
    pub name: String,
    /// Class ("bowl", ...; "table", "floor").
    pub class: String,
    /// Bounding sphere (world): centre and radius, for quick rejection.
    centre: [f32; 3],
    radius: f32,
    /// RGB in [0, 1].
    pub color: [f64; 3],
}

/// The visible world: the floor, the table and the objects at their current poses.
pub struct RenderScene {
    /// The items; frame labels index into it.
    pub items: Vec<RenderItem>,
}

impl RenderItem {
    fn new(name: &str, class: &str, hit: Hit, iso: &Isometry3<f64>, color: [f64; 3]) -> Self {
        let radius = match hit {
            Hit::Floor => f32::INFINITY,
            Hit::Box(h) => (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt(),
            Hit::Cylinder(r, hh) => (r * r + hh * hh).sqrt(),
            Hit::Sphere(r) => r,
            Hit::Capsule(r, hh) => r + hh,
        };
        let c = iso.translation.vector;
        Self {
            hit,
            to_local: Frame32::world_to_local(iso),
            name: name.into(),
            class: class.into(),
            centre: [c.x as f32, c.y as f32, c.z as f32],
            radius,
            color,
        }
    }
}

/// The class of the items [`RenderScene::add_robot`] adds.
pub const ROBOT_CLASS: &str = "robot";

/// The robot's colour in the camera's frames (a light grey shell).
const ROBOT_COLOR: [f64; 3] = [0.78, 0.79, 0.82];

impl RenderScene {
    /// Adds the robot `model`'s links, each link's collision shapes at its pose in `links`
    /// (world, indexed by link), so that its cameras see its own body. The shapes around a
    /// camera's centre `camera` (within 5 mm: the camera's housing, which it looks out of) are
    /// left out.
    pub fn add_robot(
        &mut self,
        model: &crate::model::RobotModel,
        links: &[Isometry3<f64>],
        camera: Option<&Isometry3<f64>>,
    ) {
        use crate::model::Geometry;
        for (l, link) in model.links.iter().enumerate() {
            let Some(pose) = links.get(l) else { continue };
            for shape in &link.collisions {
                let hit = match shape.geometry {
                    Geometry::Box { half_extents: h } => {
                        Hit::Box([h.x as f32, h.y as f32, h.z as f32])
                    }
                    Geometry::Cylinder { radius, length } => {
                        Hit::Cylinder(radius as f32, (length / 2.0) as f32)
                    }
                    Geometry::Capsule { radius, length } => {
                        Hit::Capsule(radius as f32, (length / 2.0) as f32)
                    }
                    Geometry::Sphere { radius } => Hit::Sphere(radius as f32),
                };
                let item = RenderItem::new(
                    &link.name,
                    ROBOT_CLASS,
                    hit,
                    &(pose * shape.origin),
                    ROBOT_COLOR,
                );
                if let Some(c) = camera {
                    let o = c.translation.vector;
                    let local = item.to_local.point([o.x as f32, o.y as f32, o.z as f32]);
                    if item.hit.contains(local, 0.005) {
                        continue;
                    }
                }
                self.items.push(item);
            }
        }
    }

    /// The floor (a large thin box under z = 0), `scene`'s table, and its objects, each at the
    /// pose `pose_of(name)` gives (their scene placement if `None`).
    pub fn from_scene(scene: &Scene, pose_of: &dyn Fn(&str) -> Option<Isometry3<f64>>) -> Self {
        let mut items = Vec::new();
        let mut push = |name: &str, class: &str, hit: Hit, iso: Isometry3<f64>, color| {
            items.push(RenderItem::new(name, class, hit, &iso, color));
        };
        push(
            "floor",
            "floor",
            Hit::Floor,
            Isometry3::identity(),
            [0.45, 0.42, 0.40],
        );
        if let Some(t) = &scene.table {
            let h = t.half_extents.map(|v| v as f32);
            let c = t.center;
            push(
                "table",
                "table",
                Hit::Box(h),
                Isometry3::translation(c[0], c[1], c[2]),
                [0.55, 0.38, 0.22],
            );
        }
        for o in &scene.objects {
            let pose = pose_of(&o.name)
                .unwrap_or_else(|| crate::model::isometry_from_xyz_rpy(o.position, o.rpy));
            // An open box is drawn as its base and walls, so that what is in it is seen; a
            // container as its closed cylinder, a slotted box as its closed box (the slot and
            // what sinks into it are not drawn).
            if let ShapeSpec::Tray {
                half_extents: h,
                wall,
            } = o.shape
            {
                let w = wall / 2.0;
                let parts = [
                    ([0.0, 0.0, -h[2] + w], [h[0], h[1], w]),
                    ([h[0] - w, 0.0, 0.0], [w, h[1], h[2]]),
                    ([-h[0] + w, 0.0, 0.0], [w, h[1], h[2]]),
                    ([0.0, h[1] - w, 0.0], [h[0] - wall, w, h[2]]),
                    ([0.0, -h[1] + w, 0.0], [h[0] - wall, w, h[2]]),
                ];
                for (c, half) in parts {
                    let at = pose * Isometry3::translation(c[0], c[1], c[2]);
                    push(
                        &o.name,
                        &o.class,
                        Hit::Box(half.map(|v| v as f32)),
                        at,
                        o.color,
                    );
                }
                continue;
            }
            let hit = match o.shape.outer() {
                ShapeSpec::Box { half_extents: h } => Hit::Box(h.map(|v| v as f32)),
                ShapeSpec::Sphere { radius } => Hit::Sphere(radius as f32),
                ShapeSpec::Cylinder { radius, height } => {
                    Hit::Cylinder(radius as f32, (height / 2.0) as f32)
                }
                _ => unreachable!("outer() is a box, a cylinder or a sphere"),
            };
            push(&o.name, &o.class, hit, pose, o.color);
        }
        Self { items }
    }

    /// Renders the view of a camera at `camera` (optical frame in the world: z forward, x right,
    /// y down) with `noise`, seeded by `seed`.
    pub fn render(
        &self,
        camera: &Isometry3<f64>,
        k: &Intrinsics,
        noise: &CameraNoise,
        seed: u64,
    ) -> RgbdFrame {
        self.trace(camera, k, noise, seed, Outputs::DEPTH).0
    }

    /// For each of [`RenderScene::items`], the index of the first item of its scene object: an
    /// open box is drawn as five items (its base and walls), every other object, the table and
    /// the floor as one. A pixel's label mapped through it counts the pixel by object.
    pub fn object_items(&self) -> Vec<usize> {
        self.items
            .iter()
            .enumerate()
            .map(|(i, it)| {
                self.items
                    .iter()
                    .position(|o| o.name == it.name)
                    .unwrap_or(i)
            })
            .collect()
    }

    /// [`RenderScene::render`], with the ground-truth label of every pixel: the index into
    /// [`RenderScene::items`] of the item it sees, `u16::MAX` for none (for tests and datasets;
    /// never on a topic).
    pub fn render_labelled(
        &self,
        camera: &Isometry3<f64>,
        k: &Intrinsics,
        noise: &CameraNoise,
        seed: u64,
    ) -> (RgbdFrame, Vec<u16>) {
        self.trace(camera, k, noise, seed, Outputs::DEPTH_AND_LABELS)
    }

    /// [`RenderScene::render`] for a colour camera: the same colours (the depth's noise is
    /// drawn after them), no depth (`depth_mm` empty), in less time.
    pub fn render_color(
        &self,
        camera: &Isometry3<f64>,
        k: &Intrinsics,
        noise: &CameraNoise,
        seed: u64,
    ) -> RgbdFrame {
        self.trace(camera, k, noise, seed, Outputs::COLOR).0
    }

    fn trace(
        &self,
        camera: &Isometry3<f64>,
        k: &Intrinsics,
        noise: &CameraNoise,
        seed: u64,
        outputs: Outputs,
    ) -> (RgbdFrame, Vec<u16>) {
        let (w, h) = (k.width as usize, k.height as usize);
        let cam_r = camera.rotation.to_rotation_matrix().into_inner();
        let o = camera.translation.vector;
        let origin = Vector::new(o.x as f32, o.y as f32, o.z as f32);
        let mut film = Film::new(w * h, noise, seed, outputs);
        // Per item, what its bounding-sphere test needs of the frame: the centre from the
        // camera, its squared length and the squared radius.
        let spheres: Vec<(Vector, f32, f32)> = self
            .items
            .iter()
            .map(|it| {
                let oc = Vector::new(it.centre[0], it.centre[1], it.centre[2]) - origin;
                (oc, oc.dot(oc), it.radius * it.radius)
            })
            .collect();
        // Per item, the cone of rays that meet its bounding sphere, which gives on each row the
        // columns it may be seen in (conservatively): a pixel outside them skips the item,
        // which the sphere test would have rejected anyway.
        let cones: Vec<RayCone> = self
            .items
            .iter()
            .map(|it| RayCone::of_sphere(it, camera, k))
            .collect();
        // The camera's centre in each item's frame, where every ray starts.
        let local_origins: Vec<[f32; 3]> = self
            .items
            .iter()
            .map(|it| it.to_local.point([origin.x, origin.y, origin.z]))
            .collect();
        // The floor, which every pixel may see. A pixel outside every other item's span
        // sees the floor or nothing, decided by the sign of its ray's height alone, in one
        // colour but for the noise: its three values come from a table made once a frame.
        let mut floors = self
            .items
            .iter()
            .enumerate()
            .filter(|(_, it)| matches!(it.hit, Hit::Floor));
        let floor = match (floors.next(), floors.next()) {
            (Some((i, it)), None) => Some((i, film.flat_colour(it.color, [0.0, 0.0, 1.0]))),
            _ => None,
        };
        // Each pixel's ray in the world is cam_r (x_u, y_v, 1): the column's part, cam_r's first
        // column times x_u, is worked out once a frame, the row's once a row.
        let column_parts: Vec<Vector3<f64>> = (0..w)
            .map(|u| cam_r.column(0) * ((u as f64 - k.cx) / k.fx))
            .collect();
        // This row's items with the columns each may be seen in, in the items' order (ties go
        // to the earlier item, as when every item was tested), and the spans of those but the
        // floor: outside them, a pixel sees only the floor.
        let mut row_items: Vec<(usize, (i64, i64))> = Vec::with_capacity(self.items.len());
        let mut others: Vec<(i64, i64)> = Vec::with_capacity(self.items.len());
        for v in 0..h {
            let y = (v as f64 - k.cy) / k.fy;
            row_items.clear();
            others.clear();
            for (i, cone) in cones.iter().enumerate() {
                if let Some(span) = cone.columns(y, k) {
                    row_items.push((i, span));
                    if !matches!(self.items[i].hit, Hit::Floor) {
                        others.push(span);
                    }
                }
            }
            let row_part = cam_r.column(1) * y;
            for (u, column_part) in column_parts.iter().enumerate() {
                let px = v * w + u;
                let uc = u as i64;
                if let Some((i, lut)) = &floor
                    && !others.iter().any(|&(lo, hi)| lo <= uc && uc <= hi)
                {
                    // The floor's test of the loop below, for a ray that meets nothing else:
                    // the ray's height is ray_direction's z, summed in the same order.
                    let dz = (column_part.z + row_part.z + cam_r[(2, 2)]) as f32;
                    if dz < 0.0 && origin.z > 0.0 {
                        let t = -origin.z / dz;
                        if t < f32::MAX {
                            film.flat(px, *i, lut, t, || {
                                ray_direction(column_part, &row_part, &cam_r)
                            });
                        }
                    }
                    continue;
                }
                // The pixel's ray in the world.
                let dw = ray_direction(column_part, &row_part, &cam_r);
                let dir = Vector::new(dw.x as f32, dw.y as f32, dw.z as f32);
                // The nearest hit: its distance, item and normal in the item's frame (turned
                // into the world's once, for the hit that stays nearest).
                let mut best: Option<(f32, usize, [f32; 3])> = None;
                let dd = dir.dot(dir);
                for &(i, (lo, hi)) in &row_items {
                    if uc < lo || uc > hi {
                        continue;
                    }
                    let it = &self.items[i];
                    let max_t = best.map_or(f32::MAX, |b| b.0);
                    if let Hit::Floor = it.hit {
                        if dir.z < 0.0 && origin.z > 0.0 {
                            let t = -origin.z / dir.z;
                            if t < max_t {
                                best = Some((t, i, [0.0, 0.0, 1.0]));
                            }
                        }
                        continue;
                    }
                    // Bounding sphere test along the (unnormalised) ray: the centre's squared
                    // distance from the ray, |oc|^2 - (oc.d)^2 / |d|^2, against r^2, both
                    // sides times |d|^2 (no division per item).
                    let (oc, oc2, r2) = spheres[i];
                    let b = oc.dot(dir);
                    if oc2 * dd - b * b > r2 * dd {
                        continue;
                    }
                    let ld = it.to_local.vector([dir.x, dir.y, dir.z]);
                    if let Some((t, n)) = hit_local(&it.hit, local_origins[i], ld)
                        && t < max_t
                    {
                        best = Some((t, i, n));
                    }
                }
                let Some((t, i, n)) = best else { continue };
                match (self.items[i].hit, &floor) {
                    (Hit::Floor, Some((_, lut))) => film.flat(px, i, lut, t, || dw),
                    (Hit::Floor, None) => film.shade(px, i, self.items[i].color, n, t, &dw),
                    _ => {
                        let n = self.items[i].to_local.vector_to_world(n);
                        film.shade(px, i, self.items[i].color, n, t, &dw);
                    }
                }
            }
        }
        film.develop(*k)
    }
}

/// A frame being rendered: its colours, depths and labels, and the noise they get, drawn from
/// the frame's seeded stream in pixel order (three colour values per pixel seen, then the
/// depth noise).
struct Film {
    outputs: Outputs,
    noise: CameraNoise,
    rng: rand_chacha::ChaCha8Rng,
    /// The light's gain for this frame.
    gain: f64,
    light: Vector3<f64>,
    cos_max: f64,
    /// Standard normal draws from a seeded table (a per-pixel Box-Muller would cost more than
    /// the ray casting).
    table: Vec<f64>,
    rgb: Vec<u8>,
    depth: Vec<f64>,
    labels: Vec<u16>,
}

/// A colour the noise varies but the shading does not (a flat surface under the directional
/// light): each channel's value for each entry of the noise table.
type FlatColour = [[u8; Film::TABLE]; 3];

impl Film {
    const TABLE: usize = 4096;

    fn new(pixels: usize, noise: &CameraNoise, seed: u64, outputs: Outputs) -> Self {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let gain = 1.0 + noise.light_variation * rng.random_range(-1.0..=1.0);
        let table = (0..Self::TABLE).map(|_| gaussian(&mut rng)).collect();
        Self {
            outputs,
            noise: *noise,
            rng,
            gain,
            light: Vector3::new(0.3, -0.2, 1.0).normalize(),
            cos_max: noise.max_incidence_deg.to_radians().cos(),
            table,
            rgb: vec![0u8; pixels * 3],
            depth: vec![0f64; if outputs.depth { pixels } else { 0 }],
            labels: vec![u16::MAX; if outputs.labels { pixels } else { 0 }],
        }
    }

    /// The next standard normal draw.
    #[inline]
    fn draw(&mut self) -> f64 {
        let e = self.next_entry();
        self.table[e]
    }

    #[inline]
    fn next_entry(&mut self) -> usize {
        (self.rng.random::<u32>() & (Self::TABLE as u32 - 1)) as usize
    }

    /// The Lambertian shade of a surface of world normal `nw`: ambient plus the light.
    #[inline]
    fn lambert(&self, nw: &Vector3<f64>) -> f64 {
        0.35 + 0.65 * nw.dot(&self.light).max(0.0)
    }

    /// One channel's value: `colour` (0 to 1) shaded and lit, plus the noise `n`.
    #[inline]
    fn channel(&self, colour: f64, shade: f64, n: f64) -> u8 {
        (colour * shade * self.gain * 255.0 + self.noise.color_sigma * n).clamp(0.0, 255.0) as u8
    }

    /// A pixel seeing item `i` of `colour` at distance `t` along the ray `dw`, where its
    /// normal is `n` (world).
    #[inline]
    fn shade(
        &mut self,
        px: usize,
        i: usize,
        colour: [f64; 3],
        n: [f32; 3],
        t: f32,
        dw: &Vector3<f64>,
    ) {
        let nw = Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
        self.seen(px, i, &nw, t, dw);
        let shade = self.lambert(&nw);
        for (c, &colour) in colour.iter().enumerate() {
            let n_c = self.draw();
            self.rgb[px * 3 + c] = self.channel(colour, shade, n_c);
        }
    }

    /// The label and depth of a pixel seeing item `i` along `dw`.
    #[inline]
    fn seen(&mut self, px: usize, i: usize, nw: &Vector3<f64>, t: f32, dw: &Vector3<f64>) {
        if self.outputs.labels {
            self.labels[px] = i as u16;
        }
        // Depth along the optical axis: t scales the ray whose z component is 1.
        if self.outputs.depth && seen_within(nw, dw, self.cos_max) {
            self.depth[px] = f64::from(t);
        }
    }

    /// The values of `colour` on a surface of world normal `n`, for every table entry.
    fn flat_colour(&self, colour: [f64; 3], n: [f32; 3]) -> Box<FlatColour> {
        let nw = Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
        let shade = self.lambert(&nw);
        let mut lut = Box::new([[0u8; Self::TABLE]; 3]);
        for (c, values) in lut.iter_mut().enumerate() {
            for (v, &n) in values.iter_mut().zip(&self.table) {
                *v = self.channel(colour[c], shade, n);
            }
        }
        lut
    }

    /// A pixel seeing the flat item `i` (the floor, normal +z) at `t` along the ray `dw()`,
    /// its values from `lut`: what [`Film::shade`] gives, with the same draws.
    #[inline]
    fn flat(
        &mut self,
        px: usize,
        i: usize,
        lut: &FlatColour,
        t: f32,
        dw: impl FnOnce() -> Vector3<f64>,
    ) {
        if self.outputs.labels || self.outputs.depth {
            self.seen(px, i, &Vector3::z(), t, &dw());
        }
        for (c, values) in lut.iter().enumerate() {
            let e = self.next_entry();
            self.rgb[px * 3 + c] = values[e];
        }
    }

    /// The frame: edges shadow their far side; then depth noise and millimetre quantisation.
    fn develop(mut self, k: Intrinsics) -> (RgbdFrame, Vec<u16>) {
        let (w, h) = (k.width as usize, k.height as usize);
        let mut depth_mm = vec![0u16; self.depth.len()];
        for v in 0..if self.outputs.depth { h } else { 0 } {
            for u in 0..w {
                let px = v * w + u;
                let z = self.depth[px];
                if z <= 0.0 {
                    continue;
                }
                let shadowed = [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|(du, dv)| {
                        let (nu, nv) = (u as i64 + du, v as i64 + dv);
                        if nu < 0 || nv < 0 || nu >= w as i64 || nv >= h as i64 {
                            return false;
                        }
                        let zn = self.depth[nv as usize * w + nu as usize];
                        zn > 0.0 && z - zn > self.noise.edge_jump_m
                    });
                if shadowed {
                    continue;
                }
                let zn = z + self.noise.depth_k * z * z * self.draw();
                depth_mm[px] = (zn * 1000.0).round().clamp(1.0, 65535.0) as u16;
            }
        }
        (
            RgbdFrame {
                intrinsics: k,
                rgb: self.rgb,
                depth_mm,
            },
            self.labels,
        )
    }
}

/// What a render produces beside the colours.
#[derive(Clone, Copy)]
struct Outputs {
    /// The depth image.
    depth: bool,
    /// Each pixel's item (tests and datasets).
    labels: bool,
}

impl Outputs {
    const COLOR: Self = Self {
        depth: false,
        labels: false,
    };
    const DEPTH: Self = Self {
        depth: true,
        labels: false,
    };
    const DEPTH_AND_LABELS: Self = Self {
        depth: true,
        labels: true,
    };
}

/// The ray `cam_r (x, y, 1)` from its column's part `cam_r[:, 0] x` and its row's part
/// `cam_r[:, 1] y`, the terms summed in the order x, y, 1 (the frames rendered this way were
/// compared with those of the product `cam_r * Vector3::new(x, y, 1.0)`: the same, bit for
/// bit, on 40 scenes at three binnings).
#[inline]
fn ray_direction(
    column_part: &Vector3<f64>,
    row_part: &Vector3<f64>,
    cam_r: &nalgebra::Matrix3<f64>,
) -> Vector3<f64> {
    Vector3::new(
        column_part.x + row_part.x + cam_r[(0, 2)],
        column_part.y + row_part.y + cam_r[(1, 2)],
        column_part.z + row_part.z + cam_r[(2, 2)],
    )
}

/// Whether a surface of normal `n` is seen along `d` within the incidence whose cosine is
/// `cos_max`: |n . d| / |d| >= cos_max. Decided on the squares, with no square root or
/// division, unless the two sides are within a part in 10^9 of each other; there it is
/// decided as `(-n . d/|d|).abs() >= cos_max`, so the answer is always that expression's.
#[inline]
fn seen_within(n: &Vector3<f64>, d: &Vector3<f64>, cos_max: f64) -> bool {
    if cos_max <= 0.0 {
        return true;
    }
    let a = n.dot(d);
    let (lhs, rhs) = (a * a, cos_max * cos_max * d.norm_squared());
    if lhs > rhs * (1.0 + 1e-9) {
        true
    } else if lhs < rhs * (1.0 - 1e-9) {
        false
    } else {
        (-n.dot(&d.normalize())).abs() >= cos_max
    }
}

/// The rays from the camera's centre that meet an item's bounding sphere, in the camera's
/// frame, for the columns of each row where the item may be seen.
#[derive(Debug, Clone, Copy, PartialEq)]
enum RayCone {
    /// Every ray may: the floor, or a sphere around the camera's centre (or nearly so).
    Whole,
    /// The sphere of this centre (camera frame) and radius.
    Sphere(Vector3<f64>, f64),
    /// No ray does: the sphere lies wholly behind the camera's plane (every ray goes forward).
    Behind,
}

impl RayCone {
    /// How many pixels' angle the cone is widened by, for rounding.
    const MARGIN: f64 = 2.0;

    /// The cone of `it`'s bounding sphere seen from `camera`, through whose pixels of `k`: its
    /// half-angle widened by [`RayCone::MARGIN`] pixels (a pixel spans at most 1 / f rad, and
    /// a radius grown by |p| a widens the half-angle by at least a).
    fn of_sphere(it: &RenderItem, camera: &Isometry3<f64>, k: &Intrinsics) -> Self {
        let r = f64::from(it.radius);
        if !r.is_finite() {
            return Self::Whole;
        }
        let c = Vector3::new(
            f64::from(it.centre[0]),
            f64::from(it.centre[1]),
            f64::from(it.centre[2]),
        );
        let p = camera.inverse_transform_vector(&(c - camera.translation.vector));
        let r = r + p.norm() * Self::MARGIN / k.fx.min(k.fy);
        // The camera within a millimetre of the widened sphere: any ray may meet what it
        // bounds.
        if p.norm() <= r + 1e-3 {
            return Self::Whole;
        }
        // Every ray (x, y, 1) goes forward: a sphere behind the camera's plane meets none.
        if p.z + r < 0.0 {
            return Self::Behind;
        }
        Self::Sphere(p, r)
    }

    /// The columns (inclusive) of the row whose rays are (x, y, 1), y = (v - cy) / fy, where a
    /// ray may meet the sphere; `None` where none does. The ray (x, y, 1) meets it where its
    /// distance from the centre p is at most r: (p . d)^2 >= (|p|^2 - r^2) |d|^2, a quadratic
    /// in x, (px^2 - K) x^2 + 2 px b x + b^2 - K (y^2 + 1) >= 0 with b = py y + pz and
    /// K = |p|^2 - r^2; its roots bound the span (both nappes of the cone: a hit behind the
    /// camera is rejected later, by its distance).
    fn columns(&self, y: f64, k: &Intrinsics) -> Option<(i64, i64)> {
        let (p, r) = match *self {
            Self::Sphere(p, r) => (p, r),
            Self::Whole => return Some((i64::MIN, i64::MAX)),
            Self::Behind => return None,
        };
        let kk = p.norm_squared() - r * r;
        let b = p.y * y + p.z;
        let qa = p.x * p.x - kk;
        let qb = 2.0 * p.x * b;
        let qc = b * b - kk * (y * y + 1.0);
        // Not bounded along the row (the cone opens along it): every column.
        if qa >= 0.0 {
            return Some((i64::MIN, i64::MAX));
        }
        let disc = qb * qb - 4.0 * qa * qc;
        if disc < 0.0 {
            return None;
        }
        let s = disc.sqrt();
        let (x1, x2) = ((-qb + s) / (2.0 * qa), (-qb - s) / (2.0 * qa));
        Some((
            (k.cx + k.fx * x1.min(x2)).floor() as i64,
            (k.cx + k.fx * x1.max(x2)).ceil() as i64,
        ))
    }
}

/// The first hit of a ray with a box centred at the origin from outside (slab method), with the
/// normal of the face hit.
fn ray_box(o: [f32; 3], d: [f32; 3], he: [f32; 3]) -> Option<(f32, [f32; 3])> {
    let mut t0 = 0.0f32;
    let mut t1 = f32::MAX;
    let mut axis = 0;
    let mut sign = 0.0;
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k].abs() > he[k] {
                return None;
            }
            continue;
        }
        // The slab's near face is the one the ray meets first: -he along a positive direction,
        // +he along a negative one, whose outward normal faces the ray.
        let (near, far, s) = if d[k] > 0.0 {
            (-he[k], he[k], -1.0)
        } else {
            (he[k], -he[k], 1.0)
        };
        let (a, b) = ((near - o[k]) / d[k], (far - o[k]) / d[k]);
        if a > t0 {
            t0 = a;
            axis = k;
            sign = s;
        }
        t1 = t1.min(b);
        if t0 > t1 {
            return None;
        }
    }
    if t0 <= 0.0 {
        return None;
    }
    let mut n = [0.0f32; 3];
    n[axis] = sign;
    Some((t0, n))
}

/// A standard normal draw (Box-Muller).
pub fn gaussian(rng: &mut impl rand::Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(centre: [f32; 3], radius: f32) -> RenderItem {
        RenderItem {
            hit: Hit::Sphere(radius),
            to_local: Frame32::world_to_local(&Isometry3::translation(
                f64::from(centre[0]),
                f64::from(centre[1]),
                f64::from(centre[2]),
            )),
            name: "ball".into(),
            class: "toy".into(),
            centre,
            radius,
            color: [1.0, 0.0, 0.0],
        }
    }

    #[test]
    fn the_floors_table_of_values_gives_what_shading_each_pixel_gives() {
        // Two films from one seed: one shades every pixel as a surface facing up, the other
        // takes its values from the table; the same draws, so the same values.
        let colour = [0.45, 0.42, 0.40];
        for noise in [CameraNoise::default(), CameraNoise::none()] {
            let mut a = Film::new(5000, &noise, 7, Outputs::DEPTH_AND_LABELS);
            let mut b = Film::new(5000, &noise, 7, Outputs::DEPTH_AND_LABELS);
            let lut = b.flat_colour(colour, [0.0, 0.0, 1.0]);
            for px in 0..5000 {
                // Rays down at every slope, some beyond the incidence with no return.
                let dw = Vector3::new(1.0, 0.3, -(px as f64 / 1000.0));
                let t = 0.5 + px as f32 * 1e-3;
                a.shade(px, 0, colour, [0.0, 0.0, 1.0], t, &dw);
                b.flat(px, 0, &lut, t, || dw);
            }
            let reds_vary = a.rgb.iter().step_by(3).any(|&c| c != a.rgb[0]);
            assert_eq!(reds_vary, noise.color_sigma > 0.0);
            assert!(a.depth.contains(&0.0) && a.depth.iter().any(|&z| z > 0.0));
            assert_eq!((&a.rgb, &a.depth, &a.labels), (&b.rgb, &b.depth, &b.labels));
        }
    }

    #[test]
    fn a_pixel_that_sees_only_the_floor_is_rendered_as_when_every_item_is_tested() {
        // A camera 0.4 m up, looking along x and down 35 degrees at a ball on the floor. The
        // floor's pixels away from the ball take the short way (the floor's table of values);
        // a sphere around the camera, which no ray meets from inside, makes every pixel take
        // the long way through every item's tests. The frames must be the same.
        let k = Intrinsics {
            fx: 300.0,
            fy: 300.0,
            cx: 159.5,
            cy: 127.5,
            width: 320,
            height: 256,
        };
        let look = nalgebra::UnitQuaternion::face_towards(
            &Vector3::new(0.82, 0.0, -0.57),
            &Vector3::new(0.0, 0.0, -1.0),
        );
        let camera = Isometry3::from_parts(nalgebra::Translation3::new(0.0, 0.0, 0.4), look);
        let floor = RenderItem {
            hit: Hit::Floor,
            to_local: Frame32::world_to_local(&Isometry3::identity()),
            name: "floor".into(),
            class: "floor".into(),
            centre: [0.0; 3],
            radius: f32::INFINITY,
            color: [0.45, 0.42, 0.40],
        };
        let short = RenderScene {
            items: vec![floor, sphere([0.5, 0.05, 0.05], 0.05)],
        };
        let mut long = RenderScene {
            items: short
                .items
                .iter()
                .map(|it| RenderItem {
                    name: it.name.clone(),
                    class: it.class.clone(),
                    ..*it
                })
                .collect(),
        };
        long.items.push(sphere([0.0, 0.0, 0.4], 0.1));
        assert_eq!(
            RayCone::of_sphere(&long.items[2], &camera, &k),
            RayCone::Whole
        );
        for (seed, noise) in [(1, CameraNoise::default()), (2, CameraNoise::none())] {
            let (a, la) = short.render_labelled(&camera, &k, &noise, seed);
            let (b, lb) = long.render_labelled(&camera, &k, &noise, seed);
            assert_eq!(la, lb);
            assert_eq!(a.rgb, b.rgb);
            assert_eq!(a.depth_mm, b.depth_mm);
            // The floor and the ball were both seen, and the colours carry noise.
            assert!(la.iter().filter(|&&l| l == 0).count() > 20_000);
            assert!(la.iter().filter(|&&l| l == 1).count() > 500);
            assert_eq!(
                a.rgb,
                short.render_color(&camera, &k, &noise, seed).rgb,
                "the colours do not depend on what else is rendered"
            );
        }
    }

    #[test]
    fn the_incidence_test_on_squares_answers_as_the_normalised_expression() {
        // Random normals and rays, and rays built at the threshold's cosine give or take a few
        // ulps, where the squares cannot decide and the exact expression must.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let cos_max = 80f64.to_radians().cos();
        let mut near = 0;
        for i in 0..20_000 {
            let n = Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng))
                .normalize();
            let d = if i % 2 == 0 {
                Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng))
            } else {
                // A ray at the threshold's angle from the normal, then nudged by a few ulps.
                let t = n.cross(&Vector3::new(0.3, -0.5, 0.8)).normalize();
                let c = cos_max * (1.0 + f64::EPSILON * rng.random_range(-8.0..8.0));
                (n * c + t * (1.0 - c * c).sqrt()) * rng.random_range(0.5..3.0)
            };
            let exact = (-n.dot(&d.normalize())).abs() >= cos_max;
            assert_eq!(seen_within(&n, &d, cos_max), exact, "n {n:?} d {d:?}");
            let a = n.dot(&d);
            let (lhs, rhs) = (a * a, cos_max * cos_max * d.norm_squared());
            if (lhs - rhs).abs() <= rhs * 1e-9 {
                near += 1;
            }
        }
        // Half the rays were built to fall within the band the exact expression decides.
        assert!(near > 9_000, "only {near} rays within the band");
        // Beyond 90 degrees every surface is seen.
        assert!(seen_within(&Vector3::z(), &Vector3::x(), -0.1));
    }

    #[test]
    fn every_pixel_a_bounding_sphere_covers_lies_in_its_rows_span() {
        // A camera 1 m up, looking along world x and down 30 degrees; items around, before and
        // behind it, some reaching its plane.
        let k = Intrinsics {
            fx: 120.0,
            fy: 110.0,
            cx: 40.5,
            cy: 29.5,
            width: 80,
            height: 60,
        };
        let look = nalgebra::UnitQuaternion::face_towards(
            &Vector3::new(0.866, 0.0, -0.5),
            &Vector3::new(0.0, 0.0, -1.0),
        );
        // face_towards gives z along the view and y along `up`: the optical frame's y points
        // down, so `up` is the world's down.
        let camera = Isometry3::from_parts(nalgebra::Translation3::new(0.0, 0.0, 1.0), look);
        let mut items = Vec::new();
        for (i, x) in [-0.5f32, 0.05, 0.2, 0.6, 1.5, 3.0].iter().enumerate() {
            for y in [-1.0f32, -0.2, 0.0, 0.15, 0.8] {
                for z in [0.0f32, 0.5, 0.9, 1.2] {
                    items.push(sphere([*x, y, z], 0.03 + 0.05 * i as f32));
                }
            }
        }
        let origin = camera.translation.vector;
        let origin = Vector::new(origin.x as f32, origin.y as f32, origin.z as f32);
        let cam_r = camera.rotation.to_rotation_matrix().into_inner();
        let (mut covered, mut narrowed, mut near_plane) = (0usize, 0usize, 0usize);
        for it in &items {
            let cone = RayCone::of_sphere(it, &camera, &k);
            let spans: Vec<Option<(i64, i64)>> = (0..60)
                .map(|v| cone.columns((v as f64 - k.cy) / k.fy, &k))
                .collect();
            let area: i64 = spans
                .iter()
                .map(|s| s.map_or(0, |(lo, hi)| (hi.min(79) - lo.max(0) + 1).max(0)))
                .sum();
            if area < 80 * 60 {
                narrowed += 1;
                // Those the old windows took whole: the sphere reaching the camera's plane.
                let c = Vector3::new(
                    f64::from(it.centre[0]),
                    f64::from(it.centre[1]),
                    f64::from(it.centre[2]),
                );
                let p = camera.inverse_transform_vector(&(c - camera.translation.vector));
                if p.z <= f64::from(it.radius) * 1.01 + 1e-3 {
                    near_plane += 1;
                }
            }
            let oc = Vector::new(it.centre[0], it.centre[1], it.centre[2]) - origin;
            let (oc2, r2) = (oc.dot(oc), it.radius * it.radius);
            for (v, span) in spans.iter().enumerate() {
                for u in 0..80usize {
                    // The pixel's ray and sphere test, as `trace` computes them.
                    let dc = Vector3::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
                    let dw = cam_r * dc;
                    let dir = Vector::new(dw.x as f32, dw.y as f32, dw.z as f32);
                    // The ray meets the sphere ahead of the camera (what any hit needs).
                    let (dd, b) = (dir.dot(dir), oc.dot(dir));
                    let disc = b * b - dd * (oc2 - r2);
                    if disc < 0.0 || b + disc.sqrt() <= 0.0 {
                        continue;
                    }
                    covered += 1;
                    assert!(
                        span.is_some_and(|(lo, hi)| (lo..=hi).contains(&(u as i64))),
                        "pixel ({u}, {v}) of the sphere at {:?} r {} is outside {span:?}",
                        it.centre,
                        it.radius
                    );
                }
            }
        }
        // The check saw pixels covered, spans narrower than the image, some of them of
        // spheres that reach the camera's plane.
        assert!(covered > 1000, "{covered}");
        assert!(narrowed > 20, "{narrowed} of {}", items.len());
        assert!(near_plane > 3, "{near_plane}");
    }
}
