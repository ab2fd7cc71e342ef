//! CRR's pipelines: wiring of the visuomotor module to the simulated TX-40.

pub mod servo;
