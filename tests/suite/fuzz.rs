//! Inputs tried by machine: property tests of what resume and the scene
//! files rely on (a scene's TOML round-trip, π texts, checkpoint encoding),
//! and randomized mutation of the bytes every reader takes (scene files,
//! checkpoints, both recording formats): whatever the bytes, a reader
//! returns a value or an error, never panics, and the command line refuses
//! in one line with exit code 2.
//!
//! Each test runs a few hundred cases in CI; `IBROD_FUZZ_ITERATIONS=N`
//! runs N of each (`IBROD_FUZZ_SEED` picks the stream), for a long search
//! outside CI:
//! `IBROD_FUZZ_ITERATIONS=100000 cargo test --release --test suite fuzz:: -- --nocapture`.

use crate::common;

use glam::{DMat3, DVec3};
use ibrod::checkpoint::{self, Checkpoint, CheckpointHeader, RunPlan, RunProgress};
use ibrod::model::ModelState;
use ibrod::playback::{inspect, read_recording};
use ibrod::rod::noise::SplitMix64;
use ibrod::scene::{parse_number_text, split_pi, Kind, Scene, PRESETS, SCHEMA};
use ibrod::time_step::TimeStep;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

/// Cases per test: `IBROD_FUZZ_ITERATIONS`, else `ci`.
fn iterations(ci: usize) -> usize {
    std::env::var("IBROD_FUZZ_ITERATIONS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(ci)
}

fn rng(salt: u64) -> SplitMix64 {
    let seed = std::env::var("IBROD_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_261_216);
    SplitMix64::new(seed ^ salt.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

fn below(r: &mut SplitMix64, n: usize) -> usize {
    (r.next_u64() % n.max(1) as u64) as usize
}

/// A float from a mix of the forms scene files hold: small and large
/// magnitudes, integers, negatives, zero, the extremes.
fn any_float(r: &mut SplitMix64) -> f64 {
    match below(r, 8) {
        0 => 0.0,
        1 => below(r, 2000) as f64 - 1000.0,
        2 => r.symmetric() * 1e-300,
        3 => r.symmetric() * 1e300,
        4 => Some(f64::from_bits(r.next_u64()))
            .filter(|x| x.is_finite())
            .unwrap_or(0.0),
        5 => 1.0 / (1 + below(r, 1000)) as f64,
        _ => r.symmetric() * 10f64.powi(below(r, 20) as i32 - 10),
    }
}

/// A text with the characters TOML strings must escape.
fn any_text(r: &mut SplitMix64) -> String {
    const PIECES: [&str; 14] = [
        "a", "loop", " ", "\"", "\\", "\n", "\t", "π", "κ = 0", "'", "#", "=", "[x]", "\u{7f}",
    ];
    (0..below(r, 8))
        .map(|_| PIECES[below(r, PIECES.len())])
        .collect()
}

/// A random value of the kind `kind` (not necessarily one its check
/// allows: the round trip holds for any scene).
fn any_value(r: &mut SplitMix64, kind: Kind) -> toml::Value {
    use toml::Value as V;
    let num = |r: &mut SplitMix64| -> V {
        match below(r, 4) {
            0 => V::String(format!("{}pi", (below(r, 40) as f64) * 0.25)),
            1 => V::Integer(below(r, 100) as i64 - 50),
            _ => V::Float(any_float(r)),
        }
    };
    match kind {
        Kind::Number => num(r),
        Kind::Integer => V::Integer(r.next_u64() as i64 >> below(r, 63)),
        Kind::Pair => {
            if below(r, 3) == 0 {
                num(r)
            } else {
                V::Array(vec![num(r), num(r)])
            }
        }
        Kind::Vector3 => V::Array(vec![num(r), num(r), num(r)]),
        Kind::NumberOrAuto => {
            if below(r, 3) == 0 {
                V::String("auto".into())
            } else {
                num(r)
            }
        }
        Kind::Step => match below(r, 4) {
            0 => V::String("auto".into()),
            1 => V::String("limit".into()),
            _ => num(r),
        },
        Kind::Width => {
            if below(r, 2) == 0 {
                V::String(format!("{}h", 1 + below(r, 4)))
            } else {
                num(r)
            }
        }
        Kind::Text => V::String(any_text(r)),
        Kind::List => V::Array((0..below(r, 4)).map(|_| V::String(any_text(r))).collect()),
        Kind::Bool => V::Boolean(below(r, 2) == 0),
        Kind::Schedule => match below(r, 4) {
            0 => V::Integer(1 + below(r, 1000) as i64),
            1 => V::String(format!("{} s", any_float(r).abs())),
            2 => V::String(format!("{} min wall", 1 + below(r, 60))),
            _ => V::String(any_text(r)),
        },
    }
}

/// Two values equal bit for bit (floats by their bits, so NaN equals NaN).
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value as V;
    match (a, b) {
        (V::Float(x), V::Float(y)) => x.to_bits() == y.to_bits(),
        (V::Array(x), V::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(a, b)| same(a, b))
        }
        _ => a == b,
    }
}

#[test]
fn a_scene_reads_back_from_its_own_toml_unchanged() {
    let mut r = rng(1);
    for case in 0..iterations(400) {
        let mut scene = Scene::load(PRESETS[case % PRESETS.len()].0).expect("preset");
        for _ in 0..1 + below(&mut r, 6) {
            let spec = &SCHEMA[below(&mut r, SCHEMA.len())];
            let value = any_value(&mut r, spec.kind);
            scene
                .set_value(spec.key, value)
                .expect("a value of the key's kind");
        }
        let text = scene.to_toml();
        let back = Scene::from_toml(&text, "round trip")
            .unwrap_or_else(|e| panic!("case {case}: its own TOML does not parse: {e}\n{text}"));
        for spec in SCHEMA {
            let (a, b) = (scene.get(spec.key).unwrap(), back.get(spec.key).unwrap());
            assert!(
                same(a, b),
                "case {case}: {} = {a:?} reads back as {b:?}\n{text}",
                spec.key
            );
        }
        // And the validated scene is the same (or refused the same way).
        match (scene.validate(), back.validate()) {
            (Ok(a), Ok(b)) => assert_eq!(a.model, b.model, "case {case}"),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "case {case}"),
            (a, b) => panic!("case {case}: {a:?} against {b:?}"),
        }
    }
}

#[test]
fn pi_texts_parse_to_their_multiple_of_pi() {
    let pi = std::f64::consts::PI;
    let mut r = rng(2);
    for _ in 0..iterations(2000) {
        let c = (below(&mut r, 4000) as f64 - 2000.0) / 8.0;
        let d = 1 + below(&mut r, 12);
        for (text, want) in [
            (format!("{c}pi"), c * pi),
            (format!("{c}π"), c * pi),
            (format!("{c}*pi"), c * pi),
            (format!(" {c} pi "), c * pi),
            (format!("{c}pi/{d}"), c * pi / d as f64),
        ] {
            assert_eq!(parse_number_text(&text), Some(want), "{text}");
            let (coefficient, is_pi) = split_pi(&text).expect("splits");
            assert!(is_pi, "{text}");
            assert!((coefficient * pi - want).abs() <= 1e-12 * want.abs().max(1.0));
        }
        let x = any_float(&mut r);
        assert_eq!(parse_number_text(&format!("{x:e}")), Some(x));
        assert_eq!(split_pi(&format!("{x}")), Some((x, false)));
    }
    for bad in [
        "", "pi pi", "4p", "/2", "pi/", "pi/x", "1e", "--pi", "π/0.5.5",
    ] {
        assert!(parse_number_text(bad).is_none(), "{bad:?} parsed");
    }
}

fn any_checkpoint(r: &mut SplitMix64) -> Checkpoint {
    let m = 1 + below(r, 6);
    let n = below(r, 3);
    let v3 = |r: &mut SplitMix64| DVec3::new(any_float(r), any_float(r), any_float(r));
    let state = ModelState {
        time: any_float(r).abs(),
        steps: r.next_u64() >> 8,
        positions: (0..m).map(|_| v3(r)).collect(),
        triads: (0..m)
            .map(|_| DMat3::from_cols(v3(r), v3(r), v3(r)))
            .collect(),
        velocity: (0..m).map(|_| v3(r)).collect(),
        spin: (0..m).map(|_| v3(r)).collect(),
        fluid: [(); 3].map(|_| (0..n * n * n).map(|_| any_float(r)).collect()),
        advection_history: (below(r, 2) == 0).then(|| {
            let dt = any_float(r).abs();
            (
                dt,
                [(); 3].map(|_| (0..n * n * n).map(|_| any_float(r)).collect()),
            )
        }),
        end_work: 0.0,
    };
    Checkpoint {
        header: CheckpointHeader {
            ibrod_version: any_text(r),
            scene_toml: any_text(r),
            steps: state.steps,
            time_bits: state.time.to_bits(),
            grid: n,
            points: m,
            time_step: if below(r, 2) == 0 {
                TimeStep::auto()
            } else {
                TimeStep::Fixed(any_float(r).abs())
            },
            progress: RunProgress {
                energy_cap: any_float(r),
                peak_speed: any_float(r),
                dt_min: any_float(r),
                dt_max: any_float(r),
                peak_bend: any_float(r),
                peak_bend_time: any_float(r),
                extreme_writhe: (below(r, 2) == 0).then(|| any_float(r)),
                settle: None,
            },
            plan: (below(r, 2) == 0).then(|| RunPlan {
                end_time: any_float(r),
                max_steps: (below(r, 2) == 0).then(|| r.next_u64()),
                outputs: (0..below(r, 3)).map(|_| any_text(r).into()).collect(),
                summary_json: (below(r, 2) == 0).then(|| any_text(r).into()),
            }),
            advection_history_dt_bits: state.advection_history.as_ref().map(|(dt, _)| dt.to_bits()),
            step_estimate: (below(r, 2) == 0).then(|| ibrod::time_step::StepEstimate {
                stable_bits: r.next_u64(),
                at_step: r.next_u64(),
                interval: r.next_u64(),
                mode_bits: (0..6 * below(r, 3)).map(|_| r.next_u64()).collect(),
                fraction_bits: r.next_u64(),
                calm: r.next_u64(),
                energy_bits: (below(r, 2) == 0).then(|| r.next_u64()),
            }),
            end_work_bits: (state.end_work != 0.0).then(|| state.end_work.to_bits()),
        },
        state,
    }
}

#[test]
fn a_checkpoint_decodes_to_what_was_encoded_bit_for_bit() {
    let mut r = rng(3);
    for case in 0..iterations(300) {
        let c = any_checkpoint(&mut r);
        let back = checkpoint::decode(&checkpoint::encode(&c), Path::new("p.ckpt"))
            .unwrap_or_else(|e| panic!("case {case}: {e}"));
        assert!(
            checkpoint::encode(&back) == checkpoint::encode(&c),
            "case {case}: not the same bits"
        );
        assert_eq!(back.header, c.header, "case {case}");
    }
}

/// A mutation of `bytes`: bits flipped, a cut, a run overwritten with noise,
/// a stretch repeated or removed.
fn mutate(r: &mut SplitMix64, bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..1 + below(r, 3) {
        let len = b.len().max(1);
        match below(r, 5) {
            0 => {
                for _ in 0..1 + below(r, 8) {
                    let i = below(r, len);
                    if let Some(x) = b.get_mut(i) {
                        *x ^= 1 << below(r, 8);
                    }
                }
            }
            1 => b.truncate(below(r, len)),
            2 => {
                let i = below(r, len);
                let n = 1 + below(r, 64);
                for k in i..(i + n).min(b.len()) {
                    b[k] = r.next_u64() as u8;
                }
            }
            3 => {
                let i = below(r, len);
                let n = (1 + below(r, 256)).min(b.len().saturating_sub(i));
                let piece = b[i..i + n].to_vec();
                let at = below(r, b.len() + 1);
                b.splice(at..at, piece);
            }
            _ => {
                let i = below(r, len);
                let n = (1 + below(r, 256)).min(b.len().saturating_sub(i));
                b.drain(i..i + n);
            }
        }
    }
    b
}

/// `f(input)` must not panic; the panic message names the case otherwise.
fn no_panic<T>(what: &str, case: usize, f: impl FnOnce() -> T) -> T {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => v,
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!("{what}, case {case}: panicked: {msg}")
        }
    }
}

