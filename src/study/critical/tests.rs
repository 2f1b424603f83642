//! The bisection, the merge of a map, the records, the tables and the
//! figures' series on probes made by hand.

use super::*;
use crate::model::FluidModel;
use crate::render::LineStyle;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

fn probe(tau_over_pi: f64, buckled: bool) -> Probe {
    Probe {
        tau_over_pi,
        shape: if buckled { "loop" } else { "straight" }.into(),
        contacts: buckled as usize,
        buckled,
        departed: buckled,
        reference_energy: 10.0,
        settled: Some(true),
        energy: 1.0,
        elastic: 1.0,
        time: 20.0,
        time_step: 0.01,
        wall_seconds: 1.0,
        projected_rest: None,
        twist: None,
        writhe: None,
        contact_sites: None,
    }
}

#[test]
fn bisection_brackets_a_threshold_within_tol_in_the_fewest_probes() {
    for threshold in [1.01, 2.0, 3.3, 4.99] {
        let mut probed = Vec::new();
        let r = bisect(1.0, 5.0, 0.05, &mut |t| {
            probed.push(t);
            Ok(t >= threshold)
        })
        .unwrap();
        let Bisection::Bracket(lo, hi) = r else {
            panic!("{threshold}: {r:?}")
        };
        assert!(
            lo < threshold && threshold <= hi,
            "{threshold}: [{lo}, {hi}]"
        );
        assert!(hi - lo <= 0.05 * (1.0 + 1e-9));
        // lo, hi, then ⌈log2(4 / 0.05)⌉ = 7 midpoints.
        assert_eq!(probed.len(), 9, "{threshold}: {probed:?}");
        assert_eq!(&probed[..2], &[1.0, 5.0]);
    }
    assert_eq!(
        bisect(1.0, 5.0, 0.05, &mut |_| Ok(true)).unwrap(),
        Bisection::BuckledAtLo
    );
    assert_eq!(
        bisect(1.0, 5.0, 0.05, &mut |_| Ok(false)).unwrap(),
        Bisection::RelaxedAtHi
    );
    // A probe's error ends the bisection with that error.
    let mut n = 0;
    let e = bisect(1.0, 5.0, 0.05, &mut |t| {
        n += 1;
        if t > 2.0 && t < 5.0 {
            Err(StudyError::Interrupted)
        } else {
            Ok(t >= 5.0)
        }
    });
    assert!(matches!(e, Err(StudyError::Interrupted)));
    assert_eq!(n, 3);
}

/// A result bisected to `bracket` by the contact reading alone.
fn bisected(
    options: CriticalOptions,
    bracket: Option<(f64, f64)>,
    probes: Vec<Probe>,
) -> CriticalResult {
    CriticalResult {
        options,
        bracket,
        probes,
        note: None,
        departure: None,
        departure_note: None,
    }
}

#[test]
fn a_bisection_buckled_at_lo_bounds_tau_c_from_above_only() {
    let options = CriticalOptions {
        lo: 0.25,
        hi: 5.0,
        ..CriticalOptions::default()
    };
    let buckled_at_lo = CriticalResult {
        options: options.clone(),
        bracket: None,
        probes: vec![probe(0.25, true)],
        note: Some("already buckled".into()),
        departure: None,
        departure_note: None,
    };
    assert_eq!(buckled_at_lo.upper_bound(), Some(0.25));
    assert_eq!(buckled_at_lo.tau_c(), None);
    let relaxed_at_hi = CriticalResult {
        options: options.clone(),
        bracket: None,
        probes: vec![probe(0.25, false), probe(5.0, false)],
        note: Some("still relaxed".into()),
        departure: None,
        departure_note: None,
    };
    assert_eq!(relaxed_at_hi.upper_bound(), None);
    let bracketed = CriticalResult {
        options,
        bracket: Some((3.0, 3.25)),
        probes: vec![probe(0.25, false), probe(5.0, true)],
        note: None,
        departure: Some((2.5, 2.75)),
        departure_note: None,
    };
    assert_eq!(bracketed.upper_bound(), None);
    assert_eq!(bracketed.tau_c(), Some(3.125));
}

