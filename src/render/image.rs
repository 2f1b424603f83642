//! An RGB8 image buffer with 2D drawing primitives (anti-aliased segments,
//! markers, rectangles, 8×8 bitmap text, anti-aliased outline text) and PNG
//! output.

use super::RenderError;
use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::OnceLock;

/// An sRGB colour, 8 bits per channel.
pub type Rgb = [u8; 3];

/// An axis-aligned pixel rectangle `[x0, x1) × [y0, y1)` used to clip drawing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// Left edge, px.
    pub x0: f64,
    /// Top edge, px.
    pub y0: f64,
    /// Right edge (exclusive), px.
    pub x1: f64,
    /// Bottom edge (exclusive), px.
    pub y1: f64,
}

impl Rect {
    /// True if the pixel whose top-left corner is `(x, y)` lies inside.
    fn contains_px(&self, x: i64, y: i64) -> bool {
        let (xf, yf) = (x as f64 + 0.5, y as f64 + 0.5);
        xf >= self.x0 && xf < self.x1 && yf >= self.y0 && yf < self.y1
    }
}

/// An RGB8 image, rows top to bottom, pixels left to right.
///
/// Pixel `(x, y)` covers the square `[x, x+1) × [y, y+1)` in the continuous
/// pixel coordinates that [`super::Camera::project`] returns.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl Image {
    /// An image of `width × height` filled with `fill`.
    pub fn new(width: u32, height: u32, fill: Rgb) -> Self {
        let n = width as usize * height as usize;
        let mut data = Vec::with_capacity(3 * n);
        for _ in 0..n {
            data.extend_from_slice(&fill);
        }
        Image {
            width,
            height,
            data,
        }
    }

    /// An image from raw RGB8 bytes (`3 · width · height` of them), or `None`
    /// if the length does not match.
    pub fn from_rgb(width: u32, height: u32, data: Vec<u8>) -> Option<Self> {
        (data.len() == 3 * width as usize * height as usize).then_some(Image {
            width,
            height,
            data,
        })
    }

    /// Width, px.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, px.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The RGB8 bytes, row-major.
    pub fn as_rgb(&self) -> &[u8] {
        &self.data
    }

    /// The colour of pixel `(x, y)`, or `None` outside the image.
    pub fn pixel(&self, x: i64, y: i64) -> Option<Rgb> {
        self.offset(x, y)
            .map(|i| [self.data[i], self.data[i + 1], self.data[i + 2]])
    }

    fn offset(&self, x: i64, y: i64) -> Option<usize> {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return None;
        }
        Some(3 * (y as usize * self.width as usize + x as usize))
    }

    /// Sets pixel `(x, y)`; ignored outside the image.
    pub fn set(&mut self, x: i64, y: i64, c: Rgb) {
        if let Some(i) = self.offset(x, y) {
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Blends `c` over pixel `(x, y)` with opacity `alpha` in `[0, 1]`.
    pub fn blend(&mut self, x: i64, y: i64, c: Rgb, alpha: f64) {
        let a = alpha.clamp(0.0, 1.0);
        if a <= 0.0 {
            return;
        }
        if let Some(i) = self.offset(x, y) {
            for (k, &ck) in c.iter().enumerate() {
                let old = self.data[i + k] as f64;
                self.data[i + k] = (old + (ck as f64 - old) * a).round() as u8;
            }
        }
    }

    /// Fills the rectangle with top-left `(x, y)` and size `w × h` with `c` at
    /// opacity `alpha`.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb, alpha: f64) {
        for yy in y.max(0)..(y + h).min(self.height as i64) {
            for xx in x.max(0)..(x + w).min(self.width as i64) {
                self.blend(xx, yy, c, alpha);
            }
        }
    }

    /// Outlines the rectangle with top-left `(x, y)` and size `w × h` (1 px).
    pub fn stroke_rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: Rgb) {
        self.fill_rect(x, y, w, 1, c, 1.0);
        self.fill_rect(x, y + h - 1, w, 1, c, 1.0);
        self.fill_rect(x, y, 1, h, c, 1.0);
        self.fill_rect(x + w - 1, y, 1, h, c, 1.0);
    }

    /// An anti-aliased segment of `width` px from `a` to `b` (continuous pixel
    /// coordinates), drawn only inside `clip` if given.
    pub fn draw_segment(
        &mut self,
        a: (f64, f64),
        b: (f64, f64),
        width: f64,
        c: Rgb,
        clip: Option<Rect>,
    ) {
        if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
            return;
        }
        let half = 0.5 * width.max(0.5);
        let pad = half + 1.0;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let len2 = dx * dx + dy * dy;
        let lim = 4.0 * (self.width.max(self.height) as f64 + pad);
        if a.0.abs().max(a.1.abs()).max(b.0.abs()).max(b.1.abs()) > lim {
            // Far outside: clip the segment to a generous box first.
            let Some((a2, b2)) = clip_segment(
                a,
                b,
                -pad,
                -pad,
                self.width as f64 + pad,
                self.height as f64 + pad,
            ) else {
                return;
            };
            return self.draw_segment(a2, b2, width, c, clip);
        }
        let x0 = (a.0.min(b.0) - pad).floor().max(0.0) as i64;
        let x1 = (a.0.max(b.0) + pad).ceil().min(self.width as f64) as i64;
        let y0 = (a.1.min(b.1) - pad).floor().max(0.0) as i64;
        let y1 = (a.1.max(b.1) + pad).ceil().min(self.height as f64) as i64;
        for y in y0..y1 {
            for x in x0..x1 {
                if let Some(r) = clip {
                    if !r.contains_px(x, y) {
                        continue;
                    }
                }
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let t = if len2 > 0.0 {
                    (((px - a.0) * dx + (py - a.1) * dy) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let (qx, qy) = (a.0 + t * dx - px, a.1 + t * dy - py);
                let d = (qx * qx + qy * qy).sqrt();
                let cover = (half + 0.5 - d).clamp(0.0, 1.0);
                if cover > 0.0 {
                    self.blend(x, y, c, cover);
                }
            }
        }
    }

    /// A polyline through `points`, solid or with a dash pattern
    /// `(on, off)` in px that runs on across vertices. Non-finite points break
    /// the line.
    pub fn draw_polyline(
        &mut self,
        points: &[(f64, f64)],
        width: f64,
        c: Rgb,
        dash: Option<(f64, f64)>,
        clip: Option<Rect>,
    ) {
        let mut phase = 0.0;
        for w in points.windows(2) {
            let (a, b) = (w[0], w[1]);
            if !(a.0.is_finite() && a.1.is_finite() && b.0.is_finite() && b.1.is_finite()) {
                phase = 0.0;
                continue;
            }
            match dash {
                None => self.draw_segment(a, b, width, c, clip),
                Some((on, off)) => {
                    let period = (on + off).max(1.0);
                    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
                    if len > 1e5 {
                        self.draw_segment(a, b, width, c, clip);
                        continue;
                    }
                    let mut s = 0.0;
                    while s < len {
                        let in_period = (phase + s) % period;
                        let (is_on, rest) = if in_period < on {
                            (true, on - in_period)
                        } else {
                            (false, period - in_period)
                        };
                        let e = (s + rest).min(len);
                        if is_on && len > 0.0 {
                            let p =
                                |t: f64| (a.0 + (b.0 - a.0) * t / len, a.1 + (b.1 - a.1) * t / len);
                            self.draw_segment(p(s), p(e), width, c, clip);
                        }
                        s = e + 1e-9;
                    }
                    phase = (phase + len) % period;
                }
            }
        }
    }

    /// A filled anti-aliased disc of radius `r` px centred at `p`.
    pub fn fill_circle(&mut self, p: (f64, f64), r: f64, c: Rgb) {
        self.draw_segment(p, p, 2.0 * r, c, None);
    }

    /// Text in the 8×8 bitmap font with its top-left corner at `(x, y)`,
    /// each font pixel drawn as a `scale × scale` block.
    pub fn draw_text(&mut self, x: i64, y: i64, text: &str, scale: u32, c: Rgb) {
        let s = scale.max(1) as i64;
        for (i, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            let gx = x + i as i64 * 8 * s;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        self.fill_rect(gx + col * s, y + row as i64 * s, s, s, c, 1.0);
                    }
                }
            }
        }
    }

    /// Anti-aliased text in DejaVu Sans of height `px` pixels (the font's
    /// ascent plus descent) with the top-left corner of its line box at
    /// `(x, y)`; each pixel is blended by the glyph's exact coverage.
    /// Returns the width drawn, px. (Falls back to the 8×8 font, at the
    /// nearest whole scale, should the embedded font not parse.)
    pub fn draw_label(&mut self, x: f64, y: f64, text: &str, px: f64, c: Rgb) -> f64 {
        let Some(font) = label_font() else {
            let scale = (px / 8.0).round().max(1.0) as u32;
            self.draw_text(x.round() as i64, y.round() as i64, text, scale, c);
            return text_width(text, scale) as f64;
        };
        let scaled = font.as_scaled(label_scale(font, px));
        let baseline = y + scaled.ascent() as f64;
        let mut caret = 0.0f32;
        let mut last = None;
        for ch in text.chars() {
            let id = scaled.glyph_id(ch);
            if let Some(prev) = last {
                caret += scaled.kern(prev, id);
            }
            let glyph = id.with_scale_and_position(
                scaled.scale(),
                ab_glyph::point(x as f32 + caret, baseline as f32),
            );
            caret += scaled.h_advance(id);
            last = Some(id);
            if let Some(outline) = font.outline_glyph(glyph) {
                let b = outline.px_bounds();
                let (bx, by) = (b.min.x as i64, b.min.y as i64);
                outline.draw(|gx, gy, cover| {
                    self.blend(bx + gx as i64, by + gy as i64, c, cover as f64);
                });
            }
        }
        caret as f64
    }

    /// Text rotated 90° counter-clockwise (reading bottom to top), with the
    /// bottom-left corner of the first glyph at `(x, y_bottom)`.
    pub fn draw_text_vertical(&mut self, x: i64, y_bottom: i64, text: &str, scale: u32, c: Rgb) {
        let s = scale.max(1) as i64;
        for (i, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        let u = i as i64 * 8 + col; // along the string
                        let v = row as i64; // down the glyph
                        self.fill_rect(x + v * s, y_bottom - (u + 1) * s, s, s, c, 1.0);
                    }
                }
            }
        }
    }

    /// Encodes the image as an 8-bit RGB PNG into `w`.
    pub fn encode_png<W: Write>(&self, w: W) -> Result<(), png::EncodingError> {
        let mut enc = png::Encoder::new(w, self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header()?;
        writer.write_image_data(&self.data)?;
        writer.finish()
    }

    /// Writes the image as a PNG file.
    pub fn write_png(&self, path: impl AsRef<Path>) -> Result<(), RenderError> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|source| RenderError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut w = BufWriter::new(file);
        self.encode_png(&mut w).map_err(|source| RenderError::Png {
            path: path.to_path_buf(),
            source,
        })?;
        w.flush().map_err(|source| RenderError::Io {
            path: path.to_path_buf(),
            source,
        })
    }
}

