//! Runs that start where another stopped: `ibrod run --from FILE` (a
//! recording's frame, a checkpoint), `rod.initial = "FILE.csv"` (the long
//! form `ibrod export` writes), their refusals in one line, and the
//! continuation sweep (`ibrod sweep --continue --there-and-back`), each
//! point started from the end state of the one before.

use crate::common;

use ibrod::playback::read_recording;
use ibrod::record::schema::Quantity;
use ibrod::study::sweep::SweepRecord;
use std::path::Path;

/// The small loop scene with the full-precision state recorded every 4
/// steps, for `steps` steps into `out`, with `extra` arguments.
fn record(dir: &Path, out: &str, steps: &str, extra: &[&str]) {
    let mut args = vec!["run", "loop"];
    args.extend_from_slice(&common::SMALL);
    args.extend_from_slice(&["--set", "record.every=4", "--steps", steps]);
    args.extend_from_slice(&["--quiet", "--threads", "1", "--out", out]);
    args.extend_from_slice(extra);
    common::ibrod_ok(dir, &args);
}

/// Runs `ibrod run loop` small with `extra`, expecting the one-line
/// refusal of exit code 2; returns the line.
fn refused(dir: &Path, extra: &[&str]) -> String {
    let mut args = vec!["run", "loop"];
    args.extend_from_slice(&common::SMALL);
    args.extend_from_slice(&["--steps", "2", "--quiet", "--out", "never.mcap"]);
    args.extend_from_slice(extra);
    let out = common::ibrod(dir, &args);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
    assert!(!dir.join("never.mcap").exists(), "nothing written: {err}");
    err
}

fn max_difference(a: &[glam::DVec3], b: &[glam::DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (*x - *y).abs().max_element())
        .fold(0.0, f64::max)
}

