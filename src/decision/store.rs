//! The Q-table in the state directory (`STATE/decision/q-table.json`): what a CRR experiment or
//! run learned, read back by the next run (carry-over) and by `robotd decision show`. Written
//! atomically.

use std::path::{Path, PathBuf};

use super::cycle::LearnedTable;

/// The format tag of the Q-table file.
pub const Q_TABLE_FORMAT: &str = "robotd-q-table";

/// The file's version: 2 added the MDP's name and the decisions made in each state. A file of
/// version 1 knew neither, and is refused rather than read as one that never explored.
pub const Q_TABLE_VERSION: u32 = 2;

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
    /// [`Q_TABLE_VERSION`].
    pub version: u32,
    /// The experiment or task that learned it (one of [`LEARNERS`]).
    pub experiment: String,
    /// The name of the MDP it was learned on.
    pub mdp: String,
    /// Its entries.
    pub entries: Vec<QTableEntry>,
    /// How many decisions were made in each state (what exploration decays with).
    pub decisions: Vec<QTableDecisions>,
}

/// How many decisions were made in one state.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QTableDecisions {
    /// The MDP state's id.
    pub state: String,
    /// The cue heard ("" for none).
    pub heard: String,
    /// The number of decisions.
    pub n: u64,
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
        // The format and version first, so that an older file is named as one, not as a file
        // missing a field.
        #[derive(serde::Deserialize)]
        struct Tag {
            format: Option<String>,
            version: Option<u32>,
        }
        let tag: Tag =
            serde_json::from_slice(&bytes).map_err(|e| at(format!("not a Q-table file: {e}")))?;
        let (format, version) = (tag.format.unwrap_or_default(), tag.version.unwrap_or(0));
        if format != Q_TABLE_FORMAT || version != Q_TABLE_VERSION {
            return Err(at(format!(
                "format '{format}' version {version}, expected '{Q_TABLE_FORMAT}' version \
                 {Q_TABLE_VERSION}{}",
                if format == Q_TABLE_FORMAT && version < Q_TABLE_VERSION {
                    " (an older robotd's, which did not keep the decisions made in each state: \
                     remove it to learn again from nothing)"
                } else {
                    ""
                }
            )));
        }
        let f: Self =
            serde_json::from_slice(&bytes).map_err(|e| at(format!("not a Q-table file: {e}")))?;
        if !LEARNERS.contains(&f.experiment.as_str()) {
            return Err(at(format!(
                "experiment '{}': one of {}",
                f.experiment,
                LEARNERS.join(", ")
            )));
        }
        let cue = |c: &str| c.chars().all(|c| c.is_ascii_lowercase());
        for (i, e) in f.entries.iter().enumerate() {
            if !cue(&e.heard) || !e.q.is_finite() {
                return Err(at(format!(
                    "entry {i} ({} {} {}): heard must be \"\" or a lowercase cue word and q a \
                     finite number, got {:?} and {}",
                    e.state, e.heard, e.action, e.heard, e.q
                )));
            }
        }
        for (i, d) in f.decisions.iter().enumerate() {
            if !cue(&d.heard) {
                return Err(at(format!(
                    "decisions {i} ({} {}): heard must be \"\" or a lowercase cue word",
                    d.state, d.heard
                )));
            }
        }
        Ok(f)
    }

    /// What it holds, as the cognitive cycle takes it.
    pub fn learned(&self) -> LearnedTable {
        LearnedTable {
            mdp: self.mdp.clone(),
            q: self
                .entries
                .iter()
                .map(|e| (e.state.clone(), e.heard.clone(), e.action.clone(), e.q))
                .collect(),
            decisions: self
                .decisions
                .iter()
                .map(|d| (d.state.clone(), d.heard.clone(), d.n))
                .collect(),
        }
    }
}

/// Saves `learned` (learned by `experiment`) into `state` atomically.
pub fn save_q_table(
    state: &Path,
    learned: &LearnedTable,
    experiment: &str,
) -> Result<PathBuf, String> {
    let v = QTableFile {
        format: Q_TABLE_FORMAT.into(),
        version: Q_TABLE_VERSION,
        experiment: experiment.into(),
        mdp: learned.mdp.clone(),
        entries: learned
            .q
            .iter()
            .map(|(s, c, a, q)| QTableEntry {
                state: s.clone(),
                heard: c.clone(),
                action: a.clone(),
                q: *q,
            })
            .collect(),
        decisions: learned
            .decisions
            .iter()
            .map(|(s, c, n)| QTableDecisions {
                state: s.clone(),
                heard: c.clone(),
                n: *n,
            })
            .collect(),
    };
    let p = q_table_path(state);
    let bytes = serde_json::to_vec_pretty(&v).map_err(|e| format!("{}: {e}", p.display()))?;
    crate::persist::write_atomic(&p, &bytes).map_err(|e| format!("{}: {e}", p.display()))?;
    Ok(p)
}
