//! RRT* (Karaman and Frazzoli, "Sampling-based algorithms for optimal motion planning", 2011)
//! in joint space, with what makes it practical in 5-6 dimensions:
//! - k-nearest rewiring, k = rewire_factor * e (1 + 1/d) ln n (RRT*-k of the same paper);
//! - goal biasing, and a direct connection to the goal from every new node within range;
//! - informed sampling once a solution exists (Gammell, Srinivasa and Barfoot, "Informed RRT*",
//!   2014): samples come from the prolate hyperspheroid of states that could still improve
//!   the path;
//! - lazy parent selection: neighbours are tried in order of the cost through them, and only
//!   until one connects;
//! - a k-d tree ([`crate::motion::planning::nn::KdTree`]) for nearest neighbours;
//! - re-rooting at a committed state for anytime execution (Karaman, Walter, Perez, Frazzoli
//!   and Teller, "Anytime motion planning using the RRT*", 2011).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::motion::planning::nn::KdTree;
use crate::motion::planning::space::{Space, Validity, distance};

/// Settings of [`RrtStar`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct RrtStarSettings {
    /// Longest edge added in one step (rad).
    pub range: f64,
    /// Probability of sampling the goal while no solution exists.
    pub goal_bias: f64,
    /// Multiplier of the k-nearest rewiring constant (1 is the paper's lower bound; 4 measured
    /// best on the TX-40 benchmark: median cost at 1 s 1.95 rad against 2.13 with 1.1).
    pub rewire_factor: f64,
    /// Sample from the informed set once a solution exists.
    pub informed: bool,
    /// Find the first solution with RRT-Connect and insert its path into the tree as a branch,
    /// which RRT* then improves (see [`RrtStar::insert_path`]).
    pub connect_first: bool,
}

impl Default for RrtStarSettings {
    fn default() -> Self {
        Self {
            range: 1.0,
            goal_bias: 0.05,
            rewire_factor: 4.0,
            informed: true,
            connect_first: true,
        }
    }
}

const NONE: u32 = u32::MAX;

/// An RRT* search tree rooted at a start state, growing towards one goal state.
pub struct RrtStar<'a, V: Validity + ?Sized> {
    space: &'a Space,
    validity: &'a V,
    tree: DetachedTree,
    // Scratch.
    near: Vec<(usize, f64)>,
    order: Vec<(f64, usize)>,
    checked: Vec<(usize, bool)>,
}

/// An [`RrtStar`] tree without the space and validity checker it grows in: what a planner
/// that runs a little every control cycle keeps between cycles, beside the problem it owns
/// ([`RrtStar::detach`], [`RrtStar::attach`]).
pub struct DetachedTree {
    settings: RrtStarSettings,
    dim: usize,
    kd: KdTree,
    parent: Vec<u32>,
    cost: Vec<f64>,
    children: Vec<Vec<u32>>,
    goal: Vec<f64>,
    goal_node: Option<u32>,
    rng: ChaCha8Rng,
    iterations: u64,
}

impl<'a, V: Validity + ?Sized> RrtStar<'a, V> {
    /// The tree alone, to be grown again later by [`RrtStar::attach`] in the same space with the
    /// same checker.
    pub fn detach(self) -> DetachedTree {
        self.tree
    }

    /// A detached tree grown on in `space` with `validity`, which must be the ones it was
    /// grown in: the tree is continued exactly as if it had never been detached. `None` if the
    /// space's dimension is not the tree's.
    pub fn attach(space: &'a Space, validity: &'a V, tree: DetachedTree) -> Option<Self> {
        (space.dim() == tree.dim).then(|| Self {
            space,
            validity,
            tree,
            near: Vec::new(),
            order: Vec::new(),
            checked: Vec::new(),
        })
    }

    /// A tree holding only `start`. The caller has checked that start and goal are valid.
    pub fn new(
        space: &'a Space,
        validity: &'a V,
        start: &[f64],
        goal: &[f64],
        settings: RrtStarSettings,
        seed: u64,
    ) -> Self {
        let dim = space.dim();
        let mut kd = KdTree::new(dim);
        kd.insert(start);
        let mut t = Self {
            space,
            validity,
            tree: DetachedTree {
                settings,
                dim,
                kd,
                parent: vec![NONE],
                cost: vec![0.0],
                children: vec![Vec::new()],
                goal: goal.to_vec(),
                goal_node: None,
                rng: ChaCha8Rng::seed_from_u64(seed),
                iterations: 0,
            },
            near: Vec::new(),
            order: Vec::new(),
            checked: Vec::new(),
        };
        if distance(start, goal) < 1e-12 {
            t.tree.goal_node = Some(0);
        } else if space.motion_valid(validity, start, goal) {
            t.add(goal, 0);
            t.tree.goal_node = Some(1);
        }
        t
    }