/// The embedded font of [`Image::draw_label`] (DejaVu Sans), parsed once.
fn label_font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(dejavu::sans::regular()).ok())
        .as_ref()
}

/// The scale at which the font's ascent plus descent is `px` pixels.
fn label_scale(font: &FontRef<'static>, px: f64) -> PxScale {
    let unit = font.as_scaled(PxScale::from(1.0));
    let height = (unit.ascent() - unit.descent()).max(1e-3);
    PxScale::from((px as f32 / height).max(1.0))
}

/// Width in px of `text` drawn by [`Image::draw_label`] at height `px`.
pub fn label_width(text: &str, px: f64) -> f64 {
    let Some(font) = label_font() else {
        return text_width(text, (px / 8.0).round().max(1.0) as u32) as f64;
    };
    let scaled = font.as_scaled(label_scale(font, px));
    let mut w = 0.0f32;
    let mut last = None;
    for ch in text.chars() {
        let id = scaled.glyph_id(ch);
        if let Some(prev) = last {
            w += scaled.kern(prev, id);
        }
        w += scaled.h_advance(id);
        last = Some(id);
    }
    w as f64
}

/// Width in px of `text` in the 8×8 font at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * 8 * scale.max(1)
}

/// The 8×8 bitmap of `c` (rows top to bottom, bit 0 = leftmost pixel):
/// ASCII, Latin-1 and Greek (so `τ`, `μ`, `°`, `²` work); `?` otherwise.
pub fn glyph(c: char) -> [u8; 8] {
    use font8x8::legacy::{BASIC_LEGACY, GREEK_LEGACY, LATIN_LEGACY};
    let u = c as u32;
    match u {
        0..=127 => BASIC_LEGACY[u as usize],
        0xA0..=0xFF => LATIN_LEGACY[(u - 0xA0) as usize],
        0x390..=0x3C9 => GREEK_LEGACY[(u - 0x390) as usize],
        _ => BASIC_LEGACY[b'?' as usize],
    }
}

