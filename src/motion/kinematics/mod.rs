//! Kinematics of serial chains: forward kinematics, Jacobians and numeric inverse kinematics
//! over a URDF chain (`chain`), and the closed-form inverse of ortho-parallel arms (`opw`).

pub mod chain;
pub mod opw;
