//! Rendering without a screen: rod frames to PNG/GIF and plots.
//!
//! Sample pictures are also written to `$CARGO_TARGET_TMPDIR/render-samples/`
//! for a human to look at.

use crate::common;

use common::decode_png;

use glam::{DMat3, DVec3};
use ibrod::diagnostics::Shape;
use ibrod::record::schema::{GeometryFrame, Sample, ScalarRow};
use ibrod::record::{Energies, Streams};
use ibrod::render::{
    caption_lines, plot_energy, plot_lines, render_frame, render_frame_with, render_rods,
    write_gif, Axes, Camera, Image, LegendPos, LineStyle, Marker, Plot, RenderError, RenderStyle,
    Rgb, Series, View, ViewPreset,
};
use ibrod::rod::ElasticEnergy;
use std::f64::consts::TAU;
use std::path::{Path, PathBuf};

fn samples_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("render-samples");
    std::fs::create_dir_all(&d).expect("create sample dir");
    d
}

fn frame_of(rod: &ibrod::rod::Rod) -> GeometryFrame {
    GeometryFrame {
        step: 0,
        time: 0.0,
        positions: rod.positions.clone(),
        triads: rod.triads.clone(),
        strains: vec![],
    }
}

/// A helix of radius `a` and pitch `p` (cm per turn) about z through
/// `centre`, with `n` points over `turns`, D3 the tangent and D1 the
/// principal normal (pointing to the axis).
fn helix(a: f64, p: f64, turns: f64, n: usize, centre: DVec3) -> GeometryFrame {
    let b = p / TAU;
    let s = (a * a + b * b).sqrt();
    let th_max = TAU * turns;
    let mut positions = Vec::new();
    let mut triads = Vec::new();
    for k in 0..n {
        let th = th_max * (k as f64 / (n - 1) as f64) - 0.5 * th_max;
        positions.push(centre + DVec3::new(a * th.cos(), a * th.sin(), b * th));
        let t = DVec3::new(-a * th.sin(), a * th.cos(), b) / s;
        let d1 = DVec3::new(-th.cos(), -th.sin(), 0.0);
        triads.push(DMat3::from_cols(d1, t.cross(d1), t));
    }
    GeometryFrame {
        step: 100,
        time: 0.25,
        positions,
        triads,
        strains: vec![],
    }
}

/// A straight tube from `a` to `b` with the identity-like triad (D3 along it).
fn segment(a: DVec3, b: DVec3, n: usize) -> GeometryFrame {
    let t = (b - a).normalize();
    let d1 = t.any_orthonormal_vector();
    let d = DMat3::from_cols(d1, t.cross(d1), t);
    GeometryFrame {
        step: 0,
        time: 0.0,
        positions: (0..n)
            .map(|k| a + (b - a) * (k as f64 / (n - 1) as f64))
            .collect(),
        triads: vec![d; n],
        strains: vec![],
    }
}

fn px(rgb: &[u8], width: u32, x: f64, y: f64) -> Rgb {
    let i = 3 * (y.floor() as usize * width as usize + x.floor() as usize);
    [rgb[i], rgb[i + 1], rgb[i + 2]]
}

fn plain_style(radius: f64) -> RenderStyle {
    RenderStyle {
        tube_radius: radius,
        axes_gizmo: false,
        ..RenderStyle::default()
    }
}

#[test]
fn straight_rod_png_has_tube_at_projected_points_and_background_elsewhere() {
    let rod = ibrod::rod::initial::perturbed_straight(6.0, 60, 0.0, DVec3::splat(5.0));
    let frame = frame_of(&rod);
    let view = View {
        preset: ViewPreset::Side,
        width: 200,
        height: 150,
        ..View::default()
    };
    let style = plain_style(0.2);
    let img = render_frame(&frame, &view, &style, &[]);
    let path = samples_dir().join("straight_side.png");
    img.write_png(&path).expect("write png");

    let (w, h, rgb) = decode_png(&path);
    assert_eq!((w, h), (200, 150));
    assert_eq!(rgb.as_slice(), img.as_rgb());
    let cam = Camera::for_frame(&frame, &view, &style, 0);
    for k in [2, 15, 30, 45, 57] {
        let (x, y) = cam.project(frame.positions[k]);
        assert!((0.0..200.0).contains(&x) && (0.0..150.0).contains(&y));
        let c = px(&rgb, w, x, y);
        assert_ne!(c, style.background, "point {k} at ({x:.1}, {y:.1})");
        assert!(
            c[2] as i32 > c[0] as i32 + 40,
            "point {k}: {c:?} is not tube blue"
        );
    }
    // Side view: the rod is vertical through the centre; left/right edges are empty.
    for (x, y) in [(5.0, 75.0), (195.0, 75.0), (60.0, 20.0), (140.0, 130.0)] {
        assert_eq!(px(&rgb, w, x, y), style.background, "({x}, {y})");
    }
}

#[test]
fn helix_pixels_follow_the_projection_in_every_preset() {
    let frame = helix(1.0, 1.5, 2.5, 120, DVec3::splat(5.0));
    let style = RenderStyle {
        box_side: Some(10.0),
        ..plain_style(0.15)
    };
    for preset in [ViewPreset::Side, ViewPreset::Top, ViewPreset::Iso] {
        let view = View {
            preset,
            width: 200,
            height: 150,
            ..View::default()
        };
        let img = render_frame(&frame, &view, &style, &[]);
        assert_eq!((img.width(), img.height()), (200, 150));
        let cam = Camera::for_frame(&frame, &view, &style, 0);
        for (k, p) in frame.positions.iter().enumerate().step_by(7) {
            let (x, y) = cam.project(*p);
            let c = img.pixel(x as i64, y as i64).expect("inside the image");
            assert_ne!(c, style.background, "{preset}: point {k}");
        }
        // Top view looks down the helix axis: the middle of the circle is empty.
        if preset == ViewPreset::Top {
            let (x, y) = cam.project(DVec3::splat(5.0));
            assert_eq!(img.pixel(x as i64, y as i64), Some(style.background));
        }
    }
}

