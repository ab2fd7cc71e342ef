//! The CNN's training data, rendered by robotd itself (a tool wiring the simulated camera's
//! renderer to iOA's perception): seeded table-top scenes seen by
//! Mybot-KSR's head camera from varied gaze directions, under varied lighting and sensor
//! noise, segmented by the same table-top perception that runs at inference, each cluster
//! labelled with the class of the object most of its pixels show. Occlusion comes from the
//! scenes themselves (objects hide parts of each other from the camera).
//!
//! Scene `i` of a dataset with seed `s` is drawn with seed `s * 2^32 + i`, so datasets of
//! different seeds share no scene: the held-out test uses a seed the training never saw.

use std::path::Path;

use nalgebra::Isometry3;
use rand::{RngExt, SeedableRng};

use crate::hardware::{CameraNoise, RenderScene};
use crate::msg::Intrinsics;
use crate::perception::Plane;
use crate::perception::cnn::{CROP, CROP_LEN, Classifier, CnnError, crop_input, open_set_path};
use crate::perception::openset::OpenSet;
use crate::perception::segment::{SegmentSettings, perceive_table};
use crate::perception::synthetic::{CLASSES, random_scene, table};
use crate::robot::RobotSpec;
use crate::task::Scene;

/// A cluster must be at least this share one object's pixels to be labelled with it.
const LABEL_PURITY: f64 = 0.6;

/// One labelled crop.
#[derive(Debug, Clone)]
pub struct Sample {
    /// The network input ([`CROP_LEN`] floats, channel-major).
    pub input: Vec<f32>,
    /// Index into [`CLASSES`].
    pub label: usize,
}

/// The seed of scene `i` of the dataset seeded `seed`.
pub fn scene_seed(seed: u64, i: u64) -> u64 {
    (seed << 32) | (i & 0xffff_ffff)
}

/// The head camera's pose with the neck at `pitch` and `yaw` (rad), the rest at home.
pub fn head_camera(spec: &RobotSpec, pitch: f64, yaw: f64) -> Isometry3<f64> {
    head_camera_at(spec, &spec.base_pose, pitch, yaw)
}

/// [`head_camera`] with the robot's base at `base`.
fn head_camera_at(spec: &RobotSpec, base: &Isometry3<f64>, pitch: f64, yaw: f64) -> Isometry3<f64> {
    let mut q = spec.home.clone();
    if let Some(d) = spec.dof("neck_pitch") {
        q[d] = pitch;
    }
    if let Some(d) = spec.dof("neck_yaw") {
        q[d] = yaw;
    }
    base * spec.model.link_pose(&q, spec.camera_link)
}

/// Where the head camera sees a scene from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Viewpoint {
    /// Beside the table, from the robot's home stance, the neck pitched 0.8 to 1.0 rad down
    /// (the training data's view).
    Beside,
    /// From 0.3 to 1.6 m further back, as the robot sees the table while it walks up to it,
    /// the neck pitched to bring a point of the table top to the image's centre row.
    Approaching,
}

