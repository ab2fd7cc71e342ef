//! The learning module (iOA section 2.3.2, eq. (5)): the knowledge link strength matrix L, which
//! weights each behaviour's partial evaluations in eq. (4), learned from behaviours a person
//! recommends, and kept in the state directory across restarts.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::behaviour::{Behaviour, SITUATIONS};

/// The link strength matrix L = (l_ij), one row per behaviour, one column per situational input.
///
/// As in the paper, the learned strengths start at 1.0 and eq. (5) adds to them; the matrix used
/// in eq. (4) is their normalised copy (all l_ij summing to 1). Keeping the raw strengths makes
/// eta's size relative to the initial 1.0, not to 1/28.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkMatrix {
    raw: Vec<[f64; SITUATIONS]>,
    l: Vec<[f64; SITUATIONS]>,
}

/// Why a link matrix could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The file is not a link matrix.
    #[error("{path}: not a link-strength file: {message}")]
    Format { path: String, message: String },
    /// The entries are negative, not numbers, or all zero.
    #[error("{path}: {message}")]
    Invalid { path: String, message: String },
}

/// The versioned file format of `links.json`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LinkFile {
    format: String,
    version: u32,
    behaviours: Vec<Behaviour>,
    situations: Vec<String>,
    /// The learned, unnormalised strengths (eq. (4) uses them normalised).
    l: Vec<[f64; SITUATIONS]>,
    recommendations: u64,
}

/// The largest link strength a file may hold: far more than a trillion recommendations of
/// eq. (5) make, and small enough that the 32 strengths sum without overflow.
pub const MAX_STRENGTH: f64 = 1e12;

const FORMAT: &str = "robotd-link-strengths";
const VERSION: u32 = 1;

impl Default for LinkMatrix {
    fn default() -> Self {
        Self::new()
    }
}

/// Where the link strengths live in a state directory: `reasoning/links.json`, shared by
/// `robotd teach` and the running selector.
pub fn links_path(state: &Path) -> PathBuf {
    state.join("reasoning").join("links.json")
}

impl LinkMatrix {
    /// All l_ij = 1 (eq. (5)'s initial state).
    pub fn new() -> Self {
        let mut m = Self {
            raw: vec![[1.0; SITUATIONS]; Behaviour::ALL.len()],
            l: Vec::new(),
        };
        m.normalise();
        m
    }

    /// Builds a matrix from rows (one per behaviour, b1 first); rejects negative or non-finite
    /// entries and an all-zero matrix. Rows for Table 2's seven behaviours alone (what robotd
    /// saved before push down, b8) get b8's at eq. (5)'s initial 1.
    pub fn from_rows(mut rows: Vec<[f64; SITUATIONS]>) -> Result<Self, String> {
        if rows.len() == Behaviour::TABLE_2 {
            rows.push([1.0; SITUATIONS]);
        }
        if rows.len() != Behaviour::ALL.len() {
            return Err(format!(
                "{} rows for {} behaviours",
                rows.len(),
                Behaviour::ALL.len()
            ));
        }
        if let Some(v) = rows
            .iter()
            .flatten()
            .find(|v| !(v.is_finite() && (0.0..=MAX_STRENGTH).contains(*v)))
        {
            return Err(format!(
                "a link strength of {v:e}: each must be within [0, {MAX_STRENGTH:e}] (eq. (5) \
                 adds at most eta per recommendation; larger sums overflow eq. (4)'s \
                 normalisation, and every E(b) becomes 0)"
            ));
        }
        if rows.iter().flatten().sum::<f64>() <= 0.0 {
            return Err("the link strengths sum to zero: nothing could be selected".into());
        }
        let mut m = Self {
            raw: rows,
            l: Vec::new(),
        };
        m.normalise();
        Ok(m)
    }

    /// Normalised row l_i for behaviour `b` (as used in eq. (4)).
    pub fn row(&self, b: Behaviour) -> &[f64; SITUATIONS] {
        &self.l[b.index()]
    }

    /// All normalised rows.
    pub fn rows(&self) -> &[[f64; SITUATIONS]] {
        &self.l
    }

    /// The learned (unnormalised) strengths.
    pub fn raw_rows(&self) -> &[[f64; SITUATIONS]] {
        &self.raw
    }

    fn normalise(&mut self) {
        let sum: f64 = self.raw.iter().flatten().sum();
        self.l = self
            .raw
            .iter()
            .map(|r| std::array::from_fn(|j| r[j] / sum))
            .collect();
    }