#[test]
fn mutated_checkpoints_are_refused_never_panicked_on() {
    let mut r = rng(4);
    let good = checkpoint::encode(&any_checkpoint(&mut r));
    for case in 0..iterations(400) {
        let bad = mutate(&mut r, &good);
        // As written to disk: the CRC catches the damage.
        let result = no_panic("checkpoint", case, || {
            checkpoint::decode(&bad, Path::new("m.ckpt"))
        });
        if bad != good {
            assert!(result.is_err(), "case {case}: damaged bytes decoded");
        }
        // With the CRC made to fit, the damage reaches the header and the sizes.
        let mut fixed = bad.clone();
        if fixed.len() >= 4 {
            let body = fixed.len() - 4;
            let crc = crc32fast::hash(&fixed[..body]);
            fixed[body..].copy_from_slice(&crc.to_le_bytes());
        }
        let _ = no_panic("checkpoint with its CRC fixed", case, || {
            checkpoint::decode(&fixed, Path::new("m.ckpt"))
        });
    }
}

#[test]
fn mutated_scene_files_are_refused_never_panicked_on() {
    let mut r = rng(5);
    for case in 0..iterations(600) {
        let (name, text) = PRESETS[case % PRESETS.len()];
        let bad = mutate(&mut r, text.as_bytes());
        let bad = String::from_utf8_lossy(&bad);
        no_panic(name, case, || {
            if let Ok(s) = Scene::from_toml(&bad, "mutated.toml") {
                let _ = s.validate();
            }
        });
        // `--set` texts: a key and a mutated value.
        let spec = &SCHEMA[below(&mut r, SCHEMA.len())];
        let value =
            String::from_utf8_lossy(&mutate(&mut r, b"[1.5, \"4pi\", 2, true]")).into_owned();
        no_panic("--set", case, || {
            let mut s = Scene::defaults();
            if s.set(&format!("{}={value}", spec.key)).is_ok() {
                let _ = s.validate();
            }
        });
    }
}

