//! Small statistical building blocks: weighted straight-line least squares
//! (closed form), batch means and the delete-one-block jackknife.
//!
//! These are public because the CLI and the validation crate use them for
//! their own derived quantities; the fits of the other modules are built on
//! them.

use crate::error::{insufficient, invalid, Result};
use crate::Estimate;
use serde::{Deserialize, Serialize};

/// Result of a weighted straight-line fit y = b0 + b1 x.
///
/// With weights w_i = 1/σ_i² (absolute errors) the covariance is
/// (XᵀWX)⁻¹; with relative weights the caller multiplies it by
/// χ²/dof (see [`LineFit::scaled`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineFit {
    /// Intercept b0.
    pub intercept: f64,
    /// Slope b1.
    pub slope: f64,
    /// Var(b0).
    pub var_intercept: f64,
    /// Var(b1).
    pub var_slope: f64,
    /// Cov(b0, b1).
    pub cov: f64,
    /// χ² = Σ w_i (y_i − b0 − b1 x_i)².
    pub chi2: f64,
    /// Number of points.
    pub n: usize,
}

impl LineFit {
    /// Degrees of freedom n − 2.
    pub fn dof(&self) -> usize {
        self.n.saturating_sub(2)
    }

    /// χ²/dof (NaN for dof = 0).
    pub fn chi2_per_dof(&self) -> f64 {
        if self.dof() == 0 {
            f64::NAN
        } else {
            self.chi2 / self.dof() as f64
        }
    }

    /// The same fit with the covariance multiplied by `factor` (use
    /// χ²/dof when the weights are only relative).
    pub fn scaled(mut self, factor: f64) -> Self {
        self.var_intercept *= factor;
        self.var_slope *= factor;
        self.cov *= factor;
        self
    }

    /// Intercept with its standard error.
    pub fn intercept_estimate(&self) -> Estimate {
        Estimate::new(self.intercept, self.var_intercept.sqrt())
    }

    /// Slope with its standard error.
    pub fn slope_estimate(&self) -> Estimate {
        Estimate::new(self.slope, self.var_slope.sqrt())
    }

    /// Predicted y at x.
    pub fn predict(&self, x: f64) -> f64 {
        self.intercept + self.slope * x
    }
}

/// Weighted least-squares straight line through (x_i, y_i) with weights
/// w_i ≥ 0 (w_i = 1/σ_i²), in closed form about the weighted mean of x
/// (numerically stable). Needs at least two distinct x with positive weight.
pub fn weighted_line(x: &[f64], y: &[f64], w: &[f64]) -> Result<LineFit> {
    if x.len() != y.len() || x.len() != w.len() {
        return Err(invalid(format!(
            "line fit: lengths differ (x {}, y {}, w {})",
            x.len(),
            y.len(),
            w.len()
        )));
    }
    let mut s = 0.0;
    let mut sx = 0.0;
    let mut sy = 0.0;
    let mut n = 0usize;
    for i in 0..x.len() {
        if !(x[i].is_finite() && y[i].is_finite() && w[i].is_finite() && w[i] >= 0.0) {
            return Err(invalid(format!(
                "line fit: non-finite point or negative weight at index {i}"
            )));
        }
        if w[i] > 0.0 {
            s += w[i];
            sx += w[i] * x[i];
            sy += w[i] * y[i];
            n += 1;
        }
    }
    if n < 2 {
        return Err(insufficient(format!(
            "line fit needs at least 2 weighted points, got {n}"
        )));
    }
    let xm = sx / s;
    let ym = sy / s;
    let mut sxx = 0.0;
    let mut sxy = 0.0;
    for i in 0..x.len() {
        let dx = x[i] - xm;
        sxx += w[i] * dx * dx;
        sxy += w[i] * dx * (y[i] - ym);
    }
    if sxx <= 0.0 {
        return Err(insufficient("line fit: all x values coincide"));
    }
    let slope = sxy / sxx;
    let intercept = ym - slope * xm;
    let mut chi2 = 0.0;
    for i in 0..x.len() {
        let r = y[i] - intercept - slope * x[i];
        chi2 += w[i] * r * r;
    }
    Ok(LineFit {
        intercept,
        slope,
        var_intercept: 1.0 / s + xm * xm / sxx,
        var_slope: 1.0 / sxx,
        cov: -xm / sxx,
        chi2,
        n,
    })
}