/// Liang–Barsky clipping of segment `a b` to a rectangle.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    x0: f64,
    y0: f64,
    x1: f64,
    y1: f64,
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0),
        (dx, x1 - a.0),
        (-dy, a.1 - y0),
        (dy, y1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return None;
            }
        }
    }
    Some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_sets_pixels_in_its_box() {
        let mut img = Image::new(100, 20, [255; 3]);
        img.draw_text(2, 2, "Hi τ", 2, [0; 3]);
        let dark = img.as_rgb().chunks(3).filter(|p| p[0] == 0).count();
        assert!(dark > 20);
        // Nothing right of the text box.
        for y in 0..20 {
            for x in (2 + text_width("Hi τ", 2) as i64)..100 {
                assert_eq!(img.pixel(x, y), Some([255; 3]));
            }
        }
    }

    #[test]
    fn segment_covers_its_midpoint_and_respects_clip() {
        let mut img = Image::new(50, 50, [255; 3]);
        img.draw_segment((5.0, 25.0), (45.0, 25.0), 3.0, [0, 0, 255], None);
        assert_eq!(img.pixel(25, 24), Some([0, 0, 255]));
        assert_eq!(img.pixel(25, 10), Some([255; 3]));
        let mut img = Image::new(50, 50, [255; 3]);
        let clip = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 20.0,
            y1: 50.0,
        };
        img.draw_segment((5.0, 25.0), (45.0, 25.0), 3.0, [0, 0, 255], Some(clip));
        assert_eq!(img.pixel(30, 24), Some([255; 3]));
        assert_eq!(img.pixel(10, 24), Some([0, 0, 255]));
    }

    #[test]
    fn labels_are_anti_aliased_and_stay_in_their_box() {
        let mut img = Image::new(200, 40, [255; 3]);
        let w = img.draw_label(4.0, 4.0, "Ω₃ 12.5 1/cm τ μ²", 18.0, [0; 3]);
        assert!((w - label_width("Ω₃ 12.5 1/cm τ μ²", 18.0)).abs() < 1e-9);
        let mut dark = 0;
        let mut grey = 0;
        for y in 0..40 {
            for x in 0..200 {
                let p = img.pixel(x, y).expect("inside")[0];
                if p < 60 {
                    dark += 1;
                } else if p < 220 {
                    grey += 1;
                }
                // Nothing outside the line box (a pixel of slack for kerning).
                if (x as f64) > 4.0 + w + 1.0 || y > 4 + 18 + 1 {
                    assert_eq!(p, 255, "({x}, {y})");
                }
            }
        }
        assert!(dark > 60, "{dark} dark pixels");
        // Edges blend: partly covered pixels take in-between greys.
        assert!(grey > 40, "{grey} grey pixels");
    }

    #[test]
    fn far_away_segment_is_clipped_not_hung() {
        let mut img = Image::new(20, 20, [255; 3]);
        img.draw_segment((-1e12, 10.0), (1e12, 10.0), 2.0, [0; 3], None);
        assert_eq!(img.pixel(10, 9), Some([0; 3]));
    }
}
