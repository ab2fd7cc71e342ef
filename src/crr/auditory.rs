//! CRR's auditory module as a node (Fig. 2.2): the microphone's audio, cut into utterances by
//! their energy (`perception::speech::Endpointer`), each recognised by pocketsphinx
//! (`perception::speech::Recognizer`, on its own thread) and published as AUS.
//!
//! What it listens for is the cognitive module's to say: its auditory command (AUC) names the
//! words, and the module restarts its decoder on a grammar of exactly those. An utterance before
//! the first command is not recognised (there is no grammar yet); the cognitive module sends
//! its command when the run starts, before the experimenter can speak.

use crate::msg::{AudioChunk, AuditoryCommand, HeardCue, MsgType};
use crate::perception::speech::{Endpointer, RecognizerThread, SpeechConfig};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The auditory module's ports.
pub const AUDITORY_SPEC: NodeSpec = NodeSpec {
    kind: "auditory",
    about: "CRR's auditory module: the microphone's audio cut into utterances by energy, each \
            recognised by pocketsphinx against a grammar of the words the cognitive module's \
            command (AUC) names (AUS)",
    inputs: &[
        Port::new("audio", MsgType::AudioChunk),
        Port::new("command", MsgType::AuditoryCommand),
    ],
    outputs: &[Port::new("heard", MsgType::HeardCue)],
};

const IN_AUDIO: usize = 0;
const IN_COMMAND: usize = 1;

/// The RMS (16-bit scale) above which a 20 ms block is speech.
pub const SPEECH_THRESHOLD: f64 = 300.0;
/// The quiet that ends an utterance (ms).
pub const TRAILING_MS: u64 = 200;
/// The longest utterance (ms): a cue is one word.
pub const MAX_UTTERANCE_MS: u64 = 3000;

/// The auditory module.
pub struct AuditoryNode {
    /// The acoustic model and dictionary (its `cues` are replaced by the command's words).
    model: SpeechConfig,
    endpointer: Option<Endpointer>,
    /// The decoder on the grammar of the last command's words.
    recognizer: Option<RecognizerThread>,
}

impl AuditoryNode {
    /// The module on the acoustic model and dictionary of `c`. They are checked now, so a
    /// missing model is this call's error; the grammar waits for the first AUC.
    pub fn new(c: &SpeechConfig) -> Result<Self, String> {
        c.check_model().map_err(|e| e.to_string())?;
        Ok(Self {
            model: c.clone(),
            endpointer: None,
            recognizer: None,
        })
    }

    /// Restarts the decoder on a grammar of `words`, unless it already listens for them.
    fn listen_for(&mut self, words: Vec<String>) -> Result<(), NodeError> {
        if self.recognizer.is_some() && self.model.cues == words {
            return Ok(());
        }
        let c = SpeechConfig {
            cues: words,
            ..self.model.clone()
        };
        let r = RecognizerThread::start(&c)
            .map_err(|e| NodeError(format!("the auditory command (AUC): {e}")))?;
        tracing::info!(words = ?c.cues, "the auditory module listens for the AUC's words");
        self.model = c;
        self.recognizer = Some(r);
        Ok(())
    }
}

impl Node for AuditoryNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        while let Some(cmd) = io.pop::<AuditoryCommand>(IN_COMMAND) {
            self.listen_for(cmd.words)?;
        }
        while let Some(chunk) = io.pop::<AudioChunk>(IN_AUDIO) {
            let ep = self.endpointer.get_or_insert_with(|| {
                Endpointer::new(
                    chunk.sample_rate_hz,
                    SPEECH_THRESHOLD,
                    TRAILING_MS,
                    MAX_UTTERANCE_MS,
                )
            });
            for u in ep.feed(chunk.stamp_us, &chunk.samples) {
                let t_s = u.end_us as f64 * 1e-6;
                let Some(rec) = &self.recognizer else {
                    tracing::warn!(
                        t_s,
                        "an utterance before any AUC named the words: not heard"
                    );
                    continue;
                };
                match rec.recognize(u.samples) {
                    Ok(Some(h)) => io.publish(
                        0,
                        HeardCue {
                            stamp_us: u.end_us,
                            cue: h.cue,
                            score: h.score,
                        },
                    ),
                    Ok(None) => tracing::info!(t_s, "an utterance, no cue word in it"),
                    Err(e) => return Err(NodeError(format!("speech recognition: {e}"))),
                }
            }
        }
        Ok(())
    }
}
