//! Headless recording tests: runs a small model into the memory, Rerun and
//! MCAP recorders, reads the files back and compares.

use crate::common;

use glam::{DMat3, DVec3};
use ibrod::grid::Grid;
use ibrod::model::{Model, ModelConfig, RodGeometry};
use ibrod::playback::{read_recording, Recording};
use ibrod::record::mcap_log::{
    McapRecorder, SCENE_UPDATE_SCHEMA, TOPIC_CURVATURE, TOPIC_DIAGNOSTICS, TOPIC_ENERGY,
    TOPIC_SCENE, TOPIC_STATE, TOPIC_TRIADS, TOPIC_TWIST_DENSITY,
};
use ibrod::record::memory::MemoryRecorder;
use ibrod::record::rrd::RerunRecorder;
use ibrod::record::schema::{Quantity, FIELDS};
use ibrod::record::{names, open_recorder, Format, Recorder, RunFacts, Streams};
use ibrod::simulation::{Simulation, StopCriteria};
use ibrod::time_step::TimeStep;
use serde_json::Value;
use std::path::Path;

const RIBBON_WIDTH: f64 = 0.2;
const TRIAD_LENGTH: f64 = 0.3;
const EVERY: u64 = 3;

fn config() -> ModelConfig {
    ModelConfig {
        grid: Grid::new(16, 10.0),
        kernel_cells: 1,
        geometry: RodGeometry {
            length: 6.0,
            points: 32,
            perturbation: 1e-2,
            offset: glam::DVec3::ZERO,
            ..RodGeometry::default()
        },
        scheme: ibrod::model::Scheme::Euler,
        ..ModelConfig::default()
    }
}

fn info(cfg: &ModelConfig, streams: Streams) -> RunFacts {
    RunFacts {
        scene_name: "recordings-test".to_string(),
        description: "a short run for the recording tests".to_string(),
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
        triad_length: TRIAD_LENGTH,
        streams,
        every: EVERY,
        version: env!("CARGO_PKG_VERSION").to_string(),
    }
}

/// Runs 10 steps of 0.02 s with geometry every 3 steps into `recorders`.
fn run(streams: Streams, recorders: &mut [&mut dyn Recorder]) {
    let cfg = config();
    let info = info(&cfg, streams);
    let mut sim = Simulation::new(
        Model::new(cfg),
        TimeStep::Fixed(0.02),
        StopCriteria {
            end_time: 0.2,
            max_steps: None,
            wall_time: None,
        },
    );
    sim.schedules.record.drawing = ibrod::simulation::Schedule::Steps(EVERY);
    sim.schedules.record.state = ibrod::simulation::Schedule::Steps(EVERY);
    // Flushing with every drawing (not on the default wall-clock schedule)
    // makes the files' chunks, and so what a cut file still holds, the same
    // on a quick machine and a slow one.
    sim.schedules.flush = ibrod::simulation::Schedule::Steps(EVERY);
    sim.streams = streams;
    sim.run(&info, recorders, None).expect("the run succeeds");
}

fn run_all(dir: &Path, streams: Streams) -> (MemoryRecorder, Recording, Recording) {
    let mut mem = MemoryRecorder::default();
    let rrd_path = dir.join("run.rrd");
    let mcap_path = dir.join("run.mcap");
    let mut rrd = RerunRecorder::new(&rrd_path);
    let mut mcap = McapRecorder::new(&mcap_path);
    run(streams, &mut [&mut mem, &mut rrd, &mut mcap]);
    let r = read_recording(&rrd_path).expect("rrd reads back");
    let m = read_recording(&mcap_path).expect("mcap reads back");
    (mem, r, m)
}

fn max_abs(a: DVec3, b: DVec3) -> f64 {
    (a - b).abs().max_element()
}

fn orthonormality(d: &DMat3) -> f64 {
    let e = d.transpose() * *d - DMat3::IDENTITY;
    e.to_cols_array().iter().fold(0.0f64, |a, v| a.max(v.abs()))
}

