//! Procedural memory (iOA section 2.2, Figs. 2, 3 and 7): a fusion ART from the five-channel
//! input field F1 to procedure nodes F2, and an ART from the activation set of F2 to task nodes
//! F3. Learning a demonstration commits or refines the F2 procedures its situations resonate
//! with, in order; the set of them is the F3 input, and the task node keeps their order. Recall
//! goes the other way: the procedures the perceived objects support form the cue for F3, and the
//! chosen task yields its ordered procedures.

use serde::{Deserialize, Serialize};

use super::art::{ArtError, ChannelParams, FusionArt, Norm};

/// F1^1: moving objects.
pub const MOVING: [&str; 4] = ["bread", "toy", "bottle", "watering pot"];
/// F1^2: aimed objects.
pub const AIMED: [&str; 5] = ["toaster", "dish", "box", "bowl", "flowerpot"];
/// F1^5: actions.
pub const ACTIONS: [&str; 6] = ["grasp", "move", "tilt", "put down", "push down", "pour"];
/// Relative positions are normalised by 10 m (F1^3) ...
pub const POSITION_SCALE_M: f64 = 10.0;

/// The memory's object category for a perceived class: a coloured bottle is a bottle. F1's
/// object channels hold categories, as the paper's do; which instance a task handles (the red
/// bottle, not the yellow one) is kept by its task node ([`TaskNode::instances`]).
pub fn memory_object(class: &str) -> &str {
    if class.ends_with("bottle") {
        "bottle"
    } else {
        class
    }
}

/// One perceived situation of a demonstration: the F1 input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Situation {
    /// The moving object: one of [`MOVING`], or an instance of one ("red bottle").
    pub moving: String,
    /// The aimed object (one of [`AIMED`]).
    pub aimed: String,
    /// Position of the moving object relative to the aimed one, x y z (m).
    pub relative: [f64; 3],
    /// Inclination of the moving object, roll pitch yaw (rad).
    pub inclination: [f64; 3],
    /// The action performed (one of [`ACTIONS`]).
    pub action: String,
}

fn one_hot(names: &[&str], name: &str, what: &str) -> Result<Vec<f64>, String> {
    let i = names
        .iter()
        .position(|n| *n == name)
        .ok_or_else(|| format!("unknown {what} '{name}'; known: {}", names.join(", ")))?;
    let mut v = vec![0.0; names.len()];
    v[i] = 1.0;
    Ok(v)
}

impl Situation {
    /// The five F1 channels. Positions are mapped to [0, 1] as 0.5 + d / (2 * 10 m) and angles
    /// as 0.5 + a / (2 pi): the paper normalises by 10 m and by pi, which gives [-1, 1]; the
    /// shift by a half puts that into fuzzy ART's [0, 1].
    pub fn encode(&self) -> Result<Vec<Vec<f64>>, String> {
        let unit = |v: f64| (0.5 + v).clamp(0.0, 1.0);
        for v in self.relative.iter().chain(&self.inclination) {
            if !v.is_finite() {
                return Err("relative position and inclination must be finite".into());
            }
        }
        Ok(vec![
            one_hot(&MOVING, memory_object(&self.moving), "moving object")?,
            one_hot(&AIMED, memory_object(&self.aimed), "aimed object")?,
            self.relative
                .iter()
                .map(|d| unit(d / (2.0 * POSITION_SCALE_M)))
                .collect(),
            self.inclination
                .iter()
                .map(|a| unit(a / (2.0 * std::f64::consts::PI)))
                .collect(),
            one_hot(&ACTIONS, &self.action, "action")?,
        ])
    }
}

/// `[memory.procedural]`: the two ARTs' parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProceduralConfig {
    /// Norm of the F1 -> F2 ART.
    pub norm: Norm,
    /// Complement coding of every F1 channel.
    pub complement: bool,
    /// alpha, gamma, rho, beta per F1 channel (moving, aimed, relative, inclination, action).
    pub alpha: [f64; 5],
    pub gamma: [f64; 5],
    pub rho: [f64; 5],
    pub beta: [f64; 5],
    /// The F2 -> F3 ART: alpha, rho, beta of its one channel, and its norm.
    pub task_norm: Norm,
    pub task_alpha: f64,
    pub task_rho: f64,
    pub task_beta: f64,
    /// The most procedures F2 may hold (the length of the F3 input).
    pub max_procedures: usize,
}

