//! `robotd dataset`: the CNN's training crops, labelled objects cut from seeded, rendered
//! table-top scenes.

use std::path::PathBuf;

use clap::Args;
use robotd::ioa::dataset;
use robotd::robot::Architecture;

use super::{Context, Failure, bad_input, print_json, task_failed};

/// Arguments of `robotd dataset`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  robotd dataset --out data/cnn --scenes 6000 --seed 1\n  \
    python3 scripts/train_cnn.py --data data/cnn --out models/object-cnn.onnx --seed 1\n\n\
    Renders seeded table-top scenes through Mybot-KSR's head camera (gaze, lighting and sensor \
    noise varied), segments them with the table-top perception and writes each object's \
    labelled 5x32x32 crop (RGB, relative depth, mask) to inputs.npy, labels.npy and \
    classes.json. Datasets of different seeds share no scene."
)]
pub struct DatasetArgs {
    /// Directory to write into (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Scenes to render.
    #[arg(long, default_value_t = 6000)]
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
    let summary = dataset::write_dataset(&spec, &a.out, a.scenes, a.seed, |i| {
        if i % every == 0 || i == a.scenes {
            eprintln!("rendered {i}/{} scenes", a.scenes);
        }
    })
    .map_err(task_failed)?;
    if a.json {
        print_json(&summary);
    } else {
        println!(
            "{} crops from {} scenes in {}",
            summary.crops,
            summary.scenes,
            a.out.display()
        );
        for (c, n) in &summary.per_class {
            println!("  {c:<14} {n}");
        }
    }
    Ok(0)
}
