//! Objects on the table: the points in and under the table plane removed, the rest above the
//! table's extent clustered by Euclidean distance between neighbouring pixels (the organised
//! cloud's grid gives the neighbours), each cluster described by its 3D centroid, an oriented
//! bounding box (one axis the plane's normal, the others the principal axes of its footprint),
//! the centre its hidden back implies, and its image region.
//!
//! Open choice, stated: the camera sees an object's front only, so the centroid of its points
//! lies in front of its middle (for an upright cylinder of radius r seen from the side, by up
//! to r pi / 4). The centre completes the footprint: seen from the camera, an object is taken
//! to be at least as deep as it is wide (true of bottles, bowls and cans; a box seen edge on
//! is deeper than that, and one seen face on shallower, by its proportions).

use nalgebra::{Matrix2, Point3, Vector2, Vector3};

use super::plane::{Plane, PlaneSettings, fit_plane};
use crate::msg::RgbdFrame;

/// Segmentation settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentSettings {
    /// The plane fit.
    pub plane: PlaneSettings,
    /// Points closer than this to the plane count as the table (m).
    pub above_m: f64,
    /// Points farther above the table than this are ignored (m).
    pub max_height_m: f64,
    /// Neighbouring pixels closer than this in 3D join a cluster (m).
    pub cluster_tolerance_m: f64,
    /// Smallest cluster kept (points).
    pub min_points: usize,
    /// The floor the robot stands on, in the optical frame, when the robot knows it (from its
    /// base pose and joints): a plane within 10 degrees and 5 cm of it is not a table. From
    /// 1.5 m away the floor fills most of the view, and the table is a small part of it.
    pub floor: Option<Plane>,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        Self {
            plane: PlaneSettings::default(),
            above_m: 0.012,
            max_height_m: 0.5,
            cluster_tolerance_m: 0.02,
            min_points: 60,
            floor: None,
        }
    }
}

/// An object found on the table.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DetectedObject {
    /// Centroid of its points (m, optical frame).
    pub centroid: [f64; 3],
    /// Its centre, with its hidden back completed (m, optical frame; see the module's note):
    /// the footprint's middle across the line of sight, its nearest point plus half the larger
    /// of its seen depth and width along it, and the middle of its seen height above the
    /// table (so that half its height above the centre is its highest point seen: the
    /// centroid of a bowl or a flowerpot, whose rim and inner wall the camera sees most of,
    /// lies centimetres above its middle).
    pub centre: [f64; 3],
    /// Oriented bounding box: centre, axes (unit, rows) and half extents along them.
    pub box_center: [f64; 3],
    /// Box axes: the plane's normal first, then the footprint's principal axes.
    pub box_axes: [[f64; 3]; 3],
    /// Half extents along the axes (m).
    pub box_half_extents: [f64; 3],
    /// Image region: u_min, v_min, u_max, v_max (px, inclusive).
    pub region: [u32; 4],
    /// Number of points.
    pub points: usize,
    /// The pixels (row-major indices).
    #[serde(skip)]
    pub pixels: Vec<usize>,
}

/// What the table-top perception found.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TableScene {
    /// The table plane.
    pub plane: Plane,
    /// Inlier points of the plane (on the quarter of the pixels the plane is fitted to).
    pub plane_inliers: usize,
    /// The table top seen: at most [`TABLE_POINTS`] of the plane's inliers, spread over them
    /// (m, optical frame). Their convex hull is the part of the table in view.
    pub table_points: Vec<[f64; 3]>,
    /// The objects, largest first.
    pub objects: Vec<DetectedObject>,
}

/// Why perception found nothing to report.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    /// Too few valid depth pixels.
    #[error("the depth image has {valid} valid pixels of {total}: nothing to fit a plane to")]
    NoDepth { valid: usize, total: usize },
    /// No plane was found.
    #[error("no plane found in the depth cloud (an empty scene?)")]
    NoPlane,
}

/// How many of the table plane's inliers a scene reports as the table top seen.
pub const TABLE_POINTS: usize = 64;

/// Smallest surface taken for a table (m^2): smaller planes are the tops of objects.
pub const MIN_TABLE_AREA_M2: f64 = 0.06;

