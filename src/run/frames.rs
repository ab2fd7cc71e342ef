//! The report's frames like the iOA paper's Fig. 8: what the head camera saw at the six moments
//! of the pour (the objects found, walked, reached, moved, poured, put back), each with the
//! objects perception detected, the one the gaze tracks and the gaze point.
//!
//! [`FramesNode`] is the run harness's, not the brain's: `robotd run --report` adds it to the
//! graph it runs ([`attach`]), bound to the body's camera, joint states and base pose and to the
//! brain's table scene, gaze, recalled task and behaviour status. It reads and never
//! publishes, so the event log is the same with it and without. At each moment it keeps the
//! newest frame the perception has seen, with the scene perceived in it and the camera's pose;
//! [`write_frames`] draws them after the run.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use nalgebra::{Isometry3, Point3};

use crate::model::{LinkId, RobotModel};
use crate::msg::{
    BasePose, BehaviourState, BehaviourStatus, CameraFrame, CameraImage, GazeTarget, JointStates,
    MsgType, RecalledTask, RgbdFrame, TableScene,
};
use crate::perception::Plane;
use crate::perception::frame_io::{PerceivedFrame, save_perceived};
use crate::perception::world::camera_pose;
use crate::runtime::{Graph, Io, Node, NodeDef, NodeError, NodeSpec, Port, Rate};

/// The frames node's ports.
pub const FRAMES_SPEC: NodeSpec = NodeSpec {
    kind: "report-frames",
    about: "the run report's Fig. 8 frames: the head camera's view at the six moments of the \
            pour, with the scene perceived in it and the gaze (reads only)",
    inputs: &[
        Port::new("camera", MsgType::CameraFrame),
        Port::new("states", MsgType::JointStates),
        Port::new("base", MsgType::BasePose),
        Port::new("scene", MsgType::TableScene),
        Port::new("gaze", MsgType::GazeTarget),
        Port::new("task", MsgType::RecalledTask),
        Port::new("status", MsgType::BehaviourStatus),
    ],
    outputs: &[],
};

const IN_CAMERA: usize = 0;
const IN_STATES: usize = 1;
const IN_BASE: usize = 2;
const IN_SCENE: usize = 3;
const IN_GAZE: usize = 4;
const IN_TASK: usize = 5;
const IN_STATUS: usize = 6;

/// The six moments of Fig. 8.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Moment {
    /// Memory recalled the task from the objects seen.
    Found,
    /// The approach's walk ended.
    Walked,
    /// The hand holds the object (the grasp done).
    Reached,
    /// The object carried over OA (the move procedure's move done).
    Moved,
    /// The pour done.
    Poured,
    /// The object put back (the put down's move done).
    PutBack,
}

impl Moment {
    /// Every moment, in the pour's order.
    pub const ALL: [Moment; 6] = [
        Moment::Found,
        Moment::Walked,
        Moment::Reached,
        Moment::Moved,
        Moment::Poured,
        Moment::PutBack,
    ];

    /// Its name in file names and captions.
    pub fn name(self) -> &'static str {
        match self {
            Moment::Found => "found",
            Moment::Walked => "walked",
            Moment::Reached => "reached",
            Moment::Moved => "moved",
            Moment::Poured => "poured",
            Moment::PutBack => "put-back",
        }
    }

    /// The moment a behaviour reported done marks (procedure, behaviour).
    fn of_done(procedure: &str, behaviour: &str) -> Option<Moment> {
        match (procedure, behaviour) {
            (_, "approach") => Some(Moment::Walked),
            (_, "grasp") => Some(Moment::Reached),
            ("put-down", "move") => Some(Moment::PutBack),
            (_, "move") => Some(Moment::Moved),
            (_, "pour") => Some(Moment::Poured),
            _ => None,
        }
    }
}

/// The camera's view at one moment.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Which moment.
    pub moment: Moment,
    /// When it came (s).
    pub t_s: f64,
    /// The newest frame perception had perceived by then.
    pub frame: RgbdFrame,
    /// Its exposure time (s).
    pub frame_t_s: f64,
    /// The camera's optical frame in the world when it was taken.
    pub camera: Isometry3<f64>,
    /// What perception found in it.
    pub scene: TableScene,
    /// Where the gaze looked, and in which state, if it looked at something.
    pub gaze: Option<GazeTarget>,
    /// The robot at the table at that moment, seen from beside them (the paper's top row), in
    /// colour; rendered by the run from the simulation ([`WitnessCamera`]), not a sensor of the
    /// brain's.
    pub witness: Option<RgbdFrame>,
}

/// The camera of Fig. 8's top row: beside the robot and the table, looking at both. It belongs
/// to the run's report; no node sees what it sees.
#[derive(Debug, Clone, Copy)]
pub struct WitnessCamera {
    /// Its optical frame in the world (z forward, x right, y down).
    pub pose: Isometry3<f64>,
    /// Its intrinsics.
    pub intrinsics: crate::msg::Intrinsics,
}

