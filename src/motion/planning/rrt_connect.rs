//! RRT-Connect (Kuffner and LaValle, "RRT-Connect: an efficient approach to single-query path
//! planning", 2000): two trees, from the start and from the goal, each extended towards random
//! samples and then greedily connected to the other. Fast to a first solution; it does not
//! improve it (post-processing does).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::motion::planning::nn::KdTree;
use crate::motion::planning::space::{Space, Validity};

struct Tree {
    kd: KdTree,
    parent: Vec<u32>,
}

impl Tree {
    fn new(root: &[f64]) -> Self {
        let mut kd = KdTree::new(root.len());
        kd.insert(root);
        Self {
            kd,
            parent: vec![u32::MAX],
        }
    }

    fn add(&mut self, q: &[f64], parent: usize) -> usize {
        self.parent.push(parent as u32);
        self.kd.insert(q)
    }

    fn path_to_root(&self, mut n: usize) -> Vec<Vec<f64>> {
        let mut out = Vec::new();
        loop {
            out.push(self.kd.point(n).to_vec());
            let p = self.parent[n];
            if p == u32::MAX {
                return out;
            }
            n = p as usize;
        }
    }
}

enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

/// An RRT-Connect search between two states.
pub struct RrtConnect<'a, V: Validity + ?Sized> {
    space: &'a Space,
    validity: &'a V,
    range: f64,
    trees: [Tree; 2],
    rng: ChaCha8Rng,
    solution: Option<Vec<Vec<f64>>>,
    iterations: u64,
}

impl<'a, V: Validity + ?Sized> RrtConnect<'a, V> {
    /// Trees at `start` and `goal` (both valid), extending by at most `range` per step.
    pub fn new(
        space: &'a Space,
        validity: &'a V,
        start: &[f64],
        goal: &[f64],
        range: f64,
        seed: u64,
    ) -> Self {
        let mut s = Self {
            space,
            validity,
            range,
            trees: [Tree::new(start), Tree::new(goal)],
            rng: ChaCha8Rng::seed_from_u64(seed),
            solution: None,
            iterations: 0,
        };
        if space.motion_valid(validity, start, goal) {
            s.solution = Some(vec![start.to_vec(), goal.to_vec()]);
        }
        s
    }

    /// The path found, start first.
    pub fn solution(&self) -> Option<&Vec<Vec<f64>>> {
        self.solution.as_ref()
    }

    /// Distance from the goal of the start tree's closest node (0 once connected).
    pub fn distance_to_goal(&self) -> f64 {
        if self.solution.is_some() {
            return 0.0;
        }
        let goal = self.trees[1].kd.point(0);
        self.trees[0]
            .kd
            .nearest(goal)
            .map_or(f64::INFINITY, |(_, d2)| d2.sqrt())
    }

    /// Nodes in both trees.
    pub fn len(&self) -> usize {
        self.trees[0].kd.len() + self.trees[1].kd.len()
    }

    /// Whether the trees hold only their roots (never empty).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Iterations run so far.
    pub fn iterations(&self) -> u64 {
        self.iterations
    }

    fn extend(&mut self, t: usize, target: &[f64]) -> Extend {
        let (near, d2) = self.trees[t].kd.nearest(target).expect("trees have roots");
        let d = d2.sqrt();
        let from = self.trees[t].kd.point(near).to_vec();
        let (new, reached) = if d > self.range {
            let s = self.range / d;
            (
                from.iter()
                    .zip(target)
                    .map(|(a, b)| a + (b - a) * s)
                    .collect::<Vec<_>>(),
                false,
            )
        } else {
            (target.to_vec(), true)
        };
        if d < 1e-12 {
            return Extend::Reached(near);
        }
        if !self.space.motion_valid(self.validity, &from, &new) {
            return Extend::Trapped;
        }
        let id = self.trees[t].add(&new, near);
        if reached {
            Extend::Reached(id)
        } else {
            Extend::Advanced(id)
        }
    }

    /// One iteration: extend one tree towards a sample, then connect the other to the new node.
    /// Trees swap roles every iteration.
    pub fn step(&mut self) {
        if self.solution.is_some() {
            return;
        }
        self.iterations += 1;
        let a = (self.iterations % 2) as usize;
        let b = 1 - a;
        let sample: Vec<f64> = (0..self.space.dim())
            .map(|k| {
                self.rng
                    .random_range(self.space.lower[k]..=self.space.upper[k])
            })
            .collect();
        let new_a = match self.extend(a, &sample) {
            Extend::Trapped => return,
            Extend::Advanced(i) | Extend::Reached(i) => i,
        };
        let target = self.trees[a].kd.point(new_a).to_vec();
        loop {
            match self.extend(b, &target) {
                Extend::Trapped => return,
                Extend::Advanced(_) => continue,
                Extend::Reached(new_b) => {
                    let mut pa = self.trees[a].path_to_root(new_a);
                    let pb = self.trees[b].path_to_root(new_b);
                    pa.reverse();
                    // pa: root_a .. new_a; pb: new_b (== new_a) .. root_b
                    pa.extend(pb.into_iter().skip(1));
                    if a == 1 {
                        pa.reverse();
                    }
                    self.solution = Some(pa);
                    return;
                }
            }
        }
    }
}
