//! Every output on its own schedule (docs/recordings.md, "Schedules"): the
//! drawing, the full-precision state and the scalars of a recording, each
//! recorder's own schedules, the flush and the checkpoint, set in the scene
//! and refused in one line when malformed.

use crate::common;

use common::{ibrod, ibrod_ok, SMALL};
use ibrod::model::Model;
use ibrod::record::mcap_log::{TOPIC_ENERGY, TOPIC_SCENE, TOPIC_STATE};
use ibrod::record::memory::MemoryRecorder;
use ibrod::scene::Scene;
use ibrod::simulation::{Output, RecordSchedules, Schedule, Simulation, StopCriteria};
use std::collections::BTreeMap;
use std::path::Path;

/// The steps at which each topic of an MCAP file has a message, from its
/// messages' `step` field.
fn steps_by_topic(path: &Path) -> BTreeMap<String, Vec<u64>> {
    let bytes = std::fs::read(path).expect("read mcap");
    let mut out: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("json");
        let step = v["step"].as_u64().or_else(|| {
            // The scene update carries its step in the entities' id only;
            // its log time is the simulated time.
            Some((m.log_time as f64 * 1e-9 / 0.02).round() as u64)
        });
        out.entry(m.channel.topic.clone()).or_default().extend(step);
    }
    out
}

fn with_small(args: &[&str]) -> Vec<String> {
    args.iter()
        .chain(SMALL.iter())
        .map(|s| s.to_string())
        .collect()
}

fn run_ok(dir: &Path, args: &[&str]) {
    let args = with_small(args);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    ibrod_ok(dir, &args);
}

#[test]
fn the_drawing_the_state_and_the_scalars_keep_their_own_schedules() {
    let dir = common::tempdir();
    let d = dir.path();
    run_ok(
        d,
        &[
            "run",
            "loop",
            "--quiet",
            "--until",
            "1",
            "--set",
            "record.every=10",
            "--set",
            "record.state_every=\"5 steps\"",
            "--set",
            "record.scalars_every=\"0.1 s\"",
            "--out",
            "a.mcap",
        ],
    );
    let steps = steps_by_topic(&d.join("a.mcap"));
    let every = |n: u64| (0..=50).step_by(n as usize).collect::<Vec<u64>>();
    assert_eq!(steps[TOPIC_SCENE], every(10), "drawing every 10 steps");
    assert_eq!(steps[TOPIC_STATE], every(5), "state every 5 steps");
    // 0.1 s of simulated time is 5 steps of 0.02 s.
    assert_eq!(steps[TOPIC_ENERGY], every(5), "scalars every 0.1 s");
    // The reader gives the full-precision frames.
    let rec = ibrod::playback::read_recording(&d.join("a.mcap")).expect("read");
    let frames: Vec<u64> = rec.geometry.iter().map(|g| g.step).collect();
    assert_eq!(frames, every(5));
    // The first and last state always: 37 steps is not a multiple of 10.
    run_ok(
        d,
        &[
            "run",
            "loop",
            "--quiet",
            "--steps",
            "37",
            "--set",
            "record.every=10",
            "--out",
            "b.mcap",
        ],
    );
    let steps = steps_by_topic(&d.join("b.mcap"));
    assert_eq!(steps[TOPIC_SCENE], [0, 10, 20, 30, 37]);
    assert_eq!(steps[TOPIC_STATE], [0, 10, 20, 30, 37]);
    assert_eq!(steps[TOPIC_ENERGY].len(), 38);
}

#[test]
fn each_recorder_may_have_schedules_of_its_own() {
    let mut scene = Scene::load("loop").expect("preset");
    for s in SMALL.chunks(2) {
        scene.set(s[1]).expect("set");
    }
    let scene = scene.validate().expect("valid");
    let mut sim = Simulation::new(
        Model::new(scene.model),
        scene.time_step,
        StopCriteria {
            end_time: 0.5,
            max_steps: None,
            wall_time: None,
        },
    );
    let (mut a, mut b) = (MemoryRecorder::default(), MemoryRecorder::default());
    let mut outputs = [
        Output {
            recorder: &mut a,
            schedules: RecordSchedules {
                scalars: Schedule::Steps(4),
                drawing: Schedule::Never,
                state: Schedule::Steps(2),
            },
        },
        Output {
            recorder: &mut b,
            schedules: RecordSchedules {
                scalars: Schedule::EVERY_STEP,
                drawing: Schedule::Never,
                state: Schedule::SimTime(0.2),
            },
        },
    ];
    sim.run_outputs(&scene.run_facts(), &mut outputs, None)
        .expect("run");
    let frames = |r: &MemoryRecorder| r.geometry.iter().map(|g| g.step).collect::<Vec<_>>();
    let rows = |r: &MemoryRecorder| r.scalars.iter().map(|g| g.step).collect::<Vec<_>>();
    assert_eq!(
        frames(&a),
        (0..=25).step_by(2).chain([25]).collect::<Vec<_>>()
    );
    assert_eq!(frames(&b), [0, 10, 20, 25]);
    assert_eq!(
        rows(&a),
        (0..=24).step_by(4).chain([25]).collect::<Vec<_>>()
    );
    assert_eq!(rows(&b), (0..=25).collect::<Vec<_>>());
}

#[test]
fn a_flush_on_a_step_schedule_makes_the_same_scene_give_the_same_bytes() {
    let dir = common::tempdir();
    let d = dir.path();
    for name in ["one.mcap", "two.mcap"] {
        run_ok(
            d,
            &[
                "run",
                "loop",
                "--quiet",
                "--steps",
                "60",
                "--set",
                "record.flush_every=\"20 steps\"",
                "--out",
                name,
            ],
        );
    }
    let (one, two) = (
        std::fs::read(d.join("one.mcap")).unwrap(),
        std::fs::read(d.join("two.mcap")).unwrap(),
    );
    assert!(one == two, "the same scene twice gave different bytes");
}

#[test]
fn the_scene_names_the_checkpoint_and_its_schedule() {
    let dir = common::tempdir();
    let d = dir.path();
    run_ok(
        d,
        &[
            "run",
            "loop",
            "--quiet",
            "--steps",
            "30",
            "--set",
            "checkpoint.file=\"ck/run.ckpt\"",
            "--set",
            "checkpoint.every=\"10 steps\"",
        ],
    );
    let c = ibrod::checkpoint::read(&d.join("ck/run.ckpt")).expect("the scene's checkpoint");
    assert_eq!(c.header.steps, 30);
    let plan = c.header.plan.expect("the run's plan");
    assert_eq!(plan.max_steps, Some(30));
}

#[test]
fn a_malformed_schedule_is_refused_naming_the_key_and_the_forms() {
    let dir = common::tempdir();
    let d = dir.path();
    for (set, value) in [
        ("record.every=0", "0"),
        ("record.every=\"5 parsecs\"", "5 parsecs"),
        ("record.scalars_every=\"-1 s\"", "-1 s"),
        ("checkpoint.every=\"0 s wall\"", "0 s wall"),
        ("record.state_every=\"sometimes\"", "sometimes"),
    ] {
        let key = set.split('=').next().unwrap();
        let out = ibrod(d, &["run", "loop", "--set", set]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        for must in [key, value, "steps", "wall"] {
            assert!(err.contains(must), "{set}: {err} lacks {must}");
        }
    }
}
