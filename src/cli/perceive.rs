//! `robotd perceive`: iOA's perception (table plane, objects, CNN classes) on a recorded RGB-D
//! frame.

use std::path::PathBuf;

use clap::Args;
use robotd::config::Config;
use robotd::paths::DataRoot;
use robotd::perception::SegmentSettings;
use robotd::perception::cnn::Classifier;
use robotd::perception::frame_io::{self, Annotation};
use robotd::perception::recognize::{RecognizeError, recognize};

use super::{ConfigArgs, Context, EXIT_TASK_FAILED, Failure, bad_input, finite, print_json};

/// Arguments of `robotd perceive`.
#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  robotd perceive --rgb frame.png --depth frame-depth.png \
    --intrinsics 525,525,319.5,239.5 --annotate seen.png\n\n\
    Runs iOA's perception on a recorded frame: the table plane by RANSAC, the objects above it \
    by Euclidean clustering (centroid, oriented box, image region), each object's class by the \
    CNN ([perception.cnn] model, through OpenCV's DNN module), or 'unknown' when its novelty \
    (distance to the closest known class in the CNN's features) is beyond the model's \
    detector's threshold. The depth image is a 16-bit PNG \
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
    #[arg(long, value_name = "FX,FY,CX,CY", value_delimiter = ',', allow_hyphen_values = true, value_parser = finite, required = true)]
    pub intrinsics: Vec<f64>,
    /// The CNN model (default: [perception.cnn] model).
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Write the colour image with each object's box and label drawn.
    #[arg(long, value_name = "OUT.png")]
    pub annotate: Option<PathBuf>,
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The CNN model path: `--model`, else the config's, relative to the data root.
fn model_path(data: &DataRoot, config: &Config, arg: &Option<PathBuf>) -> PathBuf {
    arg.clone()
        .unwrap_or_else(|| config.perception.cnn.model_path(data.path()))
}

/// Runs `robotd perceive`.
pub fn run(ctx: &Context, a: &PerceiveArgs) -> Result<u8, Failure> {
    let (data, config) = (&ctx.data, &a.cfg.load()?);
    let k = &a.intrinsics;
    if k.len() != 4 || k[0] <= 0.0 || k[1] <= 0.0 {
        return Err(bad_input(format!(
            "--intrinsics {k:?} is not fx,fy,cx,cy (four numbers, fx and fy positive)"
        )));
    }
    let frame =
        frame_io::load_frame(&a.rgb, &a.depth, [k[0], k[1], k[2], k[3]]).map_err(bad_input)?;
    let mut classifier =
        Classifier::load(&model_path(data, config, &a.model)).map_err(bad_input)?;
    let found = match recognize(&frame, &SegmentSettings::default(), &mut classifier) {
        Ok(f) => f,
        Err(RecognizeError::Segment(e)) => {
            return Err(Failure {
                code: EXIT_TASK_FAILED,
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
                label: label(o),
            })
            .collect();
        frame_io::save_annotated(&frame, &boxes, out).map_err(bad_input)?;
    }
    if a.json {
        print_json(&found)?;
        return Ok(0);
    }
    let n = found.plane.n();
    outln!(
        "table plane: normal ({:.3}, {:.3}, {:.3}), d {:.3} m",
        n.x,
        n.y,
        n.z,
        found.plane.d
    );
    outln!("{} object(s):", found.objects.len());
    for o in &found.objects {
        let c = o.object.centroid;
        let r = o.object.region;
        let h = o.object.box_half_extents;
        outln!(
            "  {:<14} {:<4}  novelty {:.1}  centroid ({:.3}, {:.3}, {:.3}) m  box \
             {:.0}x{:.0}x{:.0} mm  pixels {}..{} x {}..{}",
            o.class,
            if o.class == o.nearest {
                format!("{:.2}", o.score)
            } else {
                format!("(nearest {})", o.nearest)
            },
            o.novelty,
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
    outln!(
        "stages: plane and clusters {:.1} ms, CNN {:.1} ms",
        found.timings.segment_ms,
        found.timings.classify_ms
    );
    Ok(0)
}

/// An object's class and score, or "unknown" with the CNN's nearest guess.
fn label(o: &robotd::perception::recognize::RecognizedObject) -> String {
    if o.class == o.nearest {
        format!("{} {:.2}", o.class, o.score)
    } else {
        format!("{} (nearest {})", o.class, o.nearest)
    }
}
