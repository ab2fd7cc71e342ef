//! `robotd memory show|recall|evaluate`: the procedural memory, recall from a perceived scene,
//! and task inference measured over seeded evaluation scenes.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use robotd::config::Config;
use robotd::memory::procedural::bind_object;
use robotd::memory::store::load_procedural;
use robotd::paths::DataRoot;
use robotd::task::load_task;

use super::{ConfigArgs, Context, Failure, bad_input};

/// Arguments of `robotd memory`.
#[derive(Debug, Args)]
pub struct MemoryArgs {
    #[command(subcommand)]
    pub command: MemoryCommand,
}

/// The subcommands of `robotd memory`.
#[derive(Debug, Subcommand)]
pub enum MemoryCommand {
    /// Print the procedural memory: F2 procedures with their weights, F3 tasks with their order.
    Show {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Perceive a task's scene and recall the most adequate task and its procedures.
    Recall {
        /// The task whose scene is perceived.
        #[arg(long)]
        task: String,
        /// Seed of the objects' placement.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure task inference: for each task memory holds, SCENES seeded scenes, its objects
    /// drawn anywhere on the table 8 cm apart with one or two distractors added, glanced at
    /// (left, ahead, right) and a task recalled from what is seen; prints the confusion matrix.
    /// Exit status 1 when a task's scenes are inferred right less often than --min-right.
    #[command(
        after_help = "Example: robotd memory evaluate --scenes 20 --report out/\n\
                      writes out/confusion.png and out/confusion.json"
    )]
    Evaluate {
        /// Scenes per task (seeds FIRST_SEED, FIRST_SEED + 1, ...).
        #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..=10_000))]
        scenes: u64,
        /// The first scene's seed.
        #[arg(long, default_value_t = 1)]
        first_seed: u64,
        /// Only these tasks (repeatable); by default every task memory holds.
        #[arg(long = "task")]
        tasks: Vec<String>,
        /// The share of each task's scenes that must be inferred right (0 to 1).
        #[arg(long, default_value_t = 0.95)]
        min_right: f64,
        /// Write the confusion matrix as confusion.png and confusion.json into this directory.
        #[arg(long)]
        report: Option<PathBuf>,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON: every scene's verdict and the matrix.
        #[arg(long)]
        json: bool,
    },
}

/// Runs `robotd memory`.
pub fn run(ctx: &Context, a: &MemoryArgs) -> Result<u8, Failure> {
    match &a.command {
        MemoryCommand::Show { cfg, json } => show(&cfg.load()?, &ctx.state, *json),
        MemoryCommand::Recall {
            task,
            seed,
            cfg,
            json,
        } => recall(&cfg.load()?, &ctx.data, &ctx.state, task, *seed, *json),
        MemoryCommand::Evaluate {
            scenes,
            first_seed,
            tasks,
            min_right,
            report,
            cfg,
            json,
        } => evaluate(
            &cfg.load()?,
            ctx,
            Evaluate {
                scenes: *scenes,
                first_seed: *first_seed,
                tasks,
                min_right: *min_right,
                report: report.as_deref(),
                json: *json,
            },
        ),
    }
}

/// `robotd memory show`.
fn show(config: &Config, state: &Path, json: bool) -> Result<u8, Failure> {
    let memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    if json {
        let procs: Vec<_> = (0..memory.f2().len())
            .map(|j| serde_json::json!({ "procedure": memory.procedure(j), "weights": memory.f2().node(j) }))
            .collect();
        outln!(
            "{}",
            serde_json::json!({ "procedures": procs, "tasks": memory.tasks() })
        );
        return Ok(0);
    }
    outln!("F2 procedures ({}):", memory.f2().len());
    for j in 0..memory.f2().len() {
        let p = memory.procedure(j);
        let w = memory.f2().node(j);
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.3}"))
                .collect::<Vec<_>>()
                .join(" ")
        };
        outln!("  F2 {j:>3}: {} {} -> {}", p.action, p.moving, p.aimed);
        outln!("          relative position w = [{}]", fmt(&w[2]));
        outln!("          inclination w       = [{}]", fmt(&w[3]));
    }
    outln!("F3 tasks ({}):", memory.tasks().len());
    for (i, t) in memory.tasks().iter().enumerate() {
        let seq: Vec<String> = t
            .sequence
            .iter()
            .map(|&j| format!("{} ({j})", memory.procedure(j).action))
            .collect();
        outln!("  F3 {i}: {} : {}", t.names.join(", "), seq.join(" -> "));
    }
    Ok(0)
}

