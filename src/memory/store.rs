//! Learned memories in the state directory: `memory/procedural.json` and
//! `memory/episodic.json`, versioned, written atomically (a crash mid-write leaves the previous
//! version).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::episodic::EpisodicMemory;
use super::procedural::{ProceduralConfig, ProceduralMemory};

const FORMAT: &str = "robotd-procedural-memory";
const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    version: u32,
    memory: ProceduralMemory,
}

/// The procedural memory's file, relative to the state directory.
pub const PROCEDURAL_FILE: &str = "memory/procedural.json";

/// The file in `state`.
pub fn procedural_path(state: &Path) -> PathBuf {
    state.join(PROCEDURAL_FILE)
}

/// Loads the procedural memory from `state`, or a new one from `config` if there is none.
pub fn load_procedural(
    state: &Path,
    config: &ProceduralConfig,
) -> Result<ProceduralMemory, String> {
    let path = procedural_path(state);
    if !path.exists() {
        return ProceduralMemory::new(config).map_err(|e| format!("[memory.procedural]: {e}"));
    }
    let bytes =
        crate::persist::read_bytes(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let f: File = serde_json::from_slice(&bytes)
        .map_err(|e| format!("{}: not a procedural memory file: {e}", path.display()))?;
    if f.format != FORMAT || f.version != VERSION {
        return Err(format!(
            "{}: format '{}' version {}, expected '{FORMAT}' version {VERSION}",
            path.display(),
            f.format,
            f.version
        ));
    }
    let mut m = f.memory;
    m.check().map_err(|e| format!("{}: {e}", path.display()))?;
    if !m.built_with(config) {
        tracing::warn!(
            "{}: this memory was learned with other [memory.procedural] settings than this \
             run's, and keeps its own (learning and recall go on with them); to learn with the \
             new ones, learn into an empty state directory (--state DIR)",
            path.display()
        );
    }
    Ok(m)
}

/// `memory` as its file holds it.
pub fn procedural_bytes(memory: &ProceduralMemory) -> Vec<u8> {
    let f = File {
        format: FORMAT.into(),
        version: VERSION,
        memory: memory.clone(),
    };
    serde_json::to_vec(&f).expect("memories serialise")
}

/// Saves `memory` into `state` atomically.
pub fn save_procedural(state: &Path, memory: &ProceduralMemory) -> Result<PathBuf, String> {
    let path = procedural_path(state);
    crate::persist::write_atomic(&path, &procedural_bytes(memory))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}

const EPISODIC_FORMAT: &str = "robotd-episodic-memory";

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct EpisodicFile {
    format: String,
    version: u32,
    memory: EpisodicMemory,
}

/// The episodic memory's file in `state`.
pub fn episodic_path(state: &Path) -> PathBuf {
    state.join("memory").join("episodic.json")
}

/// Loads the episodic memory from `state` (empty if there is none).
pub fn load_episodic(state: &Path) -> Result<EpisodicMemory, String> {
    let path = episodic_path(state);
    if !path.exists() {
        return Ok(EpisodicMemory::new());
    }
    let bytes =
        crate::persist::read_bytes(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let f: EpisodicFile = serde_json::from_slice(&bytes)
        .map_err(|e| format!("{}: not an episodic memory file: {e}", path.display()))?;
    if f.format != EPISODIC_FORMAT || f.version != VERSION {
        return Err(format!(
            "{}: format '{}' version {}, expected '{EPISODIC_FORMAT}' version {VERSION}",
            path.display(),
            f.format,
            f.version
        ));
    }
    Ok(f.memory)
}

/// Saves the episodic memory into `state` atomically.
pub fn save_episodic(state: &Path, memory: &EpisodicMemory) -> Result<PathBuf, String> {
    let path = episodic_path(state);
    let f = EpisodicFile {
        format: EPISODIC_FORMAT.into(),
        version: VERSION,
        memory: memory.clone(),
    };
    let bytes = serde_json::to_vec(&f).expect("memories serialise");
    crate::persist::write_atomic(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(path)
}