/// The camera of `viewpoint`, drawn from `rng`.
fn draw_camera(
    spec: &RobotSpec,
    viewpoint: Viewpoint,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Isometry3<f64> {
    match viewpoint {
        Viewpoint::Beside => head_camera(
            spec,
            rng.random_range(0.8..1.0),
            rng.random_range(-0.2..0.2),
        ),
        Viewpoint::Approaching => {
            let back = rng.random_range(0.3..1.6);
            let base = spec.base_pose * nalgebra::Translation3::new(-back, 0.0, 0.0);
            let t = table();
            let target = nalgebra::Point3::new(
                rng.random_range(0.4..0.65),
                rng.random_range(-0.15..0.15),
                t.center[2] + t.half_extents[2],
            );
            let yaw = rng.random_range(-0.2..0.2);
            // The pitch (in 0.02 rad steps) that puts the target nearest the optical axis's row
            // (optical frame: z ahead, y down).
            let row_offset = |pitch: f64| {
                let p = head_camera_at(spec, &base, pitch, yaw).inverse() * target;
                if p.z > 0.0 {
                    (p.y / p.z).abs()
                } else {
                    f64::INFINITY
                }
            };
            let pitch = (0..=60)
                .map(|i| f64::from(i) * 0.02)
                .min_by(|a, b| row_offset(*a).total_cmp(&row_offset(*b)))
                .unwrap_or(0.5);
            head_camera_at(spec, &base, pitch, yaw)
        }
    }
}

/// The labelled crops of one rendered scene drawn with `scene_seed`, seen from `viewpoint` by
/// the head camera binned by `binning` (1: the sensor's full resolution).
pub fn scene_samples(
    spec: &RobotSpec,
    scene_seed: u64,
    viewpoint: Viewpoint,
    binning: u32,
) -> Result<Vec<Sample>, opencv::Error> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(scene_seed);
    let n = rng.random_range(1..=6);
    let scene = random_scene(n, rng.random());
    Ok(seen_crops(spec, &scene, viewpoint, &mut rng, binning)?
        .into_iter()
        .filter_map(|(input, class)| {
            // A cluster of the table's edge or the floor has no class.
            let label = CLASSES.iter().position(|c| c.0 == class)?;
            Some(Sample { input, label })
        })
        .collect())
}

/// The crops of `scene`'s objects as the head camera sees them, from a gaze, lighting and
/// sensor noise drawn with `seed`, each with the class of the object it shows (for scenes
/// of objects the CNN has no class for).
pub fn scene_object_crops(
    spec: &RobotSpec,
    scene: &Scene,
    seed: u64,
    viewpoint: Viewpoint,
    binning: u32,
) -> Result<Vec<(Vec<f32>, String)>, opencv::Error> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    seen_crops(spec, scene, viewpoint, &mut rng, binning)
}

/// Renders `scene` from a gaze of `viewpoint` drawn from `rng`, segments it and labels each cluster with the
/// class of the scene item most of its pixels show (clusters of no one item are left out).
fn seen_crops(
    spec: &RobotSpec,
    scene: &Scene,
    viewpoint: Viewpoint,
    rng: &mut rand_chacha::ChaCha8Rng,
    binning: u32,
) -> Result<Vec<(Vec<f32>, String)>, opencv::Error> {
    let cam = draw_camera(spec, viewpoint, rng);
    let noise = CameraNoise {
        light_variation: 0.25,
        color_sigma: rng.random_range(1.0..6.0),
        ..CameraNoise::default()
    };
    let rs = RenderScene::from_scene(scene, &|_| None);
    let k = Intrinsics::of(&spec.camera).binned(binning);
    let (frame, labels) = rs.render_labelled(&cam, &k, &noise, rng.random());
    let settings = SegmentSettings {
        floor: Some(Plane::floor_seen_from(&cam)),
        ..SegmentSettings::default()
    };
    let Ok(found) = perceive_table(&frame, &settings) else {
        return Ok(Vec::new());
    };
    // The pixels are counted by the scene object they show: counted by drawn item, no cluster
    // of a whole open box (five items) was pure enough to be labelled (boxes were 1.5 % of the
    // crops, and only their views of one wall).
    let object_of = rs.object_items();
    let mut out = Vec::new();
    for obj in &found.objects {
        let mut counts = vec![0usize; rs.items.len()];
        for &p in &obj.pixels {
            if let Some(&o) = object_of.get(labels[p] as usize) {
                counts[o] += 1;
            }
        }
        let Some((item, &hits)) = counts.iter().enumerate().max_by_key(|c| *c.1) else {
            continue;
        };
        if (hits as f64) < LABEL_PURITY * obj.pixels.len() as f64 {
            continue;
        }
        out.push((crop_input(&frame, obj)?, rs.items[item].class.clone()));
    }
    Ok(out)
}