/// A short real run's recordings, both formats.
fn recordings(dir: &Path) -> [Vec<u8>; 2] {
    let mut scene = Scene::load("loop").expect("preset");
    for s in common::SMALL.chunks(2) {
        scene.set(s[1]).expect("set");
    }
    scene.set("record.every=3").expect("set");
    let scene = scene.validate().expect("valid");
    let opts = ibrod::run::RunOptions {
        steps: Some(12),
        outputs: vec![dir.join("a.rrd"), dir.join("a.mcap")],
        ..Default::default()
    };
    ibrod::run::run_scene(&scene, &opts, None).expect("run");
    [
        std::fs::read(dir.join("a.rrd")).expect("rrd"),
        std::fs::read(dir.join("a.mcap")).expect("mcap"),
    ]
}

#[test]
fn mutated_recordings_are_read_or_refused_never_panicked_on() {
    let dir = common::tempdir();
    let d = dir.path();
    let files = recordings(d);
    let mut r = rng(6);
    let n = iterations(150);
    for case in 0..n {
        for (good, ext) in files.iter().zip(["rrd", "mcap"]) {
            let path = d.join(format!("m.{ext}"));
            std::fs::write(&path, mutate(&mut r, good)).expect("write");
            if std::env::var_os("IBROD_FUZZ_TRACE").is_some() {
                eprintln!("case {case} {ext}");
            }
            let rec = no_panic(ext, case, || read_recording(&path));
            if let Ok(rec) = rec {
                no_panic("inspect", case, || {
                    let _ = inspect::inspect_recording(&rec, &Default::default());
                    let json = inspect::InspectOptions {
                        json: true,
                        ..Default::default()
                    };
                    let _ = inspect::inspect_recording(&rec, &json);
                    if let Some(f) = rec.geometry.last() {
                        let at = inspect::InspectOptions {
                            step: Some(f.step),
                            point: Some(0),
                            ..Default::default()
                        };
                        let _ = inspect::inspect_recording(&rec, &at);
                    }
                });
            }
        }
    }
}

