//! The rod picture: a z-buffered software rasterizer drawing the centerline
//! as a shaded tube with a twist stripe, ribbon, triads and the periodic box.
//!
//! Projection is orthographic (see [`Camera`]); every primitive is depth
//! tested per pixel, so a strand passing behind another is hidden by it.

use super::camera::{Camera, View};
use super::image::{text_width, Image, Rgb};
use crate::diagnostics::{count_sites, site_labels, ContactSite, Shape};
use crate::record::schema::{GeometryFrame, Quantity, ScalarRow};
use glam::DVec3;
use std::f64::consts::TAU;

/// What to draw and in which colours.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderStyle {
    /// Tube radius, cm (use the kernel width `c`).
    pub tube_radius: f64,
    /// Sides of the tube's cross-section polygon (at least 3).
    pub tube_sides: usize,
    /// Draw the twist line: a stripe on the tube surface at `X + r D1`.
    pub twist_line: bool,
    /// Draw the twist ribbon, the strip between `X` and `X + w D1`.
    pub ribbon: bool,
    /// Ribbon width `w`, cm; `None` for three tube radii.
    pub ribbon_width: Option<f64>,
    /// Draw triads (D1 red, D2 green, D3 blue).
    pub triads: bool,
    /// Triad arrow length, cm; `None` for four tube radii.
    pub triad_length: Option<f64>,
    /// Draw a triad at every this many points; 0 picks about 24 along the rod.
    pub triad_every: usize,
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
    /// Supersampling factor per axis for anti-aliasing (1 = off).
    pub supersample: u32,
}

impl Default for RenderStyle {
    fn default() -> Self {
        RenderStyle {
            tube_radius: 0.1,
            tube_sides: 12,
            twist_line: true,
            ribbon: false,
            ribbon_width: None,
            triads: false,
            triad_length: None,
            triad_every: 0,
            box_side: None,
            axes_gizmo: true,
            background: [255, 255, 255],
            tube_color: [90, 140, 210],
            stripe_color: [200, 30, 30],
            ribbon_color: [245, 170, 40],
            text_color: [20, 20, 20],
            supersample: 2,
        }
    }
}

/// Colour of the D1 triad arrow.
pub const D1_COLOR: Rgb = [220, 40, 40];
/// Colour of the D2 triad arrow.
pub const D2_COLOR: Rgb = [30, 160, 50];
/// Colour of the D3 triad arrow.
pub const D3_COLOR: Rgb = [40, 80, 230];
/// Colour of the box outline.
pub const BOX_COLOR: Rgb = [150, 150, 150];

impl Camera {
    /// The camera [`render_frame`] uses for `frame` with `caption_lines`
    /// lines of caption: it frames the bounding sphere of the rod points,
    /// padded by the tube radius, below the caption.
    pub fn for_frame(
        frame: &GeometryFrame,
        view: &View,
        style: &RenderStyle,
        caption_lines: usize,
    ) -> Self {
        let top = caption_height(caption_lines);
        Camera::fit_below(
            frame.positions.iter().copied(),
            style.tube_radius,
            view,
            top,
        )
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
        Camera::fit_below(pts, style.tube_radius, view, caption_height(caption_lines))
    }
}

/// Font scale of captions.
const CAPTION_SCALE: u32 = 2;

/// Height in px of a caption of `lines` lines (0 for none).
pub fn caption_height(lines: usize) -> u32 {
    if lines == 0 {
        0
    } else {
        (8 * CAPTION_SCALE + 4) * lines as u32 + 8
    }
}

/// Renders one rod state as seen from `view`, framed by
/// [`Camera::for_frame`] below the caption, with `caption` lines in the
/// top-left corner (8×8 font at scale 2).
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
    render_rods(&[(frame, style)], camera, caption)
}

/// Renders several rods into one depth-tested picture, each with its own
/// style (tube radius, colours, what to draw). Scene-wide settings
/// (background, box, gizmo, supersampling, caption colour) come from the
/// first rod's style; with no rods, [`RenderStyle::default`] is used.
pub fn render_rods(
    rods: &[(&GeometryFrame, &RenderStyle)],
    camera: &Camera,
    caption: &[String],
) -> Image {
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
    for (frame, style) in rods {
        let mut pen = Pen {
            canvas: &mut canvas,
            cam: &cam,
            shader: &shader,
        };
        draw_rod(&mut pen, frame, style, ss);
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
                        1.5 * ss as f64,
                        rgbf(BOX_COLOR),
                    );
                }
            }
        }
    }
    let mut img = canvas.downsample(ss);
    if scene.axes_gizmo {
        draw_gizmo(&mut img, camera);
    }
    draw_caption(&mut img, caption, scene);
    img
}

