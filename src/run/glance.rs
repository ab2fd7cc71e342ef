//! A glance at a task's scene: the simulated scene, placed with a seed, seen through
//! Mybot-KSR's head camera from in front of the table and perceived (table plane, objects, CNN
//! classes), for recalling a task from what is seen (`robotd memory recall`, the memory tests).
//! Nothing else runs: no walking, no gaze.

use crate::config::Config;
use crate::hardware::SimBuilder;
use crate::paths::DataRoot;
use crate::perception::SegmentSettings;
use crate::perception::cnn::Classifier;
use crate::perception::self_filter::SelfFilter;
use crate::perception::world::{camera_pose, link_poses, perceive_in_world};
use crate::task::TaskSpec;

/// Why a glance saw nothing.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GlanceError {
    /// The task or its robot cannot be glanced at (bad input).
    #[error("{0}")]
    Input(String),
    /// The camera saw no table.
    #[error("the head camera sees no table: {0}")]
    NoTable(String),
}

/// The classes and world positions Mybot-KSR's head camera perceives of `task`'s scene (placed
/// with `seed`), standing 0.35 m before the table's near edge, facing it, looking down at it;
/// objects of class "unknown" left out.
pub fn glance(
    config: &Config,
    data: &DataRoot,
    task: &TaskSpec,
    seed: u64,
    classifier: &mut Classifier,
) -> Result<Vec<(String, [f64; 3])>, GlanceError> {
    let robot = task
        .robots
        .first()
        .ok_or_else(|| GlanceError::Input(format!("task '{}' names no robot", task.name)))?;
    let mut spec = crate::robot::load_robot(&data.robots(), robot)
        .map_err(|e| GlanceError::Input(e.to_string()))?;
    let table = task.scene.table.as_ref().ok_or_else(|| {
        GlanceError::Input(format!(
            "task '{}' has no table to look at; its scene cannot be perceived",
            task.name
        ))
    })?;
    let (x, y) = (
        table.center[0] - table.half_extents[0] - 0.35,
        table.center[1],
    );
    spec.base_pose = nalgebra::Isometry3::translation(x, y, spec.base_pose.translation.z);
    let mut q = spec.home.clone();
    if let Some(d) = spec.dof("neck_pitch") {
        q[d] = 0.8;
    }
    let sim = SimBuilder::new(spec.clone(), config)
        .scene(&task.scene)
        .seed(seed)
        .start(q.clone())
        .camera_binning(config.run.camera_binning)
        .build();
    let mut frame = sim.render_camera(&Default::default(), seed);
    let camera = camera_pose(&spec.model, &spec.base_pose, &q, spec.camera_link);
    // The robot's own arms out of the depth, as the perception node filters them.
    let scene = perceive_in_world(
        &mut frame,
        &camera,
        &link_poses(&spec.model, &spec.base_pose, &q),
        &SelfFilter::new(&spec.model, &config.perception.self_filter),
        &SegmentSettings::default(),
        classifier,
        0,
        0,
    )
    .map_err(|e| GlanceError::NoTable(e.to_string()))?;
    Ok(scene
        .objects
        .into_iter()
        .filter(|o| o.class != crate::perception::cnn::UNKNOWN)
        .map(|o| (o.class, o.position))
        .collect())
}
