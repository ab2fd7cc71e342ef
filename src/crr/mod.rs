//! CRR's pipelines: wiring of perception (the eye-in-hand camera's colour features) and the
//! visuomotor module to the simulated TX-40.

pub mod eye;
pub mod servo;
