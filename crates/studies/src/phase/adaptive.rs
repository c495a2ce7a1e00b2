//! Adaptive placement of sweep points near the phase boundaries.
//!
//! A coarse grid locates the boundaries only to within its spacing; the
//! exponent of a boundary 1 − r = C X^p is then uncertain by about that
//! spacing over the ln X range. Points placed *along* the fitted boundary,
//! spread over the whole ln X range where it lies inside the sweep's range
//! of 1 − r, and straddling it by a fraction of the coarse spacing, pin its
//! position at both ends of the range and so its slope. Each round refits
//! the boundaries from every run so far and places points along the new
//! lines at half the previous offsets (a bisection in ln(1 − r)).
//!
//! The placement is a pure function of the fitted lines ([`place`]), and
//! the lines of a round are a deterministic function of the finished runs
//! ([`round_lines`]: the Firth fit, no bootstrap): a sweep gives the same
//! points, and the same bits, whatever the number of threads or ranks.

use super::{Phase, RunResult};
use granular_similarity::logistic::{firth_logistic, Observation};
use serde::{Deserialize, Serialize};

/// The settings of the adaptive rounds of a sweep (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adaptive {
    /// Rounds of placement after the coarse grid (each refits and places).
    pub rounds: usize,
    /// X values per boundary and round (log-spaced over the stretch of the
    /// X range where the boundary lies inside the range of 1 − r).
    pub controls: usize,
    /// Offsets from the fitted line in ln(1 − r), in units of the coarse
    /// grid's spacing of ln(1 − r), halved in every later round.
    pub offsets: Vec<f64>,
    /// Replicas per placed point.
    pub replicas: usize,
    /// The windows whose boundaries are targeted (each must be a window of
    /// the grid; a point is placed for every one of them).
    pub windows: Vec<f64>,
}

/// A fitted boundary line ln(1 − r) = ln C + p ln X, the target of a
/// placement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Line {
    /// ln C.
    pub log_prefactor: f64,
    /// p.
    pub exponent: f64,
}

impl Line {
    /// ln(1 − r) of the line at X.
    pub fn log_one_minus_r(&self, control: f64) -> f64 {
        self.log_prefactor + self.exponent * control.ln()
    }

    /// The line of a logistic fit β (β0 + β1 ln X + β2 ln(1 − r) = 0); None
    /// if it does not depend on 1 − r.
    pub fn of_beta(beta: &[f64; 3]) -> Option<Self> {
        (beta[2].abs() > 1e-12)
            .then(|| Line {
                log_prefactor: -beta[0] / beta[2],
                exponent: -beta[1] / beta[2],
            })
            .filter(|l| l.log_prefactor.is_finite() && l.exponent.is_finite())
    }
}

/// A placed point: restitution r and control parameter X.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// r.
    pub restitution: f64,
    /// X (the target; the run's N is the nearest integer).
    pub control: f64,
}

/// The points along `lines`: for each line, `controls` values of X
/// log-spaced over the part of `control_range` where the line lies within
/// `one_minus_r_range` (the whole X range if the line crosses that band
/// nowhere is skipped: nothing to place), and at each X the offsets
/// `offsets × spacing` in ln(1 − r) from the line, clamped to the band.
/// Points closer than 10⁻⁹ (relative) to an earlier one are dropped.
pub fn place(
    lines: &[Line],
    control_range: [f64; 2],
    one_minus_r_range: [f64; 2],
    controls: usize,
    offsets: &[f64],
    spacing: f64,
) -> Vec<Point> {
    let (u0, u1) = (control_range[0].ln(), control_range[1].ln());
    let (v0, v1) = (one_minus_r_range[0].ln(), one_minus_r_range[1].ln());
    let mut out: Vec<Point> = Vec::new();
    for l in lines {
        // the stretch of u in [u0, u1] where v0 ≤ ln C + p u ≤ v1
        let (mut a, mut b) = (u0, u1);
        if l.exponent.abs() > 1e-12 {
            let ua = (v0 - l.log_prefactor) / l.exponent;
            let ub = (v1 - l.log_prefactor) / l.exponent;
            a = a.max(ua.min(ub));
            b = b.min(ua.max(ub));
        } else if !(v0..=v1).contains(&l.log_prefactor) {
            continue;
        }
        if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
            continue;
        }
        for i in 0..controls.max(1) {
            let f = if controls > 1 {
                i as f64 / (controls - 1) as f64
            } else {
                0.5
            };
            let u = a + f * (b - a);
            let x = u.exp();
            for &o in offsets {
                let v = (l.log_prefactor + l.exponent * u + o * spacing).clamp(v0, v1);
                let p = Point {
                    restitution: 1.0 - v.exp(),
                    control: x,
                };
                let near = |q: &Point| {
                    (q.restitution - p.restitution).abs() <= 1e-9 * p.restitution.abs()
                        && (q.control / p.control - 1.0).abs() <= 1e-9
                };
                if !out.iter().any(near) {
                    out.push(p);
                }
            }
        }
    }
    out
}

