//! Task inference over evaluation scenes. iOA section 3.2: "the robot inferred which task would
//! be best fit in the given situation, mainly by identifying objects". Each task's scene has
//! its objects drawn anywhere on the table, at least [`MIN_GAP_M`] apart, and one or two
//! distractors added (objects of other classes, [`distractors`]). The head camera glances at it
//! from before the table, looking left, ahead and right, high and low ([`HEAD_POSES`]), and the
//! procedural memory recalls a task from the classes seen. The verdicts are tallied in a
//! [`Confusion`] matrix (`robotd memory evaluate`).
//!
//! Perception, the CNN and recall are the run's; what differs from a run is the stance (the
//! glance's, not one the robot walked to) and the looking (six head poses, not the gaze's
//! look around).

use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::config::Config;
use crate::memory::ProceduralMemory;
use crate::memory::procedural::memory_object;
use crate::paths::DataRoot;
use crate::perception::cnn::Classifier;
use crate::perception::synthetic::{CLASSES, class_object};
use crate::run::glance::{GlanceError, glance_at};
use crate::task::{Placement, Scene, TaskSpec};

/// How far apart the evaluation scenes' objects stand, footprint to footprint (m): issue #42's
/// "at least 8 cm apart".
pub const MIN_GAP_M: f64 = 0.08;

/// How far inside the table's edges the objects' centres stay (m).
pub const EDGE_MARGIN_M: f64 = 0.05;

/// The head poses of the glance, (pitch down, yaw left) (rad): left, ahead and right, each at
/// two pitches. The head camera sees 62 degrees across and 49 up and down, so that one pose
/// misses the table's sides, and cuts the near objects or the far ones.
pub const HEAD_POSES: [(f64, f64); 6] = [
    (0.65, 0.55),
    (0.65, 0.0),
    (0.65, -0.55),
    (0.95, 0.55),
    (0.95, 0.0),
    (0.95, -0.55),
];

/// How many times an evaluation scene's placement is drawn before it is refused.
const PLACEMENT_TRIES: usize = 50;

/// The label of a scene in which no task was recalled.
pub const NONE: &str = "(none)";

/// One evaluation scene and what was inferred from it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SceneVerdict {
    /// The task whose scene it is.
    pub task: String,
    /// The seed of its placement and distractors.
    pub seed: u64,
    /// The distractors' classes.
    pub distractors: Vec<String>,
    /// Where the scene's objects stood: class and (x, y) (m, world), the simulation's truth,
    /// for reading a wrong verdict.
    pub objects: Vec<(String, [f64; 2])>,
    /// The classes the head camera perceived, sorted.
    pub perceived: Vec<String>,
    /// The task recalled, if any.
    pub inferred: Option<String>,
    /// Its F3 choice value T.
    pub choice: Option<f64>,
    /// The runner-up task and its F3 match value.
    pub runner_up: Option<(String, f64)>,
}

impl SceneVerdict {
    /// Whether the task recalled is the scene's.
    pub fn right(&self) -> bool {
        self.inferred.as_deref() == Some(self.task.as_str())
    }
}

/// A confusion matrix: how often each task's scenes were inferred as each task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Confusion {
    /// The tasks, in the order of the rows; the columns are these and then [`NONE`].
    pub tasks: Vec<String>,
    /// `counts[i][j]`: scenes of task i inferred as task j (j = tasks.len(): none recalled).
    pub counts: Vec<Vec<usize>>,
    /// Scenes of task i inferred as a task that is not in `tasks` (a task memory holds that
    /// was not evaluated).
    pub other: Vec<usize>,
}

impl Confusion {
    /// An empty matrix over `tasks`.
    pub fn new(tasks: Vec<String>) -> Self {
        let n = tasks.len();
        Confusion {
            tasks,
            counts: vec![vec![0; n + 1]; n],
            other: vec![0; n],
        }
    }

    /// Counts one scene of `truth` inferred as `inferred`; a `truth` not among the tasks is
    /// not counted.
    pub fn add(&mut self, truth: &str, inferred: Option<&str>) {
        let Some(i) = self.tasks.iter().position(|t| t == truth) else {
            return;
        };
        match inferred {
            None => self.counts[i][self.tasks.len()] += 1,
            Some(name) => match self.tasks.iter().position(|t| t == name) {
                Some(j) => self.counts[i][j] += 1,
                None => self.other[i] += 1,
            },
        }
    }

