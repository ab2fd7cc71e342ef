//! The simulated RGB-D camera: colour and depth by ray casting the scene's shapes (analytic
//! ray-box, ray-cylinder and ray-sphere intersections in each shape's frame) through a pinhole, with the depth noise of a structured-light sensor and variation in
//! lighting and colour. A pixel tests only the items whose bounding sphere it may see: each
//! item's window of pixels is cut, once a frame, by the planes through the camera's centre that
//! touch the sphere.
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

impl RenderScene {
    /// The floor (a large thin box under z = 0), `scene`'s table, and its objects, each at the
    /// pose `pose_of(name)` gives (their scene placement if `None`).
    pub fn from_scene(scene: &Scene, pose_of: &dyn Fn(&str) -> Option<Isometry3<f64>>) -> Self {
        let mut items = Vec::new();
        let mut push = |name: &str, class: &str, hit: Hit, iso: Isometry3<f64>, color| {
            let radius = match hit {
                Hit::Floor => f32::INFINITY,
                Hit::Box(h) => (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt(),
                Hit::Cylinder(r, hh) => (r * r + hh * hh).sqrt(),
                Hit::Sphere(r) => r,
            };
            let c = iso.translation.vector;
            items.push(RenderItem {
                hit,
                to_local: Frame32::world_to_local(&iso),
                name: name.into(),
                class: class.into(),
                centre: [c.x as f32, c.y as f32, c.z as f32],
                radius,
                color,
            });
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
            let hit = match &o.shape {
                ShapeSpec::Box { half_extents: h } => Hit::Box(h.map(|v| v as f32)),
                // The renderer draws a container as its closed cylinder.
                ShapeSpec::Cylinder { radius, height }
                | ShapeSpec::Container { radius, height, .. } => {
                    Hit::Cylinder(*radius as f32, (*height / 2.0) as f32)
                }
                ShapeSpec::Sphere { radius } => Hit::Sphere(*radius as f32),
            };
            let pose = pose_of(&o.name)
                .unwrap_or_else(|| crate::model::isometry_from_xyz_rpy(o.position, o.rpy));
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
        self.render_labelled(camera, k, noise, seed).0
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
        self.trace(camera, k, noise, seed, true)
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
        self.trace(camera, k, noise, seed, false).0
    }

    fn trace(
        &self,
        camera: &Isometry3<f64>,
        k: &Intrinsics,
        noise: &CameraNoise,
        seed: u64,
        with_depth: bool,
    ) -> (RgbdFrame, Vec<u16>) {
        let (w, h) = (k.width as usize, k.height as usize);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let gain = 1.0 + noise.light_variation * rng.random_range(-1.0..=1.0);
        let light = Vector3::new(0.3, -0.2, 1.0).normalize();
        let cam_r = camera.rotation.to_rotation_matrix().into_inner();
        let o = camera.translation.vector;
        let origin = Vector::new(o.x as f32, o.y as f32, o.z as f32);
        let mut rgb = vec![0u8; w * h * 3];
        let mut depth = vec![0f64; w * h];
        let mut labels = vec![u16::MAX; w * h];
        let cos_max = noise.max_incidence_deg.to_radians().cos();
        // Standard normal draws from a seeded table (a per-pixel Box-Muller would cost more
        // than the ray casting).
        let table: Vec<f64> = (0..4096).map(|_| gaussian(&mut rng)).collect();
        let draw =
            move |rng: &mut rand_chacha::ChaCha8Rng| table[(rng.random::<u32>() & 4095) as usize];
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
        // Per item, the pixels its bounding sphere may cover (a conservative window): a pixel
        // outside it skips the item, which the sphere test would have rejected anyway.
        let windows: Vec<PixelWindow> = self
            .items
            .iter()
            .map(|it| PixelWindow::of_sphere(it, camera, k))
            .collect();
        // The camera's centre in each item's frame, where every ray starts.
        let local_origins: Vec<[f32; 3]> = self
            .items
            .iter()
            .map(|it| it.to_local.point([origin.x, origin.y, origin.z]))
            .collect();
        // Each pixel's ray in the world is cam_r (x_u, y_v, 1): the column's part, cam_r's first
        // column times x_u, is worked out once a frame, the row's once a row.
        let column_parts: Vec<Vector3<f64>> = (0..w)
            .map(|u| cam_r.column(0) * ((u as f64 - k.cx) / k.fx))
            .collect();
        let mut row_items = Vec::with_capacity(self.items.len());
        for v in 0..h {
            // The items whose window meets this row, in the items' order (ties go to the
            // earlier item, as when every item was tested).
            row_items.clear();
            row_items.extend((0..self.items.len()).filter(|&i| windows[i].rows(v)));
            let row_part = cam_r.column(1) * ((v as f64 - k.cy) / k.fy);
            for (u, column_part) in column_parts.iter().enumerate() {
                // The pixel's ray in the world.
                let dw = ray_direction(column_part, &row_part, &cam_r);
                let dir = Vector::new(dw.x as f32, dw.y as f32, dw.z as f32);
                // The nearest hit: its distance, item and normal in the item's frame (turned
                // into the world's once, for the hit that stays nearest).
                let mut best: Option<(f32, usize, [f32; 3])> = None;
                let dd = dir.dot(dir);
                for &i in &row_items {
                    if !windows[i].columns(u) {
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
                let px = v * w + u;
                let Some((t, i, n)) = best else { continue };
                let n = match self.items[i].hit {
                    Hit::Floor => n,
                    _ => self.items[i].to_local.vector_to_world(n),
                };
                // Depth along the optical axis: t scales the ray whose z component is 1.
                let nw = Vector3::new(f64::from(n[0]), f64::from(n[1]), f64::from(n[2]));
                labels[px] = i as u16;
                if with_depth && seen_within(&nw, &dw, cos_max) {
                    depth[px] = f64::from(t);
                }
                let shade = 0.35 + 0.65 * nw.dot(&light).max(0.0);
                let col = self.items[i].color;
                for c in 0..3 {
                    let n_c = noise.color_sigma * draw(&mut rng);
                    let val = (col[c] * shade * gain * 255.0 + n_c).clamp(0.0, 255.0);
                    rgb[px * 3 + c] = val as u8;
                }
            }
        }
        // Edges shadow their far side; then depth noise and millimetre quantisation.
        let mut depth_mm = vec![0u16; if with_depth { w * h } else { 0 }];
        for v in 0..if with_depth { h } else { 0 } {
            for u in 0..w {
                let px = v * w + u;
                let z = depth[px];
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
                        let zn = depth[nv as usize * w + nu as usize];
                        zn > 0.0 && z - zn > noise.edge_jump_m
                    });
                if shadowed {
                    continue;
                }
                let zn = z + noise.depth_k * z * z * draw(&mut rng);
                depth_mm[px] = (zn * 1000.0).round().clamp(1.0, 65535.0) as u16;
            }
        }
        (
            RgbdFrame {
                intrinsics: *k,
                rgb,
                depth_mm,
            },
            labels,
        )
    }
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

/// The pixels (inclusive ranges of columns and rows) where an item may be seen: its bounding
/// sphere's projection, widened by [`PixelWindow::MARGIN`] pixels for rounding; the whole image
/// when the sphere reaches the camera's plane (and for the floor), none when it lies wholly
/// behind the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PixelWindow {
    u: (i64, i64),
    v: (i64, i64),
}

impl PixelWindow {
    /// Pixels added on every side of the projected sphere.
    const MARGIN: f64 = 2.0;

    fn of_sphere(it: &RenderItem, camera: &Isometry3<f64>, k: &Intrinsics) -> Self {
        let whole = Self {
            u: (i64::MIN, i64::MAX),
            v: (i64::MIN, i64::MAX),
        };
        let r = f64::from(it.radius);
        if !r.is_finite() {
            return whole;
        }
        let c = Vector3::new(
            f64::from(it.centre[0]),
            f64::from(it.centre[1]),
            f64::from(it.centre[2]),
        );
        let p = camera.inverse_transform_vector(&(c - camera.translation.vector));
        if p.z < -r - 1e-3 {
            // Wholly behind the camera: no ray meets it ahead.
            return Self {
                u: (1, 0),
                v: (1, 0),
            };
        }
        // 1 % of the radius and a millimetre of room: nearer the camera's plane than that, the
        // projection's bounds grow without bound, and the window is the whole image.
        if p.z <= r * 1.01 + 1e-3 {
            return whole;
        }
        // The planes through the camera's centre tangent to the sphere bound its silhouette:
        // along x, slopes x/z = (p_x p_z -+ r sqrt(p_x^2 + p_z^2 - r^2)) / (p_z^2 - r^2).
        let bounds = |q: f64, f: f64, c0: f64| {
            let d = p.z * p.z - r * r;
            let s = r * (q * q + p.z * p.z - r * r).sqrt();
            let (lo, hi) = ((q * p.z - s) / d, (q * p.z + s) / d);
            (
                (c0 + f * lo - Self::MARGIN).floor() as i64,
                (c0 + f * hi + Self::MARGIN).ceil() as i64,
            )
        };
        Self {
            u: bounds(p.x, k.fx, k.cx),
            v: bounds(p.y, k.fy, k.cy),
        }
    }

    #[inline]
    fn rows(&self, v: usize) -> bool {
        (self.v.0..=self.v.1).contains(&(v as i64))
    }

    #[inline]
    fn columns(&self, u: usize) -> bool {
        (self.u.0..=self.u.1).contains(&(u as i64))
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
    fn every_pixel_a_bounding_sphere_covers_lies_in_its_window() {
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
        let (mut covered, mut narrowed) = (0usize, 0usize);
        for it in &items {
            let window = PixelWindow::of_sphere(it, &camera, &k);
            let full = window.u.0 == i64::MIN;
            if !full && (window.u.1 - window.u.0 + 1) * (window.v.1 - window.v.0 + 1) < 80 * 60 {
                narrowed += 1;
            }
            let oc = Vector::new(it.centre[0], it.centre[1], it.centre[2]) - origin;
            let (oc2, r2) = (oc.dot(oc), it.radius * it.radius);
            for v in 0..60usize {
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
                        window.rows(v) && window.columns(u),
                        "pixel ({u}, {v}) of the sphere at {:?} r {} is outside {window:?}",
                        it.centre,
                        it.radius
                    );
                }
            }
        }
        // The check saw pixels covered, and windows smaller than the image.
        assert!(covered > 1000, "{covered}");
        assert!(narrowed > 20, "{narrowed} of {}", items.len());
    }
}
