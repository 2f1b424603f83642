//! 2D line and marker plots (energy curves, study plots) with axes, ticks,
//! tick labels, a legend and optional log scales, drawn with the 8×8 font.

use super::image::{text_width, Image, Rect, Rgb};
use crate::record::schema::{Quantity, ScalarRow};

/// A legend's entries (series index and series), its box `(x0, y0, w, h)`
/// in px, and the data samples it hides.
type LegendBox<'a> = (Vec<(usize, &'a Series)>, (i64, i64, i64, i64), usize);

/// Default series colours, used in order when a series has none.
pub const PALETTE: [Rgb; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];

/// How a series' points are joined.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LineStyle {
    /// A continuous line.
    #[default]
    Solid,
    /// Long dashes.
    Dashed,
    /// Short dots.
    Dotted,
    /// No line (markers only).
    None,
}

/// A marker drawn at every point of a series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Marker {
    /// Filled disc.
    Circle,
    /// Filled square.
    Square,
    /// Filled upward triangle.
    Triangle,
    /// Diagonal cross.
    Cross,
    /// Upright plus.
    Plus,
}

/// One data series.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (same length as `x`; extra values are ignored).
    pub y: Vec<f64>,
    /// Colour; `None` takes the next [`PALETTE`] entry.
    pub color: Option<Rgb>,
    /// Line style.
    pub line: LineStyle,
    /// Marker, if any.
    pub marker: Option<Marker>,
    /// Line width, px.
    pub line_width: f64,
    /// Marker size (diameter), px.
    pub marker_size: f64,
}

impl Series {
    /// How its line is stroked: `None` for no line, `Some(None)` solid,
    /// `Some(Some((on, off)))` dashed with `on` px drawn and `off` px left.
    fn dash(&self) -> Option<Option<(f64, f64)>> {
        let w = self.line_width;
        match self.line {
            LineStyle::Solid => Some(None),
            LineStyle::Dashed => Some(Some((4.0 * w + 4.0, 3.0 * w + 2.0))),
            LineStyle::Dotted => Some(Some((w, 2.0 * w + 2.0))),
            LineStyle::None => None,
        }
    }

    /// A solid line through `(x[i], y[i])`.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            color: None,
            line: LineStyle::Solid,
            marker: None,
            line_width: 2.0,
            marker_size: 7.0,
        }
    }

    /// A solid line through `points`.
    pub fn from_points(label: impl Into<String>, points: &[(f64, f64)]) -> Self {
        Series::new(
            label,
            points.iter().map(|p| p.0).collect(),
            points.iter().map(|p| p.1).collect(),
        )
    }

    /// With colour `c`.
    pub fn color(mut self, c: Rgb) -> Self {
        self.color = Some(c);
        self
    }

    /// With line style `s`.
    pub fn line(mut self, s: LineStyle) -> Self {
        self.line = s;
        self
    }

    /// Dashed (e.g. a theory curve).
    pub fn dashed(self) -> Self {
        self.line(LineStyle::Dashed)
    }

    /// With marker `m` (and the line kept).
    pub fn marker(mut self, m: Marker) -> Self {
        self.marker = Some(m);
        self
    }

    /// Markers `m` only, no line (e.g. measured points).
    pub fn scatter(self, m: Marker) -> Self {
        self.marker(m).line(LineStyle::None)
    }

    /// With line width `w` px.
    pub fn width(mut self, w: f64) -> Self {
        self.line_width = w;
        self
    }
}

/// Where the legend goes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LegendPos {
    /// Inside the plot area where it hides the fewest data points: a corner
    /// if one is as good as any place (top right, top left, bottom right,
    /// bottom left), else a place along the right or left edge or the
    /// middle.
    #[default]
    Auto,
    /// Inside the plot area, top right.
    TopRight,
    /// Inside, top left.
    TopLeft,
    /// Inside, bottom right.
    BottomRight,
    /// Inside, bottom left.
    BottomLeft,
    /// No legend.
    Off,
}

/// Axes, labels and image size of a plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Axes {
    /// Title above the plot (empty: none).
    pub title: String,
    /// Label under the x axis.
    pub x_label: String,
    /// Label left of the y axis (drawn vertically).
    pub y_label: String,
    /// Logarithmic x axis (non-positive x are skipped).
    pub log_x: bool,
    /// Logarithmic y axis (non-positive y are skipped).
    pub log_y: bool,
    /// Fixed x range; `None` fits the data with a small margin.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range; `None` fits the data with a small margin.
    pub y_range: Option<(f64, f64)>,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Legend placement.
    pub legend: LegendPos,
    /// Light grid lines at the major ticks.
    pub grid: bool,
    /// Font scale for all text (8 px glyphs times this).
    pub font_scale: u32,
}

impl Default for Axes {
    fn default() -> Self {
        Axes {
            title: String::new(),
            x_label: String::new(),
            y_label: String::new(),
            log_x: false,
            log_y: false,
            x_range: None,
            y_range: None,
            width: 800,
            height: 600,
            legend: LegendPos::Auto,
            grid: true,
            font_scale: 2,
        }
    }
}

const BLACK: Rgb = [0, 0, 0];
const WHITE: Rgb = [255, 255, 255];
const GRID: Rgb = [225, 225, 225];
const GRID_MINOR: Rgb = [242, 242, 242];
const TICK_LEN: f64 = 6.0;

