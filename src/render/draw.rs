//! The rod picture: a z-buffered software rasterizer drawing the centerline
//! as a shaded tube with a twist line, the D1 ribbon, triads, contact-site
//! marks, a colour scale and the periodic box.
//!
//! Projection is orthographic (see [`Camera`]); every primitive of the rod
//! is depth tested per pixel on a supersampled canvas, so a strand passing
//! behind another is hidden by it, and the canvas is box-filtered down, so
//! edges are anti-aliased. Marks and text are drawn after, on the final
//! image, anti-aliased by their exact coverage.

use super::camera::{Camera, View};
use super::field::{colormap, point_values, value_range, ColorBy};
use super::image::{label_width, Image, Rgb};
use crate::diagnostics::{count_sites, site_labels, ContactSite, Shape};
use crate::record::drawing::{CONTACT_COLOR, TRIAD_COLORS};
use crate::record::schema::{GeometryFrame, Quantity, ScalarRow};
use glam::DVec3;
use std::f64::consts::TAU;

/// What to draw and in which colours.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderStyle {
    /// Tube radius `r`, cm (use the kernel width `c`).
    pub tube_radius: f64,
    /// Sides of the tube's cross-section polygon (at least 3).
    pub tube_sides: usize,
    /// Draw the twist line: a stripe on the tube surface at `X + r D1`.
    pub twist_line: bool,
    /// Draw the D1 ribbon: a band on the tube's surface centred on the
    /// twist line, `X + r (cos θ D1 + sin θ D2)` for `|θ| ≤ w / 2r`.
    pub ribbon: bool,
    /// Ribbon width `w` around the surface, in tube radii (its share of the
    /// tube's circumference is `w / 2π`).
    pub ribbon_width: f64,
    /// Draw triads: at each shown point, arrows D1, D2, D3 standing on the
    /// tube's surface where it faces the viewer.
    pub triads: bool,
    /// Triad arrow length, in tube radii.
    pub triad_length: f64,
    /// Draw a triad at every this many points; 0 picks about 24 along the
    /// rod, or every point of [`RenderStyle::triad_points`].
    pub triad_every: usize,
    /// Draw triads only at the points `first..=last` (a close-up's window).
    pub triad_points: Option<(usize, usize)>,
    /// The field the tube is coloured by.
    pub color_by: ColorBy,
    /// The colour scale's range, in the field's unit; `None` for the
    /// frame's own range.
    pub color_range: Option<(f64, f64)>,
    /// Rest segment length `ds`, cm (the strain field needs it).
    pub spacing: f64,
    /// Outline the periodic box `[0, side]³`, if given (cm).
    pub box_side: Option<f64>,
    /// Draw a small x/y/z orientation gizmo in the bottom-left corner.
    pub axes_gizmo: bool,
    /// Background colour.
    pub background: Rgb,
    /// Tube colour.
    pub tube_color: Rgb,
    /// Twist-line colour.
    pub stripe_color: Rgb,
    /// Ribbon colour.
    pub ribbon_color: Rgb,
    /// Caption text colour.
    pub text_color: Rgb,
    /// Supersampling factor per axis for anti-aliasing (1 = off, at most 4).
    pub supersample: u32,
}

/// Default triad arrow length, tube radii.
pub const TRIAD_LENGTH: f64 = 3.0;
/// Default ribbon width around the tube, tube radii.
pub const RIBBON_WIDTH: f64 = 1.5;

impl Default for RenderStyle {
    fn default() -> Self {
        RenderStyle {
            tube_radius: 0.1,
            tube_sides: 16,
            twist_line: true,
            ribbon: false,
            ribbon_width: RIBBON_WIDTH,
            triads: false,
            triad_length: TRIAD_LENGTH,
            triad_every: 0,
            triad_points: None,
            color_by: ColorBy::None,
            color_range: None,
            spacing: 0.0,
            box_side: None,
            axes_gizmo: true,
            background: [255, 255, 255],
            tube_color: [110, 150, 215],
            stripe_color: [160, 20, 20],
            ribbon_color: [245, 160, 30],
            text_color: [20, 20, 20],
            supersample: 3,
        }
    }
}

/// Colour of the D1 triad arrow.
pub const D1_COLOR: Rgb = TRIAD_COLORS[0];
/// Colour of the D2 triad arrow.
pub const D2_COLOR: Rgb = TRIAD_COLORS[1];
/// Colour of the D3 triad arrow.
pub const D3_COLOR: Rgb = TRIAD_COLORS[2];
/// Colour of the box outline.
pub const BOX_COLOR: Rgb = [150, 150, 150];
/// Colour of the contact-site marks and labels.
pub const CONTACT_MARK_COLOR: Rgb = CONTACT_COLOR;
/// Width kept free for the colour scale at the right edge, px.
const COLOR_BAR_MARGIN: u32 = 120;
/// Colour of the dark edge around each triad arrow.
const ARROW_EDGE: Rgb = [25, 25, 25];

impl RenderStyle {
    /// The indices of the points that get a triad in a rod of `m` points.
    pub fn triad_indices(&self, m: usize) -> Vec<usize> {
        if !self.triads || m == 0 {
            return Vec::new();
        }
        let (first, last) = match self.triad_points {
            Some((a, b)) => (a.min(m - 1), b.min(m - 1)),
            None => (0, m - 1),
        };
        let every = match (self.triad_every, self.triad_points) {
            (0, Some(_)) => 1,
            (0, None) => (m / 24).max(1),
            (k, _) => k,
        };
        (first..=last).step_by(every).collect()
    }

    /// The columns kept free at the right edge for the colour scale, px (0
    /// without one).
    pub fn scale_margin(&self) -> u32 {
        if self.color_by == ColorBy::None {
            0
        } else {
            COLOR_BAR_MARGIN
        }
    }

    /// How far the drawing reaches beyond the centerline, cm: the tube, and
    /// with triads the arrows standing on it.
    pub fn reach(&self) -> f64 {
        let r = self.tube_radius.max(0.0);
        if self.triads {
            r * (1.15 + self.triad_length.max(0.0))
        } else {
            r
        }
    }
}

