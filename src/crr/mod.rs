//! CRR's pipelines (Fig. 2.2): its modules as nodes (the auditory module, the visual perception
//! module, the visuomotor module, the cognitive module) and the reach over the simulated TX-40
//! that wires the visual and visuomotor ones alone.

pub mod auditory;
pub mod cognitive;
pub mod nodes;
pub mod servo;
