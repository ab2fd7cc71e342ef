//! CRR's visual features (section 2.5.2) through OpenCV: the colour image binarised in HSV
//! between two thresholds (eqs. (2.6)-(2.7)), the binary image's moments and centroid
//! (eqs. (2.8)-(2.9)), and the two feature points beside the centroid on a line of -45 degrees,
//! apart in proportion to the region's size, in pixels and in normalised image coordinates.
//! The same binarisation finds a region of any colour (a container's, [`region`]), and
//! [`on_plane`] places its centroid where its ray meets a horizontal plane.

use opencv::core::{self, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use nalgebra::{Isometry3, Point3, Vector3};

use crate::msg::Intrinsics;

/// `[perception.color]`: the binarisation thresholds and the feature points' spread.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ColorConfig {
    /// epsilon_i: lower H, S, V (OpenCV's scale: H 0-180, S and V 0-255). A lower hue above the
    /// upper one wraps around red.
    pub lower: [u8; 3],
    /// epsilon_f: upper H, S, V.
    pub upper: [u8; 3],
    /// Each feature point lies this many times sqrt(m00) pixels from the centroid.
    pub spread: f64,
}

impl ColorConfig {
    /// The object's colour range.
    pub fn range(&self) -> HsvRange {
        HsvRange {
            lower: self.lower,
            upper: self.upper,
        }
    }
}

/// A colour as the eye tells it apart: the HSV range between two thresholds (eq. 2.7's
/// epsilon_i and epsilon_f, OpenCV's scale: H 0-180, S and V 0-255; a lower hue above the upper
/// one wraps around red).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HsvRange {
    pub lower: [u8; 3],
    pub upper: [u8; 3],
}

impl std::fmt::Display for HsvRange {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [h0, s0, v0] = self.lower;
        let [h1, s1, v1] = self.upper;
        write!(f, "HSV ({h0}, {s0}, {v0}) to ({h1}, {s1}, {v1})")
    }
}

/// The region of one colour in an image (eqs. 2.8-2.9 on its binary image).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Region {
    /// m00: its area (px).
    pub m00: f64,
    /// Its centroid (u, v) in pixels.
    pub centroid_px: [f64; 2],
    /// The same in normalised image coordinates.
    pub centroid: [f64; 2],
    /// Whether it touches the image's border (then it is seen in part, and its centroid is
    /// pulled towards the image).
    pub cut: bool,
}

/// The region of `range`'s colour in `rgb`: its area, centroid and whether the border cuts it.
pub fn region(rgb: &[u8], k: &Intrinsics, range: &HsvRange) -> Result<Region, ColorError> {
    let mask = binarize(rgb, k, range)?;
    let m = imgproc::moments(&mask, true)?;
    if m.m00 < 1.0 {
        return Err(ColorError::NotFound);
    }
    let mut nz = core::Vector::<core::Point>::new();
    core::find_non_zero(&mask, &mut nz)?;
    let b = imgproc::bounding_rect(&nz)?;
    let cut = b.x == 0
        || b.y == 0
        || b.x + b.width >= k.width as i32
        || b.y + b.height >= k.height as i32;
    let (u, v) = (m.m10 / m.m00, m.m01 / m.m00);
    Ok(Region {
        m00: m.m00,
        centroid_px: [u, v],
        centroid: [(u - k.cx) / k.fx, (v - k.cy) / k.fy],
        cut,
    })
}

/// Where the ray through the normalised image point `xy` of a camera at `camera` (its optical
/// frame: z ahead, x right, y down) meets the horizontal plane at height `z` (world); `None` if
/// the ray runs parallel to it or away from it.
pub fn on_plane(camera: &Isometry3<f64>, xy: [f64; 2], z: f64) -> Option<Point3<f64>> {
    let o = camera.translation.vector;
    let d = camera.rotation * Vector3::new(xy[0], xy[1], 1.0);
    if d.z.abs() < 1e-9 {
        return None;
    }
    let t = (z - o.z) / d.z;
    (t > 0.0).then(|| Point3::from(o + d * t))
}

/// The features of one image.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ColorFeatures {
    /// m00: the region's area (px).
    pub m00: f64,
    /// The centroid (u, v) in pixels, eq. (2.9).
    pub centroid_px: [f64; 2],
    /// The two feature points (u, v) in pixels, on the -45 degree line.
    pub points_px: [[f64; 2]; 2],
    /// The same in normalised image coordinates (x = (u - cx) / fx, y = (v - cy) / fy).
    pub points: [[f64; 2]; 2],
}