impl WitnessCamera {
    /// How far beside the line from the robot's start to the table it stands (m), and how
    /// high (m).
    const ASIDE_M: f64 = 2.1;
    const HEIGHT_M: f64 = 1.6;

    /// A camera that frames the robot starting at `start` (x, y) and the table centred at
    /// `table` (x, y, z): from beside the line between them, on the robot's right, looking at
    /// its middle, with intrinsics `k`.
    pub fn framing(start: [f64; 2], table: [f64; 3], k: crate::msg::Intrinsics) -> Self {
        let mid = nalgebra::Vector3::new(
            (start[0] + table[0]) / 2.0,
            (start[1] + table[1]) / 2.0,
            table[2],
        );
        let along = nalgebra::Vector3::new(table[0] - start[0], table[1] - start[1], 0.0);
        let along = along
            .try_normalize(1e-9)
            .unwrap_or_else(nalgebra::Vector3::x);
        // The right of the way from the start to the table.
        let side = nalgebra::Vector3::new(along.y, -along.x, 0.0);
        let eye = mid + side * Self::ASIDE_M + nalgebra::Vector3::z() * (Self::HEIGHT_M - table[2]);
        let z = (mid - eye).normalize();
        let x = z.cross(&nalgebra::Vector3::z()).normalize();
        let y = z.cross(&x);
        let r =
            nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]));
        Self {
            pose: Isometry3::from_parts(
                nalgebra::Translation3::from(eye),
                nalgebra::UnitQuaternion::from_rotation_matrix(&r),
            ),
            intrinsics: k,
        }
    }
}

/// Where a run's snapshots are gathered.
pub type Snapshots = Arc<Mutex<Vec<Snapshot>>>;

/// A detected object farther than this from the gaze point (m) is not the one it tracks (the
/// bottle in the hand, looked at, is not among the objects on the table).
const TRACKED_M: f64 = 0.12;

/// How many recent frames are kept for the scene perceived in one of them to find its frame.
const RECENT: usize = 4;

/// A frame the camera gave, with its sequence number, exposure time (s) and the camera's pose.
struct Shot {
    seq: u64,
    t_s: f64,
    frame: RgbdFrame,
    camera: Isometry3<f64>,
}

/// The frames node.
pub struct FramesNode {
    model: RobotModel,
    camera_link: LinkId,
    base: Isometry3<f64>,
    /// The newest frames, oldest first.
    recent: VecDeque<Arc<Shot>>,
    /// The newest scene with the frame it was perceived in.
    perceived: Option<(TableScene, Arc<Shot>)>,
    taken: Vec<Moment>,
    out: Snapshots,
}

impl FramesNode {
    /// Snapshots of the camera `camera_link` of `model`, standing at `base` until the body says
    /// where its base is, into `out`.
    pub fn new(
        model: RobotModel,
        camera_link: LinkId,
        base: Isometry3<f64>,
        out: Snapshots,
    ) -> Self {
        Self {
            model,
            camera_link,
            base,
            recent: VecDeque::new(),
            perceived: None,
            taken: Vec::new(),
            out,
        }
    }

    fn take(&mut self, io: &Io<'_>, moment: Moment) {
        if self.taken.contains(&moment) {
            return;
        }
        let Some((scene, shot)) = &self.perceived else {
            return;
        };
        self.taken.push(moment);
        let snapshot = Snapshot {
            moment,
            t_s: io.now().secs(),
            frame: shot.frame.clone(),
            frame_t_s: shot.t_s,
            camera: shot.camera,
            scene: scene.clone(),
            gaze: io.latest::<GazeTarget>(IN_GAZE).cloned(),
            witness: None,
        };
        if let Ok(mut out) = self.out.lock() {
            out.push(snapshot);
        }
    }
}

impl Node for FramesNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        if let Some(b) = io.latest::<BasePose>(IN_BASE) {
            self.base = (&b.pose).into();
        }
        if io.fresh(IN_CAMERA)
            && let (Some(f), Some(s)) = (
                io.latest::<CameraFrame>(IN_CAMERA),
                io.latest::<JointStates>(IN_STATES),
            )
            && let CameraImage::Rgbd(rgbd) = &f.image
        {
            if self.recent.len() == RECENT {
                self.recent.pop_front();
            }
            self.recent.push_back(Arc::new(Shot {
                seq: f.seq,
                t_s: f.stamp_us as f64 * 1e-6,
                frame: rgbd.clone(),
                camera: camera_pose(&self.model, &self.base, &s.position, self.camera_link),
            }));
        }
        if io.fresh(IN_SCENE)
            && let Some(s) = io.latest::<TableScene>(IN_SCENE)
            && let Some(shot) = self.recent.iter().find(|r| r.seq == s.frame_seq)
        {
            self.perceived = Some((s.clone(), shot.clone()));
        }
        if io.fresh(IN_TASK)
            && io
                .latest::<RecalledTask>(IN_TASK)
                .is_some_and(|t| !t.procedures.is_empty())
        {
            self.take(io, Moment::Found);
        }
        if io.fresh(IN_STATUS)
            && let Some(s) = io.latest::<BehaviourStatus>(IN_STATUS).cloned()
            && s.state == BehaviourState::Done
            && let Some(m) = Moment::of_done(&s.procedure, &s.behaviour)
        {
            self.take(io, m);
        }
        Ok(())
    }
}