/// `robotd memory recall --task T`: the task's scene (objects placed with the seed) seen
/// through Mybot-KSR's head camera from in front of the table, perceived (table plane, objects,
/// CNN classes), and the most adequate task recalled from the classes seen.
fn recall(
    config: &Config,
    data: &DataRoot,
    state: &Path,
    task: &str,
    seed: u64,
    json: bool,
) -> Result<u8, Failure> {
    let memory = load_procedural(state, &config.memory.procedural).map_err(bad_input)?;
    if memory.tasks().is_empty() {
        return Err(Failure {
            code: super::EXIT_TASK_FAILED,
            message: format!(
                "the procedural memory in {} holds no task, so nothing can be recalled; \
                 `robotd learn` teaches it the tasks' demonstrations",
                state.display()
            ),
        });
    }
    let t = load_task(&data.tasks(), task).map_err(bad_input)?;
    let perceived = perceive(config, data, &t, seed)?;
    let mut classes: Vec<&str> = perceived.iter().map(|(c, _)| c.as_str()).collect();
    classes.sort_unstable();
    classes.dedup();
    let r = memory.recall(&classes);
    if json {
        outln!(
            "{}",
            serde_json::json!({ "perceived": perceived, "recall": r })
        );
    } else {
        outln!(
            "perceived through the head camera: {}",
            if classes.is_empty() {
                "nothing".to_string()
            } else {
                classes.join(", ")
            }
        );
        match &r {
            Some(r) => {
                outln!(
                    "recalled task: {} (F3 {}, T = {:.3})",
                    r.task,
                    r.task_node,
                    r.choice
                );
                for (i, p) in r.procedures.iter().enumerate() {
                    let om = bind_object(p.moving, &r.instances, &classes)
                        .unwrap_or_else(|e| format!("{} ({e})", p.moving));
                    outln!(
                        "  {}. {} the {} ({} the {})",
                        i + 1,
                        p.action,
                        om,
                        if p.action == "grasp" { "for" } else { "toward" },
                        p.aimed
                    );
                }
            }
            None => outln!("no task in memory fits what is perceived"),
        }
    }
    Ok(if r.is_some() {
        0
    } else {
        super::EXIT_TASK_FAILED
    })
}

/// [`robotd::run::glance::glance`], with the configured CNN.
fn perceive(
    config: &Config,
    data: &DataRoot,
    task: &robotd::task::TaskSpec,
    seed: u64,
) -> Result<Vec<(String, [f64; 3])>, Failure> {
    use robotd::run::glance::{GlanceError, glance};
    let model = config.perception.cnn.model_path(data.path());
    let mut classifier = robotd::perception::cnn::Classifier::load(&model).map_err(bad_input)?;
    glance(config, data, task, seed, &mut classifier).map_err(|e| match e {
        GlanceError::Input(why) => bad_input(why),
        e @ GlanceError::NoTable(_) => super::task_failed(e.to_string()),
    })
}

/// What `robotd memory evaluate` was asked.
struct Evaluate<'a> {
    scenes: u64,
    first_seed: u64,
    tasks: &'a [String],
    min_right: f64,
    report: Option<&'a Path>,
    json: bool,
}

