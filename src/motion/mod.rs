//! Motion (iOA section 2.3.3, Fig. 4): kinematics of serial chains, collision checking, RRT*
//! and RRT-Connect planning in joint space, path post-processing and time parameterisation, and
//! anytime execution that starts on the first path and switches to better ones while moving.

pub mod chain;
pub mod opw;
pub mod problem;
pub mod space;
pub mod spheres;

pub use chain::{Chain, IkError, IkSettings};
pub use opw::OpwParams;
pub use problem::Problem;
pub use space::{Space, Validity};
pub mod anytime;
pub mod arm;
pub mod execute;
pub mod gmm;
pub mod learned;
pub mod morph;
pub mod nn;
pub mod planner;
pub mod post;
pub mod profile;
pub mod rrt_connect;
pub mod rrt_star;
pub mod scene;
pub mod shapes;
pub mod walking;
