//! What a viewer shows first: the Rerun blueprint read back from the file
//! (the views, the eye framing the rod, the hidden triads and their radius)
//! and the matching MCAP line thickness.

use crate::common;

use glam::DVec3;
use ibrod::grid::Grid;
use ibrod::model::{Model, ModelConfig, RodGeometry};
use ibrod::playback::read_blueprint;
use ibrod::record::mcap_log::{triad_thickness, McapRecorder, TOPIC_SCENE};
use ibrod::record::rrd::{
    framing, triad_radius, RerunRecorder, EYE_FOV_Y_DEG, EYE_MARGIN, TRIADS_VISIBLE,
};
use ibrod::record::{names, Recorder, RunFacts, Streams};
use ibrod::rod::initial::perturbed_straight;
use ibrod::simulation::{Schedule, Simulation, StopCriteria};
use ibrod::time_step::TimeStep;
use serde_json::Value;

const RIBBON_WIDTH: f64 = 0.2;

fn config() -> ModelConfig {
    ModelConfig {
        grid: Grid::new(16, 10.0),
        kernel_cells: 1,
        geometry: RodGeometry {
            length: 6.0,
            points: 32,
            perturbation: 1e-2,
            offset: DVec3::ZERO,
            ..RodGeometry::default()
        },
        ..ModelConfig::default()
    }
}

fn info(cfg: &ModelConfig, streams: Streams) -> RunFacts {
    RunFacts {
        scene_name: "viewer-test".to_string(),
        description: "a short run for the viewer tests".to_string(),
        scene_toml: "[rod]\npoints = 32\n\n[fluid]\ngrid = 16\n".to_string(),
        grid_n: cfg.grid.n,
        box_side: cfg.grid.side,
        kernel_width: cfg.grid.h * cfg.kernel_cells as f64,
        spacing: cfg.geometry.spacing(),
        scheme: cfg.scheme.name().to_string(),
        fluid_model: cfg.fluid_model,
        n_points: cfg.geometry.points,
        closed: cfg.geometry.closed,
        ribbon_width: RIBBON_WIDTH,
        triad_length: 0.3,
        streams,
        every: 3,
        version: env!("CARGO_PKG_VERSION").to_string(),
    }
}

/// Runs 4 steps of 0.02 s into `recorders`; returns the run's facts.
fn run(streams: Streams, recorders: &mut [&mut dyn Recorder]) -> RunFacts {
    let cfg = config();
    let info = info(&cfg, streams);
    let mut sim = Simulation::new(
        Model::new(cfg),
        TimeStep::Fixed(0.02),
        StopCriteria {
            end_time: 0.08,
            max_steps: None,
            wall_time: None,
        },
    );
    sim.schedules.record.drawing = Schedule::Steps(3);
    sim.schedules.record.state = Schedule::Steps(3);
    sim.streams = streams;
    sim.run(&info, recorders, None).expect("the run succeeds");
    info
}

/// The largest angle between the eye's axis and the ray to any of `points`,
/// as a fraction of half the field of view (1: at the edge of the view).
fn reach_in_view(eye: DVec3, target: DVec3, points: &[DVec3]) -> f64 {
    let axis = (target - eye).normalize();
    let half = 0.5 * EYE_FOV_Y_DEG.to_radians();
    points
        .iter()
        .map(|p| (*p - eye).normalize().dot(axis).clamp(-1.0, 1.0).acos() / half)
        .fold(0.0, f64::max)
}

#[test]
fn the_blueprint_frames_the_rod_and_hides_the_triads() {
    let dir = common::tempdir();
    let path = dir.path().join("v.rrd");
    let mut rec = RerunRecorder::new(&path);
    let info = run(Streams::default(), &mut [&mut rec]);
    let bp = read_blueprint(&path).expect("the blueprint reads back");
    assert!(bp.activated, "the file activates its blueprint");
    let classes: Vec<(&str, &str)> = bp
        .views
        .iter()
        .map(|v| (v.class.as_str(), v.name.as_str()))
        .collect();
    assert_eq!(classes.len(), 2, "{classes:?}");
    assert!(classes.contains(&("3D", "rod")), "{classes:?}");
    assert!(classes.contains(&("TimeSeries", "energy")), "{classes:?}");
    let view = bp.view("3D").expect("a 3D view");

    // Triads hidden by default, thin when shown, as thick as the MCAP lines.
    assert_eq!(view.visibility.get(names::TRIADS), Some(&false));
    assert!(!TRIADS_VISIBLE);
    let r = view.arrow_radius.expect("a default arrow radius");
    assert!((r - triad_radius(RIBBON_WIDTH)).abs() < 1e-7, "{r}");
    assert!(
        (2.0 * r - triad_thickness(RIBBON_WIDTH)).abs() < 1e-7,
        "{r}"
    );
    assert!(r < 0.1 * RIBBON_WIDTH, "{r}");

    // The eye looks at the initial rod's centre (the box centre; the rod is
    // 6 (1 + 1e-2) cm along z) and the rod fills most of the view's height
    // without leaving it.
    let (eye, target) = view.eye.expect("the 3D view sets its eye");
    let centre = DVec3::splat(5.0);
    assert!((target - centre).length() < 1e-5, "{target}");
    let rod = perturbed_straight(6.0, 32, 1e-2, centre);
    let reach = reach_in_view(eye, target, &rod.positions);
    assert!(
        reach > 0.7 && reach < 1.0,
        "the rod reaches {reach} of the half view"
    );
    // The distance at which the bounding sphere, with its margin, fits.
    let half_length = 3.0 * (1.0 + 1e-2);
    let sphere = (eye - target).length() * (0.5 * EYE_FOV_Y_DEG.to_radians()).sin();
    assert!(
        (sphere - EYE_MARGIN * half_length).abs() < 1e-4,
        "{sphere} vs {}",
        EYE_MARGIN * half_length
    );
    // Seen from above the horizon, with +z up.
    assert!(eye.z > target.z);

    // The same eye as `framing` of the first frame.
    let f = framing(&rod.positions, &info).expect("finite points");
    assert!((f.position - eye).length() < 1e-4 && (f.target - target).length() < 1e-5);
}