/// A point this far (m) beyond a plane, along its pixel's ray, is seen through it.
pub const SEEN_THROUGH_M: f64 = 0.03;

/// The largest share of the points within a plane's image that may lie beyond it, for the
/// plane to be an opaque surface (a table): objects on it stand in front of it, and nothing
/// behind it can be seen through it. Random depth noise puts about half its points beyond any
/// plane through it.
pub const MAX_SEEN_THROUGH: f64 = 0.1;

/// Whether the plane with `inliers` (of `cloud`, whose points are at pixels `px` of an image
/// `w` wide) is a surface the camera sees, not one it sees through: of the points in each image
/// row between the leftmost and the rightmost inlier (a convex surface's image meets a row in
/// one span), at most [`MAX_SEEN_THROUGH`] lie [`SEEN_THROUGH_M`] or more beyond it.
fn opaque(plane: &Plane, inliers: &[usize], cloud: &[Point3<f64>], px: &[usize], w: usize) -> bool {
    // Each image row's span of inliers (empty where lo > hi).
    let rows = px.iter().map(|&p| p / w + 1).max().unwrap_or(0);
    let mut spans = vec![(usize::MAX, 0usize); rows];
    for &i in inliers {
        let (u, v) = (px[i] % w, px[i] / w);
        let span = &mut spans[v];
        span.0 = span.0.min(u);
        span.1 = span.1.max(u);
    }
    let (mut within, mut beyond) = (0usize, 0usize);
    for (i, p) in cloud.iter().enumerate() {
        let (u, v) = (px[i] % w, px[i] / w);
        let (lo, hi) = spans[v];
        if (lo..=hi).contains(&u) {
            within += 1;
            // The plane faces the camera (d > 0): beyond it is the negative side.
            if plane.distance(p) < -SEEN_THROUGH_M {
                beyond += 1;
            }
        }
    }
    (beyond as f64) <= MAX_SEEN_THROUGH * within as f64
}

/// The extent (m^2) of points in a plane: the area of their bounding rectangle in plane
/// coordinates.
fn plane_area(plane: &Plane, pts: &[Point3<f64>]) -> f64 {
    let (e1, e2) = plane_basis(&plane.n());
    let (lo, hi) = extent(pts.iter(), &e1, &e2);
    (hi.x - lo.x) * (hi.y - lo.y)
}

/// Two unit vectors spanning the plane normal to `n`.
fn plane_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let e1 = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = (e1 - n * n.dot(&e1)).normalize();
    (e1, n.cross(&e1))
}

/// The bounding rectangle of points in the plane coordinates (e1, e2).
fn extent<'a>(
    pts: impl Iterator<Item = &'a Point3<f64>>,
    e1: &Vector3<f64>,
    e2: &Vector3<f64>,
) -> (Vector2<f64>, Vector2<f64>) {
    let (mut lo, mut hi) = (
        Vector2::repeat(f64::INFINITY),
        Vector2::repeat(f64::NEG_INFINITY),
    );
    for p in pts {
        let q = Vector2::new(p.coords.dot(e1), p.coords.dot(e2));
        lo = lo.inf(&q);
        hi = hi.sup(&q);
    }
    (lo, hi)
}

