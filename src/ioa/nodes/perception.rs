//! `table-perception` and `object-tracker`: iOA's perception (section 2.1) on the head camera's
//! frames, and the objects tracked across them.
//!
//! - `table-perception`: each RGB-D frame goes through [`recognize`] (the table plane by RANSAC,
//!   the objects above it by clustering, each one's class by the CNN), and the result is placed
//!   in the world frame from the robot's measured base pose and joint states
//!   ([`crate::perception::world`]). The robot's own body is filtered out of the depth first,
//!   from the same joint states and its collision shapes ([`SelfFilter`]), so that an arm in
//!   view is never an object. The floor the robot stands on (from the same pose) is not
//!   taken for a table. A frame without a table (the robot looks away) publishes a scene with
//!   no plane and no objects.
//! - `object-tracker`: [`ObjectTracker`] over those scenes.

use nalgebra::Isometry3;

use crate::model::{LinkId, RobotModel};
use crate::msg::{
    BasePose, CameraFrame, CameraImage, JointStates, MsgType, TableScene, TrackedObjects,
};
use crate::perception::SegmentSettings;
use crate::perception::cnn::Classifier;
use crate::perception::recognize::RecognizeError;
use crate::perception::self_filter::{SelfFilter, SelfFilterSettings};
use crate::perception::tracking::{ObjectTracker, TrackerSettings};
use crate::perception::world::{camera_pose, link_poses, perceive_in_world};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The table perception's ports.
pub const PERCEPTION_SPEC: NodeSpec = NodeSpec {
    kind: "table-perception",
    about: "iOA's perception: head camera -> table plane (RANSAC) -> objects above it \
            (clusters) -> CNN class and colour, placed in the world frame from the measured \
            head pose",
    inputs: &[
        Port::new("camera", MsgType::CameraFrame),
        Port::new("states", MsgType::JointStates),
        Port::new("base", MsgType::BasePose),
    ],
    outputs: &[Port::new("scene", MsgType::TableScene)],
};

const IN_CAMERA: usize = 0;
const IN_STATES: usize = 1;
const IN_BASE: usize = 2;

/// The table perception as a node.
pub struct PerceptionNode {
    model: RobotModel,
    camera: LinkId,
    base: Isometry3<f64>,
    classifier: Classifier,
    settings: SegmentSettings,
    body: SelfFilter,
}

impl PerceptionNode {
    /// Perception for a robot `model` whose camera is the link `camera`, standing at `base`
    /// until the body reports where its base is, classifying with `classifier`, the robot's
    /// own body filtered out of each frame with `body`, and the objects that touch a hand of
    /// `palms` said to.
    pub fn new(
        model: RobotModel,
        camera: LinkId,
        base: Isometry3<f64>,
        classifier: Classifier,
        settings: SegmentSettings,
        body: (&SelfFilterSettings, &[LinkId]),
    ) -> Self {
        Self {
            body: SelfFilter::new(&model, body.0).with_hands(&model, body.1),
            model,
            camera,
            base,
            classifier,
            settings,
        }
    }
}

impl Node for PerceptionNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if let Some(b) = io.latest::<BasePose>(IN_BASE) {
            self.base = (&b.pose).into();
        }
        if !io.fresh(IN_CAMERA) {
            return Ok(());
        }
        let Some(frame) = io.latest::<CameraFrame>(IN_CAMERA).cloned() else {
            return Ok(());
        };
        let CameraImage::Rgbd(rgbd) = &frame.image else {
            return Err(NodeError(
                "table-perception needs an RGB-D camera; this one gives colour only".into(),
            ));
        };
        let Some(states) = io.latest::<JointStates>(IN_STATES) else {
            return Ok(());
        };
        let camera = camera_pose(&self.model, &self.base, &states.position, self.camera);
        let mut settings = self.settings;
        settings.floor = Some(crate::perception::Plane::floor_seen_from(&camera));
        // The robot's own body out of the depth, from the measured joints; what touches a
        // hand is held (or pushed) by it.
        let links = link_poses(&self.model, &self.base, &states.position);
        let mut seen = rgbd.clone();
        let scene = match perceive_in_world(
            &mut seen,
            &camera,
            &links,
            &self.body,
            &settings,
            &mut self.classifier,
            frame.stamp_us,
            frame.seq,
        ) {
            Ok(scene) => scene,
            Err(RecognizeError::Segment(_)) => TableScene {
                stamp_us: frame.stamp_us,
                frame_seq: frame.seq,
                plane: None,
                table: Vec::new(),
                objects: Vec::new(),
                // No table seen: what was in view is missed.
                view: Some(crate::msg::CameraView {
                    pose: (&camera).into(),
                    intrinsics: rgbd.intrinsics,
                }),
            },
            Err(e) => return Err(NodeError(format!("table-perception: {e}"))),
        };
        io.publish(0, scene);
        Ok(())
    }
}

/// The tracker's ports.
pub const TRACKER_SPEC: NodeSpec = NodeSpec {
    kind: "object-tracker",
    about: "the perceived objects tracked across frames: associated by class and distance, \
            smoothed, reported once seen in [perception.tracking] confirm_sightings frames, \
            forgotten when unseen for forget_s",
    inputs: &[Port::new("scene", MsgType::TableScene)],
    outputs: &[Port::new("objects", MsgType::TrackedObjects)],
};

/// The tracker as a node.
pub struct TrackerNode {
    tracker: ObjectTracker,
}

impl TrackerNode {
    /// A tracker with `settings`.
    pub fn new(settings: TrackerSettings) -> Self {
        Self {
            tracker: ObjectTracker::new(settings),
        }
    }
}

impl Node for TrackerNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if !io.fresh(0) {
            return Ok(());
        }
        let Some(scene) = io.latest::<TableScene>(0) else {
            return Ok(());
        };
        let stamp_us = scene.stamp_us;
        self.tracker
            .update(stamp_us, &scene.objects, scene.view.as_ref());
        io.publish(
            0,
            TrackedObjects {
                stamp_us,
                objects: self.tracker.confirmed(),
            },
        );
        Ok(())
    }
}
