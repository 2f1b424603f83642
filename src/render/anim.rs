//! Animated GIF output.

use super::image::Image;
use super::RenderError;
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// NeuQuant sampling factor passed to `gif::Frame::from_rgb_speed`
/// (1 = best, 30 = fastest); 10 is the crate's suggested compromise.
pub const GIF_SPEED: i32 = 10;

/// Frames quantized in parallel at a time (bounded memory).
const BATCH: usize = 8;

/// Writes `frames` as a looping animated GIF at `fps` frames per second
/// (each frame gets its own 256-colour palette). All frames must have the
/// size of the first. Returns the number of frames written.
pub fn write_gif<I>(frames: I, fps: f64, path: impl AsRef<Path>) -> Result<usize, RenderError>
where
    I: IntoIterator<Item = Image>,
{
    let path = path.as_ref();
    let invalid = |reason: String| RenderError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    let gif_err = |source: gif::EncodingError| RenderError::Gif {
        path: path.to_path_buf(),
        source,
    };
    let mut frames = frames.into_iter().peekable();
    let (w, h) = match frames.peek() {
        Some(f) => (f.width(), f.height()),
        None => return Err(invalid("no frames to write".into())),
    };
    let (Ok(w16), Ok(h16)) = (u16::try_from(w), u16::try_from(h)) else {
        return Err(invalid(format!(
            "{w}×{h} is too large for a GIF (at most 65535 per side)"
        )));
    };
    // Browsers treat delays under 2 cs as 10 cs.
    let delay = if fps.is_finite() && fps > 0.0 {
        (100.0 / fps).round().clamp(2.0, 65535.0) as u16
    } else {
        10
    };

    let file = File::create(path).map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut enc = gif::Encoder::new(BufWriter::new(file), w16, h16, &[]).map_err(gif_err)?;
    enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
    let mut count = 0;
    loop {
        let batch: Vec<Image> = frames.by_ref().take(BATCH).collect();
        if batch.is_empty() {
            break;
        }
        if let Some(bad) = batch.iter().find(|f| (f.width(), f.height()) != (w, h)) {
            return Err(invalid(format!(
                "frame of {}×{} in an animation of {w}×{h}",
                bad.width(),
                bad.height()
            )));
        }
        let quantized: Vec<gif::Frame<'static>> = batch
            .par_iter()
            .map(|img| {
                let mut f = gif::Frame::from_rgb_speed(w16, h16, img.as_rgb(), GIF_SPEED);
                f.delay = delay;
                f
            })
            .collect();
        for f in &quantized {
            enc.write_frame(f).map_err(gif_err)?;
        }
        count += quantized.len();
    }
    let mut inner = enc.into_inner().map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    inner.flush().map_err(|source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(count)
}
