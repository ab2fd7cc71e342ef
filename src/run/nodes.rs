//! The node kinds a pipeline file may name, and how `robotd run` builds each from what the run
//! has (the body, the task's script). A kind is its [`NodeSpec`] (ports and types) plus a
//! constructor; the graph is checked against the specs before anything is built.

use crate::clock::LoopKind;
use crate::hardware::Hardware;
use crate::msg::{JointCommand, JointTarget, MsgType};
use crate::runtime::{
    BODY_SPEC, BodyNode, Io, Node, NodeDef, NodeError, NodeSpec, Port, SharedBody,
};
use crate::task::ResolvedScript;

/// The joint-script node's ports.
pub const SCRIPT_SPEC: NodeSpec = NodeSpec {
    kind: "joint-script",
    about: "plays the task's scripted joint trajectory (or holds the home posture) as position \
            targets, one command per activation",
    inputs: &[],
    outputs: &[Port::new("commands", MsgType::JointCommand)],
};

/// Every kind, for the graph's checks and `robotd graph`.
pub const KINDS: &[NodeSpec] = &[
    BODY_SPEC,
    SCRIPT_SPEC,
    crate::runtime::drive::CONTROLLER_SPEC,
    crate::crr::nodes::COLOR_FEATURES_SPEC,
    crate::crr::nodes::PROJECTED_FEATURES_SPEC,
    crate::crr::nodes::IBVS_SPEC,
    crate::crr::auditory::AUDITORY_SPEC,
    crate::crr::cognitive::COGNITIVE_SPEC,
    super::experimenter::EXPERIMENTER_SPEC,
    crate::ioa::nodes::PERCEPTION_SPEC,
    crate::ioa::nodes::TRACKER_SPEC,
    crate::ioa::nodes::MEMORY_SPEC,
    crate::ioa::nodes::SITUATION_SPEC,
    crate::ioa::nodes::DOC_MOT_SPEC,
    crate::ioa::nodes::GAZE_SPEC,
    crate::ioa::nodes::BEHAVIOURS_SPEC,
];

/// The spec of `kind`.
pub fn spec_of(kind: &str) -> Option<NodeSpec> {
    KINDS.iter().find(|k| k.kind == kind).copied()
}

/// The kinds' names.
pub fn kind_names() -> Vec<&'static str> {
    KINDS.iter().map(|k| k.kind).collect()
}

/// Plays a [`ResolvedScript`].
pub struct ScriptNode {
    script: ResolvedScript,
    reference: Vec<f64>,
}

impl ScriptNode {
    /// A node playing `script` for a robot of `dofs` joints.
    pub fn new(script: ResolvedScript, dofs: usize) -> Self {
        Self {
            script,
            reference: vec![0.0; dofs],
        }
    }
}

impl Node for ScriptNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        self.script.at(io.now().secs(), &mut self.reference);
        let targets = self
            .reference
            .iter()
            .map(|&r| Some(JointTarget::Position(r)))
            .collect();
        io.publish(0, JointCommand { targets });
        Ok(())
    }
}

/// What a run's nodes are built from.
pub struct RunParts<H> {
    /// The body, when it is simulated in this process.
    pub body: Option<SharedBody<H>>,
    /// The loop on which the body's link exchanges commands and states.
    pub link: LoopKind,
    /// The task's script.
    pub script: ResolvedScript,
    /// The robot's DOF count.
    pub dofs: usize,
    /// The robot, as the brain knows it (its model, camera, hands; its base pose at the start).
    pub spec: crate::robot::RobotSpec,
    /// The brain's settings.
    pub config: crate::config::Config,
    /// Where the data (models, demonstrations) is found.
    pub data: crate::paths::DataRoot,
    /// Where learned state is loaded from and saved to (`None`: learned in memory only).
    pub state: Option<std::path::PathBuf>,
    /// The procedural memory to recall from instead of the state directory's: what the robot
    /// learned as this run began, on a state directory where it could not be saved.
    pub procedural: Option<crate::memory::ProceduralMemory>,
    /// The run's seed (for the nodes that sample: the planner).
    pub seed: u64,
    /// CRR's modules, for a task with an `[experiment]`.
    pub crr: Option<CrrParts>,
}