/// `robotd memory evaluate`: [`robotd::run::inference::evaluate`], printed and written.
fn evaluate(config: &Config, ctx: &Context, a: Evaluate) -> Result<u8, Failure> {
    use robotd::run::inference::{NONE, evaluate};
    if !(0.0..=1.0).contains(&a.min_right) {
        return Err(bad_input(format!(
            "--min-right {} is not a share within [0, 1]",
            a.min_right
        )));
    }
    let last_seed = a.first_seed.checked_add(a.scenes - 1).ok_or_else(|| {
        bad_input(format!(
            "--first-seed {} with --scenes {} runs past the largest seed",
            a.first_seed, a.scenes
        ))
    })?;
    if let Some(dir) = a.report {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(format!("--report {}: {e}", dir.display())))?;
    }
    let memory = load_procedural(&ctx.state, &config.memory.procedural).map_err(bad_input)?;
    if memory.tasks().is_empty() {
        return Err(super::task_failed(format!(
            "the procedural memory in {} holds no task, so no task can be inferred; \
             `robotd learn` teaches it the tasks' demonstrations",
            ctx.state.display()
        )));
    }
    let names: Vec<String> = if a.tasks.is_empty() {
        memory.tasks().iter().map(|t| t.names[0].clone()).collect()
    } else {
        a.tasks.to_vec()
    };
    let specs = names
        .iter()
        .map(|n| load_task(&ctx.data.tasks(), n))
        .collect::<Result<Vec<_>, _>>()
        .map_err(bad_input)?;
    let model = config.perception.cnn.model_path(ctx.data.path());
    let mut classifier = robotd::perception::cnn::Classifier::load(&model).map_err(bad_input)?;
    let total = a.scenes as usize * specs.len();
    let mut done = 0;
    let e = evaluate(
        config,
        &ctx.data,
        &memory,
        &specs,
        a.first_seed..=last_seed,
        &mut classifier,
        |v| {
            done += 1;
            if !v.right() {
                eprintln!(
                    "[{done}/{total}] {} seed {}: inferred {} from {} (distractors {})",
                    v.task,
                    v.seed,
                    v.inferred.as_deref().unwrap_or(NONE),
                    v.perceived.join(", "),
                    v.distractors.join(", ")
                );
            } else if done % 10 == 0 || done == total {
                eprintln!("[{done}/{total}] scenes glanced at");
            }
        },
    )
    .map_err(|e| match e {
        robotd::run::glance::GlanceError::Input(why) => bad_input(why),
        e @ robotd::run::glance::GlanceError::NoTable(_) => super::task_failed(e),
    })?;
    let c = &e.confusion;
    let mut columns = c.tasks.clone();
    columns.push(NONE.to_string());
    let short = c.short_of(a.min_right);
    if let Some(dir) = a.report {
        let png = dir.join("confusion.png");
        robotd::plot::confusion_figure(
            &png,
            &format!(
                "Task inference over {} scenes a task (seeds {}-{last_seed}), one or two distractors each",
                a.scenes, a.first_seed
            ),
            &c.tasks,
            &columns,
            &c.counts,
        )
        .map_err(super::task_failed)?;
        let json = serde_json::to_string_pretty(&e).map_err(super::task_failed)?;
        robotd::persist::write_atomic(&dir.join("confusion.json"), json.as_bytes())
            .map_err(super::task_failed)?;
    }
    if a.json {
        // The evaluation, with the bar and the tasks that fall short of it.
        let mut v = serde_json::to_value(&e).map_err(super::task_failed)?;
        v["min_right"] = a.min_right.into();
        v["short"] = short.iter().map(|&i| c.tasks[i].clone()).collect();
        outln!("{v}");
    } else {
        let width = columns.iter().map(String::len).max().unwrap_or(8).max(8);
        outln!(
            "task inference, {} scenes a task (rows: the scene's task; columns: the task inferred)",
            a.scenes
        );
        let head: Vec<String> = columns.iter().map(|c| format!("{c:>width$}")).collect();
        outln!("{:width$}  {}", "", head.join(" "));
        for (i, t) in c.tasks.iter().enumerate() {
            let (right, all) = c.right(i);
            let cells: Vec<String> = c.counts[i].iter().map(|n| format!("{n:>width$}")).collect();
            outln!("{t:>width$}  {}   {right}/{all} right", cells.join(" "));
        }
        let other: usize = c.other.iter().sum();
        if other > 0 {
            outln!(
                "{other} scene(s) inferred as a task memory holds that was not evaluated \
                 (counted as wrong)"
            );
        }
        for &i in &short {
            let (right, all) = c.right(i);
            outln!(
                "FAIL {}: {right} of {all} scenes inferred right, fewer than {:.0} %",
                c.tasks[i],
                100.0 * a.min_right
            );
        }
        if let Some(dir) = a.report {
            outln!("wrote {}", dir.join("confusion.png").display());
        }
    }
    Ok(if short.is_empty() {
        0
    } else {
        super::EXIT_TASK_FAILED
    })
}
