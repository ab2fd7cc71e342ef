//! The Q-table in the state directory (`STATE/decision/q-table.json`): what a CRR experiment or
//! run learned, read back by the next run (carry-over) and by `robotd decision show`. Written
//! atomically.

use std::path::{Path, PathBuf};

use super::cycle::QEntry;

/// The format tag of the Q-table file.
pub const Q_TABLE_FORMAT: &str = "robotd-q-table";

/// What may have learned a Q-table: the model's experiments (`robotd experiment`) and the
/// TX-40's run tasks of the same names (`robotd run --task`), and the whole task.
pub const LEARNERS: [&str; 3] = ["crr-es1", "crr-es2", "crr-reach"];

/// The Q-table file in `state`.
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
    /// The experiment or task that learned it (one of [`LEARNERS`]).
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
    /// The cue heard ("" for none).
    pub heard: String,
    /// The action's name.
    pub action: String,
    /// Q(s, a).
    pub q: f64,
}

impl QTableFile {
    /// Loads and checks the file at `path`: its format and version, the learner, each entry's
    /// cue (a lowercase word or "") and a finite value. An error names the file and the entry.
    pub fn load(path: &Path) -> Result<Self, String> {
        let at = |e: String| format!("{}: {e}", path.display());
        let bytes = crate::persist::read_bytes(path).map_err(|e| at(e.to_string()))?;
        let f: Self =
            serde_json::from_slice(&bytes).map_err(|e| at(format!("not a Q-table file: {e}")))?;
        if f.format != Q_TABLE_FORMAT || f.version != 1 {
            return Err(at(format!(
                "format '{}' version {}, expected '{Q_TABLE_FORMAT}' version 1",
                f.format, f.version
            )));
        }
        if !LEARNERS.contains(&f.experiment.as_str()) {
            return Err(at(format!(
                "experiment '{}': one of {}",
                f.experiment,
                LEARNERS.join(", ")
            )));
        }
        for (i, e) in f.entries.iter().enumerate() {
            if !e.heard.chars().all(|c| c.is_ascii_lowercase()) || !e.q.is_finite() {
                return Err(at(format!(
                    "entry {i} ({} {} {}): heard must be \"\" or a lowercase cue word and q a \
                     finite number, got {:?} and {}",
                    e.state, e.heard, e.action, e.heard, e.q
                )));
            }
        }
        Ok(f)
    }

    /// The entries as the cognitive cycle takes them.
    pub fn entries(&self) -> Vec<QEntry> {
        self.entries
            .iter()
            .map(|e| (e.state.clone(), e.heard.clone(), e.action.clone(), e.q))
            .collect()
    }
}

/// Saves `learned` (learned by `experiment`) into `state` atomically.
pub fn save_q_table(state: &Path, learned: &[QEntry], experiment: &str) -> Result<PathBuf, String> {
    let v = QTableFile {
        format: Q_TABLE_FORMAT.into(),
        version: 1,
        experiment: experiment.into(),
        entries: learned
            .iter()
            .map(|(s, c, a, q)| QTableEntry {
                state: s.clone(),
                heard: c.clone(),
                action: a.clone(),
                q: *q,
            })
            .collect(),
    };
    let p = q_table_path(state);
    let bytes = serde_json::to_vec_pretty(&v).map_err(|e| format!("{}: {e}", p.display()))?;
    crate::persist::write_atomic(&p, &bytes).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(p)
}
