//! Snapshot images (PNG, SVG) of the particles, gray-coded by a per-particle
//! weight — the paper's figure codes the collisions of every particle in the
//! last window, black meaning many (Esipov & Pöschel 1997, Fig. 1).
//!
//! d = 3 systems are drawn as the projection on the (x, y) plane, far
//! particles (small z) first.

use crate::container::Container;
use granular_kinetics::vector::Vector;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use thiserror::Error;

/// A failed image write.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SnapshotError {
    /// The file extension is neither `.png` nor `.svg`.
    #[error("snapshot file {0}: extension must be .png or .svg")]
    Format(String),
    /// Positions and weights differ in length.
    #[error("{positions} positions but {weights} weights")]
    Length {
        /// Number of positions.
        positions: usize,
        /// Number of weights.
        weights: usize,
    },
    /// The drawing backend failed (e.g. the file cannot be written).
    #[error("cannot draw {path}: {message}")]
    Backend {
        /// The file.
        path: String,
        /// The backend's message.
        message: String,
    },
}

/// Image format, from the file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    /// Portable network graphics.
    Png,
    /// Scalable vector graphics.
    Svg,
}

impl ImageFormat {
    /// The format of `path` from its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, SnapshotError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .as_deref()
        {
            Some("png") => Ok(Self::Png),
            Some("svg") => Ok(Self::Svg),
            _ => Err(SnapshotError::Format(path.display().to_string())),
        }
    }
}

/// Draws the particles (radius `radius`) at `positions` into `path` (format
/// from the extension), gray level linear in `weights` (0 → light gray,
/// maximum → black), with the container outline.
pub fn render_snapshot<const D: usize>(
    path: &Path,
    positions: &[Vector<D>],
    weights: &[f64],
    container: &Container<D>,
    radius: f64,
) -> Result<(), SnapshotError> {
    if positions.len() != weights.len() {
        return Err(SnapshotError::Length {
            positions: positions.len(),
            weights: weights.len(),
        });
    }
    let format = ImageFormat::from_path(path)?;
    let (lo, extent) = match *container {
        Container::PeriodicBox { side } => (0.0, side),
        Container::Sphere { radius: r } => (-r, 2.0 * r),
    };
    let px = ((8.0 * extent / (2.0 * radius)).round() as u32).clamp(800, 3000);
    let err = |e: String| SnapshotError::Backend {
        path: path.display().to_string(),
        message: e,
    };
    match format {
        ImageFormat::Png => {
            let root = BitMapBackend::new(path, (px, px)).into_drawing_area();
            draw(&root, positions, weights, container, radius, lo, extent, px)
                .map_err(|e| err(e.to_string()))?;
            root.present().map_err(|e| err(e.to_string()))
        }
        ImageFormat::Svg => {
            let root = SVGBackend::new(path, (px, px)).into_drawing_area();
            draw(&root, positions, weights, container, radius, lo, extent, px)
                .map_err(|e| err(e.to_string()))?;
            root.present().map_err(|e| err(e.to_string()))
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn draw<DB: DrawingBackend, const D: usize>(
    root: &DrawingArea<DB, Shift>,
    positions: &[Vector<D>],
    weights: &[f64],
    container: &Container<D>,
    radius: f64,
    lo: f64,
    extent: f64,
    px: u32,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let scale = px as f64 / extent;
    let to_px = |x: f64, y: f64| -> (i32, i32) {
        (
            ((x - lo) * scale).round() as i32,
            (px as f64 - (y - lo) * scale).round() as i32,
        )
    };
    match *container {
        Container::Sphere { radius: r } => {
            root.draw(&Circle::new(
                to_px(0.0, 0.0),
                (r * scale).round() as i32,
                ShapeStyle::from(&BLACK).stroke_width(1),
            ))?;
        }
        Container::PeriodicBox { .. } => {
            root.draw(&Rectangle::new(
                [(0, 0), (px as i32 - 1, px as i32 - 1)],
                ShapeStyle::from(&BLACK).stroke_width(1),
            ))?;
        }
    }
    let wmax = weights.iter().cloned().fold(0.0f64, f64::max);
    let mut order: Vec<usize> = (0..positions.len()).collect();
    if D == 3 {
        order.sort_by(|&a, &b| positions[a][2].total_cmp(&positions[b][2]));
    }
    let rp = ((radius * scale).round() as i32).max(1);
    for i in order {
        let g = if wmax > 0.0 { weights[i] / wmax } else { 0.0 };
        let level = (220.0 * (1.0 - g.clamp(0.0, 1.0))).round() as u8;
        let c = RGBColor(level, level, level);
        let x = positions[i];
        root.draw(&Circle::new(to_px(x[0], x[1]), rp, c.filled()))?;
    }
    Ok(())
}
