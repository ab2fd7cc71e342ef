//! iOA's perception pipeline on one RGB-D frame: the table plane and the objects on it
//! ([`perceive_table`]), then each object's class by the CNN ([`Classifier`]), with the time
//! each stage took.

use std::time::Instant;

use super::cnn::{Classifier, CnnError, UNKNOWN, crop_input};
use super::plane::Plane;
use super::segment::{DetectedObject, PerceptionError, SegmentSettings, perceive_table};
use crate::msg::RgbdFrame;

/// An object found and recognised.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RecognizedObject {
    /// Its class: one of the CNN's, or [`UNKNOWN`] when the unknown-object detector finds it
    /// unlike every class the CNN knows.
    pub class: String,
    /// The CNN's most probable class (the same as `class` for a known object).
    pub nearest: String,
    /// The CNN's softmax probability of `nearest`.
    pub score: f32,
    /// Its distance to the closest known class in the CNN's feature space
    /// ([`super::openset::OpenSet::distance`]).
    pub novelty: f64,
    /// Where it is.
    #[serde(flatten)]
    pub object: DetectedObject,
}

/// Wall time of each stage (ms).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct StageTimes {
    /// Plane fit and clustering.
    pub segment_ms: f64,
    /// Cropping and CNN inference.
    pub classify_ms: f64,
}

/// What the pipeline found.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Perceived {
    /// The table plane.
    pub plane: Plane,
    /// The table top seen: a sample of the plane's inliers (m, optical frame).
    pub table_points: Vec<[f64; 3]>,
    /// The objects, largest first.
    pub objects: Vec<RecognizedObject>,
    /// Stage timings.
    pub timings: StageTimes,
}

/// Why the pipeline could not run.
#[derive(Debug, thiserror::Error)]
pub enum RecognizeError {
    /// Segmentation found nothing to report.
    #[error(transparent)]
    Segment(#[from] PerceptionError),
    /// The classifier failed.
    #[error(transparent)]
    Cnn(#[from] CnnError),
}

/// Runs the table-top perception and the CNN on `frame`.
pub fn recognize(
    frame: &RgbdFrame,
    settings: &SegmentSettings,
    classifier: &mut Classifier,
) -> Result<Perceived, RecognizeError> {
    let t0 = Instant::now();
    let scene = perceive_table(frame, settings)?;
    let t1 = Instant::now();
    let crops = scene
        .objects
        .iter()
        .map(|o| crop_input(frame, o))
        .collect::<Result<Vec<_>, _>>()
        .map_err(CnnError::from)?;
    let recognized = classifier.classify(&crops)?;
    let t2 = Instant::now();
    let objects = scene
        .objects
        .into_iter()
        .zip(recognized)
        .map(|(object, r)| {
            let nearest = classifier.classes[r.index].clone();
            RecognizedObject {
                class: if r.known {
                    nearest.clone()
                } else {
                    UNKNOWN.to_string()
                },
                nearest,
                score: r.score,
                novelty: r.novelty,
                object,
            }
        })
        .collect();
    Ok(Perceived {
        plane: scene.plane,
        table_points: scene.table_points,
        objects,
        timings: StageTimes {
            segment_ms: (t1 - t0).as_secs_f64() * 1e3,
            classify_ms: (t2 - t1).as_secs_f64() * 1e3,
        },
    })
}
