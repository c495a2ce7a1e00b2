//! # granular-dsmc
//!
//! Exact direct simulation Monte Carlo (DSMC) of the spatially homogeneous
//! inelastic Boltzmann–Enskog equation ∂f/∂t = χ J[f, f] (+ drive), d = 2 and
//! d = 3 through one code path (`const D: usize`).
//!
//! ## The algorithm, and why it is exact
//!
//! N particles represent the gas. Each unordered pair {i, j} collides as a
//! Poisson process of rate λ q(g_ij), g_ij = v_i − v_j, with
//! λ = nχσ^{d−1}β1/(N − 1) and q(g) = |g| for hard spheres (β1 = ∫(ĝ·σ̂)Θ dσ̂,
//! so that the mean frequency per particle is ω = nχσ^{d−1}β1⟨|g|⟩, the
//! Enskog value; docs/CONVENTIONS.md). This N-particle master equation is simulated
//! *without time step* by uniformisation (thinning) with a state-dependent
//! majorant Q ≥ q that is a true upper bound for every pair at every instant:
//!
//! - **Majorant.** The engine keeps upper bounds b1 ≥ b2 of the largest and
//!   second-largest speed (updated with every new speed, recomputed exactly
//!   every N/2 collisions to stay tight). For every pair,
//!   |g_ij| ≤ |v_i| + |v_j| ≤ b1 + b2 =: G, exactly, at every instant.
//! - **Candidates.** A candidate is a uniformly random ordered pair (i, j)
//!   (exact Lemire indices); candidates form a Poisson process of total
//!   rate Λ = λ G N(N − 1)/2, which only changes when a collision changes
//!   the state.
//! - **Acceptance.** A candidate collides with probability |g_ij|/G ≤ 1, so
//!   the accepted collisions of pair {i, j} form a Poisson process of rate
//!   exactly λ|g_ij|. No pair, however fast, is ever under-sampled: the
//!   high-energy tail collides at its true rate (contrast Bird's running
//!   g_max estimate, which fast particles can exceed).
//! - **Large N: in two stages.** Once the velocities exceed a cache
//!   ([`Simulation::two_stage`]) each particle also carries a speed level q_i
//!   (a byte) with S_i = (q_i + 1)Δ ≥ |v_i|, and M > every level
//!   ([`levels`]). Candidates come at the rate λ N(N − 1) MΔ (≈ the same:
//!   MΔ ≈ b1 ≈ G/2); the first particle passes with probability
//!   (q_i + 1)/M (an exact integer test on its byte), then the pair with
//!   probability |g_ij|/(S_i + S_j). The two orders of a pair together pass
//!   with probability |g_ij|/(MΔ): the same exact chain, but 70 % of the
//!   candidates are decided on a byte in cache, without loading velocities
//!   from memory.
//! - **Time.** With [`Clock::Poisson`] each candidate advances time by an
//!   exponential variate of rate Λ: this is the continuous-time process
//!   itself. With [`Clock::Mean`] (default) it advances by 1/Λ, the
//!   conditional mean given the jump chain; the chain of states is the same
//!   exact chain, only the time stamps are smoothed (the unelapsed part of a
//!   wait carries over across a white-noise kick, so the integrated rate is
//!   exact).
//! - **The line of centres** σ̂ of an accepted hard-sphere pair has density
//!   ∝ (ĝ·σ̂)Θ(ĝ·σ̂) (the hard-sphere scattering law), sampled exactly; in
//!   3D through the isotropy of elastic hard-sphere scattering,
//!   (g·σ̂)σ̂ = (g − |g|ω̂)/2 with ω̂ uniform.
//!
//! Each collision is one sequential update; there is no batch of pairs per
//! time step and hence no O(Δt) bias (docs/CONVENTIONS.md § 14). The
//! acceptance ⟨|g|⟩/G is ≈ 0.22 for a Maxwellian at N = 10⁵ in 3D and falls
//! slowly (like 1/√ln N) with N; candidates are cheap: they are drawn 16
//! candidates ahead from a separate stream (stepped in SIMD registers) and
//! their velocities prefetched (in two stages, only those that will pass the
//! first), so random memory access overlaps with work.
//!
//! Storage is the velocity array (8·d bytes per particle), and the levels
//! in two stages (one more byte). Velocities
//! are stored in units of 2^e (physical v = w·2^e) and rescaled by exact
//! powers of two to stay O(1); the residual mean flow from rounding is
//! removed at each rescaling (it would otherwise grow like 1/√T relative to
//! the thermal speeds); rescaling all velocities is an exact symmetry of the
//! hard-sphere HCS.
//!
//! ## Drives
//! [`Drive::Free`] (free cooling, physical time), [`Drive::Scaled`] (the
//! scaled HCS: velocities are reported rescaled to the initial temperature,
//! while ln T and the reduced time s = ∫√T dt keep the cooling), and
//! [`Drive::WhiteNoise`] (Gaussian kicks every `kick_interval` mean free times,
//! exact Brownian increments, a Lie splitting with error O(kick_interval)).
//!
//! ## Example: a free-cooling run
//! ```
//! use granular_dsmc::{Axis, Clock, Config, Drive, Init, Kernel, Simulation, Trace};
//! use granular_kinetics::GasProperties;
//! let gas = GasProperties::dilute(3, 1.0, 1.0, 1.0)?;
//! let cfg = Config::new(gas, 0.9, Kernel::HardSphere, Drive::Free,
//!                       Init::Maxwell { temperature: 1.0 }, 1000, Clock::Mean, 42)?;
//! let mut sim = Simulation::<3>::new(&cfg, 0)?;
//! let mut trace = Trace::default();
//! sim.run(Axis::CollisionsPerParticle, &[0.0, 5.0, 10.0], &mut trace);
//! assert!(trace.samples[2].temperature < trace.samples[0].temperature);
//! # Ok::<(), granular_kinetics::ParameterError>(())
//! ```

#![warn(missing_docs)]

pub mod config;
pub mod engine;
pub mod levels;
pub mod majorant;
pub mod observe;
pub mod replicas;
pub mod tracers;

pub use config::{Clock, Config, Drive, Init, Kernel};
pub use engine::{replica_rng, Axis, Clocks, EngineState, Simulation};
pub use observe::{Moments, Observer, Sample, Snapshot, Trace};
pub use replicas::{run_replicas, Ensemble};
pub use tracers::{Levels, TracerConfig, TracerCounters, TracerState, Tracers};

/// x ≤ y, false if either is NaN (the restore checks refuse on
/// `!at_most(value, limit)`, so that a NaN is refused too).
#[inline]
pub(crate) fn at_most(x: f64, y: f64) -> bool {
    x <= y
}