#[test]
fn the_command_line_refuses_damaged_files_in_one_line() {
    let dir = common::tempdir();
    let d = dir.path();
    let files = recordings(d);
    let mut r = rng(7);
    let mut ckpt = any_checkpoint(&mut r);
    ckpt.header.scene_toml = Scene::load("loop").unwrap().to_toml();
    let good_ckpt = checkpoint::encode(&ckpt);
    for case in 0..iterations(12) {
        let inputs = [
            ("inspect", "m.rrd", mutate(&mut r, &files[0])),
            ("inspect", "m.mcap", mutate(&mut r, &files[1])),
            ("resume", "m.ckpt", mutate(&mut r, &good_ckpt)),
            (
                "run",
                "m.toml",
                mutate(&mut r, PRESETS[case % PRESETS.len()].1.as_bytes()),
            ),
        ];
        for (command, name, bytes) in inputs {
            std::fs::write(d.join(name), &bytes).expect("write");
            let args: Vec<&str> = match command {
                "inspect" => vec!["inspect", name],
                "resume" => vec!["run", "--resume", name, "--steps", "1", "--quiet"],
                _ => vec!["run", name, "--steps", "1", "--quiet", "--out", "o.mcap"],
            };
            let out = common::ibrod(d, &args);
            let err = String::from_utf8_lossy(&out.stderr);
            let code = out.status.code();
            if !matches!(code, Some(0) | Some(1) | Some(2)) {
                let kept = std::env::temp_dir().join(format!("ibrod-fuzz-failed-{name}"));
                let _ = std::fs::write(&kept, &bytes);
                panic!(
                    "{command} {name}, case {case}: exit {code:?} (input kept in {})\n{err}",
                    kept.display()
                );
            }
            assert!(!err.contains("panicked"), "{command} {name}: {err}");
            if code == Some(2) {
                assert_eq!(err.trim().lines().count(), 1, "{command} {name}: {err}");
            }
        }
    }
}