    /// The tasks (row indices) whose scenes are inferred right less often than `min_right`
    /// (a share in [0, 1]): those short of the bar.
    pub fn short_of(&self, min_right: f64) -> Vec<usize> {
        (0..self.tasks.len())
            .filter(|&i| {
                let (right, all) = self.right(i);
                (right as f64) < min_right * all as f64
            })
            .collect()
    }

    /// Task `i`'s scenes inferred right, and all its scenes.
    pub fn right(&self, i: usize) -> (usize, usize) {
        (
            self.counts[i][i],
            self.counts[i].iter().sum::<usize>() + self.other[i],
        )
    }
}

/// The distractor classes for a scene of `task`: the classes of [`CLASSES`] not in the scene,
/// each of which, added, completes no moving-aimed pair of another task in `memory` (with a
/// bread and a dish on the table, a toy would make the scene toy-on-dish's as much as
/// bread-on-dish's). `scene` holds the classes on the table.
pub fn distractors(memory: &ProceduralMemory, task: &str, scene: &[String]) -> Vec<&'static str> {
    let others: Vec<(&str, &str)> = memory
        .tasks()
        .iter()
        .filter(|t| !t.names.iter().any(|n| n == task))
        .flat_map(|t| t.sequence.iter().map(|&j| memory.procedure(j)))
        .map(|p| (p.moving, p.aimed))
        .collect();
    CLASSES
        .iter()
        .map(|c| c.0)
        .filter(|c| !scene.iter().any(|s| s == c))
        .filter(|c| {
            let present: Vec<&str> = scene
                .iter()
                .map(|s| memory_object(s))
                .chain([memory_object(c)])
                .collect();
            !others
                .iter()
                .any(|(m, a)| present.contains(m) && present.contains(a))
        })
        .collect()
}

/// `task`'s scene for evaluation `seed`: its objects and one or two distractors (drawn from the
/// seed among [`distractors`]), placed by the seed anywhere on the table at least [`MIN_GAP_M`]
/// apart and [`EDGE_MARGIN_M`] inside its edges. Also returns the distractors' classes.
pub fn evaluation_scene(
    memory: &ProceduralMemory,
    task: &TaskSpec,
    seed: u64,
) -> Result<(Scene, Vec<String>), String> {
    let table = task.scene.table.clone().ok_or_else(|| {
        format!(
            "task '{}' has no table; its scene cannot be evaluated",
            task.name
        )
    })?;
    let (c, h) = (table.center, table.half_extents);
    let m = EDGE_MARGIN_M;
    let placement = Placement {
        area: [
            [c[0] - h[0] + m, c[1] - h[1] + m],
            [c[0] + h[0] - m, c[1] + h[1] - m],
        ],
        min_gap_m: MIN_GAP_M,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x0d15_7ac7_0000_0000);
    let mut last = String::new();
    // The distractors and the placement drawn again from the same stream when an object finds
    // no room, up to PLACEMENT_TRIES times.
    for _ in 0..PLACEMENT_TRIES {
        let mut scene = task.scene.clone();
        let n = rng.random_range(1..=2usize);
        let mut added = Vec::new();
        for k in 0..n {
            let classes: Vec<String> = scene.objects.iter().map(|o| o.class.clone()).collect();
            let allowed = distractors(memory, &task.name, &classes);
            if allowed.is_empty() {
                break;
            }
            let class = allowed[rng.random_range(0..allowed.len())];
            let scale = rng.random_range(0.9..1.1);
            let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let at = (table.center[0], table.center[1]);
            let o = class_object(class, &format!("distractor{k}"), scale, yaw, at, &table)
                .ok_or_else(|| format!("no shape for the distractor class '{class}'"))?;
            scene.objects.push(o);
            added.push(class.to_string());
        }
        // The widest first, so that the narrow ones fill the gaps between them.
        let mut order: Vec<usize> = (0..scene.objects.len()).collect();
        let radius = |i: usize| scene.objects[i].footprint_radius();
        order.sort_by(|&a, &b| radius(b).total_cmp(&radius(a)));
        let names: Vec<&str> = order
            .iter()
            .map(|&i| scene.objects[i].name.as_str())
            .collect();
        let radii: Vec<f64> = order.iter().map(|&i| radius(i)).collect();
        match placement.draw(&names, &radii, Some(&table), &mut rng) {
            Ok(spots) => {
                // Each object stands where it was drawn: the placement is resolved here.
                for (&i, p) in order.iter().zip(spots) {
                    let o = &mut scene.objects[i];
                    o.position[0] = p[0];
                    o.position[1] = p[1];
                    o.jitter = 0.0;
                }
                scene.placement = None;
                return Ok((scene, added));
            }
            Err(e) => last = e,
        }
    }
    Err(format!(
        "task '{}', evaluation seed {seed}: {last} ({PLACEMENT_TRIES} tries)",
        task.name
    ))
}

