//! `robotd servo simulate|reach|experiment`: CRR's visual servoing tools: a free-flying camera
//! to tune gains, the TX-40 reaching an object in view, and the joint-limit experiment.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};

use clap::{Args, Subcommand, ValueEnum};
use robotd::plot::{Series, line_chart};
use robotd::robot::Architecture;
use robotd::visuomotor::InteractionScheme;
use robotd::visuomotor::free_flying::{Iteration, simulate_logged, square};

use super::{ConfigArgs, Context, EXIT_TASK_FAILED, Failure, bad_input, finite, task_failed};

/// Arguments of `robotd servo`.
#[derive(Debug, Args)]
pub struct ServoArgs {
    #[command(subcommand)]
    pub command: ServoCommand,
}

/// The subcommands of `robotd servo`.
#[derive(Debug, Subcommand)]
pub enum ServoCommand {
    /// A free-flying camera servoed on a planar target (CRR eq. 2.4): the tool to tune gains.
    #[command(
        after_help = "Example (the classic four-point case):\n  robotd servo simulate --start 0.15,-0.1,1,0.1745,-0.1745,0.8727 \\\n    --goal 0,0,0.75,0,0,0 --points square:0.2 --lambda 0.5 --dt 0.04 --iterations 300 --csv ibvs.csv --plot ibvs.png"
    )]
    Simulate(SimulateArgs),
    /// The TX-40 servos onto an object presented in view (CRR's reaching, 66 Hz).
    Reach(ReachArgs),
    /// The visuomotor experiments on the simulated TX-40.
    Experiment {
        #[command(subcommand)]
        command: ExperimentCommand,
    },
}

/// Arguments of `robotd servo simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// The target's pose in the camera frame at the start: tx,ty,tz,rx,ry,rz (m; rotation
    /// vector, rad).
    #[arg(long, value_name = "TX,TY,TZ,RX,RY,RZ", value_delimiter = ',', allow_hyphen_values = true, value_parser = finite, required = true)]
    pub start: Vec<f64>,
    /// The desired pose of the target in the camera frame.
    #[arg(long, value_name = "TX,TY,TZ,RX,RY,RZ", value_delimiter = ',', allow_hyphen_values = true, value_parser = finite, required = true)]
    pub goal: Vec<f64>,
    /// square:SIDE, or a CSV file of x,y,z points in the target frame.
    #[arg(long, default_value = "square:0.2")]
    pub points: String,
    /// Gain lambda (> 0).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub lambda: f64,
    /// Where the interaction matrix is evaluated.
    #[arg(long, value_enum, default_value_t = SchemeArg::Current)]
    pub interaction: SchemeArg,
    /// Integration step (s): the velocity is held as a constant twist over it.
    #[arg(long, default_value_t = 0.04, allow_negative_numbers = true)]
    pub dt: f64,
    /// Iterations (1 to 1,000,000).
    #[arg(long, default_value_t = 200, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1_000_000))]
    pub iterations: usize,
    /// Write iter, err_sq, vx, vy, vz, wx, wy, wz per iteration.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
    /// Write a PNG plot of the velocities and the error.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

/// Arguments of `robotd servo reach`.
#[derive(Debug, Args)]
pub struct ReachArgs {
    /// The arm (default: the robot of the crr pipeline).
    #[arg(long)]
    pub robot: Option<String>,
    /// Seed of the object's placement and turn.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// vs: servo only; vsi: also camera frames with the features drawn; vsl: also CSV logs;
    /// vsil: both.
    #[arg(long, value_enum, default_value_t = ModeArg::Vs)]
    pub mode: ModeArg,
    /// Where vsi/vsl/vsil write.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Gain lambda (default: [visuomotor] lambda).
    #[arg(long, allow_negative_numbers = true)]
    pub lambda: Option<f64>,
    /// Simulated seconds.
    #[arg(long, default_value_t = 6.0, allow_negative_numbers = true)]
    pub duration: f64,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The visuomotor experiments.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// CRR Figs. 2.9-2.11: the TX-40 at q = (0, 90, -90, 0, 0, 0) deg, the object rotated -10 deg
    /// about the camera's z axis, q6 limited to +-5 deg; servoed without and with joint-limit
    /// avoidance.
    JointLimits(JointLimitsArgs),
}

