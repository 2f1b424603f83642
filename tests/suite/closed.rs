//! Closed rods: the twisted-ring presets validate, record to both
//! formats with the closing segment drawn and read back; bad ring keys get
//! one line and exit code 2; the linking number Lk = Tw + Wr of a ring that
//! buckles stays put while twist and writhe trade.

use crate::common;

use ibrod::playback::read_recording;
use ibrod::record::mcap_log::TOPIC_SCENE;
use ibrod::record::names;
use ibrod::record::schema::Quantity;
use ibrod::run::{run_scene, RunOptions};
use ibrod::scene::Scene;
use ibrod::study::ring::run_ring;
use serde_json::Value;

use common::ibrod;

/// The small-grid ring: 16³ (c = h = 0.625 cm), 40 points.
const SMALL: [&str; 3] = ["fluid.grid=16", "kernel.width=0.625", "rod.points=40"];

#[test]
fn closed_preset_records_both_formats_with_the_closing_segment_and_reads_back() {
    for scheme in ["midpoint", "trapezoidal"] {
        closed_preset_records(scheme);
    }
}

fn closed_preset_records(scheme: &str) {
    let dir = common::tempdir();
    let rrd = dir.path().join("ring.rrd");
    let mcap = dir.path().join("ring.mcap");
    let mut scene = Scene::load("twisted-ring-coil").expect("preset");
    for s in SMALL {
        scene.set(s).expect("set");
    }
    scene.set("record.every=2").expect("set");
    scene.set(&format!("time.scheme={scheme}")).expect("set");
    let scene = scene.validate().expect("valid");
    assert!(scene.model.geometry.closed);
    let opts = RunOptions {
        steps: Some(6),
        outputs: vec![rrd.clone(), mcap.clone()],
        ..Default::default()
    };
    let (summary, _) = run_scene(&scene, &opts, None).expect("run");
    assert!(summary.diagnostics.linking.is_some());
    for path in [&rrd, &mcap] {
        let rec = read_recording(path).expect("read");
        assert!(rec.facts.closed, "{}", path.display());
        assert_eq!(rec.geometry.len(), 4, "steps 0, 2, 4, 6");
        for f in &rec.geometry {
            // Each point once (the drawn repeat of X_0 is dropped), and one
            // strain per segment: M segments for M points.
            assert_eq!(f.positions.len(), 40);
            assert_eq!(f.triads.len(), 40);
            assert_eq!(f.strains.len(), 40);
        }
        assert_eq!(rec.scalars.len(), 7);
        for r in &rec.scalars {
            let (lk, wr, tw) = (
                r.get(Quantity::Linking).expect("linking"),
                r.get(Quantity::Writhe).expect("writhe"),
                r.get(Quantity::Twist).expect("twist"),
            );
            assert!((lk - (tw + wr)).abs() < 1e-12);
            // The discrete twist Σ ΔD1·D2 of p turns over M segments is
            // about p (1 - (πp/M)²/6): 4.87 for p = 5, M = 40.
            assert!((lk - 4.87).abs() < 0.02, "Lk = {lk}");
        }
        let text = ibrod::playback::inspect::inspect(
            path,
            &ibrod::playback::inspect::InspectOptions {
                step: Some(4),
                ..Default::default()
            },
        )
        .expect("inspect");
        assert!(text.contains("linking="), "{text}");
    }
    // The rrd file's f32 points are the mcap file's f64 ones, rounded.
    let (a, b) = (
        read_recording(&rrd).expect("rrd"),
        read_recording(&mcap).expect("mcap"),
    );
    for (fa, fb) in a.geometry.iter().zip(&b.geometry) {
        for (x, y) in fa.positions.iter().zip(&fb.positions) {
            assert!((*x - *y).length() < 1e-5);
        }
    }
    // The Foxglove scene draws the closing segment: the centerline strip
    // ends where it starts, and the ribbon has a quad per segment, the last
    // joining point M-1 to point 0.
    let bytes = std::fs::read(&mcap).expect("read");
    let mut scenes = 0;
    for m in mcap::MessageStream::new(&bytes).expect("stream") {
        let m = m.expect("message");
        if m.channel.topic != TOPIC_SCENE {
            continue;
        }
        scenes += 1;
        let v: Value = serde_json::from_slice(&m.data).expect("json");
        let entity = |id: &str| {
            v["entities"]
                .as_array()
                .expect("entities")
                .iter()
                .find(|e| e["id"] == id)
                .cloned()
                .expect("entity")
        };
        let line = &entity(names::CENTERLINE)["lines"][0]["points"];
        let pts = line.as_array().expect("points");
        assert_eq!(pts.len(), 41);
        assert_eq!(pts[0], pts[40]);
        let idx = entity(names::RIBBON)["triangles"][0]["indices"]
            .as_array()
            .expect("indices")
            .iter()
            .map(|i| i.as_u64().expect("index"))
            .collect::<Vec<_>>();
        assert_eq!(idx.len(), 6 * 40);
        assert_eq!(&idx[6 * 39..], &[78, 79, 0, 79, 1, 0]);
    }
    assert_eq!(scenes, 4);
}

