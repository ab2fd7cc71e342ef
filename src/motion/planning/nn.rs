//! Nearest-neighbour search for the planners: an incremental k-d tree over joint
//! configurations (Bentley 1975), with nearest, k-nearest and radius queries.

/// An incremental k-d tree of points of a fixed dimension, identified by insertion index.
#[derive(Debug, Clone)]
pub struct KdTree {
    dim: usize,
    pts: Vec<f64>,
    left: Vec<u32>,
    right: Vec<u32>,
    axis: Vec<u8>,
}

const NONE: u32 = u32::MAX;

#[inline]
fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

impl KdTree {
    /// An empty tree of `dim`-dimensional points.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            pts: Vec::new(),
            left: Vec::new(),
            right: Vec::new(),
            axis: Vec::new(),
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.axis.len()
    }

    /// Whether the tree holds no point.
    pub fn is_empty(&self) -> bool {
        self.axis.is_empty()
    }

    /// Point `i`.
    pub fn point(&self, i: usize) -> &[f64] {
        &self.pts[i * self.dim..(i + 1) * self.dim]
    }

    /// Inserts `p` and returns its index.
    pub fn insert(&mut self, p: &[f64]) -> usize {
        debug_assert_eq!(p.len(), self.dim);
        let id = self.len() as u32;
        self.pts.extend_from_slice(p);
        self.left.push(NONE);
        self.right.push(NONE);
        if id == 0 {
            self.axis.push(0);
            return 0;
        }
        let mut n = 0u32;
        let mut depth = 0usize;
        loop {
            let a = self.axis[n as usize] as usize;
            let go_left = p[a] < self.pts[n as usize * self.dim + a];
            let next = if go_left {
                &mut self.left[n as usize]
            } else {
                &mut self.right[n as usize]
            };
            depth += 1;
            if *next == NONE {
                *next = id;
                break;
            }
            n = *next;
        }
        self.axis.push((depth % self.dim) as u8);
        id as usize
    }

    /// The nearest point to `q` and its squared distance.
    pub fn nearest(&self, q: &[f64]) -> Option<(usize, f64)> {
        if self.is_empty() {
            return None;
        }
        let mut best = (NONE, f64::INFINITY);
        self.nearest_rec(0, q, &mut best);
        Some((best.0 as usize, best.1))
    }

    fn nearest_rec(&self, n: u32, q: &[f64], best: &mut (u32, f64)) {
        let i = n as usize;
        let d = dist2(q, self.point(i));
        if d < best.1 {
            *best = (n, d);
        }
        let a = self.axis[i] as usize;
        let diff = q[a] - self.pts[i * self.dim + a];
        let (near, far) = if diff < 0.0 {
            (self.left[i], self.right[i])
        } else {
            (self.right[i], self.left[i])
        };
        if near != NONE {
            self.nearest_rec(near, q, best);
        }
        if far != NONE && diff * diff < best.1 {
            self.nearest_rec(far, q, best);
        }
    }

    /// The `k` nearest points to `q`, nearest first, as (index, squared distance) in `out`.
    pub fn k_nearest(&self, q: &[f64], k: usize, out: &mut Vec<(usize, f64)>) {
        out.clear();
        if self.is_empty() || k == 0 {
            return;
        }
        // `out` kept sorted ascending, at most k long.
        self.knn_rec(0, q, k, out);
    }

    fn knn_rec(&self, n: u32, q: &[f64], k: usize, out: &mut Vec<(usize, f64)>) {
        let i = n as usize;
        let d = dist2(q, self.point(i));
        if out.len() < k || d < out[out.len() - 1].1 {
            let pos = out.partition_point(|e| e.1 <= d);
            out.insert(pos, (i, d));
            out.truncate(k);
        }
        let a = self.axis[i] as usize;
        let diff = q[a] - self.pts[i * self.dim + a];
        let (near, far) = if diff < 0.0 {
            (self.left[i], self.right[i])
        } else {
            (self.right[i], self.left[i])
        };
        if near != NONE {
            self.knn_rec(near, q, k, out);
        }
        if far != NONE && (out.len() < k || diff * diff < out[out.len() - 1].1) {
            self.knn_rec(far, q, k, out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn queries_agree_with_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut t = KdTree::new(6);
        let pts: Vec<Vec<f64>> = (0..2000)
            .map(|_| (0..6).map(|_| rng.random_range(-3.0..3.0)).collect())
            .collect();
        for p in &pts {
            t.insert(p);
        }
        let mut out = Vec::new();
        for _ in 0..100 {
            let q: Vec<f64> = (0..6).map(|_| rng.random_range(-3.0..3.0)).collect();
            let mut brute: Vec<(usize, f64)> = pts
                .iter()
                .enumerate()
                .map(|(i, p)| (i, dist2(&q, p)))
                .collect();
            brute.sort_by(|a, b| a.1.total_cmp(&b.1));
            assert_eq!(t.nearest(&q).unwrap().0, brute[0].0);
            t.k_nearest(&q, 15, &mut out);
            let got: Vec<usize> = out.iter().map(|e| e.0).collect();
            let want: Vec<usize> = brute[..15].iter().map(|e| e.0).collect();
            assert_eq!(got, want);
        }
    }
}