#[test]
fn nearer_tube_wins_at_a_crossing_whatever_the_draw_order() {
    // Side view looks along +y: smaller y is nearer the viewer.
    let view = View {
        preset: ViewPreset::Side,
        width: 200,
        height: 150,
        ..View::default()
    };
    let red = RenderStyle {
        tube_color: [220, 30, 30],
        twist_line: false,
        ..plain_style(0.3)
    };
    let green = RenderStyle {
        tube_color: [30, 200, 30],
        twist_line: false,
        ..plain_style(0.3)
    };
    for (y_red, y_green) in [(-1.0, 1.0), (1.0, -1.0)] {
        let horizontal = segment(DVec3::new(2.0, y_red, 5.0), DVec3::new(8.0, y_red, 5.0), 30);
        let vertical = segment(
            DVec3::new(5.0, y_green, 2.0),
            DVec3::new(5.0, y_green, 8.0),
            30,
        );
        let cam = Camera::for_frames([&horizontal, &vertical], &view, &red, 0);
        let (x, y) = cam.project(DVec3::new(5.0, 0.0, 5.0));
        for order in [
            [(&horizontal, &red), (&vertical, &green)],
            [(&vertical, &green), (&horizontal, &red)],
        ] {
            let img = render_rods(&order, &cam, &[]);
            let c = img.pixel(x as i64, y as i64).expect("crossing inside");
            let red_wins = c[0] > c[1];
            assert_eq!(red_wins, y_red < y_green, "y_red {y_red}: colour {c:?}");
            // Away from the crossing both tubes are visible.
            let (hx, hy) = cam.project(DVec3::new(3.0, y_red, 5.0));
            let h = img.pixel(hx as i64, hy as i64).expect("inside");
            assert!(h[0] > h[1], "horizontal tube is red: {h:?}");
            let (vx, vy) = cam.project(DVec3::new(5.0, y_green, 3.0));
            let v = img.pixel(vx as i64, vy as i64).expect("inside");
            assert!(v[1] > v[0], "vertical tube is green: {v:?}");
        }
    }
}

#[test]
fn twist_line_is_on_the_d1_side_of_the_tube() {
    // Straight rod along z with D1 = +x, seen from the side (x to the right)
    // after turning the view 45° so the D1 side faces the viewer.
    let rod = ibrod::rod::initial::perturbed_straight(6.0, 60, 0.0, DVec3::splat(5.0));
    let frame = frame_of(&rod);
    let view = View {
        preset: ViewPreset::Side,
        azimuth_deg: Some(0.0),
        width: 200,
        height: 150,
        ..View::default()
    };
    // Azimuth 0: the camera is on +x, looking at the D1 side.
    let style = plain_style(0.4);
    let img = render_frame(&frame, &view, &style, &[]);
    let cam = Camera::for_frame(&frame, &view, &style, 0);
    let (x, y) = cam.project(frame.positions[30] + 0.4 * DVec3::X);
    let c = img.pixel(x as i64, y as i64).expect("inside");
    assert!(
        c[0] as i32 > c[2] as i32 + 60,
        "stripe colour expected, got {c:?}"
    );
    // Without the twist line the same pixel is tube-coloured.
    let img = render_frame(
        &frame,
        &view,
        &RenderStyle {
            twist_line: false,
            ..style.clone()
        },
        &[],
    );
    let c = img.pixel(x as i64, y as i64).expect("inside");
    assert!(c[2] > c[0], "tube colour expected, got {c:?}");
}

#[test]
fn caption_is_drawn_in_the_top_left() {
    let frame = helix(1.0, 1.5, 2.0, 80, DVec3::splat(5.0));
    let view = View {
        width: 400,
        height: 300,
        ..View::default()
    };
    let style = plain_style(0.1);
    let caption = vec!["helix  t = 0.25 s".to_string()];
    let with = render_frame(&frame, &view, &style, &caption);
    let without = render_frame(&frame, &view, &style, &[]);
    let dark = |img: &Image| {
        let mut n = 0;
        for y in 4..26 {
            for x in 4..300 {
                let c = img.pixel(x, y).expect("inside");
                if c.iter().all(|v| *v < 128) {
                    n += 1;
                }
            }
        }
        n
    };
    assert!(dark(&with) > 120, "caption text pixels: {}", dark(&with));
    assert_eq!(dark(&without), 0);
}

#[test]
fn gif_of_three_frames_decodes_to_three_frames() {
    let view = View {
        width: 120,
        height: 90,
        ..View::default()
    };
    let style = plain_style(0.15);
    let frames: Vec<GeometryFrame> = (0..3)
        .map(|i| helix(1.0, 1.0 + 0.5 * i as f64, 2.0, 60, DVec3::splat(5.0)))
        .collect();
    let cam = Camera::for_frames(&frames, &view, &style, 1);
    let path = samples_dir().join("three.gif");
    let images = frames
        .iter()
        .map(|f| render_frame_with(f, &cam, &style, &[format!("t={}", f.time)]));
    assert_eq!(write_gif(images, 10.0, &path).expect("write gif"), 3);

    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts
        .read_info(std::fs::File::open(&path).expect("open gif"))
        .expect("gif header");
    assert_eq!((dec.width(), dec.height()), (120, 90));
    let mut n = 0;
    while let Some(f) = dec.read_next_frame().expect("gif frame") {
        assert_eq!(f.delay, 10);
        n += 1;
    }
    assert_eq!(n, 3);
}