#[test]
fn the_mcap_triads_are_lines_of_the_matching_thickness() {
    let dir = common::tempdir();
    let path = dir.path().join("v.mcap");
    let mut rec = McapRecorder::new(&path);
    run(Streams::default(), &mut [&mut rec]);
    let bytes = std::fs::read(&path).expect("read");
    let mut seen = 0;
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        if m.channel.topic != TOPIC_SCENE {
            continue;
        }
        let v: Value = serde_json::from_slice(&m.data).expect("json");
        let triads = v["entities"]
            .as_array()
            .expect("entities")
            .iter()
            .find(|e| e["id"] == names::TRIADS)
            .expect("the triads entity");
        let line = &triads["lines"][0];
        assert_eq!(line["type"], 2, "a LINE_LIST");
        assert_eq!(line["scale_invariant"], false);
        let t = line["thickness"].as_f64().expect("thickness");
        assert!((t - 2.0 * triad_radius(RIBBON_WIDTH)).abs() < 1e-12, "{t}");
        assert_eq!(line["points"].as_array().map(|p| p.len()), Some(6 * 32));
        seen += 1;
    }
    assert!(seen > 0, "scene updates were written");
}

#[test]
fn a_run_without_geometry_still_gets_its_layout() {
    let dir = common::tempdir();
    let path = dir.path().join("v.rrd");
    let mut rec = RerunRecorder::new(&path);
    let mut streams = Streams::none();
    streams.enable("energies");
    run(streams, &mut [&mut rec]);
    let bp = read_blueprint(&path).expect("the blueprint reads back");
    assert!(bp.activated);
    assert_eq!(bp.views.len(), 2, "{:?}", bp.views);
    let view = bp.view("3D").expect("a 3D view");
    assert_eq!(view.eye, None, "no rod to frame: Rerun's own eye");
    assert_eq!(view.visibility.get(names::TRIADS), Some(&false));
}

#[test]
fn framing_fits_a_ring_and_ignores_non_finite_points() {
    let cfg = config();
    let info = info(&cfg, Streams::default());
    let (c, r) = (DVec3::new(4.0, 5.0, 6.0), 3.0);
    let mut ring: Vec<DVec3> = (0..40)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 40.0;
            c + r * DVec3::new(t.cos(), t.sin(), 0.0)
        })
        .collect();
    let f = framing(&ring, &info).expect("finite points");
    assert!((f.target - c).length() < 1e-12);
    assert!((f.radius - EYE_MARGIN * r).abs() < 1e-12);
    let reach = reach_in_view(f.position, f.target, &ring);
    assert!(reach > 0.7 && reach < 1.0, "{reach}");
    ring.push(DVec3::new(f64::NAN, 0.0, 0.0));
    ring.push(DVec3::splat(f64::INFINITY));
    assert_eq!(framing(&ring, &info), Some(f));
    assert_eq!(framing(&[DVec3::splat(f64::NAN)], &info), None);
    assert_eq!(framing(&[], &info), None);
    // One point: a sphere of two kernel widths, not zero.
    let one = framing(&[c], &info).expect("one point");
    assert!(
        (one.radius - 2.0 * info.kernel_width).abs() < 1e-12,
        "{}",
        one.radius
    );
    assert!(one.position.is_finite());
}

#[test]
fn a_damaged_file_is_refused_or_read_as_far_as_it_goes() {
    let dir = common::tempdir();
    let path = dir.path().join("v.rrd");
    let mut rec = RerunRecorder::new(&path);
    run(Streams::default(), &mut [&mut rec]);
    let bytes = std::fs::read(&path).expect("read");
    let garbage = dir.path().join("garbage.rrd");
    std::fs::write(&garbage, b"not a recording at all").expect("write");
    assert!(read_blueprint(&garbage).is_err());
    // Cut anywhere, a file reads without a panic; cut after the blueprint,
    // it still has both views.
    for cut in [16, bytes.len() / 3, bytes.len() / 2, bytes.len() - 7] {
        let part = dir.path().join(format!("cut{cut}.rrd"));
        std::fs::write(&part, &bytes[..cut]).expect("write");
        let _ = read_blueprint(&part);
    }
    let part = dir.path().join("most.rrd");
    std::fs::write(&part, &bytes[..bytes.len() - 7]).expect("write");
    assert_eq!(read_blueprint(&part).map(|b| b.views.len()).ok(), Some(2));
}
