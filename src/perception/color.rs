//! CRR's visual features (section 2.5.2) through OpenCV: the colour image binarised in HSV
//! between two thresholds (eqs. (2.6)-(2.7)), the binary image's moments and centroid
//! (eqs. (2.8)-(2.9)), and the two feature points beside the centroid on a line of -45 degrees,
//! apart in proportion to the region's size, in pixels and in normalised image coordinates.

use opencv::core::{self, Mat, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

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
pub fn binarize(rgb: &[u8], k: &Intrinsics, c: &ColorConfig) -> Result<Mat, ColorError> {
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
    let mask = binarize(rgb, k, c)?;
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
