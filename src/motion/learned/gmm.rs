//! Gaussian mixture models fitted by expectation-maximisation, and Gaussian mixture regression
//! (iOA section 2.3.3: motions learned from demonstrations; Calinon, Guenter and Billard,
//! "On learning, representing and generalizing a task in a humanoid robot", 2007).
//!
//! EM starts from k-means++ seeding (Arthur and Vassilvitskii 2007), regularises every
//! covariance by adding `reg * I`, and stops when the mean log-likelihood improves by less than
//! `tol`. The number of components is given, or chosen by the Bayesian information criterion.

use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};

/// A Gaussian mixture over d-dimensional points.
#[derive(Debug, Clone, PartialEq)]
pub struct Gmm {
    /// Mixing weights (sum 1).
    pub weights: Vec<f64>,
    /// Component means.
    pub means: Vec<DVector<f64>>,
    /// Component covariances.
    pub covariances: Vec<DMatrix<f64>>,
}

/// Why a mixture could not be fitted or used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GmmError {
    /// Fewer samples than the components need.
    #[error("{samples} samples cannot fit {components} components (need at least {need})")]
    TooFewSamples {
        samples: usize,
        components: usize,
        need: usize,
    },
    /// A sample has a NaN or infinite value.
    #[error("sample {row} has a value that is not finite")]
    NotFinite { row: usize },
    /// Samples of different lengths.
    #[error("sample {row} has {got} values; the first has {want}")]
    Dimension { row: usize, got: usize, want: usize },
    /// A covariance stayed singular despite the regularisation.
    #[error("component {0}'s covariance is singular; raise the regularisation")]
    Singular(usize),
    /// A regression asked for input or output dimensions the model does not have.
    #[error("the model has {dim} dimensions; inputs {inputs:?} and outputs {outputs:?} do not fit")]
    BadSplit {
        dim: usize,
        inputs: Vec<usize>,
        outputs: Vec<usize>,
    },
}

/// EM settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// Added to every covariance's diagonal.
    pub reg: f64,
    /// Stop when the mean log-likelihood per sample improves by less than this (1e-3, as
    /// scikit-learn's GaussianMixture).
    pub tol: f64,
    /// At most this many EM iterations.
    pub max_iterations: usize,
    /// Seed of the k-means++ initialisation.
    pub seed: u64,
}

impl Default for FitSettings {
    fn default() -> Self {
        Self {
            reg: 1e-6,
            tol: 1e-3,
            max_iterations: 200,
            seed: 0,
        }
    }
}

/// What a fit did.
#[derive(Debug, Clone, PartialEq)]
pub struct FitReport {
    /// EM iterations run.
    pub iterations: usize,
    /// Final mean log-likelihood per sample.
    pub mean_log_likelihood: f64,
    /// The Bayesian information criterion, -2 ln L + p ln n.
    pub bic: f64,
}

/// Checks that `rows` is a non-empty table of finite values of one width.
pub fn check_samples(rows: &[Vec<f64>]) -> Result<usize, GmmError> {
    let d = rows.first().map_or(0, Vec::len);
    for (i, r) in rows.iter().enumerate() {
        if r.len() != d {
            return Err(GmmError::Dimension {
                row: i,
                got: r.len(),
                want: d,
            });
        }
        if r.iter().any(|v| !v.is_finite()) {
            return Err(GmmError::NotFinite { row: i });
        }
    }
    Ok(d)
}

/// ln N(x; mean, L L^T) with `l` the lower Cholesky factor, for a point in `x`.
#[inline]
fn log_density(x: &[f64], mean: &[f64], l: &[f64], log_norm: f64, tmp: &mut [f64]) -> f64 {
    let d = x.len();
    // Forward substitution L y = x - mean; the Mahalanobis distance is |y|^2.
    let mut m = 0.0;
    for i in 0..d {
        let mut s = x[i] - mean[i];
        for j in 0..i {
            s -= l[i * d + j] * tmp[j];
        }
        let y = s / l[i * d + i];
        tmp[i] = y;
        m += y * y;
    }
    log_norm - 0.5 * m
}

/// Row-major lower Cholesky factor and ln of the density's normalising constant.
fn factor(cov: &DMatrix<f64>) -> Option<(Vec<f64>, f64)> {
    let d = cov.nrows();
    let ch = cov.clone().cholesky()?;
    let l = ch.l();
    let mut out = vec![0.0; d * d];
    let mut log_det = 0.0;
    for i in 0..d {
        for j in 0..=i {
            out[i * d + j] = l[(i, j)];
        }
        log_det += 2.0 * l[(i, i)].ln();
    }
    let log_norm = -0.5 * (d as f64 * (2.0 * std::f64::consts::PI).ln() + log_det);
    Some((out, log_norm))
}

fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

impl Gmm {
    /// Dimension of the points.
    pub fn dim(&self) -> usize {
        self.means.first().map_or(0, DVector::len)
    }

    /// Number of components.
    pub fn components(&self) -> usize {
        self.weights.len()
    }

    /// Fits `k` components to `rows` by EM.
    pub fn fit(rows: &[Vec<f64>], k: usize, s: &FitSettings) -> Result<(Gmm, FitReport), GmmError> {
        let d = check_samples(rows)?;
        let n = rows.len();
        // Each component needs more points than dimensions to have a covariance at all.
        let need = k * (d + 1);
        if k == 0 || n < need {
            return Err(GmmError::TooFewSamples {
                samples: n,
                components: k,
                need,
            });
        }
        let x: Vec<f64> = rows.iter().flatten().copied().collect();
        let pt = |i: usize| &x[i * d..(i + 1) * d];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s.seed);
        // k-means++ seeding: each next centre drawn with probability proportional to the squared
        // distance to the nearest centre so far.
        let mut centres: Vec<usize> = vec![rng.random_range(0..n)];
        let mut nearest = vec![f64::INFINITY; n];
        while centres.len() < k {
            let c = pt(*centres.last().expect("one centre"));
            let mut total = 0.0;
            for (i, nd) in nearest.iter_mut().enumerate() {
                let dd: f64 = pt(i).iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum();
                *nd = nd.min(dd);
                total += *nd;
            }
            let mut r = rng.random::<f64>() * total;
            let mut pick = n - 1;
            for (i, nd) in nearest.iter().enumerate() {
                r -= nd;
                if r <= 0.0 {
                    pick = i;
                    break;
                }
            }
            centres.push(pick);
        }
        // Then Lloyd's k-means from those centres (as scikit-learn initialises EM), and the
        // initial responsibilities as the hard assignment to the nearest centre.
        let mut cent: Vec<f64> = centres.iter().flat_map(|&c| pt(c).to_vec()).collect();
        let mut assign = vec![usize::MAX; n];
        for _ in 0..50 {
            let mut moved = false;
            for (i, a) in assign.iter_mut().enumerate() {
                let p = pt(i);
                let best = (0..k)
                    .map(|c| {
                        let q = &cent[c * d..(c + 1) * d];
                        (
                            c,
                            p.iter().zip(q).map(|(x, y)| (x - y) * (x - y)).sum::<f64>(),
                        )
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .expect("k > 0")
                    .0;
                moved |= *a != best;
                *a = best;
            }
            if !moved {
                break;
            }
            let mut sum = vec![0.0; k * d];
            let mut count = vec![0usize; k];
            for (i, &a) in assign.iter().enumerate() {
                count[a] += 1;
                for (s, v) in sum[a * d..(a + 1) * d].iter_mut().zip(pt(i)) {
                    *s += v;
                }
            }
            for c in 0..k {
                if count[c] > 0 {
                    for j in 0..d {
                        cent[c * d + j] = sum[c * d + j] / count[c] as f64;
                    }
                }
            }
        }
        let mut resp = vec![0.0; n * k];
        for (i, &a) in assign.iter().enumerate() {
            resp[i * k + a] = 1.0;
        }
        let mut gmm = Gmm {
            weights: vec![0.0; k],
            means: vec![DVector::zeros(d); k],
            covariances: vec![DMatrix::zeros(d, d); k],
        };
        let mut last = f64::NEG_INFINITY;
        let mut iterations = 0;
        let mut ll = f64::NEG_INFINITY;
        let mut tmp = vec![0.0; d];
        let mut logp = vec![0.0; k];
        let mut cov_acc = vec![0.0; d * d];
        while iterations < s.max_iterations {
            iterations += 1;
            // M step.
            for c in 0..k {
                let nk: f64 = (0..n).map(|i| resp[i * k + c]).sum::<f64>().max(1e-300);
                gmm.weights[c] = nk / n as f64;
                let mut mean = vec![0.0; d];
                for i in 0..n {
                    let r = resp[i * k + c];
                    for (m, v) in mean.iter_mut().zip(pt(i)) {
                        *m += r * v;
                    }
                }
                mean.iter_mut().for_each(|m| *m /= nk);
                cov_acc.iter_mut().for_each(|v| *v = 0.0);
                for i in 0..n {
                    let r = resp[i * k + c];
                    if r < 1e-12 {
                        continue;
                    }
                    let p = pt(i);
                    for a in 0..d {
                        let da = r * (p[a] - mean[a]);
                        for b in 0..=a {
                            cov_acc[a * d + b] += da * (p[b] - mean[b]);
                        }
                    }
                }
                let cov = &mut gmm.covariances[c];
                for a in 0..d {
                    for b in 0..=a {
                        let v = cov_acc[a * d + b] / nk;
                        cov[(a, b)] = v;
                        cov[(b, a)] = v;
                    }
                    cov[(a, a)] += s.reg;
                }
                gmm.means[c] = DVector::from_vec(mean);
            }
            // E step.
            let factors = gmm
                .covariances
                .iter()
                .enumerate()
                .map(|(c, cov)| factor(cov).ok_or(GmmError::Singular(c)))
                .collect::<Result<Vec<_>, _>>()?;
            let log_w: Vec<f64> = gmm.weights.iter().map(|w| w.max(1e-300).ln()).collect();
            ll = 0.0;
            for i in 0..n {
                for c in 0..k {
                    let (l, ln) = &factors[c];
                    logp[c] =
                        log_w[c] + log_density(pt(i), gmm.means[c].as_slice(), l, *ln, &mut tmp);
                }
                let lse = log_sum_exp(&logp);
                ll += lse;
                for c in 0..k {
                    resp[i * k + c] = (logp[c] - lse).exp();
                }
            }
            let mean_ll = ll / n as f64;
            if (mean_ll - last).abs() < s.tol {
                break;
            }
            last = mean_ll;
        }
        let params = (k - 1) + k * d + k * d * (d + 1) / 2;
        let bic = -2.0 * ll + params as f64 * (n as f64).ln();
        Ok((
            gmm,
            FitReport {
                iterations,
                mean_log_likelihood: ll / n as f64,
                bic,
            },
        ))
    }

    /// Fits 1..=`max_k` components and keeps the one with the lowest BIC.
    pub fn fit_bic(
        rows: &[Vec<f64>],
        max_k: usize,
        s: &FitSettings,
    ) -> Result<(Gmm, FitReport), GmmError> {
        let mut best: Option<(Gmm, FitReport)> = None;
        for k in 1..=max_k {
            match Self::fit(rows, k, s) {
                Ok(f) => {
                    if best.as_ref().is_none_or(|b| f.1.bic < b.1.bic) {
                        best = Some(f);
                    }
                }
                Err(e @ GmmError::TooFewSamples { .. }) if best.is_none() => return Err(e),
                Err(GmmError::TooFewSamples { .. }) => break,
                Err(e) => return Err(e),
            }
        }
        best.ok_or(GmmError::TooFewSamples {
            samples: rows.len(),
            components: 1,
            need: 1,
        })
    }

    /// Prepares Gaussian mixture regression of `outputs` given `inputs` (dimension indices).
    pub fn regressor(&self, inputs: &[usize], outputs: &[usize]) -> Result<Gmr, GmmError> {
        let d = self.dim();
        let bad = || GmmError::BadSplit {
            dim: d,
            inputs: inputs.to_vec(),
            outputs: outputs.to_vec(),
        };
        if inputs.is_empty()
            || outputs.is_empty()
            || inputs.iter().chain(outputs).any(|&i| i >= d)
            || inputs.iter().any(|i| outputs.contains(i))
        {
            return Err(bad());
        }
        let mut comps = Vec::new();
        for c in 0..self.components() {
            let cov = &self.covariances[c];
            let sel = |rows: &[usize], cols: &[usize]| {
                DMatrix::from_fn(rows.len(), cols.len(), |a, b| cov[(rows[a], cols[b])])
            };
            let s_ii = sel(inputs, inputs);
            let s_oi = sel(outputs, inputs);
            let s_oo = sel(outputs, outputs);
            let inv = s_ii.clone().try_inverse().ok_or(GmmError::Singular(c))?;
            let gain = &s_oi * &inv;
            let cond_cov = &s_oo - &gain * s_oi.transpose();
            let (l, ln) = factor(&s_ii).ok_or(GmmError::Singular(c))?;
            comps.push(GmrComponent {
                log_weight: self.weights[c].max(1e-300).ln(),
                mu_i: inputs.iter().map(|&i| self.means[c][i]).collect(),
                mu_o: DVector::from_iterator(
                    outputs.len(),
                    outputs.iter().map(|&i| self.means[c][i]),
                ),
                gain,
                cond_cov,
                l_ii: l,
                log_norm: ln,
            });
        }
        Ok(Gmr {
            comps,
            n_in: inputs.len(),
        })
    }
}

struct GmrComponent {
    log_weight: f64,
    mu_i: Vec<f64>,
    mu_o: DVector<f64>,
    gain: DMatrix<f64>,
    cond_cov: DMatrix<f64>,
    l_ii: Vec<f64>,
    log_norm: f64,
}

/// Gaussian mixture regression: the conditional distribution of the outputs given the inputs,
/// sum_k h_k(x) N(mu_o,k + S_oi,k S_ii,k^-1 (x - mu_i,k), S_oo,k - S_oi,k S_ii,k^-1 S_io,k).
pub struct Gmr {
    comps: Vec<GmrComponent>,
    n_in: usize,
}

impl Gmr {
    /// The conditional mean and covariance of the outputs at input `x`.
    pub fn predict(&self, x: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
        assert_eq!(x.len(), self.n_in, "one value per input dimension");
        let mut tmp = vec![0.0; self.n_in];
        let logh: Vec<f64> = self
            .comps
            .iter()
            .map(|c| c.log_weight + log_density(x, &c.mu_i, &c.l_ii, c.log_norm, &mut tmp))
            .collect();
        let lse = log_sum_exp(&logh);
        let no = self.comps[0].mu_o.len();
        let mut mean = DVector::zeros(no);
        let mut second = DMatrix::zeros(no, no);
        for (c, lh) in self.comps.iter().zip(&logh) {
            let h = (lh - lse).exp();
            let dx = DVector::from_iterator(self.n_in, x.iter().zip(&c.mu_i).map(|(a, b)| a - b));
            let m = &c.mu_o + &c.gain * dx;
            second += (&c.cond_cov + &m * m.transpose()) * h;
            mean += m * h;
        }
        let cov = second - &mean * mean.transpose();
        (mean, cov)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_golden_gmr_case() {
        // Two components, 1-D input: weights 0.5/0.5, means (0, 1) and (1, 2), identity
        // covariances: at input 0 the prediction is 1.37754067.
        let g = Gmm {
            weights: vec![0.5, 0.5],
            means: vec![
                DVector::from_vec(vec![0.0, 1.0]),
                DVector::from_vec(vec![1.0, 2.0]),
            ],
            covariances: vec![DMatrix::identity(2, 2), DMatrix::identity(2, 2)],
        };
        let r = g.regressor(&[0], &[1]).unwrap();
        let (m, _) = r.predict(&[0.0]);
        assert!((m[0] - 1.377_540_67).abs() < 1e-8, "{}", m[0]);
    }

    #[test]
    fn em_recovers_two_well_separated_clusters() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut normal = move || {
            // Box-Muller.
            let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
            let u2: f64 = rng.random::<f64>();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let mut rows = Vec::new();
        for _ in 0..300 {
            rows.push(vec![0.1 * normal(), 2.0 + 0.1 * normal()]);
            rows.push(vec![5.0 + 0.1 * normal(), -1.0 + 0.1 * normal()]);
        }
        let (g, rep) = Gmm::fit(&rows, 2, &FitSettings::default()).unwrap();
        let mut means: Vec<(f64, f64)> = g.means.iter().map(|m| (m[0], m[1])).collect();
        means.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert!((means[0].0).abs() < 0.02 && (means[0].1 - 2.0).abs() < 0.02);
        assert!((means[1].0 - 5.0).abs() < 0.02 && (means[1].1 + 1.0).abs() < 0.02);
        assert!(g.weights.iter().all(|w| (w - 0.5).abs() < 1e-6));
        // Standard deviation 0.1: variance 0.01, within the sampling error of 300 points.
        assert!((g.covariances[0][(0, 0)] - 0.01).abs() < 0.002);
        assert!(rep.iterations >= 2);
        // BIC prefers 2 over 1 and over 4.
        let (gb, _) = Gmm::fit_bic(&rows, 4, &FitSettings::default()).unwrap();
        assert_eq!(gb.components(), 2);
    }

    #[test]
    fn bad_data_is_refused() {
        let rows = vec![vec![0.0, 1.0], vec![1.0]];
        assert!(matches!(
            Gmm::fit(&rows, 1, &FitSettings::default()),
            Err(GmmError::Dimension { row: 1, .. })
        ));
        let rows = vec![vec![0.0, f64::NAN], vec![1.0, 2.0]];
        assert!(matches!(
            Gmm::fit(&rows, 1, &FitSettings::default()),
            Err(GmmError::NotFinite { row: 0 })
        ));
        let rows = vec![vec![0.0, 1.0]; 5];
        assert!(matches!(
            Gmm::fit(&rows, 3, &FitSettings::default()),
            Err(GmmError::TooFewSamples { .. })
        ));
    }
}
