//! `robotd demo`: record demonstrations of a skill from the simulation, learn a skill from its
//! demonstrations (GMM/GMR), and run it morphed to a new bowl.

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use robotd::ioa::skill::{self, Skill};
use robotd::motion::learned::LearnedMotion;
use robotd::motion::learned::morph::{correlation, speed_profile};
use robotd::paths::DataRoot;

use robotd::robot::Architecture;

use super::{ConfigArgs, Context, Failure, bad_input, finite, task_failed};

/// A skill on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SkillArg {
    /// Carry the bottle over the bowl, tip it, set it upright.
    Pour,
    /// Shake the bottle in place.
    Shake,
}

impl SkillArg {
    fn skill(self) -> Skill {
        match self {
            SkillArg::Pour => Skill::Pour,
            SkillArg::Shake => Skill::Shake,
        }
    }
}

/// Arguments of `robotd demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    #[command(subcommand)]
    pub command: DemoCommand,
    /// The robot (default: the robot of the ioa pipeline).
    #[arg(long, global = true)]
    pub robot: Option<String>,
    #[command(flatten)]
    pub cfg: ConfigArgs,
}

/// `robotd demo` subcommands.
#[derive(Debug, Subcommand)]
pub enum DemoCommand {
    /// Record one demonstration: the scripted demonstrator (seeded natural variation) moves the
    /// simulated Mybot-KSR's right hand holding a bottle; the measured hand positions and bottle
    /// tilt are written as CSV (t,x,y,z,tilt; relative to the bowl; m, rad).
    Record {
        /// The skill.
        #[arg(long, value_enum)]
        skill: SkillArg,
        /// Seed of the demonstrator's variation.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output file (default: stdout).
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
    },
    /// Learn a skill from its demonstrations (tasks/motions/<skill>/*.csv): a GMM over time and
    /// the coordinates, fitted by EM, and the GMR mean.
    Learn {
        /// The skill.
        #[arg(long, value_enum)]
        skill: SkillArg,
        /// Components (default: chosen by BIC up to 10).
        #[arg(long)]
        components: Option<usize>,
        /// Write the GMR mean and variance as CSV.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Run a learned skill on the simulated robot, morphed to a bowl elsewhere.
    Run {
        /// The skill.
        #[arg(long, value_enum)]
        skill: SkillArg,
        /// The bowl's position x,y,z (m, world; default: where it stood for the demonstrations).
        #[arg(long, value_name = "X,Y,Z", value_delimiter = ',', allow_hyphen_values = true, value_parser = finite)]
        bowl: Option<Vec<f64>>,
        /// Hold the bottle this much higher over the bowl than learned (m; a taller bottle).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        raise: f64,
        /// Components of the GMM (default: BIC).
        #[arg(long)]
        components: Option<usize>,
        /// Write the run (t, commanded and measured coordinates, bottle) as CSV.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

fn learn(data: &DataRoot, skill: Skill, k: Option<usize>) -> Result<LearnedMotion, Failure> {
    let demos = skill::load_demos(&data.tasks(), skill).map_err(bad_input)?;
    LearnedMotion::learn(&demos, k, 200, 0).map_err(bad_input)
}

fn write(path: &std::path::Path, text: &str) -> Result<(), Failure> {
    robotd::persist::write_atomic(path, text.as_bytes())
        .map_err(|e| bad_input(format!("{}: cannot write: {e}", path.display())))
}

/// Runs `robotd demo ...`.
pub fn run(ctx: &Context, a: &DemoArgs) -> Result<u8, Failure> {
    let (data, config) = (&ctx.data, &a.cfg.load()?);
    let spec = ctx.robot(a.robot.as_deref(), Architecture::Ioa)?;
    match &a.command {
        DemoCommand::Record { skill, seed, out } => {
            robotd::run::builtin::announce("demo record", "controller");
            let d = skill::record(&spec, config, skill.skill(), *seed).map_err(task_failed)?;
            let csv = format!(
                "# {} demonstration recorded by `robotd demo record --skill {} --seed {seed}`\n{}",
                skill.skill().name(),
                skill.skill().name(),
                d.to_csv()
            );
            match out {
                Some(p) => write(p, &csv)?,
                None => out!("{csv}"),
            }
            Ok(0)
        }
        DemoCommand::Learn {
            skill,
            components,
            csv,
            json,
        } => {
            let m = learn(data, skill.skill(), *components)?;
            if let Some(p) = csv {
                let mut text = String::from("t,x,y,z,tilt,var_x,var_y,var_z,var_tilt\n");
                for (i, (r, v)) in m.mean.iter().zip(&m.variance).enumerate() {
                    let vals: Vec<String> = r.iter().chain(v).map(|x| format!("{x:.6}")).collect();
                    text.push_str(&format!("{:.4},{}\n", i as f64 * m.dt, vals.join(",")));
                }
                write(p, &text)?;
            }
            let end = m.mean.last().expect("steps");
            if *json {
                outln!(
                    "{}",
                    serde_json::json!({
                        "skill": skill.skill().name(),
                        "components": m.gmm.components(),
                        "duration_s": m.duration(),
                        "weights": m.gmm.weights,
                        "end": end,
                    })
                );
            } else {
                outln!(
                    "{}: {} components over {:.2} s; ends at x {:.3} y {:.3} z {:.3} m, tilt {:.3} rad",
                    skill.skill().name(),
                    m.gmm.components(),
                    m.duration(),
                    end[0],
                    end[1],
                    end[2],
                    end[3]
                );
            }
            Ok(0)
        }
        DemoCommand::Run {
            skill,
            bowl,
            raise,
            components,
            csv,
            json,
        } => {
            robotd::run::builtin::announce("demo run", "controller");
            let bowl = match bowl.as_deref() {
                None => skill::BOWL,
                Some(&[x, y, z]) => [x, y, z],
                Some(v) => {
                    return Err(bad_input(format!(
                        "--bowl needs three numbers x,y,z; got {}",
                        v.len()
                    )));
                }
            };
            if !raise.is_finite() {
                return Err(bad_input("--raise must be a number of metres"));
            }
            let m = learn(data, skill.skill(), *components)?;
            let r = skill::run_learned(&spec, config, &m, bowl, *raise).map_err(bad_input)?;
            let log = &r.log;
            if let Some(p) = csv {
                let mut text = String::from(
                    "t,cmd_x,cmd_y,cmd_z,cmd_tilt,x,y,z,tilt,bottle_x,bottle_y,bottle_z,bottle_tilt\n",
                );
                for i in 0..log.t.len() {
                    let c = log.commanded[i];
                    let ms = log.measured[i];
                    let (b, bt) = log
                        .bottle
                        .get(i)
                        .copied()
                        .unwrap_or(([f64::NAN; 3], f64::NAN));
                    text.push_str(&format!(
                        "{:.3},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5}\n",
                        log.t[i], c[0], c[1], c[2], c[3], ms[0], ms[1], ms[2], ms[3], b[0], b[1], b[2], bt
                    ));
                }
                write(p, &text)?;
            }
            let end = r.morphed.last().expect("rows");
            let goal = m.mean.last().expect("rows");
            let goal_err = ((end[0] - goal[0]).powi(2)
                + (end[1] - goal[1]).powi(2)
                + (end[2] - goal[2] - raise).powi(2))
            .sqrt();
            let n = m.mean.len();
            let corr = correlation(
                &speed_profile(&m.mean, m.dt),
                &speed_profile(&r.morphed[..n], m.dt),
            );
            let max_tilt = log.bottle.iter().map(|b| b.1).fold(0.0, f64::max);
            let final_tilt = log.bottle.last().map_or(f64::NAN, |b| b.1);
            if *json {
                outln!(
                    "{}",
                    serde_json::json!({
                        "skill": skill.skill().name(),
                        "bowl": bowl,
                        "goal_error_m": goal_err,
                        "speed_profile_correlation": corr,
                        "max_bottle_tilt_deg": max_tilt.to_degrees(),
                        "final_bottle_tilt_deg": final_tilt.to_degrees(),
                        "worst_ik_error_m": log.worst_ik_m,
                        "balls_in_bowl": log.in_bowl.map(|b| b.0),
                        "balls": log.in_bowl.map(|b| b.1),
                        "stream_lead_m": log.stream_lead_m,
                    })
                );
            } else {
                outln!("{} morphed to the bowl at {bowl:?}:", skill.skill().name());
                outln!("  goal reached within        {:.4} m", goal_err);
                outln!("  speed-profile correlation  {corr:.4}");
                outln!(
                    "  bottle tilt at most        {:.1} deg, at the end {:.1} deg",
                    max_tilt.to_degrees(),
                    final_tilt.to_degrees()
                );
                if let Some((n, of)) = log.in_bowl {
                    outln!("  balls in the bowl          {n} of {of}");
                }
                if let Some(lead) = log.stream_lead_m {
                    outln!(
                        "  stream landed              {lead:.3} m beyond the mouth, the way it tipped"
                    );
                }
            }
            // A pour is judged in the physics: the balls it put in the bowl.
            if let (SkillArg::Pour, Some((n, of))) = (skill, log.in_bowl)
                && (n as f64) < POURED_FRACTION * of as f64
            {
                return Err(task_failed(format!(
                    "the pour put {n} of {of} balls in the bowl; at least {:.0} % must land there",
                    POURED_FRACTION * 100.0
                )));
            }
            Ok(0)
        }
    }
}

/// The fraction of the bottle's balls a pour must put in the bowl (as the pour task asks).
const POURED_FRACTION: f64 = 0.9;
