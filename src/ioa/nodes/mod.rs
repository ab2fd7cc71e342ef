//! iOA's modules as nodes (Fig. 1), in the order the loop runs them. They wire parts: the
//! algorithms are perception's, memory's and reasoning's.
//!
//! - `table-perception`: head camera -> table plane (RANSAC) -> objects above it (clusters)
//!   -> CNN class and colour, placed in the world frame from the measured head pose.
//! - `object-tracker`: the objects tracked across frames.
//! - `procedural-memory`: the task recalled from the tracked objects (F1 -> F2 -> F3), with its
//!   objects bound to what is seen (OM, OA).
//! - `situation`: the procedures sequenced, and s1..s4 (Table 1) of the current one from the
//!   tracked objects and the measured joints.
//! - `doc-mot`: the behaviour chosen from s1..s4 (eq. 4).
//! - `gaze`: the attention state machine (Fig. 5) and the head's joint targets.
//! - `behaviour-generation`: the chosen behaviour carried out (approach: the walk; grasp;
//!   move, tilt, pour and put down with the held object), with its status for the sequencing.

mod behaviours;
mod doc_mot;
mod gaze;
mod grasping;
mod manipulating;
mod memory;
mod perception;
mod situation;

pub use behaviours::{BEHAVIOURS_SPEC, BehavioursNode, Manipulation};
pub use doc_mot::{DOC_MOT_SPEC, DocMotNode};
pub use gaze::{GAZE_SPEC, GazeNode, HeadJoints};
pub use grasping::MYBOT_GRASP;
pub use manipulating::PourPhases;
pub use memory::{MEMORY_SPEC, MemoryNode};
pub use perception::{PERCEPTION_SPEC, PerceptionNode, TRACKER_SPEC, TrackerNode};
pub use situation::{CarryGoals, SITUATION_SPEC, SituationNode};
