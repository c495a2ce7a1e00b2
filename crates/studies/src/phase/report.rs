//! A sweep as users ask for it and as they get it back: the presets and
//! options of a sweep ([`SweepOptions`], the flags of `granular phase` and
//! the keyword arguments of Python's `granular.phase`), its runs in
//! parallel ([`run_batch`]), and the JSON document of its results
//! ([`document`]) — one implementation for the command and the Python
//! package, so that both give the same numbers bit for bit.

use super::adaptive::Adaptive;
use super::long_time::{extrapolate, LongTime, WindowExponent};
use super::{
    critical_control, fit_boundaries, reclassify, run_unless, summarise_points, threshold_variants,
    Boundaries, ExponentSystematics, Grid, PointSummary, RunResult, RunSpec, Thresholds,
};
use crate::json::{est, num};
use crate::StudyError;
use granular_kinetics::ParameterError;
use granular_similarity::logistic::PowerLawBoundary;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

/// A preset grid (words `standard`, `quick`, `full`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Preset {
    /// The default, the one that answers: a coarse grid (r in [0.2, 0.995],
    /// X in [1.5, 24] for d = 2, [0.6, 3] for d = 3, 6 × 5 points, 1
    /// replica, windows 50, 200 and 800
    /// collisions per particle), then two adaptive rounds of points along
    /// both fitted boundaries of the last window (5 values of X, offsets
    /// −½, 0, ½ of the coarse spacing of ln(1 − r), halved in the second
    /// round, 3 replicas; [`super::adaptive`]).
    #[default]
    Standard,
    /// The CI grid: r in [0.5, 0.98], X in [1.5, 12], 4 × 4 points, 2
    /// replicas, windows 25 and 100 collisions per particle.
    Quick,
    /// The committed diagram: r in [0.3, 0.99], X in [1, 30], 8 × 8
    /// points, 3 replicas, windows 50, 200 and 800.
    Full,
}

crate::words!(Preset, "preset", Standard => "standard", Quick => "quick", Full => "full");

impl Preset {
    /// Its name ("quick" or "full"), as in the document.
    pub fn as_str(self) -> &'static str {
        crate::words::Word::word(self)
    }
}

/// The options of a sweep: a preset and what is changed from it (None:
/// the preset's value); the one home of their defaults
/// ([`SweepOptions::DEFAULT`]) and, through [`SweepOptions::grid`], of
/// their validation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepOptions {
    /// The preset.
    pub preset: Preset,
    /// Dimension (2 or 3; default 2).
    pub dim: Option<usize>,
    /// r from LO to HI, 0 < LO < HI < 1 (log-spaced in 1 − r).
    pub restitution_range: Option<[f64; 2]>,
    /// X = ρ L a^{d−1} from LO to HI, 0 < LO < HI (log-spaced).
    pub control_range: Option<[f64; 2]>,
    /// Grid points: restitutions × controls, each in [1, 64].
    pub points: Option<[usize; 2]>,
    /// Replicas per grid point.
    pub replicas: Option<usize>,
    /// Ends of the observation windows in collisions per particle.
    pub windows: Option<Vec<f64>>,
    /// Collisions per particle of every run (the last window; without
    /// `windows` the windows are C/16, C/4, C).
    pub collisions: Option<f64>,
    /// Packing fraction η (default 0.1).
    pub packing_fraction: Option<f64>,
    /// TC time of Luding & McNamara (0: off).
    pub tc: f64,
    /// Bootstrap resamples of the boundary fits, in [20, 5000].
    pub bootstrap: usize,
    /// Run the elastic (r = 1) control column.
    pub elastic_controls: bool,
    /// Random seed (run k uses seed + k).
    pub seed: u64,
    /// Adaptive rounds after the grid (None: the preset's — 2 for
    /// `standard`, 0 otherwise; [`super::adaptive`]).
    pub adaptive_rounds: Option<usize>,
    /// The windows whose boundaries the adaptive rounds target (None: the
    /// last window).
    pub adaptive_windows: Option<Vec<f64>>,
    /// Replicas per placed point (None: 3).
    pub adaptive_replicas: Option<usize>,
}

impl Default for SweepOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl SweepOptions {
    /// The standard preset as `granular phase` runs it without flags: 200
    /// bootstrap resamples, TC off, the elastic control column, seed 1.
    pub const DEFAULT: SweepOptions = SweepOptions {
        preset: Preset::Standard,
        dim: None,
        restitution_range: None,
        control_range: None,
        points: None,
        replicas: None,
        windows: None,
        collisions: None,
        packing_fraction: None,
        tc: 0.0,
        bootstrap: 200,
        elastic_controls: true,
        seed: 1,
        adaptive_rounds: None,
        adaptive_windows: None,
        adaptive_replicas: None,
    };
}