/// The table: of up to three planes found in turn (each fit on what the previous left), the
/// one nearest the camera among those parallel to the largest (within 10 degrees), holding at
/// least three quarters as many points and at least [`MIN_TABLE_AREA_M2`] in extent: a table
/// seen from above stands nearer than the floor behind it, and the tops of objects on it are
/// smaller, and an opaque one ([`opaque`]): random depth has planes of many inliers, but every
/// one of them is seen through.
fn table_plane(
    cloud: &[Point3<f64>],
    px: &[usize],
    w: usize,
    s: &PlaneSettings,
    floor: Option<&Plane>,
) -> Result<(Plane, Vec<usize>), PerceptionError> {
    let mut left: Vec<usize> = (0..cloud.len()).collect();
    let mut planes: Vec<(Plane, Vec<usize>)> = Vec::new();
    for k in 0..3 {
        if left.len() < cloud.len() / 20 {
            break;
        }
        let sub: Vec<Point3<f64>> = left.iter().map(|&i| cloud[i]).collect();
        let settings = PlaneSettings {
            seed: s.seed.wrapping_add(k),
            ..*s
        };
        let Some((p, inl)) = fit_plane(&sub, &settings) else {
            break;
        };
        let inl: Vec<usize> = inl.iter().map(|&j| left[j]).collect();
        let mut is_in = vec![false; cloud.len()];
        for &i in &inl {
            is_in[i] = true;
        }
        left.retain(|&i| !is_in[i]);
        let is_floor = floor
            .is_some_and(|f| p.n().angle(&f.n()) < 10f64.to_radians() && (p.d - f.d).abs() < 0.05);
        if !is_floor {
            planes.push((p, inl));
        }
    }
    let (largest, most) = planes
        .iter()
        .max_by_key(|p| p.1.len())
        .map(|p| (p.0, p.1.len()))
        .ok_or(PerceptionError::NoPlane)?;
    planes
        .into_iter()
        .filter(|(p, inl)| {
            let pts: Vec<Point3<f64>> = inl.iter().map(|&i| cloud[i]).collect();
            inl.len() * 4 >= most * 3
                && inl.len() >= 100
                && p.n().angle(&largest.n()) < 10f64.to_radians()
                && plane_area(p, &pts) >= MIN_TABLE_AREA_M2
                && opaque(p, inl, cloud, px, w)
        })
        .min_by(|a, b| a.0.d.total_cmp(&b.0.d))
        .ok_or(PerceptionError::NoPlane)
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

/// Finds the table plane and the objects on it in `frame`.
pub fn perceive_table(
    frame: &RgbdFrame,
    s: &SegmentSettings,
) -> Result<TableScene, PerceptionError> {
    let k = &frame.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    let mut pts = vec![Point3::origin(); w * h];
    let mut valid = vec![false; w * h];
    // The plane is found on every other pixel in each direction (a quarter of the cloud).
    let mut cloud = Vec::new();
    let mut cloud_px = Vec::new();
    let mut n_valid = 0;
    for v in 0..h {
        for u in 0..w {
            if let Some(p) = frame.point(u, v) {
                let i = v * w + u;
                pts[i] = p;
                valid[i] = true;
                n_valid += 1;
                if u % 2 == 0 && v % 2 == 0 {
                    cloud.push(p);
                    cloud_px.push(i);
                }
            }
        }
    }
    if n_valid < 400 {
        return Err(PerceptionError::NoDepth {
            valid: n_valid,
            total: w * h,
        });
    }
    let (plane, inliers) = table_plane(&cloud, &cloud_px, w, &s.plane, s.floor.as_ref())?;
    // The table's extent in plane coordinates: a basis (e1, e2) in the plane.
    let n = plane.n();
    let (e1, e2) = plane_basis(&n);
    let (lo, hi) = extent(inliers.iter().map(|&i| &cloud[i]), &e1, &e2);
    // Points above the table, over its extent.
    let mut above = vec![false; w * h];
    for i in 0..w * h {
        if !valid[i] {
            continue;
        }
        let dist = plane.distance(&pts[i]);
        if dist > s.above_m && dist < s.max_height_m {
            let q = Vector2::new(pts[i].coords.dot(&e1), pts[i].coords.dot(&e2));
            if q.x >= lo.x && q.x <= hi.x && q.y >= lo.y && q.y <= hi.y {
                above[i] = true;
            }
        }
    }
    // Union-find over 4-neighbours.
    let mut parent: Vec<u32> = (0..(w * h) as u32).collect();
    let tol2 = s.cluster_tolerance_m * s.cluster_tolerance_m;
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            if !above[i] {
                continue;
            }
            for j in [
                if u + 1 < w { Some(i + 1) } else { None },
                if v + 1 < h { Some(i + w) } else { None },
            ]
            .into_iter()
            .flatten()
            {
                if above[j] && (pts[i] - pts[j]).norm_squared() < tol2 {
                    let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j as u32));
                    if a != b {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
    }
    let mut group_of = vec![u32::MAX; w * h];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, _) in above.iter().enumerate().filter(|(_, a)| **a) {
        let r = find(&mut parent, i as u32) as usize;
        if group_of[r] == u32::MAX {
            group_of[r] = groups.len() as u32;
            groups.push(Vec::new());
        }
        groups[group_of[r] as usize].push(i);
    }
    let mut objects: Vec<DetectedObject> = groups
        .into_iter()
        .filter(|g| g.len() >= s.min_points)
        .map(|g| describe(&g, &pts, w, &n, &e1, &e2))
        .collect();
    objects.sort_by_key(|o| std::cmp::Reverse(o.points));
    // The table top seen: a sample of the plane's inliers, spread over them.
    let every = inliers.len().div_ceil(TABLE_POINTS).max(1);
    let table_points = inliers
        .iter()
        .step_by(every)
        .map(|&i| {
            let p = &cloud[i];
            [p.x, p.y, p.z]
        })
        .collect();
    Ok(TableScene {
        plane,
        plane_inliers: inliers.len(),
        table_points,
        objects,
    })
}