/// A task node of F3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskNode {
    /// Names of the demonstrations learned into it.
    pub names: Vec<String>,
    /// Its procedures (F2 nodes), in the order last demonstrated.
    pub sequence: Vec<usize>,
    /// The object instances its demonstrations named more precisely than F1's categories
    /// ("red bottle" for the category "bottle"): an open choice of robotd's, since F1 cannot
    /// tell two bottles apart and Fig. 7's task pours the red one. Recall binds each category
    /// to the perceived object of the remembered instance ([`bind_object`]).
    #[serde(default)]
    pub instances: Vec<String>,
}

/// The perceived object a recalled task's `category` refers to: the perceived class among the
/// task's remembered `instances` of that category, or, when the task remembers none, the one
/// perceived class of that category. The error says why none fits (the instance is not seen,
/// or several objects of the category are and the task does not say which).
pub fn bind_object(
    category: &str,
    instances: &[String],
    perceived: &[&str],
) -> Result<String, String> {
    let wanted: Vec<&str> = instances
        .iter()
        .map(String::as_str)
        .filter(|i| memory_object(i) == category)
        .collect();
    let of_category: Vec<&str> = perceived
        .iter()
        .copied()
        .filter(|c| memory_object(c) == category)
        .collect();
    if let Some(w) = wanted.first() {
        return of_category
            .iter()
            .find(|c| *c == w)
            .map(|c| c.to_string())
            .ok_or_else(|| {
                format!(
                    "the task handles the {w}, and no {w} is seen (seen: {})",
                    if perceived.is_empty() {
                        "nothing".to_string()
                    } else {
                        perceived.join(", ")
                    }
                )
            });
    }
    match of_category.as_slice() {
        [one] => Ok(one.to_string()),
        [] => Err(format!("no {category} is seen")),
        many => Err(format!(
            "{} objects of the category {category} are seen ({}) and the task does not say which",
            many.len(),
            many.join(", ")
        )),
    }
}

/// A procedure decoded from its F2 weights.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProcedureView {
    /// F2 node.
    pub node: usize,
    /// Strongest moving object.
    pub moving: &'static str,
    /// Strongest aimed object.
    pub aimed: &'static str,
    /// Strongest action.
    pub action: &'static str,
    /// The range of the moving object's position relative to the aimed one that the
    /// procedure's situations spanned, [low, high] per axis x, y, z (m): F1^3's weights, a
    /// fuzzy ART box under complement coding (eq. (3) grows it to hold each input it learns).
    pub relative: [[f64; 2]; 3],
    /// The range of the moving object's inclination, [low, high] per roll, pitch, yaw (rad):
    /// F1^4's weights.
    pub inclination: [[f64; 2]; 3],
}

/// What learning a demonstration did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LearnReport {
    /// The F3 task node.
    pub task_node: usize,
    /// Whether that node is new.
    pub new_task: bool,
    /// The procedures, in order.
    pub sequence: Vec<usize>,
    /// F2 nodes committed by this demonstration.
    pub new_procedures: usize,
    /// Situations presented.
    pub situations: usize,
}

/// How well a task node of F3 fits a cue: its choice value T (eq. 1), by which F3 chooses, and
/// its match value M (eq. 2), the share of the cue it holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TaskFit {
    /// The F3 node.
    pub task_node: usize,
    /// The task's name.
    pub task: String,
    /// T_j of eq. (1).
    pub choice: f64,
    /// M of eq. (2).
    pub matched: f64,
}

/// A recalled task.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Recall {
    /// The F3 node.
    pub task_node: usize,
    /// The task's name (its first demonstration's).
    pub task: String,
    /// F3 choice value.
    pub choice: f64,
    /// F3 match value (eq. 2): the share of the cue the task node holds.
    pub matched: f64,
    /// The ordered procedures.
    pub procedures: Vec<ProcedureView>,
    /// The object instances the task remembers ([`TaskNode::instances`]).
    pub instances: Vec<String>,
    /// The perceived classes the task was recalled from: those whose categories are its
    /// procedures' moving and aimed objects.
    pub seen: Vec<String>,
    /// The task node that fits the cue next best, if F3 holds another.
    pub runner_up: Option<TaskFit>,
}

