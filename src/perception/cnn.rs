//! CNN object recognition (iOA section 2.1): each object's image region, cut from the RGB-D
//! frame, masked to the object's own pixels and resized to 32x32, is classified by a small CNN
//! trained with PyTorch (`scripts/train_cnn.py`) on crops robotd renders itself
//! (`robotd dataset`), exported to ONNX (opset 13) and run here through OpenCV's DNN module.
//!
//! The input is 5 channels, channel-major (NCHW): R, G, B in [-0.5, 0.5]; the depth relative
//! to the object's centroid, (z - z_c) / 0.1 m clipped to [-1, 1]; and the object's mask (1 on
//! its pixels). Pixels that are not the object's are 0 in every channel.

use std::path::{Path, PathBuf};

use opencv::core::{Mat, MatTraitConstManual, MatTraitManual, Scalar, Size};
use opencv::dnn::{self, NetTrait, NetTraitConst};
use opencv::imgproc;

use super::segment::DetectedObject;
use crate::msg::RgbdFrame;

/// `[perception.cnn]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct CnnConfig {
    /// The ONNX model (relative paths: from the data root).
    pub model: PathBuf,
}

impl CnnConfig {
    /// The model's path: as given when absolute, else under the data root `data`.
    pub fn model_path(&self, data: &Path) -> PathBuf {
        if self.model.is_absolute() {
            self.model.clone()
        } else {
            data.join(&self.model)
        }
    }
}

/// The crops' side (px).
pub const CROP: usize = 32;
/// The crops' channels: R, G, B, relative depth, mask.
pub const CHANNELS: usize = 5;
/// Floats in one crop.
pub const CROP_LEN: usize = CHANNELS * CROP * CROP;
/// Depth relief that maps to +-1 in the depth channel (m).
const DEPTH_SCALE_M: f32 = 0.1;
/// The commands that remake the shipped model (named in every model error).
pub const RETRAIN: &str = "robotd dataset --out data/cnn --scenes 6000 --seed 1 && \
     python3 scripts/train_cnn.py --data data/cnn --out models/object-cnn.onnx --seed 1";

/// Why the classifier cannot run.
#[derive(Debug, thiserror::Error)]
pub enum CnnError {
    /// The model file is missing.
    #[error("the CNN model {path} does not exist; make it with: {RETRAIN}")]
    Missing { path: PathBuf },
    /// OpenCV could not read the model.
    #[error("the CNN model {path} could not be loaded ({reason}); remake it with: {RETRAIN}")]
    Corrupt { path: PathBuf, reason: String },
    /// The model's output does not match the class list.
    #[error(
        "the CNN model {path} gives {outputs} scores but {classes} classes are listed in its \
         sidecar {sidecar}; remake both with: {RETRAIN}"
    )]
    Classes {
        path: PathBuf,
        sidecar: PathBuf,
        outputs: usize,
        classes: usize,
    },
    /// OpenCV failed while running the network.
    #[error("OpenCV failed: {0}")]
    OpenCv(#[from] opencv::Error),
}

/// The crop of `obj` in `frame`, as the network's input (`CROP_LEN` floats, channel-major).
pub fn crop_input(frame: &RgbdFrame, obj: &DetectedObject) -> Result<Vec<f32>, opencv::Error> {
    let (w, h) = (
        frame.intrinsics.width as i64,
        frame.intrinsics.height as i64,
    );
    let [u0, v0, u1, v1] = obj.region.map(i64::from);
    // A square around the region, 10 % larger than its longer side.
    let side = (((u1 - u0 + 1).max(v1 - v0 + 1) as f64 * 1.1).ceil() as i64).max(4);
    let (cu, cv) = ((u0 + u1) / 2, (v0 + v1) / 2);
    let (su, sv) = (cu - side / 2, cv - side / 2);
    let zc = obj.centroid[2] as f32;
    let n = side as usize;
    // Channel-major planes at full resolution holding the object's own pixels, then each plane
    // resized by pixel-area averaging (OpenCV's INTER_AREA handles at most 4 channels at once).
    let mut src = vec![0f32; CHANNELS * n * n];
    for &i in &obj.pixels {
        let (u, v) = ((i as i64) % w, (i as i64) / w);
        let (x, y) = (u - su, v - sv);
        if !(0..side).contains(&x) || !(0..side).contains(&y) || v >= h {
            continue;
        }
        let o = y as usize * n + x as usize;
        for c in 0..3 {
            src[c * n * n + o] = frame.rgb[i * 3 + c] as f32 / 255.0 - 0.5;
        }
        let z = frame.depth_mm[i];
        if z > 0 {
            src[3 * n * n + o] = ((z as f32 / 1000.0 - zc) / DEPTH_SCALE_M).clamp(-1.0, 1.0);
        }
        src[4 * n * n + o] = 1.0;
    }
    let mut out = vec![0f32; CROP_LEN];
    for (plane, dst) in src
        .chunks_exact(n * n)
        .zip(out.chunks_exact_mut(CROP * CROP))
    {
        let m = Mat::new_rows_cols_with_data(side as i32, side as i32, plane)?;
        let mut small = Mat::default();
        imgproc::resize(
            &m,
            &mut small,
            Size::new(CROP as i32, CROP as i32),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )?;
        dst.copy_from_slice(small.data_typed::<f32>()?);
    }
    Ok(out)
}