#[test]
fn a_scan_marks_the_jump_of_a_buckle_and_not_the_residues_of_relaxed_probes() {
    // E_ref = 10: relaxed residues 0.004 -> 0.02 -> 0.09 (fivefold and
    // fourfold rises, all below the departure threshold, 0.2 = 2 % of
    // E_ref), then a buckle at 3.5π (0.25: a rise of only 1.6 % of
    // E_ref, onto a departed probe) and a second doubling at 4π (1.5).
    let point = |tau: f64, elastic: f64| ScanPoint {
        kappa: 0.0,
        viscosity: 0.01,
        probe: Probe {
            elastic,
            ..probe(tau, elastic > 0.2)
        },
    };
    let points = [
        point(2.0, 0.004),
        point(2.5, 0.02),
        point(3.0, 0.09),
        point(3.5, 0.25),
        point(4.0, 1.5),
    ];
    let text = scan_text(&points);
    let jumps: Vec<&str> = text
        .lines()
        .filter(|l| l.ends_with("<- jump"))
        .map(|l| l.split_whitespace().nth(2).unwrap())
        .collect();
    assert_eq!(jumps, ["3.5000", "4.0000"], "{text}");
    assert!(
        text.contains("first departed at 3.5pi, first contact at 3.5pi"),
        "{text}"
    );
}

#[test]
fn fig8_draws_a_line_per_curvature_and_engine_and_the_departure_where_it_differs() {
    let result = |kappa: f64, mu: f64, stokes: bool, contact: f64, departure: f64| CriticalResult {
        options: CriticalOptions {
            kappa,
            viscosity: mu,
            sets: if stokes {
                vec!["fluid.model=stokes".into(), "time.step=auto".into()]
            } else {
                Vec::new()
            },
            ..CriticalOptions::default()
        },
        bracket: Some((contact - 0.0625, contact + 0.0625)),
        probes: Vec::new(),
        note: None,
        departure: Some((departure - 0.0625, departure + 0.0625)),
        departure_note: None,
    };
    let results = [
        result(0.0, 0.01, false, 3.8, 3.8),
        result(0.0, 10.0, false, 3.4, 3.4),
        result(1.5, 0.01, false, 3.7, 2.9),
        result(0.0, 10.0, true, 3.5625, 3.5625),
        result(0.0, 100.0, true, 3.5625, 3.5625),
    ];
    assert_eq!(engine(&results[3].options), FluidModel::Stokes);
    assert_eq!(engine(&results[0].options), FluidModel::NavierStokes);
    let series = critical_series(&results);
    let labels: Vec<&str> = series.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(
        labels,
        ["κ = 0", "κ = 0, Stokes", "κ = 1.5", "κ = 1.5, departure"]
    );
    assert_eq!(series[0].x, [0.01, 10.0]);
    assert_eq!(series[1].x, [10.0, 100.0]);
    assert_eq!(series[1].y, [3.5625, 3.5625]);
    assert_eq!(series[1].line, LineStyle::Dashed);
    assert_eq!(series[0].line, LineStyle::Solid);
    assert_eq!(series[3].y.len(), 1);
    assert!((series[3].y[0] - 2.9).abs() < 1e-12);
    // One engine alone: no engine in the labels.
    let alone = critical_series(&results[3..]);
    assert_eq!(alone[0].label, "κ = 0");
}