/// The task that comes closest to what is seen when none fits, and why it does not.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Closest {
    /// The task.
    pub task: String,
    /// Its objects' categories that are seen.
    pub seen: Vec<&'static str>,
    /// Those that are not.
    pub missing: Vec<&'static str>,
}

/// Why the procedural memory refused something.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProceduralError {
    /// A situation that cannot be encoded.
    #[error("situation {index}: {message}")]
    Situation { index: usize, message: String },
    /// An empty demonstration.
    #[error("the demonstration has no situations")]
    Empty,
    /// F2 is full.
    #[error("F2 holds {0} procedures, the configured maximum (memory.procedural.max_procedures)")]
    Full(usize),
    /// An ART error.
    #[error(transparent)]
    Art(#[from] ArtError),
    /// A loaded memory whose parts do not fit together.
    #[error("the memory does not hold together: {0}")]
    Inconsistent(String),
}

/// The most procedures (F2 nodes) a memory may be configured to hold: F3's input is this wide,
/// and every task node's weights with it.
pub const MAX_PROCEDURES: usize = 10_000;

/// The procedural memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProceduralMemory {
    f2: FusionArt,
    f3: FusionArt,
    tasks: Vec<TaskNode>,
    max_procedures: usize,
    /// Each F2 node decoded (moving, aimed, action indices); derived from the weights, kept
    /// in step with them so that recall does not decode every node each time.
    #[serde(skip)]
    views: Vec<[usize; 3]>,
}

fn argmax(v: &[f64]) -> usize {
    v.iter()
        .enumerate()
        .fold(
            (0, f64::MIN),
            |acc, (i, &x)| if x > acc.1 { (i, x) } else { acc },
        )
        .0
}

impl ProceduralMemory {
    /// Whether this memory was built with the settings `c` gives (its F2 and F3 networks' norms
    /// and channel parameters, and its capacity): a memory keeps the settings it learned with.
    pub fn built_with(&self, c: &ProceduralConfig) -> bool {
        Self::new(c).is_ok_and(|fresh| {
            fresh.f2.norm() == self.f2.norm()
                && fresh.f2.channels() == self.f2.channels()
                && fresh.f3.norm() == self.f3.norm()
                && fresh.f3.channels() == self.f3.channels()
                && fresh.max_procedures == self.max_procedures
        })
    }

    /// An empty memory.
    pub fn new(c: &ProceduralConfig) -> Result<Self, ArtError> {
        if !(1..=MAX_PROCEDURES).contains(&c.max_procedures) {
            return Err(ArtError::Parameter {
                channel: 0,
                what: "max_procedures (F3's width)",
                value: c.max_procedures as f64,
                allowed: "1 to 10000",
            });
        }
        let sizes = [MOVING.len(), AIMED.len(), 3, 3, ACTIONS.len()];
        let channels = (0..5)
            .map(|k| ChannelParams {
                size: sizes[k],
                complement: c.complement,
                alpha: c.alpha[k],
                gamma: c.gamma[k],
                rho: c.rho[k],
                beta: c.beta[k],
            })
            .collect();
        let f3 = FusionArt::new(
            vec![ChannelParams {
                size: c.max_procedures.max(1),
                complement: false,
                alpha: c.task_alpha,
                gamma: 1.0,
                rho: c.task_rho,
                beta: c.task_beta,
            }],
            c.task_norm,
        )?;
        Ok(Self {
            f2: FusionArt::new(channels, c.norm)?,
            f3,
            tasks: Vec::new(),
            max_procedures: c.max_procedures.max(1),
            views: Vec::new(),
        })
    }

