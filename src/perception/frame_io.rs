//! Recorded RGB-D frames on disk: colour as an 8-bit PNG (or any image OpenCV reads), depth as a
//! 16-bit single-channel PNG in millimetres (0: no return), read and written through OpenCV's
//! imgcodecs; and the annotated view of what perception found (boxes and labels, as in the
//! iOA paper's Fig. 8).

use std::path::{Path, PathBuf};

use opencv::core::{Mat, MatTraitConst, MatTraitConstManual, Point, Rect, Scalar, Vector};
use opencv::{imgcodecs, imgproc};

use crate::msg::{Intrinsics, RgbdFrame};

/// Why a recorded frame cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The file is missing or not an image OpenCV can decode.
    #[error("cannot read {0} as an image (missing, or not a format OpenCV decodes)")]
    Unreadable(PathBuf),
    /// The image could not be written.
    #[error("cannot write {0} (does its directory exist, and does its name end in .png?)")]
    Unwritable(PathBuf),
    /// The depth image is not 16-bit single-channel.
    #[error(
        "{path} is not a 16-bit single-channel depth image in millimetres (it has {channels} \
         channel(s) of {bits}-bit values)"
    )]
    DepthFormat {
        path: PathBuf,
        channels: i32,
        bits: u32,
    },
    /// Colour and depth differ in size.
    #[error("the colour image is {rgb:?} px but the depth image is {depth:?} px; they must match")]
    SizeMismatch { rgb: (u32, u32), depth: (u32, u32) },
    /// The depth image has no valid pixel.
    #[error("the depth image {0} is all zero (no valid return anywhere)")]
    NoDepth(PathBuf),
    /// An image OpenCV refuses to decode (too many pixels, a damaged header).
    #[error("{path}: OpenCV cannot decode it: {message}")]
    Decode { path: PathBuf, message: String },
    /// A frame too small to hold a table and an object.
    #[error(
        "the frame is {w} x {h} px; perception needs at least {MIN_SIDE_PX} x {MIN_SIDE_PX} px \
         to find a table plane and the objects on it"
    )]
    TooSmall { w: u32, h: u32 },
    /// A focal length no camera has.
    #[error(
        "focal lengths fx = {fx}, fy = {fy} px: each must be within [{}, {}] px",
        FOCAL_PX.start(),
        FOCAL_PX.end()
    )]
    Focal { fx: f64, fy: f64 },
    /// The principal point lies outside the image.
    #[error("the principal point ({cx}, {cy}) lies outside the {w}x{h} image")]
    Intrinsics { cx: f64, cy: f64, w: u32, h: u32 },
    /// OpenCV failed.
    #[error("OpenCV failed: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// The smallest side of a frame perception takes (px).
pub const MIN_SIDE_PX: u32 = 16;

/// The focal lengths a camera may have (px).
pub const FOCAL_PX: std::ops::RangeInclusive<f64> = 1.0..=100_000.0;

fn path_str(p: &Path) -> Result<&str, FrameError> {
    p.to_str().ok_or_else(|| FrameError::Unreadable(p.into()))
}

fn read(p: &Path, flags: i32) -> Result<Mat, FrameError> {
    crate::persist::check_regular(p, crate::persist::MAX_FILE_BYTES)
        .map_err(|_| FrameError::Unreadable(p.into()))?;
    let m = imgcodecs::imread(path_str(p)?, flags).map_err(|e| FrameError::Decode {
        path: p.into(),
        message: e
            .message
            .rsplit("error: ")
            .next()
            .unwrap_or(&e.message)
            .trim()
            .to_owned(),
    })?;
    if m.empty() {
        return Err(FrameError::Unreadable(p.into()));
    }
    Ok(m)
}