fn check_against_memory(mem: &MemoryRecorder, rec: &Recording, tol: f64) {
    let what = rec.format.name();
    assert!(!rec.truncated, "{what}: a finished file is not truncated");
    assert_eq!(rec.facts.scene_name, "recordings-test", "{what}");
    // The run's facts, as the recorders were told them.
    assert_eq!(Some(&rec.facts), mem.info.as_ref(), "{what}");
    assert!(rec.facts_complete, "{what}");
    // One scalar row per step (0..=10).
    assert_eq!(rec.scalars.len(), 11, "{what}: one energy row per step");
    assert_eq!(rec.scalars.len(), mem.scalars.len());
    for (a, b) in rec.scalars.iter().zip(&mem.scalars) {
        assert_eq!(a.step, b.step, "{what}");
        assert!(
            (a.time - b.time).abs() < 1e-9,
            "{what}: time {} vs {}",
            a.time,
            b.time
        );
        assert_eq!(
            a.values, b.values,
            "{what}: energies and diagnostics are f64 in both formats"
        );
    }
    // Geometry every 3 steps plus first and last.
    let steps: Vec<u64> = rec.geometry.iter().map(|g| g.step).collect();
    assert_eq!(steps, vec![0, 3, 6, 9, 10], "{what}");
    assert_eq!(rec.geometry.len(), mem.geometry.len());
    for (a, b) in rec.geometry.iter().zip(&mem.geometry) {
        assert_eq!(a.step, b.step);
        assert!((a.time - b.time).abs() < 1e-9, "{what}");
        assert_eq!(a.positions.len(), b.positions.len(), "{what}");
        assert_eq!(a.triads.len(), b.triads.len(), "{what}");
        assert_eq!(a.strains.len(), b.strains.len(), "{what}");
        for (x, y) in a.positions.iter().zip(&b.positions) {
            assert!(
                max_abs(*x, *y) <= tol * y.abs().max_element().max(1.0),
                "{what}: position {x} vs {y}"
            );
        }
        for (d, e) in a.triads.iter().zip(&b.triads) {
            for i in 0..3 {
                assert!(
                    max_abs(d.col(i), e.col(i)) <= tol,
                    "{what}: triad {d} vs {e}"
                );
            }
            assert!(
                orthonormality(d) < 1e-10f64.max(10.0 * tol),
                "{what}: triad not orthonormal: {}",
                orthonormality(d)
            );
        }
        for (o, p) in a.strains.iter().zip(&b.strains) {
            assert!(
                max_abs(*o, *p) <= tol * p.abs().max_element().max(1.0),
                "{what}: strain {o} vs {p}"
            );
        }
    }
    // Ribbon = X + w D1.
    assert_eq!(
        rec.ribbons.len(),
        rec.geometry.len(),
        "{what}: a ribbon per geometry frame"
    );
    for (ribbon, g) in rec.ribbons.iter().zip(&mem.geometry) {
        assert_eq!(ribbon.step, g.step);
        assert_eq!(ribbon.vertices.len(), 2 * g.positions.len());
        for (k, (x, d)) in g.positions.iter().zip(&g.triads).enumerate() {
            let scale = x.abs().max_element().max(1.0);
            assert!(
                max_abs(ribbon.vertices[2 * k], *x) <= tol * scale,
                "{what}: ribbon edge at X"
            );
            assert!(
                max_abs(ribbon.vertices[2 * k + 1], *x + RIBBON_WIDTH * d.x_axis) <= tol * scale,
                "{what}: ribbon = X + w D1"
            );
        }
    }
}

