//! The moving target's term of eq. (2.5): an estimate of de/dt, the feature error's change due to
//! the target's own motion, which the law feeds forward (- J_e^+ de/dt) so that the servo does
//! not lag behind an object that moves.
//!
//! The paper writes the term and does not say how it was estimated. The estimate here is the
//! usual one (Chaumette and Hutchinson, "Visual servo control, part I", 2006, section V-B): the
//! error's measured change, less the part the camera's own motion explains,
//! de/dt ~ (e_k - e_{k-1}) / dt - J_e q_dot, with q_dot the measured joint velocities, smoothed
//! by a first-order filter (`smoothing` in [0, 1): the weight of the previous estimate), since
//! the difference of two noisy feature errors is noisier still.

use nalgebra::{DMatrix, DVector};

/// The estimator of de/dt, fed once per servo period.
#[derive(Debug, Clone)]
pub struct TargetMotion {
    smoothing: f64,
    last: Option<(f64, DVector<f64>)>,
    estimate: Option<DVector<f64>>,
}

impl TargetMotion {
    /// An estimator smoothing with weight `smoothing` (clamped into [0, 0.99]) on the previous
    /// estimate.
    pub fn new(smoothing: f64) -> Self {
        Self {
            smoothing: smoothing.clamp(0.0, 0.99),
            last: None,
            estimate: None,
        }
    }

    /// Forgets what it saw (the target was lost, or the servo stopped).
    pub fn reset(&mut self) {
        self.last = None;
        self.estimate = None;
    }

    /// Takes the error `e` at time `t` (s), the task Jacobian `j_e` and the measured joint
    /// velocities `qd` there; returns the estimate of de/dt (none before a second sample).
    pub fn update(
        &mut self,
        t: f64,
        e: &DVector<f64>,
        j_e: &DMatrix<f64>,
        qd: &DVector<f64>,
    ) -> Option<DVector<f64>> {
        let raw = match &self.last {
            Some((t0, e0)) if t > *t0 && e0.len() == e.len() => {
                Some((e - e0) / (t - t0) - j_e * qd)
            }
            _ => None,
        };
        self.last = Some((t, e.clone()));
        let raw = raw?;
        let next = match &self.estimate {
            Some(prev) if prev.len() == raw.len() => {
                prev * self.smoothing + raw * (1.0 - self.smoothing)
            }
            _ => raw,
        };
        self.estimate = Some(next.clone());
        Some(next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_moving_alone_is_seen_moving_and_the_cameras_own_motion_is_taken_out() {
        // e grows at 0.5 per second while the camera does not move.
        let mut m = TargetMotion::new(0.0);
        let j = DMatrix::from_row_slice(1, 1, &[2.0]);
        let still = DVector::from_element(1, 0.0);
        assert!(
            m.update(0.0, &DVector::from_element(1, 0.0), &j, &still)
                .is_none()
        );
        let d = m
            .update(0.1, &DVector::from_element(1, 0.05), &j, &still)
            .unwrap();
        assert!((d[0] - 0.5).abs() < 1e-12);
        // The same change, all of it explained by the camera's motion (J qd = 0.5): no target
        // motion.
        let moving = DVector::from_element(1, 0.25);
        let d = m
            .update(0.2, &DVector::from_element(1, 0.10), &j, &moving)
            .unwrap();
        assert!(d[0].abs() < 1e-12, "{d}");
    }
}
