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
use crate::perception::cnn::{CROP, CROP_LEN, crop_input};
use crate::perception::segment::{SegmentSettings, perceive_table};
use crate::perception::synthetic::{CLASSES, random_scene};
use crate::robot::RobotSpec;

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
    let mut q = spec.home.clone();
    if let Some(d) = spec.dof("neck_pitch") {
        q[d] = pitch;
    }
    if let Some(d) = spec.dof("neck_yaw") {
        q[d] = yaw;
    }
    spec.base_pose * spec.model.link_pose(&q, spec.camera_link)
}

/// The labelled crops of one rendered scene drawn with `scene_seed`.
pub fn scene_samples(spec: &RobotSpec, scene_seed: u64) -> Result<Vec<Sample>, opencv::Error> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(scene_seed);
    let n = rng.random_range(1..=6);
    let scene = random_scene(n, rng.random());
    let cam = head_camera(
        spec,
        rng.random_range(0.8..1.0),
        rng.random_range(-0.2..0.2),
    );
    let noise = CameraNoise {
        light_variation: 0.25,
        color_sigma: rng.random_range(1.0..6.0),
        ..CameraNoise::default()
    };
    let rs = RenderScene::from_scene(&scene, &|_| None);
    let k = Intrinsics::of(&spec.camera);
    let (frame, labels) = rs.render_labelled(&cam, &k, &noise, rng.random());
    let Ok(found) = perceive_table(&frame, &SegmentSettings::default()) else {
        return Ok(Vec::new());
    };
    let mut out = Vec::new();
    for obj in &found.objects {
        let mut counts = vec![0usize; rs.items.len()];
        for &p in &obj.pixels {
            if let Some(c) = counts.get_mut(labels[p] as usize) {
                *c += 1;
            }
        }
        let Some((item, &hits)) = counts.iter().enumerate().max_by_key(|c| *c.1) else {
            continue;
        };
        if (hits as f64) < LABEL_PURITY * obj.pixels.len() as f64 {
            continue;
        }
        let Some(label) = CLASSES.iter().position(|c| c.0 == rs.items[item].class) else {
            continue; // the table's edge or the floor
        };
        out.push(Sample {
            input: crop_input(&frame, obj)?,
            label,
        });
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
/// called after each scene.
pub fn write_dataset(
    spec: &RobotSpec,
    out: &Path,
    scenes: u64,
    seed: u64,
    mut progress: impl FnMut(u64),
) -> Result<DatasetSummary, DatasetError> {
    std::fs::create_dir_all(out).map_err(|e| DatasetError::Io(out.into(), e))?;
    let mut inputs = Vec::new();
    let mut labels = Vec::new();
    for i in 0..scenes {
        for s in scene_samples(spec, scene_seed(seed, i))? {
            inputs.extend_from_slice(&s.input);
            labels.push(s.label as i64);
        }
        progress(i + 1);
    }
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

/// Why a dataset could not be written.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// A file could not be written.
    #[error("cannot write {0}: {1}")]
    Io(std::path::PathBuf, std::io::Error),
    /// OpenCV failed while cropping.
    #[error("OpenCV failed: {0}")]
    OpenCv(#[from] opencv::Error),
}
