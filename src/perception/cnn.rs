//! CNN object recognition (iOA section 2.1): each object's image region, cut from the RGB-D
//! frame, masked to the object's own pixels and resized to 32x32, is classified by a small CNN
//! trained with PyTorch (`scripts/train_cnn.py`) on crops robotd renders itself
//! (`robotd dataset`), exported to ONNX (opset 13) and run here through OpenCV's DNN module.
//!
//! The input is 5 channels, channel-major (NCHW): R, G, B in [-0.5, 0.5]; the depth relative
//! to the object's centroid, (z - z_c) / 0.1 m clipped to [-1, 1]; and the object's mask (1 on
//! its pixels). Pixels that are not the object's are 0 in every channel.

use std::path::{Path, PathBuf};

use opencv::core::{Mat, MatTraitConstManual, MatTraitManual, Scalar, Size, Vector, VectorToVec};
use opencv::dnn::{self, NetTrait, NetTraitConst};
use opencv::imgproc;

use super::openset::OpenSet;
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
/// The commands that remake the shipped model and its unknown-object detector (named in every
/// model error).
pub const RETRAIN: &str = "robotd dataset --out data/cnn --scenes 6000 --seed 1 && \
     python3 scripts/train_cnn.py --data data/cnn --out models/object-cnn.onnx --seed 1 && \
     robotd dataset --calibrate models/object-cnn.onnx --scenes 2000 --seed 2";
/// The command that remakes the shipped model's unknown-object detector alone.
pub const CALIBRATE: &str =
    "robotd dataset --calibrate models/object-cnn.onnx --scenes 2000 --seed 2";
/// The class of an object the CNN has no class for.
pub const UNKNOWN: &str = "unknown";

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
    /// The unknown-object detector beside the model is missing or does not fit it.
    #[error(
        "the CNN model's unknown-object detector {path}: {reason}; remake it with: {CALIBRATE}"
    )]
    OpenSet { path: PathBuf, reason: String },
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

/// The object classifier: an ONNX network in OpenCV's DNN module, its class names and the
/// detector of objects it has no class for ([`super::openset`]).
pub struct Classifier {
    net: dnn::Net,
    /// Class names, in output order.
    pub classes: Vec<String>,
    open_set: Option<OpenSet>,
    /// The feature layer and the output layer, read in one forward pass.
    outputs: Vector<String>,
}

/// One object's class and the network's softmax score for it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Recognition {
    /// The most probable class (index into [`Classifier::classes`]).
    pub index: usize,
    /// Softmax probability of that class.
    pub score: f32,
    /// The crop's distance to the closest known class in the feature space (M(x),
    /// [`OpenSet::distance`]); 0 for a classifier without a detector.
    pub novelty: f64,
    /// Whether the crop is of a known class: its novelty is within the detector's threshold.
    /// If not, the object is "unknown" and `index` is only the nearest guess.
    pub known: bool,
}

/// One output row per crop.
type Rows = Vec<Vec<f32>>;

/// The detector's file beside the model at `path`: `<model>.openset.json`.
pub fn open_set_path(path: &Path) -> PathBuf {
    path.with_extension("openset.json")
}

impl Classifier {
    /// Loads the ONNX model at `path`, its sidecar `path` with extension `.json` and its
    /// unknown-object detector ([`open_set_path`]).
    pub fn load(path: &Path) -> Result<Self, CnnError> {
        let mut c = Self::load_closed_set(path)?;
        let file = open_set_path(path);
        let err = |reason: String| CnnError::OpenSet {
            path: file.clone(),
            reason,
        };
        let text = crate::persist::read_text(&file).map_err(|e| err(e.to_string()))?;
        let stored: super::openset::OpenSetFile =
            serde_json::from_str(&text).map_err(|e| err(e.to_string()))?;
        if stored.classes != c.classes {
            return Err(err(format!(
                "it was calibrated for the classes {:?}, and the model has {:?}",
                stored.classes, c.classes
            )));
        }
        let layer = stored.layer.clone();
        let open = OpenSet::from_file(stored).map_err(|e| err(e.to_string()))?;
        let last = c.outputs.get(0)?;
        c.outputs = Vector::from_iter([layer.as_str(), last.as_str()]);
        let probe = c
            .forward(&[vec![0.0; CROP_LEN]])
            .map_err(|e| err(format!("its layer '{layer}' cannot be read: {e}")))?;
        if probe.0[0].len() != open.dim() {
            return Err(err(format!(
                "its layer '{layer}' gives {} features and the detector takes {}",
                probe.0[0].len(),
                open.dim()
            )));
        }
        c.open_set = Some(open);
        Ok(c)
    }

