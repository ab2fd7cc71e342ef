//! The `robotd` command line.

mod cli;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};

use robotd::config::Config;
use robotd::paths::DataRoot;
use robotd::robot::{available_robots, load_robot};
use robotd::task::{available_tasks, load_task};

use cli::{ConfigArgs, Failure, bad_input};

#[derive(Parser)]
#[command(
    name = "robotd",
    version,
    about = "A robot brain: iOA (Mybot-KSR) and CRR (Staubli TX-40) on simulated robots",
    long_about = "robotd runs cognitive robot tasks on simulated robots.\n\n\
        Robots live in robots/ (a URDF plus <name>.toml), tasks in tasks/ (<name>.toml), and every \
        tunable in config/default.toml. robotd looks for these in $ROBOTD_DATA, else the current \
        directory, else the source tree it was built from.\n\n\
        Exit codes: 0 the task was done, 1 it ran but was not done, 2 bad input.",
    after_help = "Examples:\n  robotd robots\n  robotd tasks\n  robotd run --robot mybot-ksr --task wave\n  \
        robotd run --robot tx40 --task tx40-sweep --set sim.fidelity=\"actuator\" --json\n  \
        robotd run --robot mybot-ksr --task hold --set faults.dead_nodes=[7] --set faults.dead_after_s=1.0"
)]
struct Cli {
    /// Log format on stderr.
    #[arg(long, value_enum, default_value_t = LogFormat::Text, global = true)]
    log_format: LogFormat,
    /// Log level (error, warn, info, debug, trace); RUST_LOG overrides.
    #[arg(long, default_value = "info", global = true)]
    log_level: String,
    /// Directory holding robots/ and tasks/ (default: see above).
    #[arg(long, global = true, value_name = "DIR")]
    data: Option<PathBuf>,
    /// Directory of learned state (link strengths, ...); default $ROBOTD_STATE or ./state.
    #[arg(long, global = true, value_name = "DIR")]
    state: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum LogFormat {
    /// Readable lines.
    Text,
    /// One JSON object per line.
    Json,
}

#[derive(Subcommand)]
enum Command {
    /// Run a task on a simulated robot and report whether it was done.
    Run(Box<cli::run::RunArgs>),
    /// Show a pipeline's graph: its nodes, their rates and the topics between them.
    Graph(cli::graph::GraphArgs),
    /// List the robots.
    Robots {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// List the tasks.
    Tasks {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Lambda fuzzy measure and fuzzy integrals of given densities and values: the tool to tune
    /// degrees of consideration (iOA eq. 4).
    #[command(
        name = "doc-mot",
        after_help = "Example:\n  robotd doc-mot --densities 0.35,0.3,0.2,0.25 --values 1,0.8,0,0.2"
    )]
    DocMot {
        /// Singleton densities g1,...,gn, each in [0, 1].
        #[arg(
            long,
            value_delimiter = ',',
            allow_negative_numbers = true,
            required = true
        )]
        densities: Vec<f64>,
        /// Partial evaluations h1,...,hn, one per density.
        #[arg(
            long,
            value_delimiter = ',',
            allow_negative_numbers = true,
            required = true
        )]
        values: Vec<f64>,
        /// Print JSON (keys lambda, nested, choquet, sugeno).
        #[arg(long)]
        json: bool,
    },
    /// Learn tasks from their demonstrations into the procedural memory (persisted in the state
    /// directory).
    Learn {
        /// The task to learn (default: every task that has a demonstration).
        #[arg(long)]
        task: Option<String>,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The procedural memory.
    Memory {
        #[command(subcommand)]
        command: MemoryCommand,
    },
    /// Adaptive resonance tools.
    Art {
        #[command(subcommand)]
        command: ArtCommand,
    },
    /// CRR's experiments: ES1 (when to reach, Table 2.1) and ES2 (where to release, Table 2.2).
    Experiment {
        #[command(subcommand)]
        command: CrrExperiment,
    },
    /// CRR's decision layer.
    Decision {
        #[command(subcommand)]
        command: DecisionCommand,
    },
    /// CRR's visual servoing tools.
    Servo {
        #[command(subcommand)]
        command: ServoCommand,
    },
    /// Demonstrated skills: record demonstrations in simulation, learn them (GMM/GMR), run them
    /// morphed to a new bowl.
    Demo {
        #[command(subcommand)]
        command: cli::demo::DemoCommand,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Walk Mybot-KSR straight ahead in the simulation (the approach behaviour's walking
    /// pattern generator).
    Walk {
        #[command(flatten)]
        args: cli::walk::WalkArgs,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Render the CNN's training crops: labelled objects cut from seeded, rendered table-top
    /// scenes.
    Dataset(cli::perception::DatasetArgs),
    /// Run iOA's perception (table plane, objects, CNN classes) on a recorded RGB-D frame.
    Perceive {
        #[command(flatten)]
        args: cli::perception::PerceiveArgs,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Recognise CRR's spoken cue in a WAV file (pocketsphinx, a JSGF grammar of the cues).
    Hear {
        #[command(flatten)]
        args: cli::perception::HearArgs,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Plan an arm motion (RRT*, RRT-Connect) for a robot in a scene, or run a benchmark
    /// problem file.
    Plan(Box<cli::plan::PlanArgs>),
    /// iOA's behaviour selection.
    Behaviors {
        #[command(subcommand)]
        command: BehaviorsCommand,
    },
    /// Teach the behaviour selector: each line `s1,s2,s3,s4,behaviour` (from --file or stdin)
    /// is a recommendation that updates the link strengths (iOA eq. 5); they persist in the
    /// state directory.
    Teach {
        /// Recommendations file ("-" or absent: stdin). `#` starts a comment.
        #[arg(long, value_name = "FILE")]
        file: Option<PathBuf>,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum MemoryCommand {
    /// Print the procedural memory: F2 procedures with their weights, F3 tasks with their order.
    Show {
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
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum ArtCommand {
    /// Cluster the rows of a CSV (values in [0, 1]) with a (fusion) ART: stdout gets each row's
    /// 0-based category in order of creation, stderr a summary.
    #[command(
        after_help = "Example:\n  robotd art cluster --input data.csv --channels 2,3 --rho 0.8 --alpha 0.01 --beta 1"
    )]
    Cluster {
        /// The CSV file (a first row that is not numbers is taken as a header).
        #[arg(long, value_name = "F.csv")]
        input: PathBuf,
        /// Channel sizes, adding up to the row width (default: one channel).
        #[arg(long, value_delimiter = ',')]
        channels: Option<Vec<usize>>,
        /// Contribution of each channel (sum 1; default equal).
        #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
        gamma: Option<Vec<f64>>,
        /// Vigilance: one value, or one per channel.
        #[arg(
            long,
            value_delimiter = ',',
            allow_negative_numbers = true,
            required = true
        )]
        rho: Vec<f64>,
        /// Choice parameter alpha.
        #[arg(long, allow_negative_numbers = true)]
        alpha: f64,
        /// Learning rate beta.
        #[arg(long, allow_negative_numbers = true)]
        beta: f64,
        /// Norm: l1 (fuzzy ART) or paper / l2 (iOA's).
        #[arg(long, value_enum, default_value_t = NormArg::L1)]
        norm: NormArg,
        /// Complement coding.
        #[arg(long, value_enum, default_value_t = OnOff::On)]
        complement: OnOff,
        /// Min-max normalise every column into [0, 1] first.
        #[arg(long)]
        normalize: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum NormArg {
    /// Standard fuzzy ART (L1).
    L1,
    /// iOA's: Euclidean norm of the element-wise minimum (also accepted as l2).
    #[value(alias = "l2")]
    Paper,
}

#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Subcommand)]
enum CrrExperiment {
    /// ES1: five cue orders C1-C5, each under the RL policy and a random one, from no prior
    /// knowledge; prints Table 2.1.
    #[command(name = "crr-es1")]
    CrrEs1 {
        #[command(flatten)]
        opts: cli::decision::EsOptions,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// ES2: the object grasped, learn where to release it; prints Table 2.2.
    #[command(name = "crr-es2")]
    CrrEs2 {
        #[command(flatten)]
        opts: cli::decision::EsOptions,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
}

#[derive(Subcommand)]
enum DecisionCommand {
    /// Print the Q-table the last experiment learned.
    Show {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum ServoCommand {
    /// A free-flying camera servoed on a planar target (CRR eq. 2.4): the tool to tune gains.
    #[command(
        after_help = "Example (the classic four-point case):\n  robotd servo simulate --start \"0.15 -0.1 1 0.1745 -0.1745 0.8727\" \\\n    --goal \"0 0 0.75 0 0 0\" --points square:0.2 --lambda 0.5 --dt 0.04 --iterations 300 --csv ibvs.csv --plot ibvs.png"
    )]
    Simulate {
        /// The target's pose in the camera frame at the start: \"tx ty tz rx ry rz\" (m; rotation vector, rad).
        #[arg(long, allow_hyphen_values = true)]
        start: String,
        /// The desired pose of the target in the camera frame.
        #[arg(long, allow_hyphen_values = true)]
        goal: String,
        /// square:SIDE, or a CSV file of x,y,z points in the target frame.
        #[arg(long, default_value = "square:0.2")]
        points: String,
        /// Gain lambda (> 0).
        #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
        lambda: f64,
        /// Where the interaction matrix is evaluated.
        #[arg(long, value_enum, default_value_t = SchemeArg::Current)]
        interaction: SchemeArg,
        /// Integration step (s): the velocity is held as a constant twist over it.
        #[arg(long, default_value_t = 0.04, allow_negative_numbers = true)]
        dt: f64,
        /// Iterations.
        #[arg(long, default_value_t = 200)]
        iterations: usize,
        /// Write iter, err_sq, vx, vy, vz, wx, wy, wz per iteration.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Write a PNG plot of the velocities and the error.
        #[arg(long, value_name = "FILE.png")]
        plot: Option<PathBuf>,
        /// Print a JSON summary.
        #[arg(long)]
        json: bool,
    },
    /// The TX-40 servos onto an object presented in view (CRR's reaching, 66 Hz).
    Reach {
        /// Seed of the object's placement and turn.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// vs: servo only; vsi: also camera frames with the features drawn; vsl: also CSV logs;
        /// vsil: both.
        #[arg(long, value_enum, default_value_t = ModeArg::Vs)]
        mode: ModeArg,
        /// Where vsi/vsl/vsil write.
        #[arg(long, value_name = "DIR")]
        report: Option<PathBuf>,
        /// Gain lambda (default: [visuomotor] lambda).
        #[arg(long, allow_negative_numbers = true)]
        lambda: Option<f64>,
        /// Simulated seconds.
        #[arg(long, default_value_t = 6.0, allow_negative_numbers = true)]
        duration: f64,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The visuomotor experiments on the simulated TX-40.
    Experiment {
        #[command(subcommand)]
        command: ExperimentCommand,
    },
}

#[derive(Subcommand)]
enum ExperimentCommand {
    /// CRR Figs. 2.9-2.11: the TX-40 at q = (0, 90, -90, 0, 0, 0) deg, the object rotated -10 deg
    /// about the camera's z axis, q6 limited to +-5 deg; servoed without and with joint-limit
    /// avoidance.
    JointLimits {
        /// Write CSV logs and PNG plots of both runs here.
        #[arg(long, value_name = "DIR")]
        report: Option<PathBuf>,
        /// Activation margin rho (eqs. 2.13-2.14), in (0, 0.5] (default: [visuomotor] rho).
        #[arg(long, allow_negative_numbers = true)]
        rho: Option<f64>,
        /// Amplitude beta of the secondary task, eq. 2.15 (default: [visuomotor] beta).
        #[arg(long, allow_negative_numbers = true)]
        beta: Option<f64>,
        /// Gain lambda.
        #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
        lambda: f64,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ModeArg {
    Vs,
    Vsi,
    Vsl,
    Vsil,
}

#[derive(Clone, Copy, ValueEnum)]
enum SchemeArg {
    /// L_e at the current features.
    Current,
    /// L_e* at the desired features.
    Desired,
    /// (L_e + L_e*) / 2.
    Mean,
}

#[derive(Subcommand)]
enum BehaviorsCommand {
    /// Every behaviour's evaluation E(b) in a situation (Table 1's s1..s4), and the winner.
    Explain {
        /// s1,s2,s3,s4: distances in m (body, hand, object to its target), orientation difference in degrees.
        #[arg(
            long,
            value_delimiter = ',',
            allow_negative_numbers = true,
            required = true
        )]
        situation: Vec<f64>,
        /// Only the behaviours that serve this procedure (grasp, move, tilt, put-down, push-down, pour).
        #[arg(long)]
        procedure: Option<String>,
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

fn init_logging(format: LogFormat, level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .or_else(|_| tracing_subscriber::EnvFilter::try_new(level))
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false);
    match format {
        LogFormat::Text => builder.init(),
        LogFormat::Json => builder.json().init(),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging(cli.log_format, &cli.log_level);
    let data = cli.data.clone().map_or_else(DataRoot::locate, DataRoot::at);
    let state = cli
        .state
        .clone()
        .or_else(|| std::env::var_os("ROBOTD_STATE").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("state"));
    let result = match cli.command {
        Command::Run(args) => cli::run::run(&data, &state, &args),
        Command::Graph(args) => cli::graph::run(&data, &args).map(|()| 0),
        Command::Robots { json } => cmd_robots(&data, json),
        Command::Tasks { json } => cmd_tasks(&data, json),
        Command::DocMot {
            densities,
            values,
            json,
        } => cli::reasoning::doc_mot(&densities, &values, json),
        Command::Behaviors {
            command:
                BehaviorsCommand::Explain {
                    situation,
                    procedure,
                    cfg,
                    json,
                },
        } => cfg.load().and_then(|c| {
            cli::reasoning::explain(&c, &state, &situation, procedure.as_deref(), json)
        }),
        Command::Learn { task, cfg, json } => cfg
            .load()
            .and_then(|c| cli::memory::learn(&c, &data, &state, task.as_deref(), json)),
        Command::Memory {
            command: MemoryCommand::Show { json },
        } => Config::load(None, &[])
            .map_err(|e| bad_input(format!("configuration: {e}")))
            .and_then(|c| cli::memory::show(&c, &state, json)),
        Command::Memory {
            command: MemoryCommand::Recall { task, seed, json },
        } => Config::load(None, &[])
            .map_err(|e| bad_input(format!("configuration: {e}")))
            .and_then(|c| cli::memory::recall(&c, &data, &state, &task, seed, json)),
        Command::Art {
            command:
                ArtCommand::Cluster {
                    input,
                    channels,
                    gamma,
                    rho,
                    alpha,
                    beta,
                    norm,
                    complement,
                    normalize,
                },
        } => cli::memory::cluster(&cli::memory::ClusterArgs {
            input: &input,
            channels,
            gamma,
            rho,
            alpha,
            beta,
            norm: match norm {
                NormArg::L1 => robotd::memory::Norm::L1,
                NormArg::Paper => robotd::memory::Norm::Paper,
            },
            complement: matches!(complement, OnOff::On),
            normalize,
        }),
        Command::Demo { command, cfg } => cfg
            .load()
            .and_then(|c| cli::demo::run(&data, &c, &command))
            .map(|()| 0),
        Command::Walk { args, cfg } => cfg
            .load()
            .and_then(|c| cli::walk::run(&data, &c, &args))
            .map(|()| 0),
        Command::Plan(args) => cli::plan::run(&data, &args).map(|()| 0),
        Command::Dataset(args) => cli::perception::dataset(&data, &args).map(|()| 0),
        Command::Perceive { args, cfg } => cfg
            .load()
            .and_then(|c| cli::perception::perceive(&data, &c, &args))
            .map(|()| 0),
        Command::Hear { args, cfg } => cfg
            .load()
            .and_then(|c| cli::perception::hear(&c, &args))
            .map(|()| 0),
        Command::Servo {
            command:
                ServoCommand::Simulate {
                    start,
                    goal,
                    points,
                    lambda,
                    interaction,
                    dt,
                    iterations,
                    csv,
                    plot,
                    json,
                },
        } => cli::servo::simulate(&cli::servo::SimulateArgs {
            start: &start,
            goal: &goal,
            points: &points,
            lambda,
            scheme: match interaction {
                SchemeArg::Current => robotd::visuomotor::InteractionScheme::Current,
                SchemeArg::Desired => robotd::visuomotor::InteractionScheme::Desired,
                SchemeArg::Mean => robotd::visuomotor::InteractionScheme::Mean,
            },
            dt,
            iterations,
            csv,
            plot,
            json,
        }),
        Command::Servo {
            command:
                ServoCommand::Experiment {
                    command:
                        ExperimentCommand::JointLimits {
                            report,
                            rho,
                            beta,
                            lambda,
                            cfg,
                            json,
                        },
                },
        } => cfg.load().and_then(|c| {
            cli::servo::joint_limit_experiment(
                &data,
                &c,
                report.as_deref(),
                rho.unwrap_or(c.visuomotor.rho),
                beta.unwrap_or(c.visuomotor.beta),
                lambda,
                json,
            )
        }),
        Command::Servo {
            command:
                ServoCommand::Reach {
                    seed,
                    mode,
                    report,
                    lambda,
                    duration,
                    cfg,
                    json,
                },
        } => cfg.load().and_then(|c| {
            let mode = match mode {
                ModeArg::Vs => cli::servo::Mode::Vs,
                ModeArg::Vsi => cli::servo::Mode::Vsi,
                ModeArg::Vsl => cli::servo::Mode::Vsl,
                ModeArg::Vsil => cli::servo::Mode::Vsil,
            };
            cli::servo::reach(
                &data,
                &c,
                seed,
                mode,
                report.as_deref(),
                lambda.unwrap_or(c.visuomotor.lambda),
                duration,
                json,
            )
        }),
        Command::Experiment {
            command: CrrExperiment::CrrEs1 { opts, cfg },
        } => cfg
            .load()
            .and_then(|c| cli::decision::crr_es1(&data, &c, &state, &opts)),
        Command::Experiment {
            command: CrrExperiment::CrrEs2 { opts, cfg },
        } => cfg
            .load()
            .and_then(|c| cli::decision::crr_es2(&data, &c, &state, &opts)),
        Command::Decision {
            command: DecisionCommand::Show { json },
        } => cli::decision::show(&state, json),
        Command::Teach { file, cfg, json } => cfg
            .load()
            .and_then(|c| cli::reasoning::teach(&c, &state, file.as_deref(), json)),
    };
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            eprintln!("error: {}", f.message);
            ExitCode::from(f.code)
        }
    }
}

fn cmd_robots(data: &DataRoot, json: bool) -> Result<u8, Failure> {
    let mut rows = Vec::new();
    for name in available_robots(&data.robots()) {
        let spec = load_robot(&data.robots(), &name).map_err(bad_input)?;
        rows.push(serde_json::json!({
            "name": spec.name,
            "dof": spec.dof_count(),
            "mass_kg": (spec.model.total_mass() * 1000.0).round() / 1000.0,
            "link": match spec.link { robotd::robot::LinkSpec::Can { .. } => "can", _ => "controller" },
            "default_fidelity": spec.default_fidelity.name(),
            "camera": format!("{}x{}{}", spec.camera.width, spec.camera.height, if spec.camera.depth { " RGB-D" } else { "" }),
            "description": spec.description,
        }));
    }
    if rows.is_empty() {
        return Err(bad_input(format!(
            "no robots in {} (set --data or ROBOTD_DATA)",
            data.robots().display()
        )));
    }
    if json {
        println!("{}", serde_json::Value::Array(rows));
    } else {
        println!(
            "{:<10} {:>4} {:>7}  {:<10} {:<14} {:<12} description",
            "robot", "dof", "mass", "link", "fidelity", "camera"
        );
        for r in rows {
            println!(
                "{:<10} {:>4} {:>5.1}kg  {:<10} {:<14} {:<12} {}",
                r["name"].as_str().unwrap_or(""),
                r["dof"],
                r["mass_kg"].as_f64().unwrap_or(0.0),
                r["link"].as_str().unwrap_or(""),
                r["default_fidelity"].as_str().unwrap_or(""),
                r["camera"].as_str().unwrap_or(""),
                r["description"].as_str().unwrap_or("")
            );
        }
    }
    Ok(0)
}

fn cmd_tasks(data: &DataRoot, json: bool) -> Result<u8, Failure> {
    let mut rows = Vec::new();
    for name in available_tasks(&data.tasks()) {
        let t = load_task(&data.tasks(), &name).map_err(bad_input)?;
        let missing: Vec<&str> = t.missing_parts().iter().map(|p| p.name()).collect();
        rows.push(serde_json::json!({
            "name": t.name,
            "robots": t.robots,
            "needs": t.needs.iter().map(|p| p.name()).collect::<Vec<_>>(),
            "not_built": missing,
            "runnable_to_success": missing.is_empty(),
            "duration_s": t.duration_s,
            "description": t.description,
        }));
    }
    if rows.is_empty() {
        return Err(bad_input(format!(
            "no tasks in {} (set --data or ROBOTD_DATA)",
            data.tasks().display()
        )));
    }
    if json {
        println!("{}", serde_json::Value::Array(rows));
    } else {
        println!(
            "{:<14} {:<18} {:<34} description",
            "task", "robots", "needs (not built yet)"
        );
        for r in rows {
            let robots: Vec<&str> = r["robots"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_str())
                .collect();
            let not_built: Vec<&str> = r["not_built"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_str())
                .collect();
            println!(
                "{:<14} {:<18} {:<34} {}",
                r["name"].as_str().unwrap_or(""),
                robots.join(","),
                if not_built.is_empty() {
                    "-".to_string()
                } else {
                    not_built.join(",")
                },
                r["description"].as_str().unwrap_or("")
            );
        }
    }
    Ok(0)
}
