//! The `robotd` command line.

mod cli;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand, ValueEnum};

use robotd::paths::DataRoot;

use cli::{Context, Failure};

#[derive(Parser)]
#[command(
    name = "robotd",
    version,
    about = "A robot brain: iOA (Mybot-KSR) and CRR (Staubli TX-40) on simulated robots",
    long_about = "robotd runs cognitive robot tasks on simulated robots.\n\n\
        Robots live in robots/ (a URDF plus <name>.toml), tasks in tasks/ (<name>.toml), and every \
        tunable in config/default.toml. robotd looks for these in $ROBOTD_DATA, else the current \
        directory, else the source tree it was built from.\n\n\
        Exit codes: 0 the task was done, 1 it ran but was not done (or stdout could not be \
        written), 2 bad input, 128 + the signal after SIGINT, SIGTERM or SIGHUP.",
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
    /// Directory of learned state (link strengths, procedural memory, Q-table); default
    /// $ROBOTD_STATE, else the platform's state directory ($XDG_STATE_HOME/robotd, that is
    /// ~/.local/state/robotd).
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

/// The subcommands; each lives in `cli/<name>.rs` with its own arguments.
#[derive(Subcommand)]
enum Command {
    /// Run a task on a simulated robot and report whether it was done.
    Run(Box<cli::run::RunArgs>),
    /// Run the brain of a recorded run (`robotd run --record DIR`) again on the messages its
    /// world sent, and say whether every message it publishes comes out as recorded.
    Replay(cli::replay::ReplayArgs),
    /// Run the body's process for a brain elsewhere (`robotd run --body`): the simulated robot
    /// in its task's world, its topics on the network.
    Body(cli::body::BodyArgs),
    /// Show a pipeline's graph: its nodes, their rates and the topics between them.
    Graph(cli::graph::GraphArgs),
    /// List the robots.
    Robots(cli::robots::RobotsArgs),
    /// List the tasks.
    Tasks(cli::tasks::TasksArgs),
    /// Lambda fuzzy measure and fuzzy integrals of given densities and values: the tool to tune
    /// degrees of consideration (iOA eq. 4).
    #[command(name = "doc-mot")]
    DocMot(cli::doc_mot::DocMotArgs),
    /// iOA's behaviour selection.
    Behaviors(cli::behaviors::BehaviorsArgs),
    /// Teach the behaviour selector: each line `s1,s2,s3,s4,behaviour` (from --file or stdin)
    /// is a recommendation that updates the link strengths (iOA eq. 5); they persist in the
    /// state directory.
    Teach(cli::teach::TeachArgs),
    /// Learn tasks from their demonstrations into the procedural memory (persisted in the state
    /// directory).
    Learn(cli::learn::LearnArgs),
    /// The procedural memory.
    Memory(cli::memory::MemoryArgs),
    /// Adaptive resonance tools.
    Art(cli::art::ArtArgs),
    /// CRR's experiments: ES1 (when to reach, Table 2.1) and ES2 (where to release, Table 2.2).
    Experiment(cli::experiment::ExperimentArgs),
    /// CRR's decision layer.
    Decision(cli::decision::DecisionArgs),
    /// CRR's visual servoing tools.
    Servo(cli::servo::ServoArgs),
    /// Demonstrated skills: record demonstrations in simulation, learn them (GMM/GMR), run them
    /// morphed to a new bowl.
    Demo(cli::demo::DemoArgs),
    /// Walk Mybot-KSR straight ahead in the simulation (the approach behaviour's walking
    /// pattern generator).
    Walk(cli::walk::WalkArgs),
    /// Render the CNN's training crops: labelled objects cut from seeded, rendered table-top
    /// scenes.
    Dataset(cli::dataset::DatasetArgs),
    /// Run iOA's perception (table plane, objects, CNN classes) on a recorded RGB-D frame.
    Perceive(cli::perceive::PerceiveArgs),
    /// Recognise CRR's spoken cue in a WAV file (pocketsphinx, a JSGF grammar of the cues).
    Hear(cli::hear::HearArgs),
    /// Plan an arm motion (RRT*, RRT-Connect) for a robot in a scene, or run a benchmark
    /// problem file.
    Plan(Box<cli::plan::PlanArgs>),
}