/// Reads a recorded frame: `rgb` (converted to RGB) and `depth` (16-bit mm) with intrinsics
/// `fx, fy, cx, cy` (the size comes from the images).
pub fn load_frame(rgb: &Path, depth: &Path, fxycxy: [f64; 4]) -> Result<RgbdFrame, FrameError> {
    let bgr = read(rgb, imgcodecs::IMREAD_COLOR)?;
    let d = read(
        depth,
        imgcodecs::IMREAD_ANYDEPTH | imgcodecs::IMREAD_ANYCOLOR,
    )?;
    if d.typ() != opencv::core::CV_16UC1 {
        return Err(FrameError::DepthFormat {
            path: depth.into(),
            channels: d.channels(),
            bits: match d.depth() {
                opencv::core::CV_8U | opencv::core::CV_8S => 8,
                opencv::core::CV_16U | opencv::core::CV_16S => 16,
                _ => 32,
            },
        });
    }
    let size = |m: &Mat| (m.cols() as u32, m.rows() as u32);
    if size(&bgr) != size(&d) {
        return Err(FrameError::SizeMismatch {
            rgb: size(&bgr),
            depth: size(&d),
        });
    }
    let (w, h) = size(&bgr);
    let [fx, fy, cx, cy] = fxycxy;
    if w < MIN_SIDE_PX || h < MIN_SIDE_PX {
        return Err(FrameError::TooSmall { w, h });
    }
    if !(FOCAL_PX.contains(&fx) && FOCAL_PX.contains(&fy)) {
        return Err(FrameError::Focal { fx, fy });
    }
    if !(0.0..w as f64).contains(&cx) || !(0.0..h as f64).contains(&cy) {
        return Err(FrameError::Intrinsics { cx, cy, w, h });
    }
    let mut rgb_m = Mat::default();
    imgproc::cvt_color(&bgr, &mut rgb_m, imgproc::COLOR_BGR2RGB, 0)?;
    let depth_mm: Vec<u16> = d.data_typed::<u16>()?.to_vec();
    if depth_mm.iter().all(|&z| z == 0) {
        return Err(FrameError::NoDepth(depth.into()));
    }
    Ok(RgbdFrame {
        intrinsics: Intrinsics {
            fx,
            fy,
            cx,
            cy,
            width: w,
            height: h,
        },
        rgb: rgb_m.data_bytes()?.to_vec(),
        depth_mm,
    })
}

fn rgb_to_bgr_mat(rgb: &[u8], w: u32, h: u32) -> Result<Mat, opencv::Error> {
    let m = Mat::new_rows_cols_with_data(h as i32, (w * 3) as i32, rgb)?;
    let m = m.reshape(3, h as i32)?;
    let mut bgr = Mat::default();
    imgproc::cvt_color(&m, &mut bgr, imgproc::COLOR_RGB2BGR, 0)?;
    Ok(bgr)
}

fn write(p: &Path, m: &Mat) -> Result<(), FrameError> {
    let name = p.to_str().ok_or_else(|| FrameError::Unwritable(p.into()))?;
    // OpenCV raises on a name without a known extension and returns false on a failed write.
    if !imgcodecs::imwrite(name, m, &Vector::new()).unwrap_or(false) {
        return Err(FrameError::Unwritable(p.into()));
    }
    Ok(())
}

/// Writes `frame` as `rgb` (8-bit colour PNG) and `depth` (16-bit PNG, mm).
pub fn save_frame(frame: &RgbdFrame, rgb: &Path, depth: &Path) -> Result<(), FrameError> {
    let k = &frame.intrinsics;
    write(rgb, &rgb_to_bgr_mat(&frame.rgb, k.width, k.height)?)?;
    let d = Mat::new_rows_cols_with_data(k.height as i32, k.width as i32, &frame.depth_mm)?;
    write(depth, &d.try_clone()?)
}

/// One box to draw: the image region (u_min, v_min, u_max, v_max) and its label.
pub struct Annotation {
    /// Region (px, inclusive).
    pub region: [u32; 4],
    /// Text drawn above it.
    pub label: String,
}

