//! The reasoning part of iOA (section 2.3): behaviour selection by DoC-MoT over the lambda fuzzy
//! measure, link-strength learning from recommendations, sequencing of procedures into primitive
//! behaviours, and the gaze state machine of the attention module.

pub mod attention;
pub mod behaviour;
pub mod doc_mot;
pub mod fuzzy;
pub mod learning;
pub mod sequencing;
pub mod situation;

pub use attention::{Attention, AttentionConfig, GazeEvent, GazeState, HeadControl};
pub use doc_mot::{
    Behaviour, BehaviourSelector, DocMotConfig, Evaluation, Membership, SelectError, Situation,
};
pub use fuzzy::{FuzzyError, Integrals, LambdaMeasure, integrate};
pub use learning::{LinkError, LinkMatrix, links_path};
pub use sequencing::{Procedure, Sequencer};
