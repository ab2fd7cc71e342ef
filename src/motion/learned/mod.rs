//! Motions learned from demonstrations (iOA section 2.3.3): time-indexed demonstrations are
//! modelled by a Gaussian mixture over (t, x), Gaussian mixture regression gives the mean motion
//! and its covariance, and a movement primitive learned from the mean morphs it to a new start
//! and goal ([`crate::motion::learned::morph`]).

pub mod gmm;
pub mod morph;
pub mod profile;

use std::path::Path;

use gmm::{FitSettings, Gmm, GmmError};
use morph::{Dmp, DmpSettings, MorphError};

/// One demonstration: rows of (t, values...) with a header naming the columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// Column names after `t`.
    pub columns: Vec<String>,
    /// Times (s), increasing.
    pub t: Vec<f64>,
    /// Values per row.
    pub rows: Vec<Vec<f64>>,
}

/// Why demonstrations could not be read or learned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnError {
    /// A file problem, with the file named.
    #[error("{path}: {message}")]
    File { path: String, message: String },
    /// No demonstration given.
    #[error("no demonstrations")]
    None,
    /// Demonstrations with different columns.
    #[error("demonstration {index} has columns {got:?}; the first has {want:?}")]
    Columns {
        index: usize,
        got: Vec<String>,
        want: Vec<String>,
    },
    /// The mixture could not be fitted.
    #[error(transparent)]
    Gmm(#[from] GmmError),
    /// The primitive could not be learned or rolled out.
    #[error(transparent)]
    Morph(#[from] MorphError),
}

impl Demonstration {
    /// Reads a CSV file whose header is `t,<names...>` (lines starting with `#` are comments).
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        let err = |message: String| LearnError::File {
            path: path.display().to_string(),
            message,
        };
        let text = crate::persist::read_text(path).map_err(|e| err(format!("cannot read: {e}")))?;
        Self::parse(&text).map_err(err)
    }

    /// Parses CSV text.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) = lines.next().ok_or("the file is empty")?;
        let cols: Vec<String> = header.split(',').map(|c| c.trim().to_owned()).collect();
        if cols.first().map(String::as_str) != Some("t") || cols.len() < 2 {
            return Err(format!(
                "the header must be 't,<column>,...'; it is '{header}'"
            ));
        }
        let mut t = Vec::new();
        let mut rows = Vec::new();
        for (ln, line) in lines {
            let vals: Vec<f64> = line
                .split(',')
                .map(|v| {
                    v.trim()
                        .parse::<f64>()
                        .map_err(|_| format!("line {}: '{}' is not a number", ln + 1, v.trim()))
                })
                .collect::<Result<_, _>>()?;
            if vals.len() != cols.len() {
                return Err(format!(
                    "line {}: {} values for {} columns",
                    ln + 1,
                    vals.len(),
                    cols.len()
                ));
            }
            if vals.iter().any(|v| !v.is_finite()) {
                return Err(format!("line {}: a value is NaN or infinite", ln + 1));
            }
            if t.last().is_some_and(|&l| vals[0] <= l) {
                return Err(format!("line {}: time does not increase", ln + 1));
            }
            t.push(vals[0]);
            rows.push(vals[1..].to_vec());
        }
        if rows.len() < 3 {
            return Err(format!(
                "{} samples; a demonstration needs at least 3",
                rows.len()
            ));
        }
        Ok(Self {
            columns: cols[1..].to_vec(),
            t,
            rows,
        })
    }

    /// Writes it as CSV text.
    pub fn to_csv(&self) -> String {
        let mut out = format!("t,{}\n", self.columns.join(","));
        for (t, r) in self.t.iter().zip(&self.rows) {
            out.push_str(&format!("{t:.4}"));
            for v in r {
                out.push_str(&format!(",{v:.6}"));
            }
            out.push('\n');
        }
        out
    }

    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0) - self.t[0]
    }
}