/// Writes the colour image of `frame` to `out` with each annotation's box and label drawn.
pub fn save_annotated(
    frame: &RgbdFrame,
    boxes: &[Annotation],
    out: &Path,
) -> Result<(), FrameError> {
    let k = &frame.intrinsics;
    let mut img = rgb_to_bgr_mat(&frame.rgb, k.width, k.height)?;
    let green = Scalar::new(40.0, 220.0, 40.0, 0.0);
    for b in boxes {
        let [u0, v0, u1, v1] = b.region.map(|x| x as i32);
        imgproc::rectangle(
            &mut img,
            Rect::new(u0, v0, u1 - u0 + 1, v1 - v0 + 1),
            green,
            2,
            imgproc::LINE_8,
            0,
        )?;
        let at = Point::new(u0, (v0 - 6).max(12));
        for (color, thick) in [(Scalar::all(0.0), 3), (green, 1)] {
            imgproc::put_text(
                &mut img,
                &b.label,
                at,
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.5,
                color,
                thick,
                imgproc::LINE_AA,
                false,
            )?;
        }
    }
    write(out, &img)
}

/// Writes the colour image `rgb` (of intrinsics `k`) to `out` with `current` feature points
/// (red circles) and `desired` ones (green crosses) drawn, and `caption` (CRR's VSI frames).
pub fn save_features(
    rgb: &[u8],
    k: &Intrinsics,
    current: &[[f64; 2]],
    desired: &[[f64; 2]],
    caption: &str,
    out: &Path,
) -> Result<(), FrameError> {
    let mut img = rgb_to_bgr_mat(rgb, k.width, k.height)?;
    let pt = |p: &[f64; 2]| Point::new(p[0].round() as i32, p[1].round() as i32);
    let (red, green) = (
        Scalar::new(40.0, 40.0, 255.0, 0.0),
        Scalar::new(40.0, 220.0, 40.0, 0.0),
    );
    for p in desired {
        imgproc::draw_marker(
            &mut img,
            pt(p),
            green,
            imgproc::MARKER_CROSS,
            14,
            2,
            imgproc::LINE_8,
        )?;
    }
    for p in current {
        imgproc::circle(&mut img, pt(p), 6, red, 2, imgproc::LINE_AA, 0)?;
    }
    imgproc::put_text(
        &mut img,
        caption,
        Point::new(6, 16),
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.45,
        Scalar::all(255.0),
        1,
        imgproc::LINE_AA,
        false,
    )?;
    write(out, &img)
}

/// A frame as perception saw it, to draw like the iOA paper's Fig. 8.
pub struct PerceivedFrame<'a> {
    /// The RGB-D frame.
    pub frame: &'a RgbdFrame,
    /// Each detected object's region (px, inclusive) and label.
    pub boxes: &'a [([u32; 4], String)],
    /// The region of the object the gaze tracks: an ellipse is drawn in it.
    pub tracked: Option<[u32; 4]>,
    /// The gaze point in the image (px): a circle is drawn at it.
    pub gaze: Option<[f64; 2]>,
    /// The table plane (optical frame): its inliers are removed from the depth image.
    pub plane: Option<super::Plane>,
    /// Drawn along the top.
    pub caption: &'a str,
    /// The scene seen from elsewhere (the robot at the table), drawn first, if there is one.
    pub witness: Option<&'a RgbdFrame>,
}

/// How near the table plane a depth pixel is removed as one of its inliers (m): the RANSAC
/// inlier distance.
const PLANE_REMOVED_M: f64 = 0.01;

