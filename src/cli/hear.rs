//! `robotd hear`: CRR's spoken cue recognised in a WAV file (pocketsphinx, a JSGF grammar of the
//! cues).

use std::path::PathBuf;

use clap::Args;
use robotd::perception::speech;

use super::{ConfigArgs, Context, EXIT_TASK_FAILED, Failure, bad_input, print_json, task_failed};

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
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Print JSON (the cue and its score).
    #[arg(long)]
    pub json: bool,
}

/// Runs `robotd hear`.
pub fn run(_ctx: &Context, a: &HearArgs) -> Result<u8, Failure> {
    let config = &a.cfg.load()?;
    let samples = speech::read_wav(&a.wav).map_err(bad_input)?;
    let rec = speech::Recognizer::new(&config.perception.speech).map_err(bad_input)?;
    let heard = rec.recognize(&samples).map_err(task_failed)?;
    match heard {
        Some(h) if a.json => print_json(&h)?,
        Some(h) => outln!("{}", h.cue),
        None => {
            return Err(Failure {
                code: EXIT_TASK_FAILED,
                message: format!("no cue heard in {}", a.wav.display()),
            });
        }
    }
    Ok(0)
}