/// A motion learned from demonstrations.
#[derive(Debug, Clone)]
pub struct LearnedMotion {
    /// Column names.
    pub columns: Vec<String>,
    /// The mixture over (normalised time, values).
    pub gmm: Gmm,
    /// The mean motion by GMR, one row per step.
    pub mean: Vec<Vec<f64>>,
    /// Its variance per row and column.
    pub variance: Vec<Vec<f64>>,
    /// Step of `mean` (s).
    pub dt: f64,
    /// The primitive learned from the mean.
    pub dmp: Dmp,
}

impl LearnedMotion {
    /// Learns from `demos`: a GMM with `k` components (or chosen by BIC up to 10) over time
    /// normalised to the mean duration, the GMR mean over `steps` steps, and a primitive.
    pub fn learn(
        demos: &[Demonstration],
        k: Option<usize>,
        steps: usize,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let first = demos.first().ok_or(LearnError::None)?;
        for (i, d) in demos.iter().enumerate() {
            if d.columns != first.columns {
                return Err(LearnError::Columns {
                    index: i,
                    got: d.columns.clone(),
                    want: first.columns.clone(),
                });
            }
        }
        let duration = demos.iter().map(Demonstration::duration).sum::<f64>() / demos.len() as f64;
        // Time-index every demonstration onto [0, duration].
        let mut samples = Vec::new();
        for d in demos {
            let (t0, span) = (d.t[0], d.duration());
            for (t, r) in d.t.iter().zip(&d.rows) {
                let mut row = vec![(t - t0) / span * duration];
                row.extend_from_slice(r);
                samples.push(row);
            }
        }
        let fit = FitSettings {
            seed,
            reg: 1e-6,
            ..FitSettings::default()
        };
        let (gmm, _) = match k {
            Some(k) => Gmm::fit(&samples, k, &fit)?,
            None => Gmm::fit_bic(&samples, 10, &fit)?,
        };
        let dim = first.columns.len();
        let outputs: Vec<usize> = (1..=dim).collect();
        let gmr = gmm.regressor(&[0], &outputs)?;
        let steps = steps.max(3);
        let dt = duration / (steps - 1) as f64;
        let mut mean = Vec::with_capacity(steps);
        let mut variance = Vec::with_capacity(steps);
        for i in 0..steps {
            let (m, c) = gmr.predict(&[i as f64 * dt]);
            mean.push(m.iter().copied().collect());
            variance.push((0..dim).map(|j| c[(j, j)]).collect());
        }
        let dmp = Dmp::learn(&mean, dt, DmpSettings::default())?;
        Ok(Self {
            columns: first.columns.clone(),
            gmm,
            mean,
            variance,
            dt,
            dmp,
        })
    }

    /// Duration of the mean motion (s).
    pub fn duration(&self) -> f64 {
        self.dt * (self.mean.len() - 1) as f64
    }

    /// The motion morphed to start at `start` and end at `goal`, one row per `dt`, lasting the
    /// learned duration plus `settle` seconds for the primitive to converge.
    pub fn morph(
        &self,
        start: &[f64],
        goal: &[f64],
        settle: f64,
    ) -> Result<Vec<Vec<f64>>, LearnError> {
        Ok(self
            .dmp
            .rollout(start, goal, self.dt, self.duration() + settle)?)
    }

    /// The part of the mean motion from row `from` to row `to` (inclusive), learned as its own
    /// primitive and morphed to start at `start` and end at `goal`, lasting as long as that
    /// part plus `settle` seconds. A skill carried out in phases (a pour's tipping, then its
    /// holding and righting) plays its phases so, each from where the last one left off.
    pub fn morph_part(
        &self,
        from: usize,
        to: usize,
        start: &[f64],
        goal: &[f64],
        settle: f64,
    ) -> Result<Vec<Vec<f64>>, LearnError> {
        let to = to.min(self.mean.len() - 1);
        let part = self.mean.get(from..=to).unwrap_or(&[]);
        let dmp = Dmp::learn(part, self.dt, DmpSettings::default())?;
        Ok(dmp.rollout(start, goal, self.dt, dmp.tau + settle)?)
    }
}
