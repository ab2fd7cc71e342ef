//! The actuator model: each joint is a motor behind a harmonic drive, loaded by the links.
//!
//! Per joint i, every DSP period dt:
//!
//! ```text
//! (N_i^2 J_rotor,i + M_ii(q)) qdd_i = tau_i - tau_load,i - b_i qd_i - friction_i
//! tau_load = RNEA(q, qd, qdd_prev) - diag(M) qdd_prev
//! ```
//!
//! `tau_i` is the DSP's torque command, `M_ii` the diagonal of the links' joint-space inertia,
//! and `tau_load` the links' inverse dynamics (gravity, Coriolis and centrifugal torques and,
//! with `inertial_coupling`, the torques the other joints' accelerations of the previous step
//! put on this one). Viscous and dry friction are integrated implicitly (a dry-friction impulse
//! that can stop the joint), positions with semi-implicit Euler; the position limits are hard
//! stops. This is the independent-joint model of servo design (Spong, Hutchinson and
//! Vidyasagar, "Robot Modeling and Control", ch. 8) with the load torque computed from the
//! links rather than treated as an unknown disturbance.

use nalgebra::{Isometry3, Vector3};

use crate::model::{DynamicsWorkspace, RobotModel};
use crate::robot::RobotSpec;

/// Joint states of the actuator model.
#[derive(Debug, Clone)]
pub struct ActuatorPlant {
    model: RobotModel,
    ws: DynamicsWorkspace,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    armature: Vec<f64>,
    viscous: Vec<f64>,
    coulomb: Vec<f64>,
    coupling: bool,
    gravity: Vector3<f64>,
    poses: Vec<Isometry3<f64>>,
}

impl ActuatorPlant {
    /// A plant for `spec` at rest at `q0`.
    pub fn new(spec: &RobotSpec, q0: &[f64], gravity: f64, coupling: bool) -> Self {
        let model = spec.model.clone();
        let n = model.dof_count();
        let joint = |d: usize| model.dof_joint(d);
        Self {
            ws: DynamicsWorkspace::new(&model),
            q: q0.to_vec(),
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            armature: spec
                .actuators
                .iter()
                .map(|a| a.reflected_inertia())
                .collect(),
            viscous: (0..n)
                .map(|d| spec.actuators[d].viscous + joint(d).damping)
                .collect(),
            coulomb: (0..n)
                .map(|d| spec.actuators[d].coulomb + joint(d).friction)
                .collect(),
            coupling,
            gravity: Vector3::new(0.0, 0.0, -gravity),
            poses: vec![Isometry3::identity(); model.links.len()],
            model,
        }
    }

    /// Joint positions (rad).
    pub fn q(&self) -> &[f64] {
        &self.q
    }

    /// Joint velocities (rad/s).
    pub fn qd(&self) -> &[f64] {
        &self.qd
    }

    /// Advances by `dt` seconds under joint torques `tau`.
    pub fn step(&mut self, tau: &[f64], dt: f64) {
        if !self.coupling {
            self.qdd.iter_mut().for_each(|a| *a = 0.0);
        }
        self.ws
            .compute(&self.model, &self.q, &self.qd, &self.qdd, self.gravity);
        for (d, &tau_d) in tau.iter().enumerate().take(self.q.len()) {
            let diag = self.ws.diag[d];
            let load = self.ws.tau[d] - diag * self.qdd[d];
            let inertia = self.armature[d] + diag;
            let b = self.viscous[d];
            let denom = inertia + b * dt;
            let v0 = self.qd[d];
            let v_free = (inertia * v0 + dt * (tau_d - load)) / denom;
            let stop = self.coulomb[d] * dt / denom;
            let mut v = if v_free.abs() <= stop {
                0.0
            } else {
                v_free - stop * v_free.signum()
            };
            let lim = self.model.dof_joint(d).limit;
            let mut q = self.q[d] + v * dt;
            if q < lim.lower || q > lim.upper {
                q = lim.clamp(q);
                v = 0.0;
            }
            self.qdd[d] = (v - v0) / dt;
            self.qd[d] = v;
            self.q[d] = q;
        }
    }

    /// Link poses in the base frame at the current positions (computed on demand: the
    /// kinematic bodies are posed only when rapier steps).
    pub fn link_poses(&mut self) -> &[Isometry3<f64>] {
        self.model.link_poses_into(&self.q, &mut self.poses);
        &self.poses
    }
}
