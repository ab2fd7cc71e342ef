//! A run's recording, for `robotd replay` (`robotd run --record DIR`): every message of every
//! topic, with the tick, the call and the node that published it, and what the brain's nodes
//! were built from (the run's options, the config, the learned state they loaded).
//!
//! The file, `DIR/recording.cbor.gz`, is a gzip stream (flate2) of CBOR items (RFC 8742, a CBOR
//! sequence): a [`Header`], one item per message, and an [`End`] written when the run has
//! stopped. Camera images are CBOR byte strings, as on the network ([`crate::net::wire`]). A
//! recording without its end was cut short (the writer died), and is refused: each item is
//! numbered from 1, the header's, and an error names the item it met.

use std::io::{BufReader, BufWriter, Read};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use flate2::Compression;
use flate2::read::GzDecoder;
use flate2::write::GzEncoder;
use serde::{Deserialize, Serialize};

use crate::net::wire::WireMsg;
use crate::runtime::replay::Recorded;
use crate::runtime::{Phase, Published, Stop, Tap};

/// The recording's file in its directory.
pub const FILE: &str = "recording.cbor.gz";

/// The recording format this build writes and reads.
pub const FORMAT: u32 = 1;

/// The most learned state a recording carries (bytes).
pub const MAX_STATE_BYTES: u64 = 64 << 20;

/// The most one message of a recording decompresses to (bytes): a camera frame of the largest
/// camera robotd builds (4096 x 4096 px, colour and depth) is less.
pub const MAX_MESSAGE_BYTES: u64 = 256 << 20;

/// The most a recording's header decompresses to (bytes): the learned state, and the config
/// and schedule beside it.
pub const MAX_HEADER_BYTES: u64 = MAX_STATE_BYTES + (1 << 20);

/// The largest recording robotd reads (bytes, compressed).
pub const MAX_RECORDING_BYTES: u64 = 16 << 30;

/// What the brain's nodes were built from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// [`FORMAT`].
    pub format: u32,
    /// The robotd that recorded it.
    pub robotd: String,
    /// Robot name.
    pub robot: String,
    /// Task name.
    pub task: String,
    /// Seed.
    pub seed: u64,
    /// The pipeline's name.
    pub pipeline: String,
    /// The run's simulated duration (s).
    pub duration_s: f64,
    /// The config, as JSON.
    pub config: String,
    /// The schedule's tick (us).
    pub tick_us: u64,
    /// Its loops, as (name, period in us).
    pub loops: Vec<(String, u64)>,
    /// The body's command loop.
    pub link_loop: String,
    /// The first tick run (0, or where a resumed run took over).
    pub first_tick: u64,
    /// The ticks asked for.
    pub ticks: u64,
    /// The nodes of the world's side (the body, the experimenter): replayed from the recording.
    pub replayed: Vec<String>,
    /// The learned state the nodes loaded (`None`: the run kept none).
    pub state: Option<Vec<StateFile>>,
}

/// A file of the state directory, by its path in it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateFile {
    /// Its path under the state directory, with `/` between the parts.
    pub path: String,
    /// Its bytes.
    #[serde(with = "serde_bytes")]
    pub bytes: Vec<u8>,
}

/// How the recorded run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct End {
    /// The last tick run.
    pub last_tick: u64,
    /// Why it stopped.
    pub stop: Stop,
    /// The messages recorded.
    pub messages: u64,
}

#[derive(Serialize, Deserialize)]
struct Message {
    phase: Phase,
    tick: u64,
    node: String,
    topic: String,
    msg: WireMsg,
}

#[derive(Serialize, Deserialize)]
enum Item {
    Header(Box<Header>),
    Message(Message),
    End(End),
}

/// A recording that could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// An input/output error on the file.
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    /// Another format, or another robotd.
    #[error(
        "{path}: recorded by robotd {robotd} in recording format {format}; this robotd ({}) reads format {FORMAT} of its own version: record the run again",
        env!("CARGO_PKG_VERSION")
    )]
    Version {
        path: PathBuf,
        robotd: String,
        format: u32,
    },
    /// An item that is not what it should be.
    #[error("{path}: item {item}: {message}")]
    Malformed {
        path: PathBuf,
        item: u64,
        message: String,
    },
}