#[test]
fn gif_and_png_errors_name_the_path() {
    let bad = Path::new("/nonexistent-dir-for-ibrod/x.png");
    let err = Image::new(4, 4, [0; 3])
        .write_png(bad)
        .expect_err("no such dir");
    assert!(matches!(err, RenderError::Io { .. }));
    assert!(err.to_string().contains("nonexistent-dir-for-ibrod"));
    let empty: Vec<Image> = vec![];
    assert!(matches!(
        write_gif(empty, 10.0, samples_dir().join("empty.gif")),
        Err(RenderError::Invalid { .. })
    ));
    let mixed = vec![Image::new(4, 4, [0; 3]), Image::new(5, 4, [0; 3])];
    assert!(matches!(
        write_gif(mixed, 10.0, samples_dir().join("mixed.gif")),
        Err(RenderError::Invalid { .. })
    ));
}

/// Rows of the pixels in column `x` whose colour is near `c`.
fn rows_with(img: &Image, x: i64, c: Rgb) -> Vec<i64> {
    (0..img.height() as i64)
        .filter(|&y| {
            img.pixel(x, y).is_some_and(|p| {
                p.iter()
                    .zip(c)
                    .all(|(a, b)| (*a as i32 - b as i32).abs() < 40)
            })
        })
        .collect()
}

#[test]
fn plot_line_passes_through_the_expected_pixels() {
    let red = [220, 20, 20];
    let xs: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
    let series = vec![Series::new("y = x", xs.clone(), xs.clone()).color(red)];
    let axes = Axes {
        title: "linear".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        width: 400,
        height: 300,
        x_range: Some((0.0, 1.0)),
        y_range: Some((0.0, 1.0)),
        legend: LegendPos::Off,
        ..Axes::default()
    };
    let img = plot_lines(&series, &axes);
    assert_eq!((img.width(), img.height()), (400, 300));
    let plot = Plot::new(&series, &axes);
    for x in [0.2, 0.5, 0.8] {
        let (cx, cy) = plot.to_pixel(x, x).expect("in range");
        let rows = rows_with(&img, cx as i64, red);
        assert!(!rows.is_empty(), "no red in column {cx}");
        let mean = rows.iter().sum::<i64>() as f64 / rows.len() as f64;
        assert!(
            (mean - cy).abs() < 3.0,
            "x = {x}: line at row {mean}, expected {cy}"
        );
    }
    // Left of the area (tick labels) there is no red.
    assert!(rows_with(&img, (plot.area().x0 - 3.0) as i64, red).is_empty());

    // Log-log: y = x² is a straight line, y(10) = 100.
    let xs: Vec<f64> = (0..=30)
        .map(|i| 10f64.powf(-1.0 + i as f64 / 10.0))
        .collect();
    let ys: Vec<f64> = xs.iter().map(|x| x * x).collect();
    let series = vec![
        Series::new("x²", xs.clone(), ys)
            .color(red)
            .marker(Marker::Circle),
        Series::new("theory", xs.clone(), xs.iter().map(|x| 2.0 * x).collect()).dashed(),
    ];
    let axes = Axes {
        log_x: true,
        log_y: true,
        width: 400,
        height: 300,
        ..Axes::default()
    };
    let img = plot_lines(&series, &axes);
    let plot = Plot::new(&series, &axes);
    let (cx, cy) = plot.to_pixel(10.0, 100.0).expect("positive");
    let (ox, oy) = plot.to_pixel(1.0, 1.0).expect("positive");
    let (sx, sy) = (0.5 * (cx + ox), 0.5 * (cy + oy)); // x = √10: a straight line in log-log
    let rows = rows_with(&img, sx as i64, red);
    assert!(
        rows.iter().any(|r| (*r as f64 - sy).abs() < 4.0),
        "log-log line not at {sy}: {rows:?}"
    );
    assert_eq!(plot.to_pixel(-1.0, 1.0), None);
}

fn rows(n: usize) -> Vec<ScalarRow> {
    (0..n)
        .map(|i| {
            let t = i as f64 * 1e-3;
            let elastic = ElasticEnergy {
                bend: 2e-3 * (-t / 0.02).exp() + 1e-4,
                twist: 5e-3 * (-t / 0.01).exp() + 2e-4,
                shear: 1e-6 * (1.0 + (t * 300.0).sin().abs()),
                stretch: 3e-6,
            };
            let kinetic = Some(if i == 0 {
                0.0
            } else {
                1e-4 * (t / 0.01) * (-t / 0.01).exp()
            });
            let sample = Sample {
                energies: Energies { elastic, kinetic },
                ..Default::default()
            };
            ScalarRow::of(i as u64, t, &sample, &Streams::default(), false)
        })
        .collect()
}

#[test]
fn energy_plot_draws_the_total_curve() {
    let data = rows(80);
    for log in [false, true] {
        let img = plot_energy(&data, log, "energy");
        assert_eq!((img.width(), img.height()), (800, 600));
        img.write_png(samples_dir().join(if log { "energy_log.png" } else { "energy.png" }))
            .expect("write");
        // The total (black, thick) passes through its pixel at the middle time.
        let series = ibrod::render::energy_series(&data);
        let axes = Axes {
            log_y: log,
            x_label: "t (s)".into(),
            y_label: "energy (g cm²/s²)".into(),
            title: "energy".into(),
            ..Axes::default()
        };
        let plot = Plot::new(&series, &axes);
        let r = &data[40];
        let (x, y) = plot
            .to_pixel(r.time, r.energies().expect("energies").total())
            .expect("positive");
        let dark = rows_with(&img, x as i64, [0, 0, 0]);
        assert!(
            dark.iter().any(|d| (*d as f64 - y).abs() < 3.0),
            "log {log}: total not at row {y}: {dark:?}"
        );
    }
}

