//! A real (small) sweep: its CSV holds every record of its JSON lines, a
//! column a field, and `ibrod plot-sweep` draws it, a line a group.

use crate::common;

use common::{decode_png, ibrod, ibrod_ok};
use serde_json::Value;
use std::path::Path;

/// Runs a 2 × 2 sweep of the small loop over twist and curvature, with a
/// CSV; returns the records of its JSON lines.
fn small_sweep(d: &Path) -> Vec<Value> {
    let mut args = vec![
        "sweep",
        "loop",
        "--vary",
        "rod.twist=1pi,2pi",
        "--vary",
        "rod.curvature=0.5,1",
        "--until",
        "0.06",
        "--jobs",
        "1",
        "--out",
        "r.jsonl",
        "--csv",
        "r.csv",
    ];
    args.extend(common::SMALL);
    ibrod_ok(d, &args);
    std::fs::read_to_string(d.join("r.jsonl"))
        .expect("r.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).expect("record"))
        .collect()
}

/// A record's value as the CSV writes it (empty for null, strings bare).
fn cell(v: &Value) -> String {
    match v {
        Value::Null => String::new(),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

#[test]
fn the_csv_holds_every_record_a_column_a_field_and_plot_sweep_draws_each_group() {
    let dir = common::tempdir();
    let d = dir.path();
    let mut records = small_sweep(d);
    assert_eq!(records.len(), 4);
    records.sort_by_key(|r| r["point"].as_u64());
    let csv = std::fs::read_to_string(d.join("r.csv")).expect("r.csv");
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    let header = &rows[0];
    assert_eq!(
        &header[..6],
        &[
            "point",
            "rod.twist",
            "rod.curvature",
            "shape",
            "contacts",
            "contact_sites"
        ]
    );
    assert_eq!(rows.len(), 1 + records.len(), "{csv}");
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    for (row, rec) in rows[1..].iter().zip(&records) {
        assert_eq!(row.len(), header.len(), "{row:?}");
        assert_eq!(row[col("point")], rec["point"].to_string());
        for (k, key) in ["rod.twist", "rod.curvature"].iter().enumerate() {
            assert_eq!(row[col(key)], rec["values"][k]["number"].to_string());
        }
        assert_eq!(row[col("shape")], cell(&rec["shape"]));
        for e in [
            "bend", "twist", "shear", "stretch", "elastic", "kinetic", "total",
        ] {
            assert_eq!(
                row[col(&format!("energy_{e}"))],
                cell(&rec["energy"][e]),
                "energy_{e}"
            );
        }
        for k in [
            "helix_radius",
            "helix_pitch",
            "reynolds",
            "peak_speed",
            "max_curvature",
            "peak_bend",
            "time_step",
            "time",
            "steps",
        ] {
            assert_eq!(row[col(k)], cell(&rec[k]), "{k}");
        }
        assert!(!row[col("reynolds")].is_empty() && !row[col("energy_total")].is_empty());
    }

    // plot-sweep: one marker colour per curvature (PALETTE[0], PALETTE[1]).
    ibrod_ok(
        d,
        &[
            "plot-sweep",
            "r.jsonl",
            "--x",
            "rod.twist",
            "--y",
            "energy.total",
            "--group",
            "rod.curvature",
            "--over-pi",
            "-o",
            "p.png",
        ],
    );
    let (w, h, rgb) = decode_png(&d.join("p.png"));
    assert_eq!((w, h), (800, 600));
    let count = |c: [u8; 3]| rgb.chunks(3).filter(|p| *p == c).count();
    let (blue, orange) = (
        count(ibrod::render::PALETTE[0]),
        count(ibrod::render::PALETTE[1]),
    );
    assert!(
        blue > 50 && orange > 50,
        "group colours: {blue}, {orange} pixels"
    );
    // A key the sweep did not vary: one line, exit 2.
    let out = ibrod(
        d,
        &[
            "plot-sweep",
            "r.jsonl",
            "--x",
            "rod.length",
            "--y",
            "energy.total",
            "-o",
            "q.png",
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("--x rod.length: not a varied key"), "{err}");
    assert!(!d.join("q.png").exists());
}

/// Runs ibrod in `d`, expecting exit 2 and one line on stderr containing
/// `want`.
fn refused(d: &Path, args: &[&str], want: &str) {
    let out = ibrod(d, args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(err.contains(want), "{args:?}: {err}\nwanted: {want}");
}

/// One pair's line of a critical-twist results file.
const PAIR: &str = r#"{"pair":0,"id":"kappa=0,viscosity=0.01","key":"ab","result":{"kappa":0.0,"viscosity":0.01,"scene":"straight","lo":2.0,"hi":5.0,"tol":2.0,"sets":[],"rule":"r","tau_c_over_pi":3.5,"bounds_over_pi":[2.0,5.0],"until":null,"note":null,"probes":[{"tau_over_pi":2.0,"shape":"straight","contacts":0,"buckled":false,"energy":0.6,"elastic":0.5,"time":20.0,"time_step":0.02,"wall_seconds":3.5},{"tau_over_pi":5.0,"shape":"loop","contacts":1,"buckled":true,"energy":0.6,"elastic":0.5,"time":20.0,"time_step":0.02,"wall_seconds":3.5}]}}"#;

#[test]
fn every_merge_refuses_a_file_with_a_bad_line_or_no_result_naming_the_file_and_line() {
    let dir = common::tempdir();
    let d = dir.path();
    std::fs::write(d.join("empty.jsonl"), "").unwrap();
    std::fs::write(d.join("table.csv"), "point,shape\n0,loop\n").unwrap();
    std::fs::write(d.join("pair.jsonl"), format!("{PAIR}\n")).unwrap();
    std::fs::write(
        d.join("damaged.jsonl"),
        format!("{PAIR}\n{}\n", &PAIR[..PAIR.len() / 2]),
    )
    .unwrap();
    let critical = |inputs: &[&str], want: &str| {
        let mut args = vec!["critical-twist", "merge"];
        args.extend(inputs);
        args.extend(["-o", "merged.jsonl"]);
        refused(d, &args, want);
        assert!(!d.join("merged.jsonl").exists());
    };
    critical(
        &["empty.jsonl"],
        "empty.jsonl: no critical-twist result line in the file",
    );
    critical(
        &["table.csv"],
        "table.csv:1: not a critical-twist result line: expected value",
    );
    critical(
        &["pair.jsonl", "damaged.jsonl"],
        "damaged.jsonl:2: not a critical-twist result line: EOF while parsing",
    );
    // The sweep and validation merges refuse the same way.
    refused(
        d,
        &["sweep", "merge", "empty.jsonl", "-o", "merged.jsonl"],
        "empty.jsonl: no sweep result line in the file",
    );
    refused(
        d,
        &["sweep", "merge", "pair.jsonl", "-o", "merged.jsonl"],
        "pair.jsonl:1: not a sweep result line: missing field `point`",
    );
    refused(
        d,
        &["validate", "merge", "table.csv"],
        "table.csv:1: not a validation row line: expected value",
    );
    refused(
        d,
        &["validate", "merge", "empty.jsonl", "pair.jsonl"],
        "pair.jsonl:1: not a validation row line: missing field `row`",
    );
    assert!(!d.join("merged.jsonl").exists());
    // A good file merges; the merged file is a results file of its own.
    ibrod_ok(
        d,
        &[
            "critical-twist",
            "merge",
            "pair.jsonl",
            "-o",
            "merged.jsonl",
        ],
    );
    let again = ibrod_ok(d, &["critical-twist", "merge", "merged.jsonl", "--json"]);
    let v: Value = serde_json::from_slice(&again.stdout).expect("json");
    assert_eq!(v["tau_c_over_pi"], 3.5);
}

#[test]
fn the_results_files_in_assets_read_through_their_records() {
    use ibrod::study::results::read_shards;
    use ibrod::study::stability::StabilityRecord;
    use ibrod::study::sweep::SweepRecord;
    use ibrod::study::validate::RowLine;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/studies");
    let mut read = 0;
    let mut paths: Vec<std::path::PathBuf> = Vec::new();
    for sub in [dir.clone(), dir.join("fig8-64")] {
        for e in std::fs::read_dir(&sub).expect("assets/studies") {
            paths.push(e.expect("entry").path());
        }
    }
    for path in paths {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !name.ends_with(".jsonl") {
            continue;
        }
        let shard_of_fig8 = path.parent().is_some_and(|p| p.ends_with("fig8-64"));
        let n = if name.starts_with("validate-") {
            read_shards::<RowLine>(std::slice::from_ref(&path)).map(|r| r.len())
        } else if name.starts_with("fig5-scan") {
            ibrod::study::critical::merge_scan(std::slice::from_ref(&path)).map(|r| r.len())
        } else if shard_of_fig8 {
            read_shards::<ibrod::study::critical::PairRecord>(std::slice::from_ref(&path))
                .map(|r| r.len())
        } else if name.starts_with("fig8-critical-twist") {
            // Made by `critical-twist merge --studies` where the map joins
            // studies of other settings (the grid's shards per μ, the
            // creeping-flow maps), read as that merge reads them.
            ibrod::study::critical::merge_map_studies(std::slice::from_ref(&path)).map(|r| r.len())
        } else if name.starts_with("stability-") {
            let text = std::fs::read_to_string(&path).unwrap();
            for line in text.lines() {
                let r: StabilityRecord = serde_json::from_str(line).expect(&name);
                r.rescored().expect(&name);
            }
            Ok(text.lines().count())
        } else {
            // A sweep written before the key, the peak bend and the settle
            // test were recorded reads with those absent.
            read_shards::<SweepRecord>(std::slice::from_ref(&path)).map(|r| {
                assert!(r.iter().all(|p| p.shape.is_some() && !p.values.is_empty()));
                r.len()
            })
        }
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(n > 0, "{name}");
        read += 1;
    }
    assert!(read >= 9, "{read} results files");
}

/// The words of a command `validate` prints (`--set 'k=v'` quoted for a shell).
fn shell_words(cmd: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut word = String::new();
    let mut quoted = false;
    for ch in cmd.chars() {
        match ch {
            '\'' => quoted = !quoted,
            ' ' if !quoted => {
                if !word.is_empty() {
                    words.push(std::mem::take(&mut word));
                }
            }
            c => word.push(c),
        }
    }
    if !word.is_empty() {
        words.push(word);
    }
    words
}

#[test]
fn validate_and_critical_twist_that_share_probes_run_each_probe_once() {
    let dir = common::tempdir();
    let d = dir.path();
    let mut args = vec![
        "validate", "--quick", "--rows", "R6", "--json", "--probes", "p",
    ];
    args.extend(common::SMALL);
    let out = ibrod(d, &args);
    assert!(out.status.code().is_some(), "validate ended by a signal");
    let report: Value = serde_json::from_slice(&out.stdout).expect("validate --json");
    let row = &report["rows"][0];
    let cmd = row["commands"][0]
        .as_str()
        .expect("the bisection's command");
    let kept = std::fs::read_dir(d.join("p"))
        .expect("validate --probes made the directory")
        .filter(|e| {
            e.as_ref()
                .map(|e| e.file_name().to_string_lossy().ends_with(".probe.json"))
                .unwrap_or(false)
        })
        .count();
    assert!(kept >= 2, "{kept} probe results kept in p/");
    // The command validate printed, with the same probe directory, reads
    // every probe back: the same wall times, which a rerun would not give.
    let words = shell_words(cmd);
    assert_eq!(words[..2], ["ibrod", "critical-twist"]);
    let mut again: Vec<&str> = words[1..].iter().map(String::as_str).collect();
    again.extend(["--probes", "p", "--json", "--threads", "1"]);
    let c: Value =
        serde_json::from_slice(&ibrod_ok(d, &again).stdout).expect("critical-twist --json");
    let walls = |probes: &Value| -> Vec<f64> {
        probes
            .as_array()
            .expect("probes")
            .iter()
            .map(|p| p["wall_seconds"].as_f64().expect("wall_seconds"))
            .collect()
    };
    let first: Vec<Value> = std::fs::read_dir(d.join("p"))
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            p.to_string_lossy()
                .ends_with(".probe.json")
                .then(|| serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok())?
        })
        .collect();
    let mut kept_walls: Vec<f64> = first
        .iter()
        .map(|v| {
            v.get("probe").unwrap_or(v)["wall_seconds"]
                .as_f64()
                .expect("kept wall_seconds")
        })
        .collect();
    let result = if c.is_array() { c[0].clone() } else { c };
    let mut read_walls = walls(&result["probes"]);
    kept_walls.sort_by(f64::total_cmp);
    read_walls.sort_by(f64::total_cmp);
    assert_eq!(read_walls, kept_walls, "every probe read back, none rerun");
}

#[test]
fn a_scan_in_shards_merges_into_a_scan_file_that_merges_again() {
    let dir = common::tempdir();
    let d = dir.path();
    for shard in ["0/2", "1/2"] {
        let out = format!("scan-{}.jsonl", &shard[..1]);
        let mut args = vec![
            "critical-twist",
            "--scan",
            "1pi,2pi,3pi",
            "--until",
            "0.1",
            "--threads",
            "1",
            "--shard",
            shard,
            "--out",
            &out,
        ];
        args.extend(common::SMALL);
        ibrod_ok(d, &args);
    }
    let first = ibrod_ok(
        d,
        &[
            "critical-twist",
            "merge",
            "scan-0.jsonl",
            "scan-1.jsonl",
            "-o",
            "scan.jsonl",
        ],
    );
    let table = String::from_utf8_lossy(&first.stdout).into_owned();
    let taus: Vec<&str> = table
        .lines()
        .filter(|l| l.starts_with("0 "))
        .map(|l| l.split_whitespace().nth(2).unwrap())
        .collect();
    assert_eq!(taus, ["1.0000", "2.0000", "3.0000"], "{table}");
    // The merged file is a scan's results file: it merges again to the
    // same table, and with a shard already in it, to the same points.
    let again = ibrod_ok(
        d,
        &["critical-twist", "merge", "scan.jsonl", "scan-1.jsonl"],
    );
    assert_eq!(String::from_utf8_lossy(&again.stdout), table);
}

#[test]
fn a_probe_cut_off_by_its_cap_while_decaying_reports_when_it_would_come_to_rest() {
    let dir = common::tempdir();
    let d = dir.path();
    // The twist of a straight rod spinning out through its free ends
    // decays; a tolerance of 1e-9 is far from reached by 1 s.
    let mut args = vec![
        "critical-twist",
        "--scan",
        "1pi",
        "--until",
        "1",
        "--threads",
        "1",
        "--set",
        "time.settle=1e-9",
        "--set",
        "time.settle_window=0.05",
        "--out",
        "scan.jsonl",
    ];
    args.extend(common::SMALL);
    let out = ibrod_ok(d, &args);
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    let line: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(d.join("scan.jsonl"))
            .unwrap()
            .trim(),
    )
    .unwrap();
    let probe = &line["probe"];
    assert_eq!(probe["settled"], false, "{probe}");
    let (reached, forecast) = (
        probe["time"].as_f64().unwrap(),
        probe["projected_rest"].as_f64().expect("a forecast"),
    );
    assert!(forecast > reached, "{forecast} after {reached}");
    let note = format!("at rest: 1pi by {forecast:.3e} s");
    assert!(
        table
            .lines()
            .any(|l| l.contains("cut off by the cap") && l.ends_with(&note)),
        "{table}"
    );
}

/// Runs shard `shard` of a small 3-point twist sweep with `extra` flags
/// into `out`.
fn shard(d: &Path, shard: &str, out: &str, extra: &[&str]) {
    let mut args = vec![
        "sweep",
        "straight",
        "--vary",
        "rod.twist=1pi,2pi,3pi",
        "--until",
        "0.06",
        "--jobs",
        "1",
        "--shard",
        shard,
        "--out",
        out,
    ];
    args.extend(extra);
    args.extend(common::SMALL);
    ibrod_ok(d, &args);
}

/// A merge joins the shards of one study only: a shard made with another
/// `--set`, `--until` or `--vary` is refused naming the setting, the files
/// and both values; the shards of one study merge, in any order, to the
/// same file, a point run twice kept once.
#[test]
fn a_sweep_merge_refuses_shards_of_other_settings_and_merges_any_order_the_same() {
    let dir = common::tempdir();
    let d = dir.path();
    shard(d, "0/2", "a.jsonl", &[]);
    shard(d, "1/2", "b.jsonl", &[]);
    // The same shard run again elsewhere: the same points, other wall times.
    shard(d, "1/2", "b-again.jsonl", &[]);
    shard(d, "1/2", "grid.jsonl", &["--set", "fluid.viscosity=0.1"]);
    let mut args = vec![
        "sweep",
        "straight",
        "--vary",
        "rod.twist=1pi,2pi,3pi",
        "--until",
        "0.1",
        "--jobs",
        "1",
        "--shard",
        "1/2",
        "--out",
        "until.jsonl",
    ];
    args.extend(common::SMALL);
    ibrod_ok(d, &args);
    let mut args = vec![
        "sweep",
        "straight",
        "--vary",
        "rod.twist=1pi,2pi,4pi",
        "--until",
        "0.06",
        "--jobs",
        "1",
        "--shard",
        "1/2",
        "--out",
        "vary.jsonl",
    ];
    args.extend(common::SMALL);
    ibrod_ok(d, &args);
    for (stray, want) in [
        ("grid.jsonl", "grid.jsonl:1 was made with fluid.viscosity = 0.1, but a.jsonl:1 with fluid.viscosity = 0.01 (the default)"),
        ("until.jsonl", "until.jsonl:1 was made with the end time (--until) = 0.1 s, but a.jsonl:1 with the end time (--until) = 0.06 s"),
        ("vary.jsonl", "vary.jsonl:1 was made with --vary = rod.twist=1pi,2pi,4pi, but a.jsonl:1 with --vary = rod.twist=1pi,2pi,3pi"),
    ] {
        refused(d, &["sweep", "merge", "a.jsonl", "b.jsonl", stray, "-o", "m.jsonl"], want);
        assert!(!d.join("m.jsonl").exists(), "nothing written");
    }
    // The refusal does not depend on the order either.
    refused(
        d,
        &["sweep", "merge", "grid.jsonl", "a.jsonl", "-o", "m.jsonl"],
        "a.jsonl:1 was made with fluid.viscosity = 0.01 (the default), but grid.jsonl:1 with fluid.viscosity = 0.1",
    );
    // Every order of the shards of one study merges to the same bytes,
    // a shard run twice among them.
    let merge = |files: &[&str], out: &str| {
        let mut args = vec!["sweep", "merge"];
        args.extend(files);
        args.extend(["-o", out]);
        ibrod_ok(d, &args);
        std::fs::read(d.join(out)).unwrap()
    };
    assert_eq!(
        merge(&["a.jsonl", "b.jsonl"], "m0.jsonl"),
        merge(&["b.jsonl", "a.jsonl"], "m1.jsonl")
    );
    let orders: [&[&str]; 4] = [
        &["a.jsonl", "b.jsonl", "b-again.jsonl"],
        &["b-again.jsonl", "a.jsonl", "b.jsonl"],
        &["b.jsonl", "b-again.jsonl", "a.jsonl"],
        &["b-again.jsonl", "b.jsonl", "a.jsonl"],
    ];
    let merged: Vec<Vec<u8>> = orders
        .iter()
        .enumerate()
        .map(|(i, files)| merge(files, &format!("o{i}.jsonl")))
        .collect();
    assert_eq!(
        String::from_utf8_lossy(&merged[0]).lines().count(),
        3,
        "three points once each"
    );
    for m in &merged {
        assert_eq!(m, &merged[0]);
    }
}

/// A validation merge refuses rows of other settings, the same row made
/// twice with other settings included (it does not keep the first).
#[test]
fn a_validation_merge_refuses_rows_of_other_settings_naming_the_setting() {
    let dir = common::tempdir();
    let d = dir.path();
    let row = |id: &str, key: &str, mode: &str, extra: &str| {
        format!(
            r#"{{"id":"{id}","key":"{key}","mode":"{mode}","extra":[{extra}],"version":"{}","result":{{"row":"{id}","paper":"p","ibrod":"i","verdict":"reproduced","criterion":"c","seconds":1.0,"commands":[]}}}}"#,
            env!("CARGO_PKG_VERSION")
        ) + "\n"
    };
    std::fs::write(d.join("v0.jsonl"), row("R1", "k1", "quick", "")).unwrap();
    std::fs::write(d.join("v1.jsonl"), row("R4", "k1", "quick", "")).unwrap();
    std::fs::write(
        d.join("v1-grid.jsonl"),
        row("R1", "k2", "quick", r#""fluid.grid=64""#),
    )
    .unwrap();
    std::fs::write(d.join("v1-full.jsonl"), row("R4", "k3", "full", "")).unwrap();
    ibrod_ok(d, &["validate", "merge", "v0.jsonl", "v1.jsonl", "--json"]);
    refused(
        d,
        &["validate", "merge", "v0.jsonl", "v1-grid.jsonl"],
        "v1-grid.jsonl:1 was made with --set fluid.grid = 64.0, but v0.jsonl:1 with --set fluid.grid = (not given)",
    );
    refused(
        d,
        &["validate", "merge", "v0.jsonl", "v1-full.jsonl"],
        "v1-full.jsonl:1 was made with the mode = --full, but v0.jsonl:1 with the mode = --quick",
    );
}

/// Runs shard `shard` of a small critical-twist map (κ = 0, 1; each
/// bisection probes lo and hi only) into `out`, with `extra` flags in place
/// of the map's and after them.
fn critical_shard(d: &Path, shard: &str, out: &str, extra: &[&str]) {
    let mut args = vec!["critical-twist"];
    for (flag, value) in [
        ("--kappa", "0,1"),
        ("--lo", "1pi"),
        ("--hi", "5pi"),
        ("--tol", "4pi"),
        ("--until", "0.06"),
    ] {
        if !extra.contains(&flag) {
            args.extend([flag, value]);
        }
    }
    args.extend(["--threads", "1", "--shard", shard, "--out", out]);
    args.extend(common::SMALL);
    args.extend(extra);
    ibrod_ok(d, &args);
}

/// Every permutation of `files`.
fn permutations<'a>(files: &[&'a str]) -> Vec<Vec<&'a str>> {
    if files.len() <= 1 {
        return vec![files.to_vec()];
    }
    let mut all = Vec::new();
    for i in 0..files.len() {
        let mut rest = files.to_vec();
        let first = rest.remove(i);
        for mut p in permutations(&rest) {
            p.insert(0, first);
            all.push(p);
        }
    }
    all
}