/// Writes `data` as a little-endian NumPy `.npy` array of `shape` (format version 1.0).
fn write_npy<T: Copy>(
    path: &Path,
    descr: &str,
    shape: &[usize],
    data: &[T],
    bytes: impl Fn(T) -> Vec<u8>,
) -> std::io::Result<()> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let dims = if dims.len() == 1 {
        format!("{},", dims[0])
    } else {
        dims.join(", ")
    };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': ({dims}), }}");
    // Magic (6) + version (2) + length (2) + header + newline, padded to a multiple of 64.
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut buf = Vec::with_capacity(10 + header.len() + data.len() * 4);
    buf.extend_from_slice(b"\x93NUMPY\x01\x00");
    buf.extend_from_slice(&(header.len() as u16).to_le_bytes());
    buf.extend_from_slice(header.as_bytes());
    for &v in data {
        buf.extend_from_slice(&bytes(v));
    }
    crate::persist::write_atomic(path, &buf)
}

/// What [`write_dataset`] wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DatasetSummary {
    /// Scenes rendered.
    pub scenes: u64,
    /// Crops written.
    pub crops: usize,
    /// Crops per class, in [`CLASSES`] order.
    pub per_class: Vec<(String, usize)>,
}

/// Renders `scenes` scenes of the dataset seeded `seed` and writes `inputs.npy` (float32,
/// N x 5 x 32 x 32), `labels.npy` (int64, N) and `classes.json` into `out`; `progress(i)` is
/// called after each scene, and when it breaks (on an interrupt) the scenes rendered so far are
/// written as the dataset (`classes.json` says how many).
pub fn write_dataset(
    spec: &RobotSpec,
    out: &Path,
    scenes: u64,
    seed: u64,
    mut progress: impl FnMut(u64) -> std::ops::ControlFlow<()>,
) -> Result<DatasetSummary, DatasetError> {
    std::fs::create_dir_all(out).map_err(|e| DatasetError::Io(out.into(), e))?;
    let mut inputs = Vec::new();
    let mut labels = Vec::new();
    let mut rendered = 0;
    for i in 0..scenes {
        // The views the robot has in its runs: beside the table and walking up to it, at the
        // sensor's resolution and binned 2 x 2 as the brain reads it (as the calibration's).
        let viewpoint = if i % 4 < 2 {
            Viewpoint::Beside
        } else {
            Viewpoint::Approaching
        };
        for s in scene_samples(spec, scene_seed(seed, i), viewpoint, 1 + (i % 2) as u32)? {
            inputs.extend_from_slice(&s.input);
            labels.push(s.label as i64);
        }
        rendered = i + 1;
        if progress(rendered).is_break() {
            break;
        }
    }
    let scenes = rendered;
    let n = labels.len();
    let io = |p: &Path| {
        let p = p.to_path_buf();
        move |e| DatasetError::Io(p, e)
    };
    let p = out.join("inputs.npy");
    write_npy(&p, "<f4", &[n, 5, CROP, CROP], &inputs, |v| {
        v.to_le_bytes().to_vec()
    })
    .map_err(io(&p))?;
    debug_assert_eq!(inputs.len(), n * CROP_LEN);
    let p = out.join("labels.npy");
    write_npy(&p, "<i8", &[n], &labels, |v| v.to_le_bytes().to_vec()).map_err(io(&p))?;
    let classes: Vec<&str> = CLASSES.iter().map(|c| c.0).collect();
    let p = out.join("classes.json");
    let json = serde_json::json!({ "classes": classes, "seed": seed, "scenes": scenes });
    crate::persist::write_atomic(&p, json.to_string().as_bytes()).map_err(io(&p))?;
    let per_class = CLASSES
        .iter()
        .enumerate()
        .map(|(k, c)| {
            (
                c.0.to_string(),
                labels.iter().filter(|&&l| l == k as i64).count(),
            )
        })
        .collect();
    Ok(DatasetSummary {
        scenes,
        crops: n,
        per_class,
    })
}

/// The shrinkage of the unknown-object detector's covariance ([`OpenSet::fit`]).
pub const OPEN_SET_SHRINKAGE: f64 = 0.1;
/// The quantile of the calibration crops' novelty taken as the detector's threshold.
pub const OPEN_SET_QUANTILE: f64 = 0.995;

/// What [`calibrate_open_set`] fitted and wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CalibrationSummary {
    /// The detector's file.
    pub path: std::path::PathBuf,
    /// The feature layer.
    pub layer: String,
    /// Its feature length.
    pub dim: usize,
    /// Scenes rendered.
    pub scenes: u64,
    /// Crops the statistics came from.
    pub crops: usize,
    /// The threshold on the novelty M(x).
    pub threshold: f64,
}