#[test]
fn a_merge_keeps_a_pair_once_per_settings_and_orders_by_kappa_then_mu() {
    let line = |kappa: f64, viscosity: f64, key: &str, tau_c: f64| {
        let options = CriticalOptions {
            kappa,
            viscosity,
            ..CriticalOptions::default()
        };
        let r = bisected(
            options,
            Some((tau_c - 0.25, tau_c + 0.25)),
            vec![probe(2.0, false), probe(5.0, true)],
        );
        let rec = PairRecord {
            pair: 0,
            id: pair_id(&r.options),
            key: key.into(),
            result: r,
            settings: None,
        };
        serde_json::to_string(&rec).unwrap() + "\n"
    };
    let dir = std::env::temp_dir().join(format!("ibrod-merge-map-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (grid, stokes) = (dir.join("grid.jsonl"), dir.join("stokes.jsonl"));
    // The grid's shard: κ = 1.5 before κ = 0; the creeping-flow map has
    // the same κ = 0, μ = 10 pair with other settings, and a copy of
    // the grid's line (a shard merged twice).
    std::fs::write(
        &grid,
        line(1.5, 10.0, "g", 2.25) + &line(0.0, 10.0, "g", 2.5),
    )
    .unwrap();
    std::fs::write(
        &stokes,
        line(0.0, 10.0, "s", 3.5) + &line(0.0, 10.0, "g", 2.5),
    )
    .unwrap();
    let merged = merge_map(&[grid, stokes]).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    let got: Vec<(f64, &str, Option<f64>)> = merged
        .iter()
        .map(|r| (r.result.options.kappa, r.key.as_str(), r.result.tau_c()))
        .collect();
    assert_eq!(
        got,
        [
            (0.0, "g", Some(2.5)),
            (0.0, "s", Some(3.5)),
            (1.5, "g", Some(2.25))
        ]
    );
}

#[test]
fn a_result_line_reads_back_as_written_and_as_older_ibrods_wrote_it() {
    let options = CriticalOptions {
        kappa: 1.5,
        viscosity: 0.1,
        sets: vec!["fluid.grid=32".into()],
        until: Some(10.0),
        ..CriticalOptions::default()
    };
    let r = bisected(
        options,
        Some((3.0, 3.25)),
        vec![probe(2.0, false), probe(5.0, true)],
    );
    let line = PairRecord {
        pair: 3,
        id: pair_id(&r.options),
        key: "k".into(),
        result: r.clone(),
        settings: None,
    };
    let text = serde_json::to_string(&line).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let keys: Vec<&str> = v["result"]
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    let mut want = vec![
        "kappa",
        "viscosity",
        "scene",
        "lo",
        "hi",
        "tol",
        "sets",
        "rule",
        "tau_c_over_pi",
        "bounds_over_pi",
        "departure",
        "tau_c_departure_over_pi",
        "departure_bounds_over_pi",
        "departure_note",
        "until",
        "note",
        "probes",
    ];
    let mut got = keys.clone();
    got.sort();
    want.sort();
    assert_eq!(got, want);
    assert_eq!(v["result"]["tau_c_over_pi"], 3.125);
    assert_eq!(v["id"], "kappa=1.5,viscosity=0.1");
    let back: PairRecord = serde_json::from_str(&text).unwrap();
    assert_eq!(serde_json::to_string(&back).unwrap(), text);
    assert_eq!(back.result.probes, r.probes);
    assert_eq!(back.result.bracket, r.bracket);
    // A line as an older ibrod wrote it (keys sorted, no bracket).
    let old = r#"{"id":"kappa=0,viscosity=0.01","key":"ab","pair":0,"result":{"bounds_over_pi":null,"hi":5.0,"kappa":0.0,"lo":2.0,"note":"already buckled at lo = 2pi (tau_c < lo)","probes":[{"buckled":true,"contacts":1,"elastic":0.5,"energy":0.6,"shape":"loop","tau_over_pi":2.0,"time":20.0,"time_step":0.02,"wall_seconds":3.5}],"rule":"r","scene":"straight","sets":[],"tau_c_over_pi":null,"tol":0.05,"until":null,"viscosity":0.01}}"#;
    let old: PairRecord = serde_json::from_str(old).unwrap();
    assert_eq!(old.result.bracket, None);
    assert_eq!(old.result.upper_bound(), Some(2.0));
    assert_eq!(old.result.probes[0].wall_seconds, 3.5);
    assert_eq!(old.result.options.until, None);
    // A probe without a field it needs is refused, naming the field.
    let e = serde_json::from_str::<Probe>(r#"{"tau_over_pi":2.0}"#).unwrap_err();
    assert!(e.to_string().contains("missing field `shape`"), "{e}");
}

#[test]
fn a_probe_cut_off_by_its_cap_carries_its_forecast_into_the_tables_and_older_records_read_without_it(
) {
    let capped = |tau: f64, forecast: Option<f64>| ScanPoint {
        kappa: 1.5,
        viscosity: 10.0,
        probe: Probe {
            settled: Some(false),
            projected_rest: forecast,
            ..probe(tau, false)
        },
    };
    let text = scan_text(&[capped(2.25, Some(12345.0)), capped(2.5, None)]);
    let line = text
        .lines()
        .find(|l| l.contains("cut off by the cap"))
        .unwrap_or_else(|| panic!("no forecast line in\n{text}"));
    assert!(line.ends_with("at rest: 2.25pi by 1.234e4 s"), "{line}");
    // Without a forecast the table is what it was.
    let plain = scan_text(&[capped(2.25, None)]);
    assert!(!plain.contains("cut off"), "{plain}");
    // A probe without a forecast is written as before, and a record
    // written before the field existed reads back with none.
    let old = serde_json::to_string(&probe(2.0, false)).unwrap();
    assert!(!old.contains("projected_rest"), "{old}");
    let back: Probe = serde_json::from_str(&old).unwrap();
    assert_eq!(back.projected_rest, None);
    let with = serde_json::to_string(&capped(2.25, Some(5.0)).probe).unwrap();
    let back: Probe = serde_json::from_str(&with).unwrap();
    assert_eq!(back.projected_rest, Some(5.0));
}

#[test]
fn a_bisection_ends_where_its_bracket_no_longer_splits_whatever_the_tolerance() {
    // f64 halves [1, 5] some fifty times; a tolerance far below that ends
    // there, with the bracket it reached.
    let mut n = 0;
    let r = bisect(1.0, 5.0, 1e-300, &mut |t| {
        n += 1;
        assert!(n < 10_000, "the bisection does not end");
        Ok(t >= 3.3)
    })
    .unwrap();
    let Bisection::Bracket(lo, hi) = r else {
        panic!("{r:?}")
    };
    assert!(lo < 3.3 && 3.3 <= hi && hi - lo < 1e-14, "[{lo}, {hi}]");
    assert!(n < 60, "{n} probes");
    // What a study may ask: twice the step of the written twist.
    assert_eq!(smallest_tol(5.0), 2.0 * TWIST_RESOLUTION);
    assert!(smallest_tol(1e10) > 2.0 * TWIST_RESOLUTION);
}

#[test]
fn a_stop_request_ends_a_bisection_before_its_next_probe_even_one_read_back() {
    let dir = std::env::temp_dir().join(format!("ibrod-stop-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    let o = CriticalOptions {
        lo: 2.0,
        hi: 5.0,
        tol: 0.5,
        sets: vec![
            "fluid.grid=16".into(),
            "kernel.width=0.625".into(),
            "rod.points=24".into(),
        ],
        until: Some(0.06),
        checkpoints: Some(dir.clone()),
        interrupt: Some(flag.clone()),
        ..CriticalOptions::default()
    };
    // Every probe of the bisection already on disk: nothing to run.
    for (tau, buckled) in [
        (2.0, false),
        (5.0, true),
        (3.5, true),
        (2.75, false),
        (3.125, true),
    ] {
        let scene = probe_scene(&o, tau).unwrap().validate().unwrap();
        let file = dir.join(format!(
            "{}.probe.json",
            crate::run::run_key(&scene, o.until)
        ));
        std::fs::write(file, serde_json::to_string(&probe(tau, buckled)).unwrap()).unwrap();
    }
    let mut told = 0;
    let done = critical_twist(&o, &mut |_| told += 1).unwrap();
    assert_eq!((told, done.bracket), (5, Some((2.75, 3.125))));
    // Asked to stop, it reads back nothing more.
    flag.store(true, Ordering::Relaxed);
    let mut told = 0;
    let e = critical_twist(&o, &mut |_| told += 1);
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(matches!(e, Err(StudyError::Interrupted)), "{e:?}");
    assert_eq!(told, 0);
}

#[test]
fn a_maps_settings_name_each_setting_that_differs_and_not_how_it_was_written() {
    use crate::study::results::first_difference;
    let of = |sets: &[&str], change: &dyn Fn(&mut CriticalSettings)| {
        let o = CriticalOptions {
            sets: sets.iter().map(|s| s.to_string()).collect(),
            ..CriticalOptions::default()
        };
        let twists = Twists::Bisection {
            lo: o.lo,
            hi: o.hi,
            tol: o.tol,
        };
        let mut s = CriticalSettings::of(&o, &[0.0, 1.5], &[0.01], twists).unwrap();
        change(&mut s);
        s.named()
    };
    let same = |_: &mut CriticalSettings| {};
    let plain = of(&["fluid.grid=32"], &same);
    // The same values however written, the varied keys' base values and
    // the end time given as --set or --until do not count.
    assert_eq!(
        first_difference(
            &plain,
            &of(
                &[
                    "fluid.grid=32",
                    "fluid.density=1.0",
                    "rod.twist=9pi",
                    "rod.curvature=2"
                ],
                &same
            )
        ),
        None
    );
    assert_eq!(
        first_difference(
            &of(&["fluid.grid=32", "time.end=3"], &same),
            &of(&["fluid.grid=32"], &|s| s.end_time = 3.0)
        ),
        None
    );
    type Change<'a> = (&'a str, &'a dyn Fn(&mut CriticalSettings));
    let changes: [Change; 10] = [
        ("--kappa", &|s| s.kappas = vec![0.0, 2.5]),
        ("--viscosity", &|s| s.viscosities.push(0.1)),
        ("--lo", &|s| {
            s.twists = Twists::Bisection {
                lo: 1.0,
                hi: 5.0,
                tol: 0.05,
            }
        }),
        ("--hi", &|s| {
            s.twists = Twists::Bisection {
                lo: 2.0,
                hi: 4.0,
                tol: 0.05,
            }
        }),
        ("--tol", &|s| {
            s.twists = Twists::Bisection {
                lo: 2.0,
                hi: 5.0,
                tol: 0.1,
            }
        }),
        ("--lo", &|s| s.twists = Twists::Scan(vec![2.0, 5.0])),
        ("the end time (--until)", &|s| s.end_time = 1.0),
        ("--departure", &|s| s.departure = 0.05),
        ("fluid.grid", &|s| {
            s.scene.remove("fluid.grid").map(|_| ()).unwrap()
        }),
        ("ibrod version", &|s| s.version = "0.0.1".into()),
    ];
    for (name, change) in changes {
        let got = first_difference(&plain, &of(&["fluid.grid=32"], change));
        assert_eq!(got.map(|d| d.0), Some(name.to_string()), "{name}");
    }
    for (key, set) in [
        ("fluid.model", "fluid.model=stokes"),
        ("time.scheme", "time.scheme=euler"),
        ("time.step", "time.step=0.001"),
        ("rod.noise", "rod.noise=1e-4"),
    ] {
        let got = first_difference(&plain, &of(&["fluid.grid=32", set], &same));
        assert_eq!(got.map(|d| d.0), Some(key.to_string()), "{set}");
    }
}