/// A critical-twist merge joins the shards of one map only: a shard made
/// with another scene key (the engine, the scheme), `--until`, `--kappa`,
/// bracket or departure threshold is refused wherever it stands among the
/// shards, naming the setting and both values, the same pair made with
/// other settings included; every order of the shards of one map merges to
/// the same file, a shard run twice among them. `--studies` keeps several
/// maps apart on purpose.
#[test]
fn a_critical_twist_merge_refuses_shards_of_other_settings_and_merges_any_order_the_same() {
    let dir = common::tempdir();
    let d = dir.path();
    critical_shard(d, "0/2", "a.jsonl", &[]);
    critical_shard(d, "1/2", "b.jsonl", &[]);
    critical_shard(d, "1/2", "b-again.jsonl", &[]);
    // Each stray: its file, its flags, and the setting as the refusal
    // names it with the stray's value and with the map's.
    let strays: [(&str, &[&str], &str, &str); 7] = [
        (
            "until.jsonl",
            &["--until", "0.1"],
            "the end time (--until) = 0.1 s",
            "the end time (--until) = 0.06 s",
        ),
        (
            "stokes.jsonl",
            &["--set", "fluid.model=stokes"],
            "fluid.model = \"stokes\"",
            "fluid.model = \"navier-stokes\" (the default)",
        ),
        (
            "euler.jsonl",
            &["--set", "time.scheme=euler"],
            "time.scheme = \"euler\"",
            "time.scheme = \"midpoint\" (the default)",
        ),
        (
            "departure.jsonl",
            &["--departure", "0.05"],
            "--departure = 0.05",
            "--departure = 0.02",
        ),
        (
            "kappa.jsonl",
            &["--kappa", "0,2"],
            "--kappa = 0,2",
            "--kappa = 0,1",
        ),
        ("tol.jsonl", &["--tol", "2pi"], "--tol = 2pi", "--tol = 4pi"),
        (
            "grid.jsonl",
            &["--set", "fluid.grid=32"],
            "fluid.grid = 32",
            "fluid.grid = 16",
        ),
    ];
    for (file, extra, ..) in &strays {
        critical_shard(d, "1/2", file, extra);
    }
    let merge = |files: &[&str], out: &str| {
        let mut args = vec!["critical-twist", "merge"];
        args.extend(files);
        args.extend(["-o", out]);
        ibrod_ok(d, &args);
        std::fs::read(d.join(out)).unwrap()
    };
    let orders = permutations(&["a.jsonl", "b.jsonl", "b-again.jsonl"]);
    assert_eq!(orders.len(), 6);
    let merged: Vec<Vec<u8>> = orders
        .iter()
        .enumerate()
        .map(|(i, files)| merge(files, &format!("o{i}.jsonl")))
        .collect();
    assert_eq!(
        String::from_utf8_lossy(&merged[0]).lines().count(),
        2,
        "two pairs once each"
    );
    for m in &merged {
        assert_eq!(m, &merged[0]);
    }
    // A stray shard anywhere among the shards is refused, naming the
    // setting; the stray holds pair 1 of b.jsonl made with other settings.
    for (file, _, stray, map) in &strays {
        for order in permutations(&["a.jsonl", "b.jsonl", file]) {
            let mut args = vec!["critical-twist", "merge"];
            args.extend(&order);
            args.extend(["-o", "m.jsonl"]);
            refused(d, &args, stray);
            refused(d, &args, map);
            assert!(!d.join("m.jsonl").exists(), "nothing written");
        }
    }
    // The same pair made with other settings is refused, not deduped.
    refused(
        d,
        &["critical-twist", "merge", "b.jsonl", "until.jsonl"],
        "until.jsonl:1 was made with the end time (--until) = 0.1 s, but b.jsonl:1 with the end time (--until) = 0.06 s",
    );
    // Several maps on purpose: each pair kept once for each settings.
    let out = ibrod_ok(
        d,
        &[
            "critical-twist",
            "merge",
            "--studies",
            "a.jsonl",
            "b.jsonl",
            "until.jsonl",
            "--json",
        ],
    );
    assert_eq!(String::from_utf8_lossy(&out.stdout).lines().count(), 3);
}

