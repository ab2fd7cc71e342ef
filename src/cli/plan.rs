//! `robotd plan`: plan an arm motion on a robot in a scene, or run a benchmark problem file.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use robotd::motion::collision::scene::PlanningScene;
use robotd::motion::planning::arm::{ArmProblem, GoalError, closer_arm};
use robotd::motion::planning::planner::{Budget, PlanReport, PlannerKind, plan_until};
use robotd::motion::planning::post::shortcut;
use robotd::motion::planning::rrt_star::RrtStarSettings;
use robotd::motion::planning::space::path_length;
use robotd::motion::{Problem, Space, Validity};
use robotd::paths::DataRoot;

use super::{Context, EXIT_TASK_FAILED, Failure, bad_input, finite};

/// The planner on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum PlannerArg {
    /// RRT* (asymptotically optimal, anytime; first solution by RRT-Connect).
    RrtStar,
    /// RRT-Connect (fast first solution, not improved).
    RrtConnect,
}

/// Arguments of `robotd plan`.
#[derive(Debug, Args)]
#[command(after_help = "Examples:\n  \
    robotd plan --problem shared/bench/tx40-tabletop.toml --json\n  \
    robotd plan --robot tx40 --scene scene.toml --start 0,0.5,1,0,0.8,0 --goal-pose 0.4,0.2,0.1\n  \
    robotd plan --robot mybot-ksr --scene scene.toml --goal-pose 0.35,-0.2,0.85   (the closer arm)\n\n\
    Goals: --goal joint values of the arm (comma-separated, rad), or --goal-pose x,y,z (position\n\
    of the tip, m, world frame) or x,y,z,rx,ry,rz (with a rotation vector, rad). --start defaults to the\n\
    robot's home posture. Exit status: 0 a path was found, 1 none within the budget (the\n\
    closest approach is reported), 2 bad input.")]
pub struct PlanArgs {
    /// A benchmark problem file (the format of tx40-tabletop.toml): kinematics, sphere model,
    /// boxes and the query.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["robot", "scene", "start", "goal", "arm"])]
    pub problem: Option<PathBuf>,
    /// Robot name (see `robotd robots`).
    #[arg(long, required_unless_present = "problem")]
    pub robot: Option<String>,
    /// Scene file: [[obstacles]] with type box, sphere, cylinder or mesh.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Which arm (default: the one closer to a pose goal, else the first).
    #[arg(long)]
    pub arm: Option<String>,
    /// Start joint values of the arm, comma-separated (rad).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, value_parser = finite)]
    pub start: Option<Vec<f64>>,
    /// Goal joint values of the arm, comma-separated (rad).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        value_parser = finite,
        required_unless_present_any = ["problem", "goal_pose"],
        conflicts_with = "goal_pose"
    )]
    pub goal: Option<Vec<f64>>,
    /// Goal pose of the arm's tip instead: x,y,z (m, world frame), or x,y,z,rx,ry,rz with a
    /// rotation vector (rad).
    #[arg(long, value_name = "X,Y,Z[,RX,RY,RZ]", value_delimiter = ',', allow_hyphen_values = true, value_parser = finite)]
    pub goal_pose: Option<Vec<f64>>,
    /// The planner.
    #[arg(long, value_enum, default_value_t = PlannerArg::RrtStar)]
    pub planner: PlannerArg,
    /// Wall-clock budget (s, at most 3600). RRT* uses all of it, improving the path; Ctrl-C
    /// or SIGTERM ends it at once, with the path it has.
    #[arg(
        long,
        value_name = "S",
        default_value_t = 1.0,
        allow_negative_numbers = true
    )]
    pub time: f64,
    /// Iteration budget instead of (or as well as) time: with it alone a run is reproducible
    /// (1 to 10,000,000).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=10_000_000))]
    pub iterations: Option<u64>,
    /// Seed of the planner's samples.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run this many seeds (seed, seed+1, ...) and print the benchmark summary (1 to 10,000).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub runs: u32,
    /// Shortcut the final path (this many attempts, at most 100,000) and report its cost too.
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=100_000))]
    pub simplify: usize,
    #[command(flatten)]
    pub cfg: super::ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

