//! `robotd body`: the body's process, for a brain on another process or machine
//! (`robotd run --body`).

use std::path::PathBuf;

use clap::Args;
use robotd::net::{Endpoint, LinkAuth};
use robotd::run::body_server::{ServeEnd, ServeOptions, Served, serve};

use super::{ConfigArgs, Context, EXIT_TASK_FAILED, Failure, bad_input};

/// Arguments of `robotd body`.
#[derive(Debug, Args)]
#[command(
    after_help = "The body is the robot's side of iOA's two PCs (section 3.1): today the \
    rapier simulation, later a real robot's driver behind the same trait. A brain greets it \
    (robotd run --robot R --task T --body tcp/HOST:PORT); the body builds that task's world, \
    drawn from the brain's seed, steps it as the brain's ticks ask, and referees the run on \
    the simulator's truth. The world's other parts run here too: CRR's experimenter, who \
    presents the ball, speaks and judges, at the ticks the brain's graph would run it. It \
    obeys one brain at a time and refuses a second.\n\n\
    Every topic it exchanges is on the network as robotd/<robot>/<topic> (CBOR; docs/network.md): \
    any Zenoh peer may subscribe to robotd/<robot>/** and watch.\n\n\
    If the brain falls silent for [network] silence_cycles link cycles, the body holds every \
    joint where it is on its own, says so on its fault topic, and waits for a brain again, \
    keeping the held world: `robotd run ... --body E --resume`, with the same task, seed and \
    pipeline, takes it over at the body's time; any other brain gets a new world.\n\n\
    It listens on loopback unless --listen says otherwise; beyond loopback it requires \
    --auth FILE (lines user:password, Zenoh's user/password authentication).\n\n\
    Examples:\n  robotd body --robot mybot-ksr\n  \
    robotd run --robot mybot-ksr --task wave --body tcp/127.0.0.1:7447\n  \
    robotd body --robot mybot-ksr --listen tcp/0.0.0.0:7447 --auth body-users.txt\n\n\
    Exit status: 0 served (--once: the run finished), 1 --once and the brain fell silent, \
    2 bad input, 128 + the signal after SIGINT, SIGTERM or SIGHUP."
)]
pub struct BodyArgs {
    /// Robot name (see `robotd robots`).
    #[arg(long)]
    pub robot: String,
    /// Where to listen, tcp/HOST:PORT.
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447")]
    pub listen: String,
    /// The brains' credentials, lines user:password (required beyond loopback).
    #[arg(long, value_name = "FILE")]
    pub auth: Option<PathBuf>,
    /// Serve one brain's run, then exit (a run held after its brain fell silent counts; an
    /// experiment of several sessions is a run each).
    #[arg(long)]
    pub once: bool,
    /// Print each run served as one JSON object per line.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub cfg: ConfigArgs,
}

/// Runs `robotd body`.
pub fn run(ctx: &Context, a: &BodyArgs) -> Result<u8, Failure> {
    let config = a.cfg.load()?;
    let listen = Endpoint::parse(&a.listen).map_err(|e| bad_input(format!("--listen: {e}")))?;
    let auth = a
        .auth
        .as_deref()
        .map(LinkAuth::load)
        .transpose()
        .map_err(bad_input)?;
    let opts = ServeOptions {
        robot: a.robot.clone(),
        listen,
        auth,
        once: a.once,
        interrupt: super::interrupt()?,
    };
    let mut last: Option<Served> = None;
    let mut failure = None;
    let end = serve(&ctx.data, &config, &opts, &mut |s| {
        let r = if a.json {
            super::print_json(s)
        } else {
            super::write_out(format_args!(
                "served: task {} seed {}: {} ticks in {} steps, {}{}{}\n",
                s.task,
                s.seed,
                s.ticks,
                s.steps,
                s.ended,
                s.success.map_or(String::new(), |ok| format!(
                    ", criteria {}",
                    if ok { "met" } else { "not met" }
                )),
                s.held_speed_rad_s.map_or(String::new(), |v| format!(
                    ", held: fastest joint {v:.4} rad/s after 1 s"
                )),
            ))
        };
        if let Err(e) = r {
            failure.get_or_insert(e);
        }
        last = Some(s.clone());
    })
    .map_err(|e| bad_input(format!("body: {e}")))?;
    if let Some(f) = failure {
        return Err(f);
    }
    match end {
        ServeEnd::Signal(sig) => Ok(super::stopped_by("body", sig, "")),
        ServeEnd::Once => Ok(match last {
            Some(s) if s.ended == "finished" => 0,
            _ => EXIT_TASK_FAILED,
        }),
    }
}
