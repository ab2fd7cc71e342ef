//! After planning: shortcutting a path, and time parameterisation within joint velocity and
//! acceleration limits into a trajectory that can be sampled at the controller rate.
//!
//! Simplification: the trajectory stops at every waypoint (a synchronised trapezoidal velocity
//! profile per segment, no blends through waypoints). Shortcutting first leaves few waypoints.

use rand::{RngExt, SeedableRng};

use crate::motion::planning::space::{Space, Validity, distance, interpolate, path_length};

/// Random shortcutting (Geraerts and Overmars, "Creating high-quality paths for motion
/// planning", 2007): two points at random arc lengths along the path are joined by a straight
/// motion when it is valid, `attempts` times. Never lengthens the path.
pub fn shortcut<V: Validity + ?Sized>(
    space: &Space,
    v: &V,
    path: &[Vec<f64>],
    attempts: usize,
    seed: u64,
) -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut p = path.to_vec();
    for _ in 0..attempts {
        if p.len() < 3 {
            break;
        }
        let len = path_length(&p);
        let (mut a, mut b) = (rng.random_range(0.0..len), rng.random_range(0.0..len));
        if a > b {
            std::mem::swap(&mut a, &mut b);
        }
        let (ia, qa) = point_at(&p, a);
        let (ib, qb) = point_at(&p, b);
        if ib <= ia {
            continue;
        }
        // Length of the detour replaced.
        let mut detour = distance(&qa, &p[ia + 1]);
        for k in ia + 1..ib {
            detour += distance(&p[k], &p[k + 1]);
        }
        detour -= distance(&qb, &p[ib + 1]);
        if distance(&qa, &qb) >= detour - 1e-9 {
            continue;
        }
        if !space.motion_valid(v, &qa, &qb) {
            continue;
        }
        let mut next = p[..=ia].to_vec();
        for q in [qa, qb] {
            if next.last().is_none_or(|l| distance(l, &q) > 1e-9) {
                next.push(q);
            }
        }
        for q in &p[ib + 1..] {
            if next.last().is_none_or(|l| distance(l, q) > 1e-9) {
                next.push(q.clone());
            }
        }
        p = next;
    }
    p
}

/// The segment index and state at arc length `s` along `path`.
fn point_at(path: &[Vec<f64>], s: f64) -> (usize, Vec<f64>) {
    let mut acc = 0.0;
    for i in 0..path.len() - 1 {
        let d = distance(&path[i], &path[i + 1]);
        if acc + d >= s || i + 2 == path.len() {
            let t = if d > 0.0 {
                ((s - acc) / d).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut q = vec![0.0; path[i].len()];
            interpolate(&path[i], &path[i + 1], t, &mut q);
            return (i, q);
        }
        acc += d;
    }
    (0, path[0].clone())
}

/// One segment's synchronised trapezoidal profile of the path parameter s in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Profile {
    t0: f64,
    duration: f64,
    /// Peak ds/dt.
    v: f64,
    /// ds/dt^2 while accelerating and braking.
    a: f64,
    /// Time spent accelerating.
    ta: f64,
}

impl Profile {
    fn new(t0: f64, vs: f64, as_: f64) -> Self {
        // Triangle if the peak speed cannot be reached within half the segment.
        if vs * vs / as_ >= 1.0 {
            let ta = (1.0 / as_).sqrt();
            Self {
                t0,
                duration: 2.0 * ta,
                v: as_ * ta,
                a: as_,
                ta,
            }
        } else {
            let ta = vs / as_;
            Self {
                t0,
                duration: 1.0 / vs + ta,
                v: vs,
                a: as_,
                ta,
            }
        }
    }

    /// (s, ds/dt) at time t in the segment.
    fn at(&self, t: f64) -> (f64, f64) {
        let t = t.clamp(0.0, self.duration);
        let td = self.duration - self.ta;
        if t < self.ta {
            (0.5 * self.a * t * t, self.a * t)
        } else if t <= td {
            (
                0.5 * self.a * self.ta * self.ta + self.v * (t - self.ta),
                self.v,
            )
        } else {
            let r = self.duration - t;
            (1.0 - 0.5 * self.a * r * r, self.a * r)
        }
    }
}

