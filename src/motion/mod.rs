//! Motion (iOA section 2.3.3, Fig. 4), by concept as the architecture draws it:
//!
//! - [`kinematics`]: serial chains and closed-form inverse kinematics;
//! - [`collision`]: the planning scene and the checkers against it;
//! - [`planning`]: RRT* and RRT-Connect in joint space, post-processing, anytime planning;
//! - [`learned`]: demonstrated motions (GMM/GMR) morphed to new goals, and motion profiles;
//! - [`grasp`] and [`carry`]: where a hand takes an upright object, and carrying it upright;
//! - [`walking`]: the walking pattern generator (ZMP preview control), and [`legs`]: a biped's
//!   legs following it.

pub mod bend;
pub mod carry;
pub mod collision;
pub mod grasp;
pub mod kinematics;
pub mod learned;
pub mod legs;
pub mod planning;
pub mod walking;

pub use kinematics::chain::{Chain, IkError, IkSettings};
pub use kinematics::opw::OpwParams;
pub use planning::problem::Problem;
pub use planning::space::{Space, Validity};
