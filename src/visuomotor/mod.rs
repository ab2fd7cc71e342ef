//! Visuomotor coordination (CRR sections 2.3 and 2.5.3): image-based visual servoing with point
//! features, eqs. (2.1)-(2.5) and (2.11); joint-limit avoidance by activation thresholds in the
//! null space of the primary task, eqs. (2.13)-(2.15); the moving target's term of eq. (2.5)
//! (`target_motion.rs`); and a free-flying camera to tune gains.

pub mod control;
mod error;
pub mod features;
pub mod free_flying;
pub mod joint_limits;
pub mod joint_space;
pub mod target_motion;

pub use control::{
    InteractionScheme, ServoError, ServoStep, camera_velocity, feature_error, joint_velocity,
    scheme_interaction,
};
pub use features::{PointFeature, interaction_matrix, project_points};
