//! The sphere collision model: the arm as chains of spheres placed evenly along segments between
//! chain points, checked against axis-aligned boxes and against itself. It is the benchmark
//! problem's model (`tx40-tabletop.toml`) and the fast check a planner calls millions of times.

use nalgebra::{Matrix3, Vector3};

use crate::motion::kinematics::chain::Chain;
use crate::motion::planning::space::Validity;

/// Most joints and spheres the allocation-free check handles.
const MAX_JOINTS: usize = 12;
const MAX_SPHERES: usize = 64;

/// A point of the chain: the origin of a joint frame, or the tip.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChainPoint {
    /// Origin of joint frame i.
    Joint(usize),
    /// The chain's tip.
    Tip,
}

/// Spheres placed evenly from one chain point to another, both ends included.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Name, for messages.
    pub name: String,
    /// Start point.
    pub from: ChainPoint,
    /// End point.
    pub to: ChainPoint,
    /// Radius of every sphere (m).
    pub radius: f64,
    /// Number of spheres (at least 1; 1 puts it at `from`).
    pub spheres: usize,
}

/// An axis-aligned box obstacle.
#[derive(Debug, Clone, PartialEq)]
pub struct AaBox {
    /// Name, for messages.
    pub name: String,
    /// Centre (m).
    pub center: Vector3<f64>,
    /// Half extents (m).
    pub half_extents: Vector3<f64>,
}

/// The arm as spheres, the obstacles as boxes, and which pairs count.
#[derive(Debug, Clone)]
pub struct SphereModel {
    /// The kinematics.
    pub chain: Chain,
    /// The sphere segments, in sphere-index order.
    pub segments: Vec<Segment>,
    /// Obstacles.
    pub boxes: Vec<AaBox>,
    /// Sphere-box pairs that never count (sphere index, box index).
    pub ignore_sphere_box: Vec<(usize, usize)>,
    /// Self-collision: every sphere in the first inclusive range against every sphere in the
    /// second.
    pub self_pairs: Vec<((usize, usize), (usize, usize))>,
    // Derived: per sphere, (segment, index along it) and the boxes it is checked against.
    sphere_segment: Vec<(usize, usize)>,
    sphere_boxes: Vec<Vec<usize>>,
    /// Per joint, an upper bound on the distance from its origin of any sphere centre beyond
    /// it: the sum of the offsets after it.
    reach: Vec<f64>,
}

impl SphereModel {
    /// Builds the model; checks that indices are in range.
    pub fn new(
        chain: Chain,
        segments: Vec<Segment>,
        boxes: Vec<AaBox>,
        ignore_sphere_box: Vec<(usize, usize)>,
        self_pairs: Vec<((usize, usize), (usize, usize))>,
    ) -> Result<Self, String> {
        let mut sphere_segment = Vec::new();
        for (si, s) in segments.iter().enumerate() {
            if s.spheres == 0 {
                return Err(format!("segment '{}' has no spheres", s.name));
            }
            for p in [s.from, s.to] {
                if let ChainPoint::Joint(j) = p
                    && j >= chain.dof()
                {
                    return Err(format!(
                        "segment '{}' names joint {j} of {}",
                        s.name,
                        chain.dof()
                    ));
                }
            }
            for k in 0..s.spheres {
                sphere_segment.push((si, k));
            }
        }
        let n = sphere_segment.len();
        if n > MAX_SPHERES || chain.dof() > MAX_JOINTS {
            return Err(format!(
                "the sphere model handles at most {MAX_SPHERES} spheres and {MAX_JOINTS} joints"
            ));
        }
        for &(s, b) in &ignore_sphere_box {
            if s >= n || b >= boxes.len() {
                return Err(format!(
                    "ignored pair (sphere {s}, box {b}) is out of range"
                ));
            }
        }
        for &((a0, a1), (b0, b1)) in &self_pairs {
            if a0 > a1 || b0 > b1 || a1 >= n || b1 >= n {
                return Err(format!(
                    "self pair [{a0}, {a1}] x [{b0}, {b1}] is out of range (0..{n})"
                ));
            }
        }
        let sphere_boxes = (0..n)
            .map(|s| {
                (0..boxes.len())
                    .filter(|b| !ignore_sphere_box.contains(&(s, *b)))
                    .collect()
            })
            .collect();
        let mut reach = vec![0.0; chain.dof()];
        let mut acc = chain.tip.translation.vector.norm();
        for i in (0..chain.dof()).rev() {
            reach[i] = acc;
            acc += chain.joints[i].origin_pos.norm();
        }
        Ok(Self {
            reach,
            chain,
            segments,
            boxes,
            ignore_sphere_box,
            self_pairs,
            sphere_segment,
            sphere_boxes,
        })
    }

    /// Number of spheres.
    pub fn sphere_count(&self) -> usize {
        self.sphere_segment.len()
    }

    /// Radius of sphere `i`.
    pub fn radius(&self, i: usize) -> f64 {
        self.segments[self.sphere_segment[i].0].radius
    }

