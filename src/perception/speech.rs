//! CRR's auditory module (section 2.5.1): the experimenter's spoken cues recognised from 16 kHz
//! mono audio by CMU pocketsphinx (Debian's library and its en-us acoustic model), restricted to
//! a JSGF grammar of the cue words built from `[perception.speech]`.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// `[perception.speech]`.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpeechConfig {
    /// The cue words the grammar accepts (each must be in the dictionary).
    pub cues: Vec<String>,
    /// The acoustic model directory.
    pub hmm: PathBuf,
    /// The pronunciation dictionary.
    pub dict: PathBuf,
}

/// The sample rate the acoustic model expects (Hz).
pub const SAMPLE_RATE: u32 = 16_000;

/// Why speech could not be recognised.
#[derive(Debug, thiserror::Error)]
pub enum SpeechError {
    /// A model file is missing.
    #[error(
        "the speech model {0} does not exist (install Debian's pocketsphinx-en-us, or set \
         [perception.speech] hmm and dict)"
    )]
    Model(PathBuf),
    /// A cue word has no pronunciation.
    #[error("the cue word '{word}' is not in the dictionary {dict}")]
    UnknownWord { word: String, dict: PathBuf },
    /// A cue word is not a plain lower-case word.
    #[error("the cue word '{0}' must be letters only (a-z, ')")]
    BadWord(String),
    /// No cue words.
    #[error("[perception.speech] cues is empty")]
    NoCues,
    /// The audio file cannot be read.
    #[error("cannot read {path} as a WAV file: {reason}")]
    Wav { path: PathBuf, reason: String },
    /// The audio is at another sample rate.
    #[error(
        "{path} is sampled at {rate} Hz; the acoustic model needs {SAMPLE_RATE} Hz \
         (convert it: sox {path} -r 16000 -c 1 out.wav)"
    )]
    SampleRate { path: PathBuf, rate: u32 },
    /// pocketsphinx failed.
    #[error("pocketsphinx failed: {0}")]
    Decoder(String),
}

/// The JSGF grammar accepting exactly one of `cues`.
pub fn jsgf(cues: &[String]) -> String {
    format!(
        "#JSGF V1.0;\ngrammar cues;\npublic <cue> = {};\n",
        cues.join(" | ")
    )
}

/// A heard cue.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Heard {
    /// The recognised cue word.
    pub cue: String,
    /// pocketsphinx's path score of the hypothesis (log domain, its own scale: closer to 0
    /// is better).
    pub score: i32,
}

/// A pocketsphinx decoder for the cue grammar.
pub struct Recognizer {
    decoder: pocketsphinx::PsDecoder,
    cues: Vec<String>,
}

static GRAMMARS: AtomicU64 = AtomicU64::new(0);