/// What CRR's modules are built from: the goal image taught, the cognitive module's knowledge
/// and its skills.
#[derive(Clone)]
pub struct CrrParts {
    /// The desired features and the goal image's area m00*.
    pub desired: Vec<crate::visuomotor::PointFeature>,
    pub m00_star: f64,
    /// The cognitive cycle, with what was learned before.
    pub mind: crate::decision::Cognition,
    /// How its skills move the arm.
    pub skills: crate::crr::cognitive::SkillSettings,
    /// Skills taken without choosing.
    pub given: Vec<crate::decision::Skill>,
    /// The task's name (who learned the state saved).
    pub task: String,
    /// The releases episodic memory held before this run (0: it started knowing nothing).
    pub prior_releases: usize,
    /// What the cognitive module learned, left there when it stops.
    pub learned: crate::crr::cognitive::LearnedSlot,
}

/// CRR's parts for the task `task` (its `[experiment]`) on `spec`: the MDP and stimuli it
/// names, the Q-table and episodic memory in `state` (carry-over), the goal image taught and
/// the skills' settings. Errors name the file or setting.
pub fn crr_parts(
    data: &crate::paths::DataRoot,
    config: &crate::config::Config,
    spec: &crate::robot::RobotSpec,
    task: &crate::task::TaskSpec,
    state: Option<&std::path::Path>,
    seed: u64,
) -> Result<Option<CrrParts>, String> {
    use crate::crr::servo::{GRASP_DEPTH_M, teach};
    let Some(e) = &task.experiment else {
        return Ok(None);
    };
    let mdp = crate::decision::Mdp::load(&data.tasks().join(format!("mdp/{}.toml", e.mdp)))?;
    let sem = crate::memory::SemanticMemory::load(
        &data.tasks().join(format!("memory/{}.toml", e.stimuli)),
    )?;
    let mut mind = crate::decision::Cognition::new(mdp, sem, config.decision.clone(), seed);
    let mut prior_releases = 0;
    if let Some(dir) = state {
        let q = crate::decision::store::q_table_path(dir);
        if q.exists() {
            let f = crate::decision::store::QTableFile::load(&q)?;
            mind.load_q(&f.learned())
                .map_err(|m| format!("{}: {m}", q.display()))?;
        }
        mind.episodic = crate::memory::store::load_episodic(dir)?;
        prior_releases = mind.episodic.episodes().len();
    }
    let skill_of = |s: &str| -> Result<crate::decision::Skill, String> {
        serde_json::from_value(serde_json::Value::String(s.into()))
            .map_err(|_| format!("[experiment] given: '{s}' is not a skill"))
    };
    let given = e
        .given
        .iter()
        .map(|s| skill_of(s))
        .collect::<Result<Vec<_>, _>>()?;
    let sleep = posture(spec, task, &e.sleep, "sleep")?;
    let ready = posture(spec, task, &e.ready, "ready")?;
    let arm = spec
        .arms
        .first()
        .ok_or_else(|| format!("robot '{}' has no arm", spec.name))?
        .dofs
        .clone();
    let gripper = spec
        .hands
        .first()
        .ok_or_else(|| format!("robot '{}' has no gripper ([[hands]])", spec.name))?
        .name
        .clone();
    let grasp_point = spec.model.link_by_name("grasp_point").ok_or_else(|| {
        format!(
            "robot '{}' has no link 'grasp_point' (where a grasped object sits between the jaws)",
            spec.name
        )
    })?;
    let object = task
        .scene
        .objects
        .iter()
        .find(|o| o.name == e.object)
        .ok_or_else(|| format!("[experiment] object '{}' is not in the scene", e.object))?;
    let (desired, m00_star) = teach(spec, config, &ready, object, config.visuomotor.binning)?;
    let skills = crate::crr::cognitive::SkillSettings {
        home: ready.clone(),
        sleep,
        colors: e.container_colors.clone(),
        look_from: nalgebra::Point3::from(e.look_from),
        release_height: e.release_height,
        survey: e.ends_after.iter().any(|s| s == "release"),
        arm,
        gripper,
        camera: spec.camera_link,
        grasp_point,
        taught: (GRASP_DEPTH_M, m00_star),
        ..crate::crr::cognitive::SkillSettings::timing(&config.crr, config.visuomotor.tolerance_px)
    };
    Ok(Some(CrrParts {
        desired,
        m00_star,
        mind,
        skills,
        given,
        task: task.name.clone(),
        prior_releases,
        learned: Default::default(),
    }))
}