#[test]
fn rerun_and_mcap_read_back_equal_to_the_memory_recorder() {
    let dir = common::tempdir();
    let (mem, rrd, mcap) = run_all(dir.path(), Streams::default());
    let steps: Vec<u64> = mem.geometry.iter().map(|g| g.step).collect();
    assert_eq!(steps, vec![0, 3, 6, 9, 10]);
    // The run must move the rod, or the comparison proves little.
    let moved = max_abs(mem.geometry[4].positions[5], mem.geometry[0].positions[5]);
    assert!(moved > 0.0, "the rod did not move");

    check_against_memory(&mem, &mcap, 0.0);
    check_against_memory(&mem, &rrd, 2e-6);

    // An open rod has no linking number (closed rods only), and a free
    // rod no ends' streams.
    let mut entities: Vec<String> = FIELDS
        .iter()
        .filter(|f| !f.closed_only && f.group != ibrod::record::schema::Group::Ends)
        .map(|f| f.path.to_string())
        .collect();
    entities.extend(
        [
            names::CENTERLINE,
            names::RIBBON,
            names::TRIADS,
            names::TRIAD_SAMPLE,
            names::CONTACTS,
            names::TWIST_DENSITY,
            names::CURVATURE,
            "rod/strains",
            "box",
            "scene",
            "ibrod",
        ]
        .map(String::from),
    );
    entities.sort();
    let mut got = rrd.channels.clone();
    got.retain(|e| !e.is_empty());
    assert_eq!(got, entities, "rerun entity set");
    assert_eq!(
        mcap.channels,
        vec![
            TOPIC_DIAGNOSTICS,
            TOPIC_ENERGY,
            TOPIC_SCENE,
            TOPIC_CURVATURE,
            TOPIC_STATE,
            TOPIC_TRIADS,
            TOPIC_TWIST_DENSITY
        ],
        "mcap topic set"
    );
    assert_eq!(rrd.facts.triad_length, TRIAD_LENGTH);
    assert_eq!(mcap.facts.ribbon_width, RIBBON_WIDTH);

    for (path, f) in [
        (dir.path().join("run.rrd"), "rrd"),
        (dir.path().join("run.mcap"), "mcap"),
    ] {
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        eprintln!("{f}: {size} bytes for 11 steps, 5 geometry frames of 32 points");
        let summary =
            ibrod::playback::inspect::inspect(&path, &Default::default()).expect("inspect");
        assert!(
            summary.contains("recordings-test") && !summary.contains("WARNING"),
            "{summary}"
        );
        let one = ibrod::playback::inspect::inspect(
            &path,
            &ibrod::playback::inspect::InspectOptions {
                step: Some(9),
                json: true,
                ..Default::default()
            },
        )
        .expect("inspect --step 9 --json");
        let v: Value = serde_json::from_str(&one).expect("json");
        assert_eq!(v["points"].as_array().map(Vec::len), Some(32));
        assert!(v["scalars"]["energies"]["total"].is_number());
    }
}

#[test]
fn the_same_run_twice_gives_byte_identical_mcap_files() {
    let dir = common::tempdir();
    let a = dir.path().join("a.mcap");
    let b = dir.path().join("sub/b.mcap");
    for path in [&a, &b] {
        let mut rec = open_recorder(path).expect("recorder");
        run(Streams::default(), &mut [rec.as_mut()]);
    }
    let a = std::fs::read(a).expect("a");
    let b = std::fs::read(b).expect("b");
    assert!(!a.is_empty());
    assert!(
        a == b,
        "the two MCAP files differ ({} vs {} bytes)",
        a.len(),
        b.len()
    );
    // The summary (reordered by the recorder for determinism) keeps a valid CRC.
    let footer = mcap::read::footer(&a).expect("footer");
    let footer_start = a.len() - 8 - (1 + 8 + 20);
    let mut h = crc32fast::Hasher::new();
    h.update(&a[footer.summary_start as usize..footer_start + 1 + 8 + 16]);
    assert_eq!(h.finalize(), footer.summary_crc, "summary CRC");
    let summary = mcap::Summary::read(&a).expect("summary").expect("has one");
    assert_eq!(summary.channels.len(), 7);
    assert_eq!(summary.schemas.len(), 4);
}