enum Goal {
    Joints(Vec<f64>),
    Pose(Isometry3<f64>, bool),
}

fn parse_goal(a: &PlanArgs) -> Result<Goal, Failure> {
    if let Some(v) = &a.goal_pose {
        return match v.len() {
            3 => Ok(Goal::Pose(Isometry3::translation(v[0], v[1], v[2]), false)),
            6 => Ok(Goal::Pose(
                Isometry3::from_parts(
                    Translation3::new(v[0], v[1], v[2]),
                    UnitQuaternion::from_scaled_axis(Vector3::new(v[3], v[4], v[5])),
                ),
                true,
            )),
            n => Err(bad_input(format!(
                "--goal-pose: needs x,y,z or x,y,z,rx,ry,rz; got {n} numbers"
            ))),
        };
    }
    Ok(Goal::Joints(a.goal.clone().unwrap_or_default()))
}

struct Prepared {
    space: Space,
    checker: Box<dyn Validity>,
    start: Vec<f64>,
    goal: Vec<f64>,
    label: String,
}

fn prepare_problem(path: &std::path::Path) -> Result<Prepared, Failure> {
    let p = Problem::load(path).map_err(bad_input)?;
    Ok(Prepared {
        label: format!("problem {}", path.display()),
        space: p.space,
        start: p.start,
        goal: p.goal,
        checker: Box::new(p.model),
    })
}

fn prepare_robot(data: &DataRoot, a: &PlanArgs) -> Result<Prepared, Failure> {
    let name = a.robot.as_deref().expect("clap requires --robot");
    let spec = robotd::robot::load_robot(&data.robots(), name).map_err(bad_input)?;
    if spec.arms.is_empty() {
        return Err(bad_input(format!(
            "robot '{name}' has no [[arms]] to plan for"
        )));
    }
    let scene = match &a.scene {
        Some(p) => PlanningScene::load(p).map_err(bad_input)?,
        None => PlanningScene::default(),
    };
    let goal = parse_goal(a)?;
    let q_full = spec.home.clone();
    if spec.arms.is_empty() {
        return Err(bad_input(format!(
            "robot '{name}' lists no [[arms]] in its robot file: there is no arm to plan for"
        )));
    }
    let arm = match (&a.arm, &goal) {
        (Some(n), _) => spec.arms.iter().find(|x| &x.name == n).ok_or_else(|| {
            let names: Vec<&str> = spec.arms.iter().map(|x| x.name.as_str()).collect();
            bad_input(format!(
                "robot '{name}' has no arm '{n}'; arms: {}",
                names.join(", ")
            ))
        })?,
        (None, Goal::Pose(p, _)) => closer_arm(&spec, &q_full, &p.translation.vector.into())
            .expect("the robot has arms (checked above)"),
        (None, Goal::Joints(_)) => &spec.arms[0],
    };
    let prob = ArmProblem::new(&spec, arm, &q_full, &scene).map_err(bad_input)?;
    let n = arm.dofs.len();
    let start = match &a.start {
        Some(s) => s.clone(),
        None => prob.arm_q(&q_full),
    };
    if start.len() != n {
        return Err(bad_input(format!(
            "--start has {} values; arm '{}' has {n} joints",
            start.len(),
            arm.name
        )));
    }
    let goal_q = match goal {
        Goal::Joints(q) => q,
        Goal::Pose(p, with_rotation) => {
            let opw = arm.opw.filter(|_| with_rotation);
            let target = if with_rotation || n >= 6 {
                p
            } else {
                Isometry3::translation(p.translation.x, p.translation.y, p.translation.z)
            };
            match prob.goal_for(&target, &start, opw.as_ref(), a.seed) {
                Ok(q) => q,
                Err(GoalError::Unreachable(e)) => {
                    return Err(bad_input(format!("arm '{}': {e}", arm.name)));
                }
                Err(e) => return Err(bad_input(format!("arm '{}': {e}", arm.name))),
            }
        }
    };
    if goal_q.len() != n {
        return Err(bad_input(format!(
            "--goal has {} values; arm '{}' has {n} joints",
            goal_q.len(),
            arm.name
        )));
    }
    for (i, (&g, j)) in goal_q.iter().zip(&prob.chain.joints).enumerate() {
        if g < j.lower || g > j.upper {
            return Err(bad_input(format!(
                "goal joint {} ({}) = {g} is outside its limits [{}, {}]",
                i + 1,
                j.name,
                j.lower,
                j.upper
            )));
        }
    }
    Ok(Prepared {
        label: format!("{name}, arm '{}'", arm.name),
        space: prob.space,
        start,
        goal: goal_q,
        checker: Box::new(prob.checker),
    })
}