    /// Sphere centres at `q`, written into `out` (one per sphere).
    fn centres_into(&self, q: &[f64], out: &mut [Vector3<f64>]) {
        let mut rot = [Matrix3::identity(); MAX_JOINTS];
        let mut pos = [Vector3::zeros(); MAX_JOINTS];
        let n = self.chain.dof();
        let (_, tip) = self
            .chain
            .joint_origins_into(q, &mut rot[..n], &mut pos[..n]);
        let point = |p: ChainPoint| match p {
            ChainPoint::Joint(j) => pos[j],
            ChainPoint::Tip => tip,
        };
        let mut i = 0;
        for s in &self.segments {
            let (a, b) = (point(s.from), point(s.to));
            for k in 0..s.spheres {
                let t = if s.spheres == 1 {
                    0.0
                } else {
                    k as f64 / (s.spheres - 1) as f64
                };
                out[i] = a + (b - a) * t;
                i += 1;
            }
        }
    }

    /// Sphere centres at `q`.
    pub fn centres(&self, q: &[f64]) -> Vec<Vector3<f64>> {
        let mut out = vec![Vector3::zeros(); self.sphere_count()];
        self.centres_into(q, &mut out);
        out
    }

    /// Signed distance from `c` to box `b`: positive outside, negative (the deepest axis)
    /// inside.
    #[inline]
    fn box_distance(c: &Vector3<f64>, b: &AaBox) -> f64 {
        let d = (c - b.center).abs() - b.half_extents;
        let outside = d.sup(&Vector3::zeros());
        if outside == Vector3::zeros() {
            d.max()
        } else {
            outside.norm()
        }
    }

    #[inline]
    fn overlaps_box(c: &Vector3<f64>, r: f64, b: &AaBox) -> bool {
        let d = ((c - b.center).abs() - b.half_extents).sup(&Vector3::zeros());
        d.norm_squared() < r * r
    }

    /// Whether any counted pair overlaps at `q` (the hot path: no allocation).
    #[inline]
    fn any_collision(&self, q: &[f64]) -> bool {
        let mut c = [Vector3::zeros(); MAX_SPHERES];
        self.centres_into(q, &mut c);
        for (s, boxes) in self.sphere_boxes.iter().enumerate() {
            let r = self.radius(s);
            if boxes
                .iter()
                .any(|&b| Self::overlaps_box(&c[s], r, &self.boxes[b]))
            {
                return true;
            }
        }
        self.self_pairs.iter().any(|&((a0, a1), (b0, b1))| {
            (a0..=a1).any(|a| {
                (b0..=b1).any(|b| {
                    let rr = self.radius(a) + self.radius(b);
                    a != b && (c[a] - c[b]).norm_squared() < rr * rr
                })
            })
        })
    }

    fn collisions(&self, q: &[f64], first_only: bool) -> Vec<String> {
        let mut out = Vec::new();
        let mut c = [Vector3::zeros(); MAX_SPHERES];
        self.centres_into(q, &mut c);
        for (s, boxes) in self.sphere_boxes.iter().enumerate() {
            let r = self.radius(s);
            for &b in boxes {
                if Self::overlaps_box(&c[s], r, &self.boxes[b]) {
                    if first_only {
                        return vec![String::new()];
                    }
                    out.push(format!(
                        "sphere {s} ({}) overlaps '{}'",
                        self.segments[self.sphere_segment[s].0].name, self.boxes[b].name
                    ));
                }
            }
        }
        for &((a0, a1), (b0, b1)) in &self.self_pairs {
            for a in a0..=a1 {
                for b in b0..=b1 {
                    if a == b {
                        continue;
                    }
                    let rr = self.radius(a) + self.radius(b);
                    if (c[a] - c[b]).norm_squared() < rr * rr {
                        if first_only {
                            return vec![String::new()];
                        }
                        out.push(format!(
                            "sphere {a} ({}) overlaps sphere {b} ({}) of the arm itself",
                            self.segments[self.sphere_segment[a].0].name,
                            self.segments[self.sphere_segment[b].0].name
                        ));
                    }
                }
            }
        }
        out
    }
}

impl Validity for SphereModel {
    fn dim(&self) -> usize {
        self.chain.dof()
    }

    #[inline]
    fn is_valid(&self, q: &[f64]) -> bool {
        self.chain.within_limits(q) && !self.any_collision(q)
    }

    fn clearance(&self, q: &[f64]) -> Option<f64> {
        let mut c = [Vector3::zeros(); MAX_SPHERES];
        self.centres_into(q, &mut c);
        let mut best = f64::INFINITY;
        for (s, boxes) in self.sphere_boxes.iter().enumerate() {
            let r = self.radius(s);
            for &b in boxes {
                best = best.min(Self::box_distance(&c[s], &self.boxes[b]) - r);
            }
        }
        for &((a0, a1), (b0, b1)) in &self.self_pairs {
            for a in a0..=a1 {
                for b in b0..=b1 {
                    if a != b {
                        // Both spheres move: each may use half the gap.
                        let gap = (c[a] - c[b]).norm() - self.radius(a) - self.radius(b);
                        best = best.min(gap / 2.0);
                    }
                }
            }
        }
        Some(best)
    }

    fn sweep_bound(&self, dq: &[f64]) -> Option<f64> {
        Some(dq.iter().zip(&self.reach).map(|(d, r)| d.abs() * r).sum())
    }

    fn explain(&self, q: &[f64]) -> Vec<String> {
        let mut out: Vec<String> = q
            .iter()
            .zip(&self.chain.joints)
            .filter(|(v, j)| **v < j.lower || **v > j.upper)
            .map(|(v, j)| {
                format!(
                    "{} at {v:.4} rad is outside its limits [{:.4}, {:.4}]",
                    j.name, j.lower, j.upper
                )
            })
            .collect();
        out.extend(self.collisions(q, false));
        out
    }
}