/// The robot's home posture with the joints `overrides` names set (the task's `what`).
pub fn posture(
    spec: &crate::robot::RobotSpec,
    task: &crate::task::TaskSpec,
    overrides: &std::collections::BTreeMap<String, f64>,
    what: &str,
) -> Result<Vec<f64>, String> {
    let mut q = spec.home.clone();
    for (j, v) in overrides {
        let d = spec.dof(j).ok_or_else(|| {
            format!(
                "{}: [experiment] {what} names joint '{j}', which robot '{}' lacks",
                task.path.display(),
                spec.name
            )
        })?;
        q[d] = *v;
    }
    Ok(q)
}

fn crr<'a, H>(parts: &'a RunParts<H>, def: &NodeDef) -> Result<&'a CrrParts, String> {
    parts.crr.as_ref().ok_or_else(|| {
        format!(
            "node '{}': a '{}' node needs a task with an [experiment] (CRR's; see tasks/crr-reach.toml)",
            def.name, def.spec.kind
        )
    })
}

fn dof(spec: &crate::robot::RobotSpec, name: &str, node: &str) -> Result<usize, String> {
    spec.dof(name).ok_or_else(|| {
        format!(
            "node '{node}': robot '{}' has no joint '{name}', which it needs",
            spec.name
        )
    })
}

