//! The joint space a planner searches: bounds, the Euclidean metric, and motion checking at a
//! fixed resolution against a [`Validity`] checker.

/// Decides whether a joint configuration is free of collisions.
pub trait Validity {
    /// Number of joints.
    fn dim(&self) -> usize;
    /// Whether `q` is within limits and collision-free.
    fn is_valid(&self, q: &[f64]) -> bool;
    /// What is wrong with `q`: each colliding pair or violated limit, in words (empty if valid).
    fn explain(&self, q: &[f64]) -> Vec<String>;

    /// A lower bound on how far (m) any point of the robot can move from its place at `q`
    /// before it touches anything (0 or less in collision), if the checker can tell. With it and
    /// [`Validity::sweep_bound`], motions are checked exactly rather than at a resolution.
    fn clearance(&self, _q: &[f64]) -> Option<f64> {
        None
    }

    /// An upper bound on how far (m) any point of the robot moves when the joints move by `dq`
    /// along a straight line in joint space.
    fn sweep_bound(&self, _dq: &[f64]) -> Option<f64> {
        None
    }
}

/// Clearance below which a state counts as in contact (m): the certified motion check stops
/// stepping here.
pub const CONTACT_TOLERANCE: f64 = 1e-5;

/// A box-bounded joint space with the Euclidean metric.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    /// Lower bounds (rad).
    pub lower: Vec<f64>,
    /// Upper bounds (rad).
    pub upper: Vec<f64>,
    /// Largest joint-space step between two states checked along a motion (rad).
    pub resolution: f64,
}

/// Euclidean distance between two configurations.
#[inline]
pub fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// `out = a + (b - a) * t`.
#[inline]
pub fn interpolate(a: &[f64], b: &[f64], t: f64, out: &mut [f64]) {
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        *o = x + (y - x) * t;
    }
}

impl Space {
    /// A space with these bounds, checking motions every `fraction` of its largest extent (the
    /// diagonal of the bounds, as OMPL's `getMaximumExtent`).
    pub fn with_resolution_fraction(lower: Vec<f64>, upper: Vec<f64>, fraction: f64) -> Self {
        let mut s = Self {
            lower,
            upper,
            resolution: 0.0,
        };
        s.resolution = s.max_extent() * fraction;
        s
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// The diagonal of the bounds.
    pub fn max_extent(&self) -> f64 {
        distance(&self.lower, &self.upper)
    }

    /// Whether `q` lies inside the bounds.
    pub fn contains(&self, q: &[f64]) -> bool {
        q.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(v, (l, u))| v >= l && v <= u)
    }

    /// Whether the straight motion from `a` to `b` is valid: `b` and the states between, every
    /// `resolution` at most, checked in bisection order (so that a collision in the middle is
    /// found early). `a` is assumed valid.
    pub fn motion_valid<V: Validity + ?Sized>(&self, v: &V, a: &[f64], b: &[f64]) -> bool {
        if !v.is_valid(b) {
            return false;
        }
        if let Some(ok) = certified_motion(v, a, b) {
            return ok;
        }
        self.motion_valid_sampled(v, a, b)
    }

    /// Whether the states along `a` to `b`, every `resolution` at most, are valid (the
    /// sampled check, whatever the checker offers).
    pub fn motion_valid_sampled<V: Validity + ?Sized>(&self, v: &V, a: &[f64], b: &[f64]) -> bool {
        if !v.is_valid(b) {
            return false;
        }
        let n = (distance(a, b) / self.resolution).ceil() as usize;
        if n < 2 {
            return true;
        }
        let mut buf = [0.0f64; 16];
        let mut heap;
        let q: &mut [f64] = if a.len() <= 16 {
            &mut buf[..a.len()]
        } else {
            heap = vec![0.0; a.len()];
            &mut heap
        };
        // Bisection order over the interior points 1..n-1.
        let mut queue = std::collections::VecDeque::with_capacity(16);
        queue.push_back((1usize, n - 1));
        while let Some((lo, hi)) = queue.pop_front() {
            if lo > hi {
                continue;
            }
            let mid = (lo + hi) / 2;
            interpolate(a, b, mid as f64 / n as f64, q);
            if !v.is_valid(q) {
                return false;
            }
            if mid > lo {
                queue.push_back((lo, mid - 1));
            }
            queue.push_back((mid + 1, hi));
        }
        true
    }

    /// Whether every segment of `path` passes the sampled check at this space's resolution.
    pub fn path_valid_sampled<V: Validity + ?Sized>(&self, v: &V, path: &[Vec<f64>]) -> bool {
        path.first().is_none_or(|q| v.is_valid(q))
            && path
                .windows(2)
                .all(|w| self.motion_valid_sampled(v, &w[0], &w[1]))
    }

    /// Whether every segment of `path` is a valid motion (and its first state valid).
    pub fn path_valid<V: Validity + ?Sized>(&self, v: &V, path: &[Vec<f64>]) -> bool {
        path.first().is_none_or(|q| v.is_valid(q))
            && path.windows(2).all(|w| self.motion_valid(v, &w[0], &w[1]))
    }
}

/// Conservative advancement along a straight joint motion (as in Schwarzer, Saha and Latombe,
/// "Exact collision checking of robot paths", 2002): from each state the arm may advance as far
/// as its clearance allows, since no point moves farther than the sweep bound. `None` if the
/// checker gives no clearance.
fn certified_motion<V: Validity + ?Sized>(v: &V, a: &[f64], b: &[f64]) -> Option<bool> {
    let dq: Vec<f64> = a.iter().zip(b).map(|(x, y)| y - x).collect();
    let sweep = v.sweep_bound(&dq)?;
    if sweep <= 0.0 {
        return Some(true);
    }
    let mut q = a.to_vec();
    let mut t = 0.0;
    while t < 1.0 {
        interpolate(a, b, t, &mut q);
        let c = v.clearance(&q)?;
        if c <= CONTACT_TOLERANCE {
            return Some(false);
        }
        t += c / sweep;
    }
    Some(true)
}

/// Joint-space length of a path (the benchmark's cost).
pub fn path_length(path: &[Vec<f64>]) -> f64 {
    path.windows(2).map(|w| distance(&w[0], &w[1])).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Valid everywhere except a slab 0.4 < x < 0.41.
    struct Slab;
    impl Validity for Slab {
        fn dim(&self) -> usize {
            2
        }
        fn is_valid(&self, q: &[f64]) -> bool {
            !(q[0] > 0.4 && q[0] < 0.41)
        }
        fn explain(&self, _: &[f64]) -> Vec<String> {
            vec![]
        }
    }

    #[test]
    fn a_thin_obstacle_is_found_at_fine_resolution_and_missed_at_coarse() {
        let fine = Space {
            lower: vec![0.0; 2],
            upper: vec![1.0; 2],
            resolution: 0.005,
        };
        assert!(!fine.motion_valid(&Slab, &[0.0, 0.0], &[1.0, 0.0]));
        assert!(fine.motion_valid(&Slab, &[0.0, 0.0], &[0.3, 0.9]));
        let coarse = Space {
            resolution: 0.3,
            ..fine
        };
        assert!(coarse.motion_valid(&Slab, &[0.0, 0.0], &[1.0, 0.0]));
    }
}