#[test]
fn truncated_files_read_as_far_as_they_go() {
    let dir = common::tempdir();
    let (_, rrd, mcap) = run_all(dir.path(), Streams::default());
    for (full, name) in [(&rrd, "run.rrd"), (&mcap, "run.mcap")] {
        let bytes = std::fs::read(dir.path().join(name)).expect("read");
        let mut last_frames = 0;
        for percent in [35usize, 60, 85, 99] {
            let cut = dir.path().join(format!("cut{percent}-{name}"));
            std::fs::write(&cut, &bytes[..bytes.len() * percent / 100]).expect("write");
            let back =
                read_recording(&cut).unwrap_or_else(|e| panic!("{name} cut at {percent}%: {e}"));
            assert!(back.truncated, "{name} cut at {percent}% is truncated");
            assert!(
                back.geometry.len() >= last_frames && back.geometry.len() <= full.geometry.len()
            );
            for (a, b) in back.geometry.iter().zip(&full.geometry) {
                assert_eq!(a, b, "{name}: frames before the cut are intact");
            }
            // Not vacuous: with a flush after every drawing, a cut keeps
            // what was flushed before it (measured: at 35 % the Rerun file
            // gives 2 of 5 frames and 7 of 11 rows, the MCAP file 4 and 10;
            // at 60 % 4 and 5 frames; from 85 % on all 5 frames and 11 rows
            // in both formats).
            assert!(
                !back.geometry.is_empty(),
                "{name} at {percent}%: no frame read"
            );
            if percent >= 85 {
                assert_eq!(
                    back.geometry.len(),
                    full.geometry.len(),
                    "{name} at {percent}%"
                );
                assert_eq!(
                    back.scalars.len(),
                    full.scalars.len(),
                    "{name} at {percent}%"
                );
            } else {
                assert!(
                    !back.scalars.is_empty(),
                    "{name} at {percent}%: nothing read"
                );
            }
            // (Below 85 % a Rerun row may be partial: each series is its own
            // chunk, and a series not yet read back reads as 0.)
            if percent >= 85 {
                assert_eq!(
                    back.scalars, full.scalars,
                    "{name}: rows before the cut are intact"
                );
            }
            last_frames = back.geometry.len();
        }
    }
}

#[test]
fn only_the_chosen_streams_are_recorded() {
    let dir = common::tempdir();
    let mut streams = Streams::none();
    streams.enable("energies");
    streams.enable("triads");
    let (mem, rrd, mcap) = run_all(dir.path(), streams);
    assert_eq!(mem.scalars.len(), 11);
    for rec in [&rrd, &mcap] {
        assert_eq!(rec.scalars.len(), 11);
        assert_eq!(rec.geometry.len(), 5);
        assert!(rec.ribbons.is_empty());
        assert!(rec
            .scalars
            .iter()
            .all(|r| r.get(Quantity::Writhe).is_none() && r.get(Quantity::Twist).is_none()));
        assert!(rec.scalars.iter().all(|r| r.energies().is_some()));
    }
    assert!(
        !rrd.channels
            .iter()
            .any(|e| e.starts_with("diagnostics") || e == names::CENTERLINE || e == names::RIBBON),
        "{:?}",
        rrd.channels
    );
    assert!(rrd.channels.iter().any(|e| e == names::TRIADS));
    // Positions come back from the triad origins when there is no centerline.
    for (a, b) in rrd.geometry.iter().zip(&mem.geometry) {
        for (x, y) in a.positions.iter().zip(&b.positions) {
            assert!(max_abs(*x, *y) < 1e-5);
        }
    }
    assert!(
        !mcap.channels.iter().any(|t| t == TOPIC_DIAGNOSTICS),
        "{:?}",
        mcap.channels
    );
}

#[test]
fn unknown_extensions_and_unwritable_paths_are_refused() {
    let dir = common::tempdir();
    assert!(matches!(
        open_recorder(&dir.path().join("x.txt")),
        Err(ibrod::error::RecordError::UnknownFormat { .. })
    ));
    assert!(ibrod::record::check_writable("--out", &dir.path().join("deep/er/x.mcap")).is_ok());
    assert!(ibrod::record::check_writable("--out", &dir.path().join("x.avi")).is_err());
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, b"").expect("write");
    assert!(
        ibrod::record::check_writable("--out", &blocker.join("x.rrd")).is_err(),
        "a file is not a directory"
    );
    assert_eq!(Format::of(Path::new("A.RRD")), Some(Format::Rerun));
}