    /// Checks a loaded memory and rebuilds caches.
    pub fn check(&mut self) -> Result<(), ProceduralError> {
        self.f2.check()?;
        self.f3.check()?;
        let bad = |m: String| Err(ProceduralError::Inconsistent(m));
        let widths: Vec<usize> = self.f2.channels().iter().map(|c| c.size).collect();
        if widths != [MOVING.len(), AIMED.len(), 3, 3, ACTIONS.len()] {
            return bad(format!(
                "F1's channels are {widths:?} wide, not the moving object, aimed object, \
                 relative position, inclination and action channels"
            ));
        }
        if !(1..=MAX_PROCEDURES).contains(&self.max_procedures) {
            return bad(format!(
                "max_procedures {} is not within 1 to {MAX_PROCEDURES}",
                self.max_procedures
            ));
        }
        if self.f3.channels().len() != 1 || self.f3.channels()[0].size != self.max_procedures {
            return bad(format!(
                "F3's input is not one channel of max_procedures ({}) procedures",
                self.max_procedures
            ));
        }
        if self.f2.len() > self.max_procedures {
            return bad(format!(
                "F2 holds {} procedures, more than its maximum {}",
                self.f2.len(),
                self.max_procedures
            ));
        }
        if self.tasks.len() != self.f3.len() {
            return bad(format!(
                "{} task nodes in F3 but {} tasks listed",
                self.f3.len(),
                self.tasks.len()
            ));
        }
        for (t, task) in self.tasks.iter().enumerate() {
            if let Some(&j) = task.sequence.iter().find(|&&j| j >= self.f2.len()) {
                return bad(format!(
                    "task {t} ({}) names procedure {j}, and F2 has {}",
                    task.names.join(", "),
                    self.f2.len()
                ));
            }
        }
        self.views = (0..self.f2.len()).map(|j| self.decode(j)).collect();
        Ok(())
    }

    fn decode(&self, j: usize) -> [usize; 3] {
        let w = self.f2.node(j);
        // The first half of a complement-coded channel is the (min-learned) input itself.
        [
            argmax(&w[0][..MOVING.len()]),
            argmax(&w[1][..AIMED.len()]),
            argmax(&w[4][..ACTIONS.len()]),
        ]
    }

    /// The F1 -> F2 ART.
    pub fn f2(&self) -> &FusionArt {
        &self.f2
    }

    /// The task nodes.
    pub fn tasks(&self) -> &[TaskNode] {
        &self.tasks
    }

    /// Decodes F2 node `j`.
    pub fn procedure(&self, j: usize) -> ProcedureView {
        let [m, a, act] = self.views[j];
        let w = self.f2.node(j);
        let complement = self.f2.channels().first().is_some_and(|c| c.complement);
        // A channel's box in F1's units, back in metres or radians: the low corner is the first
        // half of its weights, the high corner one less the second half (complement coding;
        // without it, only the low corner is learned).
        let range = |k: usize, scale: f64| -> [[f64; 2]; 3] {
            std::array::from_fn(|i| {
                let lo = w[k][i];
                let hi = if complement { 1.0 - w[k][3 + i] } else { lo };
                [(lo - 0.5) * scale, (hi - 0.5) * scale]
            })
        };
        ProcedureView {
            node: j,
            moving: MOVING[m],
            aimed: AIMED[a],
            action: ACTIONS[act],
            relative: range(2, 2.0 * POSITION_SCALE_M),
            inclination: range(3, 2.0 * std::f64::consts::PI),
        }
    }

    /// Learns one demonstration named `name`.
    pub fn learn(
        &mut self,
        name: &str,
        demo: &[Situation],
    ) -> Result<LearnReport, ProceduralError> {
        if demo.is_empty() {
            return Err(ProceduralError::Empty);
        }
        let inputs: Vec<Vec<Vec<f64>>> = demo
            .iter()
            .enumerate()
            .map(|(index, s)| {
                s.encode()
                    .map_err(|message| ProceduralError::Situation { index, message })
            })
            .collect::<Result<_, _>>()?;
        let before = self.f2.len();
        let mut sequence: Vec<usize> = Vec::new();
        for x in &inputs {
            if self.f2.len() >= self.max_procedures {
                // Learning may still refine an existing node, but not commit another.
                let probe = self.f2.recall(x, &[true; 5])?;
                if probe.is_none() {
                    return Err(ProceduralError::Full(self.max_procedures));
                }
            }
            let r = self.f2.learn(x)?;
            let view = self.decode(r.node);
            if r.committed {
                self.views.push(view);
            } else {
                self.views[r.node] = view;
            }
            if sequence.last() != Some(&r.node) {
                sequence.push(r.node);
            }
        }
        let mut y = vec![0.0; self.max_procedures];
        for &j in &sequence {
            y[j] = 1.0;
        }
        let mut instances: Vec<String> = Vec::new();
        for s in demo {
            for o in [&s.moving, &s.aimed] {
                if memory_object(o) != o && !instances.contains(o) {
                    instances.push(o.clone());
                }
            }
        }
        let r = self.f3.learn(&[y])?;
        if r.committed {
            self.tasks.push(TaskNode {
                names: vec![name.to_owned()],
                sequence: sequence.clone(),
                instances,
            });
        } else {
            let t = &mut self.tasks[r.node];
            if !t.names.iter().any(|n| n == name) {
                t.names.push(name.to_owned());
            }
            t.sequence = sequence.clone();
            t.instances = instances;
        }
        Ok(LearnReport {
            task_node: r.node,
            new_task: r.committed,
            sequence,
            new_procedures: self.f2.len() - before,
            situations: demo.len(),
        })
    }