    /// Number of nodes in the tree.
    pub fn len(&self) -> usize {
        self.tree.kd.len()
    }

    /// Whether the tree holds only its root (never empty).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Iterations run so far.
    pub fn iterations(&self) -> u64 {
        self.tree.iterations
    }

    /// The root state.
    pub fn root(&self) -> &[f64] {
        self.tree.kd.point(0)
    }

    /// The goal state.
    pub fn goal(&self) -> &[f64] {
        &self.tree.goal
    }

    /// Distance from the goal of the tree's closest node (0 once the goal is reached).
    pub fn distance_to_goal(&self) -> f64 {
        if self.tree.goal_node.is_some() {
            return 0.0;
        }
        self.tree
            .kd
            .nearest(&self.tree.goal)
            .map_or(f64::INFINITY, |(_, d2)| d2.sqrt())
    }

    /// Cost of the best path to the goal, if one exists.
    pub fn best_cost(&self) -> Option<f64> {
        self.tree.goal_node.map(|g| self.tree.cost[g as usize])
    }

    /// The best path, root first, goal last.
    pub fn best_path(&self) -> Option<Vec<Vec<f64>>> {
        let mut n = self.tree.goal_node?;
        let mut path = Vec::new();
        while n != NONE {
            path.push(self.tree.kd.point(n as usize).to_vec());
            n = self.tree.parent[n as usize];
        }
        path.reverse();
        Some(path)
    }

    fn add(&mut self, q: &[f64], parent: usize) -> usize {
        let id = self.tree.kd.insert(q);
        let c = self.tree.cost[parent] + distance(self.tree.kd.point(parent), q);
        self.tree.parent.push(parent as u32);
        self.tree.cost.push(c);
        self.tree.children.push(Vec::new());
        self.tree.children[parent].push(id as u32);
        id
    }