/// Builds the node `def` from `parts`.
pub fn build<H: Hardware + Send + 'static>(
    def: &NodeDef,
    parts: &RunParts<H>,
) -> Result<Box<dyn Node>, String> {
    match def.spec.kind {
        "body" => match &parts.body {
            Some(b) => Ok(Box::new(BodyNode::new(b.clone(), parts.link))),
            None => Err(format!("node '{}': no body in this process", def.name)),
        },
        "joint-script" => Ok(Box::new(ScriptNode::new(parts.script.clone(), parts.dofs))),
        "doc-mot" => Ok(Box::new(
            crate::ioa::nodes::DocMotNode::new(&parts.config.reasoning, parts.state.as_deref())
                .map_err(|e| format!("node '{}': {e}", def.name))?,
        )),
        "table-perception" => {
            let path = parts.config.perception.cnn.model_path(parts.data.path());
            let classifier = crate::perception::cnn::Classifier::load(&path)
                .map_err(|e| format!("node '{}': {e}", def.name))?;
            Ok(Box::new(crate::ioa::nodes::PerceptionNode::new(
                parts.spec.model.clone(),
                parts.spec.camera_link,
                parts.spec.base_pose,
                classifier,
                crate::perception::SegmentSettings::default(),
                (
                    &parts.config.perception.self_filter,
                    &parts.spec.hands.iter().map(|h| h.palm).collect::<Vec<_>>(),
                ),
            )))
        }
        "object-tracker" => Ok(Box::new(crate::ioa::nodes::TrackerNode::new(
            parts.config.perception.tracking.clone(),
        ))),
        "procedural-memory" => {
            let memory = match (&parts.procedural, &parts.state) {
                (Some(m), _) => Ok(m.clone()),
                (None, Some(dir)) => {
                    crate::memory::store::load_procedural(dir, &parts.config.memory.procedural)
                }
                (None, None) => {
                    crate::memory::ProceduralMemory::new(&parts.config.memory.procedural)
                        .map_err(|e| e.to_string())
                }
            }
            .map_err(|e| format!("node '{}': {e}", def.name))?;
            if memory.tasks().is_empty() {
                return Err(format!(
                    "node '{}': the procedural memory holds no task, so nothing can be recalled; \
                     teach it first with `robotd learn` (into the same --state directory)",
                    def.name
                ));
            }
            Ok(Box::new(crate::ioa::nodes::MemoryNode::new(memory)))
        }
        "situation" => {
            let spec = &parts.spec;
            let hands: Vec<&str> = spec
                .hands
                .iter()
                .map(|h| spec.model.links[h.palm].name.as_str())
                .collect();
            // Table 1's s1 is measured from the upper body: the link the arms hang from.
            let arm = spec
                .arms
                .first()
                .ok_or_else(|| format!("node '{}': robot '{}' has no arm", def.name, spec.name))?;
            let first = arm
                .dofs
                .first()
                .ok_or_else(|| format!("node '{}': arm '{}' has no joints", def.name, arm.name))?;
            let upper = spec.model.dof_joint(*first).parent;
            let frames = crate::reasoning::situation::SituationFrames::for_model(
                &spec.model,
                &spec.model.links[upper].name,
                &hands,
            )
            .ok_or_else(|| format!("node '{}': the robot's hands are not links", def.name))?;
            Ok(Box::new(crate::ioa::nodes::SituationNode::new(
                spec.model.clone(),
                frames,
                spec.base_pose,
                parts.config.reasoning.procedures.clone(),
                crate::ioa::nodes::CarryGoals {
                    clearance_m: parts.config.motion.carry.clearance_m,
                    pour_tilt: parts.config.motion.pour.tilt_deg.to_radians(),
                    set_down_m: parts.config.motion.carry.set_down_m,
                },
            )))
        }
        "behaviour-generation" => {
            let spec = &parts.spec;
            let legs = crate::ioa::approach::legs(spec, &spec.home)
                .map_err(|e| format!("node '{}': {e}", def.name))?;
            // The pour, learned from the shipped demonstrations (as `robotd demo run` learns it).
            let demos =
                crate::ioa::skill::load_demos(&parts.data.tasks(), crate::ioa::skill::Skill::Pour)
                    .map_err(|e| format!("node '{}': the pour's demonstrations: {e}", def.name))?;
            let motion = crate::motion::learned::LearnedMotion::learn(&demos, None, 200, 0)
                .map_err(|e| format!("node '{}': the pour cannot be learned: {e}", def.name))?;
            let manipulation = crate::ioa::nodes::Manipulation {
                carry: parts.config.motion.carry.clone(),
                pour: parts.config.motion.pour.clone(),
                push: parts.config.motion.push.clone(),
                motion,
            };
            Ok(Box::new(
                crate::ioa::nodes::BehavioursNode::new(
                    spec.clone(),
                    legs,
                    &parts.config.motion.approach,
                    (&parts.config.motion.grasp, &parts.config.motion.rrt_star),
                    manipulation,
                    parts.config.schedule.can_cycle_us as f64 * 1e-6,
                    parts.seed,
                )
                .map_err(|e| format!("node '{}': {e}", def.name))?
                .with_waist(spec.dof("waist_yaw")),
            ))
        }
        "gaze" => {
            let spec = &parts.spec;
            let joints = crate::ioa::nodes::HeadJoints {
                yaw: dof(spec, "neck_yaw", &def.name)?,
                pitch: dof(spec, "neck_pitch", &def.name)?,
                waist: spec.dof("waist_yaw"),
            };
            Ok(Box::new(crate::ioa::nodes::GazeNode::new(
                spec.model.clone(),
                joints,
                spec.camera_link,
                spec.base_pose,
                &parts.config.attention,
            )))
        }
        "color-features" => Ok(Box::new(crate::crr::nodes::ColorVision::new(
            parts.config.perception.color,
            None,
            Default::default(),
        ))),
        "ibvs" => {
            let c = crr(parts, def)?;
            let v = &parts.config.visuomotor;
            let settings = crate::crr::servo::ServoSettings {
                lambda: v.lambda,
                scheme: crate::visuomotor::InteractionScheme::Current,
                joint_limits: Some((v.rho, v.beta)),
                duration_s: f64::INFINITY,
            };
            let node = crate::crr::nodes::Visuomotor::new(
                crate::crr::servo::JointLaw::new(&parts.spec),
                c.desired.clone(),
                settings,
                Some((crate::crr::servo::GRASP_DEPTH_M, c.m00_star)),
                parts.dofs,
                Default::default(),
            )
            .commanded(parts.spec.camera.fx);
            Ok(Box::new(if v.moving_target {
                node.tracking(v.target_smoothing)
            } else {
                node
            }))
        }
        "auditory" => Ok(Box::new(
            crate::crr::auditory::AuditoryNode::new(&parts.config.perception.speech)
                .map_err(|e| format!("node '{}': {e}", def.name))?,
        )),
        "cognitive" => {
            let c = crr(parts, def)?;
            let node = crate::crr::cognitive::CognitiveNode::new(
                c.mind.clone(),
                &parts.spec,
                c.skills.clone(),
                c.given.clone(),
            )
            .reporting_to(c.learned.clone());
            Ok(Box::new(match &parts.state {
                Some(dir) => node.saving_to(dir.clone(), &c.task),
                None => node,
            }))
        }
        other => Err(format!(
            "node '{}': `robotd run` cannot build a '{other}' node; the tools that drive one \
             build it (`robotd walk`, `robotd demo`, `robotd servo`)",
            def.name
        )),
    }
}