/// Arguments of `robotd servo experiment joint-limits`.
#[derive(Debug, Args)]
pub struct JointLimitsArgs {
    /// The arm (default: the robot of the crr pipeline).
    #[arg(long)]
    pub robot: Option<String>,
    /// Write CSV logs and PNG plots of both runs here.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
    /// Activation margin rho (eqs. 2.13-2.14), in (0, 0.5] (default: [visuomotor] rho).
    #[arg(long, allow_negative_numbers = true)]
    pub rho: Option<f64>,
    /// Amplitude beta of the secondary task, eq. 2.15 (default: [visuomotor] beta).
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f64>,
    /// Gain lambda.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub lambda: f64,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// CRR's visuomotor modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// Visual servoing only.
    Vs,
    /// Plus camera frames with the current and desired features.
    Vsi,
    /// Plus CSV logs.
    Vsl,
    /// Both.
    Vsil,
}

/// Where the interaction matrix is evaluated.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SchemeArg {
    /// L_e at the current features.
    Current,
    /// L_e* at the desired features.
    Desired,
    /// (L_e + L_e*) / 2.
    Mean,
}

/// A pose from six numbers tx,ty,tz,rx,ry,rz (metres; rotation vector theta u in radians).
fn pose(v: &[f64], what: &str) -> Result<Isometry3<f64>, Failure> {
    match v {
        &[tx, ty, tz, rx, ry, rz] => Ok(Isometry3::new(
            Vector3::new(tx, ty, tz),
            Vector3::new(rx, ry, rz),
        )),
        _ => Err(bad_input(format!(
            "{what}: expected six numbers tx,ty,tz,rx,ry,rz; got {}",
            v.len()
        ))),
    }
}

/// `--points`: "square:SIDE" or a CSV file of x,y,z per line (target frame, metres).
fn parse_points(s: &str) -> Result<Vec<Point3<f64>>, Failure> {
    if let Some(side) = s.strip_prefix("square:") {
        let side: f64 = side
            .parse()
            .map_err(|_| bad_input(format!("--points {s}: the side must be a number of metres")))?;
        if !(side.is_finite() && side > 0.0) {
            return Err(bad_input(format!(
                "--points {s}: the side must be positive"
            )));
        }
        return Ok(square(side));
    }
    let text = robotd::persist::read_text(std::path::Path::new(s))
        .map_err(|e| bad_input(format!("--points {s}: {e}")))?;
    let mut pts = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|t| t.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad_input(format!("{s}:{}: expected x,y,z", i + 1)))?;
        if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
            return Err(bad_input(format!(
                "{s}:{}: expected three finite numbers x,y,z",
                i + 1
            )));
        }
        pts.push(Point3::new(v[0], v[1], v[2]));
    }
    if pts.is_empty() {
        return Err(bad_input(format!("{s}: no points")));
    }
    Ok(pts)
}

fn write_csv(path: &Path, log: &[Iteration]) -> Result<(), Failure> {
    let mut out = String::from("iter,err_sq,vx,vy,vz,wx,wy,wz\n");
    for it in log {
        let v = it.velocity;
        out.push_str(&format!(
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{:e}\n",
            it.iter, it.err_sq, v[0], v[1], v[2], v[3], v[4], v[5]
        ));
    }
    robotd::persist::write_atomic(path, out.as_bytes())
        .map_err(|e| bad_input(format!("--csv {}: {e}", path.display())))
}

fn write_plot(path: &Path, log: &[Iteration]) -> Result<(), Failure> {
    let names = ["vx", "vy", "vz", "wx", "wy", "wz"];
    let mut series: Vec<Series> = names
        .iter()
        .enumerate()
        .map(|(k, n)| Series {
            label: n,
            points: log
                .iter()
                .map(|it| (it.iter as f64, it.velocity[k]))
                .collect(),
        })
        .collect();
    series.push(Series {
        label: "|e|",
        points: log
            .iter()
            .map(|it| (it.iter as f64, it.err_sq.sqrt()))
            .collect(),
    });
    line_chart(
        path,
        "IBVS: camera velocity and feature error",
        "iteration",
        "m/s, rad/s; |e|",
        &series,
    )
    .map_err(bad_input)
}