/// The centre of the object whose points are `pixels` of `pts` (camera at the origin), centroid
/// `c`, on a plane of normal `n`: the footprint completed behind what the camera sees, as deep
/// as it is wide (see the module's note).
fn completed_centre(
    pixels: &[usize],
    pts: &[Point3<f64>],
    n: &Vector3<f64>,
    c: &Vector3<f64>,
) -> Vector3<f64> {
    // The line of sight to the centroid, along the plane.
    let along = c - n * n.dot(c);
    if along.norm() < 1e-9 {
        return *c;
    }
    let along = along.normalize();
    let across = n.cross(&along);
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for &i in pixels {
        let d = pts[i].coords - c;
        for (k, ax) in [along, across].iter().enumerate() {
            let x = d.dot(ax);
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
    }
    let depth = (hi[0] - lo[0]).max(hi[1] - lo[1]);
    c + along * (lo[0] + depth / 2.0) + across * ((lo[1] + hi[1]) / 2.0)
}

fn describe(
    pixels: &[usize],
    pts: &[Point3<f64>],
    w: usize,
    n: &Vector3<f64>,
    e1: &Vector3<f64>,
    e2: &Vector3<f64>,
) -> DetectedObject {
    let m = pixels.len() as f64;
    let c = pixels
        .iter()
        .fold(Vector3::zeros(), |a, &i| a + pts[i].coords)
        / m;
    // Footprint's principal axes in the plane.
    let mut cov = Matrix2::zeros();
    for &i in pixels {
        let d = pts[i].coords - c;
        let q = Vector2::new(d.dot(e1), d.dot(e2));
        cov += q * q.transpose();
    }
    let eig = cov.symmetric_eigen();
    let a = eig.eigenvectors.column(eig.eigenvalues.imax()).into_owned();
    let ax1 = (e1 * a.x + e2 * a.y).normalize();
    let ax2 = n.cross(&ax1);
    let axes = [*n, ax1, ax2];
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let (mut umin, mut vmin, mut umax, mut vmax) = (u32::MAX, u32::MAX, 0, 0);
    for &i in pixels {
        let d = pts[i].coords - c;
        for k in 0..3 {
            let x = d.dot(&axes[k]);
            lo[k] = lo[k].min(x);
            hi[k] = hi[k].max(x);
        }
        let (u, v) = ((i % w) as u32, (i / w) as u32);
        umin = umin.min(u);
        vmin = vmin.min(v);
        umax = umax.max(u);
        vmax = vmax.max(v);
    }
    let centre = c + axes
        .iter()
        .enumerate()
        .fold(Vector3::zeros(), |acc, (k, ax)| {
            acc + ax * ((lo[k] + hi[k]) / 2.0)
        });
    // The footprint completed at the centroid's height, raised or lowered to the middle of the
    // seen height (`completed_centre` moves it across the plane only).
    let completed = completed_centre(pixels, pts, n, &c) + n * ((lo[0] + hi[0]) / 2.0);
    DetectedObject {
        centroid: [c.x, c.y, c.z],
        centre: [completed.x, completed.y, completed.z],
        box_center: [centre.x, centre.y, centre.z],
        box_axes: axes.map(|a| [a.x, a.y, a.z]),
        box_half_extents: std::array::from_fn(|k| (hi[k] - lo[k]) / 2.0),
        region: [umin, vmin, umax, vmax],
        points: pixels.len(),
        pixels: pixels.to_vec(),
    }
}