/// A scan's shards are held to the same rule.
#[test]
fn a_scan_merge_refuses_a_shard_of_other_settings() {
    let dir = common::tempdir();
    let d = dir.path();
    let scan = |shard: &str, out: &str, until: &str| {
        let mut args = vec![
            "critical-twist",
            "--scan",
            "1pi,2pi",
            "--until",
            until,
            "--threads",
            "1",
            "--shard",
            shard,
            "--out",
            out,
        ];
        args.extend(common::SMALL);
        ibrod_ok(d, &args);
    };
    scan("0/2", "s0.jsonl", "0.06");
    scan("1/2", "s1.jsonl", "0.06");
    scan("1/2", "s1-until.jsonl", "0.1");
    ibrod_ok(d, &["critical-twist", "merge", "s1.jsonl", "s0.jsonl"]);
    refused(
        d,
        &["critical-twist", "merge", "s0.jsonl", "s1-until.jsonl"],
        "s1-until.jsonl:1 was made with the end time (--until) = 0.1 s, but s0.jsonl:1 with the end time (--until) = 0.06 s",
    );
}

/// A bisection tolerance below what a probe resolves is refused before any
/// probe, with the smallest useful value, which is taken.
#[test]
fn a_tolerance_below_what_a_probe_resolves_is_refused_with_the_smallest_useful_value() {
    let dir = common::tempdir();
    let d = dir.path();
    let mut args = vec![
        "critical-twist",
        "--tol",
        "1e-12pi",
        "--until",
        "0.06",
        "--threads",
        "1",
        "--out",
        "c.jsonl",
    ];
    args.extend(common::SMALL);
    refused(
        d,
        &args,
        "--tol 1e-12pi: below what a probe resolves (its twist is written to 1e-9pi); the smallest useful value is 2e-9pi",
    );
    assert!(!d.join("c.jsonl").exists(), "no probe ran");
    let mut args = vec![
        "critical-twist",
        "--lo",
        "1pi",
        "--hi",
        "1.000000004pi",
        "--tol",
        "2e-9pi",
        "--until",
        "0.06",
        "--threads",
        "1",
    ];
    args.extend(common::SMALL);
    ibrod_ok(d, &args);
}