fn frame<'a>(
    rod: &'a ibrod::rod::Rod,
    loads: &'a ibrod::rod::RodLoads,
    energies: ibrod::record::Energies,
    geometry: bool,
) -> ibrod::record::Frame<'a> {
    ibrod::record::Frame {
        step: 0,
        time: 0.0,
        dt: 0.0,
        rod,
        loads,
        energies,
        diagnostics: ibrod::diagnostics::Diagnostics::default(),
        scalars: true,
        drawing: geometry,
        state: geometry,
    }
}

#[test]
fn a_run_error_is_recorded_and_nan_is_refused() {
    use ibrod::record::{Energies, RunEnd};
    let dir = common::tempdir();
    let cfg = config();
    let info = info(&cfg, Streams::default());
    let model = Model::new(cfg);
    let rod = model.rod().clone();
    let loads = model.loads();
    for name in ["e.rrd", "e.mcap"] {
        let path = dir.path().join(name);
        let mut r = open_recorder(&path).expect("recorder");
        r.begin(&info).expect("begin");
        r.record(&frame(&rod, loads, Energies::default(), true))
            .expect("a finite frame records");
        let mut bad = rod.clone();
        bad.positions[3].y = f64::NAN;
        assert!(matches!(
            r.record(&frame(&bad, loads, Energies::default(), true)),
            Err(ibrod::error::RecordError::NonFinite { .. })
        ));
        let e = Energies {
            kinetic: Some(f64::INFINITY),
            ..Energies::default()
        };
        assert!(
            r.record(&frame(&rod, loads, e, false)).is_err(),
            "{name}: infinite energy refused"
        );
        r.finish(&RunEnd {
            step: 0,
            time: 0.0,
            error: Some("unstable at step 1".to_string()),
        })
        .expect("finish");
        let back = read_recording(&path).expect("reads");
        assert!(!back.truncated, "{name}");
        assert_eq!(
            back.run_error.as_deref(),
            Some("unstable at step 1"),
            "{name}"
        );
        assert_eq!(back.geometry.len(), 1, "{name}");
    }
}

// ---------------------------------------------------------------------------
// A small JSON Schema validator for what Foxglove's schemas use: type,
// properties, required, items, oneOf/const, minimum/maximum.

fn validate(schema: &Value, v: &Value, at: &str, errors: &mut Vec<String>) {
    if let Some(t) = schema.get("type").and_then(Value::as_str) {
        let ok = match t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            "number" => v.is_number(),
            "integer" => v.is_i64() || v.is_u64(),
            _ => true,
        };
        if !ok {
            errors.push(format!("{at}: expected {t}, got {v}"));
            return;
        }
    }
    if let Some(c) = schema.get("const") {
        if c != v {
            errors.push(format!("{at}: expected const {c}, got {v}"));
        }
    }
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        let matching = options
            .iter()
            .filter(|o| {
                let mut e = Vec::new();
                validate(o, v, at, &mut e);
                e.is_empty()
            })
            .count();
        if matching != 1 {
            errors.push(format!("{at}: {v} matches {matching} of the oneOf options"));
        }
    }
    if let (Some(min), Some(x)) = (schema.get("minimum").and_then(Value::as_f64), v.as_f64()) {
        if x < min {
            errors.push(format!("{at}: {x} < minimum {min}"));
        }
    }
    if let (Some(max), Some(x)) = (schema.get("maximum").and_then(Value::as_f64), v.as_f64()) {
        if x > max {
            errors.push(format!("{at}: {x} > maximum {max}"));
        }
    }
    if let (Some(required), Some(obj)) = (
        schema.get("required").and_then(Value::as_array),
        v.as_object(),
    ) {
        for r in required.iter().filter_map(Value::as_str) {
            if !obj.contains_key(r) {
                errors.push(format!("{at}: missing required `{r}`"));
            }
        }
    }
    if let (Some(props), Some(obj)) = (
        schema.get("properties").and_then(Value::as_object),
        v.as_object(),
    ) {
        for (k, value) in obj {
            match props.get(k) {
                Some(s) => validate(s, value, &format!("{at}.{k}"), errors),
                None => errors.push(format!("{at}: `{k}` is not in the schema")),
            }
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), v.as_array()) {
        for (i, item) in arr.iter().enumerate() {
            validate(items, item, &format!("{at}[{i}]"), errors);
        }
    }
}

