//! The robot's own body filtered out of a depth image, as ROS's `robot_self_filter` does: the
//! links' collision shapes (from the URDF) are posed by forward kinematics of the measured
//! joint states, each grown by a padding, and every depth pixel whose point lies inside one is
//! dropped (no return), so that an arm or a hand in view is never clustered as an object. What
//! the hand holds lies outside the padded fingers and stays.
//!
//! The padding covers what the measured joints do not: the lag of the joint states behind the
//! frame (at most a CAN cycle or two), the depth noise, and the shading at a link's rim.

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use crate::model::{Geometry, LinkId, RobotModel};
use crate::msg::RgbdFrame;

/// `[perception.self_filter]` settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelfFilterSettings {
    /// How far beyond each collision shape a point is taken for the robot's body (m).
    pub padding_m: f64,
}

impl Default for SelfFilterSettings {
    fn default() -> Self {
        Self { padding_m: 0.03 }
    }
}

impl SelfFilterSettings {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.padding_m.is_finite() && (0.0..=0.2).contains(&self.padding_m)) {
            return Err(format!(
                "padding_m = {}: must be in [0, 0.2] m",
                self.padding_m
            ));
        }
        Ok(())
    }
}

/// One collision shape of a link.
#[derive(Debug, Clone)]
struct BodyShape {
    link: LinkId,
    origin: Isometry3<f64>,
    geometry: Geometry,
    /// The radius of a sphere about the shape's origin that holds it.
    radius: f64,
}

/// The robot's body, to filter out of its camera's depth images.
#[derive(Debug, Clone)]
pub struct SelfFilter {
    shapes: Vec<BodyShape>,
    padding: f64,
    /// The hands' links (each palm and what hangs from it), for [`SelfFilter::touching`].
    hands: Vec<LinkId>,
    /// Each link's name.
    names: Vec<String>,
}

/// How far beyond the padding an object's nearest point may lie from a hand for the object
/// to touch it (m): what is left of a held object next to the filtered fingers.
pub const TOUCH_M: f64 = 0.015;

/// Points nearer the camera than this are not tested (m): no depth camera returns them.
const NEAR_M: f64 = 0.05;

impl SelfFilter {
    /// The filter of `model`'s collision shapes, grown by `settings.padding_m`.
    pub fn new(model: &RobotModel, settings: &SelfFilterSettings) -> Self {
        let shapes = model
            .links
            .iter()
            .enumerate()
            .flat_map(|(link, l)| {
                l.collisions.iter().map(move |s| BodyShape {
                    link,
                    origin: s.origin,
                    geometry: s.geometry.clone(),
                    radius: match s.geometry {
                        Geometry::Box { half_extents } => half_extents.norm(),
                        Geometry::Cylinder { radius, length } => radius.hypot(length / 2.0),
                        Geometry::Capsule { radius, length } => radius + length / 2.0,
                        Geometry::Sphere { radius } => radius,
                    },
                })
            })
            .collect();
        Self {
            shapes,
            padding: settings.padding_m,
            hands: Vec::new(),
            names: model.links.iter().map(|l| l.name.clone()).collect(),
        }
    }

    /// The filter, with the hands whose palms are `palms` (a palm and the fingers that hang
    /// from it) for [`SelfFilter::touching`].
    pub fn with_hands(mut self, model: &RobotModel, palms: &[LinkId]) -> Self {
        self.hands = palms.iter().flat_map(|&p| model.subtree(p)).collect();
        self
    }

