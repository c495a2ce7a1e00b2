//! Drawing: the embedded font and the one atomic writer of every figure.

use super::{format_of, Format, PlotError};
use granular_studies::files::write_atomic;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// The TrueType font of all figure text (DejaVu Sans, Bitstream Vera licence:
/// `crates/plot/assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the embedded font as "sans-serif" (once per process).
fn register_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the embedded font is a valid TrueType font"));
    });
}

/// The error type of drawing code.
pub type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Something drawn on a canvas of a given size, on any backend.
pub trait Drawing {
    /// Canvas size in pixels (width, height).
    fn size(&self) -> (u32, u32);
    /// Draws onto `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> PlotResult<()>
    where
        DB::ErrorType: 'static;
}

/// Draws `d` in memory and writes it to `path` (PNG or SVG by extension)
/// with [`write_atomic`]: a complete file or none, mode 0644.
pub fn write_drawing(path: &Path, d: &impl Drawing) -> Result<(), PlotError> {
    register_font();
    let fmt = format_of(path).ok_or_else(|| PlotError::Format(path.display().to_string()))?;
    let (w, h) = d.size();
    let fail = |e: &dyn std::fmt::Display| PlotError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let bytes = match fmt {
        Format::Svg => {
            let mut buf = String::new();
            {
                let root = SVGBackend::with_string(&mut buf, (w, h)).into_drawing_area();
                d.draw(&root).map_err(|e| fail(&e))?;
                root.present().map_err(|e| fail(&e))?;
            }
            buf.into_bytes()
        }
        Format::Png => {
            let mut rgb = vec![0u8; 3 * w as usize * h as usize];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
                d.draw(&root).map_err(|e| fail(&e))?;
                root.present().map_err(|e| fail(&e))?;
            }
            let mut png = Vec::new();
            image::ImageEncoder::write_image(
                image::codecs::png::PngEncoder::new(&mut png),
                &rgb,
                w,
                h,
                image::ColorType::Rgb8,
            )
            .map_err(|e| fail(&e))?;
            png
        }
    };
    Ok(write_atomic(path, &bytes)?)
}