impl Camera {
    /// The camera [`render_frame`] uses for `frame` with `caption_lines`
    /// lines of caption: it frames the bounding sphere of the rod points,
    /// padded by the tube and its triads ([`RenderStyle::reach`]), below the
    /// caption.
    pub fn for_frame(
        frame: &GeometryFrame,
        view: &View,
        style: &RenderStyle,
        caption_lines: usize,
    ) -> Self {
        let top = caption_height(caption_lines);
        let pts = frame.positions.iter().copied();
        Camera::fit_in(pts, style.reach(), view, top, style.scale_margin())
    }

    /// One camera for a whole animation: it frames all points of all
    /// `frames` (below `caption_lines` lines of caption), so the picture
    /// does not jump from frame to frame.
    pub fn for_frames<'a>(
        frames: impl IntoIterator<Item = &'a GeometryFrame>,
        view: &View,
        style: &RenderStyle,
        caption_lines: usize,
    ) -> Self {
        let pts = frames.into_iter().flat_map(|f| f.positions.iter().copied());
        let top = caption_height(caption_lines);
        Camera::fit_in(pts, style.reach(), view, top, style.scale_margin())
    }

    /// A close-up of the points `first..=last` of `frame`: the camera frames
    /// their bounding sphere, padded by the tube and its triads
    /// ([`RenderStyle::reach`]), below `caption_lines` lines of caption.
    pub fn closeup(
        frame: &GeometryFrame,
        (first, last): (usize, usize),
        view: &View,
        style: &RenderStyle,
        caption_lines: usize,
    ) -> Self {
        let m = frame.positions.len();
        let pts = frame.positions[first.min(m)..(last + 1).min(m)]
            .iter()
            .copied();
        let top = caption_height(caption_lines);
        Camera::fit_in(pts, style.reach(), view, top, style.scale_margin())
    }

    /// Close-ups of the same points in each of `frames` at one scale (the
    /// smallest that frames the window in every frame), each centred on
    /// the window in its frame: the camera follows the stretch of rod
    /// without zooming.
    pub fn closeups<'a>(
        frames: impl IntoIterator<Item = &'a GeometryFrame>,
        window: (usize, usize),
        view: &View,
        style: &RenderStyle,
        caption_lines: usize,
    ) -> Vec<Self> {
        let mut cams: Vec<Camera> = frames
            .into_iter()
            .map(|f| Camera::closeup(f, window, view, style, caption_lines))
            .collect();
        let scale = cams.iter().map(|c| c.scale).fold(f64::INFINITY, f64::min);
        for c in &mut cams {
            c.scale = scale;
        }
        cams
    }
}

/// Height in px of caption text (the line box of [`Image::draw_label`]).
const CAPTION_PX: f64 = 16.0;
/// Line spacing of captions, px.
const CAPTION_LINE: f64 = 20.0;

/// Height in px of a caption of `lines` lines (0 for none).
pub fn caption_height(lines: usize) -> u32 {
    if lines == 0 {
        0
    } else {
        (CAPTION_LINE * lines as f64).ceil() as u32 + 10
    }
}

/// Renders one rod state as seen from `view`, framed by
/// [`Camera::for_frame`] below the caption, with `caption` lines in the
/// top-left corner.
pub fn render_frame(
    frame: &GeometryFrame,
    view: &View,
    style: &RenderStyle,
    caption: &[String],
) -> Image {
    render_frame_with(
        frame,
        &Camera::for_frame(frame, view, style, caption.len()),
        style,
        caption,
    )
}

/// Renders one rod state with a given camera (e.g. [`Camera::for_frames`]
/// for an animation); the image has the camera's size.
pub fn render_frame_with(
    frame: &GeometryFrame,
    camera: &Camera,
    style: &RenderStyle,
    caption: &[String],
) -> Image {
    render_marked(frame, camera, style, caption, &[])
}

/// [`render_frame_with`], marking the self-contact sites `contacts`: a ring
/// round both points of each site, a dashed line between them and the
/// label `points i-j`.
pub fn render_marked(
    frame: &GeometryFrame,
    camera: &Camera,
    style: &RenderStyle,
    caption: &[String],
    contacts: &[ContactSite],
) -> Image {
    draw_scene(&[(frame, style, contacts)], camera, caption)
}

/// Renders several rods into one depth-tested picture, each with its own
/// style (tube radius, colours, what to draw). Scene-wide settings
/// (background, box, gizmo, supersampling, caption colour, colour scale)
/// come from the first rod's style; with no rods, [`RenderStyle::default`]
/// is used.
pub fn render_rods(
    rods: &[(&GeometryFrame, &RenderStyle)],
    camera: &Camera,
    caption: &[String],
) -> Image {
    let rods: Vec<_> = rods.iter().map(|(f, s)| (*f, *s, &[][..])).collect();
    draw_scene(&rods, camera, caption)
}

type Rod<'a> = (&'a GeometryFrame, &'a RenderStyle, &'a [ContactSite]);

fn draw_scene(rods: &[Rod], camera: &Camera, caption: &[String]) -> Image {
    let default = RenderStyle::default();
    let scene = rods.first().map(|r| r.1).unwrap_or(&default);
    let ss = scene.supersample.clamp(1, 4);
    let cam = camera.scaled(ss);
    let mut canvas = Canvas::new(
        cam.width as usize,
        cam.height as usize,
        rgbf(scene.background),
    );
    let shader = Shader::new(&cam);
    // The colour scale: the first rod's field over its given or own range.
    let mut scale_shown = None;
    for (i, (frame, style, _)) in rods.iter().enumerate() {
        let values = point_values(frame, style.color_by, style.spacing);
        let range = values
            .as_ref()
            .and_then(|v| style.color_range.or_else(|| value_range(v.iter().copied())));
        if i == 0 {
            scale_shown = range.map(|r| (style.color_by, r));
        }
        let colors = values.zip(range).map(|(v, (lo, hi))| {
            v.iter()
                .map(|x| ((x - lo) / (hi - lo)).clamp(0.0, 1.0))
                .collect::<Vec<f64>>()
        });
        let mut pen = Pen {
            canvas: &mut canvas,
            cam: &cam,
            shader: &shader,
        };
        draw_rod(&mut pen, frame, style, colors.as_deref(), ss);
    }
    if let Some(side) = scene.box_side {
        let c = |i: u32| {
            DVec3::new(
                ((i & 1) as f64) * side,
                (((i >> 1) & 1) as f64) * side,
                (((i >> 2) & 1) as f64) * side,
            )
        };
        for i in 0..8u32 {
            for bit in [1u32, 2, 4] {
                if i & bit == 0 {
                    canvas.line(
                        cam_pt(&cam, c(i)),
                        cam_pt(&cam, c(i | bit)),
                        1.2 * ss as f64,
                        rgbf(BOX_COLOR),
                    );
                }
            }
        }
    }
    let mut img = canvas.downsample(ss);
    for (frame, style, contacts) in rods {
        draw_contacts(&mut img, camera, frame, style, contacts);
    }
    if scene.axes_gizmo {
        draw_gizmo(&mut img, camera);
    }
    draw_caption(&mut img, caption, scene);
    if let Some((by, range)) = scale_shown {
        draw_color_bar(&mut img, by, range, caption_height(caption.len()), scene);
    }
    img
}

