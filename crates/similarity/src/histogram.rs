//! The scaled-distribution accumulator: histograms of z = E/T with
//! batch-means errors.
//!
//! # Bins
//! [`BinSpec`] is a hybrid suited to tails: uniform in √z = c (width
//! `sqrt_z_width`, fine near the peak and unbiased for the slope β of
//! ln f̃ ≈ c0 − β√z, because an exponential in √z averaged over equal bins in
//! √z only shifts c0) up to `z_log`, then logarithmic in z (`bins_per_decade`)
//! without an upper limit: bins are created on demand out to the largest z
//! seen, so nothing overflows (z ~ 10⁶ costs a few hundred bins).
//!
//! # Blocks and errors
//! Samples are grouped into blocks of consecutive snapshots
//! (`snapshots_per_block`). Per-bin standard errors are batch means over
//! blocks (ratio estimator: var φ_j = B/(B−1) Σ_k (c_kj − p_j n_k)²/(N Δz_j)²,
//! with c_kj the count of bin j in block k, n_k its samples, N = Σ n_k,
//! p_j = C_j/N). They are honest when a block is much longer than the
//! correlation time of the snapshots (in the DSMC: ≳ 10 collisions per
//! particle) — not the √count of correlated samples. When the number of
//! closed blocks reaches `max_blocks`, neighbouring blocks are merged in
//! pairs and the block length doubles, so memory stays bounded and blocks
//! grow with the run (the Flyvbjerg–Petersen blocking idea).
//!
//! # Feeding it (DSMC/MD)
//! One accumulator per thread or replica:
//! ```
//! use granular_similarity::{BinSpec, ScaledDistribution};
//! let mut acc = ScaledDistribution::new(3, BinSpec::default(), 10)?;
//! let snapshot: Vec<[f64; 3]> = vec![[1.0, 0.0, 0.0], [0.0, -1.0, 0.5], [0.3, 0.2, -0.9]];
//! acc.push_velocities(&snapshot)?; // z_i = d v_i²/(2⟨v²⟩) with this snapshot's T
//! // … more snapshots; then merge the others: acc.merge(other)?;
//! # Ok::<(), granular_similarity::SimilarityError>(())
//! ```
//! or, sample by sample, [`ScaledDistribution::add_z`] then
//! [`ScaledDistribution::end_snapshot`].

use crate::error::{insufficient, invalid, Result, SimilarityError};
use crate::Estimate;
use serde::{Deserialize, Serialize};
use statrs::function::gamma::{gamma, gamma_ur};

/// Validated bin specification (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawBinSpec")]
pub struct BinSpec {
    sqrt_z_width: f64,
    z_log: f64,
    bins_per_decade: f64,
    #[serde(skip)]
    n_lin: usize,
}

#[derive(Deserialize)]
struct RawBinSpec {
    sqrt_z_width: f64,
    z_log: f64,
    bins_per_decade: f64,
}

impl TryFrom<RawBinSpec> for BinSpec {
    type Error = SimilarityError;
    fn try_from(r: RawBinSpec) -> Result<Self> {
        BinSpec::new(r.sqrt_z_width, r.z_log, r.bins_per_decade)
    }
}

impl Default for BinSpec {
    /// Δ√z = 0.05 up to z = 400 (400 bins), then 40 bins per decade.
    fn default() -> Self {
        BinSpec::new(0.05, 400.0, 40.0).expect("valid default")
    }
}

impl BinSpec {
    /// Bins of width `sqrt_z_width` in √z up to (the first edge ≥) `z_log`,
    /// then `bins_per_decade` logarithmic bins per decade of z.
    pub fn new(sqrt_z_width: f64, z_log: f64, bins_per_decade: f64) -> Result<Self> {
        if !(sqrt_z_width.is_finite() && sqrt_z_width > 0.0) {
            return Err(invalid(format!(
                "bin width in sqrt(z) = {sqrt_z_width} must be finite and > 0"
            )));
        }
        if !(z_log.is_finite() && z_log >= sqrt_z_width * sqrt_z_width) {
            return Err(invalid(format!(
                "z_log = {z_log} must be finite and ≥ (sqrt_z_width)² = {}",
                sqrt_z_width * sqrt_z_width
            )));
        }
        if !(bins_per_decade.is_finite() && bins_per_decade >= 1.0) {
            return Err(invalid(format!(
                "bins_per_decade = {bins_per_decade} must be finite and ≥ 1"
            )));
        }
        let n_lin = (z_log.sqrt() / sqrt_z_width).ceil() as usize;
        if n_lin > 10_000_000 {
            return Err(invalid("more than 10⁷ linear bins: sqrt_z_width too small"));
        }
        Ok(Self {
            sqrt_z_width,
            z_log,
            bins_per_decade,
            n_lin,
        })
    }

    /// Width of the linear bins in √z.
    pub fn sqrt_z_width(&self) -> f64 {
        self.sqrt_z_width
    }