/// Writes pictures for a human to look at, and checks that each shows
/// something (a share of drawn pixels, shading).
#[test]
fn sample_pictures() {
    let dir = samples_dir();
    // A helix with triads, box and caption, iso view, 800×600.
    let frame = helix(1.0, 1.5, 2.5, 120, DVec3::splat(5.0));
    let style = RenderStyle {
        tube_radius: 0.15,
        triads: true,
        box_side: Some(10.0),
        ..RenderStyle::default()
    };
    let caption = caption_lines(
        "helix",
        &frame,
        Some(&rows(1)[0]),
        Some((Shape::Helix, &[])),
    );
    render_frame(&frame, &View::default(), &style, &caption)
        .write_png(dir.join("helix_iso.png"))
        .expect("write");
    // A loop whose strand passes in front of itself (self-contact).
    let n = 160;
    let positions: Vec<DVec3> = (0..n)
        .map(|k| {
            let s = TAU * k as f64 / (n - 1) as f64 - TAU / 2.0;
            DVec3::new(
                5.0 + 2.0 * s.sin(),
                5.0 + 0.25 * (s / 2.0).sin(),
                5.0 + 1.2 * (2.0 * s).sin() + 0.8 * s,
            )
        })
        .collect();
    let mut triads = Vec::new();
    for k in 0..n {
        let t = (positions[(k + 1).min(n - 1)] - positions[k.saturating_sub(1)]).normalize();
        let d1 = (DVec3::Y - t * t.y).normalize();
        let rot = DMat3::from_axis_angle(t, 0.25 * k as f64);
        let d1 = rot * d1;
        triads.push(DMat3::from_cols(d1, t.cross(d1), t));
    }
    let loop_frame = GeometryFrame {
        step: 0,
        time: 1.0,
        positions,
        triads,
        strains: vec![],
    };
    let style = RenderStyle {
        tube_radius: 0.2,
        ribbon: false,
        ..RenderStyle::default()
    };
    let view = View {
        preset: ViewPreset::Side,
        width: 800,
        height: 600,
        ..View::default()
    };
    render_frame(&loop_frame, &view, &style, &["loop, side view".to_string()])
        .write_png(dir.join("loop_side.png"))
        .expect("write");
    let style = RenderStyle {
        ribbon: true,
        twist_line: false,
        ..style
    };
    render_frame(
        &loop_frame,
        &View {
            elevation_deg: Some(30.0),
            ..view
        },
        &style,
        &["ribbon".to_string()],
    )
    .write_png(dir.join("loop_ribbon.png"))
    .expect("write");
    // A study plot: measured points vs a dashed theory curve, log-x.
    let mu: Vec<f64> = (0..8).map(|i| 10f64.powf(-2.0 + 0.5 * i as f64)).collect();
    let tc: Vec<f64> = mu
        .iter()
        .map(|m| 2.0 + 0.3 * m.log10() + 0.05 * (m * 7.0).sin())
        .collect();
    let theory: Vec<f64> = mu.iter().map(|m| 2.0 + 0.3 * m.log10()).collect();
    let series = vec![
        Series::new("simulation", mu.clone(), tc).scatter(Marker::Square),
        Series::new("theory", mu, theory)
            .line(LineStyle::Dashed)
            .color([0, 0, 0]),
    ];
    let axes = Axes {
        title: "critical twist τc vs μ".into(),
        x_label: "μ (g/(cm s))".into(),
        y_label: "τc (1/cm)".into(),
        log_x: true,
        ..Axes::default()
    };
    plot_lines(&series, &axes)
        .write_png(dir.join("study_logx.png"))
        .expect("write");
    // An 800×600 animation turning around the loop (one camera for all frames).
    let start = std::time::Instant::now();
    let views: Vec<View> = (0..4)
        .map(|i| View {
            azimuth_deg: Some(-90.0 + 30.0 * i as f64),
            ..view
        })
        .collect();
    let frames = views.iter().map(|v| {
        let cam = Camera::for_frame(&loop_frame, v, &style, 1);
        render_frame_with(
            &loop_frame,
            &cam,
            &style,
            &[format!("azimuth {:.0}", v.angles_deg().0)],
        )
    });
    assert_eq!(
        write_gif(frames, 4.0, dir.join("loop_turn.gif")).expect("gif"),
        4
    );
    eprintln!(
        "4 frames 800x600 rendered + GIF-encoded in {:?}",
        start.elapsed()
    );
    assert!(dir.join("loop_turn.gif").metadata().expect("written").len() > 1000);
    // Each picture shows something: the rod (or the plot's curves) covers
    // a fair share of it, in more than the background's colour.
    for f in [
        "helix_iso.png",
        "loop_side.png",
        "loop_ribbon.png",
        "study_logx.png",
    ] {
        let (w, h, rgb) = decode_png(&dir.join(f));
        let background = px(&rgb, w, (w - 1) as f64, (h - 1) as f64);
        let drawn = rgb.chunks(3).filter(|p| *p != background).count();
        let share = drawn as f64 / (w * h) as f64;
        assert!(
            share > 0.02,
            "{f}: {:.2} % of the pixels drawn",
            100.0 * share
        );
        let colours: std::collections::HashSet<&[u8]> = rgb.chunks(3).collect();
        assert!(
            colours.len() > 20,
            "{f}: {} colours (no shading)",
            colours.len()
        );
    }
}

#[test]
fn frames_rendered_from_recordings_made_here_put_the_rod_where_its_points_project() {
    use ibrod::run::{run_scene, RunOptions};
    let dir = common::tempdir();
    let scene = common::preset_with(
        "helix",
        &[
            "fluid.grid=16",
            "kernel.width=0.625",
            "rod.length=5",
            "rod.points=40",
            "record.every=5",
        ],
        &[],
    );
    for name in ["r.mcap", "r.rrd"] {
        let path = dir.path().join(name);
        let opts = RunOptions {
            steps: Some(12),
            outputs: vec![path.clone()],
            ..RunOptions::default()
        };
        run_scene(&scene, &opts, None).expect("run");
        let rec = ibrod::playback::read_recording(&path).expect("read back");
        let frame = rec.geometry.last().expect("a geometry frame");
        let view = View {
            preset: ViewPreset::Side,
            width: 160,
            height: 120,
            ..View::default()
        };
        let style = plain_style(0.3);
        let cam = Camera::for_frame(frame, &view, &style, 0);
        let img = ibrod::render::render_frame_with(frame, &cam, &style, &[]);
        let png = dir.path().join(format!("{name}.png"));
        img.write_png(&png).expect("write png");
        let (w, h, rgb) = decode_png(&png);
        assert_eq!((w, h), (160, 120), "{name}");
        for k in [3, 10, 20, 30, 36] {
            let (x, y) = cam.project(frame.positions[k]);
            assert_ne!(
                px(&rgb, w, x, y),
                style.background,
                "{name}: point {k} at ({x:.1}, {y:.1})"
            );
        }
        assert_eq!(
            px(&rgb, w, 2.0, 2.0),
            style.background,
            "{name}: a far corner is background"
        );
    }
}

