//! Perception (iOA section 2.1): from an RGB-D frame, the table plane by RANSAC and the objects
//! on it by clustering what stands above it. (The CNN classifier, CRR's colour features and
//! speech are not built yet.)

pub mod plane;
pub mod segment;
pub mod synthetic;

pub use plane::{Plane, PlaneSettings, fit_plane};
pub use segment::{DetectedObject, SegmentSettings, TableScene, perceive_table};
