//! CRR's pipelines: its modules as nodes (the visual perception module, the visuomotor module)
//! and the reach over the simulated TX-40 that wires them.

pub mod nodes;
pub mod servo;