/// One axis: its transformed range and ticks.
#[derive(Clone, Debug)]
struct Scale {
    log: bool,
    /// Range in transformed units (log10 if `log`).
    lo: f64,
    hi: f64,
    /// Major ticks: value and label.
    major: Vec<(f64, String)>,
    /// Minor tick values.
    minor: Vec<f64>,
}

impl Scale {
    /// The grid lines along this axis, minor then major: value and colour.
    fn grid_lines(&self) -> impl Iterator<Item = (f64, Rgb)> + '_ {
        self.minor
            .iter()
            .map(|v| (*v, GRID_MINOR))
            .chain(self.major.iter().map(|t| (t.0, GRID)))
    }

    fn tf(&self, v: f64) -> Option<f64> {
        if !v.is_finite() || (self.log && v <= 0.0) {
            return None;
        }
        Some(if self.log { v.log10() } else { v })
    }

    /// Fraction of the axis at which `v` sits (0 at `lo`, 1 at `hi`).
    fn frac(&self, v: f64) -> Option<f64> {
        self.tf(v).map(|t| (t - self.lo) / (self.hi - self.lo))
    }

    fn new(
        values: impl Iterator<Item = f64>,
        log: bool,
        fixed: Option<(f64, f64)>,
        target: usize,
    ) -> Scale {
        let tf =
            |v: f64| (v.is_finite() && (!log || v > 0.0)).then(|| if log { v.log10() } else { v });
        let (lo, hi) = match fixed
            .and_then(|(a, b)| Some((tf(a)?, tf(b)?)))
            .filter(|(a, b)| b > a)
        {
            Some(r) => r,
            None => {
                let (mut lo, mut hi) = values
                    .filter_map(tf)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), t| {
                        (lo.min(t), hi.max(t))
                    });
                if !lo.is_finite() {
                    (lo, hi) = (0.0, 1.0);
                } else if hi - lo <= 1e-12 * lo.abs().max(1e-300) {
                    let d = if log {
                        0.5
                    } else if lo == 0.0 {
                        1.0
                    } else {
                        0.1 * lo.abs()
                    };
                    (lo, hi) = (lo - d, hi + d);
                }
                let pad = 0.04 * (hi - lo);
                (lo - pad, hi + pad)
            }
        };
        let (major, minor) = if log {
            log_ticks(lo, hi, target)
        } else {
            (linear_ticks(lo, hi, target), Vec::new())
        };
        Scale {
            log,
            lo,
            hi,
            major,
            minor,
        }
    }
}

/// "Nice" linear ticks (steps of 1, 2, 5 × 10ᵏ) inside `[lo, hi]`.
fn linear_ticks(lo: f64, hi: f64, target: usize) -> Vec<(f64, String)> {
    let step = nice_step((hi - lo) / target.max(1) as f64);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    let maxabs = lo.abs().max(hi.abs());
    (first..=last)
        .map(|i| i as f64 * step)
        .map(|v| (v, fmt_linear(v, step, maxabs)))
        .collect()
}

fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let m = if norm < 1.5 {
        1.0
    } else if norm < 3.0 {
        2.0
    } else if norm < 7.0 {
        5.0
    } else {
        10.0
    };
    m * mag
}

/// Major and minor ticks of a log axis whose range is `[lo, hi]` in log10.
fn log_ticks(lo: f64, hi: f64, target: usize) -> (Vec<(f64, String)>, Vec<f64>) {
    let (e0, e1) = (lo.ceil() as i64, hi.floor() as i64);
    let decades = e1 - e0 + 1;
    if decades >= 2 {
        let every = ((decades as f64 / (target as f64 + 2.0)).ceil() as i64).max(1);
        let major: Vec<(f64, String)> = (e0..=e1)
            .filter(|e| e.rem_euclid(every) == 0)
            .map(|e| (10f64.powi(e as i32), fmt_decade(e)))
            .collect();
        let minor = if hi - lo <= 7.0 {
            ((lo.floor() as i64)..=e1)
                .flat_map(|e| (2..10).map(move |m| m as f64 * 10f64.powi(e as i32)))
                .filter(|v| (lo..=hi).contains(&v.log10()))
                .collect()
        } else {
            Vec::new()
        };
        return (major, minor);
    }
    // Less than two decades: 1-2-5, then 1..9 multiples, then linear ticks.
    let (v0, v1) = (10f64.powf(lo), 10f64.powf(hi));
    for mults in [
        &[1.0, 2.0, 5.0][..],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0][..],
    ] {
        let ticks: Vec<f64> = ((lo.floor() as i64)..=(hi.ceil() as i64))
            .flat_map(|e| mults.iter().map(move |m| m * 10f64.powi(e as i32)))
            .filter(|v| *v >= v0 && *v <= v1)
            .collect();
        if ticks.len() >= 3 {
            return (
                ticks.into_iter().map(|v| (v, fmt_general(v))).collect(),
                Vec::new(),
            );
        }
    }
    (
        linear_ticks(v0, v1, target)
            .into_iter()
            .filter(|(v, _)| *v > 0.0)
            .collect(),
        Vec::new(),
    )
}

