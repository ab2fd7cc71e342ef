//! Motion planning in joint space (iOA section 2.3.3, Fig. 4): the configuration space, a k-d
//! tree for neighbours, RRT* and RRT-Connect, path post-processing, the arm's planning problem
//! (goal by IK, the scene's collisions), benchmark problem files, and anytime planning for
//! execution.

pub mod anytime;
pub mod arm;
pub mod nn;
pub mod planner;
pub mod post;
pub mod problem;
pub mod rrt_connect;
pub mod rrt_star;
pub mod space;
