//! Motion trajectory morphing: a learned motion replayed from another start to another goal
//! while keeping its dynamic character (iOA section 2.3.3 names morphing without giving a
//! method). The method here is the dynamic movement primitive in the form of Pastor, Hoffmann,
//! Asfour and Schaal, "Learning and generalization of motor skills by learning from
//! demonstration" (ICRA 2009), per dimension with one shared phase s:
//!
//!   tau v' = K (g - x) - D v - K (g - x0) s + K f(s),   tau x' = v,   tau s' = -alpha s,
//!   f(s) = sum_i psi_i(s) w_i s / sum_i psi_i(s),        psi_i(s) = exp(-h_i (s - c_i)^2).
//!
//! The weights come from locally weighted regression on the demonstration. The system is linear
//! in (x - x0, g - x0, f), so scaling f by k = (g' - x0') / (g - x0) reproduces the
//! demonstration scaled by k about the new start, with its velocity profile scaled by k: the
//! spatial scaling of the original DMP (Ijspeert, Nakanishi, Hoffmann, Pastor and Schaal,
//! Neural Computation 2013). A dimension whose demonstration returns near its start (a tilt that
//! ends upright: |g - x0| under a tenth of the demonstration's range in it) is not scaled; there
//! the form of Pastor et al. moves the motion to the new goal without mirroring or blowing it up.

/// The shape parameters of a primitive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DmpSettings {
    /// Basis functions per dimension.
    pub basis: usize,
    /// Spring constant K (1/s^2 times tau^2).
    pub k: f64,
    /// Phase decay alpha: s falls to exp(-alpha) at t = tau.
    pub alpha: f64,
}

impl Default for DmpSettings {
    fn default() -> Self {
        Self {
            basis: 50,
            k: 150.0,
            alpha: 4.6,
        }
    }
}

/// A learned movement primitive over several dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct Dmp {
    settings: DmpSettings,
    d: f64,
    /// Duration of the demonstration (s).
    pub tau: f64,
    /// Start of the demonstration, per dimension.
    pub x0: Vec<f64>,
    /// End of the demonstration, per dimension.
    pub goal: Vec<f64>,
    /// Per dimension, whether the demonstration moves far enough to be scaled.
    scalable: Vec<bool>,
    centres: Vec<f64>,
    widths: Vec<f64>,
    weights: Vec<Vec<f64>>,
}

/// Why a motion could not be learned or morphed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MorphError {
    /// The demonstration is too short.
    #[error("a demonstration needs at least 3 samples; it has {0}")]
    TooShort(usize),
    /// Samples of different widths or not finite.
    #[error("demonstration sample {0} is malformed (wrong width or not finite)")]
    BadSample(usize),
    /// Start or goal of the wrong dimension.
    #[error("the motion has {want} dimensions; {what} has {got}")]
    Dimension {
        what: &'static str,
        got: usize,
        want: usize,
    },
}

