//! iOA's pipelines: wiring of the parts into behaviours on the simulated Mybot-KSR. No
//! algorithm lives here.

pub mod anytime;
pub mod approach;
pub mod dataset;
pub mod nodes;
pub mod skill;