/// The boundaries of the window `window` fitted (Firth, no bootstrap) to
/// the inelastic runs: gas–cluster (labels: not gas) and cluster–collapse
/// (labels: collapse); None where a fit is not possible (one label only).
pub fn round_lines(results: &[RunResult], window: f64) -> [Option<Line>; 2] {
    let fit = |label: &dyn Fn(Phase) -> bool| -> Option<Line> {
        let obs: Vec<Observation> = results
            .iter()
            .filter(|r| r.spec.restitution < 1.0)
            .filter_map(|r| {
                let w = r.windows.iter().find(|w| w.window == window)?;
                (!w.stalled).then(|| Observation {
                    u: r.control.ln(),
                    v: (1.0 - r.spec.restitution).ln(),
                    y: label(w.phase),
                })
            })
            .collect();
        firth_logistic(&obs).ok().as_ref().and_then(Line::of_beta)
    };
    [fit(&|p| p != Phase::Gas), fit(&|p| p == Phase::Collapse)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use granular_similarity::logistic::power_law_boundary;

    /// A synthetic classifier with the known boundary ln(1 − r) = ln 2 −
    /// 2 ln X: label = above the line, sharp. Points placed along a coarse
    /// estimate of it (exponent −1.5, prefactor off by e^0.5) straddle the
    /// true line at every X, and two rounds of refitting and placing pin
    /// the exponent to −2 within 0.15 — which the coarse 5 × 5 grid alone
    /// does not (its fit is off by more, the points do not straddle the
    /// line at every X). Rejects a placement that ignores the fitted line
    /// (points that do not straddle the boundary), one outside the sweep's
    /// range, and one that places points for a line outside it.
    #[test]
    fn placement_follows_a_known_boundary() {
        let truth = Line {
            log_prefactor: 2f64.ln(),
            exponent: -2.0,
        };
        let label = |p: &Point| (1.0 - p.restitution).ln() > truth.log_one_minus_r(p.control);
        let (xr, qr): ([f64; 2], [f64; 2]) = ([1.5, 24.0], [0.002, 0.8]);
        let obs_of = |pts: &[Point]| -> Vec<Observation> {
            pts.iter()
                .map(|p| Observation {
                    u: p.control.ln(),
                    v: (1.0 - p.restitution).ln(),
                    y: label(p),
                })
                .collect()
        };
        // the coarse grid
        let mut pts = Vec::new();
        for i in 0..5 {
            for j in 0..5 {
                let x = xr[0] * (xr[1] / xr[0]).powf(i as f64 / 4.0);
                let q = qr[0] * (qr[1] / qr[0]).powf(j as f64 / 4.0);
                pts.push(Point {
                    restitution: 1.0 - q,
                    control: x,
                });
            }
        }
        let spacing = (qr[1] / qr[0]).ln() / 4.0;
        let coarse = power_law_boundary(&obs_of(&pts), 100, 1).unwrap();
        assert!(
            (coarse.exponent.value + 2.0).abs() > 0.15,
            "coarse fit already good: {coarse:?}"
        );
        // a rough line: the placed points straddle the truth at every X
        let rough = Line {
            log_prefactor: 2f64.ln() + 0.5,
            exponent: -1.5,
        };
        let placed = place(&[rough], xr, qr, 5, &[-1.5, -0.5, 0.5, 1.5], spacing);
        assert!(placed.len() >= 15, "{}", placed.len());
        let mut xs: Vec<f64> = placed.iter().map(|p| p.control).collect();
        xs.dedup();
        for x in &xs {
            let here: Vec<bool> = placed
                .iter()
                .filter(|p| p.control == *x)
                .map(label)
                .collect();
            assert!(
                here.contains(&true) && here.contains(&false),
                "X = {x}: {here:?}"
            );
        }
        // inside the sweep's range
        assert!(placed.iter().all(|p| {
            let q = 1.0 - p.restitution;
            q >= qr[0] * (1.0 - 1e-12)
                && q <= qr[1] * (1.0 + 1e-12)
                && p.control >= xr[0] * (1.0 - 1e-12)
                && p.control <= xr[1] * (1.0 + 1e-12)
        }));
        // rounds: refit, place at half the offsets
        let mut all = pts.clone();
        let mut line = Line::of_beta(&coarse.beta).unwrap();
        for round in 0..2 {
            let s = spacing / 2f64.powi(round);
            all.extend(place(&[line], xr, qr, 5, &[-0.5, 0.0, 0.5], s));
            let b = power_law_boundary(&obs_of(&all), 100, 2).unwrap();
            line = Line::of_beta(&b.beta).unwrap();
        }
        assert!(
            (line.exponent + 2.0).abs() < 0.15,
            "after two rounds: {line:?}"
        );
        assert!((line.log_prefactor - 2f64.ln()).abs() < 0.4, "{line:?}");
        // a line that crosses the band nowhere places nothing
        let outside = Line {
            log_prefactor: 5.0,
            exponent: 0.0,
        };
        assert!(place(&[outside], xr, qr, 5, &[0.0], spacing).is_empty());
    }
}