/// Runs `robotd servo`.
pub fn run(ctx: &Context, a: &ServoArgs) -> Result<u8, Failure> {
    match &a.command {
        ServoCommand::Simulate(s) => simulate(s),
        ServoCommand::Reach(r) => reach(ctx, r),
        ServoCommand::Experiment {
            command: ExperimentCommand::JointLimits(j),
        } => joint_limit_experiment(ctx, j),
    }
}

/// Runs the free-flying simulation and writes what was asked.
fn simulate(a: &SimulateArgs) -> Result<u8, Failure> {
    let start = pose(&a.start, "--start")?;
    let goal = pose(&a.goal, "--goal")?;
    let points = parse_points(&a.points)?;
    let scheme = match a.interaction {
        SchemeArg::Current => InteractionScheme::Current,
        SchemeArg::Desired => InteractionScheme::Desired,
        SchemeArg::Mean => InteractionScheme::Mean,
    };
    if !(a.lambda.is_finite() && a.lambda > 0.0) {
        return Err(bad_input(format!(
            "--lambda {}: the gain must be positive",
            a.lambda
        )));
    }
    if !(a.dt.is_finite() && a.dt > 0.0) {
        return Err(bad_input(format!(
            "--dt {}: must be a positive number of seconds",
            a.dt
        )));
    }
    if a.iterations == 0 {
        return Err(bad_input("--iterations: at least 1"));
    }
    let (log, stopped) =
        simulate_logged(start, goal, &points, a.lambda, scheme, a.dt, a.iterations)
            .map_err(|e| bad_input(format!("at the start or goal: {e}")))?;
    if let Some(p) = &a.csv {
        write_csv(p, &log)?;
    }
    if let Some(p) = &a.plot {
        write_plot(p, &log)?;
    }
    let (first, last) = (
        log.first().map_or(0.0, |i| i.err_sq),
        log.last().map_or(0.0, |i| i.err_sq),
    );
    let monotonic = log.windows(2).all(|w| w[1].err_sq <= w[0].err_sq);
    if a.json {
        outln!(
            "{}",
            serde_json::json!({
                "iterations": log.len(),
                "err_sq_first": first,
                "err_sq_last": last,
                "monotonic": monotonic,
                "stopped": stopped.as_ref().map(|e| e.to_string()),
            })
        );
    } else {
        outln!(
            "{} iterations: squared feature error {:.3e} -> {:.3e} ({}decreasing at every step)",
            log.len(),
            first,
            last,
            if monotonic { "" } else { "not " }
        );
        if let Some(e) = &stopped {
            outln!("stopped safely at iteration {}: {e}", log.len());
        }
    }
    Ok(if stopped.is_some() {
        EXIT_TASK_FAILED
    } else {
        0
    })
}