/// Writes `p` to `out` as one PNG: on the left the colour image with each detected object's box
/// and label (green), an ellipse in the tracked one's box (yellow) and a circle at the gaze point
/// (red); on the right the depth image, near bright and far dark, with the table plane's
/// inliers and pixels without depth black; the caption along the top.
pub fn save_perceived(p: &PerceivedFrame, out: &Path) -> Result<(), FrameError> {
    let k = &p.frame.intrinsics;
    let (w, h) = (k.width as i32, k.height as i32);
    let mut rgb = rgb_to_bgr_mat(&p.frame.rgb, k.width, k.height)?;
    let (green, yellow, red) = (
        Scalar::new(40.0, 220.0, 40.0, 0.0),
        Scalar::new(0.0, 230.0, 255.0, 0.0),
        Scalar::new(40.0, 40.0, 255.0, 0.0),
    );
    let text = |img: &mut Mat, s: &str, at: Point, color: Scalar| -> Result<(), FrameError> {
        for (c, thick) in [(Scalar::all(0.0), 3), (color, 1)] {
            imgproc::put_text(
                img,
                s,
                at,
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.5,
                c,
                thick,
                imgproc::LINE_AA,
                false,
            )?;
        }
        Ok(())
    };
    for (region, label) in p.boxes {
        let [u0, v0, u1, v1] = region.map(|x| x as i32);
        imgproc::rectangle(
            &mut rgb,
            Rect::new(u0, v0, u1 - u0 + 1, v1 - v0 + 1),
            green,
            2,
            imgproc::LINE_8,
            0,
        )?;
        text(&mut rgb, label, Point::new(u0, (v0 - 6).max(12)), green)?;
    }
    if let Some([u0, v0, u1, v1]) = p.tracked.map(|r| r.map(|x| x as i32)) {
        imgproc::ellipse(
            &mut rgb,
            Point::new((u0 + u1) / 2, (v0 + v1) / 2),
            opencv::core::Size::new(((u1 - u0) / 2).max(1), ((v1 - v0) / 2).max(1)),
            0.0,
            0.0,
            360.0,
            yellow,
            2,
            imgproc::LINE_AA,
            0,
        )?;
    }
    if let Some([u, v]) = p.gaze
        && u.is_finite()
        && v.is_finite()
        && u.abs() < 1e5
        && v.abs() < 1e5
    {
        imgproc::circle(
            &mut rgb,
            Point::new(u.round() as i32, v.round() as i32),
            10,
            red,
            2,
            imgproc::LINE_AA,
            0,
        )?;
    }
    // Depth: the nearest pixel kept bright, the farthest dark; the plane's inliers removed.
    let kept: Vec<Option<f64>> = p
        .frame
        .depth_mm
        .iter()
        .enumerate()
        .map(|(i, &z)| {
            let zm = z as f64 * 1e-3;
            let (u, v) = ((i as i32 % w) as f64, (i as i32 / w) as f64);
            let pt = nalgebra::Point3::new((u - k.cx) / k.fx * zm, (v - k.cy) / k.fy * zm, zm);
            let on_plane = p
                .plane
                .is_some_and(|pl| pl.distance(&pt).abs() < PLANE_REMOVED_M);
            (z != 0 && !on_plane).then_some(zm)
        })
        .collect();
    let (near, far) = kept
        .iter()
        .flatten()
        .fold((f64::MAX, f64::MIN), |(a, b), &z| (a.min(z), b.max(z)));
    let span = (far - near).max(0.1);
    let grey: Vec<u8> = kept
        .iter()
        .map(|z| {
            z.map_or(0, |z| {
                (255.0 - 200.0 * ((z - near) / span).clamp(0.0, 1.0)) as u8
            })
        })
        .collect();
    let grey = Mat::new_rows_cols_with_data(h, w, &grey)?;
    let mut depth = Mat::default();
    imgproc::cvt_color(&grey, &mut depth, imgproc::COLOR_GRAY2BGR, 0)?;
    let mut panels = vec![rgb, depth];
    let mut left = 0;
    if let Some(f) = p.witness {
        let wk = &f.intrinsics;
        let seen = rgb_to_bgr_mat(&f.rgb, wk.width, wk.height)?;
        // As tall as the robot's own frames.
        let mut scaled = Mat::default();
        let sw = (wk.width as f64 * h as f64 / wk.height.max(1) as f64).round() as i32;
        imgproc::resize(
            &seen,
            &mut scaled,
            opencv::core::Size::new(sw.max(1), h),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        left = sw;
        panels.insert(0, scaled);
    }
    let mut row = Mat::default();
    let all: Vector<Mat> = Vector::from_iter(panels);
    opencv::core::hconcat(&all, &mut row)?;
    text(&mut row, p.caption, Point::new(8, 20), Scalar::all(255.0))?;
    if left > 0 {
        text(
            &mut row,
            "the robot at the table",
            Point::new(8, h - 10),
            Scalar::all(255.0),
        )?;
    }
    text(
        &mut row,
        "depth, table plane removed",
        Point::new(left + w + 8, h - 10),
        Scalar::all(255.0),
    )?;
    write(out, &row)
}