    /// Start of the logarithmic bins (rounded up to a linear-bin edge).
    pub fn z_log(&self) -> f64 {
        let u = self.n_lin as f64 * self.sqrt_z_width;
        u * u
    }

    /// Logarithmic bins per decade of z.
    pub fn bins_per_decade(&self) -> f64 {
        self.bins_per_decade
    }

    /// Index of the bin holding z ≥ 0.
    #[inline]
    pub fn index(&self, z: f64) -> usize {
        let u = z.sqrt();
        let j = (u / self.sqrt_z_width) as usize;
        if j < self.n_lin {
            j
        } else {
            let k = ((z / self.z_log()).log10() * self.bins_per_decade).floor();
            self.n_lin + (k.max(0.0) as usize)
        }
    }

    /// Lower edge of bin j in z.
    pub fn lower_edge(&self, j: usize) -> f64 {
        if j <= self.n_lin {
            let u = j as f64 * self.sqrt_z_width;
            u * u
        } else {
            self.z_log() * 10f64.powf((j - self.n_lin) as f64 / self.bins_per_decade)
        }
    }

    /// (lower, upper) edges of bin j in z.
    pub fn edges(&self, j: usize) -> (f64, f64) {
        (self.lower_edge(j), self.lower_edge(j + 1))
    }
}

/// Additive statistics of one block of snapshots.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Block {
    /// Samples per bin.
    pub counts: Vec<u64>,
    /// Samples in the block.
    pub samples: u64,
    /// Snapshots in the block.
    pub snapshots: u64,
    /// Σz, Σz², Σz³ over the block's samples.
    pub moments: [f64; 3],
}

impl Block {
    fn add(&mut self, j: usize, z: f64) {
        if j >= self.counts.len() {
            self.counts.resize(j + 1, 0);
        }
        self.counts[j] += 1;
        self.samples += 1;
        let z2 = z * z;
        self.moments[0] += z;
        self.moments[1] += z2;
        self.moments[2] += z2 * z;
    }

    fn absorb(&mut self, o: &Block) {
        if o.counts.len() > self.counts.len() {
            self.counts.resize(o.counts.len(), 0);
        }
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        self.samples += o.samples;
        self.snapshots += o.snapshots;
        for k in 0..3 {
            self.moments[k] += o.moments[k];
        }
    }

    /// Count of bin j (0 beyond the stored range).
    pub fn count(&self, j: usize) -> u64 {
        self.counts.get(j).copied().unwrap_or(0)
    }
}

/// Global (not per-block) sums of one bin, for the bin barycentre and
/// within-bin means used by the robust estimators.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BinSums {
    /// Σz.
    pub z: f64,
    /// Σz².
    pub z2: f64,
    /// Σz³.
    pub z3: f64,
    /// Σ ln z.
    pub ln_z: f64,
}

/// Accumulator of the scaled distribution φ(z) and the moments of z, in
/// blocks of snapshots (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaledDistribution {
    dim: usize,
    spec: BinSpec,
    snapshots_per_block: usize,
    max_blocks: usize,
    blocks: Vec<Block>,
    current: Block,
    bin_sums: Vec<BinSums>,
    z_max: f64,
}

impl ScaledDistribution {
    /// An empty accumulator for dimension `dim` (2 or 3) with blocks of
    /// `snapshots_per_block` snapshots and at most 256 closed blocks.
    pub fn new(dim: usize, spec: BinSpec, snapshots_per_block: usize) -> Result<Self> {
        granular_kinetics::error::check_dim(dim)?;
        if snapshots_per_block == 0 {
            return Err(invalid("snapshots_per_block must be ≥ 1"));
        }
        Ok(Self {
            dim,
            spec,
            snapshots_per_block,
            max_blocks: 256,
            blocks: Vec::new(),
            current: Block::default(),
            bin_sums: Vec::new(),
            z_max: 0.0,
        })
    }

    /// Sets the maximum number of closed blocks (even, ≥ 4) before
    /// neighbouring blocks are merged in pairs.
    pub fn with_max_blocks(mut self, max_blocks: usize) -> Result<Self> {
        if max_blocks < 4 || max_blocks % 2 != 0 {
            return Err(invalid(format!(
                "max_blocks = {max_blocks} must be even and ≥ 4"
            )));
        }
        self.max_blocks = max_blocks;
        self.compact();
        Ok(self)
    }

    /// Checks the invariants of an accumulator read back (from a
    /// checkpoint) that should be of dimension `dim`: that dimension,
    /// blocks of 1 to 2³² snapshots, an even maximum of at least 4 blocks
    /// and fewer closed blocks than it, a finite largest z — what adding
    /// and merging rely on (a maximum of 0 blocks, say, would merge for
    /// ever).
    pub fn check(&self, dim: usize) -> Result<()> {
        check_blocking(
            (self.dim, dim),
            self.snapshots_per_block,
            self.max_blocks,
            self.blocks.len(),
            self.z_max,
        )?;
        check_counts(
            self.blocks
                .iter()
                .chain(std::iter::once(&self.current))
                .map(|b| (&b.counts[..], b.samples, b.snapshots)),
        )
    }