/// The longest `--time` (s): an hour.
const MAX_TIME_S: f64 = 3600.0;

/// Runs `robotd plan`.
pub fn run(ctx: &Context, a: &PlanArgs) -> Result<u8, Failure> {
    let data = &ctx.data;
    if !(a.time.is_finite() && a.time > 0.0 && a.time <= MAX_TIME_S) {
        return Err(bad_input(format!(
            "--time {} must be a number of seconds in (0, {MAX_TIME_S}]",
            a.time
        )));
    }
    if a.runs == 0 {
        return Err(bad_input("--runs must be at least 1"));
    }
    let p = match &a.problem {
        Some(path) => prepare_problem(path)?,
        None => prepare_robot(data, a)?,
    };
    let kind = match a.planner {
        PlannerArg::RrtStar => PlannerKind::RrtStar,
        PlannerArg::RrtConnect => PlannerKind::RrtConnect,
    };
    let config = a.cfg.load()?;
    let settings: RrtStarSettings = config.motion.rrt_star;
    let budget = Budget {
        time_s: a.time,
        iterations: a.iterations,
    };
    // Ctrl-C, SIGTERM or SIGHUP end the runs after the one under way; the summary is of those
    // done.
    let interrupt = super::interrupt()?;
    let mut reports = Vec::new();
    // Whether the signal came while the last run was planning (it then ended at once).
    let mut last_cut = false;
    for r in 0..a.runs {
        if interrupt.signal().is_some() {
            break;
        }
        let seed = a.seed.wrapping_add(u64::from(r));
        if a.runs > 1 && !a.json {
            eprint!("\rrun {}/{}", r + 1, a.runs);
        }
        // A signal ends the run under way at once, with the path it has.
        let mut rep = plan_until(
            &p.space,
            p.checker.as_ref(),
            &p.start,
            &p.goal,
            kind,
            &settings,
            budget,
            seed,
            &|| interrupt.signal().is_some(),
        )
        .map_err(bad_input)?;
        last_cut = interrupt.signal().is_some();
        let simplified = match (&rep.path, a.simplify) {
            (Some(path), n) if n > 0 => {
                let s = shortcut(&p.space, p.checker.as_ref(), path, n, seed);
                Some((path_length(&s), s))
            }
            _ => None,
        };
        if let Some((_, s)) = &simplified {
            rep.path = Some(s.clone());
        }
        reports.push((rep, simplified.map(|x| x.0)));
    }
    if a.runs > 1 && !a.json {
        eprintln!();
    }
    let Some(_) = reports.first() else {
        let sig = interrupt.signal().unwrap_or(libc::SIGINT);
        return Ok(super::stopped_by("plan", sig, "before a run was done"));
    };
    let ok = reports.iter().any(|(r, _)| r.success);
    if a.runs == 1 {
        let (r, simplified) = &reports[0];
        if a.json {
            let mut v = serde_json::to_value(r).expect("report serialises");
            v["simplified_cost"] = serde_json::json!(simplified);
            outln!("{v}");
        } else {
            print_one(&p.label, r, *simplified)?;
        }
    } else {
        let summary = summarize(&reports.iter().map(|x| x.0.clone()).collect::<Vec<_>>());
        if a.json {
            outln!("{summary}");
        } else {
            outln!(
                "{}: {} runs of {} with {} s each",
                p.label,
                reports.len(),
                kind.name(),
                a.time
            );
            for (k, v) in summary.as_object().expect("object") {
                outln!("  {k:<34} {v}");
            }
        }
    }
    if let Some(sig) = interrupt.signal() {
        let last_s = reports.last().map_or(0.0, |(r, _)| r.elapsed_ms * 1e-3);
        let found = if reports.last().is_some_and(|(r, _)| r.success) {
            "with the path it had then"
        } else {
            "no path yet"
        };
        let what = if last_cut {
            format!(
                "after {} of {} runs, the last cut short at {last_s:.2} s of its {} s ({found})",
                reports.len(),
                a.runs,
                a.time,
            )
        } else {
            format!("after {} of {} runs", reports.len(), a.runs)
        };
        return Ok(super::stopped_by("plan", sig, &what));
    }
    if ok {
        Ok(0)
    } else {
        let closest = reports
            .iter()
            .map(|(r, _)| r.closest_to_goal)
            .fold(f64::INFINITY, f64::min);
        Err(Failure {
            code: EXIT_TASK_FAILED,
            message: format!(
                "no path found within the budget; the closest state reached is {closest:.4} rad \
                 from the goal (try a longer --time)"
            ),
        })
    }
}