    /// The hand link that the object seen in the box of centre `centre`, unit `axes` and
    /// `half_extents` (the world's frame, as perception completes an object behind what the
    /// camera sees) touches, if any, by name: the one nearest the box, if it lies within the
    /// padding and [`TOUCH_M`] of it. The box is sampled on a 5 x 5 x 5 grid, its faces
    /// included; the links at `links` (world, indexed by link).
    pub fn touching(
        &self,
        links: &[Isometry3<f64>],
        centre: [f64; 3],
        axes: [[f64; 3]; 3],
        half_extents: [f64; 3],
    ) -> Option<&str> {
        let reach = self.padding + TOUCH_M;
        let c = nalgebra::Vector3::from(centre);
        let steps = [-1.0, -0.5, 0.0, 0.5, 1.0];
        let mut points = Vec::with_capacity(125);
        for a in steps {
            for b in steps {
                for g in steps {
                    let p = c
                        + nalgebra::Vector3::from(axes[0]) * (a * half_extents[0])
                        + nalgebra::Vector3::from(axes[1]) * (b * half_extents[1])
                        + nalgebra::Vector3::from(axes[2]) * (g * half_extents[2]);
                    points.push(Point3::from(p));
                }
            }
        }
        let size = nalgebra::Vector3::from(half_extents).norm();
        let mut best: Option<(f64, LinkId)> = None;
        for s in self.shapes.iter().filter(|s| self.hands.contains(&s.link)) {
            let Some(link) = links.get(s.link) else {
                continue;
            };
            let pose = link * s.origin;
            if (pose.translation.vector - c).norm() > s.radius + size + reach {
                continue;
            }
            let to_local = pose.inverse();
            for p in &points {
                let d = distance(&s.geometry, &(to_local * p));
                if d <= reach && best.is_none_or(|b| d < b.0) {
                    best = Some((d, s.link));
                }
            }
        }
        best.map(|b| self.names[b.1].as_str())
    }

    /// Drops from `frame`'s depth every pixel whose point lies within the robot's padded body,
    /// the camera's optical frame being `camera` and the links at `links` (both in one frame,
    /// the world's, indexed by link). Returns how many pixels it dropped.
    pub fn apply(
        &self,
        frame: &mut RgbdFrame,
        camera: &Isometry3<f64>,
        links: &[Isometry3<f64>],
    ) -> usize {
        let k = frame.intrinsics;
        let (w, h) = (k.width as usize, k.height as usize);
        if frame.depth_mm.len() != w * h || w == 0 || h == 0 {
            return 0;
        }
        let to_camera = camera.inverse();
        let mut dropped = 0;
        for s in &self.shapes {
            let Some(link) = links.get(s.link) else {
                continue;
            };
            // The shape in the camera's optical frame, and its padded bounding sphere.
            let pose = to_camera * link * s.origin;
            let c = pose.translation.vector;
            let r = s.radius + self.padding;
            if c.z + r <= NEAR_M {
                continue;
            }
            let Some([u0, u1, v0, v1]) = pixel_bounds(&c, r, &k, w, h) else {
                continue;
            };
            let to_local = pose.inverse();
            // Depths (mm) the sphere spans: a pixel beyond them is not the shape's.
            let (d0, d1) = (
                ((c.z - r).max(NEAR_M) * 1e3) as u16,
                ((c.z + r) * 1e3).ceil() as u16,
            );
            for v in v0..=v1 {
                let y = (v as f64 - k.cy) / k.fy;
                for u in u0..=u1 {
                    let px = v * w + u;
                    let d = frame.depth_mm[px];
                    if d == 0 || d < d0 || d > d1 {
                        continue;
                    }
                    let z = f64::from(d) * 1e-3;
                    let p = Point3::new((u as f64 - k.cx) / k.fx * z, y * z, z);
                    if inside(&s.geometry, &(to_local * p), self.padding) {
                        frame.depth_mm[px] = 0;
                        dropped += 1;
                    }
                }
            }
        }
        dropped
    }
}

/// The pixels (columns u0..=u1, rows v0..=v1) where the sphere of centre `c` (optical frame)
/// and radius `r` may be seen, conservatively; `None` off the image.
fn pixel_bounds(
    c: &nalgebra::Vector3<f64>,
    r: f64,
    k: &crate::msg::Intrinsics,
    w: usize,
    h: usize,
) -> Option<[usize; 4]> {
    // Only points at least NEAR_M ahead are tested: over the sphere's part there, x / z lies
    // between these (z within [zn, zf], all positive).
    let (zn, zf) = ((c.z - r).max(NEAR_M), c.z + r);
    let hi = |a: f64| if a >= 0.0 { a / zn } else { a / zf };
    let lo = |a: f64| if a >= 0.0 { a / zf } else { a / zn };
    let (x0, x1) = (lo(c.x - r), hi(c.x + r));
    let (y0, y1) = (lo(c.y - r), hi(c.y + r));
    let (u0, u1) = (k.cx + k.fx * x0, k.cx + k.fx * x1);
    let (v0, v1) = (k.cy + k.fy * y0, k.cy + k.fy * y1);
    if u1 < 0.0 || v1 < 0.0 || u0 > (w - 1) as f64 || v0 > (h - 1) as f64 {
        return None;
    }
    let clamp = |x: f64, n: usize| x.clamp(0.0, (n - 1) as f64);
    Some([
        clamp(u0.floor(), w) as usize,
        clamp(u1.ceil(), w) as usize,
        clamp(v0.floor(), h) as usize,
        clamp(v1.ceil(), h) as usize,
    ])
}