    /// Spatial dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Bin specification.
    pub fn spec(&self) -> &BinSpec {
        &self.spec
    }

    /// Current block length in snapshots (doubles when blocks are merged).
    pub fn snapshots_per_block(&self) -> usize {
        self.snapshots_per_block
    }

    /// Largest z seen.
    pub fn z_max(&self) -> f64 {
        self.z_max
    }

    /// Total samples (closed blocks and the open one).
    pub fn samples(&self) -> u64 {
        self.blocks.iter().map(|b| b.samples).sum::<u64>() + self.current.samples
    }

    /// Total snapshots.
    pub fn snapshots(&self) -> u64 {
        self.blocks.iter().map(|b| b.snapshots).sum::<u64>() + self.current.snapshots
    }

    /// Closed blocks (the open block is not included).
    pub fn closed_blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// All blocks used by the estimators: the closed ones, plus the open
    /// one if it holds samples.
    pub fn blocks(&self) -> Vec<&Block> {
        let mut v: Vec<&Block> = self.blocks.iter().collect();
        if self.current.samples > 0 {
            v.push(&self.current);
        }
        v
    }

    /// Global per-bin sums.
    pub fn bin_sums(&self) -> &[BinSums] {
        &self.bin_sums
    }

    /// Number of bins in use (up to the largest z seen).
    pub fn bins(&self) -> usize {
        self.bin_sums.len()
    }

    /// Adds one sample z = E/T of the current snapshot (finite, ≥ 0).
    #[inline]
    pub fn add_z(&mut self, z: f64) -> Result<()> {
        if !(z.is_finite() && z >= 0.0) {
            return Err(invalid(format!("z = {z} must be finite and ≥ 0")));
        }
        let j = self.spec.index(z);
        self.current.add(j, z);
        if j >= self.bin_sums.len() {
            self.bin_sums.resize(j + 1, BinSums::default());
        }
        let s = &mut self.bin_sums[j];
        s.z += z;
        s.z2 += z * z;
        s.z3 += z * z * z;
        s.ln_z += z.ln();
        if z > self.z_max {
            self.z_max = z;
        }
        Ok(())
    }

    /// Ends the current snapshot; closes the block when it is full.
    pub fn end_snapshot(&mut self) {
        self.current.snapshots += 1;
        if self.current.snapshots as usize >= self.snapshots_per_block {
            self.close_block();
        }
    }

    /// Adds a snapshot of z values and ends it.
    pub fn push_z_snapshot(&mut self, z: &[f64]) -> Result<()> {
        for &x in z {
            self.add_z(x)?;
        }
        self.end_snapshot();
        Ok(())
    }

    /// Adds a snapshot given as an iterator of z values and ends it (e.g.
    /// `acc.push_z_iter(snapshot.z_values())?` with the DSMC's snapshot view).
    pub fn push_z_iter<I: IntoIterator<Item = f64>>(&mut self, z: I) -> Result<()> {
        for x in z {
            self.add_z(x)?;
        }
        self.end_snapshot();
        Ok(())
    }

    /// Adds a snapshot of velocities (mean flow assumed zero, as in the
    /// engines): T/m = ⟨|v|²⟩/d of this snapshot, z_i = |v_i|²/(2T/m).
    /// Returns T/m. The mass drops out of z.
    pub fn push_velocities<const D: usize>(&mut self, v: &[[f64; D]]) -> Result<f64> {
        if D != self.dim {
            return Err(invalid(format!(
                "velocities of dimension {D} for an accumulator of dimension {}",
                self.dim
            )));
        }
        if v.is_empty() {
            return Err(invalid("empty velocity snapshot"));
        }
        let s: f64 = v.iter().map(|x| x.iter().map(|c| c * c).sum::<f64>()).sum();
        let t = s / (v.len() * D) as f64;
        if !(t.is_finite() && t > 0.0) {
            return Err(invalid(format!(
                "snapshot temperature T/m = {t} must be finite and > 0"
            )));
        }
        let k = 1.0 / (2.0 * t);
        for x in v {
            self.add_z(x.iter().map(|c| c * c).sum::<f64>() * k)?;
        }
        self.end_snapshot();
        Ok(t)
    }

    /// Closes the open block (if it holds any snapshot).
    pub fn close_block(&mut self) {
        if self.current.snapshots > 0 || self.current.samples > 0 {
            let b = std::mem::take(&mut self.current);
            self.blocks.push(b);
            self.compact();
        }
    }

    fn compact(&mut self) {
        compact_blocks(
            &mut self.blocks,
            self.max_blocks,
            &mut self.snapshots_per_block,
        );
    }