/// Where and how the rod is drawn: the canvas, its camera and its light.
struct Pen<'a> {
    canvas: &'a mut Canvas,
    cam: &'a Camera,
    shader: &'a Shader,
}

/// Draws the tube (coloured by `colors`, each point's place on the colour
/// scale, when given), the twist line, the ribbon and the triads.
fn draw_rod(
    pen: &mut Pen,
    frame: &GeometryFrame,
    style: &RenderStyle,
    colors: Option<&[f64]>,
    ss: u32,
) {
    let r = style.tube_radius.max(0.0);
    let pos = &frame.positions;
    let m = pos.len();
    let geom = RodFrames::new(frame);
    if m >= 2 && r > 0.0 {
        draw_tube(pen, pos, &geom, r, style, colors);
        if style.ribbon && geom.has_d1 {
            let half = 0.5 * style.ribbon_width.clamp(0.0, TAU);
            draw_band(pen, pos, &geom, 1.03 * r, half, rgbf(style.ribbon_color));
        }
        if style.twist_line && geom.has_d1 {
            // About 0.5 r wide.
            draw_band(pen, pos, &geom, 1.045 * r, 0.22, rgbf(style.stripe_color));
        }
    }
    if style.triads && frame.triads.len() == m {
        draw_triads(pen, frame, &geom, style, ss);
    }
}

/// Caption lines for a frame: scene name, time and step; energies and shape
/// when known. Every number carries its unit; each line fits an 800 px
/// image.
pub fn caption_lines(
    scene: &str,
    frame: &GeometryFrame,
    row: Option<&ScalarRow>,
    shape: Option<(Shape, &[ContactSite])>,
) -> Vec<String> {
    let mut out = vec![format!(
        "{scene}   t = {} s   step {}",
        fixed(frame.time),
        frame.step
    )];
    if let Some(row) = row {
        use Quantity::*;
        if let Some(e) = row.energies() {
            let el = e.elastic;
            out.push(format!(
                "energy (g cm²/s²): bend {}  twist {}  shear {}  stretch {}",
                num(el.bend),
                num(el.twist),
                num(el.shear),
                num(el.stretch)
            ));
            out.push(match e.kinetic {
                Some(k) => format!(
                    "total {} g cm²/s²  (fluid kinetic {} g cm²/s²)",
                    num(e.total()),
                    num(k)
                ),
                None => format!("total {} g cm²/s²", num(e.total())),
            });
        }
        let mut topo = Vec::new();
        for (q, label) in [(Twist, "Tw"), (Writhe, "Wr"), (Linking, "Lk")] {
            if let Some(v) = row.get(q) {
                topo.push(format!("{label} {v:.3} turns"));
            }
        }
        if !topo.is_empty() {
            out.push(topo.join("  "));
        }
    }
    if let Some((s, contacts)) = shape {
        // The contact sites on lines of their own, three to a line, so
        // that a plectoneme's caption fits the picture.
        out.push(format!("shape: {s}"));
        let sites = site_labels(contacts);
        for (k, three) in sites.chunks(3).enumerate() {
            out.push(if k == 0 {
                format!(
                    "{} at points {}",
                    count_sites(sites.len()),
                    three.join(", ")
                )
            } else {
                format!("  {}", three.join(", "))
            });
        }
    }
    out
}