    /// Loads the ONNX model at `path` and its sidecar, without the unknown-object detector:
    /// every crop is then of one of its classes (for calibrating the detector).
    pub fn load_closed_set(path: &Path) -> Result<Self, CnnError> {
        if !path.is_file() {
            return Err(CnnError::Missing { path: path.into() });
        }
        let sidecar = path.with_extension("json");
        let corrupt = |reason: String| CnnError::Corrupt {
            path: path.into(),
            reason,
        };
        let info: ModelInfo = crate::persist::read_text(&sidecar)
            .map_err(|e| corrupt(format!("its sidecar {}: {e}", sidecar.display())))
            .and_then(|s| {
                serde_json::from_str(&s)
                    .map_err(|e| corrupt(format!("its sidecar {}: {e}", sidecar.display())))
            })?;
        let Some(p) = path.to_str() else {
            return Err(corrupt("the path is not UTF-8".into()));
        };
        crate::persist::check_regular(path, crate::persist::MAX_FILE_BYTES)
            .map_err(|e| corrupt(e.to_string()))?;
        let net = dnn::read_net_from_onnx(p).map_err(|e| corrupt(e.message))?;
        if net.empty().unwrap_or(true) {
            return Err(corrupt("OpenCV read an empty network".into()));
        }
        let outputs = net
            .get_unconnected_out_layers_names()
            .map_err(|e| corrupt(e.message))?;
        if outputs.len() != 1 {
            return Err(corrupt(format!(
                "the network has {} outputs; one, the class probabilities, is needed",
                outputs.len()
            )));
        }
        let mut c = Self {
            net,
            classes: info.classes,
            open_set: None,
            outputs,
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

    /// The unknown-object detector, if loaded.
    pub fn open_set(&self) -> Option<&OpenSet> {
        self.open_set.as_ref()
    }

    /// The network's layers (OpenCV's names for the ONNX nodes).
    pub fn layer_names(&self) -> Result<Vec<String>, CnnError> {
        Ok(self.net.get_layer_names()?.to_vec())
    }

    fn set_batch(&mut self, crops: &[Vec<f32>]) -> Result<(), CnnError> {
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
        Ok(())
    }

    /// Rows of one output blob, one per crop.
    fn rows(out: &Mat, n: usize) -> Result<Vec<Vec<f32>>, CnnError> {
        let flat = out.data_typed::<f32>()?;
        let k = flat.len() / n;
        Ok(flat.chunks_exact(k).map(<[f32]>::to_vec).collect())
    }

    /// The outputs of the layers in `self.outputs`, for each crop, in one forward pass: (the
    /// first, the last).
    fn forward(&mut self, crops: &[Vec<f32>]) -> Result<(Rows, Rows), CnnError> {
        self.set_batch(crops)?;
        let mut outs: Vector<Mat> = Vector::new();
        self.net.forward(&mut outs, &self.outputs)?;
        let first = Self::rows(&outs.get(0)?, crops.len())?;
        let last = Self::rows(&outs.get(outs.len() - 1)?, crops.len())?;
        Ok((first, last))
    }

    /// The outputs of layer `layer` (see [`Classifier::layer_names`]) for each crop.
    pub fn features(&mut self, crops: &[Vec<f32>], layer: &str) -> Result<Vec<Vec<f32>>, CnnError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        self.set_batch(crops)?;
        let out = self.net.forward_single(layer)?;
        Self::rows(&out, crops.len())
    }

    /// The class probabilities of each crop (one batch through the network).
    pub fn scores(&mut self, crops: &[Vec<f32>]) -> Result<Vec<Vec<f32>>, CnnError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        self.set_batch(crops)?;
        let out = self
            .net
            .forward_single(&self.outputs.get(self.outputs.len() - 1)?)?;
        Self::rows(&out, crops.len())
    }

    /// The most probable class of each crop, and whether it is of a known class at all.
    pub fn classify(&mut self, crops: &[Vec<f32>]) -> Result<Vec<Recognition>, CnnError> {
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let (features, scores) = match &self.open_set {
            Some(_) => self.forward(crops)?,
            None => (Vec::new(), self.scores(crops)?),
        };
        Ok(scores
            .into_iter()
            .enumerate()
            .map(|(i, s)| {
                let (index, score) = s
                    .iter()
                    .copied()
                    .enumerate()
                    .max_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                let (novelty, known) = match (&self.open_set, features.get(i)) {
                    (Some(o), Some(f)) => {
                        let m = o.distance(f);
                        (m, m <= o.threshold())
                    }
                    _ => (0.0, true),
                };
                Recognition {
                    index,
                    score,
                    novelty,
                    known,
                }
            })
            .collect())
    }
}