/// `robotd servo experiment joint-limits`: CRR's Figs. 2.9-2.11, with and without the
/// secondary task; CSV logs and PNG plots into `report`.
fn joint_limit_experiment(ctx: &Context, a: &JointLimitsArgs) -> Result<u8, Failure> {
    let config = &a.cfg.load()?;
    let (report, lambda, json) = (a.report.as_deref(), a.lambda, a.json);
    let rho = a.rho.unwrap_or(config.visuomotor.rho);
    let beta = a.beta.unwrap_or(config.visuomotor.beta);
    use robotd::crr::servo::{ServoSettings, Vision, joint_limit_setup, run_until};
    robotd::run::builtin::announce("servo experiment", "joint-limits");
    if !(rho > 0.0
        && rho <= 0.5
        && beta.is_finite()
        && beta > 0.0
        && lambda.is_finite()
        && lambda > 0.0)
    {
        return Err(bad_input(format!(
            "--rho {rho} --beta {beta} --lambda {lambda}: rho in (0, 0.5], beta and lambda positive"
        )));
    }
    let spec = ctx.robot(a.robot.as_deref(), Architecture::Crr)?;
    let (spec, q0, points, desired) = joint_limit_setup(&spec, -10.0, 5.0);
    // A signal ends the run under way; what was done is reported.
    let interrupt = super::interrupt()?;
    let mut results = Vec::new();
    for (name, secondary) in [
        ("without-secondary", None),
        ("with-secondary", Some((rho, beta))),
    ] {
        if interrupt.signal().is_some() {
            break;
        }
        let settings = ServoSettings {
            lambda,
            scheme: InteractionScheme::Current,
            joint_limits: secondary,
            duration_s: 12.0,
        };
        let out = run_until(
            &spec,
            config,
            &q0,
            &Vision::Projected(points.clone()),
            &desired,
            &settings,
            &interrupt,
        )
        .map_err(bad_input)?;
        if let Some(dir) = report {
            write_servo_csv(&dir.join(format!("{name}.csv")), &out.log)?;
            let joints: Vec<Series> = (0..6)
                .map(|k| Series {
                    label: ["q1", "q2", "q3", "q4", "q5", "q6"][k],
                    points: out
                        .log
                        .iter()
                        .map(|r| (r.t, (r.q[k] - q0[k]).to_degrees()))
                        .collect(),
                })
                .collect();
            line_chart(
                &dir.join(format!("{name}-joints.png")),
                &format!("TX-40 joints, {name} (q - q0)"),
                "t (s)",
                "degrees",
                &joints,
            )
            .map_err(bad_input)?;
            let errors: Vec<Series> = (0..4)
                .map(|k| Series {
                    label: ["e1 (x1)", "e2 (y1)", "e3 (x2)", "e4 (y2)"][k],
                    points: out.log.iter().map(|r| (r.t, r.error[k])).collect(),
                })
                .collect();
            line_chart(
                &dir.join(format!("{name}-error.png")),
                &format!("feature error, {name}"),
                "t (s)",
                "normalised image units",
                &errors,
            )
            .map_err(bad_input)?;
        }
        let q6_max = out
            .log
            .iter()
            .map(|r| r.q[5].abs())
            .fold(0.0, f64::max)
            .to_degrees();
        let first: f64 = out
            .log
            .first()
            .map_or(0.0, |r| r.error.iter().map(|e| e * e).sum());
        results.push(serde_json::json!({
            "run": name,
            "err_sq_first": first,
            "err_sq_final": out.final_err_sq(),
            "q6_max_abs_deg": q6_max,
            "stopped": out.stopped.as_ref().map(|e| e.to_string()),
        }));
    }
    if json {
        outln!("{}", serde_json::json!({ "runs": results }));
    } else {
        for r in &results {
            outln!(
                "{:<18} squared feature error {:.3e} -> {:.3e}, |q6| at most {:.2} deg (limit 5)",
                r["run"].as_str().unwrap_or(""),
                r["err_sq_first"].as_f64().unwrap_or(f64::NAN),
                r["err_sq_final"].as_f64().unwrap_or(f64::NAN),
                r["q6_max_abs_deg"].as_f64().unwrap_or(f64::NAN)
            );
        }
        if let Some(dir) = report {
            outln!("CSV logs and PNG plots in {}", dir.display());
        }
    }
    if let Some(sig) = interrupt.signal() {
        let what = format!(
            "after {} of 2 runs, the last cut short (its log and plots are of what it did)",
            results.len()
        );
        return Ok(super::stopped_by("servo experiment", sig, &what));
    }
    Ok(0)
}

/// Writes a TX-40 servo log (CRR's VSL content): t, q1..q6, qd1..qd6, e1..e4, camera velocity.
fn write_servo_csv(path: &Path, log: &[robotd::crr::servo::ServoRow]) -> Result<(), Failure> {
    let mut csv =
        String::from("t,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6,e1,e2,e3,e4,vx,vy,vz,wx,wy,wz\n");
    for r in log {
        let row: Vec<String> = std::iter::once(r.t)
            .chain(r.q.iter().copied())
            .chain(r.qd.iter().copied())
            .chain(r.error.iter().copied())
            .chain(r.camera_velocity.iter().copied())
            .map(|v| format!("{v:e}"))
            .collect();
        csv.push_str(&row.join(","));
        csv.push('\n');
    }
    robotd::persist::write_atomic(path, csv.as_bytes())
        .map_err(|e| bad_input(format!("{}: {e}", path.display())))
}

