//! What a viewer shows first: the Rerun blueprint read back from the file
//! (the views, the Tw/Wr/Lk plot, the timeline, the eye framing the rod,
//! what starts hidden and the triads' radius), the sampled triads and
//! contact sites both formats draw, and the matching MCAP line thickness.

use crate::common;

use glam::DVec3;
use ibrod::grid::Grid;
use ibrod::model::{Model, ModelConfig, RodGeometry};
use ibrod::playback::read_blueprint;
use ibrod::record::mcap_log::{triad_thickness, McapRecorder, TOPIC_SCENE, TOPIC_TRIADS};
use ibrod::record::rrd::{
    framing, triad_radius, RerunRecorder, EYE_FOV_Y_DEG, EYE_MARGIN, HIDDEN_AT_FIRST,
    TIMELINE_TIME, TOPOLOGY_SERIES, TOPOLOGY_VIEW, TRIADS_VISIBLE,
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
        started_from: String::new(),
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
    assert_eq!(classes.len(), 3, "{classes:?}");
    assert!(classes.contains(&("3D", "rod")), "{classes:?}");
    assert!(classes.contains(&("TimeSeries", "energy")), "{classes:?}");
    assert!(
        classes.contains(&("TimeSeries", TOPOLOGY_VIEW)),
        "{classes:?}"
    );
    // The Tw, Wr, Lk plot holds the three series; the time panel starts on
    // simulated seconds.
    let topo = bp
        .views
        .iter()
        .find(|v| v.name == TOPOLOGY_VIEW)
        .expect("the Tw/Wr/Lk view");
    let want: Vec<String> = TOPOLOGY_SERIES.iter().map(|p| format!("+ /{p}")).collect();
    assert_eq!(topo.contents, want);
    assert_eq!(bp.timeline.as_deref(), Some(TIMELINE_TIME));
    let view = bp.view("3D").expect("a 3D view");

    // The triads at every point and the coloured centerlines hidden at
    // first, a toggle away; the sample and the contact sites shown.
    for entity in HIDDEN_AT_FIRST {
        assert_eq!(view.visibility.get(entity), Some(&false), "{entity}");
    }
    assert_eq!(view.visibility.len(), HIDDEN_AT_FIRST.len());
    for shown in [names::TRIAD_SAMPLE, names::CONTACTS, names::CENTERLINE] {
        assert!(!view.visibility.contains_key(shown), "{shown}");
    }
    const { assert!(!TRIADS_VISIBLE) };
    // Thin when shown, as thick as the MCAP lines.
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
        if m.channel.topic != TOPIC_TRIADS {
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
    assert_eq!(bp.views.len(), 3, "{:?}", bp.views);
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
    assert_eq!(read_blueprint(&part).map(|b| b.views.len()).ok(), Some(3));
}

/// Every row of `entity` in the `.rrd` file at `path`: its step and the
/// values of component `C` at `component`.
fn rrd_rows<C: rerun::Component + Clone>(
    path: &std::path::Path,
    entity: &str,
    component: rerun::ComponentIdentifier,
) -> Vec<(i64, Vec<C>)> {
    use rerun::log::{Chunk, LogMsg};
    let file = std::io::BufReader::new(std::fs::File::open(path).expect("open rrd"));
    let mut out = Vec::new();
    for msg in re_log_encoding::DecoderApp::decode_lazy(file) {
        let LogMsg::ArrowMsg(store, arrow) = msg.expect("message") else {
            continue;
        };
        if store.kind() != rerun::StoreKind::Recording {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk");
        if chunk.entity_path().to_string().trim_start_matches('/') != entity {
            continue;
        }
        let steps: Vec<i64> = chunk
            .iter_component_indices(rerun::TimelineName::from("step"), component)
            .map(|(t, _)| t.as_i64())
            .collect();
        let values = chunk.iter_component::<C>(component).map(|v| v.to_vec());
        out.extend(steps.into_iter().zip(values));
    }
    out.sort_by_key(|(s, _)| *s);
    out
}

fn widen(v: [f32; 3]) -> DVec3 {
    DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64)
}

#[test]
fn the_recorded_triad_arrows_are_the_states_triads_to_round_off() {
    use ibrod::record::drawing::{sample_length, sample_points};
    use ibrod::record::memory::MemoryRecorder;
    use rerun::archetypes::Arrows3D;
    use rerun::components::{Position3D, Vector3D};
    let dir = common::tempdir();
    let (rrd, mcap) = (dir.path().join("v.rrd"), dir.path().join("v.mcap"));
    let mut memory = MemoryRecorder::default();
    let mut r = RerunRecorder::new(&rrd);
    let mut m = McapRecorder::new(&mcap);
    let info = run(Streams::default(), &mut [&mut memory, &mut r, &mut m]);
    let states = &memory.geometry;
    assert!(states.len() >= 2, "{} states", states.len());
    let state_at = |step: u64| {
        states
            .iter()
            .find(|f| f.step == step)
            .unwrap_or_else(|| panic!("no state at step {step}"))
    };
    // f32 in the Rerun file: round-off of a few parts in 1e7 of the box.
    let f32_tol = 1e-6 * info.box_side;
    let close = |a: DVec3, b: DVec3, tol: f64, what: &str| {
        assert!((a - b).length() <= tol, "{what}: {a} vs {b}");
    };

    // Rerun, every point: rod/triads, read back by the crate's reader.
    let back = ibrod::playback::read_recording(&rrd).expect("read rrd");
    assert_eq!(back.geometry.len(), states.len());
    for f in &back.geometry {
        let s = state_at(f.step);
        assert_eq!(f.triads.len(), s.triads.len());
        for (a, b) in f.triads.iter().zip(&s.triads) {
            for (u, v) in [
                (a.x_axis, b.x_axis),
                (a.y_axis, b.y_axis),
                (a.z_axis, b.z_axis),
            ] {
                close(u, v, 1e-6, "rrd rod/triads");
            }
        }
    }
    // Rerun, the sample: rod/triad_sample's arrows at every few points,
    // three kernel widths long.
    let l = sample_length(info.kernel_width);
    let vectors = rrd_rows::<Vector3D>(
        &rrd,
        names::TRIAD_SAMPLE,
        Arrows3D::descriptor_vectors().component,
    );
    let origins = rrd_rows::<Position3D>(
        &rrd,
        names::TRIAD_SAMPLE,
        Arrows3D::descriptor_origins().component,
    );
    assert_eq!(vectors.len(), states.len(), "a sample per drawn state");
    for ((step, v), (_, o)) in vectors.iter().zip(&origins) {
        let s = state_at(*step as u64);
        let shown: Vec<usize> = sample_points(s.positions.len()).collect();
        assert_eq!(v.len(), 3 * shown.len());
        for (i, k) in shown.iter().enumerate() {
            let d = s.triads[*k];
            for (j, axis) in [d.x_axis, d.y_axis, d.z_axis].into_iter().enumerate() {
                close(widen(v[3 * i + j].0 .0) / l, axis, 1e-6, "rrd sample");
                close(
                    widen(o[3 * i + j].0 .0),
                    s.positions[*k],
                    f32_tol,
                    "rrd origin",
                );
            }
        }
    }

    // Foxglove: every point on /rod/triads (X -> X + l D, f64), the sample
    // as arrows on /rod (tail at X, +x of the pose along D).
    let bytes = std::fs::read(&mcap).expect("read");
    let (mut lists, mut samples) = (0, 0);
    for msg in mcap::MessageStream::new(&bytes).expect("stream") {
        let msg = msg.expect("message");
        if msg.channel.topic != TOPIC_TRIADS && msg.channel.topic != TOPIC_SCENE {
            continue;
        }
        let s = state_at(
            states
                .iter()
                .find(|f| ibrod::record::mcap_log::time_to_nanos(f.time) == msg.log_time)
                .map(|f| f.step)
                .expect("a state at the message's time"),
        );
        let v: Value = serde_json::from_slice(&msg.data).expect("json");
        let entity = |id: &str| {
            v["entities"]
                .as_array()
                .and_then(|e| e.iter().find(|e| e["id"] == id))
                .cloned()
        };
        let p = |x: &Value| {
            DVec3::new(
                x["x"].as_f64().unwrap(),
                x["y"].as_f64().unwrap(),
                x["z"].as_f64().unwrap(),
            )
        };
        if msg.channel.topic == TOPIC_TRIADS {
            let e = entity(names::TRIADS).expect("the triads entity");
            let pts = e["lines"][0]["points"].as_array().expect("points");
            assert_eq!(pts.len(), 6 * s.positions.len());
            for (k, d) in s.triads.iter().enumerate() {
                for (j, axis) in [d.x_axis, d.y_axis, d.z_axis].into_iter().enumerate() {
                    let (a, b) = (p(&pts[6 * k + 2 * j]), p(&pts[6 * k + 2 * j + 1]));
                    close(a, s.positions[k], 1e-12, "mcap tail");
                    close((b - a) / info.triad_length, axis, 1e-12, "mcap triad");
                }
            }
            lists += 1;
        } else if msg.channel.topic == TOPIC_SCENE {
            let e = entity(names::TRIAD_SAMPLE).expect("the sample entity");
            let arrows = e["arrows"].as_array().expect("arrows");
            let shown: Vec<usize> = sample_points(s.positions.len()).collect();
            assert_eq!(arrows.len(), 3 * shown.len());
            for (i, k) in shown.iter().enumerate() {
                let d = s.triads[*k];
                for (j, axis) in [d.x_axis, d.y_axis, d.z_axis].into_iter().enumerate() {
                    let a = &arrows[3 * i + j];
                    let q = &a["pose"]["orientation"];
                    let q = glam::DQuat::from_xyzw(
                        q["x"].as_f64().unwrap(),
                        q["y"].as_f64().unwrap(),
                        q["z"].as_f64().unwrap(),
                        q["w"].as_f64().unwrap(),
                    );
                    close(q * DVec3::X, axis, 1e-12, "mcap sample direction");
                    close(
                        p(&a["pose"]["position"]),
                        s.positions[*k],
                        1e-12,
                        "mcap sample tail",
                    );
                    let len =
                        a["shaft_length"].as_f64().unwrap() + a["head_length"].as_f64().unwrap();
                    assert!((len - l).abs() < 1e-12, "{len} vs {l}");
                }
            }
            samples += 1;
        }
    }
    assert_eq!((lists, samples), (states.len(), states.len()));
}

#[test]
fn contact_sites_are_labelled_points_in_both_viewers() {
    use ibrod::diagnostics::{diagnostics, rod_contact_sites};
    use ibrod::record::drawing::{contact_label, contact_point};
    use ibrod::record::{Energies, Frame, RunEnd};
    use ibrod::rod::{Rod, RodLoads, RodMaterial};
    use rerun::archetypes::Points3D;
    use rerun::components::{Position3D, Text};
    // A hairpin: two straight strands 1.5 c apart joined by a half circle,
    // in contact along their length (one site).
    let cfg = config();
    let mut facts = info(&cfg, Streams::default());
    let c = facts.kernel_width;
    let ds = 0.1;
    let (leg, bend) = (30usize, 12usize);
    let mut positions = Vec::new();
    for k in 0..leg {
        positions.push(DVec3::new(5.0, 5.0, 2.0 + k as f64 * ds));
    }
    let radius = 0.75 * c;
    for k in 1..bend {
        let a = std::f64::consts::PI * k as f64 / bend as f64;
        positions.push(DVec3::new(
            5.0 + radius - radius * a.cos(),
            5.0,
            2.0 + (leg - 1) as f64 * ds + radius * a.sin(),
        ));
    }
    for k in (0..leg).rev() {
        positions.push(DVec3::new(5.0 + 2.0 * radius, 5.0, 2.0 + k as f64 * ds));
    }
    let n = positions.len();
    let rod = Rod {
        spacing: ds,
        closed: false,
        positions,
        triads: vec![glam::DMat3::IDENTITY; n],
    };
    facts.n_points = n;
    facts.spacing = ds;
    let sites = rod_contact_sites(&rod, c);
    assert_eq!(sites.len(), 1, "{sites:?}");
    let mut loads = RodLoads::new(n);
    loads.compute(&rod, &RodMaterial::default());
    let frame = Frame {
        step: 0,
        time: 0.0,
        dt: 0.0,
        rod: &rod,
        loads: &loads,
        energies: Energies::default(),
        diagnostics: diagnostics(&rod, &loads, 0.0, c, true),
        scalars: false,
        drawing: true,
        state: true,
    };
    let dir = common::tempdir();
    let (rrd, mcap) = (dir.path().join("c.rrd"), dir.path().join("c.mcap"));
    let end = RunEnd {
        step: 0,
        time: 0.0,
        error: None,
    };
    let mut r = RerunRecorder::new(&rrd);
    let mut m = McapRecorder::new(&mcap);
    for rec in [&mut r as &mut dyn Recorder, &mut m] {
        rec.begin(&facts).expect("begin");
        rec.record(&frame).expect("record");
        rec.finish(&end).expect("finish");
    }
    // Midway between the site's two points, whatever contact_point says.
    let want_at = 0.5 * (rod.positions[sites[0].first] + rod.positions[sites[0].second]);
    assert!((contact_point(&rod, &sites[0]) - want_at).length() < 1e-12);
    let want_label = contact_label(&sites[0]);
    assert_eq!(
        want_label,
        format!("points {}-{}", sites[0].first, sites[0].second)
    );
    // Rerun: one labelled point.
    let pts = rrd_rows::<Position3D>(
        &rrd,
        names::CONTACTS,
        Points3D::descriptor_positions().component,
    );
    let labels = rrd_rows::<Text>(
        &rrd,
        names::CONTACTS,
        Points3D::descriptor_labels().component,
    );
    assert_eq!(pts.len(), 1);
    assert_eq!(pts[0].1.len(), 1);
    assert!((widen(pts[0].1[0].0 .0) - want_at).length() < 1e-5);
    assert_eq!(
        labels[0]
            .1
            .iter()
            .map(|t| t.0.to_string())
            .collect::<Vec<_>>(),
        std::slice::from_ref(&want_label)
    );
    // Foxglove: a sphere and a text.
    let bytes = std::fs::read(&mcap).expect("read");
    let mut seen = 0;
    for msg in mcap::MessageStream::new(&bytes).expect("stream") {
        let msg = msg.expect("message");
        if msg.channel.topic != TOPIC_SCENE {
            continue;
        }
        let v: Value = serde_json::from_slice(&msg.data).expect("json");
        let e = v["entities"]
            .as_array()
            .and_then(|e| e.iter().find(|e| e["id"] == names::CONTACTS))
            .expect("the contacts entity");
        assert_eq!(e["spheres"].as_array().map(|s| s.len()), Some(1));
        assert_eq!(e["texts"][0]["text"], want_label.as_str());
        let at = &e["spheres"][0]["pose"]["position"];
        let at = DVec3::new(
            at["x"].as_f64().unwrap(),
            at["y"].as_f64().unwrap(),
            at["z"].as_f64().unwrap(),
        );
        assert!((at - want_at).length() < 1e-12);
        seen += 1;
    }
    assert_eq!(seen, 1);
}
