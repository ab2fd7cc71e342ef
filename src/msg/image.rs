//! Camera images as messages: pinhole intrinsics, RGB-D frames (Mybot-KSR's head) and colour
//! frames (the TX-40's eye in hand), with the frame's place on the camera schedule.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics (px).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along x.
    pub fx: f64,
    /// Focal length along y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
}

impl Intrinsics {
    /// A robot camera's intrinsics.
    pub fn of(c: &crate::robot::CameraSpec) -> Self {
        Self {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
        }
    }

    /// The intrinsics of the camera read `b` x `b` binned (each sample the mean of b x b
    /// pixels): focal lengths and size divided by b, the principal point moved to the binned
    /// pixel grid.
    pub fn binned(&self, b: u32) -> Self {
        let b = b.max(1);
        let f = f64::from(b);
        Self {
            fx: self.fx / f,
            fy: self.fy / f,
            cx: (self.cx + 0.5) / f - 0.5,
            cy: (self.cy + 0.5) / f - 0.5,
            width: (self.width / b).max(1),
            height: (self.height / b).max(1),
        }
    }
}

/// One RGB-D frame: colour (RGB, row-major) and depth in millimetres (0: no return).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RgbdFrame {
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// RGB bytes, 3 per pixel.
    pub rgb: Vec<u8>,
    /// Depth (mm), 0 where there is no return.
    pub depth_mm: Vec<u16>,
}

impl RgbdFrame {
    /// The 3D point (optical frame, m) of pixel (u, v), if it has a return.
    pub fn point(&self, u: usize, v: usize) -> Option<Point3<f64>> {
        let k = &self.intrinsics;
        let d = *self.depth_mm.get(v * k.width as usize + u)?;
        if d == 0 {
            return None;
        }
        let z = f64::from(d) / 1000.0;
        Some(Point3::new(
            (u as f64 - k.cx) / k.fx * z,
            (v as f64 - k.cy) / k.fy * z,
            z,
        ))
    }
}

/// A colour frame (no depth): the TX-40's eye-in-hand camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ColorFrame {
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// RGB bytes, 3 per pixel.
    pub rgb: Vec<u8>,
}

/// What a camera delivers: depth with the colour, or colour alone.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum CameraImage {
    /// Colour and depth (Mybot-KSR's head).
    Rgbd(RgbdFrame),
    /// Colour only (the TX-40's flange).
    Color(ColorFrame),
}

impl CameraImage {
    /// The intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        match self {
            CameraImage::Rgbd(f) => &f.intrinsics,
            CameraImage::Color(f) => &f.intrinsics,
        }
    }

    /// The colour bytes.
    pub fn rgb(&self) -> &[u8] {
        match self {
            CameraImage::Rgbd(f) => &f.rgb,
            CameraImage::Color(f) => &f.rgb,
        }
    }
}

/// A frame of the camera's schedule (`[schedule] camera_period_us`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraFrame {
    /// Camera ticks before this one.
    pub seq: u64,
    /// Simulated time of the exposure (us).
    pub stamp_us: u64,
    /// The image.
    pub image: CameraImage,
}
