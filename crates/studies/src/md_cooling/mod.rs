//! # The MD cooling study: the Haff deficit explained
//!
//! Event-driven MD of inelastic hard disks/spheres in a periodic box,
//! started from an equilibrated elastic fluid (or from the uniform start of
//! `granular md`), cooled with constant restitution r, and measured against
//! Enskog theory with the *measured* a2 (issue 23). The cooling rate is
//! split into its two exact factors (analysis module docs):
//!
//! A/A_E = [ω/ω_E(χ, a2)] · [(ζ/ω)/(ζ/ω)_E(a2)],
//!
//! the collision frequency against Enskog's χ, and the energy loss per
//! collision against molecular chaos, the latter being ⟨(g·σ̂)²⟩_coll/(4T)
//! over its chaotic value. Beside them the study measures the pre-collision
//! correlations of the colliding pairs (⟨v1·v2⟩_coll from the contact shell)
//! and the kinetic energy in the long-wavelength flow modes, with L/L_c (L_c
//! of the shear mode from linear stability, Goldhirsch & Zanetti 1993;
//! Brey et al. 1999) reported per case.
//!
//! - [`spec`]: cases, protocol, presets (validated);
//! - [`run`]: the replicas, recorded as additive sums per group;
//! - [`analysis`]: relaxation, equilibrium controls, the two factors, the
//!   correlations, jackknife statistical and start-window systematic errors;
//! - [`report`]: the document as markdown, the conclusions, the cause line.
//!
//! The study returns values and never prints.

pub mod analysis;
pub mod report;
pub mod run;
pub mod spec;

pub use analysis::{analyse, window_causes, CaseResult, Quantity, WindowCauses};
pub use run::{run_case, CaseRecord};
pub use spec::{CoolingCase, MdCoolingSpec, Preset, Protocol, Start};

use crate::StudyError;
use serde::{Deserialize, Serialize};

/// The study's document: the spec and every case's analysis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MdCoolingDocument {
    /// The spec that produced it.
    pub spec: MdCoolingSpec,
    /// One result per case, in the order of the spec.
    pub cases: Vec<CaseResult>,
}

/// Runs and analyses every case of `spec` (in parallel on the current rayon
/// pool), calling `progress(case index, replicas done, replicas)`.
pub fn run_study(
    spec: &MdCoolingSpec,
    progress: &(dyn Fn(usize, usize, usize) + Sync),
) -> Result<MdCoolingDocument, StudyError> {
    run_study_observed(spec, progress, &mut |_| Ok(()))
}

/// [`run_study`], handing the document of the cases finished so far to
/// `finished` after each case (so that a front end can write partial
/// results); an error of `finished` ends the study.
pub fn run_study_observed(
    spec: &MdCoolingSpec,
    progress: &(dyn Fn(usize, usize, usize) + Sync),
    finished: &mut dyn FnMut(&MdCoolingDocument) -> Result<(), StudyError>,
) -> Result<MdCoolingDocument, StudyError> {
    spec.validate()?;
    let mut doc = MdCoolingDocument {
        spec: spec.clone(),
        cases: Vec::with_capacity(spec.cases.len()),
    };
    for (i, c) in spec.cases.iter().enumerate() {
        let rec = run_case(c, &spec.protocol, &|a, b| progress(i, a, b))?;
        doc.cases.push(analyse(&rec)?);
        finished(&doc)?;
    }
    Ok(doc)
}
