//! The joint servo that runs on each DSP (Mybot-KSR) or in the CS8 controller (TX-40) every
//! 0.5 ms: it turns the targets that arrive once per link cycle into a smooth reference, and the
//! reference into a motor torque with a PID law, saturated at the joint's torque limit.
//!
//! Reference: a position target is approached at the speed that would reach it in one link
//! period (linear interpolation of the streamed targets), never faster than the joint's speed
//! limit; a velocity target moves the reference at that speed. Torque:
//! `tau = kp (r - q) + kd (r' - q') + ki * integral(r - q)`, with the integral clamped so that
//! its share never exceeds the torque limit, and `tau` clamped to `[-effort, effort]`. The
//! integrator runs only while |r - q| < `integral_zone` (conditional integration, a standard
//! anti-windup): a moving reference's lag does not wind it up, a static load is still removed.

use crate::hardware::JointTarget;
use crate::model::JointLimit;
use crate::robot::ActuatorParams;

/// One joint's servo.
#[derive(Debug, Clone)]
pub struct JointServo {
    params: ActuatorParams,
    limit: JointLimit,
    interpolation_s: f64,
    target: JointTarget,
    reference: f64,
    ref_velocity: f64,
    integral: f64,
}

impl JointServo {
    /// A servo holding position `q0`, with targets arriving every `interpolation_s` seconds.
    pub fn new(params: ActuatorParams, limit: JointLimit, q0: f64, interpolation_s: f64) -> Self {
        Self {
            params,
            limit,
            interpolation_s: interpolation_s.max(1e-6),
            target: JointTarget::Position(q0),
            reference: q0,
            ref_velocity: 0.0,
            integral: 0.0,
        }
    }

    /// Takes a new target (already checked by the safety layer).
    pub fn set_target(&mut self, target: JointTarget) {
        self.target = target;
    }

    /// The current target.
    pub fn target(&self) -> JointTarget {
        self.target
    }

    /// The current reference position (rad).
    pub fn reference(&self) -> f64 {
        self.reference
    }

    /// One servo period of `dt` seconds on the measured position `q` and velocity `qd`:
    /// returns the joint torque command (N m).
    pub fn update(&mut self, q: f64, qd: f64, dt: f64) -> f64 {
        let vmax = self.limit.velocity;
        let v = match self.target {
            JointTarget::Position(goal) => {
                ((goal - self.reference) / self.interpolation_s.max(dt)).clamp(-vmax, vmax)
            }
            JointTarget::Velocity(v) => v.clamp(-vmax, vmax),
        };
        let mut next = self.reference + v * dt;
        if let JointTarget::Position(goal) = self.target {
            // Do not overshoot the goal within a step.
            if (goal - self.reference) * (goal - next) < 0.0 {
                next = goal;
            }
        }
        next = self.limit.clamp(next);
        self.ref_velocity = (next - self.reference) / dt;
        self.reference = next;

        let p = &self.params;
        let e = self.reference - q;
        let effort = self.limit.effort;
        if p.ki > 0.0 && e.abs() < p.integral_zone {
            self.integral = (self.integral + e * dt).clamp(-effort / p.ki, effort / p.ki);
        }
        let tau = p.kp * e + p.kd * (self.ref_velocity - qd) + p.ki * self.integral;
        tau.clamp(-effort, effort)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn servo() -> JointServo {
        let params = ActuatorParams {
            gear_ratio: 100.0,
            rotor_inertia: 1e-5,
            kp: 100.0,
            kd: 5.0,
            ki: 0.0,
            integral_zone: 0.01,
            viscous: 0.0,
            coulomb: 0.0,
        };
        let limit = JointLimit {
            lower: -1.0,
            upper: 1.0,
            effort: 20.0,
            velocity: 2.0,
        };
        JointServo::new(params, limit, 0.0, 0.01)
    }

    #[test]
    fn reference_is_rate_limited_and_stops_at_the_goal() {
        let mut s = servo();
        s.set_target(JointTarget::Position(0.5));
        for _ in 0..100 {
            s.update(0.0, 0.0, 0.0005);
        }
        // 2 rad/s for 50 ms.
        assert!((s.reference() - 0.1).abs() < 1e-9, "{}", s.reference());
        for _ in 0..1000 {
            s.update(0.0, 0.0, 0.0005);
        }
        assert!((s.reference() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn torque_saturates_at_the_effort_limit() {
        let mut s = servo();
        s.set_target(JointTarget::Position(1.0));
        for _ in 0..2000 {
            s.update(0.0, 0.0, 0.0005);
        }
        assert_eq!(s.update(0.0, 0.0, 0.0005), 20.0);
    }

    #[test]
    fn velocity_mode_stays_inside_the_limits() {
        let mut s = servo();
        s.set_target(JointTarget::Velocity(10.0));
        for _ in 0..4000 {
            s.update(0.0, 0.0, 0.0005);
        }
        assert_eq!(s.reference(), 1.0);
    }
}