/// Why no features were found.
#[derive(Debug, thiserror::Error)]
pub enum ColorError {
    /// The image is not width x height x 3.
    #[error("the colour image has {got} bytes; {width} x {height} x 3 needs {want}")]
    Size {
        got: usize,
        width: u32,
        height: u32,
        want: usize,
    },
    /// No pixel lies between the thresholds.
    #[error("no pixel lies between the HSV thresholds: the object is not in view")]
    NotFound,
    /// OpenCV failed.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// The binary image of eq. (2.7): 255 where lower < HSV < upper (strictly, per channel).
pub fn binarize(rgb: &[u8], k: &Intrinsics, c: &HsvRange) -> Result<Mat, ColorError> {
    let (w, h) = (k.width as i32, k.height as i32);
    let want = (w * h * 3) as usize;
    if rgb.len() != want {
        return Err(ColorError::Size {
            got: rgb.len(),
            width: k.width,
            height: k.height,
            want,
        });
    }
    let mut img = Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(0.0))?;
    img.data_bytes_mut()?.copy_from_slice(rgb);
    let mut hsv = Mat::default();
    imgproc::cvt_color(&img, &mut hsv, imgproc::COLOR_RGB2HSV, 0)?;
    // Strict inequalities on integers: one step inside each threshold, except at the ends of
    // the scale (nothing lies beyond 0 or 255).
    let lo = |ch: usize| match c.lower[ch] {
        0 => 0.0,
        v => f64::from(v) + 1.0,
    };
    let hi = |ch: usize| match c.upper[ch] {
        255 => 255.0,
        v => f64::from(v) - 1.0,
    };
    let range = |h0: f64, h1: f64| -> Result<Mat, ColorError> {
        let mut m = Mat::default();
        core::in_range(
            &hsv,
            &Scalar::new(h0, lo(1), lo(2), 0.0),
            &Scalar::new(h1, hi(1), hi(2), 0.0),
            &mut m,
        )?;
        Ok(m)
    };
    if c.lower[0] <= c.upper[0] {
        range(lo(0), hi(0))
    } else {
        // Hue wraps through 180/0 (red).
        let a = range(lo(0), 180.0)?;
        let b = range(0.0, hi(0))?;
        let mut m = Mat::default();
        core::bitwise_or(&a, &b, &mut m, &core::no_array())?;
        Ok(m)
    }
}

/// The features of eqs. (2.8)-(2.9) and the two points.
pub fn features(rgb: &[u8], k: &Intrinsics, c: &ColorConfig) -> Result<ColorFeatures, ColorError> {
    let mask = binarize(rgb, k, &c.range())?;
    let m = imgproc::moments(&mask, true)?;
    if m.m00 < 1.0 {
        return Err(ColorError::NotFound);
    }
    let (uc, vc) = (m.m10 / m.m00, m.m01 / m.m00);
    // -45 degrees in the image (y down): up and to the right.
    let r = c.spread * m.m00.sqrt() / std::f64::consts::SQRT_2;
    let points_px = [[uc + r, vc - r], [uc - r, vc + r]];
    let norm = |p: [f64; 2]| [(p[0] - k.cx) / k.fx, (p[1] - k.cy) / k.fy];
    Ok(ColorFeatures {
        m00: m.m00,
        centroid_px: [uc, vc],
        points_px,
        points: [norm(points_px[0]), norm(points_px[1])],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn intrinsics(w: u32, h: u32) -> Intrinsics {
        Intrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: (w as f64 - 1.0) / 2.0,
            cy: (h as f64 - 1.0) / 2.0,
            width: w,
            height: h,
        }
    }

    /// A grey image with a blue square of side `n` at column `u0`, row `v0`.
    fn square(w: u32, h: u32, u0: u32, v0: u32, n: u32) -> Vec<u8> {
        let mut rgb = vec![110u8; (w * h * 3) as usize];
        for v in v0..(v0 + n).min(h) {
            for u in u0..(u0 + n).min(w) {
                let i = ((v * w + u) * 3) as usize;
                rgb[i..i + 3].copy_from_slice(&[51, 89, 191]);
            }
        }
        rgb
    }

    const BLUE: HsvRange = HsvRange {
        lower: [100, 100, 40],
        upper: [125, 255, 255],
    };

    #[test]
    fn a_region_has_its_centroid_and_says_when_the_border_cuts_it() {
        let k = intrinsics(64, 48);
        let r = region(&square(64, 48, 10, 20, 8), &k, &BLUE).unwrap();
        assert_eq!(r.m00, 64.0);
        assert_eq!(r.centroid_px, [13.5, 23.5]);
        assert!((r.centroid[0] - (13.5 - 31.5) / 100.0).abs() < 1e-12);
        assert!(!r.cut);
        assert!(region(&square(64, 48, 60, 20, 8), &k, &BLUE).unwrap().cut);
        let green = HsvRange {
            lower: [55, 100, 40],
            upper: [80, 255, 255],
        };
        assert!(matches!(
            region(&square(64, 48, 10, 20, 8), &k, &green),
            Err(ColorError::NotFound)
        ));
    }

    #[test]
    fn a_ray_meets_the_plane_below_and_never_one_behind_or_beside() {
        // Looking straight down from 0.5 m: the optical z along world -z.
        let down = nalgebra::UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
        let cam = Isometry3::from_parts(nalgebra::Translation3::new(0.3, 0.1, 0.5), down);
        let p = on_plane(&cam, [0.0, 0.0], 0.0).unwrap();
        assert!((p - Point3::new(0.3, 0.1, 0.0)).norm() < 1e-12);
        // x right in the image is world +x; y down is world -y (rolled by pi about x).
        let p = on_plane(&cam, [0.2, 0.1], 0.1).unwrap();
        assert!(
            (p - Point3::new(0.3 + 0.08, 0.1 - 0.04, 0.1)).norm() < 1e-12,
            "{p}"
        );
        assert!(
            on_plane(&cam, [0.0, 0.0], 0.6).is_none(),
            "the plane is behind the camera"
        );
        let ahead = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 0.5),
            nalgebra::UnitQuaternion::from_euler_angles(-std::f64::consts::FRAC_PI_2, 0.0, 0.0),
        );
        assert!(
            on_plane(&ahead, [0.0, 0.0], 0.0).is_none(),
            "a level ray never meets it"
        );
    }
}
