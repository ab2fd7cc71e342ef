//! `robotd dataset`: the CNN's training crops, labelled objects cut from seeded, rendered
//! table-top scenes; and, with `--calibrate`, the fitting of a trained CNN's unknown-object
//! detector on crops of scenes it was not trained on.

use std::path::PathBuf;

use clap::Args;
use robotd::ioa::dataset;
use robotd::robot::Architecture;

use super::{Context, Failure, bad_input, print_json, task_failed};

/// Arguments of `robotd dataset`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  robotd dataset --out data/cnn --scenes 6000 --seed 1\n  \
    python3 scripts/train_cnn.py --data data/cnn --out models/object-cnn.onnx --seed 1\n  \
    robotd dataset --calibrate models/object-cnn.onnx --scenes 2000 --seed 2\n\n\
    Renders seeded table-top scenes through Mybot-KSR's head camera (gaze, lighting and sensor \
    noise varied), segments them with the table-top perception and writes each object's \
    labelled 5x32x32 crop (RGB, relative depth, mask) to inputs.npy, labels.npy and \
    classes.json. Datasets of different seeds share no scene.\n\n\
    With --calibrate MODEL, it writes nothing but MODEL's unknown-object detector, \
    MODEL.openset.json: the class means and shared covariance of the network's penultimate \
    features on the crops of the scenes (a seed the model was not trained on), and the novelty \
    threshold that 99.5 % of them fall within. Objects beyond it are reported as 'unknown'."
)]
pub struct DatasetArgs {
    /// Directory to write into (created if missing).
    #[arg(long, value_name = "DIR", required_unless_present = "calibrate")]
    pub out: Option<PathBuf>,
    /// Instead of writing a dataset, fit the unknown-object detector of this ONNX model and
    /// write it beside the model (MODEL.openset.json).
    #[arg(long, value_name = "MODEL", conflicts_with = "out")]
    pub calibrate: Option<PathBuf>,
    /// With --calibrate: the network layer whose output is the feature (default: the last ReLU).
    #[arg(long, value_name = "NAME", requires = "calibrate")]
    pub layer: Option<String>,
    /// Scenes to render (at most 1,000,000).
    #[arg(long, default_value_t = 6000, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub scenes: u64,
    /// Dataset seed (scene i is drawn with seed * 2^32 + i).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The robot whose head camera renders (default: the robot of the ioa pipeline).
    #[arg(long)]
    pub robot: Option<String>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd dataset`.
pub fn run(ctx: &Context, a: &DatasetArgs) -> Result<u8, Failure> {
    if a.scenes == 0 {
        return Err(bad_input("--scenes must be at least 1"));
    }
    if a.seed >= 1 << 32 {
        return Err(bad_input("--seed must be below 2^32"));
    }
    let spec = ctx.robot(a.robot.as_deref(), Architecture::Ioa)?;
    let every = (a.scenes / 20).max(1);
    let interrupt = super::interrupt()?;
    // Ctrl-C, SIGTERM or SIGHUP: stop after the scene being rendered.
    let progress = |i: u64| {
        if i.is_multiple_of(every) || i == a.scenes {
            eprintln!("rendered {i}/{} scenes", a.scenes);
        }
        match interrupt.signal() {
            Some(_) => std::ops::ControlFlow::Break(()),
            None => std::ops::ControlFlow::Continue(()),
        }
    };
    let out = match (&a.calibrate, &a.out) {
        (Some(model), _) => {
            return match calibrate(&spec, model, a, progress) {
                Err(e) => match interrupt.signal() {
                    Some(sig) => Ok(super::stopped_by(
                        "dataset",
                        sig,
                        "before every scene was rendered; the detector was not written",
                    )),
                    None => Err(e),
                },
                r => r,
            };
        }
        (None, Some(out)) => out,
        (None, None) => return Err(bad_input("give --out DIR, or --calibrate MODEL")),
    };
    let summary =
        dataset::write_dataset(&spec, out, a.scenes, a.seed, progress).map_err(|e| match e {
            dataset::DatasetError::Io(..) => bad_input(e),
            e => task_failed(e),
        })?;
    if a.json {
        print_json(&summary)?;
    } else {
        outln!(
            "{} crops from {} scenes in {}",
            summary.crops,
            summary.scenes,
            out.display()
        );
        for (c, n) in &summary.per_class {
            outln!("  {c:<14} {n}");
        }
    }
    if let Some(sig) = interrupt.signal() {
        let what = format!(
            "after {} of {} scenes; those are written",
            summary.scenes, a.scenes
        );
        return Ok(super::stopped_by("dataset", sig, &what));
    }
    Ok(0)
}

/// `robotd dataset --calibrate MODEL`.
fn calibrate(
    spec: &robotd::robot::RobotSpec,
    model: &std::path::Path,
    a: &DatasetArgs,
    progress: impl FnMut(u64) -> std::ops::ControlFlow<()>,
) -> Result<u8, Failure> {
    let summary =
        dataset::calibrate_open_set(spec, model, a.scenes, a.seed, a.layer.as_deref(), progress)
            .map_err(|e| match e {
                dataset::DatasetError::OpenCv(_) => task_failed(e),
                e => bad_input(e),
            })?;
    if a.json {
        print_json(&summary)?;
    } else {
        outln!(
            "unknown-object detector of {} written to {}: layer {} ({} features), {} crops \
             from {} scenes, novelty threshold {:.2}",
            model.display(),
            summary.path.display(),
            summary.layer,
            summary.dim,
            summary.crops,
            summary.scenes,
            summary.threshold
        );
    }
    Ok(0)
}