/// `k` points from `lo` to `hi`, evenly spaced in the logarithm (one
/// point: the geometric mean).
fn log_space(lo: f64, hi: f64, k: usize) -> Vec<f64> {
    if k == 1 {
        return vec![(lo * hi).sqrt()];
    }
    (0..k)
        .map(|i| lo * (hi / lo).powf(i as f64 / (k - 1) as f64))
        .collect()
}

impl SweepOptions {
    /// The grid of the options, every parameter checked (named as the
    /// flag of `granular phase`, with its allowed range).
    pub fn grid(&self) -> Result<Grid, StudyError> {
        let (r_rng, x_rng, pts, reps, wins, rounds) = match self.preset {
            Preset::Full => (
                [0.3, 0.99],
                [1.0, 30.0],
                [8, 8],
                3,
                vec![50.0, 200.0, 800.0],
                0,
            ),
            // d = 3: N = (4π/3)² X³/η², so X ≤ 3 (N ≤ 47000 at η = 0.1)
            Preset::Standard if self.dim == Some(3) => (
                [0.2, 0.995],
                [0.6, 3.0],
                [6, 5],
                1,
                vec![50.0, 200.0, 800.0],
                2,
            ),
            Preset::Standard => (
                [0.2, 0.995],
                [1.5, 24.0],
                [6, 5],
                1,
                vec![50.0, 200.0, 800.0],
                2,
            ),
            Preset::Quick => ([0.5, 0.98], [1.5, 12.0], [4, 4], 2, vec![25.0, 100.0], 0),
        };
        let r = self.restitution_range.unwrap_or(r_rng);
        if !(r[0] > 0.0 && r[0] < r[1] && r[1] < 1.0) {
            return Err(ParameterError::out_of_range(
                "restitution-range",
                format!("{},{}", r[0], r[1]),
                "LO,HI with 0 < LO < HI < 1",
            )
            .into());
        }
        let x = self.control_range.unwrap_or(x_rng);
        if !(x[0] > 0.0 && x[0] < x[1] && x[1].is_finite()) {
            return Err(ParameterError::out_of_range(
                "control-range",
                format!("{},{}", x[0], x[1]),
                "LO,HI with 0 < LO < HI, finite",
            )
            .into());
        }
        let [kr, kx] = self.points.unwrap_or(pts);
        if !(1..=64).contains(&kr) || !(1..=64).contains(&kx) {
            return Err(ParameterError::out_of_range(
                "points",
                format!("{kr},{kx}"),
                "each in [1, 64]",
            )
            .into());
        }
        if let Some(c) = self.collisions {
            if !(c.is_finite() && c > 0.0) {
                return Err(ParameterError::out_of_range("collisions", c, "finite and > 0").into());
            }
        }
        let windows = match (&self.windows, self.collisions) {
            (Some(w), _) => w.clone(),
            (None, Some(c)) => vec![c / 16.0, c / 4.0, c],
            (None, None) => wins,
        };
        if let Some(c) = self.collisions {
            if windows.last() != Some(&c) {
                return Err(ParameterError::Inconsistent(format!(
                    "collisions = {c} must equal the last of the windows"
                ))
                .into());
            }
        }
        if !(20..=5000).contains(&self.bootstrap) {
            return Err(
                ParameterError::out_of_range("bootstrap", self.bootstrap, "in [20, 5000]").into(),
            );
        }
        // 1 − r log-spaced from 1 − HI to 1 − LO, listed by increasing r
        let mut rs: Vec<f64> = log_space(1.0 - r[1], 1.0 - r[0], kr)
            .into_iter()
            .map(|q| 1.0 - q)
            .collect();
        rs.sort_by(f64::total_cmp);
        let grid = Grid {
            dim: self.dim.unwrap_or(2),
            packing_fraction: self.packing_fraction.unwrap_or(0.1),
            radius: 0.5,
            restitutions: rs,
            controls: log_space(x[0], x[1], kx),
            replicas: self.replicas.unwrap_or(reps),
            windows,
            tc: self.tc,
            samples_per_collision: 2.0,
            seed: self.seed,
            elastic_controls: self.elastic_controls,
            adaptive: None,
            placed: Vec::new(),
        };
        let rounds = self.adaptive_rounds.unwrap_or(rounds);
        let grid = Grid {
            adaptive: (rounds > 0).then(|| Adaptive {
                rounds,
                controls: 5,
                offsets: vec![-0.5, 0.0, 0.5],
                replicas: self.adaptive_replicas.unwrap_or(3),
                windows: self
                    .adaptive_windows
                    .clone()
                    .unwrap_or_else(|| grid.windows.last().copied().into_iter().collect()),
            }),
            ..grid
        };
        grid.validate()?;
        Ok(grid)
    }
}

