//! The stream schema round trip: every field of `ibrod::record::schema::FIELDS`
//! written by both recorders comes back from both readers with its own
//! value, and a field whose stream is off (or that does not apply) reads
//! back absent, never as 0.

use crate::common;

use ibrod::diagnostics::Diagnostics;
use ibrod::grid::Grid;
use ibrod::model::{Model, ModelConfig, RodGeometry};
use ibrod::playback::read_recording;
use ibrod::record::memory::MemoryRecorder;
use ibrod::record::schema::{Sample, FIELDS};
use ibrod::record::{open_recorder, Energies, Frame, Recorder, RunEnd, RunFacts, Streams};
use ibrod::rod::ElasticEnergy;

/// A state whose every field has a value of its own.
fn sample(dt: f64) -> Sample {
    Sample {
        energies: Energies {
            elastic: ElasticEnergy {
                bend: 1.5,
                twist: 2.25,
                shear: 3.125,
                stretch: 4.0625,
            },
            kinetic: Some(5.5),
        },
        diagnostics: Diagnostics {
            twist: 6.1,
            excess_twist: 7.2,
            writhe: Some(8.3),
            linking: Some(9.4),
            contact_sites: Some(3),
            orthonormality_error: 1.1e-15,
            stretch_error: 2.2e-5,
            tangent_misalignment: 3.3e-7,
            max_curvature: 0.75,
            ends: Some(ibrod::diagnostics::EndDiagnostics {
                start_force: -1.25,
                end_force: 1.375,
                start_torque: -0.625,
                end_torque: 0.6875,
                tether_energy: 0.03125,
                work: 2.75,
                contact_energy: Some(0.015625),
                extension: 6.0625,
                imposed_turns: 1.875,
                twist: 1.0625,
                writhe: Some(0.4375),
                linking: Some(2.3125),
            }),
        },
        dt,
    }
}

fn info(grid: Grid, streams: Streams, closed: bool) -> RunFacts {
    RunFacts {
        scene_name: "schema-test".into(),
        description: String::new(),
        scene_toml: String::new(),
        started_from: String::new(),
        grid_n: grid.n,
        box_side: grid.side,
        kernel_width: grid.h,
        spacing: 0.4,
        scheme: "euler".into(),
        fluid_model: ibrod::model::FluidModel::NavierStokes,
        n_points: 16,
        closed,
        ribbon_width: 0.1,
        triad_length: 0.1,
        streams,
        every: 1,
        version: env!("CARGO_PKG_VERSION").into(),
    }
}

#[test]
fn every_field_round_trips_through_both_formats_and_absent_stays_absent() {
    // The test means something only if no two fields share a value.
    let s = sample(0.0125);
    let mut values: Vec<f64> = FIELDS.iter().filter_map(|f| (f.get)(&s)).collect();
    assert_eq!(values.len(), FIELDS.len(), "every field has a value");
    values.sort_by(f64::total_cmp);
    values.dedup();
    assert_eq!(values.len(), FIELDS.len(), "two fields share a value");

    let cfg = ModelConfig {
        grid: Grid::new(16, 10.0),
        geometry: RodGeometry {
            length: 6.0,
            points: 16,
            ..RodGeometry::default()
        },
        scheme: ibrod::model::Scheme::Euler,
        ..ModelConfig::default()
    };
    let grid = cfg.grid;
    let model = Model::new(cfg);
    let (rod, loads) = (model.rod().clone(), model.loads().clone());
    let mut sets = vec![Streams::default(), Streams::none()];
    for name in ["energies", "diagnostics", "topology", "ends"] {
        let mut one = Streams::none();
        one.enable(name);
        sets.push(one);
    }
    let dir = common::tempdir();
    for streams in sets {
        for closed in [false, true] {
            let info = info(grid, streams, closed);
            let mut mem = MemoryRecorder::default();
            for ext in ["rrd", "mcap"] {
                let path = dir.path().join(format!("s.{ext}"));
                let mut r = open_recorder(&path).expect("recorder");
                let recorders: [&mut dyn Recorder; 2] = [r.as_mut(), &mut mem];
                for rec in recorders {
                    rec.begin(&info).expect("begin");
                    for step in 0..2u64 {
                        let s = sample(if step == 0 { 0.0 } else { 0.0125 });
                        rec.record(&Frame {
                            step,
                            time: step as f64 * 0.0125,
                            dt: s.dt,
                            rod: &rod,
                            loads: &loads,
                            energies: s.energies,
                            diagnostics: s.diagnostics,
                            scalars: true,
                            drawing: false,
                            state: false,
                        })
                        .expect("record");
                    }
                    rec.finish(&RunEnd {
                        step: 1,
                        time: 0.0125,
                        error: None,
                    })
                    .expect("finish");
                }
                let back = read_recording(&path).expect("reads back");
                let what = format!("{ext}, streams {:?}, closed {closed}", streams.enabled());
                // Each step's expected values; a step with none has no row.
                let mut expected = Vec::new();
                for step in 0..2u64 {
                    let s = sample(if step == 0 { 0.0 } else { 0.0125 });
                    let want: Vec<Option<f64>> = FIELDS
                        .iter()
                        .map(|f| {
                            // MCAP carries the time step on /diagnostics.
                            let on = f.recorded(&streams, closed)
                                && (ext == "rrd" || f.topic.enabled(&streams));
                            if on {
                                (f.get)(&s)
                            } else {
                                None
                            }
                        })
                        .collect();
                    if want.iter().any(Option::is_some) {
                        expected.push((step, want));
                    }
                }
                let steps: Vec<u64> = back.scalars.iter().map(|r| r.step).collect();
                let want_steps: Vec<u64> = expected.iter().map(|(s, _)| *s).collect();
                assert_eq!(steps, want_steps, "{what}: rows");
                for (row, (_, want)) in back.scalars.iter().zip(&expected) {
                    for (f, w) in FIELDS.iter().zip(want) {
                        assert_eq!(
                            row.get(f.quantity),
                            *w,
                            "{what}: {} at step {}",
                            f.path,
                            row.step
                        );
                    }
                }
                // The memory recorder keeps what a Rerun file holds.
                if ext == "rrd" {
                    assert_eq!(mem.scalars, back.scalars, "{what}: memory rows");
                }
                mem = MemoryRecorder::default();
            }
        }
    }
}

