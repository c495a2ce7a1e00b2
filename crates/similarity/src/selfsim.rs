//! Self-similarity: is φ(z) at different times the same function?
//!
//! - [`compare_phi`]: χ² between two scaled histograms with their
//!   batch-means errors, Σ_j (φ_j − φ'_j)²/(σ_j² + σ'_j²) over the bins
//!   where both hold ≥ `min_count` samples, dof = bins − 1 (both are
//!   normalised). Each σ² is floored at the Poisson variance of the pooled φ
//!   (correlations only increase the variance; the floor protects sparse
//!   bins from chance-small block variances). This is the recommended test:
//!   its errors account for the correlation between snapshots. With few
//!   blocks (< 20) the estimated variances make χ² heavier-tailed than
//!   χ²_dof: use a stricter level or more blocks.
//! - [`ks_two_sample`]: two-sample Kolmogorov–Smirnov on raw z samples
//!   (statistic and p-value from statrs for independent samples). Samples of
//!   one run are correlated, which makes the nominal p-value far too small;
//!   pass effective sample sizes (e.g. one snapshot per correlation time,
//!   or the number of blocks × particles) to get the Kolmogorov asymptotic
//!   p-value for those.
//! - [`self_similarity`]: a sequence of time windows of a cooling run, each
//!   compared with the last; reports from which window on φ stays the same.

use crate::error::{insufficient, invalid, Result, SimilarityError};
use crate::histogram::PhiTable;
use crate::tail::Chi2Test;
use serde::{Deserialize, Serialize};
use statrs::stats_tests::ks_test::{ks_twosample, KSTwoSampleAlternativeMethod};
use statrs::stats_tests::NaNPolicy;

/// χ² comparison of two scaled histograms (same dimension and bins).
pub fn compare_phi(a: &PhiTable, b: &PhiTable, min_count: u64) -> Result<Chi2Test> {
    if a.dim != b.dim {
        return Err(SimilarityError::Incompatible(format!(
            "φ tables of dimensions {} and {}",
            a.dim, b.dim
        )));
    }
    let mut chi2 = 0.0;
    let mut bins = 0usize;
    for (ra, rb) in a.rows.iter().zip(&b.rows) {
        if ra.z_lo != rb.z_lo || ra.z_hi != rb.z_hi {
            return Err(SimilarityError::Incompatible(
                "φ tables with different bins".into(),
            ));
        }
        if ra.count < min_count || rb.count < min_count {
            continue;
        }
        // Under the null hypothesis both estimate the same φ: floor each
        // batch-means variance at the Poisson variance of the pooled φ, so
        // that bins whose block variance is underestimated by chance (sparse
        // tail bins) do not inflate χ².
        let dz = ra.z_hi - ra.z_lo;
        let (na, nb) = (a.samples as f64, b.samples as f64);
        let pooled = (ra.count + rb.count) as f64 / ((na + nb) * dz);
        let va = ra.stderr.powi(2).max(pooled / (na * dz));
        let vb = rb.stderr.powi(2).max(pooled / (nb * dz));
        let v = va + vb;
        if v > 0.0 {
            chi2 += (ra.phi - rb.phi).powi(2) / v;
            bins += 1;
        }
    }
    if bins < 2 {
        return Err(insufficient(format!(
            "only {bins} bins with ≥ {min_count} samples in both tables"
        )));
    }
    Chi2Test::new(chi2, bins - 1)
}

/// Result of a two-sample KS test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KsTest {
    /// sup |F1 − F2|.
    pub statistic: f64,
    /// p-value (for the effective sizes, if given).
    pub p_value: f64,
    /// Sample sizes used for the p-value.
    pub sizes: (f64, f64),
}

/// Kolmogorov's Q_KS(λ) = 2 Σ_{k≥1} (−1)^{k−1} e^{−2k²λ²}.
fn q_ks(lambda: f64) -> f64 {
    if lambda < 1e-3 {
        return 1.0;
    }
    let mut s = 0.0;
    for k in 1..=200 {
        let k = k as f64;
        let t = (-2.0 * k * k * lambda * lambda).exp();
        s += if k as u64 % 2 == 1 { t } else { -t };
        if t < 1e-17 {
            break;
        }
    }
    (2.0 * s).clamp(0.0, 1.0)
}

/// Two-sample KS test of z samples. `effective_sizes: None` uses the
/// actual sizes (independent samples; statrs' asymptotic two-sided
/// p-value); `Some((n1, n2))` uses those effective sizes with the
/// Kolmogorov distribution, λ = (√n_e + 0.12 + 0.11/√n_e) D,
/// n_e = n1 n2/(n1 + n2).
pub fn ks_two_sample(
    z1: &[f64],
    z2: &[f64],
    effective_sizes: Option<(f64, f64)>,
) -> Result<KsTest> {
    if z1.len() < 2 || z2.len() < 2 {
        return Err(insufficient("KS test needs ≥ 2 samples on each side"));
    }
    if z1.iter().chain(z2).any(|z| !z.is_finite()) {
        return Err(invalid("KS test: non-finite sample"));
    }
    let (d, p) = ks_twosample(
        z1.to_vec(),
        z2.to_vec(),
        KSTwoSampleAlternativeMethod::TwoSidedAsymptotic,
        NaNPolicy::Error,
    )
    .map_err(|e| invalid(format!("KS test: {e:?}")))?;
    match effective_sizes {
        None => Ok(KsTest {
            statistic: d,
            p_value: p,
            sizes: (z1.len() as f64, z2.len() as f64),
        }),
        Some((n1, n2)) => {
            if !(n1.is_finite() && n2.is_finite() && n1 >= 1.0 && n2 >= 1.0) {
                return Err(invalid(format!("effective sizes ({n1}, {n2}) must be ≥ 1")));
            }
            let ne = n1 * n2 / (n1 + n2);
            let s = ne.sqrt();
            Ok(KsTest {
                statistic: d,
                p_value: q_ks((s + 0.12 + 0.11 / s) * d),
                sizes: (n1, n2),
            })
        }
    }
}

/// Verdict of [`self_similarity`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelfSimilarity {
    /// Window k compared with the last window, for k = 0 … W−2.
    pub tests: Vec<Chi2Test>,
    /// The first window from which every later comparison has p ≥ alpha
    /// (None if even the last but one fails).
    pub self_similar_from: Option<usize>,
    /// Significance level used.
    pub alpha: f64,
}

/// Compares every window with the last one (χ² of [`compare_phi`]) and
/// reports from which window on the scaled distribution no longer changes
/// at level `alpha` (e.g. 0.01). Needs ≥ 2 windows.
pub fn self_similarity(windows: &[PhiTable], alpha: f64, min_count: u64) -> Result<SelfSimilarity> {
    if windows.len() < 2 {
        return Err(insufficient("self-similarity needs ≥ 2 windows"));
    }
    if !(alpha > 0.0 && alpha < 1.0) {
        return Err(invalid(format!("alpha = {alpha} must be in (0, 1)")));
    }
    let last = windows.last().expect("≥ 2");
    let tests: Vec<Chi2Test> = windows[..windows.len() - 1]
        .iter()
        .map(|w| compare_phi(w, last, min_count))
        .collect::<Result<_>>()?;
    let mut from = None;
    for k in (0..tests.len()).rev() {
        if tests[k].p_value >= alpha {
            from = Some(k);
        } else {
            break;
        }
    }
    Ok(SelfSimilarity {
        tests,
        self_similar_from: from,
        alpha,
    })
}
