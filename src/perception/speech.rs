//! CRR's auditory module (section 2.5.1): the experimenter's spoken cues recognised from 16 kHz
//! mono audio by CMU pocketsphinx (Debian's library and its en-us acoustic model), restricted to
//! a JSGF grammar of the cue words: those of `[perception.speech]` for `robotd hear` and
//! `robotd experiment`, those the cognitive module's auditory command (AUC) names in the CRR
//! graph (`crr/auditory.rs`).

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

impl SpeechConfig {
    /// Checks that the acoustic model's files and the dictionary exist (pocketsphinx cannot
    /// start without them, and aborts rather than saying so).
    pub fn check_model(&self) -> Result<(), SpeechError> {
        let needed = ["mdef", "means", "variances", "transition_matrices"];
        for p in std::iter::once(self.dict.clone()).chain(needed.iter().map(|f| self.hmm.join(f))) {
            if !p.is_file() {
                return Err(SpeechError::Model(p));
            }
        }
        // pocketsphinx ends the process (exit 1, silently) on a parameter file it cannot
        // parse: each binary one is checked for Sphinx-3's header first.
        for f in ["means", "variances", "transition_matrices"] {
            let p = self.hmm.join(f);
            if let Err(why) = sphinx_header(&p) {
                return Err(SpeechError::Damaged { path: p, why });
            }
        }
        Ok(())
    }
}

/// Checks that `path` opens as a Sphinx-3 binary parameter file: `s3` on its first line, its
/// header ended by `endhdr`, then the byte-order word 0x11223344.
fn sphinx_header(path: &Path) -> Result<(), String> {
    use std::io::Read;
    let mut head = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(64 << 10).read_to_end(&mut head))
        .map_err(|e| e.to_string())?;
    if !head.starts_with(b"s3\n") {
        return Err("it does not begin with a Sphinx-3 header ('s3')".into());
    }
    let end = head
        .windows(7)
        .position(|w| w == b"endhdr\n")
        .ok_or("its header has no 'endhdr' within 64 KiB")?;
    let magic = head
        .get(end + 7..end + 11)
        .ok_or("it ends after its header")?;
    let word = u32::from_le_bytes([magic[0], magic[1], magic[2], magic[3]]);
    if word != 0x1122_3344 && word.swap_bytes() != 0x1122_3344 {
        return Err("its byte-order word after the header is not 0x11223344".into());
    }
    Ok(())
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
    /// A model file that is there but is not a Sphinx-3 parameter file.
    #[error(
        "the speech model file {path} is damaged ({why}); reinstall Debian's pocketsphinx-en-us \
         or point [perception.speech] hmm at a whole model"
    )]
    Damaged { path: PathBuf, why: String },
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
        c.check_model()?;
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

/// Finds utterances in a stream of audio by their energy (a voice activity detector): an
/// utterance starts at the first 20 ms block whose RMS exceeds `threshold`, keeps a short
/// lead-in of the blocks before it, and ends after `trailing_ms` of quiet blocks (or at
/// `max_ms`).
///
/// **Simplification.** A fixed energy threshold, enough for the simulated room, which is silent
/// but for the experimenter's voice (`hardware/sim/microphone.rs`); a real room needs an
/// adaptive noise floor.
#[derive(Debug, Clone)]
pub struct Endpointer {
    threshold: f64,
    trailing_ms: u64,
    max_ms: u64,
    rate: u32,
    /// The utterance being heard: its samples, the stamp of its first sample, the quiet time
    /// at its end (ms).
    open: Option<(Vec<i16>, u64, u64)>,
    /// The last quiet blocks before an utterance (its lead-in).
    lead: std::collections::VecDeque<Vec<i16>>,
}

/// An utterance the endpointer found.
#[derive(Debug, Clone, PartialEq)]
pub struct Utterance {
    /// Its samples.
    pub samples: Vec<i16>,
    /// When it ended (us).
    pub end_us: u64,
}

/// The length of the blocks the endpointer measures (ms).
const BLOCK_MS: u64 = 20;

impl Endpointer {
    /// An endpointer for audio at `rate` Hz: RMS `threshold` (16-bit scale), `trailing_ms` of
    /// quiet ending an utterance, none longer than `max_ms`.
    pub fn new(rate: u32, threshold: f64, trailing_ms: u64, max_ms: u64) -> Self {
        Self {
            threshold,
            trailing_ms,
            max_ms,
            rate,
            open: None,
            lead: Default::default(),
        }
    }