#[test]
fn a_recording_whose_scene_no_longer_validates_still_renders_from_its_metadata() {
    let cfg = ModelConfig {
        grid: Grid::new(16, 10.0),
        kernel_cells: 2,
        geometry: RodGeometry {
            length: 6.0,
            points: 16,
            ..RodGeometry::default()
        },
        scheme: ibrod::model::Scheme::Euler,
        ..ModelConfig::default()
    };
    let model = Model::new(cfg);
    let (rod, loads) = (model.rod().clone(), model.loads().clone());
    let mut info = info(cfg.grid, Streams::default(), false);
    info.kernel_width = 2.0 * cfg.grid.h;
    info.spacing = cfg.geometry.spacing();
    info.scheme = "midpoint".into();
    // A key a later ibrod no longer knows: the scene cannot be validated.
    info.scene_toml = "[rod]\npoints = 16\nretired_key = 1\n".into();
    let dir = common::tempdir();
    for ext in ["rrd", "mcap"] {
        let path = dir.path().join(format!("old-scene.{ext}"));
        let mut r = open_recorder(&path).expect("recorder");
        r.begin(&info).expect("begin");
        let s = sample(0.0);
        r.record(&Frame {
            step: 0,
            time: 0.0,
            dt: 0.0,
            rod: &rod,
            loads: &loads,
            energies: s.energies,
            diagnostics: s.diagnostics,
            scalars: true,
            drawing: true,
            state: true,
        })
        .expect("record");
        r.finish(&RunEnd {
            step: 0,
            time: 0.0,
            error: None,
        })
        .expect("finish");
        let rec = read_recording(&path).expect("reads back");
        assert!(
            ibrod::scene::Scene::from_toml(&rec.facts.scene_toml, "t")
                .and_then(|s| s.validate())
                .is_err(),
            "the embedded scene must not validate for this test"
        );
        // Every fact read back as written, through the one map both
        // formats store.
        assert_eq!(rec.facts, info, "{ext}");
        assert!(rec.facts_complete, "{ext}");
        let facts = rec.draw_facts().expect("facts from the metadata");
        assert_eq!(
            (facts.kernel_width, facts.spacing),
            (info.kernel_width, info.spacing)
        );
        let png = dir.path().join(format!("{ext}.png"));
        let out = common::ibrod(
            dir.path(),
            &[
                "render",
                path.to_str().expect("utf-8"),
                "-o",
                png.to_str().expect("utf-8"),
                "--width",
                "64",
                "--height",
                "64",
            ],
        );
        assert!(
            out.status.success(),
            "{ext}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(png.exists());
    }
}
