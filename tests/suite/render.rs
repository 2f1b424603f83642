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
                if c.iter().all(|v| *v < 50) {
                    n += 1;
                }
            }
        }
        n
    };
    assert!(dark(&with) > 200, "caption text pixels: {}", dark(&with));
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
    use ibrod::scene::Scene;
    let dir = common::tempdir();
    let mut scene = Scene::load("helix").expect("preset");
    for s in [
        "fluid.grid=16",
        "kernel.width=0.625",
        "rod.length=5",
        "rod.points=40",
        "record.every=5",
    ] {
        scene.set(s).expect("set");
    }
    let scene = scene.validate().expect("valid");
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
    ibrod::render::plot_runs(&runs, q, (false, false), "diagnostics/writhe vs time")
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
    ] {
        let out = common::ibrod(d, args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!d.join("q.png").exists());
}