    /// Feeds `samples` whose first was recorded at `stamp_us`; returns the utterances that
    /// ended in them.
    pub fn feed(&mut self, stamp_us: u64, samples: &[i16]) -> Vec<Utterance> {
        let block = (u64::from(self.rate) * BLOCK_MS / 1000).max(1) as usize;
        let mut out = Vec::new();
        for (i, b) in samples.chunks(block).enumerate() {
            let t0 = stamp_us + (i * block) as u64 * 1_000_000 / u64::from(self.rate);
            let end_us = t0 + b.len() as u64 * 1_000_000 / u64::from(self.rate);
            let rms =
                (b.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>() / b.len() as f64).sqrt();
            let loud = rms > self.threshold;
            match &mut self.open {
                None if loud => {
                    let mut v: Vec<i16> = self.lead.drain(..).flatten().collect();
                    v.extend_from_slice(b);
                    self.open = Some((v, t0, 0));
                }
                None => {
                    self.lead.push_back(b.to_vec());
                    if self.lead.len() > 5 {
                        self.lead.pop_front();
                    }
                }
                Some((v, start, quiet)) => {
                    v.extend_from_slice(b);
                    *quiet = if loud { 0 } else { *quiet + BLOCK_MS };
                    let long = end_us.saturating_sub(*start) >= self.max_ms * 1000;
                    if *quiet >= self.trailing_ms || long {
                        let samples = std::mem::take(v);
                        self.open = None;
                        out.push(Utterance { samples, end_us });
                    }
                }
            }
        }
        out
    }
}

/// A [`Recognizer`] on a thread of its own (pocketsphinx's decoder may not move between
/// threads), asked one utterance at a time and answering before the next: a node holding it
/// can move to any thread, and what it hears does not depend on timing.
pub struct RecognizerThread {
    ask: std::sync::mpsc::Sender<Vec<i16>>,
    answer: std::sync::mpsc::Receiver<Result<Option<Heard>, String>>,
}

impl RecognizerThread {
    /// Starts the decoder for `c` on its own thread; its errors are this call's.
    pub fn start(c: &SpeechConfig) -> Result<Self, SpeechError> {
        let (ask, asked) = std::sync::mpsc::channel::<Vec<i16>>();
        let (answer_tx, answer) = std::sync::mpsc::channel();
        let (ready_tx, ready) = std::sync::mpsc::channel();
        let c = c.clone();
        std::thread::Builder::new()
            .name("pocketsphinx".into())
            .spawn(move || {
                let rec = match Recognizer::new(&c) {
                    Ok(r) => {
                        let _ = ready_tx.send(Ok(()));
                        r
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                for samples in asked {
                    let h = rec.recognize(&samples).map_err(|e| e.to_string());
                    if answer_tx.send(h).is_err() {
                        break;
                    }
                }
            })
            .map_err(|e| SpeechError::Decoder(format!("cannot start its thread: {e}")))?;
        ready
            .recv()
            .map_err(|_| SpeechError::Decoder("its thread ended before starting".into()))??;
        Ok(Self { ask, answer })
    }

    /// The cue in `samples` (16 kHz mono), if one was recognised.
    pub fn recognize(&self, samples: Vec<i16>) -> Result<Option<Heard>, String> {
        self.ask
            .send(samples)
            .map_err(|_| "the recogniser's thread has ended".to_string())?;
        self.answer
            .recv()
            .map_err(|_| "the recogniser's thread has ended".to_string())?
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

    #[test]
    fn the_endpointer_cuts_an_utterance_after_its_trailing_quiet() {
        let rate = 16_000;
        let mut e = Endpointer::new(rate, 500.0, 200, 3000);
        let quiet = vec![0i16; 320 * 10];
        let tone: Vec<i16> = (0..320 * 15)
            .map(|i| if i % 2 == 0 { 3000 } else { -3000 })
            .collect();
        assert!(e.feed(0, &quiet).is_empty(), "silence is no utterance");
        assert!(e.feed(200_000, &tone).is_empty(), "still speaking");
        let u = e.feed(500_000, &quiet);
        assert_eq!(u.len(), 1);
        // 5 lead-in blocks, 15 loud, 10 quiet blocks of 20 ms (the 200 ms that end it).
        assert_eq!(u[0].samples.len(), 320 * (5 + 15 + 10));
        assert_eq!(u[0].end_us, 700_000);
        assert!(e.feed(700_000, &quiet).is_empty());
    }
}