fn fmt_decade(e: i64) -> String {
    if (-3..=4).contains(&e) {
        fmt_general(10f64.powi(e as i32))
    } else {
        format!("1e{e}")
    }
}

/// Up to three significant digits, no trailing zeros.
fn fmt_general(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let d = (2 - a.log10().floor() as i64).max(0) as usize;
        trim_zeros(format!("{v:.d$}"))
    } else {
        let s = format!("{v:.2e}");
        match s.split_once('e') {
            Some((m, e)) => format!("{}e{e}", trim_zeros(m.to_string())),
            None => s,
        }
    }
}

fn trim_zeros(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn fmt_linear(v: f64, step: f64, maxabs: f64) -> String {
    if v.abs() < 1e-9 * step {
        return "0".into();
    }
    if step >= 1e-3 && maxabs < 1e5 {
        let d = (-step.log10()).ceil().max(0.0) as usize;
        format!("{v:.d$}")
    } else {
        let d = (v.abs().log10().floor() - step.log10().floor()).clamp(0.0, 4.0) as usize;
        format!("{v:.d$e}")
    }
}

/// A laid-out plot: fixed ranges, ticks and the plot-area rectangle, so a
/// data point's pixel is known before (and after) drawing.
#[derive(Clone, Debug)]
pub struct Plot<'a> {
    series: &'a [Series],
    axes: &'a Axes,
    x: Scale,
    y: Scale,
    area: Rect,
}

impl<'a> Plot<'a> {
    /// Fits ranges and ticks to `series` and lays out the margins.
    pub fn new(series: &'a [Series], axes: &'a Axes) -> Self {
        let xs: Vec<f64> = series
            .iter()
            .flat_map(|s| s.x.iter().take(s.y.len()).copied())
            .collect();
        let ys = series
            .iter()
            .flat_map(|s| s.y.iter().take(s.x.len()).copied());
        let fs = axes.font_scale.max(1);
        let ch = 8.0 * fs as f64;
        let y_target = ((axes.height as f64 / (3.0 * ch)) as usize).clamp(2, 6);
        let y = Scale::new(ys, axes.log_y, axes.y_range, y_target);
        let y_tick_w = y
            .major
            .iter()
            .map(|(_, l)| text_width(l, fs))
            .max()
            .unwrap_or(0) as f64;
        // As many x ticks (up to 6) as leave room between their labels.
        let room = axes.width as f64 - (y_tick_w + 3.0 * ch + 60.0);
        let mut x = Scale::new(xs.iter().copied(), axes.log_x, axes.x_range, 6);
        for target in (2..6).rev() {
            let need: f64 = x
                .major
                .iter()
                .map(|(_, l)| text_width(l, fs) as f64 + 2.0 * ch)
                .sum();
            if need <= room {
                break;
            }
            x = Scale::new(xs.iter().copied(), axes.log_x, axes.x_range, target);
        }
        let last_x_w = x.major.last().map(|(_, l)| text_width(l, fs)).unwrap_or(0) as f64;
        let left =
            10.0 + if axes.y_label.is_empty() {
                0.0
            } else {
                ch + 10.0
            } + y_tick_w
                + TICK_LEN
                + 6.0;
        let right = (0.5 * last_x_w + 6.0).max(20.0);
        let top = if axes.title.is_empty() {
            14.0
        } else {
            ch + 22.0
        };
        let bottom = TICK_LEN
            + 6.0
            + ch
            + 8.0
            + if axes.x_label.is_empty() {
                0.0
            } else {
                ch + 10.0
            };
        let (w, h) = (axes.width.max(1) as f64, axes.height.max(1) as f64);
        let area = Rect {
            x0: left.min(w * 0.5).round(),
            y0: top.min(h * 0.5).round(),
            x1: (w - right).max(left.min(w * 0.5) + 1.0).round(),
            y1: (h - bottom).max(top.min(h * 0.5) + 1.0).round(),
        };
        Plot {
            series,
            axes,
            x,
            y,
            area,
        }
    }

    /// The plot area (inside the axes frame), px.
    pub fn area(&self) -> Rect {
        self.area
    }

    /// Pixel position of data point `(x, y)`, or `None` if it cannot be shown
    /// (non-finite, or non-positive on a log axis). Points outside the range
    /// map outside the area.
    pub fn to_pixel(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let (fx, fy) = (self.x.frac(x)?, self.y.frac(y)?);
        let a = self.area;
        Some((a.x0 + fx * (a.x1 - a.x0), a.y1 - fy * (a.y1 - a.y0)))
    }

    /// Colour series `i` is drawn in.
    pub fn series_color(&self, i: usize) -> Rgb {
        self.series
            .get(i)
            .and_then(|s| s.color)
            .unwrap_or(PALETTE[i % PALETTE.len()])
    }

