//! Objects the CNN has no class for: a novelty detector on the network's penultimate features,
//! so that an unknown object is reported as "unknown" instead of being forced into the class
//! whose softmax happens to win (a closed-set softmax gives a green ball "watering pot" at 1.00).
//!
//! The detector is the Mahalanobis one of Lee, Lee, Lee and Shin, "A Simple Unified Framework for
//! Detecting Out-of-Distribution Samples and Adversarial Attacks" (NeurIPS 2018): the features
//! f(x) of each known class c are modelled as a Gaussian with its own mean mu_c and one covariance
//! Sigma shared by all classes (their eq. 1), and a crop's novelty is its distance to the closest
//! class,
//!
//! ```text
//! M(x) = min_c sqrt( (f(x) - mu_c)^T Sigma^-1 (f(x) - mu_c) )        (Lee et al., eq. 2)
//! ```
//!
//! A crop is of a known class when M(x) is at most a threshold. Open choices, stated:
//! - Sigma is shrunk towards a scaled identity, (1 - a) S + a tr(S)/d I, so that it can be
//!   inverted from a few thousand crops of a 128-dimensional feature (a = `shrinkage`).
//! - The threshold is the `quantile` (0.995) of M over the calibration crops, which are rendered
//!   by robotd itself from scenes of a seed the network was not trained on
//!   (`robotd dataset --calibrate`): about 1 known crop in 200 is then called unknown.
//! - Lee et al.'s input preprocessing and feature ensemble are not used: one layer, no gradient.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// The file format's version.
pub const FORMAT: u32 = 1;

/// How the detector was calibrated (recorded in its file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// Scenes rendered.
    pub scenes: u64,
    /// Their dataset seed.
    pub seed: u64,
    /// Crops the statistics were taken from, per class (in class order).
    pub crops: Vec<usize>,
}

/// The detector as stored (`<model>.openset.json` beside the model).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenSetFile {
    /// [`FORMAT`].
    pub format: u32,
    /// The network layer whose output is the feature f(x).
    pub layer: String,
    /// The known classes, in the network's output order.
    pub classes: Vec<String>,
    /// mu_c, one row per class.
    pub means: Vec<Vec<f64>>,
    /// The shared, shrunk covariance Sigma, row-major (d x d).
    pub covariance: Vec<f64>,
    /// The shrinkage a towards the scaled identity.
    pub shrinkage: f64,
    /// The quantile of the calibration crops' M(x) taken as the threshold.
    pub quantile: f64,
    /// The threshold on M(x).
    pub threshold: f64,
    /// Where the statistics came from.
    pub calibration: Calibration,
}

/// Why a detector cannot be fitted or loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OpenSetError {
    /// The file's content does not make a detector.
    #[error("{0}")]
    Invalid(String),
}

/// A fitted detector, ready to score features.
#[derive(Debug, Clone)]
pub struct OpenSet {
    file: OpenSetFile,
    /// W = L^-1 for Sigma = L L^T: M(x) = min_c |W f(x) - W mu_c|.
    whitening: DMatrix<f64>,
    whitened_means: Vec<DVector<f64>>,
}