/// The learned state under `dir` (every regular file, dot files and temporaries left out), in
/// the order of its paths; with `procedural`, that memory as the state's procedural memory
/// file (the run recalls from it, though `dir` could not keep it).
pub fn snapshot_state(
    dir: &Path,
    procedural: Option<&crate::memory::ProceduralMemory>,
) -> Result<Vec<StateFile>, RecordingError> {
    fn walk(
        root: &Path,
        at: &Path,
        out: &mut Vec<StateFile>,
        total: &mut u64,
    ) -> std::io::Result<()> {
        let mut entries: Vec<_> = std::fs::read_dir(at)?.collect::<Result<_, _>>()?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let name = e.file_name();
            if name.to_string_lossy().starts_with('.') {
                continue;
            }
            let path = e.path();
            let kind = e.file_type()?;
            if kind.is_dir() {
                walk(root, &path, out, total)?;
            } else if kind.is_file() {
                let bytes = crate::persist::read_bytes(&path)?;
                *total += bytes.len() as u64;
                if *total > MAX_STATE_BYTES {
                    return Err(std::io::Error::other(format!(
                        "more than the {} MiB of learned state a recording carries",
                        MAX_STATE_BYTES >> 20
                    )));
                }
                let rel = path.strip_prefix(root).unwrap_or(&path);
                let parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                out.push(StateFile {
                    path: parts.join("/"),
                    bytes,
                });
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    if dir.is_dir() {
        walk(dir, dir, &mut out, &mut 0).map_err(|e| RecordingError::Io {
            path: dir.to_owned(),
            message: format!("the learned state cannot be recorded: {e}"),
        })?;
    }
    if let Some(m) = procedural {
        let path = crate::memory::store::PROCEDURAL_FILE;
        out.retain(|f| f.path != path);
        out.push(StateFile {
            path: path.to_owned(),
            bytes: crate::memory::store::procedural_bytes(m),
        });
        out.sort_by(|a, b| a.path.cmp(&b.path));
    }
    Ok(out)
}

/// Writes `files` under `dir` (a state directory for a replay's nodes). Paths that would leave
/// `dir` are refused.
pub fn restore_state(dir: &Path, files: &[StateFile]) -> Result<(), String> {
    for f in files {
        let rel = Path::new(&f.path);
        if rel.is_absolute()
            || rel
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            return Err(format!(
                "the recording's learned state names '{}', outside its state directory",
                f.path
            ));
        }
        crate::persist::write_atomic(&dir.join(rel), &f.bytes)
            .map_err(|e| format!("{}: {e}", dir.join(rel).display()))?;
    }
    Ok(())
}

/// A recording being written: the run's tap.
pub struct RecordingWriter {
    path: PathBuf,
    tmp: PathBuf,
    out: Option<GzEncoder<BufWriter<std::fs::File>>>,
    messages: u64,
    error: Option<String>,
}

/// A writer shared by the tap and the run, which ends it.
pub type SharedWriter = Arc<Mutex<RecordingWriter>>;

impl RecordingWriter {
    /// Starts the recording in `dir` (made if missing) with `header`. It is written beside the
    /// file and renamed into place when it ends, so a run cut short leaves no recording.
    pub fn create(dir: &Path, header: Header) -> Result<Self, RecordingError> {
        let path = dir.join(FILE);
        let io = |e: std::io::Error| RecordingError::Io {
            path: path.clone(),
            message: e.to_string(),
        };
        std::fs::create_dir_all(dir).map_err(io)?;
        let tmp = dir.join(format!(".{FILE}.tmp-{}", std::process::id()));
        let file = std::fs::File::create(&tmp).map_err(io)?;
        let mut w = Self {
            path: path.clone(),
            tmp,
            // Level 1: the camera's frames dominate, and the fastest level already shrinks them
            // several times.
            out: Some(GzEncoder::new(BufWriter::new(file), Compression::fast())),
            messages: 0,
            error: None,
        };
        w.item(&Item::Header(Box::new(header)));
        match w.error.take() {
            Some(message) => Err(RecordingError::Io { path, message }),
            None => Ok(w),
        }
    }

    fn item(&mut self, item: &Item) {
        if self.error.is_some() {
            return;
        }
        if let Some(out) = self.out.as_mut()
            && let Err(e) = ciborium::into_writer(item, out)
        {
            self.error = Some(format!("cannot be written: {e}"));
        }
    }

    /// Adds one message.
    pub fn message(&mut self, r: &Recorded) -> Result<(), String> {
        self.push(r.phase, r.tick, &r.node, &r.topic, &r.msg)
    }

    fn push(
        &mut self,
        phase: Phase,
        tick: u64,
        node: &str,
        topic: &str,
        msg: &crate::msg::Msg,
    ) -> Result<(), String> {
        self.item(&Item::Message(Message {
            phase,
            tick,
            node: node.to_owned(),
            topic: topic.to_owned(),
            msg: WireMsg::from(msg),
        }));
        self.messages += 1;
        match &self.error {
            Some(e) => Err(format!("{}: {e}", self.path.display())),
            None => Ok(()),
        }
    }

    /// Ends the recording with how the run ended, and moves it into place.
    pub fn finish(&mut self, last_tick: u64, stop: Stop) -> Result<PathBuf, RecordingError> {
        let end = End {
            last_tick,
            stop,
            messages: self.messages,
        };
        self.item(&Item::End(end));
        let err = |message: String| RecordingError::Io {
            path: self.path.clone(),
            message,
        };
        if let Some(e) = self.error.take() {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(err(e));
        }
        let out = self.out.take().ok_or_else(|| err("already ended".into()))?;
        let file = out
            .finish()
            .and_then(|b| b.into_inner().map_err(|e| e.into_error()))
            .and_then(|f| f.sync_all())
            .and_then(|_| std::fs::rename(&self.tmp, &self.path));
        if let Err(e) = file {
            let _ = std::fs::remove_file(&self.tmp);
            return Err(err(format!("cannot be written: {e}")));
        }
        Ok(self.path.clone())
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        // Never ended: no recording is left behind.
        if self.out.is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// The tap that records every message into a [`RecordingWriter`].
pub struct RecordingTap(pub SharedWriter);

impl Tap for RecordingTap {
    fn name(&self) -> &str {
        "recording"
    }

    fn publish(&mut self, p: &Published<'_>) -> Result<(), String> {
        self.0
            .lock()
            .map_err(|_| "the recording's lock was poisoned".to_string())?
            .push(p.phase, p.tick.index, p.node, p.topic, p.msg)
    }
}

/// A recording read back.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Its file.
    pub path: PathBuf,
    /// What the brain's nodes were built from.
    pub header: Header,
    /// Every message, in the order routed.
    pub messages: Vec<Recorded>,
    /// How the run ended.
    pub end: End,
}

/// A reader that lets each item of a recording decompress to at most `of` bytes.
struct Budget<R> {
    inner: R,
    left: u64,
    of: u64,
}

impl<R> Budget<R> {
    /// The next item may take `of` bytes.
    fn next_item(&mut self, of: u64) {
        self.left = of;
        self.of = of;
    }
}

impl<R: Read> Read for Budget<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.left == 0 {
            return Err(std::io::Error::new(
                std::io::ErrorKind::FileTooLarge,
                format!(
                    "decompresses to more than the {} MiB an item of a recording may take: \
                     the recording is damaged or was edited",
                    self.of >> 20
                ),
            ));
        }
        let n = buf.len().min(self.left.min(usize::MAX as u64) as usize);
        let got = self.inner.read(&mut buf[..n])?;
        self.left -= got as u64;
        Ok(got)
    }
}