/// A time-parameterised joint path.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// The waypoints.
    pub waypoints: Vec<Vec<f64>>,
    profiles: Vec<Profile>,
}

/// Why a path could not be timed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct TimingError(pub String);

impl Trajectory {
    /// Times `path` so that no joint exceeds `vmax` (rad/s) or `amax` (rad/s^2).
    pub fn new(path: &[Vec<f64>], vmax: &[f64], amax: &[f64]) -> Result<Self, TimingError> {
        if path.is_empty() {
            return Err(TimingError("the path is empty".into()));
        }
        let n = path[0].len();
        if vmax.len() != n || amax.len() != n {
            return Err(TimingError(format!(
                "limits for {} and {} joints, path has {n}",
                vmax.len(),
                amax.len()
            )));
        }
        if vmax
            .iter()
            .chain(amax)
            .any(|x| !(x.is_finite() && *x > 0.0))
        {
            return Err(TimingError(
                "velocity and acceleration limits must be > 0".into(),
            ));
        }
        let mut profiles = Vec::new();
        let mut t = 0.0;
        for w in path.windows(2) {
            let mut vs = f64::INFINITY;
            let mut as_ = f64::INFINITY;
            for k in 0..n {
                let d = (w[1][k] - w[0][k]).abs();
                if d > 0.0 {
                    vs = vs.min(vmax[k] / d);
                    as_ = as_.min(amax[k] / d);
                }
            }
            if !vs.is_finite() {
                continue; // a repeated waypoint
            }
            let p = Profile::new(t, vs, as_);
            t += p.duration;
            profiles.push(p);
        }
        let mut waypoints = vec![path[0].clone()];
        for w in path.windows(2) {
            if distance(&w[0], &w[1]) > 0.0 {
                waypoints.push(w[1].clone());
            }
        }
        Ok(Self {
            waypoints,
            profiles,
        })
    }

    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.profiles.last().map_or(0.0, |p| p.t0 + p.duration)
    }

    /// Joint positions and velocities at time `t` (clamped to the trajectory).
    pub fn sample(&self, t: f64) -> (Vec<f64>, Vec<f64>) {
        let n = self.waypoints[0].len();
        if self.profiles.is_empty() {
            return (self.waypoints[0].clone(), vec![0.0; n]);
        }
        let i = self
            .profiles
            .partition_point(|p| p.t0 + p.duration < t)
            .min(self.profiles.len() - 1);
        let p = &self.profiles[i];
        let (s, sd) = p.at(t - p.t0);
        let (a, b) = (&self.waypoints[i], &self.waypoints[i + 1]);
        let q = a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect();
        let qd = a.iter().zip(b).map(|(x, y)| (y - x) * sd).collect();
        (q, qd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_trajectory_respects_its_limits_and_ends_at_rest_on_the_goal() {
        let path = vec![
            vec![0.0, 0.0],
            vec![1.0, 0.5],
            vec![1.0, 2.0],
            vec![1.02, 2.0],
        ];
        let vmax = [1.0, 2.0];
        let amax = [3.0, 4.0];
        let tr = Trajectory::new(&path, &vmax, &amax).unwrap();
        let dt = 1e-3;
        let mut prev = tr.sample(0.0);
        let mut t = dt;
        while t <= tr.duration() + dt {
            let cur = tr.sample(t);
            for k in 0..2 {
                assert!(cur.1[k].abs() <= vmax[k] + 1e-9, "v {t}");
                let acc = (cur.1[k] - prev.1[k]) / dt;
                assert!(acc.abs() <= amax[k] * 1.001 + 1e-6, "a {t} {acc}");
            }
            prev = cur;
            t += dt;
        }
        let end = tr.sample(tr.duration());
        assert_eq!(end.0, vec![1.02, 2.0]);
        assert!(end.1.iter().all(|v| v.abs() < 1e-12));
        // Each waypoint is passed at rest.
        let (q, qd) = tr.sample(tr.profiles[0].duration);
        assert!((q[0] - 1.0).abs() < 1e-12 && qd[0].abs() < 1e-12);
    }
}