impl OpenSet {
    /// Fits the detector to `features` labelled with `labels` (indices into `classes`), with
    /// shrinkage `shrinkage` in [0, 1] and the threshold at `quantile` in (0, 1].
    pub fn fit(
        layer: &str,
        classes: &[String],
        features: &[Vec<f32>],
        labels: &[usize],
        shrinkage: f64,
        quantile: f64,
        calibration: (u64, u64),
    ) -> Result<Self, OpenSetError> {
        let invalid = |m: String| OpenSetError::Invalid(m);
        if features.len() != labels.len() {
            return Err(invalid(format!(
                "{} features but {} labels",
                features.len(),
                labels.len()
            )));
        }
        let d = features.first().map_or(0, Vec::len);
        if d == 0 || features.iter().any(|f| f.len() != d) {
            return Err(invalid(
                "the features are empty or of different lengths".into(),
            ));
        }
        if !((0.0..=1.0).contains(&shrinkage) && quantile > 0.0 && quantile <= 1.0) {
            return Err(invalid(format!(
                "shrinkage {shrinkage} must be in [0, 1] and quantile {quantile} in (0, 1]"
            )));
        }
        let k = classes.len();
        let mut counts = vec![0usize; k];
        let mut means = vec![vec![0.0f64; d]; k];
        for (f, &l) in features.iter().zip(labels) {
            let Some(m) = means.get_mut(l) else {
                return Err(invalid(format!("label {l} is not one of {k} classes")));
            };
            for (a, &x) in m.iter_mut().zip(f) {
                *a += f64::from(x);
            }
            counts[l] += 1;
        }
        if let Some(c) = counts.iter().position(|&n| n < 2) {
            return Err(invalid(format!(
                "class '{}' has {} calibration crops; at least 2 are needed",
                classes[c], counts[c]
            )));
        }
        for (m, &n) in means.iter_mut().zip(&counts) {
            m.iter_mut().for_each(|a| *a /= n as f64);
        }
        // The shared covariance of the features about their class means (Lee et al., eq. 1).
        let mut s = DMatrix::<f64>::zeros(d, d);
        for (f, &l) in features.iter().zip(labels) {
            let v =
                DVector::from_iterator(d, f.iter().zip(&means[l]).map(|(&x, m)| f64::from(x) - m));
            s.ger(1.0, &v, &v, 1.0);
        }
        s /= features.len() as f64;
        let scale = s.trace() / d as f64;
        let sigma = s * (1.0 - shrinkage) + DMatrix::identity(d, d) * (shrinkage * scale);
        let mut file = OpenSetFile {
            format: FORMAT,
            layer: layer.to_string(),
            classes: classes.to_vec(),
            means,
            covariance: sigma.transpose().as_slice().to_vec(),
            shrinkage,
            quantile,
            threshold: f64::INFINITY,
            calibration: Calibration {
                scenes: calibration.0,
                seed: calibration.1,
                crops: counts,
            },
        };
        let mut open = Self::prepare(file.clone())?;
        let mut m: Vec<f64> = features.iter().map(|f| open.distance(f)).collect();
        m.sort_by(f64::total_cmp);
        let i = ((m.len() as f64 * quantile).ceil() as usize).clamp(1, m.len()) - 1;
        file.threshold = m[i];
        open.file.threshold = m[i];
        Ok(open)
    }

    /// The detector of a stored file, checked: its shapes, its numbers and that its covariance
    /// is positive definite.
    pub fn from_file(file: OpenSetFile) -> Result<Self, OpenSetError> {
        let invalid = |m: String| OpenSetError::Invalid(m);
        if file.format != FORMAT {
            return Err(invalid(format!(
                "format {} is not {FORMAT}, the one this robotd reads",
                file.format
            )));
        }
        if !(file.threshold.is_finite() && file.threshold > 0.0) {
            return Err(invalid(format!(
                "threshold {} must be a number > 0",
                file.threshold
            )));
        }
        Self::prepare(file)
    }

    fn prepare(file: OpenSetFile) -> Result<Self, OpenSetError> {
        let invalid = |m: String| OpenSetError::Invalid(m);
        let k = file.classes.len();
        let d = file.means.first().map_or(0, Vec::len);
        if k == 0 || file.means.len() != k || d == 0 || file.means.iter().any(|m| m.len() != d) {
            return Err(invalid(format!(
                "{} class means for {k} classes, of lengths that differ or are 0",
                file.means.len()
            )));
        }
        if file.covariance.len() != d * d {
            return Err(invalid(format!(
                "the covariance has {} entries; {d} x {d} = {} are needed",
                file.covariance.len(),
                d * d
            )));
        }
        let finite = file
            .means
            .iter()
            .flatten()
            .chain(&file.covariance)
            .all(|v| v.is_finite());
        if !finite {
            return Err(invalid(
                "a mean or covariance entry is not a finite number".into(),
            ));
        }
        let sigma = DMatrix::from_row_slice(d, d, &file.covariance);
        let chol = sigma
            .cholesky()
            .ok_or_else(|| invalid("the covariance is not positive definite".into()))?;
        let l = chol.l();
        let whitening = l
            .solve_lower_triangular(&DMatrix::identity(d, d))
            .ok_or_else(|| invalid("the covariance's Cholesky factor is singular".into()))?;
        let whitened_means = file
            .means
            .iter()
            .map(|m| &whitening * DVector::from_column_slice(m))
            .collect();
        Ok(Self {
            file,
            whitening,
            whitened_means,
        })
    }

