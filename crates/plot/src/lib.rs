//! # granular-plot
//!
//! The figures of the workspace, drawn to files: the figure types
//! ([`Figure`], [`Series`], [`SnapshotData`]: figures as data, which the
//! validation report stores), the charts that draw them ([`write_figure`]),
//! particle snapshots ([`snapshot`]), the scaled distribution of `granular
//! tail` ([`tail`]), the phase diagram ([`phase`]) and the figures that the
//! studies' results make ([`cooling`], [`md`], [`survey`]).
//!
//! Every figure is drawn in memory and written with one atomic writer
//! ([`write_drawing`]: PNG or SVG by the file name's extension, a complete
//! file or none, mode 0644 like every other output). Text is set in DejaVu
//! Sans, embedded in the library (`assets/`, with its licence), so figures
//! look the same, byte for byte, on every machine whatever fonts it has.
//!
//! Without the default feature `draw` the crate holds the figures as data
//! only (the types and the figures of [`cooling`], [`md`], [`survey`]), and
//! depends on no plotting library.

#![warn(missing_docs)]

#[cfg(feature = "draw")]
mod chart;
pub mod cooling;
pub mod figure;
pub mod md;
#[cfg(feature = "draw")]
pub mod phase;
#[cfg(feature = "draw")]
pub mod snapshot;
pub mod survey;
#[cfg(feature = "draw")]
pub mod tail;

#[cfg(feature = "draw")]
pub use chart::write_figure;
pub use figure::{Figure, Series, SnapshotData};
#[cfg(feature = "draw")]
mod draw;
#[cfg(feature = "draw")]
pub use draw::{write_drawing, Drawing, PlotResult};

/// Why a figure was not written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The file name does not end in .png or .svg.
    #[error("{0}: the file name must end in .png or .svg")]
    Format(String),
    /// Drawing failed (no data, a backend error).
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The figure's file.
        path: String,
        /// Why.
        message: String,
    },
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] granular_studies::files::WriteError),
}

/// An image format, from a file name's extension.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub enum Format {
    /// Portable network graphics.
    Png,
    /// Scalable vector graphics.
    Svg,
}

/// The format of `path` from its extension (case-insensitive), if supported.
pub fn format_of(path: &std::path::Path) -> Option<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("png") => Some(Format::Png),
        Some("svg") => Some(Format::Svg),
        _ => None,
    }
}