fn print_one(label: &str, r: &PlanReport, simplified: Option<f64>) -> Result<(), Failure> {
    let opt = |v: Option<f64>, unit: &str| v.map_or("none".into(), |x| format!("{x:.4}{unit}"));
    outln!(
        "{label}: {}",
        if r.success { "path found" } else { "no path" }
    );
    outln!("  planner                  {}", r.planner);
    outln!(
        "  first solution           {}",
        opt(r.time_to_first_solution_ms, " ms")
    );
    outln!("  cost at 0.1 s            {}", opt(r.cost_at_0_1s, " rad"));
    outln!("  cost at 1 s              {}", opt(r.cost_at_1s, " rad"));
    outln!("  final cost               {}", opt(r.final_cost, " rad"));
    if simplified.is_some() {
        outln!("  after shortcutting       {}", opt(simplified, " rad"));
    }
    outln!(
        "  iterations, nodes        {}, {} in {:.1} ms",
        r.iterations,
        r.nodes,
        r.elapsed_ms
    );
    if let Some(path) = &r.path {
        outln!("  waypoints                {}", path.len());
    }
    Ok(())
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    })
}

/// The benchmark summary of several runs (what tx40-tabletop.toml's [report] asks).
pub fn summarize(reports: &[PlanReport]) -> serde_json::Value {
    let within_1s = reports
        .iter()
        .filter(|r| r.time_to_first_solution_ms.is_some_and(|t| t <= 1000.0))
        .count();
    serde_json::json!({
        "runs": reports.len(),
        "success_rate_within_1s": within_1s as f64 / reports.len() as f64,
        "median_time_to_first_solution_ms":
            median(reports.iter().filter_map(|r| r.time_to_first_solution_ms).collect()),
        "median_cost_at_0_1s": median(reports.iter().filter_map(|r| r.cost_at_0_1s).collect()),
        "median_cost_at_1s": median(reports.iter().filter_map(|r| r.cost_at_1s).collect()),
        "median_final_cost": median(reports.iter().filter_map(|r| r.final_cost).collect()),
    })
}