#[test]
fn plot_runs_draws_one_line_per_recording_in_its_group_colour() {
    use ibrod::render::group_style;
    let dir = common::tempdir();
    let d = dir.path();
    let small = common::SMALL;
    for (mu, out) in [("0.01", "a.mcap"), ("0.1", "b.rrd")] {
        let mut args = vec!["run", "straight"];
        args.extend_from_slice(&small);
        let v = format!("fluid.viscosity={mu}");
        args.extend_from_slice(&["--set", &v, "--set", "rod.twist=2pi", "--steps", "6"]);
        args.extend_from_slice(&["--quiet", "--out", out]);
        common::ibrod_ok(d, &args);
    }
    let args = [
        "plot",
        "--runs",
        "a.mcap",
        "b.rrd",
        "--field",
        "energy/elastic",
        "-o",
        "p.png",
    ];
    common::ibrod_ok(d, &args);
    let (w, h, rgb) = decode_png(&d.join("p.png"));
    assert_eq!((w, h), (800, 600));
    // Each run's line is drawn in its own colour: the first and the second
    // group's.
    for k in 0..2 {
        let c = group_style(k).1;
        let n = rgb.chunks(3).filter(|p| p == &c).count();
        assert!(n > 50, "group {k}'s colour {c:?} on {n} pixels");
    }
    // An unknown stream is refused in one line naming the flag.
    let bad = common::ibrod(
        d,
        &["plot", "--runs", "a.mcap", "--field", "nope", "-o", "q.png"],
    );
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains("--field") && err.contains("nope") && err.contains("diagnostics/writhe"),
        "{err}"
    );
    assert!(!d.join("q.png").exists());
    // --label needs --runs.
    let bad = common::ibrod(d, &["plot", "a.mcap", "--label", "x", "-o", "q.png"]);
    assert_eq!(bad.status.code(), Some(2));
    // --label names each run, in the order of the files: the picture is
    // the library's plot of the two runs under those names.
    let args = [
        "plot", "--runs", "a.mcap", "b.rrd", "--label", "first", "--label", "second", "-o", "l.png",
    ];
    common::ibrod_ok(d, &args);
    let runs: Vec<(String, Vec<ScalarRow>)> = [("first", "a.mcap"), ("second", "b.rrd")]
        .iter()
        .map(|(label, f)| {
            let rec = ibrod::playback::read_recording(&d.join(f)).expect("read");
            (label.to_string(), rec.scalars)
        })
        .collect();
    let q = ibrod::record::schema::Quantity::Writhe;
    ibrod::render::plot_runs(&runs, q, None, (false, false), "diagnostics/writhe vs time")
        .write_png(d.join("expected.png"))
        .expect("write");
    assert!(
        std::fs::read(d.join("l.png")).unwrap() == std::fs::read(d.join("expected.png")).unwrap(),
        "--label: not the plot of the runs under their labels"
    );
    let mut default = args.to_vec();
    default.drain(4..8);
    default[5] = "d.png";
    common::ibrod_ok(d, &default);
    assert!(
        std::fs::read(d.join("l.png")).unwrap() != std::fs::read(d.join("d.png")).unwrap(),
        "the labels changed nothing"
    );
    // One label per file.
    let bad = common::ibrod(
        d,
        &[
            "plot", "--runs", "a.mcap", "b.rrd", "--label", "one", "-o", "q.png",
        ],
    );
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(bad.status.code(), Some(2), "{err}");
    assert!(err.contains("--label: 1 labels for 2 runs"), "{err}");
    // --runs draws one field.
    let bad = common::ibrod(
        d,
        &[
            "plot",
            "--runs",
            "a.mcap",
            "--field",
            "twist,writhe",
            "-o",
            "q.png",
        ],
    );
    assert_eq!(bad.status.code(), Some(2));
    // The helix fitted to the recorded states: a rod with no intrinsic
    // curvature has no eq. 23 helix, and is refused in one line.
    let bad = common::ibrod(
        d,
        &[
            "plot",
            "--runs",
            "a.mcap",
            "--field",
            "helix/radius",
            "-o",
            "q.png",
        ],
    );
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("a.mcap") && err.contains("eq. 23"), "{err}");
    // The helix preset's pitch against eq. 23, over its first second.
    let mut args = vec!["run", "helix"];
    args.extend_from_slice(&small);
    args.extend_from_slice(&["--until", "1", "--quiet", "--out", "h.mcap"]);
    common::ibrod_ok(d, &args);
    common::ibrod_ok(
        d,
        &[
            "plot",
            "--runs",
            "h.mcap",
            "--field",
            "helix/pitch",
            "-o",
            "h.png",
        ],
    );
    let (w, h, rgb) = decode_png(&d.join("h.png"));
    assert_eq!((w, h), (800, 600));
    let c = group_style(0).1;
    assert!(rgb.chunks(3).filter(|p| p == &c).count() > 50);
}