/// A recording read item by item: its header at once, then each message as it is asked for,
/// never the whole (a recording is mostly camera frames).
pub struct RecordingStream {
    /// Its file.
    pub path: PathBuf,
    /// What the brain's nodes were built from.
    pub header: Header,
    r: Budget<BufReader<GzDecoder<BufReader<std::fs::File>>>>,
    item: u64,
    messages: u64,
    end: Option<End>,
}

impl RecordingStream {
    /// Opens the recording in `dir` and reads its header. A recording of another format or
    /// robotd, or a header that does not read, is an error naming the file.
    pub fn open(dir: &Path) -> Result<Self, RecordingError> {
        let path = dir.join(FILE);
        let io = |message: String| RecordingError::Io {
            path: path.clone(),
            message,
        };
        if !path.exists() {
            return Err(io(format!(
                "no recording here; `robotd run ... --record {}` writes one",
                dir.display()
            )));
        }
        crate::persist::check_regular(&path, MAX_RECORDING_BYTES).map_err(|e| io(e.to_string()))?;
        let file = std::fs::File::open(&path).map_err(|e| io(e.to_string()))?;
        // Each item may decompress to a bounded size: a small file that claims gigabytes is
        // refused as it reads, before anything is allocated for it.
        let mut r = Budget {
            inner: BufReader::new(GzDecoder::new(BufReader::new(file))),
            left: MAX_HEADER_BYTES,
            of: MAX_HEADER_BYTES,
        };
        let bad = |message: String| RecordingError::Malformed {
            path: path.clone(),
            item: 1,
            message,
        };
        let header = match read_item(&mut r) {
            Ok(Item::Header(h)) => *h,
            Ok(_) => return Err(bad("not a recording's header".into())),
            Err(m) if m.starts_with("decompresses") => return Err(bad(m)),
            Err(m) => return Err(bad(format!("not a robotd recording: {m}"))),
        };
        if let Some(files) = &header.state {
            let total: u64 = files.iter().map(|f| f.bytes.len() as u64).sum();
            if total > MAX_STATE_BYTES {
                return Err(bad(format!(
                    "carries {total} bytes of learned state, more than the {} MiB a recording \
                     keeps",
                    MAX_STATE_BYTES >> 20
                )));
            }
        }
        if header.format != FORMAT || header.robotd != env!("CARGO_PKG_VERSION") {
            return Err(RecordingError::Version {
                path,
                robotd: header.robotd,
                format: header.format,
            });
        }
        Ok(Self {
            path,
            header,
            r,
            item: 1,
            messages: 0,
            end: None,
        })
    }