#[test]
fn mcap_scene_messages_validate_against_foxglove_scene_update_schema() {
    let dir = common::tempdir();
    let path = dir.path().join("v.mcap");
    let mut rec = McapRecorder::new(&path);
    run(Streams::default(), &mut [&mut rec]);
    let schema: Value = serde_json::from_str(SCENE_UPDATE_SCHEMA).expect("official schema parses");
    assert_eq!(schema["title"], "foxglove.SceneUpdate");
    // The validator rejects what it should.
    let mut e = Vec::new();
    validate(
        &schema,
        &serde_json::json!({"deletions": [], "entities": [{"id": 3}]}),
        "$",
        &mut e,
    );
    assert!(e.len() > 5, "{e:?}");

    let bytes = std::fs::read(&path).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("the file has a summary");
    let scene_channels: Vec<u16> = summary
        .channels
        .values()
        .filter(|c| c.topic == TOPIC_SCENE)
        .map(|c| {
            let s = c.schema.as_ref().expect("schema");
            assert_eq!(s.name, "foxglove.SceneUpdate");
            assert_eq!(s.encoding, "jsonschema");
            assert_eq!(&s.data[..], SCENE_UPDATE_SCHEMA.as_bytes());
            assert_eq!(c.message_encoding, "json");
            c.id
        })
        .collect();
    assert_eq!(scene_channels.len(), 1);
    let mut count = 0;
    let mut last_time = 0;
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        assert_eq!(m.log_time, m.publish_time);
        assert!(m.log_time >= last_time, "log times are in order");
        last_time = m.log_time;
        if m.channel.topic != TOPIC_SCENE {
            continue;
        }
        count += 1;
        let v: Value = serde_json::from_slice(&m.data).expect("json");
        let mut errors = Vec::new();
        validate(&schema, &v, "$", &mut errors);
        assert!(errors.is_empty(), "SceneUpdate invalid: {errors:?}");
        let ids: Vec<&str> = v["entities"]
            .as_array()
            .expect("entities")
            .iter()
            .filter_map(|e| e["id"].as_str())
            .collect();
        assert_eq!(
            ids,
            vec![
                names::CENTERLINE,
                names::RIBBON,
                names::TRIAD_SAMPLE,
                names::CONTACTS,
                "box"
            ]
        );
        let ns = v["entities"][0]["timestamp"]["sec"].as_u64().unwrap_or(0) * 1_000_000_000
            + v["entities"][0]["timestamp"]["nsec"].as_u64().unwrap_or(0);
        assert_eq!(ns, m.log_time);
    }
    assert_eq!(count, 5, "one SceneUpdate per geometry frame");
    // The scene is in a metadata record.
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == "scene")
        .expect("scene metadata");
    let meta = mcap::read::metadata(&bytes, index).expect("metadata");
    assert!(meta.metadata["toml"].contains("points = 32"));
    assert_eq!(meta.metadata["version"], env!("CARGO_PKG_VERSION"));
}