fn init_logging(format: LogFormat, level: &str) {
    use tracing_subscriber::prelude::*;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        // Other crates (zenoh's transport among them) say no more than their warnings.
        .or_else(|_| {
            let others = if matches!(level, "error" | "off") {
                level
            } else {
                "warn"
            };
            tracing_subscriber::EnvFilter::try_new(format!("{others},robotd={level}"))
        })
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let lines = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_target(false);
    let lines: Box<dyn tracing_subscriber::Layer<tracing_subscriber::Registry> + Send + Sync> =
        match format {
            LogFormat::Text => lines.boxed(),
            LogFormat::Json => lines.json().boxed(),
        };
    // The body says when it refused a brain's credentials, which Zenoh logs only as debug.
    let refusals = robotd::net::session::RefusalLog.with_filter(
        tracing_subscriber::filter::Targets::new()
            .with_target(robotd::net::session::AUTH_TARGET, tracing::Level::DEBUG),
    );
    tracing_subscriber::registry()
        .with(lines.with_filter(filter))
        .with(refusals)
        .init();
}

/// The platform's directory for robotd's state ($XDG_STATE_HOME/robotd on Linux); `./state`
/// only where the platform has none (no home directory).
fn default_state_dir() -> PathBuf {
    directories::ProjectDirs::from("", "", "robotd")
        .and_then(|d| d.state_dir().map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("state"))
}

/// Lets every option that takes a value take a negative number (`--seed -1` is then the
/// option's own error, naming it, rather than "unexpected argument '-1'"), and a list one that
/// begins with one.
fn with_negative_numbers(cmd: clap::Command) -> clap::Command {
    let cmd = cmd.mut_args(|a| {
        if !a.get_action().takes_values() || a.is_positional() {
            a
        } else if a.get_value_delimiter().is_some() {
            // A list (`--values -1,0.5`) is no number as a whole: take any value that starts
            // with a hyphen, and let its own parser say what is wrong with it.
            a.allow_hyphen_values(true)
        } else {
            a.allow_negative_numbers(true)
        }
    });
    let subcommands: Vec<String> = cmd
        .get_subcommands()
        .map(|s| s.get_name().to_owned())
        .collect();
    subcommands
        .iter()
        .fold(cmd, |c, name| c.mut_subcommand(name, with_negative_numbers))
}

fn main() -> ExitCode {
    let matches = with_negative_numbers(Cli::command()).get_matches();
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    init_logging(cli.log_format, &cli.log_level);
    let ctx = Context {
        data: cli.data.clone().map_or_else(DataRoot::locate, DataRoot::at),
        state: cli
            .state
            .clone()
            .or_else(|| std::env::var_os("ROBOTD_STATE").map(PathBuf::from))
            .unwrap_or_else(default_state_dir),
    };
    let had_state = ctx.state.exists();
    let result: Result<u8, Failure> = match &cli.command {
        Command::Run(a) => cli::run::run(&ctx, a),
        Command::Body(a) => cli::body::run(&ctx, a),
        Command::Replay(a) => cli::replay::run(&ctx, a),
        Command::Graph(a) => cli::graph::run(&ctx, a),
        Command::Robots(a) => cli::robots::run(&ctx, a),
        Command::Tasks(a) => cli::tasks::run(&ctx, a),
        Command::DocMot(a) => cli::doc_mot::run(&ctx, a),
        Command::Behaviors(a) => cli::behaviors::run(&ctx, a),
        Command::Teach(a) => cli::teach::run(&ctx, a),
        Command::Learn(a) => cli::learn::run(&ctx, a),
        Command::Memory(a) => cli::memory::run(&ctx, a),
        Command::Art(a) => cli::art::run(&ctx, a),
        Command::Experiment(a) => cli::experiment::run(&ctx, a),
        Command::Decision(a) => cli::decision::run(&ctx, a),
        Command::Servo(a) => cli::servo::run(&ctx, a),
        Command::Demo(a) => cli::demo::run(&ctx, a),
        Command::Walk(a) => cli::walk::run(&ctx, a),
        Command::Dataset(a) => cli::dataset::run(&ctx, a),
        Command::Perceive(a) => cli::perceive::run(&ctx, a),
        Command::Hear(a) => cli::hear::run(&ctx, a),
        Command::Plan(a) => cli::plan::run(&ctx, a),
    };
    // The first time learned state is written, say where it went.
    if !had_state && ctx.state.exists() {
        eprintln!(
            "robotd: learned state is kept in {} (--state DIR or ROBOTD_STATE chooses another)",
            ctx.state.display()
        );
    }
    match result {
        Ok(code) => ExitCode::from(code),
        Err(f) => {
            // A closed stdout is the one failure with nothing to say.
            if !f.message.is_empty() {
                eprintln!("error: {}", f.message);
            }
            ExitCode::from(f.code)
        }
    }
}
