//! Particle snapshots: the particles gray-coded by a per-particle weight
//! (collisions in the last window), with the container outline, a title and
//! the gray scale as a colour bar with its meaning (`md --snapshot`, the
//! thermal-wall figure of the validation report).

use crate::chart::{linear_ticks, tick};
use crate::{write_drawing, Drawing, PlotError, PlotResult};
use granular_md::Container;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// A snapshot of the particles, gray level linear in a per-particle weight
/// (0 light gray, the maximum black), with the container outline, a title
/// and the gray scale as a colour bar with its meaning.
pub struct Snapshot<'a, const D: usize> {
    /// Particle positions (d = 3: projected on the (x, y) plane, far
    /// particles — small z — drawn first).
    pub positions: &'a [[f64; D]],
    /// The weights (e.g. collisions in the last window).
    pub weights: &'a [f64],
    /// The container.
    pub container: Container<D>,
    /// Particle radius.
    pub radius: f64,
    /// Title (time, N, r, window).
    pub title: &'a str,
    /// What the gray level counts (the colour bar's label).
    pub scale_label: &'a str,
}

impl<const D: usize> Snapshot<'_, D> {
    /// Edge of the square particle panel in pixels (about 8 pixels per
    /// particle diameter, 800 to 3000).
    fn panel_px(&self) -> u32 {
        let extent = match self.container {
            Container::PeriodicBox { side } => side,
            Container::Sphere { radius } => 2.0 * radius,
        };
        ((8.0 * extent / (2.0 * self.radius)).round() as u32).clamp(800, 3000)
    }
    /// Text size for a panel of `px` pixels.
    fn font(&self, px: u32) -> u32 {
        (px / 40).clamp(18, 60)
    }
}

/// The gray level (0 = black … 220 = light gray) of weight `w` of `wmax`.
fn gray(w: f64, wmax: f64) -> RGBColor {
    let g = if wmax > 0.0 { w / wmax } else { 0.0 };
    let level = (220.0 * (1.0 - g.clamp(0.0, 1.0))).round() as u8;
    RGBColor(level, level, level)
}

impl<const D: usize> Drawing for Snapshot<'_, D> {
    fn size(&self) -> (u32, u32) {
        let px = self.panel_px();
        let f = self.font(px);
        (px + 8 * f, px + 3 * f)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult<()>
    where
        DB::ErrorType: 'static,
    {
        if self.positions.len() != self.weights.len() {
            return Err(format!(
                "{} positions but {} weights",
                self.positions.len(),
                self.weights.len()
            )
            .into());
        }
        let px = self.panel_px();
        let fs = self.font(px);
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(3 * fs);
        top.draw(&Text::new(
            self.title.to_string(),
            (fs as i32, fs as i32),
            ("sans-serif", fs).into_font().color(&BLACK),
        ))?;
        let (panel, bar) = body.split_horizontally(px);
        let (lo, extent) = match self.container {
            Container::PeriodicBox { side } => (0.0, side),
            Container::Sphere { radius: r } => (-r, 2.0 * r),
        };
        // (a few pixels inside the panel, so that the outline is not cut)
        let inset = 4.0;
        let scale = (px as f64 - 2.0 * inset) / extent;
        let to_px = |x: f64, y: f64| -> (i32, i32) {
            (
                (inset + (x - lo) * scale).round() as i32,
                (px as f64 - inset - (y - lo) * scale).round() as i32,
            )
        };
        match self.container {
            Container::Sphere { radius: r } => {
                panel.draw(&Circle::new(
                    to_px(0.0, 0.0),
                    (r * scale).round() as i32,
                    ShapeStyle::from(&BLACK).stroke_width(1),
                ))?;
            }
            Container::PeriodicBox { .. } => {
                panel.draw(&Rectangle::new(
                    [to_px(0.0, extent), to_px(extent, 0.0)],
                    ShapeStyle::from(&BLACK).stroke_width(1),
                ))?;
            }
        }
        let wmax = self.weights.iter().cloned().fold(0.0f64, f64::max);
        let mut order: Vec<usize> = (0..self.positions.len()).collect();
        if D == 3 {
            order.sort_by(|&a, &b| self.positions[a][2].total_cmp(&self.positions[b][2]));
        }
        let rp = ((self.radius * scale).round() as i32).max(1);
        for i in order {
            let x = self.positions[i];
            panel.draw(&Circle::new(
                to_px(x[0], x[1]),
                rp,
                gray(self.weights[i], wmax).filled(),
            ))?;
        }
        // the colour bar: gray scale from 0 (bottom) to the maximum (top)
        let (bx, bw) = (fs as i32, fs as i32);
        let (b0, b1) = (fs as i32 * 2, px as i32 - fs as i32 * 2);
        let steps = 200;
        for k in 0..steps {
            let y_hi = b1 - (b1 - b0) * (k + 1) / steps;
            let y_lo = b1 - (b1 - b0) * k / steps;
            let w = wmax * (k as f64 + 0.5) / steps as f64;
            bar.draw(&Rectangle::new(
                [(bx, y_hi), (bx + bw, y_lo)],
                gray(w, wmax).filled(),
            ))?;
        }
        bar.draw(&Rectangle::new(
            [(bx, b0), (bx + bw, b1)],
            ShapeStyle::from(&BLACK).stroke_width(1),
        ))?;
        let label_font = ("sans-serif", fs * 3 / 4).into_font().color(&BLACK);
        let ticks = if wmax > 0.0 {
            linear_ticks(0.0, wmax)
        } else {
            vec![0.0]
        };
        for t in ticks {
            let y = if wmax > 0.0 {
                b1 - ((b1 - b0) as f64 * t / wmax).round() as i32
            } else {
                b1
            };
            bar.draw(&PathElement::new(
                vec![(bx + bw, y), (bx + bw + fs as i32 / 3, y)],
                BLACK,
            ))?;
            bar.draw(&Text::new(
                tick(&t),
                (bx + bw + fs as i32 / 2, y - fs as i32 * 3 / 8),
                label_font.clone(),
            ))?;
        }
        // the bar's meaning, written upwards along it
        bar.draw(&Text::new(
            self.scale_label.to_string(),
            (bx + bw + fs as i32 * 4, b1),
            ("sans-serif", fs * 3 / 4)
                .into_font()
                .transform(FontTransform::Rotate270)
                .color(&BLACK),
        ))?;
        Ok(())
    }
}

/// Writes a snapshot figure to `path` (PNG or SVG by extension), atomically.
pub fn write_snapshot<const D: usize>(path: &Path, s: &Snapshot<'_, D>) -> Result<(), PlotError> {
    write_drawing(path, s)
}
