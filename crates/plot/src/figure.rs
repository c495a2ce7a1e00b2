//! Figures as data: curves ([`Series`]) on linear or logarithmic axes with
//! an optional residual panel ([`Figure`]), and particle snapshots
//! ([`SnapshotData`]); serialisable, so that a report stores its figures
//! and draws them again later (`granular validate --from-json`).

use serde::{Deserialize, Serialize};

/// A curve of a figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
    /// Draw as a line (true) or as markers.
    pub line: bool,
    /// Optional error bars (σ of y), same length as points.
    pub y_err: Option<Vec<f64>>,
    /// A reference curve (theory, a guide line): drawn, but the axis ranges
    /// follow the data series only.
    #[serde(default)]
    pub reference: bool,
}

impl Series {
    /// A line.
    pub fn line(label: impl Into<String>, mut points: Vec<(f64, f64)>) -> Self {
        points.retain(|p| p.0.is_finite() && p.1.is_finite());
        Self {
            label: label.into(),
            points,
            line: true,
            y_err: None,
            reference: false,
        }
    }
    /// A reference line (theory): drawn over the range of the data only.
    pub fn reference(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            reference: true,
            ..Self::line(label, points)
        }
    }
    /// Markers.
    pub fn points(label: impl Into<String>, mut points: Vec<(f64, f64)>) -> Self {
        points.retain(|p| p.0.is_finite() && p.1.is_finite());
        Self {
            label: label.into(),
            points,
            line: false,
            y_err: None,
            reference: false,
        }
    }
    /// Markers with error bars, from (x, y, σ_y) (non-finite x or y dropped;
    /// a non-finite σ draws no bar).
    pub fn points_with_errors(label: impl Into<String>, mut points: Vec<(f64, f64, f64)>) -> Self {
        points.retain(|p| p.0.is_finite() && p.1.is_finite());
        Self {
            label: label.into(),
            y_err: Some(points.iter().map(|p| p.2).collect()),
            points: points.into_iter().map(|p| (p.0, p.1)).collect(),
            line: false,
            reference: false,
        }
    }
}

/// A figure as data (drawn by [`crate::write_figure`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    /// File name (no directory), e.g. "fig2-energy.png".
    pub file: String,
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The curves.
    pub series: Vec<Series>,
    /// Curves of a residual panel below the main one (same x axis, linear
    /// y, a zero line drawn); empty: no residual panel.
    #[serde(default)]
    pub residuals: Vec<Series>,
    /// y-axis label of the residual panel.
    #[serde(default)]
    pub residual_label: String,
}

/// Particle positions and per-particle weights for a snapshot image (d = 2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnapshotData {
    /// File name.
    pub file: String,
    /// Positions.
    pub positions: Vec<[f64; 2]>,
    /// Gray-level weights (collisions in the last window).
    pub weights: Vec<f64>,
    /// Container radius.
    pub container_radius: f64,
    /// Particle radius.
    pub radius: f64,
    /// Title (time, N, r, window); empty in reports of earlier versions.
    #[serde(default)]
    pub title: String,
    /// What the gray level means (its colour-bar label).
    #[serde(default)]
    pub scale_label: String,
}