/// The indices of `jobs` by decreasing cost ([`Grid::cost`]; ties: the
/// lower index first), the order in which a sweep runs them (the largest
/// first balances the threads' load).
pub fn by_decreasing_cost(jobs: &[RunSpec]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| {
        Grid::cost(&jobs[b])
            .total_cmp(&Grid::cost(&jobs[a]))
            .then(a.cmp(&b))
    });
    order
}

/// Runs the jobs `which` of `jobs` in parallel on the current rayon pool
/// (default thresholds); the results in the order of `which`, `None` for
/// the runs that `cancel` cut short ([`run_unless`]). Each result is a
/// function of its job alone, so the pool's size changes nothing.
pub fn run_batch(
    jobs: &[RunSpec],
    which: &[usize],
    cancel: &(dyn Fn() -> bool + Sync),
) -> Vec<(usize, Result<Option<RunResult>, StudyError>)> {
    let th = Thresholds::default();
    which
        .par_iter()
        .map(|&i| (i, run_unless(&jobs[i], &th, cancel)))
        .collect()
}

fn point_json(p: &PointSummary) -> Value {
    let o = &p.order;
    json!({
        "restitution": p.restitution,
        "one_minus_r": 1.0 - p.restitution,
        "control": p.control,
        "particles": p.particles,
        "box": p.box_side,
        "packing_fraction": p.packing_fraction,
        "window": p.window,
        "phase": p.phase.as_str(),
        "confidence": p.confidence,
        "replicas": {"gas": p.counts[0], "cluster": p.counts[1], "collapse": p.counts[2]},
        "order": {
            "haff_deviation": est(o.haff_deviation),
            "haff_departed": o.haff_departed,
            "structure_factor": est(o.structure),
            "shear_energy": est(o.transverse),
            "longitudinal_energy": est(o.longitudinal),
            "dispersion": est(o.dispersion),
            "collision_concentration": est(o.concentration),
            "chain_fraction": est(o.chain_fraction),
            "largest_chain_cluster": est(o.largest_chain_cluster),
            "collapse_detected": o.collapse_detected,
            "stalled": o.stalled,
        },
    })
}

/// A boundary exponent is "precise" when its total error is at most this
/// (the precision the standard preset is built for).
pub const PRECISE_EXPONENT: f64 = 0.3;

fn boundary_json(
    b: &Option<PowerLawBoundary>,
    sys: &Option<ExponentSystematics>,
    paper: f64,
) -> Value {
    match (b, sys) {
        (Some(b), Some(sys)) => {
            let total = b.exponent.stderr.hypot(sys.total());
            json!({
                "exponent": est(b.exponent),
                "exponent_systematic": {
                    "thresholds": num(sys.thresholds),
                    "fit_range": num(sys.fit_range),
                    "total": num(sys.total()),
                },
                "exponent_total_error": num(total),
                "precise": total <= PRECISE_EXPONENT,
                "prefactor": est(b.prefactor),
                "log_prefactor": est(b.log_prefactor),
                "observations": b.observations,
                "bootstrap_resamples": b.resamples,
                "paper_exponent": paper,
                "sigmas_from_paper": num((b.exponent.value - paper) / total),
            })
        }
        _ => Value::Null,
    }
}

fn boundaries_json(b: &Boundaries) -> Value {
    json!({
        "window": b.window,
        "gas_cluster": boundary_json(&b.gas_cluster, &b.gas_cluster_systematics, -2.0),
        "cluster_collapse": boundary_json(&b.cluster_collapse, &b.cluster_collapse_systematics, -1.0),
        "stalled_excluded": b.stalled_excluded,
        "notes": b.notes,
    })
}

