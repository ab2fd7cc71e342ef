//! The simulated experimenter's voice: a word spoken by espeak-ng (Debian's package) and
//! resampled by sox to what the robot's microphone delivers, 16 kHz mono 16-bit.

use std::path::PathBuf;
use std::process::Command;

/// An espeak-ng voice and speaking rate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Voice {
    /// espeak-ng's voice name (`en-us`, `en+f3`, ...).
    pub name: String,
    /// Words per minute.
    pub rate: u32,
}

impl Default for Voice {
    fn default() -> Self {
        Self {
            name: "en-us".into(),
            rate: 160,
        }
    }
}

/// Why the voice could not speak.
#[derive(Debug, thiserror::Error)]
pub enum VoiceError {
    /// A program is missing or failed.
    #[error("{program} failed ({reason}); the simulated voice needs Debian's espeak-ng and sox")]
    Tool {
        program: &'static str,
        reason: String,
    },
    /// The speech could not be read back.
    #[error("cannot read the spoken audio back from {path}: {reason}")]
    Read { path: PathBuf, reason: String },
}

fn run(program: &'static str, args: &[&str]) -> Result<(), VoiceError> {
    let out = Command::new(program)
        .args(args)
        .output()
        .map_err(|e| VoiceError::Tool {
            program,
            reason: e.to_string(),
        })?;
    if !out.status.success() {
        return Err(VoiceError::Tool {
            program,
            reason: String::from_utf8_lossy(&out.stderr).trim().to_owned(),
        });
    }
    Ok(())
}

/// A temporary file removed when dropped.
struct TempFile(PathBuf);

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// `text` spoken in `voice`, as 16 kHz mono samples.
pub fn speak(text: &str, voice: &Voice) -> Result<Vec<i16>, VoiceError> {
    static N: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir();
    let tag = format!("robotd-voice-{}-{n}", std::process::id());
    let raw = TempFile(dir.join(format!("{tag}-raw.wav")));
    let wav = TempFile(dir.join(format!("{tag}.wav")));
    let (raw_s, wav_s) = (raw.0.to_string_lossy(), wav.0.to_string_lossy());
    let rate = voice.rate.to_string();
    run(
        "espeak-ng",
        &["-v", &voice.name, "-s", &rate, "-w", &raw_s, "--", text],
    )?;
    // Repeatable (-R): sox dithers each conversion with its generator seeded by a fixed number,
    // so the same word sounds the same every time (a seeded run is reproducible byte for
    // byte). The dither stays: pocketsphinx hears the words worse without the noise floor it
    // gives (61 of 72 cues against 72, `tests/speech.rs`).
    run(
        "sox",
        &["-R", &raw_s, "-r", "16000", "-c", "1", "-b", "16", &wav_s],
    )?;
    // sox wrote 16-bit mono samples at 16 kHz.
    let read = |e: hound::Error| VoiceError::Read {
        path: wav.0.clone(),
        reason: e.to_string(),
    };
    hound::WavReader::open(&wav.0)
        .map_err(read)?
        .samples::<i16>()
        .collect::<Result<_, _>>()
        .map_err(read)
}
