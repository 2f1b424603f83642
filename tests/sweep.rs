//! A real (small) sweep: its CSV holds every record of its JSON lines, a
//! column a field, and `ibrod plot-sweep` draws it, a line a group.

mod common;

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