impl Recognizer {
    /// A decoder for `c`'s cues; checks the model files and every word first (pocketsphinx
    /// itself aborts on them).
    pub fn new(c: &SpeechConfig) -> Result<Self, SpeechError> {
        if c.cues.is_empty() {
            return Err(SpeechError::NoCues);
        }
        // The acoustic model's files pocketsphinx cannot start without.
        let needed = ["mdef", "means", "variances", "transition_matrices"];
        for p in std::iter::once(c.dict.clone()).chain(needed.iter().map(|f| c.hmm.join(f))) {
            if !p.is_file() {
                return Err(SpeechError::Model(p));
            }
        }
        let dict =
            crate::persist::read_text(&c.dict).map_err(|_| SpeechError::Model(c.dict.clone()))?;
        for w in &c.cues {
            if w.is_empty() || !w.chars().all(|ch| ch.is_ascii_lowercase() || ch == '\'') {
                return Err(SpeechError::BadWord(w.clone()));
            }
            let known = dict
                .lines()
                .any(|l| l.split_whitespace().next() == Some(w.as_str()));
            if !known {
                return Err(SpeechError::UnknownWord {
                    word: w.clone(),
                    dict: c.dict.clone(),
                });
            }
        }
        let gram = std::env::temp_dir().join(format!(
            "robotd-cues-{}-{}.gram",
            std::process::id(),
            GRAMMARS.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::write(&gram, jsgf(&c.cues)).map_err(|e| SpeechError::Decoder(e.to_string()))?;
        let s = |p: &Path| p.to_string_lossy().into_owned();
        let (hmm, dict_s, gram_s) = (s(&c.hmm), s(&c.dict), s(&gram));
        let args = [
            "robotd",
            "-hmm",
            &hmm,
            "-dict",
            &dict_s,
            "-jsgf",
            &gram_s,
            "-logfn",
            "/dev/null",
        ];
        if args.iter().any(|a| a.contains('\0')) {
            return Err(SpeechError::Decoder("a path holds a NUL byte".into()));
        }
        let config = pocketsphinx::CmdLn::init(true, &args);
        let decoder = config
            .map_err(|e| SpeechError::Decoder(e.to_string()))
            .and_then(|cfg| {
                // ps_init returns NULL on a model it cannot load; the crate asserts on that.
                // Quietly: the failure is reported as an error, not as a panic message.
                let hook = std::panic::take_hook();
                std::panic::set_hook(Box::new(|_| {}));
                let d = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    pocketsphinx::PsDecoder::init(cfg)
                }));
                std::panic::set_hook(hook);
                d.map_err(|_| {
                    SpeechError::Decoder(format!("the decoder did not start with the model {hmm}"))
                })
            });
        let _ = std::fs::remove_file(&gram);
        Ok(Self {
            decoder: decoder?,
            cues: c.cues.clone(),
        })
    }

    /// The cue in `samples` (16 kHz mono), if one was recognised.
    pub fn recognize(&self, samples: &[i16]) -> Result<Option<Heard>, SpeechError> {
        let err = |e: pocketsphinx::Error| SpeechError::Decoder(e.to_string());
        self.decoder.start_utt(None).map_err(err)?;
        self.decoder
            .process_raw(samples, false, true)
            .map_err(err)?;
        self.decoder.end_utt().map_err(err)?;
        Ok(self.decoder.get_hyp().and_then(|(hyp, _, score)| {
            let cue = hyp.split_whitespace().next()?.to_owned();
            self.cues.contains(&cue).then_some(Heard { cue, score })
        }))
    }
}

/// Reads a WAV file as 16 kHz mono 16-bit samples: several channels are averaged; integer
/// and float samples of any width are scaled to 16 bits; another sample rate is an error.
pub fn read_wav(path: &Path) -> Result<Vec<i16>, SpeechError> {
    let wav_err = |e: hound::Error| SpeechError::Wav {
        path: path.into(),
        reason: e.to_string(),
    };
    crate::persist::check_regular(path, crate::persist::MAX_FILE_BYTES)
        .map_err(|e| wav_err(hound::Error::IoError(e)))?;
    let mut r = hound::WavReader::open(path).map_err(wav_err)?;
    let spec = r.spec();
    if spec.sample_rate != SAMPLE_RATE {
        return Err(SpeechError::SampleRate {
            path: path.into(),
            rate: spec.sample_rate,
        });
    }
    let ch = spec.channels.max(1) as usize;
    let samples: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Float => r.samples::<f32>().collect::<Result<_, _>>(),
        hound::SampleFormat::Int => {
            let scale = 1.0 / (1u64 << (spec.bits_per_sample - 1)) as f32;
            r.samples::<i32>()
                .map(|s| s.map(|v| v as f32 * scale))
                .collect::<Result<_, _>>()
        }
    }
    .map_err(wav_err)?;
    Ok(samples
        .chunks(ch)
        .map(|f| {
            let m = f.iter().sum::<f32>() / f.len() as f32;
            (m * 32767.0).round().clamp(-32768.0, 32767.0) as i16
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grammar_lists_every_cue_as_one_alternative() {
        let g = jsgf(&["wait".into(), "go".into()]);
        assert!(g.starts_with("#JSGF V1.0;"));
        assert!(g.contains("public <cue> = wait | go;"));
    }
}
