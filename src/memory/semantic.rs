//! Semantic memory (CRR section 2.5.4, "remembrance of facts", Fig. 2.6): stimuli with a name,
//! a sensory modality and a valence, loaded from task data.

use std::path::Path;

use serde::{Deserialize, Serialize};

/// How a stimulus is sensed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Modality {
    Visual,
    Auditory,
    Proprioceptive,
}

/// How a stimulus feels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Valence {
    Positive,
    Negative,
    Neutral,
}

/// A known stimulus.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stimulus {
    /// Its name ("great", "stop", ...).
    pub name: String,
    /// Its modality.
    pub modality: Modality,
    /// Its valence.
    pub valence: Valence,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StimulusFile {
    stimuli: Vec<Stimulus>,
}

/// The facts the agent knows about stimuli.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SemanticMemory {
    stimuli: Vec<Stimulus>,
}

impl SemanticMemory {
    /// Loads `[[stimuli]]` from a TOML file; names must be unique.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text =
            crate::persist::read_text(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let f: StimulusFile = toml::from_str(&text).map_err(|e| {
            format!(
                "{}: {}",
                path.display(),
                crate::config::describe_toml_error(&text, &e)
            )
        })?;
        let mut names = std::collections::BTreeSet::new();
        for s in &f.stimuli {
            if !names.insert(s.name.as_str()) {
                return Err(format!(
                    "{}: stimulus '{}' is defined twice",
                    path.display(),
                    s.name
                ));
            }
        }
        Ok(Self { stimuli: f.stimuli })
    }

    /// The stimulus named `name`.
    pub fn lookup(&self, name: &str) -> Option<&Stimulus> {
        self.stimuli.iter().find(|s| s.name == name)
    }

    /// All stimuli.
    pub fn stimuli(&self) -> &[Stimulus] {
        &self.stimuli
    }
}