/// `t` with as many decimals as it needs, at most four (`3`, `1.82`,
/// `0.0125`).
fn fixed(t: f64) -> String {
    let s = format!("{t:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// A number with four significant digits, in plain notation from 1e-3 to
/// 1e5 (`2.981`, `0.4365`, `12.57`) and in scientific notation beyond
/// (`3.16e-6`).
pub fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".to_string();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

fn rgbf(c: Rgb) -> [f32; 3] {
    [
        c[0] as f32 / 255.0,
        c[1] as f32 / 255.0,
        c[2] as f32 / 255.0,
    ]
}

/// Screen point: `(x, y)` in canvas pixels and depth in `z`.
fn cam_pt(cam: &Camera, p: DVec3) -> DVec3 {
    let (x, y) = cam.project(p);
    DVec3::new(x, y, cam.depth(p))
}

/// Per-point tangents and material directions.
struct RodFrames {
    /// Unit tangents.
    t: Vec<DVec3>,
    /// D1 projected normal to the tangent, unit (zero-filled if no triads).
    d1: Vec<DVec3>,
    /// Whether `d1` comes from the triads.
    has_d1: bool,
    /// A smooth (parallel-transported) normal for the tube rings.
    n: Vec<DVec3>,
}

impl RodFrames {
    fn new(frame: &GeometryFrame) -> Self {
        let p = &frame.positions;
        let m = p.len();
        let triad_d3 = |k: usize| frame.triads.get(k).map(|d| d.z_axis).unwrap_or(DVec3::Z);
        let t: Vec<DVec3> = (0..m)
            .map(|k| {
                let d = match (k, m) {
                    (_, 0 | 1) => DVec3::ZERO,
                    (0, _) => p[1] - p[0],
                    (k, m) if k == m - 1 => p[m - 1] - p[m - 2],
                    (k, _) => p[k + 1] - p[k - 1],
                };
                d.try_normalize()
                    .or_else(|| triad_d3(k).try_normalize())
                    .unwrap_or(DVec3::Z)
            })
            .collect();
        let has_d1 = frame.triads.len() == m && m > 0;
        let d1: Vec<DVec3> = (0..m)
            .map(|k| {
                if !has_d1 {
                    return DVec3::ZERO;
                }
                let a = frame.triads[k].x_axis;
                (a - t[k] * t[k].dot(a))
                    .try_normalize()
                    .unwrap_or_else(|| t[k].any_orthonormal_vector())
            })
            .collect();
        let mut n = Vec::with_capacity(m);
        for k in 0..m {
            let prev = if k == 0 {
                if has_d1 {
                    d1[0]
                } else {
                    t[0].any_orthonormal_vector()
                }
            } else {
                n[k - 1]
            };
            let v = (prev - t[k] * t[k].dot(prev))
                .try_normalize()
                .unwrap_or_else(|| t[k].any_orthonormal_vector());
            n.push(v);
        }
        RodFrames { t, d1, has_d1, n }
    }
}

fn draw_tube(
    pen: &mut Pen,
    pos: &[DVec3],
    g: &RodFrames,
    r: f64,
    style: &RenderStyle,
    colors: Option<&[f64]>,
) {
    let (canvas, cam, shader) = (&mut *pen.canvas, pen.cam, pen.shader);
    let m = pos.len();
    let sides = style.tube_sides.max(3);
    let ring = |k: usize, j: usize| {
        let th = TAU * j as f64 / sides as f64;
        let b = g.t[k].cross(g.n[k]);
        th.cos() * g.n[k] + th.sin() * b
    };
    let plain = rgbf(style.tube_color);
    let shade = |n: DVec3, s: f64| match colors {
        Some(_) => shader.lit(rgbf(colormap(s)), n),
        None => shader.lit(plain, n),
    };
    let s_at = |k: usize| colors.and_then(|c| c.get(k).copied()).unwrap_or(0.0);
    for k in 0..m - 1 {
        for j in 0..sides {
            let j1 = (j + 1) % sides;
            let (a0, a1, b0, b1) = (ring(k, j), ring(k, j1), ring(k + 1, j), ring(k + 1, j1));
            let mut v = band_quad(cam, (pos[k], pos[k + 1]), r, (a0, a1), (b0, b1));
            for (i, vk) in [k, k, k + 1, k + 1].into_iter().enumerate() {
                v[i].s = s_at(vk);
            }
            canvas.quad(v, &shade);
        }
    }
    // End caps (a closed rod's drawn frame ends where it starts: none).
    if (pos[0] - pos[m - 1]).length() < 1e-12 {
        return;
    }
    for (k, sign) in [(0usize, -1.0), (m - 1, 1.0)] {
        let normal = sign * g.t[k];
        let at = |x: DVec3| Vtx {
            p: cam_pt(cam, x),
            n: normal,
            s: s_at(k),
        };
        let c = at(pos[k]);
        for j in 0..sides {
            let (a, b) = (ring(k, j), ring(k, (j + 1) % sides));
            canvas.triangle([c, at(pos[k] + r * a), at(pos[k] + r * b)], &shade);
        }
    }
}

/// The quad of a band around the segment `ends.0 → ends.1` at distance `r`:
/// from directions `a.0`, `a.1` at the first end to `b.1`, `b.0` at the
/// second, each vertex lit by its own direction.
fn band_quad(
    cam: &Camera,
    ends: (DVec3, DVec3),
    r: f64,
    a: (DVec3, DVec3),
    b: (DVec3, DVec3),
) -> [Vtx; 4] {
    let v = |c: DVec3, d: DVec3| Vtx {
        p: cam_pt(cam, c + r * d),
        n: d,
        s: 0.0,
    };
    [
        v(ends.0, a.0),
        v(ends.0, a.1),
        v(ends.1, b.1),
        v(ends.1, b.0),
    ]
}

/// A band just outside the tube surface (at distance `rr`) centred on the
/// twist line `X + r D1`, reaching `half` radians round the tube to either
/// side: the twist line itself (narrow) and the ribbon (wide). Along each
/// segment D1 turns by the segment's twist angle about the segment; the band
/// follows it in pieces of at most 0.15 rad, so a rod twisted by more than
/// the band's width per segment still gets a continuous helix. It is depth
/// tested like the tube.
fn draw_band(pen: &mut Pen, pos: &[DVec3], g: &RodFrames, rr: f64, half: f64, col: [f32; 3]) {
    let (canvas, cam, shader) = (&mut *pen.canvas, pen.cam, pen.shader);
    // Pieces of at most 0.3 rad round the tube, so the band hugs it.
    let across = ((2.0 * half / 0.3).ceil() as usize).max(2);
    for k in 0..pos.len() - 1 {
        let Some(t) = (pos[k + 1] - pos[k]).try_normalize() else {
            continue;
        };
        let perp = |d: DVec3| (d - t * t.dot(d)).try_normalize();
        let (Some(e1), Some(b1)) = (perp(g.d1[k]), perp(g.d1[k + 1])) else {
            continue;
        };
        let e2 = t.cross(e1);
        let turn = b1.dot(e2).atan2(b1.dot(e1));
        let along = ((turn.abs() / 0.15).ceil() as usize).max(1);
        let at = |f: f64, a: f64| {
            let th = f * turn + a;
            (pos[k].lerp(pos[k + 1], f), th.cos() * e1 + th.sin() * e2)
        };
        for i in 0..along {
            let (f0, f1) = (i as f64 / along as f64, (i + 1) as f64 / along as f64);
            for j in 0..across {
                let a0 = -half + 2.0 * half * j as f64 / across as f64;
                let a1 = -half + 2.0 * half * (j + 1) as f64 / across as f64;
                let v = |(c, d): (DVec3, DVec3)| Vtx {
                    p: cam_pt(cam, c + rr * d),
                    n: d,
                    s: 0.0,
                };
                let q = [v(at(f0, a0)), v(at(f0, a1)), v(at(f1, a1)), v(at(f1, a0))];
                canvas.quad(q, &|n, _| shader.lit(col, n));
            }
        }
    }
}

/// Triads: at each shown point `k`, the arrows `D1`, `D2`, `D3` of length
/// `L = triad_length · r` from the point of the tube's surface that faces
/// the viewer (`X_k + 1.15 r v`, `v` the direction to the viewer normal to
/// the tangent), which projects onto the centerline. The arrows stand in
/// front of their tube, one pointing away from the viewer drawn over it,
/// and are depth tested against the rest of the rod. A dark edge keeps
/// each readable on the tube and on the background.
fn draw_triads(pen: &mut Pen, frame: &GeometryFrame, g: &RodFrames, style: &RenderStyle, ss: u32) {
    let (canvas, cam) = (&mut *pen.canvas, pen.cam);
    let r = style.tube_radius.max(1e-6);
    let len = style.triad_length.max(0.0) * r;
    let len_px = len * cam.scale / ss as f64;
    let width = (len_px / 20.0).clamp(2.0, 4.0) * ss as f64;
    let head = (0.2 * len_px).clamp(6.0, 16.0) * ss as f64;
    let edge = 1.0 * ss as f64;
    let arrows: Vec<(DVec3, DVec3, Rgb)> = style
        .triad_indices(frame.positions.len())
        .into_iter()
        .flat_map(|k| {
            let t = g.t[k];
            let v = (cam.toward - t * t.dot(cam.toward))
                .try_normalize()
                .unwrap_or_else(|| t.any_orthonormal_vector());
            let hub = frame.positions[k] + 1.15 * r * v;
            let d = frame.triads[k];
            [
                (d.x_axis, D1_COLOR),
                (d.y_axis, D2_COLOR),
                (d.z_axis, D3_COLOR),
            ]
            .map(|(axis, col)| (hub, hub + len * axis, col))
        })
        .collect();
    // Edges first, so no edge covers another arrow's colour.
    for pass in [true, false] {
        for (a, b, col) in &arrows {
            let (pa, pb) = (cam_pt(cam, *a), cam_pt(cam, *b));
            let (w, extra, c) = if pass {
                (width + 2.0 * edge, edge, rgbf(ARROW_EDGE))
            } else {
                (width, 0.0, rgbf(*col))
            };
            // An arrow pointing away from the camera would go into its own
            // tube and vanish there: it is drawn over its tube (its depth
            // raised by 1.9 r, less than the 3 r by which a strand in
            // contact stands nearer), so every director shows.
            let away = (*b - *a).dot(cam.toward) < 0.0;
            let bias = if away { 1.9 * r } else { 0.02 * r };
            canvas.arrow(pa, pb, w, head, extra, c, bias);
        }
    }
}

/// Rings round both points of each contact site, a dashed line between
/// them and the label `points i-j` beside the site, drawn over the
/// picture (a site is marked even where a strand hides it).
fn draw_contacts(
    img: &mut Image,
    cam: &Camera,
    frame: &GeometryFrame,
    style: &RenderStyle,
    contacts: &[ContactSite],
) {
    let m = frame.positions.len();
    let ring = (1.6 * style.tube_radius * cam.scale).max(6.0);
    for c in contacts {
        if c.first >= m || c.second >= m {
            continue;
        }
        let a = cam.project(frame.positions[c.first]);
        let b = cam.project(frame.positions[c.second]);
        for p in [a, b] {
            draw_ring(img, p, ring, 2.5, CONTACT_MARK_COLOR);
        }
        img.draw_polyline(&[a, b], 2.0, CONTACT_MARK_COLOR, Some((5.0, 4.0)), None);
        let label = format!("points {}-{}", c.first, c.second);
        let (mx, my) = (0.5 * (a.0 + b.0), 0.5 * (a.1 + b.1));
        let (x, y) = (mx + ring + 4.0, my - ring - CAPTION_PX);
        let w = label_width(&label, CAPTION_PX);
        img.fill_rect(
            x as i64 - 3,
            y as i64 - 1,
            w as i64 + 6,
            CAPTION_PX as i64 + 3,
            style.background,
            0.8,
        );
        img.draw_label(x, y, &label, CAPTION_PX, CONTACT_MARK_COLOR);
    }
}

/// An anti-aliased circle outline of radius `r` px and stroke `w` px.
fn draw_ring(img: &mut Image, c: (f64, f64), r: f64, w: f64, col: Rgb) {
    let n = ((TAU * r / 3.0).ceil() as usize).max(12);
    let pts: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let a = TAU * i as f64 / n as f64;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect();
    img.draw_polyline(&pts, w, col, None, None);
}

/// The colour scale: a vertical bar at the right edge below the caption,
/// the field's title and unit above it, its range's ends and middle beside
/// it.
fn draw_color_bar(
    img: &mut Image,
    by: ColorBy,
    (lo, hi): (f64, f64),
    top: u32,
    style: &RenderStyle,
) {
    let (w, h) = (img.width() as f64, img.height() as f64);
    let px = 14.0;
    let title = by.title();
    let unit = format!("({})", by.unit());
    let labels = [hi, 0.5 * (lo + hi), lo].map(|v| match by.unit() {
        "dimensionless" => num(v),
        u => format!("{} {u}", num(v)),
    });
    let label_w = labels
        .iter()
        .map(|l| label_width(l, px))
        .fold(0.0, f64::max);
    let bar_w = 14.0;
    let x1 = w - 10.0;
    let x0 = x1 - bar_w;
    let y0 = top as f64 + 2.0 * px + 18.0;
    let y1 = (y0 + 0.4 * h).min(h - 20.0);
    if y1 - y0 < 20.0 {
        return;
    }
    let text_w = label_width(title, px)
        .max(label_width(&unit, px))
        .max(label_w + bar_w + 6.0);
    img.fill_rect(
        (x1 - text_w - 8.0) as i64,
        (y0 - 2.0 * px - 14.0) as i64,
        (text_w + 14.0) as i64,
        (y1 - y0 + 2.0 * px + 26.0) as i64,
        style.background,
        0.8,
    );
    img.draw_label(
        x1 - label_width(title, px),
        y0 - 2.0 * px - 10.0,
        title,
        px,
        style.text_color,
    );
    img.draw_label(
        x1 - label_width(&unit, px),
        y0 - px - 8.0,
        &unit,
        px,
        style.text_color,
    );
    for y in y0 as i64..y1 as i64 {
        let t = 1.0 - (y as f64 + 0.5 - y0) / (y1 - y0);
        img.fill_rect(x0 as i64, y, bar_w as i64, 1, colormap(t), 1.0);
    }
    img.stroke_rect(
        x0 as i64 - 1,
        y0 as i64 - 1,
        bar_w as i64 + 2,
        (y1 - y0) as i64 + 2,
        style.text_color,
    );
    for (label, y) in labels.iter().zip([y0, 0.5 * (y0 + y1), y1]) {
        let lw = label_width(label, px);
        img.draw_segment((x0 - 4.0, y), (x0, y), 1.0, style.text_color, None);
        img.draw_label(x0 - 6.0 - lw, y - 0.5 * px, label, px, style.text_color);
    }
}

/// A small x/y/z axis indicator in the bottom-left corner.
fn draw_gizmo(img: &mut Image, cam: &Camera) {
    let len = (img.width().min(img.height()) as f64 * 0.06).clamp(12.0, 40.0);
    let o = (len + 12.0, img.height() as f64 - len - 12.0);
    let mut axes = [
        (DVec3::X, [200, 60, 60], "x"),
        (DVec3::Y, [60, 150, 60], "y"),
        (DVec3::Z, [60, 90, 200], "z"),
    ];
    // Farthest first so nearer axes are drawn on top.
    axes.sort_by(|a, b| a.0.dot(cam.toward).total_cmp(&b.0.dot(cam.toward)));
    for (a, col, name) in axes {
        let e = (o.0 + len * a.dot(cam.right), o.1 - len * a.dot(cam.up));
        img.draw_segment(o, e, 1.5, col, None);
        let (lx, ly) = (
            o.0 + 1.35 * len * a.dot(cam.right),
            o.1 - 1.35 * len * a.dot(cam.up),
        );
        img.draw_label(lx - 4.0, ly - 7.0, name, 13.0, col);
    }
}

fn draw_caption(img: &mut Image, caption: &[String], style: &RenderStyle) {
    if caption.is_empty() {
        return;
    }
    let w = caption
        .iter()
        .map(|l| label_width(l, CAPTION_PX))
        .fold(0.0, f64::max);
    img.fill_rect(
        0,
        0,
        w.ceil() as i64 + 14,
        caption_height(caption.len()) as i64,
        style.background,
        0.75,
    );
    for (i, line) in caption.iter().enumerate() {
        img.draw_label(
            7.0,
            5.0 + i as f64 * CAPTION_LINE,
            line,
            CAPTION_PX,
            style.text_color,
        );
    }
}

/// Ambient + Lambert + a little Blinn–Phong, two-sided, light from the
/// upper left, in front.
struct Shader {
    toward: DVec3,
    light: DVec3,
    half: DVec3,
}

impl Shader {
    fn new(cam: &Camera) -> Self {
        let light = (-0.45 * cam.right + 0.55 * cam.up + 0.70 * cam.toward).normalize();
        let half = (light + cam.toward).normalize();
        Shader {
            toward: cam.toward,
            light,
            half,
        }
    }

    fn lit(&self, base: [f32; 3], n: DVec3) -> [f32; 3] {
        let n = n.try_normalize().unwrap_or(self.toward);
        let n = if n.dot(self.toward) < 0.0 { -n } else { n };
        let diff = n.dot(self.light).max(0.0) as f32;
        let spec = 0.25 * n.dot(self.half).max(0.0).powi(40) as f32;
        let k = 0.35 + 0.65 * diff;
        [
            (base[0] * k + spec).min(1.0),
            (base[1] * k + spec).min(1.0),
            (base[2] * k + spec).min(1.0),
        ]
    }
}

/// A vertex in screen space (`p.z` = depth) with a normal and a scalar.
#[derive(Clone, Copy, Debug)]
struct Vtx {
    p: DVec3,
    n: DVec3,
    s: f64,
}

/// Colour and depth buffers at supersampled resolution.
struct Canvas {
    w: usize,
    h: usize,
    color: Vec<[f32; 3]>,
    depth: Vec<f64>,
}

impl Canvas {
    fn new(w: usize, h: usize, bg: [f32; 3]) -> Self {
        Canvas {
            w,
            h,
            color: vec![bg; w * h],
            depth: vec![f64::NEG_INFINITY; w * h],
        }
    }

    fn quad(&mut self, v: [Vtx; 4], shade: &dyn Fn(DVec3, f64) -> [f32; 3]) {
        self.triangle([v[0], v[1], v[2]], shade);
        self.triangle([v[0], v[2], v[3]], shade);
    }

    /// Fills a triangle (either winding), interpolating depth, normal and
    /// scalar at pixel centres; a pixel is written if it is nearer than
    /// what the depth buffer holds.
    fn triangle(&mut self, v: [Vtx; 3], shade: &dyn Fn(DVec3, f64) -> [f32; 3]) {
        let [a, b, c] = [v[0].p, v[1].p, v[2].p];
        if !(a.is_finite() && b.is_finite() && c.is_finite()) {
            return;
        }
        let area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        if area.abs() < 1e-12 {
            return;
        }
        let x0 = a.x.min(b.x).min(c.x).floor().max(0.0) as i64;
        let x1 = (a.x.max(b.x).max(c.x).ceil() as i64).min(self.w as i64 - 1);
        let y0 = a.y.min(b.y).min(c.y).floor().max(0.0) as i64;
        let y1 = (a.y.max(b.y).max(c.y).ceil() as i64).min(self.h as i64 - 1);
        let inv = 1.0 / area;
        let eps = -1e-9;
        for y in y0..=y1 {
            let py = y as f64 + 0.5;
            for x in x0..=x1 {
                let px = x as f64 + 0.5;
                let w0 = ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px)) * inv;
                let w1 = ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px)) * inv;
                let w2 = 1.0 - w0 - w1;
                if w0 < eps || w1 < eps || w2 < eps {
                    continue;
                }
                let z = w0 * a.z + w1 * b.z + w2 * c.z;
                let i = y as usize * self.w + x as usize;
                if z <= self.depth[i] {
                    continue;
                }
                let n = w0 * v[0].n + w1 * v[1].n + w2 * v[2].n;
                let s = w0 * v[0].s + w1 * v[1].s + w2 * v[2].s;
                self.depth[i] = z;
                self.color[i] = shade(n, s);
            }
        }
    }

    /// A depth-tested line of `width` px between screen points.
    fn line(&mut self, a: DVec3, b: DVec3, width: f64, col: [f32; 3]) {
        self.stroke(a, b, width, col, 0.0, true);
    }

    /// A line of `width` px from `a` to `b`, each pixel depth tested with
    /// its depth raised by `bias`; with `write_depth` it also writes the
    /// depth (without, what is drawn later is not hidden by it).
    fn stroke(
        &mut self,
        a: DVec3,
        b: DVec3,
        width: f64,
        col: [f32; 3],
        bias: f64,
        write_depth: bool,
    ) {
        if !(a.is_finite() && b.is_finite()) {
            return;
        }
        let len = ((b.x - a.x).powi(2) + (b.y - a.y).powi(2)).sqrt();
        let n = (len / 0.5).ceil().clamp(1.0, 1e5) as usize;
        let half = 0.5 * width;
        let reach = half.ceil() as i64;
        for s in 0..=n {
            let t = s as f64 / n as f64;
            let p = a + t * (b - a);
            if p.x < -half
                || p.y < -half
                || p.x > self.w as f64 + half
                || p.y > self.h as f64 + half
            {
                continue;
            }
            let (cx, cy) = (p.x.floor() as i64, p.y.floor() as i64);
            for y in cy - reach..=cy + reach {
                for x in cx - reach..=cx + reach {
                    if x < 0 || y < 0 || x >= self.w as i64 || y >= self.h as i64 {
                        continue;
                    }
                    let (dx, dy) = (x as f64 + 0.5 - p.x, y as f64 + 0.5 - p.y);
                    if dx * dx + dy * dy > half * half + 0.25 {
                        continue;
                    }
                    let i = y as usize * self.w + x as usize;
                    let z = p.z + bias;
                    if z > self.depth[i] {
                        if write_depth {
                            self.depth[i] = z;
                        }
                        self.color[i] = col;
                    }
                }
            }
        }
    }

    /// An arrow from `a` to `b` (screen points): a shaft of `width` px and
    /// a triangular head `head` px long (and wide), both grown by `grow`
    /// px on every side (for an edge drawn under the arrow), depth tested
    /// with depth raised by `bias`. The head never exceeds 0.6 of the arrow.
    #[allow(clippy::too_many_arguments)]
    fn arrow(
        &mut self,
        a: DVec3,
        b: DVec3,
        width: f64,
        head: f64,
        grow: f64,
        col: [f32; 3],
        bias: f64,
    ) {
        let d = DVec3::new(b.x - a.x, b.y - a.y, 0.0);
        let len = d.length();
        if !(len.is_finite() && len > 1e-9) {
            return;
        }
        let u = d / len;
        let perp = DVec3::new(-u.y, u.x, 0.0);
        let h = head.min(0.6 * len);
        let neck = a + (b - a) * ((len - h) / len);
        // The edge pass leaves the depth alone, so the colour drawn next
        // covers it; the colour pass writes it.
        let write = grow == 0.0;
        self.stroke(a - u * grow, neck, width, col, bias, write);
        let half = 0.5 * h + grow;
        let tip = b + u * (1.6 * grow);
        let base = neck - u * grow;
        let v = |p: DVec3| Vtx {
            p,
            n: DVec3::Z,
            s: 0.0,
        };
        let tri = [v(tip), v(base + perp * half), v(base - perp * half)];
        self.flat_triangle(tri, col, bias, write);
    }

    /// A triangle of one colour, depth tested with its depth raised by
    /// `bias` (see [`Canvas::stroke`] for `write_depth`).
    fn flat_triangle(&mut self, v: [Vtx; 3], col: [f32; 3], bias: f64, write_depth: bool) {
        let [a, b, c] = [v[0].p, v[1].p, v[2].p];
        if !(a.is_finite() && b.is_finite() && c.is_finite()) {
            return;
        }
        let area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
        if area.abs() < 1e-12 {
            return;
        }
        let x0 = a.x.min(b.x).min(c.x).floor().max(0.0) as i64;
        let x1 = (a.x.max(b.x).max(c.x).ceil() as i64).min(self.w as i64 - 1);
        let y0 = a.y.min(b.y).min(c.y).floor().max(0.0) as i64;
        let y1 = (a.y.max(b.y).max(c.y).ceil() as i64).min(self.h as i64 - 1);
        let inv = 1.0 / area;
        for y in y0..=y1 {
            let py = y as f64 + 0.5;
            for x in x0..=x1 {
                let px = x as f64 + 0.5;
                let w0 = ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px)) * inv;
                let w1 = ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px)) * inv;
                let w2 = 1.0 - w0 - w1;
                if w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9 {
                    continue;
                }
                let z = w0 * a.z + w1 * b.z + w2 * c.z + bias;
                let i = y as usize * self.w + x as usize;
                if z > self.depth[i] {
                    if write_depth {
                        self.depth[i] = z;
                    }
                    self.color[i] = col;
                }
            }
        }
    }

    /// Box-filters `k × k` blocks into an RGB8 image.
    fn downsample(&self, k: u32) -> Image {
        let k = k as usize;
        let (w, h) = (self.w / k, self.h / k);
        let mut data = Vec::with_capacity(3 * w * h);
        let norm = 1.0 / (k * k) as f32;
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0.0f32; 3];
                for dy in 0..k {
                    for dx in 0..k {
                        let c = self.color[(y * k + dy) * self.w + x * k + dx];
                        acc[0] += c[0];
                        acc[1] += c[1];
                        acc[2] += c[2];
                    }
                }
                for a in acc {
                    data.push((a * norm * 255.0).round().clamp(0.0, 255.0) as u8);
                }
            }
        }
        Image::from_rgb(w as u32, h as u32, data)
            .unwrap_or_else(|| Image::new(w as u32, h as u32, [0; 3]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;

    fn straight(n: usize) -> GeometryFrame {
        GeometryFrame {
            step: 0,
            time: 0.0,
            positions: (0..n)
                .map(|k| DVec3::new(0.0, 0.0, k as f64 * 0.1))
                .collect(),
            triads: vec![DMat3::IDENTITY; n],
            strains: vec![],
        }
    }

    #[test]
    fn nearer_triangle_wins() {
        let mut c = Canvas::new(10, 10, [1.0; 3]);
        let t = |z: f64| {
            [
                Vtx {
                    p: DVec3::new(0.0, 0.0, z),
                    n: DVec3::Z,
                    s: 0.0,
                },
                Vtx {
                    p: DVec3::new(10.0, 0.0, z),
                    n: DVec3::Z,
                    s: 0.0,
                },
                Vtx {
                    p: DVec3::new(0.0, 10.0, z),
                    n: DVec3::Z,
                    s: 0.0,
                },
            ]
        };
        c.triangle(t(1.0), &|_, _| [1.0, 0.0, 0.0]);
        c.triangle(t(0.5), &|_, _| [0.0, 1.0, 0.0]);
        assert_eq!(c.color[2 * 10 + 2], [1.0, 0.0, 0.0]);
        c.triangle(t(2.0), &|_, _| [0.0, 0.0, 1.0]);
        assert_eq!(c.color[2 * 10 + 2], [0.0, 0.0, 1.0]);
        // Outside the triangle: background.
        assert_eq!(c.color[9 * 10 + 9], [1.0; 3]);
    }

    #[test]
    fn degenerate_frames_do_not_panic() {
        let v = View {
            width: 40,
            height: 30,
            ..View::default()
        };
        let s = RenderStyle {
            triads: true,
            ribbon: true,
            box_side: Some(1.0),
            color_by: ColorBy::Strain,
            spacing: 0.1,
            ..RenderStyle::default()
        };
        for n in [0, 1, 2] {
            let img = render_frame(&straight(n), &v, &s, &["x".to_string()]);
            assert_eq!((img.width(), img.height()), (40, 30));
        }
        let mut f = straight(5);
        f.triads.clear();
        f.positions[2] = DVec3::splat(f64::NAN);
        let img = render_frame(&f, &v, &s, &[]);
        assert_eq!(img.width(), 40);
        let site = ContactSite {
            first: 1,
            second: 40,
            distance: 0.1,
        };
        let cam = Camera::for_frame(&straight(5), &v, &s, 0);
        let img = render_marked(&straight(5), &cam, &s, &[], &[site]);
        assert_eq!(img.width(), 40);
    }

    #[test]
    fn triads_are_shown_every_few_points_or_in_a_window() {
        let s = RenderStyle {
            triads: true,
            ..RenderStyle::default()
        };
        assert_eq!(s.triad_indices(120).len(), 24);
        assert_eq!(s.triad_indices(10), (0..10).collect::<Vec<_>>());
        let w = RenderStyle {
            triad_points: Some((55, 65)),
            ..s.clone()
        };
        assert_eq!(w.triad_indices(120), (55..=65).collect::<Vec<_>>());
        let w = RenderStyle {
            triad_every: 2,
            ..w
        };
        assert_eq!(
            w.triad_indices(120),
            (55..=65).step_by(2).collect::<Vec<_>>()
        );
        assert!(RenderStyle::default().triad_indices(120).is_empty());
    }

    #[test]
    fn numbers_keep_four_digits_and_times_their_decimals() {
        assert_eq!(num(2.98123), "2.981");
        assert_eq!(num(0.436512), "0.4365");
        assert_eq!(num(12.5663), "12.57");
        assert_eq!(num(3.16e-6), "3.16e-6");
        assert_eq!(num(0.0), "0");
        assert_eq!(fixed(3.0), "3");
        assert_eq!(fixed(1.82), "1.82");
        assert_eq!(fixed(0.0), "0");
    }

    #[test]
    fn caption_mentions_time_shape_and_contact_sites() {
        let f = straight(3);
        let lines = caption_lines("helix", &f, None, Some((Shape::Helix, &[])));
        assert!(lines[0].contains("helix") && lines[0].contains("t = 0 s"));
        assert_eq!(lines.last().unwrap(), "shape: helix");
        let site = |first, second| ContactSite {
            first,
            second,
            distance: 0.1,
        };
        let lines = caption_lines("loop", &f, None, Some((Shape::Loop, &[site(31, 68)])));
        assert_eq!(
            lines[lines.len() - 2..],
            ["shape: loop", "1 contact site at points 31-68"]
        );
        let sites = [site(1, 90), site(10, 80), site(20, 70), site(30, 60)];
        let lines = caption_lines("p", &f, None, Some((Shape::Plectoneme, &sites)));
        assert_eq!(
            lines[lines.len() - 3..],
            [
                "shape: plectoneme",
                "4 contact sites at points 1-90, 10-80, 20-70",
                "  30-60"
            ]
        );
    }

    #[test]
    fn caption_numbers_carry_units() {
        use crate::record::schema::Sample;
        use crate::record::{Energies, Streams};
        let sample = Sample {
            energies: Energies {
                elastic: crate::rod::ElasticEnergy {
                    bend: 2.98,
                    twist: 1.77,
                    shear: 0.44,
                    stretch: 0.32,
                },
                kinetic: Some(4.34),
            },
            diagnostics: crate::diagnostics::Diagnostics {
                twist: 11.0,
                writhe: Some(-1.18),
                ..Default::default()
            },
            dt: 0.02,
        };
        let row = ScalarRow::of(150, 3.0, &sample, &Streams::default(), false);
        let lines = caption_lines("loop", &straight(3), Some(&row), None);
        assert_eq!(
            lines[1],
            "energy (g cm²/s²): bend 2.980  twist 1.770  shear 0.4400  stretch 0.3200"
        );
        assert_eq!(
            lines[2],
            "total 9.850 g cm²/s²  (fluid kinetic 4.340 g cm²/s²)"
        );
        assert_eq!(lines[3], "Tw 11.000 turns  Wr -1.180 turns");
    }
}
