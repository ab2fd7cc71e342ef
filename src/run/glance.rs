//! A glance at a task's scene: the simulated scene, placed with a seed, seen through
//! Mybot-KSR's head camera from in front of the table and perceived (table plane, objects, CNN
//! classes), for recalling a task from what is seen (`robotd memory recall`, the memory tests).
//! Nothing else runs: no walking, no gaze.

use crate::config::Config;
use crate::hardware::SimBuilder;
use crate::paths::DataRoot;
use crate::perception::cnn::Classifier;
use crate::perception::self_filter::SelfFilter;
use crate::perception::world::{camera_pose, link_poses, perceive_in_world};
use crate::perception::{Plane, SegmentSettings};
use crate::task::{Scene, TaskSpec};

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
    if task.scene.table.is_none() {
        return Err(GlanceError::Input(format!(
            "task '{}' has no table to look at; its scene cannot be perceived",
            task.name
        )));
    }
    glance_at(
        config,
        data,
        robot,
        &task.scene,
        seed,
        &[(0.8, 0.0)],
        classifier,
    )
}

/// Two sightings of one class closer than this are one object seen from two head poses (m).
const SAME_OBJECT_M: f64 = 0.06;

/// The classes and world positions `robot`'s head camera perceives of `scene` (placed with
/// `seed`), standing 0.35 m before the table's near edge, facing it, looking down at it with the
/// neck at each of `head` (pitch down, yaw left; rad) in turn; an object seen from two head
/// poses is listed once, where it was first seen. Objects of class "unknown" are left out, and
/// so are sightings cut by the image's edge.
pub fn glance_at(
    config: &Config,
    data: &DataRoot,
    robot: &str,
    scene: &Scene,
    seed: u64,
    head: &[(f64, f64)],
    classifier: &mut Classifier,
) -> Result<Vec<(String, [f64; 3])>, GlanceError> {
    let mut spec = crate::robot::load_robot(&data.robots(), robot)
        .map_err(|e| GlanceError::Input(e.to_string()))?;
    let table = scene
        .table
        .as_ref()
        .ok_or_else(|| GlanceError::Input("the scene has no table to look at".to_string()))?;
    let (x, y) = (
        table.center[0] - table.half_extents[0] - 0.35,
        table.center[1],
    );
    spec.base_pose = nalgebra::Isometry3::translation(x, y, spec.base_pose.translation.z);
    let filter = SelfFilter::new(&spec.model, &config.perception.self_filter);
    let mut seen: Vec<(String, [f64; 3])> = Vec::new();
    for &(pitch, yaw) in head {
        let mut q = spec.home.clone();
        if let Some(d) = spec.dof("neck_pitch") {
            q[d] = pitch;
        }
        if let Some(d) = spec.dof("neck_yaw") {
            q[d] = yaw;
        }
        let sim = SimBuilder::new(spec.clone(), config)
            .scene(scene)
            .seed(seed)
            .start(q.clone())
            .camera_binning(config.run.camera_binning)
            .build();
        let mut frame = sim.render_camera(&Default::default(), seed);
        let camera = camera_pose(&spec.model, &spec.base_pose, &q, spec.camera_link);
        // The robot's own arms out of the depth, and the floor it stands on known, as the
        // perception node filters and knows them.
        let settings = SegmentSettings {
            floor: Some(Plane::floor_seen_from(&camera)),
            ..SegmentSettings::default()
        };
        let perceived = perceive_in_world(
            &mut frame,
            &camera,
            &link_poses(&spec.model, &spec.base_pose, &q),
            &filter,
            &settings,
            classifier,
            0,
            0,
        )
        .map_err(|e| GlanceError::NoTable(e.to_string()))?;
        for o in perceived.objects {
            let p = o.position;
            let again = seen
                .iter()
                .any(|(c, q)| *c == o.class && (p[0] - q[0]).hypot(p[1] - q[1]) < SAME_OBJECT_M);
            // A part cut by the image's edge is not classified as the whole (half a dish was
            // read as a bowl), and the tracker makes no track of one either. An occluded
            // sighting is kept: a nearer object hides its base, and its class is read right
            // (left out too, five tasks fell to 15 to 18 of 20 in `robotd memory evaluate`).
            if o.class != crate::perception::cnn::UNKNOWN && !o.truncated && !again {
                seen.push((o.class, p));
            }
        }
    }
    Ok(seen)
}