    /// The stored form.
    pub fn file(&self) -> &OpenSetFile {
        &self.file
    }

    /// The feature length d.
    pub fn dim(&self) -> usize {
        self.whitening.nrows()
    }

    /// The threshold on [`OpenSet::distance`].
    pub fn threshold(&self) -> f64 {
        self.file.threshold
    }

    /// M(x) of a crop's features `f` (Lee et al., eq. 2); infinite for a feature of the wrong
    /// length.
    pub fn distance(&self, f: &[f32]) -> f64 {
        if f.len() != self.dim() {
            return f64::INFINITY;
        }
        let w = &self.whitening * DVector::from_iterator(f.len(), f.iter().map(|&x| f64::from(x)));
        self.whitened_means
            .iter()
            .map(|m| (&w - m).norm())
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether features `f` are of one of the known classes.
    pub fn is_known(&self, f: &[f32]) -> bool {
        self.distance(f) <= self.file.threshold
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Two classes in 3-D, unit spread along x and 0.1 along y and z: Gaussian draws.
    fn clusters(n: usize, seed: u64) -> (Vec<Vec<f32>>, Vec<usize>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut g = || {
            let (u1, u2): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let mut f = Vec::new();
        let mut l = Vec::new();
        for i in 0..n {
            let c = i % 2;
            let x = if c == 0 { 0.0 } else { 10.0 };
            f.push(vec![
                (x + g()) as f32,
                (0.1 * g()) as f32,
                (0.1 * g()) as f32,
            ]);
            l.push(c);
        }
        (f, l)
    }

    fn names() -> Vec<String> {
        vec!["a".into(), "b".into()]
    }

    #[test]
    fn a_point_off_every_class_is_novel_and_the_calibration_quantile_holds() {
        let (f, l) = clusters(4000, 1);
        let open = OpenSet::fit("f", &names(), &f, &l, 0.0, 0.99, (0, 0)).unwrap();
        // 1 % of the calibration crops lie beyond the threshold (by construction), and about
        // as many of fresh draws.
        let (g, _) = clusters(4000, 2);
        let beyond = g.iter().filter(|x| !open.is_known(x)).count();
        assert!((15..=70).contains(&beyond), "{beyond} of 4000 beyond");
        // The Mahalanobis distance weighs directions by their spread: 0.5 off in y (5 sigma) is
        // novel, 0.5 off in x (half a sigma) is not.
        assert!(open.is_known(&[0.5, 0.0, 0.0]));
        assert!(!open.is_known(&[0.0, 0.5, 0.0]));
        assert!(!open.is_known(&[5.0, 0.0, 0.0]), "between the classes");
        assert!(open.is_known(&[10.2, 0.05, 0.0]));
        assert_eq!(open.distance(&[0.0, 0.0]), f64::INFINITY);
    }

    #[test]
    fn a_stored_detector_loads_back_and_a_damaged_one_is_refused() {
        let (f, l) = clusters(400, 3);
        let open = OpenSet::fit("f", &names(), &f, &l, 0.1, 0.995, (400, 3)).unwrap();
        let json = serde_json::to_string(open.file()).unwrap();
        let back = OpenSet::from_file(serde_json::from_str(&json).unwrap()).unwrap();
        assert_eq!(back.distance(&f[0]), open.distance(&f[0]));
        let mut bad = open.file().clone();
        bad.covariance[0] = -1.0;
        assert!(
            OpenSet::from_file(bad)
                .unwrap_err()
                .to_string()
                .contains("positive definite")
        );
        let mut bad = open.file().clone();
        bad.means[1].pop();
        assert!(OpenSet::from_file(bad).is_err());
        let mut bad = open.file().clone();
        bad.threshold = f64::NAN;
        assert!(OpenSet::from_file(bad).is_err());
        let mut bad = open.file().clone();
        bad.format = 9;
        assert!(
            OpenSet::from_file(bad)
                .unwrap_err()
                .to_string()
                .contains("format 9")
        );
        // Fitting needs two crops of every class.
        let e = OpenSet::fit("f", &names(), &f[..1], &l[..1], 0.1, 0.99, (0, 0)).unwrap_err();
        assert!(e.to_string().contains("class 'a' has 1"), "{e}");
    }
}