    /// Merges another accumulator (another thread or replica) into this one.
    /// Both open blocks are closed first; the blocks are concatenated (blocks
    /// of independent replicas are independent). Dimension and bins must agree.
    pub fn merge(&mut self, mut other: ScaledDistribution) -> Result<()> {
        if other.dim != self.dim {
            return Err(SimilarityError::Incompatible(format!(
                "dimensions {} and {}",
                self.dim, other.dim
            )));
        }
        if other.spec != self.spec {
            return Err(SimilarityError::Incompatible(
                "different bin specifications".into(),
            ));
        }
        self.close_block();
        other.close_block();
        self.blocks.append(&mut other.blocks);
        if other.bin_sums.len() > self.bin_sums.len() {
            self.bin_sums
                .resize(other.bin_sums.len(), BinSums::default());
        }
        for (a, b) in self.bin_sums.iter_mut().zip(&other.bin_sums) {
            a.z += b.z;
            a.z2 += b.z2;
            a.z3 += b.z3;
            a.ln_z += b.ln_z;
        }
        self.z_max = self.z_max.max(other.z_max);
        self.snapshots_per_block = self.snapshots_per_block.max(other.snapshots_per_block);
        self.compact();
        Ok(())
    }

    /// The estimated φ(z) with batch-means errors, f̃ and φ/φ_M (see
    /// [`PhiTable`]). Needs ≥ 2 blocks.
    pub fn phi(&self) -> Result<PhiTable> {
        let blocks = self.blocks();
        let z_sum: Vec<f64> = self.bin_sums.iter().map(|b| b.z).collect();
        phi_table(self.dim, &self.spec, &blocks, &z_sum, self.z_max)
    }

    /// The delete-one-block estimates of φ over the bins of [`Self::phi`]
    /// (see [`JackknifePhi`]). Needs ≥ 2 blocks.
    pub fn jackknife_phi(&self) -> Result<JackknifePhi> {
        jackknife_phi(&self.spec, &self.blocks(), self.bin_sums.len())
    }
}

/// The per-block sums a φ table is estimated from: the (possibly weighted)
/// count of each bin, the block's total and its raw sample counts.
trait BlockCounts {
    /// (Weighted) count of bin j.
    fn mass(&self, j: usize) -> f64;
    /// Total (weighted) count of the block, the normaliser.
    fn total(&self) -> f64;
    /// Raw samples in bin j.
    fn samples_in(&self, j: usize) -> u64;
    /// Raw samples in the block.
    fn samples(&self) -> u64;
    /// Snapshots in the block.
    fn snapshots(&self) -> u64;
}

impl BlockCounts for Block {
    fn mass(&self, j: usize) -> f64 {
        self.count(j) as f64
    }
    fn total(&self) -> f64 {
        self.samples as f64
    }
    fn samples_in(&self, j: usize) -> u64 {
        self.count(j)
    }
    fn samples(&self) -> u64 {
        self.samples
    }
    fn snapshots(&self) -> u64 {
        self.snapshots
    }
}

/// φ(z) from blocks: per bin j the ratio estimator φ_j = Σ_k c_kj/(Σ_k n_k Δz_j)
/// with batch-means errors var φ_j = B/(B−1) Σ_k (c_kj − p_j n_k)²/(N Δz_j)²
/// (c_kj the (weighted) count of bin j in block k, n_k the block's total,
/// N = Σ n_k, p_j = C_j/N); `z_sum[j]` is the (weighted) Σz of bin j.
fn phi_table<B: BlockCounts>(
    dim: usize,
    spec: &BinSpec,
    blocks: &[&B],
    z_sum: &[f64],
    z_max: f64,
) -> Result<PhiTable> {
    let nb = blocks.len();
    if nb < 2 {
        return Err(insufficient(format!(
            "φ errors need ≥ 2 blocks of snapshots, have {nb}"
        )));
    }
    let n: f64 = blocks.iter().map(|b| b.total()).sum();
    let d = dim as f64;
    let gd = gamma(d / 2.0);
    let mut rows = Vec::with_capacity(z_sum.len());
    for (j, &zs) in z_sum.iter().enumerate() {
        let (lo, hi) = spec.edges(j);
        let dz = hi - lo;
        let c: f64 = blocks.iter().map(|b| b.mass(j)).sum();
        let p = c / n;
        let var_c: f64 = blocks
            .iter()
            .map(|b| (b.mass(j) - p * b.total()).powi(2))
            .sum::<f64>()
            * nb as f64
            / (nb - 1) as f64;
        let phi = p / dz;
        let stderr = var_c.sqrt() / (n * dz);
        let z = if c > 0.0 {
            zs / c
        } else {
            let u = 0.5 * (lo.sqrt() + hi.sqrt());
            u * u
        };
        let dos = z.powf(d / 2.0 - 1.0) / gd;
        let pm = (upper_gamma(d / 2.0, lo) - upper_gamma(d / 2.0, hi)).max(0.0);
        let maxwell = pm / dz;
        rows.push(PhiRow {
            z_lo: lo,
            z_hi: hi,
            z,
            count: blocks.iter().map(|b| b.samples_in(j)).sum(),
            phi,
            stderr,
            reduced: phi / dos,
            reduced_stderr: stderr / dos,
            maxwell,
            ratio_to_maxwell: if maxwell > 0.0 {
                phi / maxwell
            } else {
                f64::NAN
            },
            ratio_stderr: if maxwell > 0.0 {
                stderr / maxwell
            } else {
                f64::NAN
            },
        });
    }
    Ok(PhiTable {
        dim,
        samples: blocks.iter().map(|b| b.samples()).sum(),
        snapshots: blocks.iter().map(|b| b.snapshots()).sum(),
        blocks: nb,
        z_max,
        rows,
    })
}