impl Dmp {
    /// Learns a primitive from `samples`, one row per time step `dt` apart.
    pub fn learn(samples: &[Vec<f64>], dt: f64, settings: DmpSettings) -> Result<Dmp, MorphError> {
        let n = samples.len();
        if n < 3 {
            return Err(MorphError::TooShort(n));
        }
        let dim = samples[0].len();
        for (i, s) in samples.iter().enumerate() {
            if s.len() != dim || s.iter().any(|v| !v.is_finite()) {
                return Err(MorphError::BadSample(i));
            }
        }
        let tau = dt * (n - 1) as f64;
        let k = settings.k;
        let d = 2.0 * k.sqrt();
        let nb = settings.basis.max(1);
        // Centres evenly spaced in time, so exponentially in phase; widths from the spacing.
        let centres: Vec<f64> = (0..nb)
            .map(|i| (-settings.alpha * i as f64 / (nb - 1).max(1) as f64).exp())
            .collect();
        let widths: Vec<f64> = (0..nb)
            .map(|i| {
                let next = if i + 1 < nb {
                    centres[i + 1]
                } else {
                    centres[i] * 0.5
                };
                1.0 / ((centres[i] - next).powi(2) * 0.5).max(1e-12)
            })
            .collect();
        let x0 = samples[0].clone();
        let goal = samples[n - 1].clone();
        let mut weights = vec![vec![0.0; nb]; dim];
        for j in 0..dim {
            let x: Vec<f64> = samples.iter().map(|s| s[j]).collect();
            // tau-scaled velocity and acceleration by central differences.
            let v: Vec<f64> = (0..n)
                .map(|i| {
                    let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                    tau * (x[b] - x[a]) / (dt * (b - a) as f64)
                })
                .collect();
            let vd: Vec<f64> = (0..n)
                .map(|i| {
                    let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                    tau * (v[b] - v[a]) / (dt * (b - a) as f64)
                })
                .collect();
            let g = goal[j];
            let mut num = vec![0.0; nb];
            let mut den = vec![0.0; nb];
            for i in 0..n {
                let s = (-settings.alpha * (i as f64 * dt) / tau).exp();
                let f_target = (vd[i] + d * v[i]) / k - (g - x[i]) + (g - x0[j]) * s;
                for b in 0..nb {
                    let psi = (-widths[b] * (s - centres[b]).powi(2)).exp();
                    num[b] += s * psi * f_target;
                    den[b] += s * s * psi;
                }
            }
            for b in 0..nb {
                weights[j][b] = if den[b] > 1e-12 { num[b] / den[b] } else { 0.0 };
            }
        }
        let scalable = (0..dim)
            .map(|j| {
                let (lo, hi) = samples
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| {
                        (l.min(s[j]), h.max(s[j]))
                    });
                (goal[j] - x0[j]).abs() > 0.1 * (hi - lo) && (goal[j] - x0[j]).abs() > 1e-9
            })
            .collect();
        Ok(Dmp {
            settings,
            d,
            tau,
            scalable,
            x0,
            goal,
            centres,
            widths,
            weights,
        })
    }

    /// Dimensions.
    pub fn dim(&self) -> usize {
        self.x0.len()
    }

    fn forcing(&self, j: usize, s: f64) -> f64 {
        let mut num = 0.0;
        let mut den = 0.0;
        for ((c, h), w) in self.centres.iter().zip(&self.widths).zip(&self.weights[j]) {
            let psi = (-h * (s - c).powi(2)).exp();
            num += psi * w;
            den += psi;
        }
        if den > 1e-300 { num * s / den } else { 0.0 }
    }

    /// Rolls the primitive out from `start` to `goal` for `duration` seconds, returning one
    /// row every `dt` (positions), integrated with 10 sub-steps per row.
    pub fn rollout(
        &self,
        start: &[f64],
        goal: &[f64],
        dt: f64,
        duration: f64,
    ) -> Result<Vec<Vec<f64>>, MorphError> {
        for (what, v) in [("the start", start), ("the goal", goal)] {
            if v.len() != self.dim() {
                return Err(MorphError::Dimension {
                    what,
                    got: v.len(),
                    want: self.dim(),
                });
            }
        }
        let k = self.settings.k;
        let steps = (duration / dt).round() as usize;
        let sub = 10;
        let h = dt / sub as f64;
        let mut x = start.to_vec();
        let mut v = vec![0.0; self.dim()];
        let mut s = 1.0f64;
        let scale: Vec<f64> = (0..self.dim())
            .map(|j| {
                if self.scalable[j] {
                    (goal[j] - start[j]) / (self.goal[j] - self.x0[j])
                } else {
                    1.0
                }
            })
            .collect();
        let mut out = vec![x.clone()];
        for _ in 0..steps {
            for _ in 0..sub {
                for j in 0..self.dim() {
                    let a = (k * (goal[j] - x[j]) - self.d * v[j] - k * (goal[j] - start[j]) * s
                        + k * scale[j] * self.forcing(j, s))
                        / self.tau;
                    v[j] += a * h;
                    x[j] += v[j] / self.tau * h;
                }
                s += -self.settings.alpha * s / self.tau * h;
            }
            out.push(x.clone());
        }
        Ok(out)
    }
}

/// Speed (norm of the finite-difference velocity) along a trajectory sampled every `dt`.
pub fn speed_profile(traj: &[Vec<f64>], dt: f64) -> Vec<f64> {
    traj.windows(2)
        .map(|w| {
            w[0].iter()
                .zip(&w[1])
                .map(|(a, b)| (b - a) * (b - a))
                .sum::<f64>()
                .sqrt()
                / dt
        })
        .collect()
}

/// Pearson correlation of two equally long series.
pub fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let ma = a.iter().sum::<f64>() / n;
    let mb = b.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    sab / (saa * sbb).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A demonstration: a minimum-jerk reach in x and a bump in y that returns to its start.
    fn demo(dt: f64, t_end: f64) -> Vec<Vec<f64>> {
        let n = (t_end / dt).round() as usize;
        (0..=n)
            .map(|i| {
                let u = i as f64 / n as f64;
                let mj = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
                vec![0.3 * mj, 0.1 * (std::f64::consts::PI * u).sin().powi(2)]
            })
            .collect()
    }

    #[test]
    fn the_demonstration_is_reproduced() {
        let dt = 0.01;
        let d = demo(dt, 2.0);
        let dmp = Dmp::learn(&d, dt, DmpSettings::default()).unwrap();
        let r = dmp.rollout(&d[0], d.last().unwrap(), dt, 2.0).unwrap();
        let worst = d
            .iter()
            .zip(&r)
            .map(|(a, b)| {
                a.iter()
                    .zip(b)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        assert!(worst < 0.01, "{worst}");
    }

    #[test]
    fn a_new_goal_is_reached_and_the_velocity_profile_kept() {
        let dt = 0.01;
        let d = demo(dt, 2.0);
        let dmp = Dmp::learn(&d, dt, DmpSettings::default()).unwrap();
        let start = [0.05, -0.03];
        let goal = [0.42, 0.06];
        let r = dmp.rollout(&start, &goal, dt, 2.6).unwrap();
        let end = r.last().unwrap();
        let err = ((end[0] - goal[0]).powi(2) + (end[1] - goal[1]).powi(2)).sqrt();
        assert!(err < 0.01, "{err}");
        let n = d.len();
        let c = correlation(&speed_profile(&d, dt), &speed_profile(&r[..n], dt));
        assert!(c > 0.95, "{c}");
    }
}
