//! robotd: a robot-brain daemon implementing two published cognitive architectures, iOA
//! (the humanoid Mybot-KSR) and CRR (the Cognitive Reaching Robot on a Staubli TX-40), on
//! simulated robots behind one [`hardware::Hardware`] trait.
//!
//! The modules follow the papers' architecture figures: the body ([`model`], [`robot`],
//! [`hardware`]), time ([`clock`]), configuration ([`config`]), tasks as data ([`task`]), the
//! run loop ([`run`]), and the cognitive parts ([`perception`], [`memory`], [`reasoning`],
//! [`motion`], [`visuomotor`], [`decision`]) with the pipelines of iOA ([`ioa`]) and CRR
//! ([`crr`]).

pub mod clock;
pub mod config;
pub mod crr;
pub mod decision;
pub mod hardware;
pub mod ioa;
pub mod memory;
pub mod model;
pub mod motion;
pub mod msg;
pub mod net;
pub mod paths;
pub mod perception;
pub mod persist;
pub mod plot;
pub mod reasoning;
pub mod robot;
pub mod run;
pub mod runtime;
pub mod task;
pub mod viewer;
pub mod visuomotor;