/// A straight rod along z through the box centre whose D1 turns about it
/// by `rate` rad/cm, `n` points `ds` apart, with the strains Ω₃ = rate.
fn twisted_rod(n: usize, ds: f64, rate: f64) -> GeometryFrame {
    GeometryFrame {
        step: 0,
        time: 0.0,
        positions: (0..n)
            .map(|k| DVec3::new(5.0, 5.0, 5.0 + (k as f64 - 0.5 * (n - 1) as f64) * ds))
            .collect(),
        triads: (0..n)
            .map(|k| DMat3::from_rotation_z(rate * ds * k as f64))
            .collect(),
        strains: vec![DVec3::new(0.0, 0.0, rate); n - 1],
    }
}

/// Pixels within `tol` of `c` in every channel.
fn near(p: Rgb, c: Rgb, tol: i32) -> bool {
    p.iter()
        .zip(c)
        .all(|(a, b)| (*a as i32 - b as i32).abs() <= tol)
}

/// The pixels that differ from the background (the rod's silhouette when
/// nothing else is drawn), grown by one pixel.
fn silhouette(img: &Image, background: Rgb) -> Vec<bool> {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let drawn = |x: i64, y: i64| img.pixel(x, y).is_some_and(|p| p != background);
    let mut out = vec![false; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            out[(y * w + x) as usize] = (-1..=1).any(|dy| (-1..=1).any(|dx| drawn(x + dx, y + dy)));
        }
    }
    out
}

#[test]
fn triads_show_all_three_colours_outside_the_tube() {
    use ibrod::render::{D1_COLOR, D2_COLOR, D3_COLOR};
    // The loop's kind of rod: a helix of radius 1 cm, r = 0.15 cm, seen
    // from the default (iso) camera, triads at every 5th point.
    let frame = helix(1.0, 1.5, 2.5, 120, DVec3::splat(5.0));
    let view = View {
        width: 400,
        height: 300,
        ..View::default()
    };
    let without = plain_style(0.15);
    let with = RenderStyle {
        triads: true,
        triad_every: 5,
        ..without.clone()
    };
    // One camera for both, so the pixels compare.
    let cam = Camera::for_frame(&frame, &view, &with, 0);
    let bare = render_frame_with(&frame, &cam, &without, &[]);
    let shown = render_frame_with(&frame, &cam, &with, &[]);
    shown
        .write_png(samples_dir().join("helix_triads.png"))
        .expect("write");
    let inside = silhouette(&bare, without.background);
    let w = shown.width() as i64;
    let count = |c: Rgb, out: bool| {
        (0..shown.height() as i64)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| inside[(y * w + x) as usize] != out)
            .filter(|&(x, y)| shown.pixel(x, y).is_some_and(|p| near(p, c, 30)))
            .count()
    };
    // D1 and D2, normal to the rod, leave the tube's silhouette.
    for (name, c) in [("D1", D1_COLOR), ("D2", D2_COLOR)] {
        let outside = count(c, true);
        assert!(outside >= 40, "{name}: {outside} pixels outside the tube");
    }
    // D3, the tangent, runs along the tube: drawn in front of it, not
    // hidden inside it.
    let over = count(D3_COLOR, false) + count(D3_COLOR, true);
    assert!(over >= 100, "D3: {over} pixels");
    let bare_blue = (0..bare.height() as i64)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .filter(|&(x, y)| bare.pixel(x, y).is_some_and(|p| near(p, D3_COLOR, 30)))
        .count();
    assert_eq!(bare_blue, 0, "the tube alone has no D3 colour");
    // Each shown point's triad stands where the point projects: its D3
    // arrow starts there, over the tube.
    for k in with.triad_indices(frame.positions.len()) {
        let (x, y) = cam.project(frame.positions[k]);
        let blue = (-4..=4)
            .flat_map(|dy| (-4..=4).map(move |dx| (dx, dy)))
            .filter(|(dx, dy)| {
                shown
                    .pixel(x as i64 + dx, y as i64 + dy)
                    .is_some_and(|p| near(p, D3_COLOR, 30) || near(p, [25; 3], 40))
            })
            .count();
        assert!(blue > 0, "point {k}: no triad at ({x:.0}, {y:.0})");
    }
}

#[test]
fn the_ribbon_covers_its_share_of_the_tube() {
    // A straight rod with 8 turns of twist seen from the side: averaged
    // over the turns, a band of width w round a tube of radius r covers
    // w / 2πr of its projected area.
    let frame = twisted_rod(161, 0.05, 8.0 * TAU / 8.0);
    let view = View {
        preset: ViewPreset::Side,
        width: 300,
        height: 400,
        ..View::default()
    };
    let base = RenderStyle {
        twist_line: false,
        ..plain_style(0.4)
    };
    let cam = Camera::for_frame(&frame, &view, &base, 0);
    let bare = render_frame_with(&frame, &cam, &base, &[]);
    let tube: Vec<(i64, i64)> = (0..bare.height() as i64)
        .flat_map(|y| (0..bare.width() as i64).map(move |x| (x, y)))
        .filter(|&(x, y)| bare.pixel(x, y) != Some(base.background))
        .collect();
    assert!(tube.len() > 5000, "{} tube pixels", tube.len());
    let orange = |p: Rgb| {
        let [r, g, b] = p.map(i32::from);
        r > b + 50 && r >= g && g > b
    };
    for width in [1.0, 1.5, 3.0] {
        let style = RenderStyle {
            ribbon: true,
            ribbon_width: width,
            ..base.clone()
        };
        let img = render_frame_with(&frame, &cam, &style, &[]);
        if width == 1.5 {
            img.write_png(samples_dir().join("ribbon_share.png"))
                .expect("write");
        }
        let covered = tube
            .iter()
            .filter(|&&(x, y)| img.pixel(x, y).is_some_and(orange))
            .count();
        let share = covered as f64 / tube.len() as f64;
        let want = width / TAU;
        assert!(
            (share - want).abs() < 0.15 * want,
            "width {width} r: the ribbon covers {share:.3} of the tube, expected {want:.3}"
        );
    }
}