/// Delete-one-block estimates of φ: `phi[i][j]` is φ over bin j estimated
/// without block i (the same ratio estimator as the [`PhiTable`]). Any
/// statistic θ(φ) then has the jackknife variance (B−1)/B Σ_i (θ_i − θ̄)²
/// with all correlations between bins included — between neighbouring
/// bins of the deep tail they are strong (a family of tracer copies feeds
/// many bins of one block), so errors of fitted slopes from the per-bin
/// errors alone are not honest there.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JackknifePhi {
    /// φ per deleted block (outer) and bin (inner).
    pub phi: Vec<Vec<f64>>,
}

impl JackknifePhi {
    /// Number of delete-one estimates (blocks).
    pub fn len(&self) -> usize {
        self.phi.len()
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.phi.is_empty()
    }

    /// The jackknife covariance (B−1)/B Σ_i (a_i − ā)(b_i − b̄) of two
    /// statistics given as their delete-one values.
    pub fn covariance(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len().min(b.len());
        if n < 2 {
            return f64::NAN;
        }
        let ma = a[..n].iter().sum::<f64>() / n as f64;
        let mb = b[..n].iter().sum::<f64>() / n as f64;
        let s: f64 = a[..n]
            .iter()
            .zip(&b[..n])
            .map(|(x, y)| (x - ma) * (y - mb))
            .sum();
        s * (n - 1) as f64 / n as f64
    }
}

fn jackknife_phi<B: BlockCounts>(
    spec: &BinSpec,
    blocks: &[&B],
    bins: usize,
) -> Result<JackknifePhi> {
    let nb = blocks.len();
    if nb < 2 {
        return Err(insufficient(format!(
            "a jackknife needs ≥ 2 blocks of snapshots, have {nb}"
        )));
    }
    let n: f64 = blocks.iter().map(|b| b.total()).sum();
    let dz: Vec<f64> = (0..bins)
        .map(|j| {
            let (lo, hi) = spec.edges(j);
            hi - lo
        })
        .collect();
    let c: Vec<f64> = (0..bins)
        .map(|j| blocks.iter().map(|b| b.mass(j)).sum())
        .collect();
    let phi = blocks
        .iter()
        .map(|b| {
            let rest = n - b.total();
            (0..bins)
                .map(|j| (c[j] - b.mass(j)).max(0.0) / (rest * dz[j]))
                .collect()
        })
        .collect();
    Ok(JackknifePhi { phi })
}

/// Additive statistics of one block of weighted snapshots.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct WeightedBlock {
    /// Summed weight per bin.
    pub weights: Vec<f64>,
    /// Raw samples per bin.
    pub counts: Vec<u64>,
    /// Summed weight of all samples (the normaliser).
    pub total: f64,
    /// Raw samples.
    pub samples: u64,
    /// Snapshots.
    pub snapshots: u64,
}

impl WeightedBlock {
    fn add(&mut self, j: usize, w: f64) {
        if j >= self.counts.len() {
            self.counts.resize(j + 1, 0);
            self.weights.resize(j + 1, 0.0);
        }
        self.counts[j] += 1;
        self.weights[j] += w;
        self.total += w;
        self.samples += 1;
    }

    fn absorb(&mut self, o: &WeightedBlock) {
        if o.counts.len() > self.counts.len() {
            self.counts.resize(o.counts.len(), 0);
            self.weights.resize(o.counts.len(), 0.0);
        }
        for (a, b) in self.counts.iter_mut().zip(&o.counts) {
            *a += b;
        }
        for (a, b) in self.weights.iter_mut().zip(&o.weights) {
            *a += b;
        }
        self.total += o.total;
        self.samples += o.samples;
        self.snapshots += o.snapshots;
    }

    /// Summed weight of bin j (0 beyond the stored range).
    pub fn weight(&self, j: usize) -> f64 {
        self.weights.get(j).copied().unwrap_or(0.0)
    }
}