#[test]
fn a_killed_run_leaves_both_files_readable() {
    let dir = common::tempdir();
    let rrd = dir.path().join("a.rrd");
    let mcap = dir.path().join("b.mcap");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_ibrod"))
        .args([
            "run",
            "loop",
            "--set",
            "fluid.grid=32",
            "--set",
            "kernel.width=0.3125",
            "--set",
            "time.end=1000",
            "--out",
        ])
        .arg(&rrd)
        .arg("--out")
        .arg(&mcap)
        .arg("--quiet")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn ibrod run");
    // Wait until both files hold at least one frame (at most 60 s), then ~3 s more.
    let start = std::time::Instant::now();
    let ready = |p: &Path| {
        read_recording(p)
            .map(|r| !r.geometry.is_empty())
            .unwrap_or(false)
    };
    while !(ready(&rrd) && ready(&mcap)) {
        if let Ok(Some(status)) = child.try_wait() {
            let mut err = String::new();
            if let Some(mut s) = child.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut s, &mut err);
            }
            panic!("ibrod run exited early with {status}: {err}");
        }
        assert!(start.elapsed().as_secs() < 60, "no frames after 60 s");
        std::thread::sleep(std::time::Duration::from_millis(200));
    }
    std::thread::sleep(std::time::Duration::from_secs(3));
    child.kill().expect("SIGKILL");
    let _ = child.wait();
    for path in [&rrd, &mcap] {
        let rec = read_recording(path).expect("a killed run's file reads");
        assert!(rec.truncated, "{}: reported truncated", path.display());
        assert!(
            !rec.geometry.is_empty(),
            "{}: at least one geometry frame",
            path.display()
        );
        assert!(!rec.scalars.is_empty());
        assert_eq!(rec.facts.scene_name, "loop");
        let text = ibrod::playback::inspect::inspect(path, &Default::default()).expect("inspect");
        assert!(text.starts_with("WARNING"), "{text}");
        eprintln!(
            "{}: {} geometry frames, {} rows after the kill",
            path.display(),
            rec.geometry.len(),
            rec.scalars.len()
        );
    }
}

/// Recording cost on a larger model; `cargo test --release --test suite recordings:: -- --ignored --nocapture`.
#[test]
#[ignore]
fn measure_recording_overhead() {
    let dir = common::tempdir();
    let cfg = ModelConfig {
        grid: Grid::new(32, 10.0),
        geometry: RodGeometry {
            length: 6.0,
            points: 120,
            perturbation: 1e-2,
            offset: glam::DVec3::ZERO,
            ..RodGeometry::default()
        },
        scheme: ibrod::model::Scheme::Euler,
        ..ModelConfig::default()
    };
    let steps = 60u64;
    let every = 10;
    let mut infos = info(&cfg, Streams::default());
    infos.every = every;
    let time = |recorders: &mut [&mut dyn Recorder]| {
        let mut sim = Simulation::new(
            Model::new(cfg),
            TimeStep::Fixed(0.001),
            StopCriteria {
                end_time: 1.0,
                max_steps: Some(steps),
                wall_time: None,
            },
        );
        sim.schedules.record.drawing = ibrod::simulation::Schedule::Steps(every);
        sim.schedules.record.state = ibrod::simulation::Schedule::Steps(every);
        let t = std::time::Instant::now();
        sim.run(&infos, recorders, None).expect("run");
        t.elapsed().as_secs_f64()
    };
    let bare = time(&mut []);
    let rrd_path = dir.path().join("m.rrd");
    let mcap_path = dir.path().join("m.mcap");
    let mut rrd = RerunRecorder::new(&rrd_path);
    let with_rrd = time(&mut [&mut rrd]);
    let mut mcap = McapRecorder::new(&mcap_path);
    let with_mcap = time(&mut [&mut mcap]);
    let size = |p: &Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    eprintln!(
        "32^3, 120 points, {steps} steps, geometry every {every}: bare {:.3} s",
        bare
    );
    eprintln!(
        "  rrd:  {:.3} s (+{:.2} ms/step), {} bytes",
        with_rrd,
        1e3 * (with_rrd - bare) / steps as f64,
        size(&rrd_path)
    );
    eprintln!(
        "  mcap: {:.3} s (+{:.2} ms/step), {} bytes",
        with_mcap,
        1e3 * (with_mcap - bare) / steps as f64,
        size(&mcap_path)
    );
}