#[test]
fn color_by_orders_the_colours_as_the_field() {
    use ibrod::render::ColorBy;
    // Blocks of 12 points with a field value each, in a scrambled order;
    // seen from the side, the tube's centre line is lit the same all along,
    // so its lightness follows the colour scale's, which rises with the
    // value.
    let order = [3.0, 0.0, 5.0, 1.0, 4.0, 2.0];
    let per = 12;
    let n = per * order.len() + 1;
    let mut frame = twisted_rod(n, 0.05, 0.0);
    let value = |k: usize| order[(k / per).min(order.len() - 1)];
    let view = View {
        preset: ViewPreset::Side,
        width: 400,
        height: 400,
        ..View::default()
    };
    let lum = |p: Rgb| 0.2126 * p[0] as f64 + 0.7152 * p[1] as f64 + 0.0722 * p[2] as f64;
    for by in [ColorBy::Twist, ColorBy::Curvature, ColorBy::Strain] {
        match by {
            ColorBy::Twist => {
                frame.strains = (0..n - 1).map(|k| DVec3::new(0.0, 0.0, value(k))).collect()
            }
            ColorBy::Curvature => {
                frame.strains = (0..n - 1)
                    .map(|k| DVec3::new(0.6 * value(k), 0.8 * value(k), 7.0))
                    .collect()
            }
            _ => {
                // Stretch segment k by value(k) %: strain = value(k) / 100.
                let mut z = 0.0;
                frame.positions = (0..n)
                    .map(|k| {
                        let p = DVec3::new(5.0, 5.0, 4.0 + z);
                        z += 0.05 * (1.0 + value(k) / 100.0);
                        p
                    })
                    .collect();
            }
        }
        let style = RenderStyle {
            color_by: by,
            spacing: 0.05,
            twist_line: false,
            ..plain_style(0.3)
        };
        let cam = Camera::for_frame(&frame, &view, &style, 0);
        let img = render_frame_with(&frame, &cam, &style, &[]);
        img.write_png(samples_dir().join(format!("color_by_{by}.png")))
            .expect("write");
        let at_block = |b: usize| {
            let k = b * per + per / 2;
            let (x, y) = cam.project(frame.positions[k]);
            lum(img.pixel(x as i64, y as i64).expect("inside"))
        };
        let lums: Vec<f64> = (0..order.len()).map(at_block).collect();
        for i in 0..order.len() {
            for j in 0..order.len() {
                if order[i] < order[j] {
                    assert!(
                        lums[i] + 5.0 < lums[j],
                        "{by}: value {} is lighter ({:.0}) than {} ({:.0})",
                        order[i],
                        lums[i],
                        order[j],
                        lums[j]
                    );
                }
            }
        }
        // The colour bar is drawn at the right edge.
        let bar: std::collections::HashSet<Rgb> =
            (0..400).filter_map(|y| img.pixel(383, y)).collect();
        assert!(
            bar.len() > 20,
            "{by}: {} colours in the bar column",
            bar.len()
        );
    }
    // Without a field the tube is one colour all along.
    let style = RenderStyle {
        twist_line: false,
        ..plain_style(0.3)
    };
    let cam = Camera::for_frame(&frame, &view, &style, 0);
    let img = render_frame_with(&frame, &cam, &style, &[]);
    let first = {
        let (x, y) = cam.project(frame.positions[per / 2]);
        img.pixel(x as i64, y as i64)
    };
    for b in 1..order.len() {
        let (x, y) = cam.project(frame.positions[b * per + per / 2]);
        assert_eq!(img.pixel(x as i64, y as i64), first, "block {b}");
    }
}

#[test]
fn render_flags_draw_and_leave_out_what_they_say() {
    use ibrod::render::BOX_COLOR;
    let dir = common::tempdir();
    let d = dir.path();
    // 32³ with c = h: a tube thin enough for a close-up to zoom in.
    let args = [
        "run",
        "straight",
        "--set",
        "fluid.grid=32",
        "--set",
        "kernel.width=0.3125",
        "--set",
        "rod.points=60",
        "--steps",
        "2",
        "--quiet",
        "--out",
        "r.mcap",
    ];
    common::ibrod_ok(d, &args);
    let grey = |p: &[u8]| {
        p.iter()
            .zip(BOX_COLOR)
            .all(|(a, b)| (*a as i32 - b as i32).abs() <= 12)
            && (p[0] as i32 - p[2] as i32).abs() <= 6
    };
    let render = |extra: &[&str], out: &str| {
        let mut a = vec!["render", "r.mcap", "--last", "-o", out];
        a.extend_from_slice(extra);
        common::ibrod_ok(d, &a);
        decode_png(&d.join(out))
    };
    let (_, _, boxed) = render(&[], "box.png");
    let (_, _, bare) = render(&["--no-box"], "nobox.png");
    // Below the caption and right of the axes gizmo (their anti-aliased
    // text has greys of its own).
    let below = |rgb: &[u8]| {
        rgb.chunks(3 * 800)
            .skip(170)
            .take(380)
            .flat_map(|row| row.chunks(3).skip(100))
            .filter(|p| grey(p))
            .count()
    };
    let (with, without) = (below(&boxed), below(&bare));
    assert!(with > 300, "{with} box pixels");
    assert!(
        without < with / 20,
        "--no-box leaves {without} box-grey pixels of {with}"
    );
    // --closeup frames a stretch: the tube fills more of the picture.
    let (_, _, near) = render(
        &["--no-box", "--closeup", "12", "--window", "3"],
        "close.png",
    );
    let tube = |rgb: &[u8]| {
        rgb.chunks(3)
            .filter(|p| p[2] as i32 > p[0] as i32 + 40 && p[2] as i32 > p[1] as i32 + 20)
            .count()
    };
    assert!(
        2 * tube(&near) > 3 * tube(&bare),
        "the close-up's tube covers {} pixels, the whole rod's {}",
        tube(&near),
        tube(&bare)
    );
    // Bad values get one line naming the flag.
    for (flag, value) in [
        ("--triad-length", "0"),
        ("--ribbon-width", "7"),
        ("--color-by", "speed"),
        ("--closeup", "60"),
        ("--triad-every", "0"),
    ] {
        let out = common::ibrod(d, &["render", "r.mcap", "-o", "x.png", flag, value]);
        assert_eq!(out.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(flag) && err.contains(value), "{err}");
        assert!(!d.join("x.png").exists());
    }
}