    fn uniform(&mut self, out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self
                .tree
                .rng
                .random_range(self.space.lower[k]..=self.space.upper[k]);
        }
    }

    /// A sample from the prolate hyperspheroid with foci root and goal and transverse
    /// diameter `c_best`; `false` if none inside the bounds was found in a few tries.
    fn informed(&mut self, c_best: f64, out: &mut [f64]) -> bool {
        let d = self.tree.dim;
        let root = self.tree.kd.point(0).to_vec();
        let c_min = distance(&root, &self.tree.goal);
        if c_best <= c_min || c_min < 1e-12 {
            return false;
        }
        // Unit vector from root to goal; a Householder reflection maps e1 onto it.
        let a: Vec<f64> = root
            .iter()
            .zip(&self.tree.goal)
            .map(|(r, g)| (g - r) / c_min)
            .collect();
        let mut v = a.clone();
        v[0] -= 1.0;
        let vv: f64 = v.iter().map(|x| x * x).sum();
        let r1 = c_best / 2.0;
        let rn = (c_best * c_best - c_min * c_min).sqrt() / 2.0;
        for _ in 0..64 {
            // Uniform in the unit ball: a Gaussian direction (Box-Muller), radius u^(1/d).
            let mut x = vec![0.0; d];
            let mut k = 0;
            while k < d {
                let u1: f64 = self.tree.rng.random_range(f64::MIN_POSITIVE..1.0);
                let u2: f64 = self.tree.rng.random::<f64>();
                let r = (-2.0 * u1.ln()).sqrt();
                let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
                x[k] = r * c;
                if k + 1 < d {
                    x[k + 1] = r * s;
                }
                k += 2;
            }
            let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let radius = self.tree.rng.random::<f64>().powf(1.0 / d as f64);
            for (i, xi) in x.iter_mut().enumerate() {
                *xi *= radius / norm * if i == 0 { r1 } else { rn };
            }
            // Reflect: y = x - 2 v (v.x) / (v.v)
            if vv > 1e-24 {
                let dot: f64 = v.iter().zip(&x).map(|(a, b)| a * b).sum();
                for (xi, vi) in x.iter_mut().zip(&v) {
                    *xi -= 2.0 * vi * dot / vv;
                }
            }
            for i in 0..d {
                out[i] = (root[i] + self.tree.goal[i]) / 2.0 + x[i];
            }
            if self.space.contains(out) {
                return true;
            }
        }
        false
    }

    /// Whether the motion between nodes/states was checked already in this iteration.
    fn motion_ok(&mut self, node: usize, q: &[f64]) -> bool {
        if let Some(&(_, ok)) = self.checked.iter().find(|(n, _)| *n == node) {
            return ok;
        }
        let ok = self
            .space
            .motion_valid(self.validity, self.tree.kd.point(node), q);
        self.checked.push((node, ok));
        ok
    }

    /// Adds `delta` to the cost of `node`'s descendants.
    fn shift_subtree(&mut self, node: usize, delta: f64) {
        let mut stack = self.tree.children[node].clone();
        while let Some(c) = stack.pop() {
            self.tree.cost[c as usize] += delta;
            stack.extend_from_slice(&self.tree.children[c as usize]);
        }
    }

    /// One iteration: sample, steer, choose the cheapest valid parent, rewire.
    pub fn step(&mut self) {
        self.tree.iterations += 1;
        let d = self.tree.dim;
        let mut sample = vec![0.0; d];
        match self.best_cost() {
            Some(c) if self.tree.settings.informed => {
                if !self.informed(c, &mut sample) {
                    self.uniform(&mut sample);
                }
            }
            None if self.tree.rng.random::<f64>() < self.tree.settings.goal_bias => {
                sample.copy_from_slice(&self.tree.goal);
            }
            _ => self.uniform(&mut sample),
        }
        let Some((nearest, d2)) = self.tree.kd.nearest(&sample) else {
            return;
        };
        let dn = d2.sqrt();
        if dn < 1e-12 {
            return;
        }
        let new: Vec<f64> = if dn > self.tree.settings.range {
            let t = self.tree.settings.range / dn;
            self.tree
                .kd
                .point(nearest)
                .iter()
                .zip(&sample)
                .map(|(a, b)| a + (b - a) * t)
                .collect()
        } else {
            sample
        };
        self.checked.clear();
        if !self.motion_ok(nearest, &new) {
            return;
        }
        // Neighbours: k = rewire_factor * e (1 + 1/d) ln n.
        let n = self.len() as f64;
        let k_rrt = self.tree.settings.rewire_factor * std::f64::consts::E * (1.0 + 1.0 / d as f64);
        let k = ((k_rrt * (n + 1.0).ln()).ceil() as usize).max(1);
        let mut near = std::mem::take(&mut self.near);
        self.tree.kd.k_nearest(&new, k, &mut near);
        // Choose the parent: cheapest cost-to-come through a neighbour that connects.
        let mut order = std::mem::take(&mut self.order);
        order.clear();
        order.extend(
            near.iter()
                .map(|&(i, d2)| (self.tree.cost[i] + d2.sqrt(), i)),
        );
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut parent = nearest;
        for &(c, i) in &order {
            if c >= self.tree.cost[nearest] + dn {
                break;
            }
            if self.motion_ok(i, &new) {
                parent = i;
                break;
            }
        }
        let id = self.add(&new, parent);
        // Rewire the neighbours through the new node.
        for &(i, d2) in &near {
            if i == parent {
                continue;
            }
            let c = self.tree.cost[id] + d2.sqrt();
            if c < self.tree.cost[i] - 1e-12 && self.motion_ok(i, &new) {
                let old = self.tree.parent[i] as usize;
                if let Some(pos) = self.tree.children[old]
                    .iter()
                    .position(|&x| x as usize == i)
                {
                    self.tree.children[old].swap_remove(pos);
                }
                self.tree.parent[i] = id as u32;
                self.tree.children[id].push(i as u32);
                let delta = c - self.tree.cost[i];
                self.tree.cost[i] = c;
                self.shift_subtree(i, delta);
            }
        }
        self.near = near;
        self.order = order;
        // Connect to the goal directly when it is within range.
        if self.tree.goal_node.is_none() {
            let new_pt = self.tree.kd.point(id).to_vec();
            let dg = distance(&new_pt, &self.tree.goal);
            if dg < 1e-12 {
                self.tree.goal_node = Some(id as u32);
            } else if dg <= self.tree.settings.range
                && self
                    .space
                    .motion_valid(self.validity, &new_pt, &self.tree.goal.clone())
            {
                let goal = self.tree.goal.clone();
                let g = self.add(&goal, id);
                self.tree.goal_node = Some(g as u32);
            }
        }
    }

    /// Runs until a first solution exists or `stop(iterations)` says so: with
    /// `connect_first`, by an RRT-Connect search whose path is inserted into the tree; otherwise
    /// by RRT* iterations. Returns whether a solution exists.
    pub fn solve_first(&mut self, seed: u64, mut stop: impl FnMut(u64) -> bool) -> bool {
        if self.tree.goal_node.is_some() {
            return true;
        }
        if self.tree.settings.connect_first {
            let root = self.root().to_vec();
            let mut c = crate::motion::planning::rrt_connect::RrtConnect::new(
                self.space,
                self.validity,
                &root,
                &self.tree.goal,
                self.tree.settings.range,
                seed,
            );
            while c.solution().is_none() && !stop(c.iterations()) {
                c.step();
            }
            if let Some(p) = c.solution() {
                let p = p.clone();
                self.insert_path(&p);
            }
        } else {
            while self.tree.goal_node.is_none() && !stop(self.tree.iterations) {
                self.step();
            }
        }
        self.tree.goal_node.is_some()
    }

    /// Inserts a valid path from the root to the goal (found by another planner) as a branch
    /// of the tree, each state a node whose parent is the one before. Ignored if the tree
    /// already reaches the goal or the path does not start at the root.
    pub fn insert_path(&mut self, path: &[Vec<f64>]) {
        if self.tree.goal_node.is_some()
            || path.len() < 2
            || distance(&path[0], self.root()) > 1e-12
        {
            return;
        }
        let mut prev = 0;
        for q in &path[1..] {
            prev = self.add(q, prev);
        }
        self.tree.goal_node = Some(prev as u32);
    }

    /// The first state after the root on the best path, if a path exists with at least one
    /// edge.
    pub fn next_on_best_path(&self) -> Option<Vec<f64>> {
        let p = self.best_path()?;
        p.get(1).cloned()
    }

    /// Makes the node at `state` (which must be on the best path) the new root, keeping only its
    /// subtree (Karaman et al. 2011): the states the arm has committed to are behind it.
    /// Returns `false` if no node sits at `state`.
    pub fn reroot(&mut self, state: &[f64]) -> bool {
        let Some((node, d2)) = self.tree.kd.nearest(state) else {
            return false;
        };
        if d2 > 1e-18 {
            return false;
        }
        let keep = {
            let mut out = vec![node as u32];
            let mut i = 0;
            while i < out.len() {
                out.extend_from_slice(&self.tree.children[out[i] as usize]);
                i += 1;
            }
            out
        };
        let mut map = vec![NONE; self.len()];
        for (new, &old) in keep.iter().enumerate() {
            map[old as usize] = new as u32;
        }
        let base = self.tree.cost[node];
        let mut kd = KdTree::new(self.tree.dim);
        let mut parent = Vec::with_capacity(keep.len());
        let mut cost = Vec::with_capacity(keep.len());
        let mut children = Vec::with_capacity(keep.len());
        for &old in &keep {
            let o = old as usize;
            kd.insert(self.tree.kd.point(o));
            parent.push(if o == node {
                NONE
            } else {
                map[self.tree.parent[o] as usize]
            });
            cost.push(self.tree.cost[o] - base);
            children.push(
                self.tree.children[o]
                    .iter()
                    .map(|&c| map[c as usize])
                    .collect(),
            );
        }
        self.tree.goal_node = self
            .tree
            .goal_node
            .and_then(|g| (map[g as usize] != NONE).then_some(map[g as usize]));
        self.tree.kd = kd;
        self.tree.parent = parent;
        self.tree.cost = cost;
        self.tree.children = children;
        true
    }

    /// Checks the tree's bookkeeping: every cost is its parent's cost plus the edge length, and
    /// the parent and children lists agree (a test and debugging aid).
    pub fn check_invariants(&self) -> Result<(), String> {
        for i in 1..self.len() {
            let p = self.tree.parent[i];
            if p == NONE {
                return Err(format!("node {i} has no parent"));
            }
            let want = self.tree.cost[p as usize]
                + distance(self.tree.kd.point(p as usize), self.tree.kd.point(i));
            if (self.tree.cost[i] - want).abs() > 1e-9 {
                return Err(format!(
                    "node {i}: cost {} but parent gives {want}",
                    self.tree.cost[i]
                ));
            }
            if !self.tree.children[p as usize].contains(&(i as u32)) {
                return Err(format!("node {i} missing from its parent's children"));
            }
        }
        Ok(())
    }
}