/// Where and how the rod is drawn: the canvas, its camera and its light.
struct Pen<'a> {
    canvas: &'a mut Canvas,
    cam: &'a Camera,
    shader: &'a Shader,
}

fn draw_rod(pen: &mut Pen, frame: &GeometryFrame, style: &RenderStyle, ss: u32) {
    let r = style.tube_radius.max(0.0);
    let pos = &frame.positions;
    let m = pos.len();
    let geom = RodFrames::new(frame);
    if m >= 2 && r > 0.0 {
        draw_tube(
            pen,
            pos,
            &geom,
            r,
            style.tube_sides.max(3),
            rgbf(style.tube_color),
        );
        if style.twist_line && geom.has_d1 {
            draw_stripe(pen, pos, &geom, r, rgbf(style.stripe_color));
        }
    }
    let (canvas, cam, shader) = (&mut *pen.canvas, pen.cam, pen.shader);
    if style.ribbon && geom.has_d1 && m >= 2 {
        let w = style.ribbon_width.unwrap_or(3.0 * r).max(0.0);
        let col = rgbf(style.ribbon_color);
        for k in 0..m - 1 {
            let q = |i: usize, s: f64| cam_pt(cam, pos[i] + s * geom.d1[i]);
            let (n0, n1) = (
                geom.t[k].cross(geom.d1[k]),
                geom.t[k + 1].cross(geom.d1[k + 1]),
            );
            let v = [
                Vtx {
                    p: q(k, 0.0),
                    n: n0,
                    s: 0.0,
                },
                Vtx {
                    p: q(k + 1, 0.0),
                    n: n1,
                    s: 0.0,
                },
                Vtx {
                    p: q(k + 1, w),
                    n: n1,
                    s: 0.0,
                },
                Vtx {
                    p: q(k, w),
                    n: n0,
                    s: 0.0,
                },
            ];
            canvas.quad(v, &|n, _| shader.lit(col, n));
        }
    }
    if style.triads && !frame.triads.is_empty() {
        let len = style.triad_length.unwrap_or(4.0 * r.max(1e-3));
        let every = if style.triad_every == 0 {
            (m / 24).max(1)
        } else {
            style.triad_every
        };
        let width = 2.0 * ss as f64;
        for k in (0..m.min(frame.triads.len())).step_by(every) {
            let d = frame.triads[k];
            for (axis, col) in [
                (d.x_axis, D1_COLOR),
                (d.y_axis, D2_COLOR),
                (d.z_axis, D3_COLOR),
            ] {
                let (a, b) = (cam_pt(cam, pos[k]), cam_pt(cam, pos[k] + len * axis));
                canvas.line(a, b, width, rgbf(col));
            }
        }
    }
}