/// The exponents of one boundary (gas–cluster if `gas_cluster`, else
/// cluster–collapse) at every window, with their total errors.
pub fn window_exponents(bounds: &[Boundaries], gas_cluster: bool) -> Vec<WindowExponent> {
    bounds
        .iter()
        .filter_map(|b| {
            let (fit, sys) = if gas_cluster {
                (&b.gas_cluster, &b.gas_cluster_systematics)
            } else {
                (&b.cluster_collapse, &b.cluster_collapse_systematics)
            };
            let (fit, sys) = (fit.as_ref()?, sys.as_ref()?);
            Some(WindowExponent {
                window: b.window,
                value: fit.exponent.value,
                error: fit.exponent.stderr.hypot(sys.total()),
            })
        })
        .collect()
}

/// The long-time limit of one boundary's exponent ([`extrapolate`] of
/// [`window_exponents`]).
pub fn long_time(bounds: &[Boundaries], gas_cluster: bool) -> LongTime {
    extrapolate(&window_exponents(bounds, gas_cluster))
}

/// The JSON document of a (possibly partial) sweep of `grid` from its
/// finished `results` in job order ([`Grid::jobs`]), the boundaries fitted
/// with `bootstrap` resamples, `wall` seconds of wall-clock time: the
/// points, the boundaries of every window (exponents compared with the
/// paper's −2 and −1), their sensitivity to the thresholds, the elastic
/// and linear-stability controls, and every run. `granular phase --json`
/// writes it; its fields are described in the guide's reference/phase.md.
pub fn document(
    preset: Preset,
    grid: &Grid,
    bootstrap: usize,
    results: &[RunResult],
    wall: f64,
) -> Value {
    let points = summarise_points(results);
    let bounds = fit_boundaries(results, bootstrap, grid.seed);
    let (inel, elastic): (Vec<&PointSummary>, Vec<&PointSummary>) =
        points.iter().partition(|p| p.restitution < 1.0);
    let collisions: u64 = results.iter().map(|r| r.collisions).sum();
    // threshold sensitivity: the structure thresholds halved and doubled,
    // the concentration threshold at 0.4 and 0.6 (post-processing only)
    let sensitivity: Vec<Value> = threshold_variants()
        .into_iter()
        .map(|(t, name)| {
            let b = fit_boundaries(&reclassify(results, &t), bootstrap, grid.seed);
            json!({
                "variant": name,
                "thresholds": t,
                "boundaries_by_window": b.iter().map(boundaries_json).collect::<Vec<_>>(),
            })
        })
        .collect();
    let stalled: Vec<Value> = results
        .iter()
        .filter_map(|r| {
            r.stalled_at.map(|at| {
                json!({"restitution": r.spec.restitution, "particles": r.spec.particles,
                       "control": r.control, "seed": r.spec.seed, "stalled_at": at})
            })
        })
        .collect();
    let linear: Vec<Value> = grid
        .restitutions
        .iter()
        .map(|&r| {
            json!({"restitution": r, "control": critical_control(grid.dim, grid.packing_fraction, grid.radius, r).map(num)})
        })
        .collect();
    json!({
        "command": "phase",
        "version": env!("CARGO_PKG_VERSION"),
        "parameters": {
            "preset": preset.as_str(),
            "grid": grid,
            "thresholds": Thresholds::default(),
            "bootstrap": bootstrap,
            "control_definition": "X = ρ L a^(d−1): number density × box side × particle radius^(d−1)",
        },
        "points": inel.iter().map(|p| point_json(p)).collect::<Vec<_>>(),
        "boundaries": bounds.last().map(boundaries_json),
        "boundaries_by_window": bounds.iter().map(boundaries_json).collect::<Vec<_>>(),
        "long_time": {
            "gas_cluster": long_time(&bounds, true).to_json(),
            "cluster_collapse": long_time(&bounds, false).to_json(),
        },
        "threshold_sensitivity": sensitivity,
        "stalled": {
            "runs": stalled.len(),
            "treatment": "left out of the boundary fits from the window of the stall on (the gas had stopped colliding: more than 200 events per collision)",
            "where": stalled,
        },
        "controls": {
            "elastic": elastic.iter().map(|p| point_json(p)).collect::<Vec<_>>(),
            "linear_stability": linear,
        },
        "runs": results.iter().map(|r| json!({
            "restitution": r.spec.restitution, "particles": r.spec.particles, "seed": r.spec.seed,
            "control": r.control, "collisions": r.collisions,
            "collapse_at": r.collapse_at, "stalled_at": r.stalled_at,
            "windows": r.windows.iter().map(|w| json!({
                "window": w.window,
                "phase": w.phase.as_str(),
                "stalled": w.stalled,
                "shear_energy": num(w.order.transverse.value),
                "structure_factor": num(w.order.structure.value),
                "dispersion": num(w.order.dispersion.value),
                "dispersion_cells": w.order.dispersion_cells,
                "collision_concentration": num(w.order.concentration),
                "haff_deviation": num(w.order.haff_deviation),
                "haff_departure": w.order.haff_departure,
                "chains": w.order.chains.as_ref().map(|c| json!({
                    "largest": c.largest, "clusters": c.clusters,
                    "clustered_fraction": num(c.clustered_fraction),
                    "chain_fraction": num(c.chain_fraction), "mean_aspect": c.mean_aspect.map(num),
                })),
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "samples": {"runs": results.len(), "collisions": collisions},
        "partial": false,
        "timing": {"wall_seconds": wall, "collisions_per_second": collisions as f64 / wall},
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The presets' grids, and every option refused outside its range with
    /// its name.
    #[test]
    fn options_make_the_preset_grids_and_refuse_bad_values() {
        let s = SweepOptions::default().grid().unwrap();
        assert_eq!(
            (s.restitutions.len(), s.controls.len(), s.replicas),
            (6, 5, 1)
        );
        assert_eq!(s.windows, vec![50.0, 200.0, 800.0]);
        let a = s.adaptive.as_ref().unwrap();
        assert_eq!(
            (a.rounds, a.replicas, a.windows.clone()),
            (2, 3, vec![800.0])
        );
        assert!(s.placed.is_empty());
        let s3 = SweepOptions {
            dim: Some(3),
            ..Default::default()
        }
        .grid()
        .unwrap();
        assert!((s3.controls[4] - 3.0).abs() < 1e-12);
        let q = SweepOptions {
            preset: Preset::Quick,
            ..Default::default()
        }
        .grid()
        .unwrap();
        assert_eq!(
            (q.restitutions.len(), q.controls.len(), q.replicas),
            (4, 4, 2)
        );
        assert!(q.adaptive.is_none());
        assert_eq!(q.windows, vec![25.0, 100.0]);
        assert!(
            (q.restitutions[0] - 0.5).abs() < 1e-12 && (q.restitutions[3] - 0.98).abs() < 1e-12
        );
        let f = SweepOptions {
            preset: Preset::Full,
            ..Default::default()
        }
        .grid()
        .unwrap();
        assert_eq!(
            (f.restitutions.len(), f.controls.len(), f.replicas),
            (8, 8, 3)
        );
        assert_eq!(f.windows, vec![50.0, 200.0, 800.0]);
        let c = SweepOptions {
            preset: Preset::Quick,
            collisions: Some(160.0),
            ..Default::default()
        }
        .grid()
        .unwrap();
        assert_eq!(c.windows, vec![10.0, 40.0, 160.0]);
        let bad = |o: SweepOptions, name: &str| {
            let e = o.grid().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        };
        let d = SweepOptions::default;
        bad(
            SweepOptions {
                restitution_range: Some([0.9, 0.5]),
                ..d()
            },
            "restitution-range",
        );
        bad(
            SweepOptions {
                restitution_range: Some([0.5, 1.0]),
                ..d()
            },
            "restitution-range",
        );
        bad(
            SweepOptions {
                control_range: Some([0.0, 5.0]),
                ..d()
            },
            "control-range",
        );
        bad(
            SweepOptions {
                points: Some([0, 4]),
                ..d()
            },
            "points",
        );
        bad(
            SweepOptions {
                points: Some([4, 65]),
                ..d()
            },
            "points",
        );
        bad(
            SweepOptions {
                collisions: Some(f64::NAN),
                ..d()
            },
            "collisions",
        );
        bad(
            SweepOptions {
                collisions: Some(50.0),
                windows: Some(vec![10.0, 40.0]),
                ..d()
            },
            "collisions",
        );
        bad(
            SweepOptions {
                bootstrap: 5,
                ..d()
            },
            "bootstrap",
        );
        bad(
            SweepOptions {
                dim: Some(4),
                ..d()
            },
            "dim",
        );
        bad(
            SweepOptions {
                replicas: Some(0),
                ..d()
            },
            "replicas",
        );
        bad(
            SweepOptions {
                packing_fraction: Some(0.9),
                ..d()
            },
            "packing-fraction",
        );
        bad(SweepOptions { tc: -1.0, ..d() }, "tc");
        bad(
            SweepOptions {
                adaptive_rounds: Some(9),
                ..d()
            },
            "adaptive-rounds",
        );
        bad(
            SweepOptions {
                adaptive_windows: Some(vec![123.0]),
                ..d()
            },
            "adaptive window",
        );
    }
}