/// Adds a [`FramesNode`]'s definition to `graph`, bound to the body's camera, joint states and
/// base pose and to the graph's table scene, gaze, recalled task and behaviour status topics;
/// `None` (and `graph` unchanged) when the graph has not all of them (a pipeline without the
/// iOA's perception).
pub fn attach(graph: &mut Graph) -> Option<usize> {
    let body = graph.nodes.iter().find(|d| d.spec.kind == "body")?;
    let body_out = |port: &str| -> Option<usize> {
        let p = body.spec.outputs.iter().position(|o| o.name == port)?;
        body.outputs[p]
    };
    let of_type = |ty: MsgType| -> Option<usize> {
        let mut t = graph.topics.iter().enumerate().filter(|(_, t)| t.ty == ty);
        let (i, _) = t.next()?;
        t.next().is_none().then_some(i)
    };
    let inputs = vec![
        body_out("camera"),
        body_out("states"),
        body_out("base"),
        of_type(MsgType::TableScene),
        of_type(MsgType::GazeTarget),
        of_type(MsgType::RecalledTask),
        of_type(MsgType::BehaviourStatus),
    ];
    if inputs.iter().any(Option::is_none) {
        return None;
    }
    let name = "report-frames";
    if graph.node(name).is_some() {
        return None;
    }
    graph.nodes.push(NodeDef {
        name: name.into(),
        spec: FRAMES_SPEC,
        rate: Rate::OnInput,
        inputs,
        outputs: Vec::new(),
        params: toml::Table::new(),
    });
    // It publishes nothing: last in every tick.
    let i = graph.nodes.len() - 1;
    graph.order.push(i);
    Some(i)
}

/// Draws each snapshot into `dir` as `fig8-<k>-<moment>.png` (k from 1, in the pour's order):
/// the robot at the table seen from beside them, where the run rendered it; the colour image with the detected objects' boxes and classes, an ellipse on the object
/// nearest the gaze point, within [`TRACKED_M`] (the one the gaze tracks) and a circle at the
/// gaze point, beside the
/// depth image with the table plane's RANSAC inliers removed. Returns the files written.
pub fn write_frames(dir: &Path, snapshots: &[Snapshot]) -> Result<Vec<PathBuf>, String> {
    let mut written = Vec::new();
    let mut ordered: Vec<&Snapshot> = snapshots.iter().collect();
    ordered.sort_by_key(|s| Moment::ALL.iter().position(|m| *m == s.moment));
    for (k, s) in ordered.into_iter().enumerate() {
        let path = dir.join(format!("fig8-{}-{}.png", k + 1, s.moment.name()));
        let to_camera = s.camera.inverse();
        let k_ = &s.frame.intrinsics;
        let project = |p: [f64; 3]| -> Option<[f64; 2]> {
            let c = to_camera * Point3::from(p);
            (c.z > 0.05).then(|| [k_.fx * c.x / c.z + k_.cx, k_.fy * c.y / c.z + k_.cy])
        };
        let gaze_px = s.gaze.as_ref().and_then(|g| project(g.point));
        let tracked = s.gaze.as_ref().and_then(|g| {
            let d = |o: &crate::msg::SeenObject| {
                (Point3::from(o.position) - Point3::from(g.point)).norm()
            };
            s.scene
                .objects
                .iter()
                .filter(|o| d(o) < TRACKED_M)
                .min_by(|a, b| d(a).total_cmp(&d(b)))
                .map(|o| o.region)
        });
        let boxes: Vec<([u32; 4], String)> = s
            .scene
            .objects
            .iter()
            .map(|o| (o.region, format!("{} {:.2}", o.class, o.score)))
            .collect();
        let caption = format!(
            "{}: {} at {:.2} s (frame of {:.2} s){}",
            k + 1,
            s.moment.name(),
            s.t_s,
            s.frame_t_s,
            s.gaze
                .as_ref()
                .map_or(String::new(), |g| format!(", gaze {}", g.state))
        );
        // The plane perception found in this frame (world: n . x = d), in the optical frame:
        // (R^T n) . p + (n . t - d) = 0.
        let plane = s.scene.plane.map(|(n, d)| {
            let n = nalgebra::Vector3::from(n);
            let nc = s.camera.rotation.inverse() * n;
            Plane {
                normal: [nc.x, nc.y, nc.z],
                d: n.dot(&s.camera.translation.vector) - d,
            }
        });
        save_perceived(
            &PerceivedFrame {
                frame: &s.frame,
                boxes: &boxes,
                tracked,
                gaze: gaze_px,
                plane,
                caption: &caption,
                witness: s.witness.as_ref(),
            },
            &path,
        )
        .map_err(|e| format!("{}: {e}", path.display()))?;
        written.push(path);
    }
    Ok(written)
}