/// Caption lines for a frame: scene name, time and step; energies and shape
/// when known. Each line fits an 800 px image at scale 2.
pub fn caption_lines(
    scene: &str,
    frame: &GeometryFrame,
    row: Option<&ScalarRow>,
    shape: Option<(Shape, &[ContactSite])>,
) -> Vec<String> {
    let mut out = vec![format!(
        "{scene}  t = {:.4} s  step {}",
        frame.time, frame.step
    )];
    if let Some(row) = row {
        use Quantity::*;
        if let Some(e) = row.energies() {
            let el = e.elastic;
            out.push(format!("bend {:.3e}  twist {:.3e}", el.bend, el.twist));
            out.push(format!(
                "shear {:.3e}  stretch {:.3e}",
                el.shear, el.stretch
            ));
            out.push(match e.kinetic {
                Some(k) => format!("total {:.4e}  kin {k:.2e}", e.total()),
                None => format!("total {:.4e}", e.total()),
            });
        }
        let mut topo = Vec::new();
        for (q, label) in [(Twist, "Tw"), (Writhe, "Wr"), (Linking, "Lk")] {
            if let Some(v) = row.get(q) {
                topo.push(format!("{label} {v:.3}"));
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

fn draw_tube(pen: &mut Pen, pos: &[DVec3], g: &RodFrames, r: f64, sides: usize, col: [f32; 3]) {
    let (canvas, cam, shader) = (&mut *pen.canvas, pen.cam, pen.shader);
    let m = pos.len();
    let ring = |k: usize, j: usize| {
        let th = TAU * j as f64 / sides as f64;
        let b = g.t[k].cross(g.n[k]);
        th.cos() * g.n[k] + th.sin() * b
    };
    let shade = |n: DVec3, _s: f64| shader.lit(col, n);
    for k in 0..m - 1 {
        for j in 0..sides {
            let j1 = (j + 1) % sides;
            let (a0, a1, b0, b1) = (ring(k, j), ring(k, j1), ring(k + 1, j), ring(k + 1, j1));
            let v = band_quad(cam, (pos[k], pos[k + 1]), r, (a0, a1), (b0, b1));
            canvas.quad(v, &shade);
        }
    }
    // End caps.
    for (k, sign) in [(0usize, -1.0), (m - 1, 1.0)] {
        let normal = sign * g.t[k];
        let at = |x: DVec3| Vtx {
            p: cam_pt(cam, x),
            n: normal,
            s: 0.0,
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

/// The twist line: a narrow band just outside the tube surface centred on
/// `X + r D1`, so it is depth tested like the tube.
fn draw_stripe(pen: &mut Pen, pos: &[DVec3], g: &RodFrames, r: f64, col: [f32; 3]) {
    let (canvas, cam, shader) = (&mut *pen.canvas, pen.cam, pen.shader);
    const HALF_ANGLE: f64 = 0.28; // rad: the stripe is about 0.56 r wide
    let rr = 1.03 * r;
    let dir = |k: usize, a: f64| {
        let b = g.t[k].cross(g.d1[k]);
        a.cos() * g.d1[k] + a.sin() * b
    };
    for k in 0..pos.len() - 1 {
        for (a0, a1) in [(-HALF_ANGLE, 0.0), (0.0, HALF_ANGLE)] {
            let (p0, p1, q0, q1) = (dir(k, a0), dir(k, a1), dir(k + 1, a0), dir(k + 1, a1));
            let v = band_quad(cam, (pos[k], pos[k + 1]), rr, (p0, p1), (q0, q1));
            canvas.quad(v, &|n, _| shader.lit(col, n));
        }
    }
}

/// A small x/y/z axis indicator in the bottom-left corner.
fn draw_gizmo(img: &mut Image, cam: &Camera) {
    let len = (img.width().min(img.height()) as f64 * 0.06).clamp(12.0, 40.0);
    let o = (len + 12.0, img.height() as f64 - len - 12.0);
    let mut axes = [
        (DVec3::X, D1_COLOR, "x"),
        (DVec3::Y, D2_COLOR, "y"),
        (DVec3::Z, D3_COLOR, "z"),
    ];
    // Farthest first so nearer axes are drawn on top.
    axes.sort_by(|a, b| a.0.dot(cam.toward).total_cmp(&b.0.dot(cam.toward)));
    for (a, col, name) in axes {
        let e = (o.0 + len * a.dot(cam.right), o.1 - len * a.dot(cam.up));
        img.draw_segment(o, e, 2.0, col, None);
        let (lx, ly) = (
            o.0 + 1.3 * len * a.dot(cam.right),
            o.1 - 1.3 * len * a.dot(cam.up),
        );
        img.draw_text(lx as i64 - 4, ly as i64 - 4, name, 1, col);
    }
}

fn draw_caption(img: &mut Image, caption: &[String], style: &RenderStyle) {
    if caption.is_empty() {
        return;
    }
    let scale = CAPTION_SCALE;
    let line_h = 8 * scale as i64 + 4;
    let w = caption
        .iter()
        .map(|l| text_width(l, scale))
        .max()
        .unwrap_or(0) as i64;
    img.fill_rect(
        0,
        0,
        w + 12,
        caption_height(caption.len()) as i64,
        style.background,
        0.75,
    );
    for (i, line) in caption.iter().enumerate() {
        img.draw_text(6, 6 + i as i64 * line_h, line, scale, style.text_color);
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
        let spec = 0.3 * n.dot(self.half).max(0.0).powi(40) as f32;
        let k = 0.3 + 0.7 * diff;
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
                    if p.z > self.depth[i] {
                        self.depth[i] = p.z;
                        self.color[i] = col;
                    }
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
    }

    #[test]
    fn caption_mentions_time_shape_and_contact_sites() {
        let f = straight(3);
        let lines = caption_lines("helix", &f, None, Some((Shape::Helix, &[])));
        assert!(lines[0].contains("helix") && lines[0].contains("t = 0.0000 s"));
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
}