/// Result of a weighted linear least-squares fit y ≈ Σ_j p_j X_j(x) with
/// weights w_i = 1/σ_i² (see [`weighted_least_squares`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearFit {
    /// The parameters p_j.
    pub params: Vec<f64>,
    /// Their covariance (XᵀWX)⁻¹, row-major, `params.len()`² entries.
    pub cov: Vec<f64>,
    /// χ² = Σ w_i (y_i − Σ_j p_j X_ij)².
    pub chi2: f64,
    /// Number of points with positive weight.
    pub n: usize,
}

impl LinearFit {
    /// Degrees of freedom n − (number of parameters), at least 0.
    pub fn dof(&self) -> usize {
        self.n.saturating_sub(self.params.len())
    }

    /// Parameter j with its standard error, the covariance multiplied by
    /// `scale` (e.g. max(1, χ²/dof) when the weights may be too large).
    pub fn estimate(&self, j: usize, scale: f64) -> Estimate {
        let k = self.params.len();
        Estimate::new(self.params[j], (self.cov[j * k + j] * scale).sqrt())
    }
}

/// Weighted linear least squares: the parameters p minimising
/// Σ_i w_i (y_i − Σ_j p_j X_ij)² for the design rows `design[i]` (all of one
/// length k ≥ 1) and weights w_i ≥ 0, by the normal equations with the
/// columns scaled to unit weighted norm and a Cholesky factorisation (k is
/// small: a handful of terms). Errors: mismatched lengths, non-finite
/// input, fewer weighted points than parameters, or a singular design.
pub fn weighted_least_squares(design: &[Vec<f64>], y: &[f64], w: &[f64]) -> Result<LinearFit> {
    let n = design.len();
    if n != y.len() || n != w.len() {
        return Err(invalid(format!(
            "least squares: lengths differ (design {n}, y {}, w {})",
            y.len(),
            w.len()
        )));
    }
    let k = design.first().map_or(0, Vec::len);
    if k == 0 || design.iter().any(|r| r.len() != k) {
        return Err(invalid(
            "least squares: design rows must all have one length ≥ 1",
        ));
    }
    for i in 0..n {
        if !(y[i].is_finite() && w[i].is_finite() && w[i] >= 0.0)
            || design[i].iter().any(|x| !x.is_finite())
        {
            return Err(invalid(format!(
                "least squares: non-finite point or negative weight at index {i}"
            )));
        }
    }
    let used = w.iter().filter(|&&x| x > 0.0).count();
    if used < k {
        return Err(insufficient(format!(
            "least squares with {k} parameters needs at least {k} weighted points, got {used}"
        )));
    }
    // column scales (unit weighted norm) for conditioning
    let mut scale = vec![0.0; k];
    for (row, &wi) in design.iter().zip(w) {
        for (s, x) in scale.iter_mut().zip(row) {
            *s += wi * x * x;
        }
    }
    if scale.iter().any(|&s| s <= 0.0) {
        return Err(insufficient(
            "least squares: a column of the design is zero",
        ));
    }
    for s in scale.iter_mut() {
        *s = s.sqrt();
    }
    // normal equations M p' = v in the scaled columns
    let mut m = vec![0.0; k * k];
    let mut v = vec![0.0; k];
    for ((row, &yi), &wi) in design.iter().zip(y).zip(w) {
        for a in 0..k {
            let xa = row[a] / scale[a];
            v[a] += wi * xa * yi;
            for b in 0..=a {
                m[a * k + b] += wi * xa * row[b] / scale[b];
            }
        }
    }
    // Cholesky M = L Lᵀ (lower triangle in place)
    for a in 0..k {
        for b in 0..=a {
            let mut sum = m[a * k + b];
            for c in 0..b {
                sum -= m[a * k + c] * m[b * k + c];
            }
            if a == b {
                if sum.is_nan() || sum <= 1e-13 {
                    return Err(insufficient("least squares: the design is singular"));
                }
                m[a * k + a] = sum.sqrt();
            } else {
                m[a * k + b] = sum / m[b * k + b];
            }
        }
    }
    let solve = |rhs: &[f64]| -> Vec<f64> {
        let mut z = rhs.to_vec();
        for a in 0..k {
            for c in 0..a {
                z[a] -= m[a * k + c] * z[c];
            }
            z[a] /= m[a * k + a];
        }
        for a in (0..k).rev() {
            for c in a + 1..k {
                z[a] -= m[c * k + a] * z[c];
            }
            z[a] /= m[a * k + a];
        }
        z
    };
    let p_scaled = solve(&v);
    let params: Vec<f64> = p_scaled.iter().zip(&scale).map(|(p, s)| p / s).collect();
    let mut cov = vec![0.0; k * k];
    for b in 0..k {
        let mut e = vec![0.0; k];
        e[b] = 1.0;
        let col = solve(&e);
        for a in 0..k {
            cov[a * k + b] = col[a] / (scale[a] * scale[b]);
        }
    }
    let chi2 = design
        .iter()
        .zip(y)
        .zip(w)
        .map(|((row, &yi), &wi)| {
            let r = yi - row.iter().zip(&params).map(|(x, p)| x * p).sum::<f64>();
            wi * r * r
        })
        .sum();
    Ok(LinearFit {
        params,
        cov,
        chi2,
        n: used,
    })
}