    /// Recalls the most adequate task for the perceived object classes: the F2 procedures whose
    /// moving and aimed objects are both perceived form the F3 cue.
    pub fn recall(&self, perceived: &[&str]) -> Option<Recall> {
        let present: Vec<&str> = perceived.iter().map(|c| memory_object(c)).collect();
        let moving: Vec<bool> = MOVING.iter().map(|m| present.contains(m)).collect();
        let aimed: Vec<bool> = AIMED.iter().map(|a| present.contains(a)).collect();
        let mut y = vec![0.0; self.max_procedures];
        let mut any = false;
        for (j, [m, a, _]) in self.views.iter().enumerate() {
            if moving[*m] && aimed[*a] {
                y[j] = 1.0;
                any = true;
            }
        }
        if !any {
            return None;
        }
        let cue = [y];
        let (node, choice) = self.f3.recall_activity(&cue, &[true], false)?;
        if choice <= 0.0 {
            return None;
        }
        let fit = |j: usize| TaskFit {
            task_node: j,
            task: self.tasks[j].names[0].clone(),
            choice: self.f3.choice(&cue, j, &[1.0]),
            matched: self.f3.matches(&cue, j)[0],
        };
        // The runner-up: the best of the other task nodes by T, ties to the lower node.
        let runner_up = (0..self.tasks.len()).filter(|&j| j != node).map(fit).fold(
            None,
            |best: Option<TaskFit>, f| match best {
                Some(b) if b.choice >= f.choice => Some(b),
                _ => Some(f),
            },
        );
        let t = &self.tasks[node];
        let procedures: Vec<ProcedureView> =
            t.sequence.iter().map(|&j| self.procedure(j)).collect();
        // The classes of its objects' categories, but only the instance it remembers where it
        // remembers one (the red bottle, not the yellow).
        let mut seen: Vec<String> = perceived
            .iter()
            .filter(|c| {
                let k = memory_object(c);
                let named = t.instances.iter().any(|i| memory_object(i) == k);
                procedures.iter().any(|p| p.moving == k || p.aimed == k)
                    && (!named || t.instances.iter().any(|i| i == *c))
            })
            .map(|c| c.to_string())
            .collect();
        seen.sort();
        seen.dedup();
        Some(Recall {
            task_node: node,
            task: t.names[0].clone(),
            choice,
            matched: fit(node).matched,
            procedures,
            instances: t.instances.clone(),
            seen,
            runner_up,
        })
    }