/// `robotd servo reach`: the TX-40 servos onto an object presented in view (placed by the seed).
fn reach(ctx: &Context, a: &ReachArgs) -> Result<u8, Failure> {
    let config = &a.cfg.load()?;
    let (seed, mode, report, duration_s, json) =
        (a.seed, a.mode, a.report.as_deref(), a.duration, a.json);
    let lambda = a.lambda.unwrap_or(config.visuomotor.lambda);
    use robotd::crr::servo::{ServoSettings, Vision, reach_setup, run_until};
    robotd::run::builtin::announce("servo reach", "reach");
    if !(lambda.is_finite() && lambda > 0.0) {
        return Err(bad_input(format!(
            "--lambda {lambda}: the gain must be positive"
        )));
    }
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 600.0) {
        return Err(bad_input(format!("--duration {duration_s}: 0 to 600 s")));
    }
    let images = matches!(mode, ModeArg::Vsi | ModeArg::Vsil);
    let logs = matches!(mode, ModeArg::Vsl | ModeArg::Vsil);
    if (images || logs) && report.is_none() {
        return Err(bad_input(
            "--mode vsi, vsl and vsil write files: give --report DIR",
        ));
    }
    let spec = ctx.robot(a.robot.as_deref(), Architecture::Crr)?;
    let mut r = reach_setup(&spec, config, seed, config.visuomotor.binning).map_err(task_failed)?;
    if images && let Vision::Eye { keep_every, .. } = &mut r.vision {
        *keep_every = Some(10);
    }
    let desired = r.desired.clone();
    if let Some(dir) = report {
        std::fs::create_dir_all(dir)
            .map_err(|e| bad_input(format!("cannot create {}: {e}", dir.display())))?;
    }
    let settings = ServoSettings {
        lambda,
        scheme: InteractionScheme::Current,
        joint_limits: None,
        duration_s,
    };
    // Ctrl-C, SIGTERM or SIGHUP end the reach early; what it did is written and reported.
    let interrupt = super::interrupt()?;
    let out = run_until(
        &spec, config, &r.q0, &r.vision, &desired, &settings, &interrupt,
    )
    .map_err(|e| Failure {
        code: EXIT_TASK_FAILED,
        message: format!("the reach could not run: {e}"),
    })?;
    if let Some(dir) = report {
        if logs {
            write_servo_csv(&dir.join("reach.csv"), &out.log)?;
        }
        if images {
            // The eye's own frames, with the current (red) and desired (green) features.
            let k = robotd::msg::Intrinsics::of(&spec.camera).binned(config.visuomotor.binning);
            let px = |x: f64, y: f64| [k.fx * x + k.cx, k.fy * y + k.cy];
            let want: Vec<[f64; 2]> = desired.iter().map(|d| px(d.x, d.y)).collect();
            for f in &out.frames {
                let p = dir.join(format!("frame-{:05}.png", f.iteration));
                let now: Vec<[f64; 2]> = f
                    .found
                    .as_ref()
                    .map(|c| c.points_px.to_vec())
                    .unwrap_or_default();
                let caption = format!(
                    "t = {:.2} s  red: current  green: desired",
                    f.iteration as f64 * config.schedule.servo_period_us as f64 * 1e-6
                );
                robotd::perception::frame_io::save_features(&f.rgb, &k, &now, &want, &caption, &p)
                    .map_err(bad_input)?;
            }
        }
    }
    let first: f64 = out
        .log
        .first()
        .map_or(0.0, |r| r.error.iter().map(|e| e * e).sum());
    let last = out.final_err_sq();
    let tol = config.visuomotor.tolerance_px;
    let reached = out.reached(spec.camera.fx, tol);
    let rms = out.final_rms_px(spec.camera.fx);
    if json {
        outln!(
            "{}",
            serde_json::json!({
                "reached": reached,
                "iterations": out.log.len(),
                "err_sq_first": first,
                "err_sq_final": last,
                "rms_error_px": rms,
                "tolerance_px": tol,
                "stopped": out.stopped.as_ref().map(|e| e.to_string()),
            })
        );
    } else {
        outln!(
            "{} after {} servo iterations (66 Hz): squared feature error {:.3e} -> {:.3e} \
             (RMS {:.2} px, tolerance {} px)",
            if reached { "reached" } else { "not reached" },
            out.log.len(),
            first,
            last,
            rms,
            tol
        );
        if let Some(e) = &out.stopped {
            outln!("stopped safely: {e}");
        }
    }
    if let Some(sig) = out.signal {
        let what = format!("after {} iterations", out.log.len());
        return Ok(super::stopped_by("servo reach", sig, &what));
    }
    Ok(if reached { 0 } else { EXIT_TASK_FAILED })
}
