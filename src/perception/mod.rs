//! Perception (iOA section 2.1, CRR section 2.5.2): from an RGB-D frame, the table plane by
//! RANSAC, the objects on it by clustering what stands above it and their classes by a CNN
//! (through OpenCV's DNN module); from a colour image, CRR's HSV binarisation, moments and
//! feature points (through OpenCV); from audio, CRR's spoken cues (pocketsphinx).

pub mod cnn;
pub mod color;
pub mod frame_io;
pub mod openset;
pub mod plane;
pub mod recognize;
pub mod segment;
pub mod self_filter;
pub mod speech;
pub mod synthetic;
pub mod tracking;
pub mod world;

pub use plane::{Plane, PlaneSettings, fit_plane};
pub use segment::{DetectedObject, SegmentSettings, TableScene, perceive_table};