    /// When no task fits `perceived` ([`Self::recall`] is `None`): the task most of whose
    /// objects are seen (ties to the lower node), with the objects seen and those missing;
    /// `None` when memory holds no task.
    pub fn closest(&self, perceived: &[&str]) -> Option<Closest> {
        let present: Vec<&str> = perceived.iter().map(|c| memory_object(c)).collect();
        self.tasks
            .iter()
            .map(|t| {
                let mut objects: Vec<&'static str> = Vec::new();
                for &j in &t.sequence {
                    let p = self.procedure(j);
                    for o in [p.moving, p.aimed] {
                        if !objects.contains(&o) {
                            objects.push(o);
                        }
                    }
                }
                let (seen, missing): (Vec<&'static str>, Vec<&'static str>) =
                    objects.into_iter().partition(|o| present.contains(o));
                Closest {
                    task: t.names[0].clone(),
                    seen,
                    missing,
                }
            })
            .fold(None, |best: Option<Closest>, c| match best {
                Some(b) if b.seen.len() >= c.seen.len() => Some(b),
                _ => Some(c),
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_task_binds_the_instance_it_remembers() {
        let red = vec!["red bottle".to_string()];
        let seen = ["bowl", "yellow bottle", "red bottle", "mustard"];
        assert_eq!(bind_object("bottle", &red, &seen).unwrap(), "red bottle");
        assert_eq!(bind_object("bowl", &red, &seen).unwrap(), "bowl");
        // The remembered instance is not on the table: the other bottle does not stand in.
        let e = bind_object("bottle", &red, &["bowl", "yellow bottle"]).unwrap_err();
        assert!(
            e.contains("no red bottle is seen") && e.contains("yellow bottle"),
            "{e}"
        );
        // A task that names no instance takes the one object of the category, and refuses to
        // guess between two.
        assert_eq!(
            bind_object("bottle", &[], &["yellow bottle", "bowl"]).unwrap(),
            "yellow bottle"
        );
        let e = bind_object("bottle", &[], &seen).unwrap_err();
        assert!(e.contains("does not say which"), "{e}");
        assert!(bind_object("toy", &[], &seen).is_err());
    }

    #[test]
    fn learning_remembers_the_instances_a_demonstration_names() {
        let mut m =
            ProceduralMemory::new(&crate::config::Config::builtin().memory.procedural).unwrap();
        let s = |moving: &str, action: &str| Situation {
            moving: moving.into(),
            aimed: "bowl".into(),
            relative: [0.0, -0.1, 0.1],
            inclination: [0.0; 3],
            action: action.into(),
        };
        m.learn("pour", &[s("red bottle", "grasp"), s("red bottle", "pour")])
            .unwrap();
        assert_eq!(m.tasks()[0].instances, ["red bottle"]);
        let r = m.recall(&["red bottle", "bowl"]).unwrap();
        assert_eq!(r.instances, ["red bottle"]);
        assert_eq!(r.procedures[0].moving, "bottle");
        assert_eq!(r.seen, ["bowl", "red bottle"]);
        assert!(r.runner_up.is_none());
        // F1^3 and F1^4's boxes decode back to the demonstrated ranges (beta = 0.6: a box
        // grows part of the way to each new input, never beyond it).
        let p = &r.procedures[0];
        assert!((p.relative[1][0] - -0.1).abs() < 1e-6, "{:?}", p.relative);
        assert!(p.relative[2][0] <= 0.1 + 1e-6 && p.relative[2][1] >= 0.1 - 1e-6);
        assert!(
            p.inclination
                .iter()
                .all(|[lo, hi]| lo.abs() < 1e-6 && hi.abs() < 1e-6)
        );
    }

    #[test]
    fn recall_names_the_runner_up_and_a_scene_that_fits_no_task_its_closest() {
        let mut m =
            ProceduralMemory::new(&crate::config::Config::builtin().memory.procedural).unwrap();
        let s = |moving: &str, aimed: &str, action: &str| Situation {
            moving: moving.into(),
            aimed: aimed.into(),
            relative: [0.0, -0.1, 0.1],
            inclination: [0.0; 3],
            action: action.into(),
        };
        let toast = [
            s("bread", "toaster", "grasp"),
            s("bread", "toaster", "move"),
            s("bread", "toaster", "put down"),
            s("bread", "toaster", "push down"),
        ];
        let dish = [
            s("bread", "dish", "grasp"),
            s("bread", "dish", "move"),
            s("bread", "dish", "put down"),
        ];
        m.learn("toast", &toast).unwrap();
        m.learn("bread-on-dish", &dish).unwrap();
        // Bread and a toaster: toast, and bread-on-dish, which the cue holds none of, next.
        let r = m.recall(&["bread", "toaster", "mustard"]).unwrap();
        assert_eq!(r.task, "toast");
        assert_eq!(r.seen, ["bread", "toaster"]);
        assert!((r.matched - 1.0).abs() < 1e-12, "{}", r.matched);
        let next = r.runner_up.unwrap();
        assert_eq!(next.task, "bread-on-dish");
        assert!(next.choice < r.choice && next.matched < 1.0, "{next:?}");
        // Bread alone fits no task: the closest is the first with bread, missing its aim.
        assert!(m.recall(&["bread"]).is_none());
        let c = m.closest(&["bread", "bowl"]).unwrap();
        assert_eq!((c.seen, c.missing), (vec!["bread"], vec!["toaster"]));
    }
}