    /// eq. (5): l_rj <- l_rj + eta h_rj for the recommended behaviour r; the normalised copy
    /// is refreshed.
    pub fn learn(&mut self, recommended: Behaviour, h: &[f64; SITUATIONS], eta: f64) {
        for (l, &hj) in self.raw[recommended.index()].iter_mut().zip(h) {
            *l += eta * hj;
        }
        self.normalise();
    }

    /// Loads `path`, or the initial matrix if it does not exist.
    pub fn load_or_new(path: &Path) -> Result<(Self, u64), LinkError> {
        if !path.exists() {
            return Ok((Self::new(), 0));
        }
        let p = path.display().to_string();
        let bytes = crate::persist::read_bytes(path).map_err(|source| LinkError::Io {
            path: p.clone(),
            source,
        })?;
        let f: LinkFile = serde_json::from_slice(&bytes).map_err(|e| LinkError::Format {
            path: p.clone(),
            message: e.to_string(),
        })?;
        if f.format != FORMAT || f.version != VERSION {
            return Err(LinkError::Format {
                path: p,
                message: format!(
                    "format '{}' version {}, expected '{FORMAT}' version {VERSION}",
                    f.format, f.version
                ),
            });
        }
        // A file written before push down (b8) was carried out holds Table 2's seven: b8 then
        // starts from the unlearned strength ([`Self::from_rows`]).
        if f.behaviours != Behaviour::ALL && f.behaviours != Behaviour::ALL[..Behaviour::TABLE_2] {
            return Err(LinkError::Format {
                path: p,
                message: "the behaviours are not b1..b8 (or Table 2's b1..b7) in order".into(),
            });
        }
        let m = Self::from_rows(f.l).map_err(|message| LinkError::Invalid { path: p, message })?;
        Ok((m, f.recommendations))
    }

    /// Writes the matrix to `path` atomically.
    pub fn save(&self, path: &Path, recommendations: u64) -> Result<(), LinkError> {
        let f = LinkFile {
            format: FORMAT.into(),
            version: VERSION,
            behaviours: Behaviour::ALL.to_vec(),
            situations: (1..=SITUATIONS).map(|j| format!("s{j}")).collect(),
            l: self.raw.clone(),
            recommendations,
        };
        let bytes = serde_json::to_vec_pretty(&f).expect("link files serialise");
        crate::persist::write_atomic(path, &bytes).map_err(|source| LinkError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq5_update_then_normalise() {
        let mut m = LinkMatrix::new();
        // Initially 32 strengths of 1.0 (8 behaviours, 4 situations), used as 1/32 each.
        assert!((m.row(Behaviour::Grasp)[0] - 1.0 / 32.0).abs() < 1e-15);
        m.learn(Behaviour::Grasp, &[1.0, 0.5, 0.0, 0.0], 0.2);
        // Raw grasp row = 1 + 0.2 (1, .5, 0, 0); total = 32 + 0.3.
        assert_eq!(m.raw_rows()[Behaviour::Grasp.index()], [1.2, 1.1, 1.0, 1.0]);
        let total = 32.3;
        assert!((m.row(Behaviour::Grasp)[0] - 1.2 / total).abs() < 1e-12);
        assert!((m.row(Behaviour::Grasp)[1] - 1.1 / total).abs() < 1e-12);
        assert!((m.row(Behaviour::Pour)[3] - 1.0 / total).abs() < 1e-12);
        let sum: f64 = m.rows().iter().flatten().sum();
        assert!((sum - 1.0).abs() < 1e-12);
    }

    #[test]
    fn zero_matrix_is_rejected_and_files_round_trip() {
        assert!(
            LinkMatrix::from_rows(vec![[0.0; 4]; Behaviour::ALL.len()])
                .unwrap_err()
                .contains("sum to zero")
        );
        let dir = std::env::temp_dir().join(format!("robotd-links-{}", std::process::id()));
        let p = dir.join("links.json");
        let mut m = LinkMatrix::new();
        m.learn(Behaviour::Move, &[0.0, 0.0, 1.0, 0.2], 0.5);
        m.save(&p, 3).unwrap();
        let (back, n) = LinkMatrix::load_or_new(&p).unwrap();
        assert_eq!(n, 3);
        assert_eq!(back, m);
        std::fs::write(&p, b"{ not json").unwrap();
        assert!(matches!(
            LinkMatrix::load_or_new(&p),
            Err(LinkError::Format { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