fn triad_difference(a: &[glam::DMat3], b: &[glam::DMat3]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| {
            let (x, y) = (x.to_cols_array(), y.to_cols_array());
            (0..9).map(move |i| (x[i] - y[i]).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn from_continues_a_recorded_loop_at_a_new_twist_from_its_frame() {
    let dir = common::tempdir();
    let d = dir.path();
    record(d, "a.mcap", "40", &[]);
    let mut args = vec!["run", "loop"];
    args.extend_from_slice(&common::SMALL);
    args.extend_from_slice(&["--set", "rod.twist=5pi", "--set", "record.every=4"]);
    args.extend_from_slice(&["--from", "a.mcap", "--step", "20", "--steps", "8"]);
    args.extend_from_slice(&["--quiet", "--threads", "1", "--out", "b.mcap"]);
    common::ibrod_ok(d, &args);
    let a = read_recording(&d.join("a.mcap")).expect("a");
    let b = read_recording(&d.join("b.mcap")).expect("b");
    let source = a.frame_at_step(20).expect("the source frame");
    let first = b.geometry.first().expect("b's first frame");
    assert_eq!(first.step, 0, "a new run: its clock starts at zero");
    // The state itself, to the last bit (MCAP keeps f64).
    assert_eq!(max_difference(&first.positions, &source.positions), 0.0);
    assert_eq!(triad_difference(&first.triads, &source.triads), 0.0);
    // The new twist applies: the twist energy of the same state differs,
    // and the run goes another way than the recorded one.
    let e_a = a
        .scalar_row(20)
        .and_then(|r| r.get(Quantity::EnergyTwist))
        .expect("a");
    let e_b = b
        .scalar_row(0)
        .and_then(|r| r.get(Quantity::EnergyTwist))
        .expect("b");
    assert!((e_a - e_b).abs() > 1e-3 * e_a.abs(), "{e_a} vs {e_b}");
    let later = b.frame_at_step(8).expect("b at step 8");
    let recorded = a.frame_at_step(28).expect("a at step 28");
    assert!(max_difference(&later.positions, &recorded.positions) > 0.0);
    assert!(
        b.facts.scene_toml.contains("twist = \"5pi\""),
        "{}",
        b.facts.scene_toml
    );
    assert!(
        b.facts
            .started_from
            .starts_with("a.mcap at step 20 (t = 0.4"),
        "{}",
        b.facts.started_from
    );
    // inspect says so too.
    let out = common::ibrod_ok(d, &["inspect", "b.mcap"]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("started from a.mcap at step 20"));
    // A free run stores no such fact.
    assert!(a.facts.started_from.is_empty());
}

#[test]
fn from_a_checkpoint_takes_its_fluid_and_the_same_parameters_continue_the_run() {
    let dir = common::tempdir();
    let d = dir.path();
    record(d, "a.mcap", "12", &["--checkpoint", "a.ckpt"]);
    // With the scene unchanged (Euler: no history beyond the state), the
    // run from the checkpoint's rod, point velocities and fluid takes the
    // same steps as the recorded run went on to.
    record(d, "whole.mcap", "20", &["--set", "time.scheme=euler"]);
    record(
        d,
        "part.mcap",
        "12",
        &["--set", "time.scheme=euler", "--checkpoint", "p.ckpt"],
    );
    record(
        d,
        "rest.mcap",
        "8",
        &["--set", "time.scheme=euler", "--from", "p.ckpt"],
    );
    let whole = read_recording(&d.join("whole.mcap")).expect("whole");
    let rest = read_recording(&d.join("rest.mcap")).expect("rest");
    let end = whole.frame_at_step(20).expect("whole at 20");
    let got = rest.frame_at_step(8).expect("rest at 8");
    assert_eq!(max_difference(&got.positions, &end.positions), 0.0);
    assert_eq!(triad_difference(&got.triads, &end.triads), 0.0);
    assert!(rest.facts.started_from.contains("with its fluid"));
    // On another grid the rod is taken and the fluid left at rest, said so.
    let mut args = vec!["run", "loop"];
    args.extend_from_slice(&common::SMALL);
    args.extend_from_slice(&["--set", "fluid.grid=32", "--set", "kernel.width=0.3125"]);
    args.extend_from_slice(&[
        "--from", "a.ckpt", "--steps", "2", "--quiet", "--out", "g.mcap",
    ]);
    common::ibrod_ok(d, &args);
    let g = read_recording(&d.join("g.mcap")).expect("g");
    assert!(
        g.facts.started_from.contains("fluid at rest"),
        "{}",
        g.facts.started_from
    );
}

#[test]
fn each_unfit_start_is_refused_in_one_line_naming_the_file() {
    let dir = common::tempdir();
    let d = dir.path();
    record(d, "a.mcap", "12", &[]);
    record(
        d,
        "c.rrd",
        "4",
        &["--set", "record.streams=[\"centerline\"]"],
    );
    let e = refused(d, &["--set", "rod.points=30", "--from", "a.mcap"]);
    assert!(
        e.contains("--from a.mcap") && e.contains("24 points") && e.contains("30"),
        "{e}"
    );
    let e = refused(d, &["--set", "rod.closed=true", "--from", "a.mcap"]);
    assert!(e.contains("open rod") && e.contains("closed"), "{e}");
    let e = refused(d, &["--from", "a.mcap", "--step", "6"]);
    assert!(e.contains("--step 6") && e.contains("steps 0 to 12"), "{e}");
    let e = refused(d, &["--from", "a.mcap", "--time", "9"]);
    assert!(e.contains("--time 9") && e.contains("outside"), "{e}");
    let e = refused(d, &["--from", "c.rrd"]);
    assert!(e.contains("--from c.rrd") && e.contains("no triads"), "{e}");
    let e = refused(d, &["--from", "missing.mcap"]);
    assert!(e.contains("missing.mcap"), "{e}");
    // Triads that are not frames, and a centerline of other length.
    common::ibrod_ok(d, &["export", "a.mcap", "--step", "8", "-o", "s.csv"]);
    let text = std::fs::read_to_string(d.join("s.csv")).expect("csv");
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let d1x = header.iter().position(|c| *c == "d1x").expect("d1x");
    let mut cells: Vec<String> = lines[4].split(',').map(String::from).collect();
    cells[d1x] = format!("{}", cells[d1x].parse::<f64>().unwrap() + 0.01);
    lines[4] = cells.join(",");
    std::fs::write(d.join("bent.csv"), lines.join("\n")).expect("write");
    let e = refused(d, &["--set", "rod.initial=\"bent.csv\""]);
    assert!(
        e.contains("rod.initial bent.csv") && e.contains("point 3 is not orthonormal"),
        "{e}"
    );
    std::fs::write(d.join("short.csv"), lines[..lines.len() - 1].join("\n")).expect("write");
    let e = refused(d, &["--set", "rod.initial=\"short.csv\""]);
    assert!(e.contains("23 points"), "{e}");
    // A file of several steps: one is asked for.
    common::ibrod_ok(d, &["export", "a.mcap", "-o", "all.csv"]);
    let e = refused(d, &["--set", "rod.initial=\"all.csv\""]);
    assert!(e.contains("holds 4 steps"), "{e}");
    let e = refused(d, &["--set", "rod.initial=\"a.mcap\""]);
    assert!(e.contains("rod.initial") && e.contains(".csv"), "{e}");
}

#[test]
fn rod_initial_starts_from_an_exported_frame_bit_for_bit() {
    let dir = common::tempdir();
    let d = dir.path();
    record(d, "a.mcap", "12", &[]);
    common::ibrod_ok(
        d,
        &[
            "export",
            "a.mcap",
            "--step",
            "8",
            "--fields",
            "positions,triads",
            "-o",
            "s.csv",
        ],
    );
    std::fs::write(
        d.join("scene.toml"),
        "name = \"from-csv\"\n[rod]\npoints = 24\ninitial = \"s.csv\"\ntwist = \"3pi\"\n",
    )
    .expect("scene");
    let mut args = vec!["run", "scene.toml", "--set", "fluid.grid=16"];
    args.extend_from_slice(&["--set", "kernel.width=0.625", "--steps", "2"]);
    args.extend_from_slice(&["--quiet", "--out", "c.mcap"]);
    common::ibrod_ok(d, &args);
    let a = read_recording(&d.join("a.mcap")).expect("a");
    let c = read_recording(&d.join("c.mcap")).expect("c");
    let source = a.frame_at_step(8).expect("source");
    let first = c.geometry.first().expect("first");
    assert_eq!(max_difference(&first.positions, &source.positions), 0.0);
    assert_eq!(triad_difference(&first.triads, &source.triads), 0.0);
    assert!(
        c.facts.started_from.starts_with("s.csv at step 8"),
        "{}",
        c.facts.started_from
    );
    assert!(c.facts.scene_toml.contains("initial = \"s.csv\""));
}

/// The small loop in a continuation of `vary`, to rest or 1 s, into `out`.
fn chain(d: &Path, vary: &str, out: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["sweep", "loop"];
    args.extend_from_slice(&common::SMALL);
    args.extend_from_slice(&[
        "--set",
        "time.settle=1e-2",
        "--set",
        "time.settle_window=0.2",
    ]);
    args.extend_from_slice(&["--until", "0.6", "--vary", vary, "--out", out]);
    args.extend_from_slice(extra);
    common::ibrod(d, &args)
}

fn results(path: &Path) -> Vec<SweepRecord> {
    std::fs::read_to_string(path)
        .expect("results")
        .lines()
        .map(|l| serde_json::from_str(l).expect("a record"))
        .collect()
}

#[test]
fn a_continuation_goes_up_and_back_each_point_from_the_end_of_the_one_before() {
    let dir = common::tempdir();
    let d = dir.path();
    let out = chain(
        d,
        "rod.twist=4pi,5pi",
        "c.jsonl",
        &["--continue", "--there-and-back", "--csv", "c.csv"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows = results(&d.join("c.jsonl"));
    let ids: Vec<&str> = rows.iter().map(|r| r.id.as_str()).collect();
    assert_eq!(
        ids,
        ["up:rod.twist=4pi", "up:rod.twist=5pi", "down:rod.twist=4pi"]
    );
    assert_eq!(rows[0].started_from, None);
    assert_eq!(rows[1].started_from.as_deref(), Some("up:rod.twist=4pi"));
    assert_eq!(rows[2].branch.as_deref(), Some("down"));
    for r in &rows {
        assert!(
            r.twist.is_some_and(f64::is_finite) && r.writhe.is_some(),
            "{r:?}"
        );
        assert!(r.contact_sites.is_some());
    }
    // The second point is the run from the first's end state at 5π: the
    // same run by hand from that state ends in the same numbers, bit for
    // bit; the same point from the scene's own start does not.
    let by_hand = |from: Option<&str>, json: &str| {
        let mut args = vec!["run", "loop"];
        args.extend_from_slice(&common::SMALL);
        args.extend_from_slice(&[
            "--set",
            "time.settle=1e-2",
            "--set",
            "time.settle_window=0.2",
        ]);
        args.extend_from_slice(&["--set", "rod.twist=5pi", "--until", "0.6", "--threads", "1"]);
        args.extend_from_slice(&["--quiet", "--out", "x.mcap", "--summary-json", json]);
        if let Some(f) = from {
            args.extend_from_slice(&["--from", f]);
        }
        common::ibrod_ok(d, &args);
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join(json)).expect("json"))
                .expect("summary");
        v["energy"]["total"].as_f64().expect("total energy")
    };
    let chained = by_hand(Some("c.jsonl.checkpoints/chain-0.ckpt"), "chained.json");
    let fresh = by_hand(None, "fresh.json");
    let row = rows[1]
        .energy
        .as_ref()
        .and_then(|e| e.get("total"))
        .expect("row's total");
    assert_eq!(chained.to_bits(), row.to_bits(), "{chained} vs {row}");
    assert_ne!(fresh.to_bits(), row.to_bits());
    let csv = std::fs::read_to_string(d.join("c.csv")).expect("csv");
    let header = csv.lines().next().unwrap_or_default();
    for col in ["twist", "writhe", "branch", "started_from"] {
        assert!(header.split(',').any(|c| c == col), "{header}");
    }
    // Run again: every point is there and none runs.
    let again = chain(
        d,
        "rod.twist=4pi,5pi",
        "c.jsonl",
        &["--continue", "--there-and-back"],
    );
    assert!(String::from_utf8_lossy(&again.stdout).contains("3 already done, 0 run now"));
    // A chain is one sequence: no shards; one key; to rest.
    for (extra, what) in [
        (
            vec!["--continue", "--shard", "0/2"],
            "--shard 0/2: a continuation is one chain",
        ),
        (
            vec!["--continue", "--vary", "fluid.viscosity=1"],
            "give one --vary",
        ),
        (
            vec!["--continue", "--set", "time.settle=0"],
            "set time.settle",
        ),
    ] {
        let out = chain(d, "rod.twist=4pi,5pi", "other.jsonl", &extra);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(
            err.contains(what) && err.trim().lines().count() == 1,
            "{err}"
        );
    }
}

#[test]
fn results_of_older_ibrods_without_twist_and_writhe_still_read_and_merge() {
    let dir = common::tempdir();
    let d = dir.path();
    let out = chain(d, "rod.twist=4pi", "new.jsonl", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(d.join("new.jsonl")).expect("new");
    let mut v: serde_json::Value = serde_json::from_str(text.trim()).expect("json");
    assert!(v.get("twist").is_some() && v.get("writhe").is_some(), "{v}");
    for k in ["twist", "writhe", "link"] {
        v.as_object_mut().expect("object").remove(k);
    }
    std::fs::write(d.join("old.jsonl"), format!("{v}\n")).expect("old");
    common::ibrod_ok(
        d,
        &[
            "sweep",
            "merge",
            "old.jsonl",
            "-o",
            "m.jsonl",
            "--csv",
            "m.csv",
        ],
    );
    let rows = results(&d.join("m.jsonl"));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].twist, None);
}