    /// Draws the plot.
    pub fn render(&self) -> Image {
        let ax = self.axes;
        let fs = ax.font_scale.max(1);
        let ch = 8 * fs as i64;
        let mut img = Image::new(ax.width.max(1), ax.height.max(1), WHITE);
        let a = self.area;
        let (ax0, ay0, ax1, ay1) = (a.x0 as i64, a.y0 as i64, a.x1 as i64, a.y1 as i64);
        let xpx = |v: f64| self.x.frac(v).map(|f| a.x0 + f * (a.x1 - a.x0));
        let ypx = |v: f64| self.y.frac(v).map(|f| a.y1 - f * (a.y1 - a.y0));

        // Grid.
        if ax.grid {
            for (v, c) in self.x.grid_lines() {
                if let Some(px) = xpx(v) {
                    img.fill_rect(px.floor() as i64, ay0, 1, ay1 - ay0, c, 1.0);
                }
            }
            for (v, c) in self.y.grid_lines() {
                if let Some(py) = ypx(v) {
                    img.fill_rect(ax0, py.floor() as i64, ax1 - ax0, 1, c, 1.0);
                }
            }
        }

        // Series.
        let clip = Some(Rect {
            x0: a.x0 - 1.0,
            y0: a.y0 - 1.0,
            x1: a.x1 + 1.0,
            y1: a.y1 + 1.0,
        });
        for (i, s) in self.series.iter().enumerate() {
            let col = self.series_color(i);
            let pts: Vec<(f64, f64)> =
                s.x.iter()
                    .zip(&s.y)
                    .map(|(&x, &y)| self.to_pixel(x, y).unwrap_or((f64::NAN, f64::NAN)))
                    .collect();
            let dash = s.dash();
            if let Some(dash) = dash {
                img.draw_polyline(&pts, s.line_width, col, dash, clip);
            }
            if let Some(m) = s.marker {
                for p in pts
                    .iter()
                    .filter(|p| p.0 >= a.x0 && p.0 <= a.x1 && p.1 >= a.y0 && p.1 <= a.y1)
                {
                    draw_marker(&mut img, *p, m, s.marker_size, col);
                }
            }
        }

        // Frame, ticks and tick labels.
        img.stroke_rect(ax0, ay0, ax1 - ax0 + 1, ay1 - ay0 + 1, BLACK);
        for v in &self.x.minor {
            if let Some(px) = xpx(*v) {
                img.fill_rect(
                    px.floor() as i64,
                    ay1,
                    1,
                    (TICK_LEN / 2.0) as i64,
                    BLACK,
                    1.0,
                );
            }
        }
        for v in &self.y.minor {
            if let Some(py) = ypx(*v) {
                img.fill_rect(
                    ax0 - (TICK_LEN / 2.0) as i64,
                    py.floor() as i64,
                    (TICK_LEN / 2.0) as i64,
                    1,
                    BLACK,
                    1.0,
                );
            }
        }
        for (v, label) in &self.x.major {
            if let Some(px) = xpx(*v) {
                let px = px.floor() as i64;
                img.fill_rect(px, ay1, 1, TICK_LEN as i64, BLACK, 1.0);
                let w = text_width(label, fs) as i64;
                img.draw_text(px - w / 2, ay1 + TICK_LEN as i64 + 6, label, fs, BLACK);
            }
        }
        for (v, label) in &self.y.major {
            if let Some(py) = ypx(*v) {
                let py = py.floor() as i64;
                img.fill_rect(ax0 - TICK_LEN as i64, py, TICK_LEN as i64, 1, BLACK, 1.0);
                let w = text_width(label, fs) as i64;
                img.draw_text(ax0 - TICK_LEN as i64 - 6 - w, py - ch / 2, label, fs, BLACK);
            }
        }

        // Title and axis labels.
        let w_img = img.width() as i64;
        // Centred on x (the text's width in px given to `x`), at height y.
        let mut centred = |text: &str, x: &dyn Fn(i64) -> i64, y: i64| {
            if !text.is_empty() {
                let w = text_width(text, fs) as i64;
                img.draw_text(x(w), y, text, fs, BLACK);
            }
        };
        let cx = (ax0 + ax1) / 2;
        centred(
            &ax.title,
            &|w| (cx - w / 2).clamp(2, (w_img - w - 2).max(2)),
            10,
        );
        centred(
            &ax.x_label,
            &|w| cx - w / 2,
            ay1 + TICK_LEN as i64 + 6 + ch + 10,
        );
        if !ax.y_label.is_empty() {
            let w = text_width(&ax.y_label, fs) as i64;
            img.draw_text_vertical(
                10,
                ((ay0 + ay1) / 2 + w / 2).min(img.height() as i64 - 2),
                &ax.y_label,
                fs,
                BLACK,
            );
        }
        self.draw_legend(&mut img);
        img
    }

    /// Pixel positions along every series (points and every ~4 px along its
    /// segments), to place the legend where it hides the least.
    fn sample_pixels(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for s in self.series {
            let pts: Vec<Option<(f64, f64)>> =
                s.x.iter()
                    .zip(&s.y)
                    .map(|(&x, &y)| self.to_pixel(x, y))
                    .collect();
            for w in pts.windows(2) {
                if let (Some(a), Some(b)) = (w[0], w[1]) {
                    if s.line == LineStyle::None {
                        continue;
                    }
                    let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
                    let n = (len / 4.0).ceil().min(2000.0) as usize;
                    for k in 1..n {
                        let t = k as f64 / n as f64;
                        out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
                    }
                }
            }
            out.extend(pts.into_iter().flatten());
        }
        out
    }

