//! Where learned state lives in the state directory (`--state DIR`), and how the tools load it.

use std::path::{Path, PathBuf};

use robotd::config::Config;
use robotd::reasoning::{BehaviourSelector, LinkMatrix};

use super::{Failure, bad_input};

/// The format tag of the Q-table file.
pub const Q_TABLE_FORMAT: &str = "robotd-q-table";

pub use robotd::reasoning::links_path;

/// The Q-table the last CRR experiment learned.
pub fn q_table_path(state: &Path) -> PathBuf {
    state.join("decision").join("q-table.json")
}

/// The Q-table file: what a CRR experiment learned.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QTableFile {
    /// [`Q_TABLE_FORMAT`].
    pub format: String,
    /// 1.
    pub version: u32,
    /// The experiment that learned it (`crr-es1` or `crr-es2`).
    pub experiment: String,
    /// Its entries.
    pub entries: Vec<QTableEntry>,
}

/// One learned value.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QTableEntry {
    /// The MDP state's id.
    pub state: String,
    /// The cue heard ("", "wait" or "go").
    pub heard: String,
    /// The action's name.
    pub action: String,
    /// Q(s, a).
    pub q: f64,
}

impl QTableFile {
    /// Loads and checks the file at `path`: its format and version, the experiment, each
    /// entry's cue and a finite value. An error names the file and the entry.
    pub fn load(path: &Path) -> Result<Self, Failure> {
        let at = |e: String| bad_input(format!("{}: {e}", path.display()));
        let bytes = robotd::persist::read_bytes(path).map_err(|e| {
            at(format!(
                "{e} (run robotd experiment crr-es1 or crr-es2 first)"
            ))
        })?;
        let f: Self =
            serde_json::from_slice(&bytes).map_err(|e| at(format!("not a Q-table file: {e}")))?;
        if f.format != Q_TABLE_FORMAT || f.version != 1 {
            return Err(at(format!(
                "format '{}' version {}, expected '{Q_TABLE_FORMAT}' version 1",
                f.format, f.version
            )));
        }
        if !["crr-es1", "crr-es2"].contains(&f.experiment.as_str()) {
            return Err(at(format!(
                "experiment '{}': crr-es1 or crr-es2",
                f.experiment
            )));
        }
        for (i, e) in f.entries.iter().enumerate() {
            if !["", "wait", "go"].contains(&e.heard.as_str()) || !e.q.is_finite() {
                return Err(at(format!(
                    "entry {i} ({} {} {}): heard must be \"\", \"wait\" or \"go\" and q a \
                     finite number, got {:?} and {}",
                    e.state, e.heard, e.action, e.heard, e.q
                )));
            }
        }
        Ok(f)
    }
}

/// The behaviour selector with the link strengths taught so far, and how many
/// recommendations taught them.
pub fn selector(config: &Config, state: &Path) -> Result<(BehaviourSelector, u64), Failure> {
    let (links, n) = LinkMatrix::load_or_new(&links_path(state)).map_err(bad_input)?;
    let s = BehaviourSelector::new(&config.reasoning, links).map_err(bad_input)?;
    Ok((s, n))
}