impl BlockCounts for WeightedBlock {
    fn mass(&self, j: usize) -> f64 {
        self.weight(j)
    }
    fn total(&self) -> f64 {
        self.total
    }
    fn samples_in(&self, j: usize) -> u64 {
        self.counts.get(j).copied().unwrap_or(0)
    }
    fn samples(&self) -> u64 {
        self.samples
    }
    fn snapshots(&self) -> u64 {
        self.snapshots
    }
}

/// Accumulator of φ(z) from **weighted** samples (z_i, w_i), e.g. the split
/// and merged tracers of the DSMC's rare-event sampler: the estimate of
/// φ over bin j is Σ w_i 1[z_i ∈ j] / (Σ w_i · Δz_j), summed over snapshots,
/// with the same bins, blocks and batch-means errors as
/// [`ScaledDistribution`] (the normaliser of a block is its summed weight).
/// `count` in the resulting [`PhiTable`] is the raw number of samples (not
/// the number of independent ones: samples of one snapshot and copies of
/// one ancestor are correlated, which the block errors account for).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightedDistribution {
    dim: usize,
    spec: BinSpec,
    snapshots_per_block: usize,
    max_blocks: usize,
    blocks: Vec<WeightedBlock>,
    current: WeightedBlock,
    /// Σ w z per bin.
    z_sum: Vec<f64>,
    z_max: f64,
}

impl WeightedDistribution {
    /// An empty accumulator for dimension `dim` (2 or 3) with blocks of
    /// `snapshots_per_block` snapshots and at most 256 closed blocks (then
    /// neighbours are merged in pairs, as in [`ScaledDistribution`]).
    pub fn new(dim: usize, spec: BinSpec, snapshots_per_block: usize) -> Result<Self> {
        granular_kinetics::error::check_dim(dim)?;
        if snapshots_per_block == 0 {
            return Err(invalid("snapshots_per_block must be ≥ 1"));
        }
        Ok(Self {
            dim,
            spec,
            snapshots_per_block,
            max_blocks: 256,
            blocks: Vec::new(),
            current: WeightedBlock::default(),
            z_sum: Vec::new(),
            z_max: 0.0,
        })
    }

    /// Checks the invariants of an accumulator read back that should be
    /// of dimension `dim`: those of [`ScaledDistribution::check`], and
    /// blocks of as many weights as counts, the weights finite and ≥ 0 and
    /// summing to the block's total.
    pub fn check(&self, dim: usize) -> Result<()> {
        check_blocking(
            (self.dim, dim),
            self.snapshots_per_block,
            self.max_blocks,
            self.blocks.len(),
            self.z_max,
        )?;
        for b in self.blocks.iter().chain(std::iter::once(&self.current)) {
            let sum: f64 = b.weights.iter().sum();
            if b.weights.len() != b.counts.len()
                || b.weights.iter().any(|w| !(w.is_finite() && *w >= 0.0))
                || !(b.total.is_finite() && (b.total - sum).abs() <= 1e-9 * b.total.abs().max(sum))
            {
                return Err(invalid(
                    "a weighted block whose weights do not match its counts or its total",
                ));
            }
        }
        if self.z_sum.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(invalid("a weighted Σ w z that is not finite and ≥ 0"));
        }
        check_counts(
            self.blocks
                .iter()
                .chain(std::iter::once(&self.current))
                .map(|b| (&b.counts[..], b.samples, b.snapshots)),
        )
    }

    /// Bin specification.
    pub fn spec(&self) -> &BinSpec {
        &self.spec
    }

    /// Largest z seen.
    pub fn z_max(&self) -> f64 {
        self.z_max
    }

    /// Raw samples (closed blocks and the open one).
    pub fn samples(&self) -> u64 {
        self.blocks.iter().map(|b| b.samples).sum::<u64>() + self.current.samples
    }

    /// Snapshots.
    pub fn snapshots(&self) -> u64 {
        self.blocks.iter().map(|b| b.snapshots).sum::<u64>() + self.current.snapshots
    }

    /// The blocks used by the estimators (the open one if it holds samples).
    pub fn blocks(&self) -> Vec<&WeightedBlock> {
        let mut v: Vec<&WeightedBlock> = self.blocks.iter().collect();
        if self.current.samples > 0 {
            v.push(&self.current);
        }
        v
    }

    /// Adds one weighted sample (z ≥ 0 finite, w > 0 finite) of the current snapshot.
    #[inline]
    pub fn add(&mut self, z: f64, w: f64) -> Result<()> {
        if !(z.is_finite() && z >= 0.0) {
            return Err(invalid(format!("z = {z} must be finite and ≥ 0")));
        }
        if !(w.is_finite() && w > 0.0) {
            return Err(invalid(format!("weight = {w} must be finite and > 0")));
        }
        let j = self.spec.index(z);
        self.current.add(j, w);
        if j >= self.z_sum.len() {
            self.z_sum.resize(j + 1, 0.0);
        }
        self.z_sum[j] += w * z;
        if z > self.z_max {
            self.z_max = z;
        }
        Ok(())
    }

    /// Ends the current snapshot; closes the block when it is full.
    pub fn end_snapshot(&mut self) {
        self.current.snapshots += 1;
        if self.current.snapshots as usize >= self.snapshots_per_block {
            self.close_block();
        }
    }

    /// Closes the open block (if it holds anything).
    pub fn close_block(&mut self) {
        if self.current.snapshots > 0 || self.current.samples > 0 {
            let b = std::mem::take(&mut self.current);
            self.blocks.push(b);
            compact_blocks(
                &mut self.blocks,
                self.max_blocks,
                &mut self.snapshots_per_block,
            );
        }
    }

    /// Merges another accumulator (another replica): blocks are concatenated.
    pub fn merge(&mut self, mut other: WeightedDistribution) -> Result<()> {
        if other.dim != self.dim || other.spec != self.spec {
            return Err(SimilarityError::Incompatible(
                "weighted distributions of different dimension or bins".into(),
            ));
        }
        self.close_block();
        other.close_block();
        for b in other.blocks {
            self.blocks.push(b);
        }
        if other.z_sum.len() > self.z_sum.len() {
            self.z_sum.resize(other.z_sum.len(), 0.0);
        }
        for (a, b) in self.z_sum.iter_mut().zip(&other.z_sum) {
            *a += b;
        }
        self.z_max = self.z_max.max(other.z_max);
        self.snapshots_per_block = self.snapshots_per_block.max(other.snapshots_per_block);
        compact_blocks(
            &mut self.blocks,
            self.max_blocks,
            &mut self.snapshots_per_block,
        );
        Ok(())
    }

    /// The estimated φ(z) with batch-means errors (see [`PhiTable`]; `count`
    /// is the raw number of weighted samples). Needs ≥ 2 blocks.
    pub fn phi(&self) -> Result<PhiTable> {
        let blocks = self.blocks();
        phi_table(self.dim, &self.spec, &blocks, &self.z_sum, self.z_max)
    }

    /// The delete-one-block estimates of φ over the bins of [`Self::phi`]
    /// (see [`JackknifePhi`]). Needs ≥ 2 blocks.
    pub fn jackknife_phi(&self) -> Result<JackknifePhi> {
        jackknife_phi(&self.spec, &self.blocks(), self.z_sum.len())
    }
}