/// What an evaluation measured: every scene's verdict and the confusion matrix.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// The scenes, task by task, seed by seed.
    pub scenes: Vec<SceneVerdict>,
    /// Their confusion matrix.
    pub confusion: Confusion,
}

/// Glances at `seeds` evaluation scenes of each of `tasks` and recalls a task from each;
/// `progress` is told of each scene as it is done.
pub fn evaluate(
    config: &Config,
    data: &DataRoot,
    memory: &ProceduralMemory,
    tasks: &[TaskSpec],
    seeds: std::ops::RangeInclusive<u64>,
    classifier: &mut Classifier,
    mut progress: impl FnMut(&SceneVerdict),
) -> Result<Evaluation, GlanceError> {
    let mut confusion = Confusion::new(tasks.iter().map(|t| t.name.clone()).collect());
    let mut scenes = Vec::new();
    for task in tasks {
        let robot = task
            .robots
            .first()
            .ok_or_else(|| GlanceError::Input(format!("task '{}' names no robot", task.name)))?;
        for seed in seeds.clone() {
            let (scene, distractors) =
                evaluation_scene(memory, task, seed).map_err(GlanceError::Input)?;
            let seen = glance_at(config, data, robot, &scene, seed, &HEAD_POSES, classifier)?;
            let mut perceived: Vec<String> = seen.into_iter().map(|(c, _)| c).collect();
            perceived.sort_unstable();
            perceived.dedup();
            let classes: Vec<&str> = perceived.iter().map(String::as_str).collect();
            let r = memory.recall(&classes);
            let verdict = SceneVerdict {
                task: task.name.clone(),
                seed,
                distractors,
                objects: scene
                    .objects
                    .iter()
                    .map(|o| (o.class.clone(), [o.position[0], o.position[1]]))
                    .collect(),
                perceived,
                inferred: r.as_ref().map(|r| r.task.clone()),
                choice: r.as_ref().map(|r| r.choice),
                runner_up: r
                    .as_ref()
                    .and_then(|r| r.runner_up.as_ref())
                    .map(|u| (u.task.clone(), u.matched)),
            };
            confusion.add(&verdict.task, verdict.inferred.as_deref());
            progress(&verdict);
            scenes.push(verdict);
        }
    }
    Ok(Evaluation { scenes, confusion })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_confusion_matrix_counts_each_scene_in_its_row_and_column() {
        let mut c = Confusion::new(vec!["pour".into(), "toast".into()]);
        c.add("pour", Some("pour"));
        c.add("pour", Some("toast"));
        c.add("toast", None);
        c.add("toast", Some("toy-in-box"));
        c.add("wave", Some("pour"));
        assert_eq!(c.counts, vec![vec![1, 1, 0], vec![0, 0, 1]]);
        assert_eq!(c.other, vec![0, 1]);
        assert_eq!(c.right(0), (1, 2));
        assert_eq!(c.right(1), (0, 2));
        assert_eq!(c.short_of(0.5), vec![1]);
        assert_eq!(c.short_of(0.95), vec![0, 1]);
        assert!(c.short_of(0.0).is_empty());
    }
}
