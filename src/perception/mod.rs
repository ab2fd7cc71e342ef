//! Perception (iOA section 2.1, CRR section 2.5.2): from an RGB-D frame, the table plane by
//! RANSAC and the objects on it by clustering what stands above it; from a colour image, CRR's
//! HSV binarisation, moments and feature points (through OpenCV). (The CNN classifier and
//! speech are not built yet.)

pub mod color;
pub mod plane;
pub mod segment;
pub mod synthetic;

pub use plane::{Plane, PlaneSettings, fit_plane};
pub use segment::{DetectedObject, SegmentSettings, TableScene, perceive_table};