/// Files of the run's facts as ibrod 0.1.0 first stored them (Rerun: the
/// numbers as scalar components; MCAP: the scene name under `name`), made by
/// `ibrod run loop --steps 2 --threads 1 --set fluid.grid=16 --set
/// kernel.width=0.625 --set rod.points=24 --set
/// 'record.streams=["centerline","energies"]' --out older.rrd --out
/// older.mcap`: they read with every fact, each equal to what their own
/// scene gives, and draw.
#[test]
fn recordings_with_the_first_layout_of_the_facts_read_every_fact() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    for name in ["older.rrd", "older.mcap"] {
        let rec = read_recording(&dir.join(name)).expect(name);
        assert!(!rec.truncated, "{name}");
        assert!(rec.facts_complete, "{name}");
        // Keys retired since these files were made are left out of their
        // stored scene before it is read as today's.
        let mut stored: toml::Table = toml::from_str(&rec.facts.scene_toml).expect(name);
        for (key, _) in ibrod::scene::RETIRED {
            let (table, leaf) = key.split_once('.').expect("dotted");
            if let Some(t) = stored.get_mut(table).and_then(|t| t.as_table_mut()) {
                t.remove(leaf);
            }
        }
        let scene = ibrod::scene::Scene::from_toml(&toml::to_string(&stored).expect(name), name)
            .and_then(|s| s.validate())
            .expect(name);
        let want = RunFacts {
            version: "0.1.0".into(),
            // The text as stored, retired keys and all.
            scene_toml: rec.facts.scene_toml.clone(),
            ..scene.run_facts()
        };
        assert_eq!(rec.facts, want, "{name}");
        assert_eq!(rec.facts.scene_name, "loop", "{name}");
        assert_eq!(rec.facts.n_points, 24, "{name}");
        assert_eq!(rec.facts.grid_n, 16, "{name}");
        assert_eq!(rec.geometry.len(), 2, "{name}");
        assert_eq!(rec.scalars.len(), 3, "{name}");
        let facts = rec.draw_facts().expect(name);
        assert_eq!(facts.kernel_width, 0.625, "{name}");
        let text =
            ibrod::playback::inspect::inspect(&dir.join(name), &Default::default()).expect(name);
        assert!(text.contains("written by ibrod 0.1.0"), "{name}: {text}");
    }
}

/// What a run reports of each recording after a fault is read back from
/// the file: complete (its footer written) with its last step, truncated
/// with the last step it holds, or nothing readable.
#[test]
fn a_recording_read_back_is_complete_truncated_or_unreadable() {
    use ibrod::playback::{file_state, FileState};
    let dir = common::tempdir();
    let (_, rrd, _) = run_all(dir.path(), Streams::default());
    let last = rrd.step_range().map(|(_, b)| b);
    for name in ["run.rrd", "run.mcap"] {
        let path = dir.path().join(name);
        assert_eq!(
            file_state(&path),
            FileState::Complete { last_step: last },
            "{name}"
        );
        let bytes = std::fs::read(&path).expect("read");
        let cut = dir.path().join(format!("cut-{name}"));
        std::fs::write(&cut, &bytes[..bytes.len() * 85 / 100]).expect("write");
        match file_state(&cut) {
            FileState::Truncated { last_step } => {
                assert!(
                    last_step.is_some() && last_step <= last,
                    "{name}: {last_step:?}"
                )
            }
            other => panic!("{name} cut short reads as {other:?}"),
        }
        let junk = dir.path().join(format!("junk-{name}"));
        std::fs::write(&junk, b"not a recording").expect("write");
        assert!(
            matches!(file_state(&junk), FileState::Unreadable(_)),
            "{name}"
        );
    }
    // A device is not read back (a link to /dev/full never ends).
    if Path::new("/dev/full").exists() {
        let link = dir.path().join("full.mcap");
        std::os::unix::fs::symlink("/dev/full", &link).expect("symlink");
        assert_eq!(
            file_state(&link),
            FileState::Unreadable("not a regular file".into())
        );
    }
}
