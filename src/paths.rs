//! Where robotd finds its data (`robots/`, `tasks/`, `config/`).

use std::path::{Path, PathBuf};

/// The directory holding `robots/` and `tasks/`.
#[derive(Debug, Clone)]
pub struct DataRoot(PathBuf);

impl DataRoot {
    /// `ROBOTD_DATA` if set, else the current directory if it has `robots/`, else the source
    /// tree robotd was built from.
    pub fn locate() -> Self {
        if let Some(p) = std::env::var_os("ROBOTD_DATA") {
            return Self(PathBuf::from(p));
        }
        if Path::new("robots").is_dir() && Path::new("tasks").is_dir() {
            return Self(PathBuf::from("."));
        }
        Self(PathBuf::from(env!("CARGO_MANIFEST_DIR")))
    }

    /// A data root at `dir`.
    pub fn at(dir: impl Into<PathBuf>) -> Self {
        Self(dir.into())
    }

    /// `robots/`.
    pub fn robots(&self) -> PathBuf {
        self.0.join("robots")
    }

    /// `tasks/`.
    pub fn tasks(&self) -> PathBuf {
        self.0.join("tasks")
    }

    /// `pipelines/`: the graphs of nodes and topics.
    pub fn pipelines(&self) -> PathBuf {
        self.0.join("pipelines")
    }

    /// The root itself.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

/// Whether `name` names a file directly in a data directory: not empty, no path separator, no
/// leading '.' (so never `..`).
pub fn is_plain_name(name: &str) -> bool {
    !name.is_empty() && !name.starts_with('.') && !name.contains(['/', '\\', '\0'])
}

/// The stems of the `*.toml` files directly in `dir`, sorted (empty if `dir` cannot be read).
pub fn toml_stems(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (p.extension()? == "toml").then(|| p.file_stem()?.to_str().map(str::to_owned))?
        })
        .collect();
    names.sort();
    names
}