    fn bad(&self, message: String) -> RecordingError {
        RecordingError::Malformed {
            path: self.path.clone(),
            item: self.item,
            message,
        }
    }

    /// Reads the next item after the header (at most [`MAX_MESSAGE_BYTES`]).
    fn item(&mut self) -> Result<Item, RecordingError> {
        self.item += 1;
        self.r.next_item(MAX_MESSAGE_BYTES);
        read_item(&mut self.r).map_err(|m| self.bad(m))
    }

    /// The next message; `None` once the end of the run is read (which must count the messages
    /// before it, and be the last item).
    pub fn next_message(&mut self) -> Result<Option<Recorded>, RecordingError> {
        if self.end.is_some() {
            return Ok(None);
        }
        match self.item()? {
            Item::Message(m) => {
                self.messages += 1;
                let msg = m.msg.into_msg().map_err(|e| self.bad(e.to_string()))?;
                Ok(Some(Recorded {
                    phase: m.phase,
                    tick: m.tick,
                    node: m.node,
                    topic: m.topic,
                    msg,
                }))
            }
            Item::End(e) => {
                if e.messages != self.messages {
                    return Err(self.bad(format!(
                        "the end counts {} messages, but {} precede it",
                        e.messages, self.messages
                    )));
                }
                self.r.next_item(1);
                let mut rest = [0u8; 1];
                if !matches!(self.r.read(&mut rest), Ok(0)) {
                    self.item += 1;
                    return Err(self.bad("more follows the end of the run".into()));
                }
                self.end = Some(e);
                Ok(None)
            }
            Item::Header(_) => Err(self.bad("a second header".into())),
        }
    }

    /// How the run ended, once every message has been read.
    pub fn end(&self) -> Option<&End> {
        self.end.as_ref()
    }
}

impl crate::runtime::replay::Records for RecordingStream {
    fn next_record(&mut self) -> Result<Option<Recorded>, String> {
        self.next_message().map_err(|e| e.to_string())
    }
}

/// Reads one item of a recording; an error says why it does not read.
fn read_item(r: &mut impl Read) -> Result<Item, String> {
    ciborium::from_reader(r).map_err(|e| match e {
        ciborium::de::Error::Io(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
            "the recording ends here, without the end of its run: it was cut short".into()
        }
        ciborium::de::Error::Io(e) if e.kind() == std::io::ErrorKind::FileTooLarge => e.to_string(),
        e => format!("does not read ({e}): the recording is damaged or was edited"),
    })
}

impl Recording {
    /// Reads the recording in `dir`, whole ([`RecordingStream`] reads it message by message).
    /// An item that does not read, a recording that ends without its end, or one of another
    /// format or robotd is an error naming the file and the item.
    pub fn read(dir: &Path) -> Result<Self, RecordingError> {
        let mut s = RecordingStream::open(dir)?;
        let mut messages = Vec::new();
        while let Some(m) = s.next_message()? {
            messages.push(m);
        }
        let end = s
            .end
            .take()
            .ok_or_else(|| s.bad("no end of the run".into()))?;
        Ok(Self {
            path: s.path,
            header: s.header,
            messages,
            end,
        })
    }

    /// Writes this recording into `dir` (a copy, or one changed on purpose).
    pub fn write(&self, dir: &Path) -> Result<PathBuf, RecordingError> {
        let mut w = RecordingWriter::create(dir, self.header.clone())?;
        for m in &self.messages {
            w.message(m).map_err(|message| RecordingError::Io {
                path: dir.join(FILE),
                message,
            })?;
        }
        w.finish(self.end.last_tick, self.end.stop.clone())
    }
}