/// Fits the unknown-object detector of the CNN `model` ([`crate::perception::openset`]) to the
/// features of its layer `layer` (default: its last ReLU, the penultimate features) on the
/// crops of `scenes` scenes of the dataset seeded `seed`, and writes it atomically beside the
/// model ([`open_set_path`]). Scenes cycle through the camera's full resolution and 2x2
/// binning (the two a run reads), each seen beside the table and while approaching it.
/// `progress(i)` is called after each scene; when it breaks (on an interrupt), nothing is
/// written, as a detector fitted on part of its data would not be the one asked for.
pub fn calibrate_open_set(
    spec: &RobotSpec,
    model: &Path,
    scenes: u64,
    seed: u64,
    layer: Option<&str>,
    mut progress: impl FnMut(u64) -> std::ops::ControlFlow<()>,
) -> Result<CalibrationSummary, DatasetError> {
    let mut cnn = Classifier::load_closed_set(model)?;
    let layers = cnn.layer_names()?;
    let layer = match layer {
        Some(l) if layers.iter().any(|n| n == l) => l.to_string(),
        Some(l) => {
            return Err(DatasetError::Calibration(format!(
                "the model has no layer '{l}'; its layers are: {}",
                layers.join(", ")
            )));
        }
        None => layers
            .iter()
            .rev()
            .find(|n| n.contains("Relu"))
            .cloned()
            .ok_or_else(|| {
                DatasetError::Calibration(format!(
                    "the model has no ReLU layer to read features from; name one with --layer \
                     (its layers: {})",
                    layers.join(", ")
                ))
            })?,
    };
    // The model's classes, by name, for the dataset's labels.
    let to_model: Vec<Option<usize>> = CLASSES
        .iter()
        .map(|c| cnn.classes.iter().position(|m| m == c.0))
        .collect();
    let mut features = Vec::new();
    let mut labels = Vec::new();
    for i in 0..scenes {
        let viewpoint = if i % 4 < 2 {
            Viewpoint::Beside
        } else {
            Viewpoint::Approaching
        };
        let samples = scene_samples(spec, scene_seed(seed, i), viewpoint, 1 + (i % 2) as u32)?;
        let (inputs, ls): (Vec<_>, Vec<_>) = samples
            .into_iter()
            .filter_map(|s| Some((s.input, to_model[s.label]?)))
            .unzip();
        features.extend(cnn.features(&inputs, &layer)?);
        labels.extend(ls);
        if progress(i + 1).is_break() {
            return Err(DatasetError::Interrupted);
        }
    }
    let open = OpenSet::fit(
        &layer,
        &cnn.classes,
        &features,
        &labels,
        OPEN_SET_SHRINKAGE,
        OPEN_SET_QUANTILE,
        (scenes, seed),
    )
    .map_err(|e| DatasetError::Calibration(e.to_string()))?;
    let path = open_set_path(model);
    let json =
        serde_json::to_string(open.file()).map_err(|e| DatasetError::Calibration(e.to_string()))?;
    crate::persist::write_atomic(&path, json.as_bytes())
        .map_err(|e| DatasetError::Io(path.clone(), e))?;
    Ok(CalibrationSummary {
        path,
        layer,
        dim: open.dim(),
        scenes,
        crops: features.len(),
        threshold: open.threshold(),
    })
}

/// Why a dataset could not be written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be written.
    #[error("cannot write {0}: {1}")]
    Io(std::path::PathBuf, std::io::Error),
    /// OpenCV failed while cropping.
    #[error("OpenCV failed: {0}")]
    OpenCv(#[from] opencv::Error),
    /// The model to calibrate cannot be loaded or run.
    #[error(transparent)]
    Cnn(#[from] CnnError),
    /// A signal stopped it before it was done.
    #[error("interrupted before every scene was rendered; nothing was written")]
    Interrupted,
    /// The unknown-object detector cannot be fitted.
    #[error("cannot calibrate the unknown-object detector: {0}")]
    Calibration(String),
}