    /// The legend's entries, box size and place `(x0, y0, w, h)` in px, with
    /// how many data samples it hides there; `None` when there is none.
    fn legend_box(&self) -> Option<LegendBox<'_>> {
        let ax = self.axes;
        let entries: Vec<(usize, &Series)> = self
            .series
            .iter()
            .enumerate()
            .filter(|(_, s)| !s.label.is_empty())
            .collect();
        if ax.legend == LegendPos::Off || entries.is_empty() {
            return None;
        }
        let fs = ax.font_scale.max(1);
        let ch = 8 * fs as i64;
        let line_h = ch + 8;
        let tw = entries
            .iter()
            .map(|(_, s)| text_width(&s.label, fs))
            .max()
            .unwrap_or(0) as i64;
        let (bw, bh) = (
            LEGEND_SAMPLE + 18 + tw + 8,
            line_h * entries.len() as i64 + 8,
        );
        let a = self.area;
        // Position by fractions of the free room inside the area.
        let at = |fx: f64, fy: f64| {
            let room_x = (a.x1 - a.x0 - 20.0 - bw as f64).max(0.0);
            let room_y = (a.y1 - a.y0 - 20.0 - bh as f64).max(0.0);
            (
                (a.x0 + 10.0 + fx * room_x) as i64,
                (a.y0 + 10.0 + fy * room_y) as i64,
            )
        };
        let samples = self.sample_pixels();
        let hidden = |(x, y): (i64, i64)| {
            let (x, y) = (x as f64 - 4.0, y as f64 - 4.0);
            let (x1, y1) = (x + bw as f64 + 8.0, y + bh as f64 + 8.0);
            samples
                .iter()
                .filter(|q| q.0 >= x && q.0 < x1 && q.1 >= y && q.1 < y1)
                .count()
        };
        let (x0, y0) = match ax.legend {
            LegendPos::TopLeft => at(0.0, 0.0),
            LegendPos::BottomRight => at(1.0, 1.0),
            LegendPos::BottomLeft => at(0.0, 1.0),
            LegendPos::TopRight | LegendPos::Off => at(1.0, 0.0),
            LegendPos::Auto => {
                // Corners first, then down the right and left edges, then
                // the middle column.
                let mut candidates = vec![(1.0, 0.0), (0.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
                for fx in [1.0, 0.0, 0.5] {
                    for k in 0..=10 {
                        candidates.push((fx, k as f64 / 10.0));
                    }
                }
                candidates
                    .iter()
                    .map(|&(fx, fy)| at(fx, fy))
                    .min_by_key(|p| hidden(*p))
                    .unwrap_or(at(1.0, 0.0))
            }
        };
        let n = hidden((x0, y0));
        Some((entries, (x0, y0, bw, bh), n))
    }

    /// The y range that leaves room for the legend beside the data, when
    /// the legend is placed automatically, the y range is fitted and the
    /// best place still hides data: the range widened by the legend's
    /// height and a margin, downwards (upwards where that would take an
    /// axis of positive data below zero). `None` when no room is needed.
    fn y_range_with_room_for_legend(&self) -> Option<(f64, f64)> {
        let ax = self.axes;
        if ax.legend != LegendPos::Auto || ax.y_range.is_some() {
            return None;
        }
        let (_, (_, _, _, bh), hidden) = self.legend_box()?;
        if hidden == 0 {
            return None;
        }
        let h = self.area.y1 - self.area.y0;
        let need = (bh as f64 + 24.0) / h;
        if need >= 0.8 {
            return None;
        }
        // Transformed units (log10 on a log axis): the data keep the top
        // (1 - need) of the area.
        let (lo, hi) = (self.y.lo, self.y.hi);
        let widened = (hi - lo) / (1.0 - need);
        // Room below the data; for data that are all positive on a linear
        // axis, above them instead when the room below would reach under
        // zero (labels of values no datum can take).
        let ys_min = self
            .series
            .iter()
            .flat_map(|s| s.y.iter().copied())
            .filter(|v| v.is_finite())
            .fold(f64::INFINITY, f64::min);
        let (lo2, hi2) = if !self.y.log && ys_min >= 0.0 && hi - widened < 0.0 {
            (lo, lo + widened)
        } else {
            (hi - widened, hi)
        };
        Some(if self.y.log {
            (10f64.powf(lo2), 10f64.powf(hi2))
        } else {
            (lo2, hi2)
        })
    }

    fn draw_legend(&self, img: &mut Image) {
        let Some((entries, (x0, y0, bw, bh), _)) = self.legend_box() else {
            return;
        };
        let fs = self.axes.font_scale.max(1);
        let ch = 8 * fs as i64;
        let line_h = ch + 8;
        let sample = LEGEND_SAMPLE;
        img.fill_rect(x0, y0, bw, bh, WHITE, 0.88);
        img.stroke_rect(x0, y0, bw, bh, [160, 160, 160]);
        for (row, (i, s)) in entries.iter().enumerate() {
            let col = self.series_color(*i);
            let yc = (y0 + 4 + row as i64 * line_h + line_h / 2) as f64;
            let (xa, xb) = ((x0 + 8) as f64, (x0 + 8 + sample) as f64);
            let dash = s.dash();
            if let Some(dash) = dash {
                img.draw_polyline(&[(xa, yc), (xb, yc)], s.line_width, col, dash, None);
            }
            if let Some(m) = s.marker {
                draw_marker(img, (0.5 * (xa + xb), yc), m, s.marker_size, col);
            }
            img.draw_text(
                x0 + 8 + sample + 10,
                yc as i64 - ch / 2,
                &s.label,
                fs,
                BLACK,
            );
        }
    }
}

fn draw_marker(img: &mut Image, p: (f64, f64), m: Marker, size: f64, c: Rgb) {
    let r = 0.5 * size;
    match m {
        Marker::Circle => img.fill_circle(p, r, c),
        Marker::Square => {
            let s = (r * 0.9).round() as i64;
            img.fill_rect(
                p.0.round() as i64 - s,
                p.1.round() as i64 - s,
                2 * s,
                2 * s,
                c,
                1.0,
            );
        }
        Marker::Triangle => {
            let (x0, y0) = ((p.0 - r).floor() as i64, (p.1 - r).floor() as i64);
            for y in y0..=(p.1 + r).ceil() as i64 {
                for x in x0..=(p.0 + r).ceil() as i64 {
                    let (dx, dy) = (x as f64 + 0.5 - p.0, y as f64 + 0.5 - p.1);
                    // Apex at (0, -r), base at y = +0.7r.
                    if dy <= 0.7 * r && dy >= -r && dx.abs() <= (dy + r) / 1.7 {
                        img.set(x, y, c);
                    }
                }
            }
        }
        Marker::Cross => {
            let d = r * 0.8;
            img.draw_segment((p.0 - d, p.1 - d), (p.0 + d, p.1 + d), 2.0, c, None);
            img.draw_segment((p.0 - d, p.1 + d), (p.0 + d, p.1 - d), 2.0, c, None);
        }
        Marker::Plus => {
            img.draw_segment((p.0 - r, p.1), (p.0 + r, p.1), 2.0, c, None);
            img.draw_segment((p.0, p.1 - r), (p.0, p.1 + r), 2.0, c, None);
        }
    }
}

/// A generic line/marker plot.
pub fn plot_lines(series: &[Series], axes: &Axes) -> Image {
    let plot = Plot::new(series, axes);
    match plot.y_range_with_room_for_legend() {
        Some(range) => {
            let roomy = Axes {
                y_range: Some(range),
                ..axes.clone()
            };
            Plot::new(series, &roomy).render()
        }
        None => plot.render(),
    }
}

/// The width of a legend entry's line sample, px.
const LEGEND_SAMPLE: i64 = 36;

/// The energy fields drawn by [`plot_energy`], with colour and style.
const ENERGY_CURVES: [(Quantity, Rgb, LineStyle, f64); 6] = [
    (Quantity::EnergyBend, [31, 119, 180], LineStyle::Solid, 2.0),
    (Quantity::EnergyTwist, [255, 127, 14], LineStyle::Solid, 2.0),
    (Quantity::EnergyShear, [44, 160, 44], LineStyle::Solid, 2.0),
    (
        Quantity::EnergyStretch,
        [214, 39, 40],
        LineStyle::Solid,
        2.0,
    ),
    (
        Quantity::EnergyKinetic,
        [148, 103, 189],
        LineStyle::Dashed,
        2.0,
    ),
    (Quantity::EnergyTotal, [0, 0, 0], LineStyle::Solid, 3.0),
];

/// The series [`plot_energy`] draws: bend, twist, shear, stretch, kinetic
/// (dashed) and total (black) energy against time, named as in
/// [`crate::record::schema::FIELDS`]; rows without the field are left out,
/// and a field no row has (the kinetic energy of a creeping-flow run) is
/// not drawn or named in the legend.
pub fn energy_series(rows: &[ScalarRow]) -> Vec<Series> {
    ENERGY_CURVES
        .iter()
        .filter_map(|&(q, col, line, w)| {
            let (t, y): (Vec<f64>, Vec<f64>) = rows
                .iter()
                .filter_map(|r| r.get(q).map(|v| (r.time, v)))
                .unzip();
            (!t.is_empty() || rows.is_empty()).then(|| {
                Series::new(q.field().name, t, y)
                    .color(col)
                    .line(line)
                    .width(w)
            })
        })
        .collect()
}

/// Energy curves against time (the paper's Fig. 3), 800 × 600, optionally
/// with a log energy axis (zero energies are then left out).
pub fn plot_energy(rows: &[ScalarRow], log: bool, title: &str) -> Image {
    let axes = Axes {
        title: title.to_string(),
        x_label: "t (s)".into(),
        y_label: "energy (g cm²/s²)".into(),
        log_y: log,
        ..Axes::default()
    };
    plot_lines(&energy_series(rows), &axes)
}

/// One quantity of several runs against time (or against the quantity
/// `against`), a line each in its group style, ending in the run's marker
/// at its last recorded row (where a run to rest stopped). `runs` are
/// `(label, rows)`; rows without the quantities are left out.
pub fn plot_runs(
    runs: &[(String, Vec<ScalarRow>)],
    q: Quantity,
    against: Option<Quantity>,
    (log_x, log_y): (bool, bool),
    title: &str,
) -> Image {
    let label = |f: &crate::record::schema::Field| {
        if f.unit.is_empty() {
            f.path.to_string()
        } else {
            format!("{} ({})", f.path, f.unit)
        }
    };
    let lines: Vec<(String, Vec<(f64, f64)>)> = runs
        .iter()
        .map(|(name, rows)| {
            let points = rows
                .iter()
                .filter_map(|r| {
                    let x = match against {
                        Some(a) => r.get(a)?,
                        None => r.time,
                    };
                    r.get(q).map(|v| (x, v))
                })
                .collect();
            (name.clone(), points)
        })
        .collect();
    let x_label = against.map_or_else(|| "t (s)".to_string(), |a| label(a.field()));
    plot_run_lines(&lines, (&x_label, &label(q.field())), (log_x, log_y), title)
}

/// Lines `(label, [(x, y)])`, a line each in its group style, ending in
/// the run's marker at its last point (as [`plot_runs`] draws a recorded
/// quantity; here any series, such as a quantity derived from the
/// recorded states), with the axes' labels `(x, y)`.
pub fn plot_run_lines(
    lines: &[(String, Vec<(f64, f64)>)],
    (x_label, y_label): (&str, &str),
    (log_x, log_y): (bool, bool),
    title: &str,
) -> Image {
    let mut series = Vec::new();
    for (k, (label, points)) in lines.iter().enumerate() {
        let (marker, col) = group_style(k);
        let (t, y): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
        if let (Some(&te), Some(&ye)) = (t.last(), y.last()) {
            series.push(
                Series::new("", vec![te], vec![ye])
                    .color(col)
                    .line(LineStyle::None)
                    .marker(marker),
            );
        }
        series.push(Series::new(label, t, y).color(col));
    }
    let axes = Axes {
        title: title.to_string(),
        x_label: x_label.to_string(),
        y_label: y_label.to_string(),
        log_x,
        log_y,
        ..Axes::default()
    };
    plot_lines(&series, &axes)
}

/// The series of recorded fields `fields` of one run against time, a line
/// each in [`PALETTE`]'s colours, labelled by the field's name
/// ([`crate::record::schema::Field::column`]); a row without a field is
/// left out of its line.
pub fn field_series(rows: &[ScalarRow], fields: &[Quantity]) -> Vec<Series> {
    fields
        .iter()
        .enumerate()
        .map(|(k, &q)| {
            let (t, y): (Vec<f64>, Vec<f64>) = rows
                .iter()
                .filter_map(|r| r.get(q).map(|v| (r.time, v)))
                .unzip();
            Series::new(q.field().column(), t, y).color(PALETTE[k % PALETTE.len()])
        })
        .collect()
}

/// The y-axis label of `fields`: the unit they share (`turns`), or each
/// field with its unit.
fn fields_label(fields: &[Quantity]) -> String {
    let with_unit = |q: &Quantity| {
        let f = q.field();
        if f.unit.is_empty() {
            f.column()
        } else {
            format!("{} ({})", f.column(), f.unit)
        }
    };
    match fields {
        [one] => with_unit(one),
        [first, rest @ ..]
            if !first.field().unit.is_empty()
                && rest.iter().all(|q| q.field().unit == first.field().unit) =>
        {
            first.field().unit.to_string()
        }
        _ => fields.iter().map(with_unit).collect::<Vec<_>>().join(", "),
    }
}

/// Recorded fields of one run against time (`ibrod plot FILE --field
/// twist,writhe`), a line each ([`field_series`]).
pub fn plot_fields(rows: &[ScalarRow], fields: &[Quantity], log_y: bool, title: &str) -> Image {
    let axes = Axes {
        title: title.to_string(),
        x_label: "t (s)".into(),
        y_label: fields_label(fields),
        log_y,
        ..Axes::default()
    };
    plot_lines(&field_series(rows, fields), &axes)
}

/// The colours of the topology plot's twist, writhe and linking lines.
pub const TOPOLOGY_COLORS: [Rgb; 3] = [[255, 127, 14], [31, 119, 180], [0, 0, 0]];

/// The topology of one run against time, turns: the twist Tw, the writhe
/// Wr (at the rows that hold it, the drawing's cadence) and the linking
/// number, recorded for a closed rod (Lk = Tw + Wr); for an open rod, whose
/// ends turn freely and which has no linking number, the sum Tw + Wr at the
/// rows that hold both.
pub fn topology_series(rows: &[ScalarRow]) -> Vec<Series> {
    let line = |label: &str, k: usize, get: &dyn Fn(&ScalarRow) -> Option<f64>| {
        let (t, y): (Vec<f64>, Vec<f64>) = rows
            .iter()
            .filter_map(|r| get(r).map(|v| (r.time, v)))
            .unzip();
        Series::new(label, t, y).color(TOPOLOGY_COLORS[k])
    };
    let closed = rows.iter().any(|r| r.get(Quantity::Linking).is_some());
    let sum = if closed {
        line("linking Lk = Tw + Wr", 2, &|r| r.get(Quantity::Linking))
    } else {
        line("Tw + Wr (open rod)", 2, &|r| {
            Some(r.get(Quantity::Twist)? + r.get(Quantity::Writhe)?)
        })
        .line(LineStyle::Dashed)
    };
    vec![
        line("twist Tw", 0, &|r| r.get(Quantity::Twist)),
        line("writhe Wr", 1, &|r| r.get(Quantity::Writhe)),
        sum,
    ]
}

/// The topology plot of one run ([`topology_series`]; `ibrod plot FILE
/// --topology`).
pub fn plot_topology(rows: &[ScalarRow], title: &str) -> Image {
    let axes = Axes {
        title: title.to_string(),
        x_label: "t (s)".into(),
        y_label: "turns".into(),
        ..Axes::default()
    };
    plot_lines(&topology_series(rows), &axes)
}

/// The marker and colour of group `k` of a study plot (sweep lines, κ of
/// the critical-twist map, schemes of a convergence study).
pub fn group_style(k: usize) -> (Marker, Rgb) {
    const MARKERS: [Marker; 4] = [
        Marker::Circle,
        Marker::Square,
        Marker::Triangle,
        Marker::Cross,
    ];
    (MARKERS[k % MARKERS.len()], PALETTE[k % PALETTE.len()])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_compact() {
        let t = linear_ticks(0.0, 0.05, 6);
        assert!(t.iter().any(|(_, l)| l == "0.01"), "{t:?}");
        assert_eq!(t[0].1, "0");
        let t = linear_ticks(0.0, 3e-6, 6);
        assert!(t.iter().all(|(_, l)| l == "0" || l.contains('e')), "{t:?}");
        let (maj, minor) = log_ticks(-4.2, 1.3, 6);
        let labels: Vec<&str> = maj.iter().map(|(_, l)| l.as_str()).collect();
        assert_eq!(labels, ["1e-4", "0.001", "0.01", "0.1", "1", "10"]);
        assert!(minor.contains(&2e-4) || minor.iter().any(|v| (v - 2e-4).abs() < 1e-12));
        let (maj, _) = log_ticks(0.1, 0.9, 6);
        assert!(maj.len() >= 3, "{maj:?}");
        assert_eq!(fmt_general(1.5e-7), "1.5e-7");
        assert_eq!(fmt_general(250.0), "250");
    }

    #[test]
    fn a_legend_that_hides_data_everywhere_gets_room_beside_them() {
        // Three horizontal lines across the whole range, six legend
        // entries: wherever the legend goes it covers a line.
        let x: Vec<f64> = (0..=50).map(|i| i as f64 / 50.0).collect();
        let line = |name: &str, y: f64| Series::new(name, x.clone(), vec![y; x.len()]);
        let s = [
            line("a", 0.0),
            line("b", 0.5),
            line("c", 1.0),
            line("d", 0.25),
            line("e", 0.75),
            line("f", 0.9),
        ];
        let ax = Axes::default();
        let p = Plot::new(&s, &ax);
        assert!(p.legend_box().unwrap().2 > 0);
        let (lo, hi) = p.y_range_with_room_for_legend().expect("room needed");
        // Positive data: the room is above them, the axis keeps its fitted
        // bottom (a small margin under 0).
        assert!(lo > -0.1 && lo <= 0.0 && hi > 1.2, "{lo} {hi}");
        let roomy = Axes {
            y_range: Some((lo, hi)),
            ..Axes::default()
        };
        assert_eq!(Plot::new(&s, &roomy).legend_box().unwrap().2, 0);
        // Data that go below zero get the room below them.
        let neg = [
            line("a", -1.0),
            line("b", -0.6),
            line("c", -0.2),
            line("d", 0.2),
            line("e", 0.6),
            line("f", 1.0),
        ];
        let (lo, hi) = Plot::new(&neg, &ax).y_range_with_room_for_legend().unwrap();
        assert!(lo < -1.3 && hi < 1.2, "{lo} {hi}");
        // A range the caller fixed is left alone.
        let fixed = Axes {
            y_range: Some((0.0, 1.0)),
            ..Axes::default()
        };
        assert_eq!(Plot::new(&s, &fixed).y_range_with_room_for_legend(), None);
    }

    #[test]
    fn to_pixel_spans_the_area() {
        let s = [Series::new("a", vec![0.0, 1.0], vec![0.0, 1.0])];
        let ax = Axes {
            x_range: Some((0.0, 1.0)),
            y_range: Some((0.0, 1.0)),
            ..Axes::default()
        };
        let p = Plot::new(&s, &ax);
        let a = p.area();
        assert_eq!(p.to_pixel(0.0, 0.0), Some((a.x0, a.y1)));
        assert_eq!(p.to_pixel(1.0, 1.0), Some((a.x1, a.y0)));
        let ax = Axes { log_x: true, ..ax };
        assert_eq!(Plot::new(&s, &ax).to_pixel(0.0, 0.5), None);
    }

    #[test]
    fn empty_and_degenerate_plots_render() {
        let img = plot_lines(
            &[],
            &Axes {
                width: 100,
                height: 80,
                ..Axes::default()
            },
        );
        assert_eq!((img.width(), img.height()), (100, 80));
        let s = [Series::new("flat", vec![1.0; 3], vec![2.0; 3]).marker(Marker::Triangle)];
        let img = plot_lines(
            &s,
            &Axes {
                log_x: true,
                log_y: true,
                width: 200,
                height: 150,
                ..Axes::default()
            },
        );
        assert_eq!(img.width(), 200);
        assert!(plot_energy(&[], true, "empty").width() == 800);
    }
}