/// Mean and standard error of the mean of independent values
/// (sample standard deviation/√n). Needs n ≥ 2.
pub fn mean_stderr(values: &[f64]) -> Result<Estimate> {
    let n = values.len();
    if n < 2 {
        return Err(insufficient(format!(
            "a standard error needs at least 2 independent values, got {n}"
        )));
    }
    let m = values.iter().sum::<f64>() / n as f64;
    let v = values.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64;
    Ok(Estimate::new(m, (v / n as f64).sqrt()))
}

/// Batch means: the series is cut into `blocks` contiguous blocks of equal
/// length (a remainder at the end is dropped), and the standard error is the
/// scatter of the block means/√blocks. Honest for correlated series as long
/// as a block is much longer than the correlation time.
pub fn batch_means(series: &[f64], blocks: usize) -> Result<Estimate> {
    if blocks < 2 {
        return Err(invalid("batch means need at least 2 blocks"));
    }
    let len = series.len() / blocks;
    if len == 0 {
        return Err(insufficient(format!(
            "{} values cannot fill {blocks} blocks",
            series.len()
        )));
    }
    let means: Vec<f64> = (0..blocks)
        .map(|b| series[b * len..(b + 1) * len].iter().sum::<f64>() / len as f64)
        .collect();
    mean_stderr(&means)
}

/// Streaming batch-means accumulator of a scalar time series (e.g. the
/// temperature of a driven steady state, or a2 per snapshot): consecutive
/// values are summed in blocks of `block_len`; when `max_blocks` blocks
/// are full, neighbours are merged in pairs and the block length doubles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchMeans {
    block_len: usize,
    max_blocks: usize,
    sums: Vec<f64>,
    current: f64,
    in_current: usize,
}

impl BatchMeans {
    /// Blocks of `block_len` ≥ 1 values, at most 256 blocks.
    pub fn new(block_len: usize) -> Result<Self> {
        if block_len == 0 {
            return Err(invalid("block_len must be ≥ 1"));
        }
        Ok(Self {
            block_len,
            max_blocks: 256,
            sums: Vec::new(),
            current: 0.0,
            in_current: 0,
        })
    }

    /// Adds one value (finite).
    pub fn push(&mut self, x: f64) -> Result<()> {
        if !x.is_finite() {
            return Err(invalid(format!("batch means: value {x} is not finite")));
        }
        self.current += x;
        self.in_current += 1;
        if self.in_current == self.block_len {
            self.sums.push(self.current);
            self.current = 0.0;
            self.in_current = 0;
            if self.sums.len() == self.max_blocks {
                self.sums = self.sums.chunks(2).map(|c| c.iter().sum()).collect();
                self.block_len *= 2;
            }
        }
        Ok(())
    }

    /// Current block length.
    pub fn block_len(&self) -> usize {
        self.block_len
    }

    /// Full blocks.
    pub fn blocks(&self) -> usize {
        self.sums.len()
    }

    /// Mean over the full blocks with the batch-means standard error
    /// (values in the unfinished block are ignored). Needs ≥ 2 blocks.
    pub fn estimate(&self) -> Result<Estimate> {
        let means: Vec<f64> = self
            .sums
            .iter()
            .map(|s| s / self.block_len as f64)
            .collect();
        mean_stderr(&means)
    }
}

