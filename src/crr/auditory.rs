//! CRR's auditory module as a node (Fig. 2.2): the microphone's audio, cut into utterances by
//! their energy (`perception::speech::Endpointer`), each recognised by pocketsphinx against the
//! cue grammar (`perception::speech::Recognizer`, on its own thread), published as AUS.

use crate::msg::{AudioChunk, HeardCue, MsgType};
use crate::perception::speech::{Endpointer, RecognizerThread, SpeechConfig};
use crate::runtime::{Io, Node, NodeError, NodeSpec, Port};

/// The auditory module's ports.
pub const AUDITORY_SPEC: NodeSpec = NodeSpec {
    kind: "auditory",
    about: "CRR's auditory module: the microphone's audio cut into utterances by energy, each \
            recognised by pocketsphinx against the cue words' grammar (AUS)",
    inputs: &[Port::new("audio", MsgType::AudioChunk)],
    outputs: &[Port::new("heard", MsgType::HeardCue)],
};

/// The RMS (16-bit scale) above which a 20 ms block is speech.
pub const SPEECH_THRESHOLD: f64 = 300.0;
/// The quiet that ends an utterance (ms).
pub const TRAILING_MS: u64 = 200;
/// The longest utterance (ms): a cue is one word.
pub const MAX_UTTERANCE_MS: u64 = 3000;

/// The auditory module.
pub struct AuditoryNode {
    endpointer: Option<Endpointer>,
    recognizer: RecognizerThread,
}

impl AuditoryNode {
    /// The module with the cue words and model of `c`; the decoder is started now, so a
    /// missing model is this call's error.
    pub fn new(c: &SpeechConfig) -> Result<Self, String> {
        Ok(Self {
            endpointer: None,
            recognizer: RecognizerThread::start(c).map_err(|e| e.to_string())?,
        })
    }
}

impl Node for AuditoryNode {
    fn process(&mut self, io: &mut Io<'_>) -> Result<(), NodeError> {
        while let Some(chunk) = io.pop::<AudioChunk>(0) {
            let ep = self.endpointer.get_or_insert_with(|| {
                Endpointer::new(
                    chunk.sample_rate_hz,
                    SPEECH_THRESHOLD,
                    TRAILING_MS,
                    MAX_UTTERANCE_MS,
                )
            });
            for u in ep.feed(chunk.stamp_us, &chunk.samples) {
                match self.recognizer.recognize(u.samples) {
                    Ok(Some(h)) => io.publish(
                        0,
                        HeardCue {
                            stamp_us: u.end_us,
                            cue: h.cue,
                            score: h.score,
                        },
                    ),
                    Ok(None) => tracing::info!(
                        t_s = u.end_us as f64 * 1e-6,
                        "an utterance, no cue word in it"
                    ),
                    Err(e) => return Err(NodeError(format!("speech recognition: {e}"))),
                }
            }
        }
        Ok(())
    }
}
