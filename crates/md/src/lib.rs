//! # granular-md
//!
//! Event-driven molecular dynamics (EDMD) of smooth inelastic hard disks
//! (D = 2) and spheres (D = 3), one code path through `const D: usize`:
//! the experiments of Esipov & Pöschel (1997), 5000 or 20000 disks of radius
//! 1 in a circle of radius 130 or 260 with a thermal wall, r = 0.999, and the
//! homogeneous cooling state in a periodic box. Conventions: the project's
//! docs/CONVENTIONS.md (T = m⟨|v|²⟩/d, z = E/T, collision rule of
//! [`granular_kinetics::collide`]); mass m = 1, k_B = 1.
//!
//! - [`engine`]: the [`Simulation`] (exact event prediction, cell lists, an
//!   O(log N) event tree with lazy invalidation, walls, TC model, collapse
//!   detection) and its [`MdConfig`];
//! - [`container`]: periodic box, circle/sphere, elastic or thermal [`Wall`];
//! - [`init`]: non-overlapping random positions, initial velocities;
//! - [`observe`]: observers (T(t), velocity snapshots, collision windows,
//!   radial profiles), [`observe::run`] and analysis helpers (collision
//!   concentration, pressure);
//! - [`order`]: order parameters (structure factor and velocity-field modes
//!   at the smallest wave numbers, cell dispersion, collision chains) and
//!   their observer;
//! - [`correlations`]: velocity correlations in the periodic box (the
//!   energy in long-wavelength flow modes, the velocities of the pairs about
//!   to collide).
//!
//! The library draws nothing: snapshot images (particles gray-coded by
//! collisions) are the `granular` command's (`md --snapshot`).
//!
//! A cooling run with T(t) samples and velocity snapshots:
//!
//! ```
//! use granular_md::{observe, Container, MdConfig, Simulation};
//! use granular_kinetics::ConstantRestitution;
//! let n = 400;
//! let cfg = MdConfig::<2>::new(n, 1.0, Container::box_for_packing(n, 1.0, 0.1)?);
//! let mut sim = Simulation::new(cfg, ConstantRestitution::new(0.9)?)?;
//! let mut trace = observe::TemperatureTrace::default();
//! let mut snaps = observe::VelocitySnapshots::<2>::new(5);
//! let plan = observe::RunPlan {
//!     targets: observe::linear_collisions(20 * n as u64, 10),
//!     max_collisions: u64::MAX,
//!     checkpoint_every: None,
//! };
//! let out = observe::run(&mut sim, &plan, &mut [&mut trace, &mut snaps])?;
//! assert!(out.collapse.is_none());
//! assert_eq!(trace.samples.len(), 11);
//! assert!(trace.samples[10].temperature < trace.samples[0].temperature);
//! let z = snaps.snapshots[1].scaled_energies(); // z = E/T, mean 1 in d = 2
//! assert_eq!(z.len(), n);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

#![warn(missing_docs)]
// Index loops over the D components mirror the formulas.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod container;
pub mod correlations;
pub mod engine;
pub mod error;
pub mod init;
pub mod observe;
pub mod order;
pub mod queue;

pub use container::{Container, Wall};
pub use engine::{CollapseRecord, Counters, MdConfig, MdState, Simulation};
pub use error::MdError;
pub use init::InitialVelocities;
pub use observe::{Observer, RunPlan, Target, View};