/// Delete-one-block jackknife of a smooth function of block sums.
///
/// `blocks[k]` holds the additive statistics (sums) of block k; `f` maps a
/// total of such sums to the estimate. Returns f(total) with the jackknife
/// standard error √((B−1)/B Σ_k (f_{(k)} − f̄)²), f_{(k)} = f(total − block k).
/// Correct to first order for ratios of moments such as a2, a3.
pub fn jackknife<F>(blocks: &[Vec<f64>], f: F) -> Result<Estimate>
where
    F: Fn(&[f64]) -> f64,
{
    let b = blocks.len();
    if b < 2 {
        return Err(insufficient(format!(
            "jackknife needs at least 2 blocks, got {b}"
        )));
    }
    let k = blocks[0].len();
    if blocks.iter().any(|x| x.len() != k) {
        return Err(invalid("jackknife: blocks of different shapes"));
    }
    let mut total = vec![0.0; k];
    for blk in blocks {
        for (t, x) in total.iter_mut().zip(blk) {
            *t += x;
        }
    }
    let full = f(&total);
    let mut loo = Vec::with_capacity(b);
    let mut tmp = vec![0.0; k];
    for blk in blocks {
        for j in 0..k {
            tmp[j] = total[j] - blk[j];
        }
        loo.push(f(&tmp));
    }
    let mean = loo.iter().sum::<f64>() / b as f64;
    let var = loo.iter().map(|x| (x - mean).powi(2)).sum::<f64>() * (b - 1) as f64 / b as f64;
    Ok(Estimate::new(full, var.sqrt()))
}

#[cfg(test)]
mod tests {

    /// The general solver reproduces the closed-form straight line and an
    /// exact quadratic, and refuses a singular design.
    #[test]
    fn least_squares_matches_the_line_and_a_quadratic() {
        let x = [0.5, 1.0, 2.0, 3.5, 4.0, 6.0];
        let y = [1.1, 2.3, 3.9, 7.2, 8.1, 12.5];
        let w = [1.0, 2.0, 0.5, 1.5, 1.0, 0.25];
        let line = weighted_line(&x, &y, &w).unwrap();
        let design: Vec<Vec<f64>> = x.iter().map(|&x| vec![1.0, x]).collect();
        let f = weighted_least_squares(&design, &y, &w).unwrap();
        assert!((f.params[0] - line.intercept).abs() < 1e-12);
        assert!((f.params[1] - line.slope).abs() < 1e-12);
        assert!((f.cov[3] - line.var_slope).abs() < 1e-12);
        assert!((f.cov[0] - line.var_intercept).abs() < 1e-12);
        assert!((f.chi2 - line.chi2).abs() < 1e-10);
        let q: Vec<f64> = x.iter().map(|&x| 2.0 - 3.0 * x + 0.5 * x * x).collect();
        let d3: Vec<Vec<f64>> = x.iter().map(|&x| vec![1.0, x, x * x]).collect();
        let f = weighted_least_squares(&d3, &q, &w).unwrap();
        for (p, e) in f.params.iter().zip([2.0, -3.0, 0.5]) {
            assert!((p - e).abs() < 1e-10, "{:?}", f.params);
        }
        assert!(f.chi2 < 1e-18);
        let bad: Vec<Vec<f64>> = x.iter().map(|&x| vec![x, 2.0 * x]).collect();
        assert!(weighted_least_squares(&bad, &y, &w).is_err());
    }

    use super::*;

    #[test]
    fn exact_line() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let y: Vec<f64> = x.iter().map(|x| 2.0 - 0.5 * x).collect();
        let f = weighted_line(&x, &y, &[1.0; 4]).unwrap();
        assert!((f.intercept - 2.0).abs() < 1e-14 && (f.slope + 0.5).abs() < 1e-14);
        assert!(f.chi2 < 1e-25);
        // Var(slope) = 1/Σ(x − x̄)² = 1/5 with unit weights.
        assert!((f.var_slope - 0.2).abs() < 1e-14);
        assert!(weighted_line(&[1.0, 1.0], &[0.0, 1.0], &[1.0, 1.0]).is_err());
    }

    #[test]
    fn jackknife_of_mean_is_standard_error() {
        let vals = [1.0, 2.0, 4.0, 7.0, 11.0];
        let blocks: Vec<Vec<f64>> = vals.iter().map(|v| vec![*v, 1.0]).collect();
        let j = jackknife(&blocks, |s| s[0] / s[1]).unwrap();
        let m = mean_stderr(&vals).unwrap();
        assert!((j.value - m.value).abs() < 1e-14);
        assert!((j.stderr - m.stderr).abs() < 1e-12);
    }
}