/// Blocks that can absorb their successor (pairwise merging).
trait Absorb {
    fn absorb(&mut self, o: &Self);
}

impl Absorb for Block {
    fn absorb(&mut self, o: &Block) {
        Block::absorb(self, o)
    }
}

impl Absorb for WeightedBlock {
    fn absorb(&mut self, o: &WeightedBlock) {
        WeightedBlock::absorb(self, o)
    }
}

/// The invariants of a blocked accumulator (see
/// [`ScaledDistribution::check`]).
fn check_blocking(
    (dim, want): (usize, usize),
    snapshots_per_block: usize,
    max_blocks: usize,
    blocks: usize,
    z_max: f64,
) -> Result<()> {
    if dim != want {
        return Err(invalid(format!("dimension {dim}, not {want}")));
    }
    granular_kinetics::error::check_dim(dim)?;
    if !(1..=1 << 32).contains(&snapshots_per_block) {
        return Err(invalid(format!(
            "snapshots per block = {snapshots_per_block} must be in [1, 2^32]"
        )));
    }
    if max_blocks < 4 || max_blocks % 2 != 0 || blocks >= max_blocks {
        return Err(invalid(format!(
            "{blocks} closed blocks of at most {max_blocks}: need an even maximum ≥ 4, not reached"
        )));
    }
    if !(z_max.is_finite() && z_max >= 0.0) {
        return Err(invalid(format!(
            "largest z = {z_max} must be finite and ≥ 0"
        )));
    }
    Ok(())
}

/// The counts of blocks `(counts per bin, samples, snapshots)`: each block's
/// bins sum to its samples (every sample falls in one bin), and the samples
/// and snapshots of all blocks stay below 2⁶² — a count set near 2⁶⁴ by
/// hand overflowed at the next merge of blocks (found by the checkpoint
/// fuzz under overflow checks: a silent wrap in a release build).
fn check_counts<'a>(blocks: impl Iterator<Item = (&'a [u64], u64, u64)>) -> Result<()> {
    const LIMIT: u128 = 1 << 62;
    let (mut samples, mut snapshots) = (0u128, 0u128);
    for (counts, n, s) in blocks {
        let binned: u128 = counts.iter().map(|&c| c as u128).sum();
        if binned != n as u128 {
            return Err(invalid(format!(
                "a block whose bin counts sum to {binned}, not its {n} samples"
            )));
        }
        samples += n as u128;
        snapshots += s as u128;
    }
    if samples > LIMIT || snapshots > LIMIT {
        return Err(invalid(format!(
            "{samples} samples in {snapshots} snapshots: more than 2^62"
        )));
    }
    Ok(())
}

