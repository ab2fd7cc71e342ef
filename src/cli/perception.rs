//! `robotd dataset` (the CNN's training crops), `robotd perceive` (iOA perception on a recorded
//! RGB-D frame) and `robotd hear` (CRR's spoken cues from a WAV file).

use std::path::PathBuf;

use clap::Args;
use robotd::config::Config;
use robotd::ioa::dataset;
use robotd::paths::DataRoot;
use robotd::perception::cnn::Classifier;
use robotd::perception::frame_io::{self, Annotation};
use robotd::perception::recognize::{RecognizeError, recognize};
use robotd::perception::{SegmentSettings, speech};

use super::{Failure, bad_input};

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
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd dataset`.
pub fn dataset(data: &DataRoot, a: &DatasetArgs) -> Result<(), Failure> {
    if a.scenes == 0 {
        return Err(bad_input("--scenes must be at least 1"));
    }
    if a.seed >= 1 << 32 {
        return Err(bad_input("--seed must be below 2^32"));
    }
    let spec = robotd::robot::load_robot(&data.robots(), "mybot-ksr").map_err(bad_input)?;
    let every = (a.scenes / 20).max(1);
    let summary = dataset::write_dataset(&spec, &a.out, a.scenes, a.seed, |i| {
        if i % every == 0 || i == a.scenes {
            eprintln!("rendered {i}/{} scenes", a.scenes);
        }
    })
    .map_err(|e| Failure {
        code: super::EXIT_TASK_FAILED,
        message: e.to_string(),
    })?;
    if a.json {
        println!("{}", serde_json::to_string(&summary).map_err(bad_input)?);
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
    Ok(())
}

/// Arguments of `robotd perceive`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  robotd perceive --rgb frame.png --depth frame-depth.png \
    --intrinsics 525,525,319.5,239.5 --annotate seen.png\n\n\
    Runs iOA's perception on a recorded frame: the table plane by RANSAC, the objects above it \
    by Euclidean clustering (centroid, oriented box, image region), each object's class by the \
    CNN ([perception.cnn] model, through OpenCV's DNN module). The depth image is a 16-bit PNG \
    in millimetres, 0 where there is no return. Exit 2 on bad input, 1 when no table is found."
)]
pub struct PerceiveArgs {
    /// Colour image (PNG or any format OpenCV reads).
    #[arg(long, value_name = "FILE")]
    pub rgb: PathBuf,
    /// Depth image: 16-bit single-channel PNG, millimetres.
    #[arg(long, value_name = "FILE")]
    pub depth: PathBuf,
    /// Pinhole intrinsics fx,fy,cx,cy (px).
    #[arg(long, value_name = "FX,FY,CX,CY")]
    pub intrinsics: String,
    /// The CNN model (default: [perception.cnn] model).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Write the colour image with each object's box and label drawn.
    #[arg(long, value_name = "OUT.png")]
    pub annotate: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The CNN model path: `--model`, else the config's, relative to the data root.
fn model_path(data: &DataRoot, config: &Config, arg: &Option<PathBuf>) -> PathBuf {
    arg.clone().unwrap_or_else(|| {
        let p = &config.perception.cnn.model;
        if p.is_absolute() {
            p.clone()
        } else {
            data.path().join(p)
        }
    })
}

/// Runs `robotd perceive`.
pub fn perceive(data: &DataRoot, config: &Config, a: &PerceiveArgs) -> Result<(), Failure> {
    let k: Vec<f64> = a
        .intrinsics
        .split(',')
        .map(|x| x.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect::<Option<_>>()
        .filter(|v: &Vec<f64>| v.len() == 4 && v[0] > 0.0 && v[1] > 0.0)
        .ok_or_else(|| {
            bad_input(format!(
                "--intrinsics '{}' is not fx,fy,cx,cy (four numbers, fx and fy positive)",
                a.intrinsics
            ))
        })?;
    let frame =
        frame_io::load_frame(&a.rgb, &a.depth, [k[0], k[1], k[2], k[3]]).map_err(bad_input)?;
    let mut classifier =
        Classifier::load(&model_path(data, config, &a.model)).map_err(bad_input)?;
    let found = match recognize(&frame, &SegmentSettings::default(), &mut classifier) {
        Ok(f) => f,
        Err(RecognizeError::Segment(e)) => {
            return Err(Failure {
                code: super::EXIT_TASK_FAILED,
                message: e.to_string(),
            });
        }
        Err(e) => return Err(bad_input(e)),
    };
    if let Some(out) = &a.annotate {
        let boxes: Vec<Annotation> = found
            .objects
            .iter()
            .map(|o| Annotation {
                region: o.object.region,
                label: format!("{} {:.2}", o.class, o.score),
            })
            .collect();
        frame_io::save_annotated(&frame, &boxes, out).map_err(bad_input)?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&found).map_err(bad_input)?);
        return Ok(());
    }
    let n = found.plane.n();
    println!(
        "table plane: normal ({:.3}, {:.3}, {:.3}), d {:.3} m",
        n.x, n.y, n.z, found.plane.d
    );
    println!("{} object(s):", found.objects.len());
    for o in &found.objects {
        let c = o.object.centroid;
        let r = o.object.region;
        let h = o.object.box_half_extents;
        println!(
            "  {:<14} {:.2}  centroid ({:.3}, {:.3}, {:.3}) m  box {:.0}x{:.0}x{:.0} mm  \
             pixels {}..{} x {}..{}",
            o.class,
            o.score,
            c[0],
            c[1],
            c[2],
            h[0] * 2e3,
            h[1] * 2e3,
            h[2] * 2e3,
            r[0],
            r[2],
            r[1],
            r[3]
        );
    }
    println!(
        "stages: plane and clusters {:.1} ms, CNN {:.1} ms",
        found.timings.segment_ms, found.timings.classify_ms
    );
    Ok(())
}

/// Arguments of `robotd hear`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  espeak-ng -w cue.wav go && sox cue.wav -r 16000 -c 1 go.wav\n  \
    robotd hear --wav go.wav\n\n\
    Recognises one of CRR's cue words ([perception.speech] cues) in a 16 kHz WAV file with \
    pocketsphinx and a JSGF grammar of the cues. Several channels are averaged; another sample \
    rate is refused with the sox command that converts it. Exit 1 when no cue is heard."
)]
pub struct HearArgs {
    /// The audio (WAV, 16 kHz).
    #[arg(long, value_name = "FILE")]
    pub wav: PathBuf,
    /// Print JSON (the cue and its score).
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd hear`.
pub fn hear(config: &Config, a: &HearArgs) -> Result<(), Failure> {
    let samples = speech::read_wav(&a.wav).map_err(bad_input)?;
    let rec = speech::Recognizer::new(&config.perception.speech).map_err(bad_input)?;
    let heard = rec.recognize(&samples).map_err(|e| Failure {
        code: super::EXIT_TASK_FAILED,
        message: e.to_string(),
    })?;
    match heard {
        Some(h) if a.json => println!("{}", serde_json::to_string(&h).expect("a cue serialises")),
        Some(h) => println!("{}", h.cue),
        None => {
            return Err(Failure {
                code: super::EXIT_TASK_FAILED,
                message: format!("no cue heard in {}", a.wav.display()),
            });
        }
    }
    Ok(())
}
