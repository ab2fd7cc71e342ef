//! `robotd replay DIR`: the brain of a recorded run run again on what its world sent it, every
//! message it publishes checked against the recording.

use std::path::PathBuf;

use clap::Args;
use robotd::run::replay::{ReplayOptions, replay};
use robotd::runtime::Stop;
use robotd::runtime::signal::{self, Interrupt};

use super::{Context, EXIT_TASK_FAILED, Failure, bad_input};

/// Arguments of `robotd replay`.
#[derive(Debug, Args)]
#[command(
    after_help = "A recording is made by `robotd run ... --record DIR` (lockstep): \
    every message of every topic, with its tick and the node that published it, and the \
    config, seed and learned state the brain's nodes were built from.\n\n\
    The replay builds the same graph. The world's nodes (the body, CRR's experimenter) publish \
    what they published, at the same ticks; the brain's nodes (perception, memory, DoC-MoT, \
    the planner, the visuomotor and cognitive modules) run as they ran. Every message they \
    publish is compared with the recorded one. At the first that differs, the replay stops and \
    prints its time, node, topic and both values. Robots, tasks and pipelines are read as they \
    are now, so a change in a file shows as a difference, as a change in a part does. The \
    learned state is the recording's; what the nodes save as they stop goes to a directory \
    of the replay's own.\n\n\
    Examples:\n  robotd run --robot tx40 --task crr-reach --duration 12 --record rec\n  \
    robotd replay rec\n  robotd replay rec --until 5 --json\n\n\
    Exit status: 0 everything came out the same, 1 it diverged, 2 bad input (no recording, \
    a damaged or cut-short one, one of another robotd), 128 + the signal after SIGINT, \
    SIGTERM or SIGHUP."
)]
pub struct ReplayArgs {
    /// The directory `robotd run --record` wrote.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Stop at this simulated time (s) instead of the recording's end.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub until: Option<f64>,
    /// Print the result as one JSON object on the last line of stdout.
    #[arg(long)]
    pub json: bool,
    /// Write a rerun recording of the replay to FILE (.rrd), as `robotd run --rerun` does.
    #[arg(long, value_name = "FILE")]
    pub rerun: Option<PathBuf>,
}

/// Runs `robotd replay`.
pub fn run(ctx: &Context, a: &ReplayArgs) -> Result<u8, Failure> {
    let interrupt = Interrupt::install()
        .map_err(|e| bad_input(format!("replay: cannot install the signal handlers: {e}")))?;
    let opts = ReplayOptions {
        until_s: a.until,
        interrupt,
        rerun: super::run::rerun_sink(a.rerun.as_ref(), None),
    };
    let r = replay(&ctx.data, &a.dir, &opts).map_err(|e| bad_input(format!("replay: {e}")))?;
    outln!(
        "{} on {} (seed {}, pipeline {}): {}",
        r.task,
        r.robot,
        r.seed,
        r.pipeline,
        r.summary
    );
    if let Some(d) = &r.divergence {
        outln!(
            "  at:       t = {:.4} s (tick {}), in {:?}",
            d.t_s,
            d.tick,
            d.phase
        );
        outln!("  node:     {}", d.node);
        outln!("  topic:    {}", d.topic);
        outln!("  recorded: {}", d.recorded.as_deref().unwrap_or("nothing"));
        outln!("  replayed: {}", d.replayed.as_deref().unwrap_or("nothing"));
    }
    outln!(
        "  fed {} recorded messages of {}; replayed {:.2} s of {:.2} s in {:.2} s of wall time ({:.1}x real time)",
        r.fed,
        r.replayed_nodes.join(", "),
        r.replayed_until_s,
        r.recorded_until_s,
        r.wall_time_s,
        r.real_time_factor
    );
    if a.json {
        outln!("{}", serde_json::to_string(&r).map_err(bad_input)?);
    }
    Ok(match r.stopped {
        Stop::Signal { signal: sig } => signal::exit_code(sig),
        _ if r.same => 0,
        _ => EXIT_TASK_FAILED,
    })
}