#[test]
fn bad_ring_keys_get_one_line_and_exit_2() {
    let dir = common::tempdir();
    for (args, want) in [
        (
            vec!["run", "twisted-ring", "--set", "rod.closed=maybe"],
            vec!["rod.closed", "maybe", "true or false"],
        ),
        (
            vec!["run", "loop", "--set", "rod.ring_twist_turns=3"],
            vec!["rod.ring_twist_turns", "3", "closed rod only"],
        ),
        (
            vec!["run", "twisted-ring", "--set", "rod.length=30"],
            vec!["rod.length", "30", "diameter"],
        ),
        (
            vec!["run", "twisted-ring", "--set", "rod.ring_twist_turns=five"],
            vec!["rod.ring_twist_turns", "five", "number"],
        ),
        (
            vec!["run", "twisted-ring", "--set", "rod.ring_twist_turns=2.5"],
            vec!["rod.ring_twist_turns", "2.5", "whole number"],
        ),
        (
            vec!["run", "loop", "--set", "rod.ring_seed=0.01"],
            vec!["rod.ring_seed", "0.01", "closed rod only"],
        ),
    ] {
        let out = ibrod(dir.path(), &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        for w in want {
            assert!(err.contains(w), "{args:?}: `{w}` not in {err}");
        }
    }
}

/// Lk may move by at most this much over the run, turns.
const LINKING_TOLERANCE: f64 = 0.05;

#[test]
fn linking_number_stays_put_while_the_buckling_ring_trades_twist_for_writhe() {
    // A larger ε and a seed of Michell's mode make the ring buckle within
    // the run (at 32³ it takes 70 s from IBAMR's ε = 1e-3 alone).
    let sets: Vec<String> = [
        "fluid.grid=32",
        "kernel.width=0.3125",
        "rod.points=100",
        "time.step=0.01",
        "rod.perturbation=0.05",
        "rod.ring_seed=0.01",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let r = run_ring("twisted-ring-coil", &sets, 5.0, LINK_TEST_END, true).expect("run");
    let lk = r.linking.expect("linking traced");
    eprintln!(
        "Lk(0) {:.5}, max drift {:.3e}, Wr {:?}, Tw {:?}, max out of plane {:.3} cm",
        lk.initial, lk.max_drift, lk.writhe_range, lk.twist_range, r.max_out_of_plane
    );
    // p (1 - (πp/M)²/6) = 4.979 for p = 5, M = 100.
    assert!((lk.initial - 4.979).abs() < 0.01, "Lk(0) = {}", lk.initial);
    assert!(
        lk.max_drift < LINKING_TOLERANCE,
        "max |Lk - Lk(0)| = {}",
        lk.max_drift
    );
    // The ring buckled: writhe grew from 0 and the twist fell by as much.
    let dwr = lk.writhe_range.1 - lk.writhe_range.0;
    let dtw = lk.twist_range.1 - lk.twist_range.0;
    assert!(r.buckled(), "max out of plane {}", r.max_out_of_plane);
    assert!(dwr > 0.5 && dtw > 0.5, "Wr range {dwr}, Tw range {dtw}");
}

/// End time of the linking test, s.
const LINK_TEST_END: f64 = 50.0;
