//! `robotd walk`: the approach behaviour's walking pattern, and Mybot-KSR walking it in the
//! simulation.

use std::path::PathBuf;

use clap::Args;
use robotd::ioa::approach;
use robotd::motion::walking::Gait;
use robotd::robot::Architecture;

use super::{ConfigArgs, Context, Failure, bad_input, finite};

/// Arguments of `robotd walk`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  robotd walk --to 1.5 --change-at 3:0.12:1.0 --csv walk.csv\n\n\
    Mybot-KSR walks straight ahead to stand with both feet --to metres from where it started. \
    The pattern: footsteps, the ZMP reference through them, the CoM by ZMP preview control \
    (Kajita et al. 2003), swing feet; the legs by IK, through the Hardware trait. The pelvis is \
    posed kinematically under the planned CoM (see docs/simulated.md). Exit 1 when the ZMP leaves the \
    support polygon (a walk that would fall)."
)]
pub struct WalkArgs {
    /// Distance to walk (m).
    #[arg(long, allow_negative_numbers = true)]
    pub to: f64,
    /// Longest step (m).
    #[arg(long, default_value_t = 0.2)]
    pub step_length: f64,
    /// Step period (s).
    #[arg(long, default_value_t = 0.8)]
    pub period: f64,
    /// Change the gait while walking: T:LENGTH:PERIOD (s, m, s).
    #[arg(long, value_name = "T:LEN:PERIOD", value_delimiter = ':', value_parser = finite)]
    pub change_at: Option<Vec<f64>>,
    /// Write the samples (t, CoM, ZMP, ZMP reference, feet) as CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// The robot that walks (default: the robot of the ioa pipeline).
    #[arg(long)]
    pub robot: Option<String>,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd walk`.
pub fn run(ctx: &Context, a: &WalkArgs) -> Result<u8, Failure> {
    let config = &a.cfg.load()?;
    let spec = ctx.robot(a.robot.as_deref(), Architecture::Ioa)?;
    robotd::run::builtin::announce("walk", "controller");
    let gait = Gait {
        step_length: a.step_length,
        period: a.period,
        ..Gait::default()
    };
    let change = match a.change_at.as_deref() {
        None => None,
        Some(&[t, ..]) if !(t.is_finite() && t >= 0.0) => {
            return Err(bad_input(format!(
                "--change-at {t}:...: the time of the change must be a number of seconds, at \
                 least 0"
            )));
        }
        Some(&[t, step_length, period]) => Some((
            t,
            Gait {
                step_length,
                period,
                ..gait
            },
        )),
        Some(v) => {
            return Err(bad_input(format!(
                "--change-at needs T:LENGTH:PERIOD, three numbers; got {}",
                v.len()
            )));
        }
    };
    let log = approach::walk(&spec, config, a.to, gait, change).map_err(bad_input)?;
    let pattern =
        robotd::motion::walking::WalkingPattern::new(a.to, gait, 0.78, 0.01).map_err(bad_input)?;
    let margin = log
        .samples
        .iter()
        .map(|s| pattern.support_margin(s, s.zmp))
        .fold(f64::INFINITY, f64::min);
    if let Some(p) = &a.csv {
        let mut text = String::from(
            "t,com_x,com_y,zmp_x,zmp_y,zmp_ref_x,zmp_ref_y,left_x,left_y,left_z,right_x,right_y,right_z\n",
        );
        for (s, f) in log.samples.iter().zip(&log.feet) {
            text.push_str(&format!(
                "{:.3},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5}\n",
                s.t,
                s.com[0],
                s.com[1],
                s.zmp[0],
                s.zmp[1],
                s.zmp_ref[0],
                s.zmp_ref[1],
                f[0][0],
                f[0][1],
                f[0][2],
                f[1][0],
                f[1][1],
                f[1][2]
            ));
        }
        robotd::persist::write_atomic(p, text.as_bytes())
            .map_err(|e| bad_input(format!("{}: cannot write: {e}", p.display())))?;
    }
    let end = log.feet.last().copied().unwrap_or([[0.0; 3]; 2]);
    let mid = (end[0][0] + end[1][0]) / 2.0;
    let t_end = log.samples.last().map_or(0.0, |s| s.t);
    if a.json {
        outln!(
            "{}",
            serde_json::json!({
                "distance_m": a.to,
                "feet_end_x_m": mid,
                "stop_error_m": (mid - a.to).abs(),
                "duration_s": t_end,
                "min_zmp_margin_m": margin,
                "worst_leg_ik_m": log.worst_ik_m,
            })
        );
    } else {
        outln!("walked to {mid:.3} m (asked {:.3}) in {t_end:.1} s", a.to);
        if margin >= 0.0 {
            outln!(
                "  ZMP inside the support polygon by at least {:.1} mm",
                margin * 1e3
            );
        }
    }
    // A ZMP outside the support polygon is a walk that would have fallen.
    if margin.is_nan() || margin < 0.0 {
        return Err(super::task_failed(format!(
            "the ZMP left the support polygon by {:.1} mm: this walk would fall",
            -margin * 1e3
        )));
    }
    Ok(0)
}