/// How far the shape-local point `p` lies outside `g` (m; 0 inside).
fn distance(g: &Geometry, p: &Point3<f64>) -> f64 {
    match *g {
        Geometry::Box { half_extents: he } => nalgebra::Vector3::new(
            (p.x.abs() - he.x).max(0.0),
            (p.y.abs() - he.y).max(0.0),
            (p.z.abs() - he.z).max(0.0),
        )
        .norm(),
        Geometry::Sphere { radius } => (p.coords.norm() - radius).max(0.0),
        Geometry::Cylinder { radius, length } => {
            let radial = (p.x.hypot(p.y) - radius).max(0.0);
            let axial = (p.z.abs() - length / 2.0).max(0.0);
            radial.hypot(axial)
        }
        Geometry::Capsule { radius, length } => {
            let z = p.z.clamp(-length / 2.0, length / 2.0);
            ((p.x * p.x + p.y * p.y + (p.z - z).powi(2)).sqrt() - radius).max(0.0)
        }
    }
}

/// Whether the shape-local point `p` lies within `g` grown by `pad`.
fn inside(g: &Geometry, p: &Point3<f64>, pad: f64) -> bool {
    distance(g, p) <= pad
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn a_point_is_inside_a_padded_shape_only_within_its_padding() {
        let b = Geometry::Box {
            half_extents: Vector3::new(0.1, 0.05, 0.02),
        };
        assert!(inside(&b, &Point3::new(0.0, 0.0, 0.0), 0.0));
        assert!(inside(&b, &Point3::new(0.12, 0.0, 0.0), 0.03));
        assert!(!inside(&b, &Point3::new(0.14, 0.0, 0.0), 0.03));
        // Beyond a corner, the distance counts, not each axis alone.
        assert!(!inside(&b, &Point3::new(0.125, 0.075, 0.0), 0.03));
        let c = Geometry::Capsule {
            radius: 0.03,
            length: 0.2,
        };
        assert!(inside(&c, &Point3::new(0.0, 0.0, 0.125), 0.0));
        assert!(!inside(&c, &Point3::new(0.0, 0.0, 0.135), 0.0));
        let cyl = Geometry::Cylinder {
            radius: 0.03,
            length: 0.2,
        };
        assert!(!inside(&cyl, &Point3::new(0.0, 0.0, 0.125), 0.0));
        assert!(inside(&cyl, &Point3::new(0.0, 0.0, 0.125), 0.03));
    }

    #[test]
    fn the_pixel_bounds_hold_every_pixel_the_sphere_projects_to() {
        let k = crate::msg::Intrinsics {
            width: 320,
            height: 240,
            fx: 262.5,
            fy: 262.5,
            cx: 159.5,
            cy: 119.5,
        };
        let c = Vector3::new(0.2, -0.1, 0.6);
        let r = 0.08;
        let [u0, u1, v0, v1] = pixel_bounds(&c, r, &k, 320, 240).unwrap();
        // Points on the sphere project within the bounds.
        for i in 0..2000 {
            let a = i as f64 * 0.7;
            let b = i as f64 * 1.3;
            let p = c + r * Vector3::new(a.cos() * b.sin(), a.sin() * b.sin(), b.cos());
            let (u, v) = (k.cx + k.fx * p.x / p.z, k.cy + k.fy * p.y / p.z);
            assert!(
                u >= u0 as f64 - 1e-9 && u <= u1 as f64 + 1e-9,
                "u {u} not in {u0}..{u1}"
            );
            assert!(v >= v0 as f64 - 1e-9 && v <= v1 as f64 + 1e-9);
        }
        // Far off to the side: nothing.
        assert!(pixel_bounds(&Vector3::new(5.0, 0.0, 0.5), 0.05, &k, 320, 240).is_none());
    }
}
