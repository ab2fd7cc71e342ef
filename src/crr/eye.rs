//! What the TX-40's eye-in-hand camera tells the visual servo: the point features of the
//! object, measured each servo period.
//!
//! [`Eye`] renders the camera's view of the scene (the simulated camera of
//! `hardware::sim::camera`), finds the red object by CRR's HSV binarisation and moments
//! (`perception::color`, eqs. (2.6)-(2.9)) and returns the two feature points beside the
//! centroid on the -45 degree line. Their depth, which the interaction matrix of eq. (2.11)
//! needs and a colour camera does not measure, is estimated from the blob's area:
//! Z = Z* sqrt(m00* / m00), with Z* and m00* taken from the image taught at the goal
//! ([`Eye::teach`]). The camera is read binned (`binning` x `binning` pixels averaged into one,
//! by rendering at the reduced resolution) so that a servo iteration stays within its budget.
//!
//! [`ProjectedPoints`] is the ideal sensor of a visual-servoing simulator (ViSP's): given 3D
//! points projected exactly. The joint-limit experiment (Figs. 2.9-2.11) uses it, because its
//! rotation of the object about the optical axis is invisible to the -45 degree features of a
//! round blob.

use nalgebra::{Isometry3, Point3};

use crate::hardware::sim::camera::{CameraNoise, Intrinsics, RenderScene};
use crate::perception::color::{ColorConfig, ColorError, ColorFeatures, features};
use crate::robot::CameraSpec;
use crate::visuomotor::{PointFeature, ServoError, project_points};

/// A source of point features for the servo loop.
pub trait FeatureSensor {
    /// The features seen from the camera at `camera` (its optical frame in the world) at servo
    /// iteration `iteration`.
    fn measure(
        &mut self,
        camera: &Isometry3<f64>,
        iteration: u64,
    ) -> Result<Vec<PointFeature>, ServoError>;
}

/// Exactly projected 3D points (world frame): the ideal sensor.
pub struct ProjectedPoints(pub Vec<Point3<f64>>);

impl FeatureSensor for ProjectedPoints {
    fn measure(
        &mut self,
        camera: &Isometry3<f64>,
        _iteration: u64,
    ) -> Result<Vec<PointFeature>, ServoError> {
        project_points(&camera.inverse(), &self.0)
    }
}

/// One frame the eye kept (CRR's VSI mode): the colour image and what was found in it.
#[derive(Debug, Clone)]
pub struct EyeFrame {
    /// Servo iteration.
    pub iteration: u64,
    /// RGB bytes at the eye's (binned) resolution.
    pub rgb: Vec<u8>,
    /// The features found, if any.
    pub found: Option<ColorFeatures>,
}

/// The rendered eye-in-hand camera and CRR's colour features.
pub struct Eye {
    scene: RenderScene,
    /// The binned intrinsics the eye renders with.
    pub k: Intrinsics,
    color: ColorConfig,
    noise: CameraNoise,
    seed: u64,
    /// Depth and area at the goal (Z*, m00*), once taught.
    goal: Option<(f64, f64)>,
    /// Keep every n-th frame in [`Eye::kept`] (VSI), or none.
    pub keep_every: Option<u64>,
    /// The kept frames.
    pub kept: Vec<EyeFrame>,
}

/// The intrinsics of `camera` read with `binning` x `binning` pixels per sample.
pub fn binned(camera: &CameraSpec, binning: u32) -> Intrinsics {
    let b = f64::from(binning.max(1));
    let k = Intrinsics::of(camera);
    Intrinsics {
        fx: k.fx / b,
        fy: k.fy / b,
        cx: (k.cx + 0.5) / b - 0.5,
        cy: (k.cy + 0.5) / b - 0.5,
        width: (k.width / binning.max(1)).max(1),
        height: (k.height / binning.max(1)).max(1),
    }
}

impl Eye {
    /// An eye on `scene` with `camera`'s optics read binned by `binning`; colour noise from
    /// `seed`, constant illumination (CRR's lab is lit artificially).
    pub fn new(
        scene: RenderScene,
        camera: &CameraSpec,
        binning: u32,
        color: ColorConfig,
        seed: u64,
    ) -> Self {
        Self {
            scene,
            k: binned(camera, binning),
            color,
            noise: CameraNoise {
                light_variation: 0.0,
                ..CameraNoise::default()
            },
            seed,
            goal: None,
            keep_every: None,
            kept: Vec::new(),
        }
    }

    fn look(
        &self,
        camera: &Isometry3<f64>,
        iteration: u64,
    ) -> (Vec<u8>, Result<ColorFeatures, ColorError>) {
        let frame = self.scene.render(
            camera,
            &self.k,
            &self.noise,
            self.seed.wrapping_mul(1_000_003).wrapping_add(iteration),
        );
        let found = features(&frame.rgb, &self.k, &self.color);
        (frame.rgb, found)
    }

    /// Teaches the goal: the features seen from `camera_at_goal`, where the object's centre is
    /// `z_star` metres ahead; they are the desired features, and fix Z* and m00* for the depth
    /// estimate.
    pub fn teach(
        &mut self,
        camera_at_goal: &Isometry3<f64>,
        z_star: f64,
    ) -> Result<Vec<PointFeature>, ColorError> {
        let (_, found) = self.look(camera_at_goal, u64::MAX);
        let f = found?;
        self.goal = Some((z_star, f.m00));
        Ok(f.points
            .iter()
            .map(|p| PointFeature {
                x: p[0],
                y: p[1],
                z: z_star,
            })
            .collect())
    }
}

impl FeatureSensor for Eye {
    fn measure(
        &mut self,
        camera: &Isometry3<f64>,
        iteration: u64,
    ) -> Result<Vec<PointFeature>, ServoError> {
        let (rgb, found) = self.look(camera, iteration);
        if self.keep_every.is_some_and(|n| iteration % n.max(1) == 0) {
            self.kept.push(EyeFrame {
                iteration,
                rgb,
                found: found.as_ref().ok().cloned(),
            });
        }
        let f = found.map_err(|e| ServoError::NotSeen(e.to_string()))?;
        let (z_star, m00_star) = self
            .goal
            .ok_or(ServoError::NotSeen("no goal image was taught".into()))?;
        let z = z_star * (m00_star / f.m00).sqrt();
        Ok(f.points
            .iter()
            .map(|p| PointFeature {
                x: p[0],
                y: p[1],
                z,
            })
            .collect())
    }
}
