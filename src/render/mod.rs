//! Software rendering of frames, animations and plots: pictures without a
//! screen or GPU.
//!
//! - [`render_frame`]: one rod state ([`GeometryFrame`]) as a shaded tube of
//!   radius `c` with a twist line at `X + r D1`, optionally the D1 ribbon on
//!   its surface, triads, contact-site marks ([`render_marked`]), the tube
//!   coloured by a field with its colour scale ([`ColorBy`]), the periodic
//!   box outline and a caption. Triangles are rasterized with a per-pixel
//!   z-buffer (Lambert + ambient shading, supersampled), so strands hide
//!   each other correctly; text is DejaVu Sans, anti-aliased by coverage.
//!   The projection is **orthographic** ([`Camera`]), framed on the
//!   bounding sphere of the rod points, or of a stretch of them
//!   ([`Camera::closeup`]).
//! - [`write_gif`]: an animation of rendered frames.
//! - [`plot_lines`], [`plot_energy`]: 2D line/marker plots with linear or
//!   log axes, ticks, a legend and a title.
//!
//! The renderer only reads [`GeometryFrame`] and
//! [`crate::record::schema::ScalarRow`]; it does not care how they were
//! recorded.
//!
//! [`GeometryFrame`]: crate::record::schema::GeometryFrame

mod anim;
mod camera;
mod draw;
mod field;
mod image;
mod plot;

pub use anim::{write_gif, GIF_SPEED};
pub use camera::{Camera, View, ViewPreset};
pub use draw::{
    caption_height, caption_lines, num, render_frame, render_frame_with, render_marked,
    render_rods, RenderStyle, BOX_COLOR, CONTACT_MARK_COLOR, D1_COLOR, D2_COLOR, D3_COLOR,
    RIBBON_WIDTH, TRIAD_LENGTH,
};
pub use field::{colormap, point_values, segment_values, value_range, ColorBy};
pub use image::{glyph, label_width, text_width, Image, Rect, Rgb};
pub use plot::{
    energy_series, field_series, group_style, plot_energy, plot_fields, plot_lines, plot_run_lines,
    plot_runs, plot_topology, topology_series, Axes, LegendPos, LineStyle, Marker, Plot, Series,
    PALETTE, TOPOLOGY_COLORS,
};

use std::path::PathBuf;
use thiserror::Error;

/// A picture or animation that could not be written.
#[derive(Debug, Error)]
pub enum RenderError {
    /// Creating or writing the file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// File.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("cannot encode PNG {path}: {source}")]
    Png {
        /// File.
        path: PathBuf,
        /// Encoder error.
        source: png::EncodingError,
    },
    /// GIF encoding failed.
    #[error("cannot encode GIF {path}: {source}")]
    Gif {
        /// File.
        path: PathBuf,
        /// Encoder error.
        source: gif::EncodingError,
    },
    /// Nothing to write, or frames that do not fit together.
    #[error("{path}: {reason}")]
    Invalid {
        /// File.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
}