/// While `blocks` holds ≥ `max_blocks`, merges neighbours in pairs and
/// doubles the block length (the Flyvbjerg–Petersen blocking idea).
fn compact_blocks<B: Absorb>(
    blocks: &mut Vec<B>,
    max_blocks: usize,
    snapshots_per_block: &mut usize,
) {
    while blocks.len() >= max_blocks {
        let old = std::mem::take(blocks);
        let mut it = old.into_iter();
        while let Some(mut a) = it.next() {
            if let Some(b) = it.next() {
                a.absorb(&b);
            }
            blocks.push(a);
        }
        *snapshots_per_block *= 2;
    }
}

/// Regularised upper incomplete gamma Q(a, x), with Q(a, 0) = 1, Q(a, ∞) = 0.
fn upper_gamma(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        1.0
    } else if !x.is_finite() {
        0.0
    } else {
        gamma_ur(a, x)
    }
}

/// One bin of the estimated scaled distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhiRow {
    /// Lower bin edge in z.
    pub z_lo: f64,
    /// Upper bin edge in z.
    pub z_hi: f64,
    /// Representative z: the mean of the samples in the bin (the √z
    /// midpoint for an empty bin).
    pub z: f64,
    /// Samples in the bin.
    pub count: u64,
    /// φ averaged over the bin: count/(N Δz).
    pub phi: f64,
    /// Batch-means standard error of φ.
    pub stderr: f64,
    /// Reduced distribution f̃ = Γ(d/2) φ/z^{d/2−1} at the representative z
    /// (normalised so that the Maxwellian gives e^{−z}).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub reduced: f64,
    /// Standard error of f̃.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub reduced_stderr: f64,
    /// The Maxwellian φ_M averaged over the bin (exact incomplete gamma).
    pub maxwell: f64,
    /// φ/φ_M (bin averages).
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub ratio_to_maxwell: f64,
    /// Standard error of φ/φ_M.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub ratio_stderr: f64,
}

/// The estimated φ(z) over all bins up to the largest z seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhiTable {
    /// Spatial dimension.
    pub dim: usize,
    /// Samples used.
    pub samples: u64,
    /// Snapshots used.
    pub snapshots: u64,
    /// Blocks of the batch means.
    pub blocks: usize,
    /// Largest z seen.
    #[serde(deserialize_with = "crate::estimate::f64_or_nan")]
    pub z_max: f64,
    /// The bins, in increasing z.
    pub rows: Vec<PhiRow>,
}

impl PhiTable {
    /// The bin holding `z` (z_lo ≤ z < z_hi; the last bin includes its upper
    /// edge), or None outside the table or for a non-finite `z`.
    pub fn row_at(&self, z: f64) -> Option<&PhiRow> {
        if !z.is_finite() {
            return None;
        }
        // the rows are in increasing z with contiguous edges
        let i = self.rows.partition_point(|r| r.z_hi <= z);
        match self.rows.get(i) {
            Some(r) if r.z_lo <= z => Some(r),
            None => self.rows.last().filter(|r| r.z_hi == z),
            _ => None,
        }
    }

    /// φ at `z`: the average over the bin holding `z`, with its batch-means
    /// standard error (None outside the table; see [`PhiTable::row_at`]).
    pub fn phi_at(&self, z: f64) -> Option<Estimate> {
        self.row_at(z).map(|r| Estimate::new(r.phi, r.stderr))
    }

    /// The bins in increasing z.
    pub fn iter(&self) -> std::slice::Iter<'_, PhiRow> {
        self.rows.iter()
    }

    /// Bins with at least `min_count` samples and relative error in (0, `max_rel`].
    pub fn significant(&self, min_count: u64, max_rel: f64) -> Vec<&PhiRow> {
        self.rows
            .iter()
            .filter(|r| {
                r.count >= min_count && r.phi > 0.0 && r.stderr > 0.0 && r.stderr <= max_rel * r.phi
            })
            .collect()
    }

    /// The smallest φ resolved with relative error ≤ `max_rel` (e.g. 0.1), and
    /// the z where it is: how deep the run reaches.
    pub fn depth(&self, max_rel: f64) -> Option<(f64, f64)> {
        self.rows
            .iter()
            .filter(|r| {
                r.count >= 2 && r.phi > 0.0 && r.stderr > 0.0 && r.stderr <= max_rel * r.phi
            })
            .min_by(|a, b| a.phi.total_cmp(&b.phi))
            .map(|r| (r.z, r.phi))
    }
}

impl<'a> IntoIterator for &'a PhiTable {
    type Item = &'a PhiRow;
    type IntoIter = std::slice::Iter<'a, PhiRow>;
    fn into_iter(self) -> Self::IntoIter {
        self.rows.iter()
    }
}