/// The model's sidecar: the class names in output order (`<model>.json`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ModelInfo {
    /// Class names, in the order of the network's outputs.
    pub classes: Vec<String>,
    /// Anything else the training script recorded (seed, accuracy, ...).
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// The object classifier: an ONNX network in OpenCV's DNN module and its class names.
pub struct Classifier {
    net: dnn::Net,
    /// Class names, in output order.
    pub classes: Vec<String>,
}

/// One object's class and the network's softmax score for it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Recognition {
    /// Class index (into [`Classifier::classes`]).
    pub index: usize,
    /// Softmax probability of that class.
    pub score: f32,
}

impl Classifier {
    /// Loads the ONNX model at `path` and its sidecar `path` with extension `.json`.
    pub fn load(path: &Path) -> Result<Self, CnnError> {
        if !path.is_file() {
            return Err(CnnError::Missing { path: path.into() });
        }
        let sidecar = path.with_extension("json");
        let corrupt = |reason: String| CnnError::Corrupt {
            path: path.into(),
            reason,
        };
        let info: ModelInfo = std::fs::read_to_string(&sidecar)
            .map_err(|e| corrupt(format!("its sidecar {}: {e}", sidecar.display())))
            .and_then(|s| {
                serde_json::from_str(&s)
                    .map_err(|e| corrupt(format!("its sidecar {}: {e}", sidecar.display())))
            })?;
        let Some(p) = path.to_str() else {
            return Err(corrupt("the path is not UTF-8".into()));
        };
        let net = dnn::read_net_from_onnx(p).map_err(|e| corrupt(e.message))?;
        if net.empty().unwrap_or(true) {
            return Err(corrupt("OpenCV read an empty network".into()));
        }
        let mut c = Self {
            net,
            classes: info.classes,
        };
        // One forward pass checks the network runs and its output matches the class list.
        let out = c
            .scores(&[vec![0.0; CROP_LEN]])
            .map_err(|e| corrupt(e.to_string()))?;
        if out[0].len() != c.classes.len() {
            return Err(CnnError::Classes {
                path: path.into(),
                sidecar,
                outputs: out[0].len(),
                classes: c.classes.len(),
            });
        }
        Ok(c)
    }

    /// The class probabilities of each crop (one batch through the network).
    pub fn scores(&mut self, crops: &[Vec<f32>]) -> Result<Vec<Vec<f32>>, CnnError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let dims = [
            crops.len() as i32,
            CHANNELS as i32,
            CROP as i32,
            CROP as i32,
        ];
        let mut blob = Mat::new_nd_with_default(&dims, opencv::core::CV_32F, Scalar::all(0.0))?;
        {
            let data = blob.data_typed_mut::<f32>()?;
            for (dst, crop) in data.chunks_exact_mut(CROP_LEN).zip(crops) {
                dst.copy_from_slice(crop);
            }
        }
        self.net.set_input(&blob, "", 1.0, Scalar::default())?;
        let out = self.net.forward_single("")?;
        let flat = out.data_typed::<f32>()?;
        let k = flat.len() / crops.len();
        Ok(flat.chunks_exact(k).map(<[f32]>::to_vec).collect())
    }

    /// The most probable class of each crop.
    pub fn classify(&mut self, crops: &[Vec<f32>]) -> Result<Vec<Recognition>, CnnError> {
        Ok(self
            .scores(crops)?
            .into_iter()
            .map(|s| {
                let (index, score) = s
                    .iter()
                    .copied()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                Recognition { index, score }
            })
            .collect())
    }
}