/// The PNG at `a` has the same bytes as the one at `b`.
fn same_png(a: &Path, b: &Path) -> bool {
    std::fs::read(a).expect("read") == std::fs::read(b).expect("read")
}

#[test]
fn one_runs_topology_is_twist_writhe_and_linking_against_time() {
    use ibrod::record::schema::Quantity;
    use ibrod::render::{plot_fields, plot_topology, topology_series, TOPOLOGY_COLORS};
    let dir = common::tempdir();
    let d = dir.path();
    // A closed ring (it has a linking number) and the open loop rod.
    let ring = [
        "run",
        "twisted-ring-coil",
        "--set",
        "fluid.grid=16",
        "--set",
        "kernel.width=0.625",
        "--set",
        "rod.points=40",
        "--set",
        "record.every=2",
        "--steps",
        "6",
        "--quiet",
        "--out",
        "ring.mcap",
    ];
    common::ibrod_ok(d, &ring);
    let mut open = vec!["run", "loop"];
    open.extend_from_slice(&common::SMALL);
    open.extend_from_slice(&["--set", "record.every=3", "--steps", "9", "--quiet"]);
    open.extend_from_slice(&["--out", "open.rrd"]);
    common::ibrod_ok(d, &open);
    for (file, closed) in [("ring.mcap", true), ("open.rrd", false)] {
        let rec = ibrod::playback::read_recording(&d.join(file)).expect("read");
        let rows = &rec.scalars;
        let s = topology_series(rows);
        assert_eq!(s.len(), 3);
        let of = |q: Quantity| -> (Vec<f64>, Vec<f64>) {
            rows.iter()
                .filter_map(|r| r.get(q).map(|v| (r.time, v)))
                .unzip()
        };
        assert_eq!(
            (s[0].x.clone(), s[0].y.clone()),
            of(Quantity::Twist),
            "{file}: Tw"
        );
        assert_eq!(
            (s[1].x.clone(), s[1].y.clone()),
            of(Quantity::Writhe),
            "{file}: Wr"
        );
        assert_eq!(
            s[1].x.len(),
            if closed { 7 } else { 4 },
            "{file}: writhe rows"
        );
        if closed {
            // The recorded Lk, every row: Tw + Wr, and it stays put.
            assert!(s[2].label.starts_with("linking Lk"));
            assert_eq!((s[2].x.clone(), s[2].y.clone()), of(Quantity::Linking));
            for ((tw, wr), lk) in s[0].y.iter().zip(&s[1].y).zip(&s[2].y) {
                assert!((lk - (tw + wr)).abs() < 1e-12);
            }
        } else {
            // Tw + Wr where both were recorded (the drawn steps 0, 3, 6, 9).
            assert!(s[2].label.starts_with("Tw + Wr"));
            assert_eq!(s[2].line, LineStyle::Dashed);
            assert_eq!(s[2].x, s[1].x);
            for (k, x) in s[2].x.iter().enumerate() {
                let r = rows.iter().find(|r| r.time == *x).unwrap();
                let sum = r.get(Quantity::Twist).unwrap() + r.get(Quantity::Writhe).unwrap();
                assert_eq!(s[2].y[k], sum);
            }
        }
        // The command draws exactly that plot; the twist and the writhe
        // in their colours.
        let out = format!("{file}.png");
        common::ibrod_ok(d, &["plot", file, "--topology", "-o", &out]);
        let title = format!("{}: topology vs time", rec.facts.scene_name);
        plot_topology(rows, &title)
            .write_png(d.join("expected.png"))
            .expect("write");
        assert!(same_png(&d.join(&out), &d.join("expected.png")), "{file}");
        let (_, _, rgb) = decode_png(&d.join(&out));
        for c in &TOPOLOGY_COLORS[..2] {
            let n = rgb.chunks(3).filter(|p| p == c).count();
            assert!(n > 50, "{file}: colour {c:?} on {n} pixels");
        }
        // --field draws the fields named, by column name or stream path.
        common::ibrod_ok(
            d,
            &[
                "plot",
                file,
                "--field",
                "twist,diagnostics/writhe",
                "-o",
                "f.png",
            ],
        );
        let title = format!("{}: twist, writhe vs time", rec.facts.scene_name);
        plot_fields(rows, &[Quantity::Twist, Quantity::Writhe], false, &title)
            .write_png(d.join("expected.png"))
            .expect("write");
        assert!(
            same_png(&d.join("f.png"), &d.join("expected.png")),
            "{file}"
        );
    }
    // `link` is the linking number; an open rod has none.
    common::ibrod_ok(d, &["plot", "ring.mcap", "--field", "link", "-o", "lk.png"]);
    for (args, says) in [
        (
            &["plot", "open.rrd", "--field", "link", "-o", "q.png"][..],
            "has no rows of diagnostics/linking",
        ),
        (
            &["plot", "open.rrd", "--field", "twist,nope", "-o", "q.png"][..],
            "unknown stream \"nope\"",
        ),
        (
            &["plot", "open.rrd", "--topology", "--runs", "-o", "q.png"][..],
            "cannot be used with",
        ),
        // `--runs` also draws the fitted helix, and its refusal says so.
        (
            &[
                "plot",
                "--runs",
                "open.rrd",
                "--field",
                "helix/radiu",
                "-o",
                "q.png",
            ][..],
            "helix/radius, helix/pitch, helix/misfit",
        ),
    ] {
        let out = common::ibrod(d, args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!d.join("q.png").exists());
}
